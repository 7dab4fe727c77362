"""The closed convex hull evaluates everywhere, at any coordinate offset (issue 10, §1).

A point within a few rounding errors of the hull belongs to it (engine.locate.HULL_ULPS);
a point clearly outside gets ``fill_value``.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, note, settings
from hypothesis import strategies as st

import engine
from engine.locate import hull_tolerance
from engine.locate import HULL_ULPS

OFFSETS = [(0.0, 0.0), (4.5e5, 5.2e6), (1e9, 1e9)]


def _hull_edges(surf):
    tri = surf.triangulation
    t, k = np.nonzero(np.asarray(tri.neighbors) < 0)
    triangles = np.asarray(tri.triangles)
    return triangles[t, (k + 1) % 3], triangles[t, (k + 2) % 3]


def _interior_edges(surf):
    tri = surf.triangulation
    triangles, neighbors = np.asarray(tri.triangles), np.asarray(tri.neighbors)
    t, k = np.nonzero(neighbors >= 0)
    return triangles[t, (k + 1) % 3], triangles[t, (k + 2) % 3]


def _data(seed: int, n: int, offset, extent: float):
    rng = np.random.default_rng(seed)
    u, v = rng.random(n), rng.random(n)
    x = offset[0] + extent * u
    y = offset[1] + extent * v
    return x, y, np.sin(3 * u) + v * v  # z of the unit coordinates: the same surface at any offset


def _relative_resolution(offset, extent) -> float:
    """How many rounding errors of the coordinates fit across the data's extent."""
    return extent / np.spacing(max(abs(offset[0]), abs(offset[1]), extent))


@settings(deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(3, 80),
    offset=st.sampled_from(OFFSETS),
    log_extent=st.floats(-6, 6),
    scheme=st.sampled_from(["bezier-c1", "clough-tocher"]),
)
def test_sites_hull_edges_edge_midpoints_and_centroids_are_finite(seed, n, offset, log_extent, scheme):
    extent = 10.0**log_extent
    x, y, z = _data(seed, n, offset, extent)
    if _relative_resolution(offset, extent) < 1e6:
        # fewer than a million representable steps across the data (1e9 with an extent of
        # 1e-3): the sites are quantised, often collinear; §2 tests those data sets
        return
    note(f"offset={offset} extent={extent:g} n={n}")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.simplefilter("ignore", engine.FewSitesWarning)  # n = 6 is drawn: a warning, not a defect
        try:
            surf = engine.reconstruct(x, y, z, scheme=scheme)
        except ValueError as exc:  # random sites may be collinear or coincide: said so, not NaN
            assert any(word in str(exc) for word in ("collinear", "coincide", "duplicate", "at least 3")), exc
            return
        sx, sy = np.asarray(surf.x), np.asarray(surf.y)
        rng = np.random.default_rng(seed + 1)
        a, b = _hull_edges(surf)
        t = np.concatenate([rng.random((len(a), 7)), np.full((len(a), 1), 0.5)], axis=1)
        hx = (1 - t) * sx[a][:, None] + t * sx[b][:, None]
        hy = (1 - t) * sy[a][:, None] + t * sy[b][:, None]
        ia, ib = _interior_edges(surf)
        triangles = np.asarray(surf.triangulation.triangles)
        px = np.concatenate([sx, hx.ravel(), (sx[ia] + sx[ib]) / 2, sx[triangles].mean(axis=1)])
        py = np.concatenate([sy, hy.ravel(), (sy[ia] + sy[ib]) / 2, sy[triangles].mean(axis=1)])
        values = surf(px, py)
        gx, gy = surf.gradient(px, py)
        assert np.isfinite(values).all(), f"{int(np.sum(~np.isfinite(values)))} of {len(px)} points are not finite"
        assert np.isfinite(gx).all() and np.isfinite(gy).all()
        np.testing.assert_allclose(values[: len(sx)], surf.z, rtol=1e-8, atol=1e-8 * np.abs(surf.z).max())

        # clearly outside: a thousandth of the extent beyond a hull edge's midpoint, outwards
        mx, my = (sx[a] + sx[b]) / 2, (sy[a] + sy[b]) / 2
        nx, ny = sy[b] - sy[a], -(sx[b] - sx[a])  # the hull is counter-clockwise: this points out
        length = np.hypot(nx, ny)
        ok = length > 0
        out_x = mx[ok] + 1e-3 * extent * nx[ok] / length[ok]
        out_y = my[ok] + 1e-3 * extent * ny[ok] / length[ok]
        assert np.isnan(surf(out_x, out_y)).all()

        # grid and __call__ agree on which nodes are outside
        xs = np.linspace(sx.min(), sx.max(), 23)
        ys = np.linspace(sy.min(), sy.max(), 19)
        grid = surf.grid(xs, ys)
        gx_nodes, gy_nodes = np.meshgrid(xs, ys)
        called = surf(gx_nodes, gy_nodes)
        np.testing.assert_array_equal(np.isnan(grid), np.isnan(called))


@pytest.mark.parametrize("offset", OFFSETS[:2] + [(1e3, 1e3)])
def test_points_on_hull_edges_at_real_coordinates(offset):
    """Regression: ~2 % of the points (1 - t)·P[a] + t·P[b] on hull edges were NaN at UTM offsets."""
    extent = 1e-3 if offset == (1e3, 1e3) else 1000.0
    x, y, z = _data(3, 2000, offset, extent)
    surf = engine.reconstruct(x, y, z)
    a, b = _hull_edges(surf)
    t = np.random.default_rng(4).random((len(a), 50))
    sx, sy = np.asarray(surf.x), np.asarray(surf.y)
    hx = (1 - t) * sx[a][:, None] + t * sx[b][:, None]
    hy = (1 - t) * sy[a][:, None] + t * sy[b][:, None]
    assert np.isfinite(surf(hx, hy)).all()
    assert all(np.isfinite(g).all() for g in surf.gradient(hx, hy))


def test_the_tolerance_is_a_few_rounding_errors_and_fill_value_is_used_beyond_it():
    x, y, z = _data(5, 200, OFFSETS[1], 1000.0)
    surf = engine.reconstruct(x, y, z, fill_value=-1.0)
    a, b = _hull_edges(surf)
    sx, sy = np.asarray(surf.x), np.asarray(surf.y)
    mx, my = (sx[a] + sx[b]) / 2, (sy[a] + sy[b]) / 2
    nx, ny = sy[b] - sy[a], -(sx[b] - sx[a])
    length = np.hypot(nx, ny)
    rounding = np.spacing(5.2e6)
    inside = surf(mx + rounding * nx / length, my + rounding * ny / length)  # one rounding error out
    beyond = surf(mx + 1e4 * HULL_ULPS * rounding * nx / length, my + 1e4 * HULL_ULPS * rounding * ny / length)
    assert np.isfinite(inside).all() and (inside != -1.0).all()
    assert (beyond == -1.0).all()
    # gradients are not filled: there is no surface outside to differentiate
    assert np.isnan(surf.gradient(mx + 1.0 * nx / length, my + 1.0 * ny / length)[0]).all()
    assert (surf.grid([sx.min() - 10.0], [sy.min() - 10.0]) == -1.0).all()


def test_a_nan_query_is_outside_without_a_runtime_warning():
    x, y, z = _data(1, 50, OFFSETS[0], 1.0)
    surf = engine.reconstruct(x, y, z)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert np.isnan(surf([np.nan, 0.5], [0.5, np.nan])).all()


def _boundary_edges(surf):
    """Edges with no triangle across them (the outside and the holes of a given mesh)."""
    tri = surf.triangulation
    t, k = np.nonzero(np.asarray(tri.neighbors) < 0)
    triangles = np.asarray(tri.triangles)
    return triangles[t, (k + 1) % 3], triangles[t, (k + 2) % 3]


@settings(deadline=None, max_examples=40, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(12, 80),
    offset=st.sampled_from(OFFSETS),
    log_extent=st.floats(-3, 4),
    holes=st.integers(0, 3),
    scheme=st.sampled_from(["bezier", "bezier-c1", "clough-tocher"]),
)
# the fuzz profile: both holes took a hull corner's only triangles, which given meshes now refuse
@example(seed=809, n=12, offset=(0.0, 0.0), log_extent=0.0, holes=2, scheme="bezier")
def test_a_given_mesh_with_holes_is_closed_at_real_coordinates(seed, n, offset, log_extent, holes, scheme):
    """Regression: with ``triangles=`` (or a scipy ``Delaunay`` as points), half of the points
    ``(1 - t)·P[a] + t·P[b]`` on boundary edges evaluated to NaN at UTM offsets: the given mesh's
    locator had only a barycentric tolerance, none for the rounding of the coordinates."""
    from scipy.spatial import Delaunay

    extent = 10.0**log_extent
    x, y, z = _data(seed, n, offset, extent)
    rng = np.random.default_rng(seed + 1)
    unit = np.column_stack([(x - offset[0]) / extent, (y - offset[1]) / extent])
    triangles = Delaunay(unit).simplices
    keep = np.ones(len(triangles), dtype=bool)
    uses = np.bincount(triangles.ravel(), minlength=n)
    for t in rng.permutation(len(triangles)):  # holes that leave every site a triangle (else refused)
        if (~keep).sum() >= min(holes, len(triangles) - 1):
            break
        if uses[triangles[t]].min() > 1:
            keep[t] = False
            uses[triangles[t]] -= 1
    note(f"offset={offset} extent={extent:g} n={n} holes={holes}")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            surf = engine.reconstruct(x, y, z, triangles=triangles[keep], scheme=scheme, estimator="cubic")
        except ValueError as exc:  # the rounding at 1e9 may fold a thin triangle: said so
            assert "overlap" in str(exc) or "flat" in str(exc), exc
            return
        sx, sy = np.asarray(surf.x), np.asarray(surf.y)
        a, b = _boundary_edges(surf)
        t = np.concatenate([rng.random((len(a), 7)), np.full((len(a), 1), 0.5)], axis=1)
        hx = (1 - t) * sx[a][:, None] + t * sx[b][:, None]
        hy = (1 - t) * sy[a][:, None] + t * sy[b][:, None]
        used = np.unique(surf.triangulation.triangles[~np.asarray(surf.triangulation.flat)])
        values = surf(np.concatenate([sx[used], hx.ravel()]), np.concatenate([sy[used], hy.ravel()]))
        gx, gy = surf.gradient(hx, hy)
        assert np.isfinite(values).all(), f"{int(np.sum(~np.isfinite(values)))} of {len(values)} points are NaN"
        assert np.isfinite(gx).all() and np.isfinite(gy).all()
        np.testing.assert_allclose(values[: len(used)], surf.z[used], rtol=1e-8, atol=1e-8 * np.abs(surf.z).max())
        # the removed triangles' centroids are in a hole (or outside): NaN, by __call__ and grid;
        # unless the hole is a sliver whose centroid lies within the hull tolerance of its edges
        # (at offset / extent ~ 1e11 that is ~1e-3 of the extent), where it belongs to a neighbour
        gone = triangles[~keep]
        tolerance = hull_tolerance(surf.triangulation) * float(np.max(surf.triangulation.normalization.scale))
        corners = np.stack([sx[gone], sy[gone]], axis=-1)  # (holes, 3, 2)
        edges = np.roll(corners, -1, axis=1) - corners
        area2 = np.abs(edges[:, 0, 0] * edges[:, 2, 1] - edges[:, 0, 1] * edges[:, 2, 0])  # twice the area
        clear = area2 / np.linalg.norm(edges, axis=2).max(axis=1) / 3 > 4 * tolerance  # centroid to its nearest edge
        if clear.any():
            assert np.isnan(surf(sx[gone[clear]].mean(axis=1), sy[gone[clear]].mean(axis=1))).all()
        xs = np.linspace(sx.min(), sx.max(), 23)
        ys = np.linspace(sy.min(), sy.max(), 19)
        gx_nodes, gy_nodes = np.meshgrid(xs, ys)
        np.testing.assert_array_equal(np.isnan(surf.grid(xs, ys)), np.isnan(surf(gx_nodes, gy_nodes)))


def test_a_scipy_delaunay_at_utm_coordinates_evaluates_on_its_hull_edges():
    """The same through scipy's convention, a ``Delaunay`` as the points."""
    from scipy.spatial import Delaunay

    x, y, z = _data(7, 300, OFFSETS[1], 1000.0)
    surf = engine.reconstruct(Delaunay(np.column_stack([x, y])), z, estimator="cubic")
    a, b = _boundary_edges(surf)
    t = np.random.default_rng(8).random((len(a), 20))
    hx = (1 - t) * x[a][:, None] + t * x[b][:, None]
    hy = (1 - t) * y[a][:, None] + t * y[b][:, None]
    assert np.isfinite(surf(hx, hy)).all()
    assert np.isfinite(surf.grid(np.linspace(x.min(), x.max(), 40), np.linspace(y.min(), y.max(), 40))).sum() > 0
