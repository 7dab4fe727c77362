"""Lattices: co-circular ties are broken by the sites alone (engine.cocircular), so a shuffled
lattice gives the same surface and a tiled raster of a lattice equals the global surface."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings, strategies as st
from scipy.spatial import Delaunay

import engine
import engine.tiled as tiled
from engine.cocircular import settle_ties
from engine.triangulation import triangulate


def lattice(nx: int, ny: int, holes: int = 0, offset: float = 0.0, spacing: float = 1.0, seed: int = 0):
    """An nx × ny square lattice with ``holes`` sites removed, shifted by ``offset``, and rough
    heights (a smooth but strongly curved terrain: the two splits of a cell differ clearly)."""
    rng = np.random.default_rng(seed)
    i, j = (a.ravel().astype(float) for a in np.meshgrid(np.arange(nx), np.arange(ny)))
    keep = np.ones(len(i), dtype=bool)
    if holes:
        keep[rng.choice(len(i), min(holes, len(i) - 4), replace=False)] = False
    i, j = i[keep], j[keep]
    z = np.sin(i / 2.3) * np.cos(j / 1.7) + 0.05 * i * j
    return offset + spacing * i, 1.1 * offset + spacing * j, z


def triangle_set(tri, labels=None) -> set[tuple[int, ...]]:
    labels = np.arange(tri.npoints) if labels is None else labels
    return {tuple(sorted(labels[t])) for t in np.asarray(tri.triangles)}


def consistent_neighbours(triangles: np.ndarray, neighbors: np.ndarray) -> bool:
    """neighbors[t, i] is the triangle sharing t's edge opposite its vertex i (-1 on the hull)."""
    for k in range(3):
        rows = np.flatnonzero(neighbors[:, k] >= 0)
        edge = np.sort(triangles[rows][:, [(k + 1) % 3, (k + 2) % 3]], axis=1)
        across = triangles[neighbors[rows, k]]
        if not all(set(e) <= set(o) for e, o in zip(edge, across)):
            return False
        back = neighbors[neighbors[rows, k]]
        if not (back == rows[:, None]).any(axis=1).all():
            return False
    return True


def test_a_shuffled_lattice_gets_the_same_triangles_and_the_same_surface():
    # before: Qhull split half the cells of this lattice the other way once shuffled, and the
    # surface moved by 1e-4 of its range (bezier-c1) where it must not move at all
    x, y, z = lattice(30, 30)
    order = np.random.default_rng(0).permutation(len(x))
    a = engine.reconstruct(x, y, z, estimator="cubic")
    b = engine.reconstruct(x[order], y[order], z[order], estimator="cubic")
    assert triangle_set(a.triangulation) == triangle_set(b.triangulation, order)
    xs, ys = np.linspace(0.3, 28.7, 61), np.linspace(0.2, 28.9, 53)
    ga, gb = a.grid(xs, ys), b.grid(xs, ys)
    np.testing.assert_allclose(gb, ga, rtol=0, atol=1e-12 * np.abs(ga).max())


def test_each_tied_cell_keeps_the_diagonal_at_its_lexicographically_lowest_corner():
    x, y, _ = lattice(6, 5)
    tri = triangulate(x, y)
    for t in np.asarray(tri.triangles):
        corners = sorted(zip(x[t], y[t]))
        lowest = corners[0]
        # a lattice triangle is half a cell: its right angle is the corner both others share
        # an axis with; the diagonal joins the other two, and one of them is the cell's lowest
        # (x, then y) corner, which for a unit cell is its lower left
        cell = (np.floor(min(x[t])), np.floor(min(y[t])))
        assert lowest == cell  # every triangle holds its cell's lower-left corner
    assert tri.ntriangles == 2 * 5 * 4


@pytest.mark.parametrize("triangulator", ["qhull", "triangle"])
def test_the_flipped_triangulation_is_consistent_and_locates_points(triangulator):
    if triangulator == "triangle":
        pytest.importorskip("triangle")
    x, y, _ = lattice(12, 9, holes=15, seed=4)
    tri = triangulate(x, y, triangulator=triangulator)
    triangles, neighbors = np.asarray(tri.triangles), np.asarray(tri.neighbors)
    assert consistent_neighbours(triangles, neighbors)
    corners = tri.unit_points[triangles]
    e1, e2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    assert (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] > 0).all()  # counter-clockwise
    if triangulator == "qhull":  # scipy's own search (the locator's fall-back) walks the new triangles
        centroids = corners.mean(axis=1)
        np.testing.assert_array_equal(tri.delaunay.find_simplex(centroids), np.arange(len(triangles)))


def test_sites_in_general_position_keep_qhulls_triangles():
    rng = np.random.default_rng(5)
    points = rng.random((2000, 2))
    qhull = Delaunay(points)
    simplices, neighbors = qhull.simplices.copy(), qhull.neighbors.copy()
    assert len(settle_ties(points, points[:, 0], points[:, 1], simplices, neighbors)) == 0
    np.testing.assert_array_equal(simplices, qhull.simplices)


def test_qhull_and_triangle_agree_on_a_lattice_with_holes():
    pytest.importorskip("triangle")
    x, y, _ = lattice(15, 11, holes=20, seed=2)
    assert triangle_set(triangulate(x, y)) == triangle_set(triangulate(x, y, triangulator="triangle"))


lattices = st.builds(
    lattice, nx=st.integers(3, 14), ny=st.integers(3, 14), holes=st.integers(0, 25),
    offset=st.sampled_from([0.0, 4.5e5, 5.2e6, -1e3]), spacing=st.sampled_from([1.0, 0.5, 0.1, 3.0]),
    seed=st.integers(0, 2**16),
)


@pytest.mark.filterwarnings("ignore::engine.validation.FewSitesWarning")  # a 2 x 3 lattice is drawn
@settings(max_examples=25, deadline=None)
@given(data=lattices, shuffle=st.integers(0, 2**16))
@example(data=lattice(20, 20), shuffle=0)  # before: half the cells split differently
@example(data=lattice(9, 7, holes=12, offset=5.2e6, spacing=0.1, seed=3), shuffle=1)
def test_any_order_of_a_lattice_gives_the_same_surface(data, shuffle):
    x, y, z = data
    order = np.random.default_rng(shuffle).permutation(len(x))
    try:
        a = engine.reconstruct(x, y, z, estimator="cubic", scheme="clough-tocher")
    except ValueError:  # holes left the sites collinear: nothing to compare
        return
    b = engine.reconstruct(x[order], y[order], z[order], estimator="cubic", scheme="clough-tocher")
    assert triangle_set(a.triangulation) == triangle_set(b.triangulation, order)
    xmin, xmax, ymin, ymax = a.bounds
    xs, ys = np.linspace(xmin, xmax, 37), np.linspace(ymin, ymax, 29)
    ga, gb = a.grid(xs, ys), b.grid(xs, ys)
    np.testing.assert_array_equal(np.isnan(ga), np.isnan(gb))
    np.testing.assert_allclose(gb, ga, rtol=0, atol=1e-10 * np.nanmax(np.abs(ga)))


@settings(max_examples=6, deadline=None)
@given(data=lattices, tile=st.sampled_from([3, 5, 8]), scheme=st.sampled_from(["bezier-c1", "clough-tocher"]))
@example(data=lattice(14, 14, spacing=0.5), tile=5, scheme="bezier-c1")  # before: 8e-5 apart
def test_a_tiled_lattice_equals_the_global_surface(data, tile, scheme):
    x, y, z = data
    try:
        surf = engine.reconstruct(x, y, z, estimator="cubic", scheme=scheme)
    except ValueError:
        return
    xmin, xmax, ymin, ymax = surf.bounds
    cell = (xmax - xmin) / 17  # nodes fall on lattice lines and inside cells alike
    dem = tiled.grid((x, y, z), cell=cell, tile=tile, estimator="cubic", scheme=scheme)
    reference = surf.grid(dem.x.values, dem.y.values)
    values = dem.values
    np.testing.assert_array_equal(np.isnan(values), np.isnan(reference))
    scale = np.nanmax(np.abs(reference))
    np.testing.assert_allclose(values, reference, rtol=0, atol=1e-9 * scale)
