"""Sites on a straight stretch of the hull (a rotated grid's edges, collinear Halton sites) are
collinear only up to the rounding of their coordinates, and Qhull joins three of them into a
triangle of rounding height. The engine drops or flips such triangles
(engine.triangulation._without_flat_triangles): the sites are accepted, as scipy's and
matplotlib's interpolators accept them, and the surface keeps its quadratic precision.

Before: 21 of 216 rotated lattices at offsets 0 and 5e5 were refused ("collinear to within
rounding ... flat triangle"), and at UTM offsets the accepted ones missed a quadratic by up to
2e-4 of its range (gradients at the hull sites off by 2e-3): the sliver's patch and, through the
C1 cross-boundary directions, its neighbours' were built from rounding."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from scipy.interpolate import CloughTocher2DInterpolator

import engine
from engine.triangulation import hull_tolerance


def rotated_lattice(side: int, angle: float, offset: float, spacing: float = 1.0):
    """A side × side lattice turned by ``angle`` and moved to ``offset``: (x, y, X, Y) with X, Y
    the lattice's own coordinates."""
    g = np.arange(side, dtype=float) * spacing
    X, Y = (a.ravel() for a in np.meshgrid(g, g))
    c, s = np.cos(angle), np.sin(angle)
    return offset + c * X - s * Y, offset + s * X + c * Y, X, Y


def quadratic(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    return 0.1 * X * X - 0.05 * X * Y + 0.3 * Y + 1.0


def test_collinear_halton_sites_on_the_hull_are_accepted():
    x, y = engine.datasets.halton(63, seed=68)  # sites 4, 28 and 40: collinear, on the hull
    surf = engine.reconstruct(x, y, x * y)
    used = np.zeros(len(x), dtype=bool)
    used[surf.triangulation.triangles.ravel()] = True
    assert used.all()
    np.testing.assert_allclose(surf(x, y), x * y, rtol=0, atol=1e-14)


@pytest.mark.parametrize("angle", [0.3, 1.1045454545454545])
def test_a_rotated_lattice_at_an_offset_is_accepted_like_scipy_does(angle):
    x, y, X, Y = rotated_lattice(31, angle, 1e4)
    z = quadratic(X, Y)
    surf = engine.reconstruct(x, y, z, estimator="cubic")  # was: "sites ... collinear to within rounding"
    ct = CloughTocher2DInterpolator(np.column_stack([x, y]), z)
    inner = np.random.default_rng(1).uniform(1, 29, (400, 2))
    c, s = np.cos(angle), np.sin(angle)
    qx, qy = 1e4 + c * inner[:, 0] - s * inner[:, 1], 1e4 + s * inner[:, 0] + c * inner[:, 1]
    assert np.isfinite(ct(qx, qy)).all()  # scipy takes the same sites
    np.testing.assert_allclose(surf(qx, qy), quadratic(inner[:, 0], inner[:, 1]), rtol=0, atol=1e-9 * np.abs(z).max())


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(side=st.integers(4, 22), angle=st.floats(0.0, np.pi / 2), offset=st.sampled_from([0.0, 1e4, 5e5, 5.2e6]),
       spacing=st.sampled_from([0.01, 1.0, 30.0]), estimator=st.sampled_from(["auto", "cubic", "renka", "lsq"]))
@example(side=19, angle=1.1045454545454545, offset=5e5, spacing=1.0, estimator="cubic")  # gradient 2e-3 off
@example(side=22, angle=0.05, offset=5e5, spacing=1.0, estimator="auto")  # refused before: a flat triangle inside the hull
def test_rotated_lattices_keep_every_site_and_their_quadratic_precision(side, angle, offset, spacing, estimator):
    check_rotated_lattice(side, angle, offset, spacing, estimator, "qhull")


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(side=st.integers(4, 22), angle=st.floats(0.0, np.pi / 2), offset=st.sampled_from([0.0, 1e4, 5e5, 5.2e6]),
       spacing=st.sampled_from([0.01, 1.0, 30.0]), estimator=st.sampled_from(["auto", "cubic", "renka", "lsq"]))
# Triangle's flat hull triangles were kept: errors of 1.2e-2 of the range on a quadratic, and
# bezier-c1 (the default) failed with "RuntimeWarning: divide by zero" reported as a plugin error
@example(side=4, angle=0.02596154917881833, offset=0.0, spacing=30.0, estimator="cubic")
@example(side=11, angle=0.19522371420754953, offset=0.0, spacing=0.01, estimator="cubic")
@example(side=17, angle=0.8539241397477932, offset=5e5, spacing=30.0, estimator="cubic")
def test_rotated_lattices_triangulated_by_triangle_get_the_same_repair(side, angle, offset, spacing, estimator):
    """Regression: the flat triangles of rounding height along a rotated lattice's edges were
    dropped or flipped for Qhull only (``triangulator="triangle"`` kept them)."""
    pytest.importorskip("triangle")
    check_rotated_lattice(side, angle, offset, spacing, estimator, "triangle")


def check_rotated_lattice(side, angle, offset, spacing, estimator, triangulator):
    """Every site kept, no triangle of rounding height, quadratic precision inside and on the hull."""
    x, y, X, Y = rotated_lattice(side, angle, offset, spacing)
    z = quadratic(X / spacing, Y / spacing)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        surf = engine.reconstruct(x, y, z, estimator=estimator, triangulator=triangulator)
    tri = surf.triangulation
    used = np.zeros(len(x), dtype=bool)
    used[tri.triangles.ravel()] = True
    assert used.all(), "a site lost its triangles"
    corners = tri.unit_points[tri.triangles]
    e1, e2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    doubled = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    longest = np.max([np.sum(e * e, axis=1) for e in (e1, e2, corners[:, 2] - corners[:, 1])], axis=0)
    assert np.all(doubled > 0), "a triangle is not counter-clockwise"
    assert np.all(doubled / np.sqrt(longest) > hull_tolerance(tri)), "a triangle of rounding height is left"
    size = np.abs(z).max()
    np.testing.assert_allclose(surf(x, y), z, rtol=0, atol=1e-12 * size)
    # inside and on the hull's edges (lattice coordinates 0 and side - 1)
    inner = np.random.default_rng(side).uniform(0, side - 1, (300, 2))
    inner[:60, 0], inner[60:120, 1] = 0.0, side - 1.0
    c, s = np.cos(angle), np.sin(angle)
    qx = offset + spacing * (c * inner[:, 0] - s * inner[:, 1])
    qy = offset + spacing * (s * inner[:, 0] + c * inner[:, 1])
    values = surf(qx, qy)
    assert np.isfinite(values).all()
    # the queries themselves are known to an ulp of the offset: that, times the slope, is the slack
    position = 4 * np.spacing(max(offset, spacing * side)) / spacing
    np.testing.assert_allclose(values, quadratic(inner[:, 0], inner[:, 1]), rtol=0, atol=(1e-9 + 10 * side * position) * size)
