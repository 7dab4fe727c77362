"""Vectorised rasterisation: DDA lines with clipping, depth-buffered triangles, hidden lines."""

import numpy as np
import pytest

from tui.render.raster import DepthBuffer, clip_segments, rasterize_triangles, segment_pixels


def pixels(ix, iy):
    return set(zip(ix.tolist(), iy.tolist()))


def test_horizontal_vertical_and_diagonal_segments():
    ix, iy, seg, _ = segment_pixels(
        np.array([[0.0, 0], [2, 0], [0, 0]]), np.array([[4.0, 0], [2, 3], [3, 3]]), 10, 10
    )
    assert pixels(ix[seg == 0], iy[seg == 0]) == {(0, 0), (1, 0), (2, 0), (3, 0), (4, 0)}
    assert pixels(ix[seg == 1], iy[seg == 1]) == {(2, 0), (2, 1), (2, 2), (2, 3)}
    assert pixels(ix[seg == 2], iy[seg == 2]) == {(0, 0), (1, 1), (2, 2), (3, 3)}


def test_a_line_is_gap_free_whatever_its_slope():
    rng = np.random.default_rng(3)
    a = rng.uniform(0, 50, (200, 2))
    b = rng.uniform(0, 50, (200, 2))
    ix, iy, seg, _ = segment_pixels(a, b, 50, 50)
    for k in range(200):
        px, py = ix[seg == k], iy[seg == k]
        # consecutive samples are 8-connected neighbours
        assert np.all(np.abs(np.diff(px)) <= 1) and np.all(np.abs(np.diff(py)) <= 1)


def test_segments_are_clipped_to_the_canvas():
    ix, iy, seg, _ = segment_pixels(np.array([[-100.0, 5], [20, 20]]), np.array([[100.0, 5], [30, 30]]), 10, 10)
    assert pixels(ix, iy) == {(i, 5) for i in range(10)}
    assert set(seg.tolist()) == {0}  # the second segment lies wholly outside
    keep, t0, t1 = clip_segments(np.array([[-10.0, 0]]), np.array([[10.0, 0]]), 10, 10)
    assert keep[0] and t0[0] == pytest.approx(9.5 / 20) and t1[0] == pytest.approx(19.5 / 20)


def test_segment_depth_is_interpolated():
    ix, iy, seg, d = segment_pixels(np.array([[0.0, 0]]), np.array([[4.0, 0]]), 10, 10, depth=(np.array([0.0]), np.array([8.0])))
    np.testing.assert_allclose(d, [0, 2, 4, 6, 8])


def test_nan_segments_are_skipped():
    ix, iy, seg, _ = segment_pixels(np.array([[np.nan, 0], [0, 0]]), np.array([[3.0, 0], [1, 0]]), 5, 5)
    assert set(seg.tolist()) == {1}


def test_two_triangles_sharing_an_edge_cover_the_square_without_cracks():
    # the square [0, 9]^2 split along its diagonal: every pixel centre inside is covered
    tris = np.array([[[0.0, 0], [9, 0], [9, 9]], [[0, 0], [9, 9], [0, 9]]])
    buf = rasterize_triangles(tris, np.zeros((2, 3)), 12, 12)
    assert buf.covered[:10, :10].all()
    assert not buf.covered[10:, :].any() and not buf.covered[:, 10:].any()
    assert set(np.unique(buf.face[:10, :10])) == {0, 1}


def test_the_nearer_triangle_wins_in_either_order():
    back = [[0.0, 0], [8, 0], [0, 8]]
    front = [[0.0, 0], [8, 0], [8, 8]]
    for order in ([back, front], [front, back]):
        depth = np.array([[0.0] * 3, [5.0] * 3]) if order[0] is back else np.array([[5.0] * 3, [0.0] * 3])
        buf = rasterize_triangles(np.array(order), depth, 10, 10)
        front_index = 1 if order[0] is back else 0
        # pixel (1, 6) is only in `back`; (6, 1) in both: the front one must win there
        assert buf.face[6, 1] == 1 - front_index
        assert buf.face[1, 6] == front_index
        assert buf.depth[1, 6] == 5.0


def test_depth_and_values_are_interpolated_barycentrically():
    tri = np.array([[[0.0, 0], [10, 0], [0, 10]]])
    buf = rasterize_triangles(tri, np.array([[0.0, 10, 0]]), 12, 12, values=np.array([[1.0, 1.0, 3.0]]))
    assert buf.depth[0, 5] == pytest.approx(5.0)  # halfway along the edge to vertex 1
    assert buf.value[5, 0] == pytest.approx(2.0)  # halfway to vertex 2
    assert np.isnan(buf.value[11, 11])


def test_chunked_rasterisation_matches_one_pass(monkeypatch):
    rng = np.random.default_rng(0)
    tris = rng.uniform(0, 40, (60, 3, 2))
    depth = rng.uniform(0, 1, (60, 3))
    whole = rasterize_triangles(tris, depth, 40, 40)
    import tui.render.raster as raster

    monkeypatch.setattr(raster, "CHUNK_PIXELS", 50)
    chunked = rasterize_triangles(tris, depth, 40, 40)
    np.testing.assert_array_equal(whole.face, chunked.face)
    np.testing.assert_array_equal(whole.depth, chunked.depth)


def test_degenerate_and_non_finite_triangles_are_skipped():
    tris = np.array([[[0.0, 0], [5, 5], [10, 10]], [[np.nan, 0], [5, 0], [0, 5]]])
    assert not rasterize_triangles(tris, np.zeros((2, 3)), 12, 12).covered.any()


def test_visible_hides_points_behind_the_buffer_only():
    buf = DepthBuffer.empty(4, 4)
    buf.depth[1, 1] = 10.0
    ix, iy = np.array([1, 1, 2]), np.array([1, 1, 2])
    np.testing.assert_array_equal(buf.visible(ix, iy, np.array([9.5, 5.0, -99.0]), tolerance=1.0), [True, False, True])
