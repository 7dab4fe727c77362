"""The optional Triangle backend: Qhull's triangles (up to co-circular ties), the same surface."""

from __future__ import annotations

import numpy as np
import pytest

import engine
import engine.tiled as tiled
from engine.triangulation import CoincidentSitesError, triangulate
from scale_data import clustered_points, random_points

pytest.importorskip("triangle")


def triangle_set(tri) -> set[tuple[int, int, int]]:
    return set(map(tuple, np.sort(tri.triangles, axis=1)))


@pytest.mark.parametrize("make", [random_points, clustered_points])
def test_triangle_gives_qhulls_triangles_and_adjacency(make):
    x, y, _ = make(3000, seed=4)
    qhull, shewchuk = triangulate(x, y), triangulate(x, y, triangulator="triangle")
    assert triangle_set(qhull) == triangle_set(shewchuk)
    t, n = shewchuk.triangles, shewchuk.neighbors
    points = shewchuk.unit_points[t]
    b, c = points[:, 1] - points[:, 0], points[:, 2] - points[:, 0]
    area = b[:, 0] * c[:, 1] - b[:, 1] * c[:, 0]
    assert (area > 0).all()  # counter-clockwise, as scipy's
    for k in range(3):  # neighbour k shares the edge opposite corner k
        rows = np.flatnonzero(n[:, k] >= 0)
        edge = np.sort(t[rows][:, [(k + 1) % 3, (k + 2) % 3]], axis=1)
        other = np.sort(t[n[rows, k]], axis=1)
        assert all(set(e) <= set(o) for e, o in zip(edge, other))
    assert (n < 0).sum() == (qhull.neighbors < 0).sum()  # the same hull edges
    iq, jq = qhull.vertex_neighbors
    it, jt = shewchuk.vertex_neighbors
    assert all(set(jq[iq[i]:iq[i + 1]]) == set(jt[it[i]:it[i + 1]]) for i in range(0, len(x), 97))


def test_on_a_lattice_the_two_split_co_circular_squares_as_they_like_but_interpolate_alike():
    g = np.arange(8.0)
    x, y = (a.ravel() for a in np.meshgrid(g, g))
    z = 0.5 * x + 0.25 * y + 1  # a plane: every split gives the same surface
    xs = ys = np.linspace(0.1, 6.9, 23)
    a = engine.reconstruct(x, y, z).grid(xs, ys)
    b = engine.reconstruct(x, y, z, triangulator="triangle").grid(xs, ys)
    np.testing.assert_allclose(a, b, rtol=1e-12)


@pytest.mark.parametrize("scheme", ["bezier-c1", "clough-tocher"])
def test_reconstruct_with_triangle_equals_reconstruct_with_qhull(scheme):
    x, y, z = random_points(6000, seed=7)  # above the size where the estimate overlaps Qhull
    xs = ys = np.linspace(0.01, 0.99, 40)
    a = engine.reconstruct(x, y, z, scheme=scheme).grid(xs, ys)
    b = engine.reconstruct(x, y, z, scheme=scheme, triangulator="triangle").grid(xs, ys)
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


def test_tiles_with_triangle_equal_the_global_triangle_surface():
    x, y, z = random_points(800, seed=8)
    dem = tiled.grid((x, y, z), cell=0.03, tile=7, triangulator="triangle")
    reference = engine.reconstruct(x, y, z, triangulator="triangle").grid(dem.x.values, dem.y.values)
    np.testing.assert_allclose(dem.values, reference, rtol=1e-9)


def test_duplicates_and_collinear_sites_are_reported_as_with_qhull():
    x, y, z = random_points(50, seed=9)
    with pytest.raises(CoincidentSitesError, match="coincide"):
        triangulate(np.append(x, x[0]), np.append(y, y[0]), triangulator="triangle")
    with pytest.warns(UserWarning, match="merged 1 duplicate"):
        merged = engine.reconstruct(np.append(x, x[0]), np.append(y, y[0]), np.append(z, z[0]),
                                    triangulator="triangle")
    assert merged.triangulation.npoints == 50
    t = np.linspace(0, 1, 10)
    with pytest.raises(ValueError, match="collinear"):
        triangulate(t, t, triangulator="triangle")
    with pytest.raises(ValueError, match="unknown triangulator"):
        engine.reconstruct(x, y, z, triangulator="delaunator")
