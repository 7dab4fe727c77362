"""Point location: the walk and the grid scan find a triangle that really contains the point."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, example, given, note, settings
from hypothesis import strategies as st

import engine
from engine.locate import EPS, Locator, barycentric
from engine.triangulation import triangulate


def test_barycentric_coordinates_follow_cramers_rule():
    corners = np.array([[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]])
    b = barycentric(np.array([0.2]), np.array([0.3]), corners)
    np.testing.assert_allclose(b, [[0.5, 0.2, 0.3]])


def test_walk_agrees_with_qhull_on_random_queries():
    x, y = engine.datasets.uniform(2000, seed=1)
    tri = engine.reconstruct(x, y, x).triangulation
    locator = Locator(tri)
    rng = np.random.default_rng(0)
    q = rng.uniform(-0.2, 1.2, size=(20000, 2))
    simplex, bary = locator.locate(q[:, 0], q[:, 1])
    reference = tri.delaunay.find_simplex(q)
    assert np.array_equal(simplex < 0, reference < 0)
    inside = simplex >= 0
    assert (bary[inside] >= -1e-10).all()
    np.testing.assert_allclose(np.einsum("mk,mkd->md", bary[inside], tri.unit_points[tri.triangles[simplex[inside]]]), q[inside], atol=1e-12)


def test_grid_scan_finds_every_inside_node():
    x, y = engine.datasets.halton(500, seed=2)
    tri = engine.reconstruct(x, y, x).triangulation
    xs, ys = np.linspace(-0.6, 0.6, 91), np.linspace(-0.6, 0.6, 77)
    simplex, bary = Locator(tri).locate_grid(xs, ys)
    X, Y = np.meshgrid(xs, ys)
    reference = tri.delaunay.find_simplex(np.column_stack([X.ravel(), Y.ravel()]))
    assert np.array_equal(simplex < 0, reference < 0)
    assert (bary[simplex >= 0] >= -1e-10).all()


def test_grid_scan_chunks_are_grouped_by_triangle_with_cramers_coordinates(monkeypatch):
    import engine.locate

    monkeypatch.setattr(engine.locate, "NODE_CHUNK", 500)  # many chunks, split inside batches
    x, y = engine.datasets.halton(800, seed=5)
    tri = engine.reconstruct(x, y, x).triangulation
    xs = -0.6 + 1.2 * (np.geomspace(1, 10, 83) - 1) / 9  # uneven: the binary-search path
    ys = np.linspace(-0.55, 0.55, 71)
    chunks = list(Locator(tri).scan_grid(xs, ys))
    assert len(chunks) > 5
    triangles = np.concatenate([simplex for _, simplex, _ in chunks])
    assert all(len(nodes) <= 500 for nodes, _, _ in chunks)
    assert np.all(np.diff(triangles) >= 0)  # triangle order, each triangle's nodes consecutive
    nodes = np.concatenate([n for n, _, _ in chunks])
    bary = np.concatenate([b for _, _, b in chunks])
    px, py = xs[nodes % len(xs)], ys[nodes // len(xs)]
    expected = barycentric(px, py, tri.unit_points[tri.triangles[triangles]])
    np.testing.assert_allclose(bary, expected, rtol=0, atol=1e-12)
    X, Y = np.meshgrid(xs, ys)
    inside = np.flatnonzero(tri.delaunay.find_simplex(np.column_stack([X.ravel(), Y.ravel()])) >= 0)
    np.testing.assert_array_equal(np.unique(nodes), inside)


@settings(deadline=None, max_examples=60, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(8, 60), offset=st.sampled_from([5.2e6, 1e9]),
       doubles_off=st.floats(2, 64))
@example(seed=0, n=23, offset=1e9, doubles_off=8.4)  # test_degenerate's regression: sites 10 and 12 snapped
def test_points_inside_a_mesh_with_dropped_hull_triangles_are_found_in_their_triangle(seed, n, offset, doubles_off):
    """Sites a few doubles off a line at a large offset: the repair drops hull triangles of
    rounding height, so the mesh is not convex and a walk can meet its boundary at a notch.
    Every site, and the centroid of every triangle, is still located in a triangle that holds it
    (not snapped to the notch's edge, where thin patches are far off the data)."""
    rng = np.random.default_rng(seed)
    u = rng.random(n)
    width = doubles_off * float(np.spacing(offset)) / 10
    x, y = offset + 10 * u, offset + 10 * (0.3 * u + width * rng.standard_normal(n))
    try:
        tri = triangulate(x, y)
    except ValueError as exc:  # sites on a line to rounding: refused, and said so
        assert "collinear" in str(exc)
        return
    note(f"{tri.ntriangles} triangles")
    corners = tri.unit_points[tri.triangles]
    queries = np.concatenate([tri.unit_points, corners.mean(axis=1)])
    simplex, _ = Locator(tri).locate(queries[:, 0], queries[:, 1])
    assert (simplex >= 0).all(), "a point of the mesh located outside it"
    held = barycentric(queries[:, 0], queries[:, 1], corners[simplex]).min(axis=1)
    assert held.min() >= -EPS, f"{int(np.sum(held < -EPS))} points taken by a triangle that does not hold them"
