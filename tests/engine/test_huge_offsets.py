"""Small shapes far from the origin: a correct surface, or a ValueError saying the coordinates
are too coarse there (engine.triangulation.check_resolution).

Before: five sites at 1e15 + {(0, 0), (1, 0), (0, 1), (1, 1), (0.5, 0.25)} got 2 triangles of
their 4 (the flat-triangle repair judged heights against the hull tolerance, 16 ulps of 1e15 =
3.5 user units, more than the data), and the grid read -18.4 at a site of value 0 and 16.2
elsewhere; at 1e14 a grid node on the hull read -0.56 where the site's value is 0. A cluster of
sites a few dozen doubles across at 1e9 missed its data by 6e-5.

The reference is exact: the sites as floats are exact rationals, so their convex hull, its area
and the number of sites on its boundary are computed in :class:`fractions.Fraction`, and a
triangulation that drops no triangle covers exactly that area with ``2n - h - 2`` triangles.
"""

from __future__ import annotations

import warnings
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, event, example, given, note, settings
from hypothesis import strategies as st
from scipy.spatial import Delaunay

import engine
from engine.triangulation import HULL_BAND_LIMIT, flat_tolerance, hull_tolerance, triangulate

#: the refusal's message, and the other things random small shapes may honestly be
REFUSALS = ("too coarse", "collinear", "same point", "coincide", "duplicate", "apart")


def exact_hull(points: list[tuple[Fraction, Fraction]]) -> tuple[Fraction, int]:
    """Area of the convex hull and the number of distinct points on its boundary (collinear
    ones included), in exact arithmetic (Andrew's monotone chain)."""
    pts = sorted(set(points))

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    def chain(seq):
        out: list = []
        for p in seq:
            while len(out) >= 2 and cross(out[-2], out[-1], p) < 0:  # keep collinear points
                out.pop()
            out.append(p)
        return out

    lower, upper = chain(pts), chain(pts[::-1])
    ring = lower[:-1] + upper[:-1]
    area = sum((ring[i][0] * ring[(i + 1) % len(ring)][1] - ring[(i + 1) % len(ring)][0] * ring[i][1])
               for i in range(len(ring))) / 2
    return area, len(set(ring))


def exact_area(points, triangle) -> Fraction:
    (ax, ay), (bx, by), (cx, cy) = (points[int(i)] for i in triangle)
    return ((bx - ax) * (cy - ay) - (by - ay) * (cx - ax)) / 2


def steps_across(x: np.ndarray, y: np.ndarray) -> float:
    """How many doubles (at the sites' magnitude) the data spans."""
    magnitude = max(np.abs(x).max(), np.abs(y).max())
    return max(np.ptp(x), np.ptp(y)) / np.spacing(magnitude)


def check_shape(cells, offset: float, spacing: float, triangulator: str):
    x = offset + spacing * np.array([c[0] for c in cells], dtype=float)
    y = offset + spacing * np.array([c[1] for c in cells], dtype=float)
    z = np.cos(np.arange(len(cells), dtype=float))  # values unrelated to the positions
    note(f"x={x.tolist()} y={y.tolist()} steps across: {steps_across(x, y):.3g}")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no RuntimeWarning reaches the user
        warnings.simplefilter("ignore", engine.FewSitesWarning)
        warnings.simplefilter("ignore", engine.validation.DuplicateSitesWarning)
        try:
            surf = engine.reconstruct(x, y, z, estimator="lsq", triangulator=triangulator)
        except ValueError as exc:
            assert any(word in str(exc) for word in REFUSALS), exc
            event(f"refused: {next(word for word in REFUSALS if word in str(exc))}")
            if "too coarse" in str(exc):
                # refused only where the hull's rounding band is wide beside the data: at most
                # 2^16 doubles across (the band is 16 ulps of the magnitude, 1e-2 of the extent)
                assert steps_across(x, y) < 2.0**16, exc
            return
        sx, sy = np.asarray(surf.x), np.asarray(surf.y)
        # every site, by __call__ and by the grid (the grid of the sites' own coordinates)
        np.testing.assert_allclose(surf(sx, sy), surf.z, rtol=0, atol=1e-10)
        xs, ys = np.unique(sx), np.unique(sy)
        grid = surf.grid(xs, ys)
        values = grid[np.searchsorted(ys, sy), np.searchsorted(xs, sx)]
        np.testing.assert_allclose(values, surf.z, rtol=0, atol=1e-10)
    event("built")
    exact = all(Fraction(float(a)) == Fraction(offset) + Fraction(spacing) * i for a, (i, _) in zip(x, cells)) and \
        all(Fraction(float(b)) == Fraction(offset) + Fraction(spacing) * j for b, (_, j) in zip(y, cells))
    assert_no_triangle_dropped(surf, exact)


def assert_no_triangle_dropped(surf, exact: bool) -> None:
    """The triangles tile the exact hull of the sites (as floats): exactly, with ``2n - h - 2``
    triangles, when the sites are the shape itself (``exact``: no site rounded, so sites on a
    line are exactly on it); else up to slivers of sites within the flat tolerance of a line
    (rounding made them not quite collinear: dropped, as on a rotated lattice's edge)."""
    points = [(Fraction(float(a)), Fraction(float(b))) for a, b in zip(surf.x, surf.y)]
    hull_area, on_hull = exact_hull(points)
    triangles = np.asarray(surf.triangulation.triangles)
    areas = [exact_area(points, t) for t in triangles]
    assert min(areas) > 0, "a triangle of zero area or clockwise"
    if exact:
        assert sum(areas) == hull_area, f"the triangles cover {float(sum(areas) / hull_area):.6f} of the hull"
        assert len(triangles) == 2 * len(points) - on_hull - 2, "a triangle too many or too few"
        return
    tri = surf.triangulation
    sliver = flat_tolerance(tri) * float(np.max(tri.normalization.scale))  # user units
    perimeter = _hull_perimeter(np.asarray(surf.x), np.asarray(surf.y))
    assert hull_area - sum(areas) <= Fraction(perimeter * sliver), \
        f"the triangles miss {float((hull_area - sum(areas)) / hull_area):.3g} of the hull"


def _hull_perimeter(x: np.ndarray, y: np.ndarray) -> float:
    from scipy.spatial import ConvexHull

    p = np.column_stack([x - x.min(), y - y.min()])  # exact differences (Sterbenz)
    ring = p[ConvexHull(p).vertices]
    return float(np.hypot(*(np.roll(ring, -1, axis=0) - ring).T).sum())


@settings(deadline=None, max_examples=80, suppress_health_check=[HealthCheck.too_slow])
@given(
    cells=st.lists(st.tuples(st.integers(0, 8), st.integers(0, 8)), min_size=3, max_size=12, unique=True),
    log_offset=st.integers(0, 16),
    sign=st.sampled_from([1.0, -1.0]),
    spacing=st.sampled_from([1.0, 0.125, 0.1, 3.0, 1e-3]),
    triangulator=st.sampled_from(["qhull", "triangle"]),
)
@example(cells=[(0, 0), (8, 0), (0, 8), (8, 8), (4, 2)], log_offset=15, sign=1.0, spacing=0.125,
         triangulator="qhull")  # the issue's five sites: 2 triangles of 4, 16.2 at a site
@example(cells=[(0, 0), (8, 0), (0, 8), (8, 8), (4, 2)], log_offset=11, sign=1.0, spacing=0.125,
         triangulator="qhull")  # 65536 doubles across: built
def test_small_shapes_at_any_offset_interpolate_and_keep_every_triangle(cells, log_offset, sign, spacing, triangulator):
    if triangulator == "triangle":
        pytest.importorskip("triangle")
    check_shape(cells, sign * 10.0**log_offset, spacing, triangulator)


def test_the_issue_example_is_refused_with_the_reason():
    x = 1e15 + np.array([0, 1, 0, 1, 0.5])
    y = 1e15 + np.array([0, 0, 1, 1, 0.25])
    z = np.array([0, 0, 0, 0, 1.0])
    with pytest.raises(ValueError, match=r"where doubles are 0\.125 apart \(8 steps across the data\): too coarse"):
        engine.reconstruct(x, y, z)
    # after subtracting the origin the message names, the same sites are an ordinary set
    surf = engine.reconstruct(x - 1e15, y - 1e15, z)
    assert surf.triangulation.ntriangles == 4
    np.testing.assert_allclose(surf.grid([0, 0.5, 1], [0, 0.25, 1])[[0, 1, 2, 2], [0, 1, 0, 2]], [0, 1, 0, 0], atol=1e-15)


def test_the_band_limit_is_where_the_refusal_starts():
    """Either side of HULL_BAND_LIMIT: the same shape is refused at 1e13, built at 1e10."""
    x0, y0 = np.array([0, 1, 0, 1, 0.5]), np.array([0, 0, 1, 1, 0.25])
    built = triangulate(1e10 + x0, 1e10 + y0)
    assert hull_tolerance(built) <= HULL_BAND_LIMIT and built.ntriangles == 4
    with pytest.raises(ValueError, match="too coarse"):
        triangulate(1e13 + x0, 1e13 + y0)


def test_a_cluster_a_few_dozen_doubles_across_keeps_its_triangles():
    """Regression (test_degenerate's 'clustered' draws at offset 1e9, extent 0.07): two
    clusters 1e-4 of the extent across, about 60 doubles each, 81 of 82 triangles judged flat
    against the hull tolerance (6e-5 of the extent, as wide as a cluster); dropping and flipping
    them lost site 16's value by 6e-5. Now only thin triangles within FLAT_ULPS rounding errors
    of their long edge count as flat (with the hull tolerance alone, 48 of 20000 points inside
    the hull were NaN: the bridges between the clusters were dropped round after round)."""
    rng = np.random.default_rng(7)
    n = 48
    c = rng.integers(0, 2, n)
    u, v = c + 1e-4 * rng.random(n), 0.5 * c + 1e-4 * rng.random(n)
    extent = 10**-1.1541792985456367
    x, y, z = 1e9 + extent * u, 1e9 + extent * v, np.sin(3 * u) + v
    for triangulator in ("qhull", "triangle") if _has_triangle() else ("qhull",):
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            surf = engine.reconstruct(x, y, z, estimator="lsq", scheme="bezier", triangulator=triangulator)
        np.testing.assert_allclose(surf(surf.x, surf.y), surf.z, rtol=0, atol=1e-12)
        assert_no_triangle_dropped(surf, exact=False)  # 82 triangles, 80 kept: before, 54
        # no NaN inside the hull (points of the exact triangulation, rounded to the nearest doubles)
        delaunay = Delaunay(np.column_stack([x - 1e9, y - 1e9]))  # exact differences
        t = rng.integers(0, len(delaunay.simplices), 5000)
        inside = np.einsum("ij,ijk->ik", rng.dirichlet([1, 1, 1], 5000), delaunay.points[delaunay.simplices[t]])
        assert np.isfinite(surf(1e9 + inside[:, 0], 1e9 + inside[:, 1])).all()


def _has_triangle() -> bool:
    try:
        import triangle  # noqa: F401
    except ImportError:
        return False
    return True


@settings(deadline=None, max_examples=25, suppress_health_check=[HealthCheck.too_slow])
@given(log_offset=st.floats(9.0, 13.5), seed=st.integers(0, 2**16), n=st.integers(30, 400),
       estimator=st.sampled_from(["cubic", "lsq", "multiquadric"]))
@example(log_offset=13.0, seed=0, n=400, estimator="cubic")
def test_the_grid_equals_the_surface_called_at_its_nodes_at_large_offsets(log_offset, seed, n, estimator):
    """Regression: the grid's scan took a node as a triangle's within the hull's tolerance of it,
    which grows with the coordinates' magnitude (0.009 in unit coordinates at 1e13 over an
    extent of 4, a fifth of a small triangle): such nodes got that triangle's patch extrapolated,
    81 off data of range 5 (at 2e12, 16384 doubles across: 3.5), where ``surf(x, y)`` was right.
    Grid and call now agree to rounding, on the same NaN nodes, wherever the sites are built."""
    offset = 10.0 ** log_offset
    rng = np.random.default_rng(seed)
    u, v = rng.random((2, n)) * 4
    x, y, z = offset + u, offset + v, np.sin(u) + v
    try:
        surf = engine.reconstruct(x, y, z, estimator=estimator)
    except ValueError as exc:  # too few doubles across (check_resolution)
        assert "too coarse" in str(exc)
        return
    nodes = offset + np.arange(37) * 0.125 - 0.25  # exact, and some beyond the hull
    grid = surf.grid(nodes, nodes)
    called = surf(*np.meshgrid(nodes, nodes))
    assert np.array_equal(np.isnan(grid), np.isnan(called))
    np.testing.assert_allclose(grid, called, rtol=0, atol=1e-12 * np.nanmax(np.abs(called)))
