"""The orthographic camera: MATLAB's view convention, rotation, zoom, the plot box."""

import numpy as np
import pytest

from tui.render.camera import BOX_ASPECT, Camera, box_corners, to_box


def test_default_view_is_matlabs():
    cam = Camera()
    assert (cam.azimuth, cam.elevation, cam.zoom) == (-37.5, 30.0, 1.0)


def test_matrix_equals_matlab_viewmtx_at_default_view():
    # MATLAB: T = viewmtx(-37.5, 30); T(1:3, 1:3)
    a, e = np.radians(-37.5), np.radians(30.0)
    expected = np.array(
        [
            [np.cos(a), np.sin(a), 0],
            [-np.sin(e) * np.sin(a), np.sin(e) * np.cos(a), np.cos(e)],
            [np.cos(e) * np.sin(a), -np.cos(e) * np.cos(a), np.sin(e)],
        ]
    )
    np.testing.assert_allclose(Camera().matrix(), expected)
    np.testing.assert_allclose(Camera().matrix()[0], [0.79335334, -0.60876143, 0.0], atol=1e-8)


@pytest.mark.parametrize("az, el", [(-37.5, 30), (0, 0), (90, 45), (180, -30), (12.3, 89)])
def test_matrix_is_a_rotation(az, el):
    m = Camera(az, el).matrix()
    np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(m) == pytest.approx(1.0)


def test_front_view_looks_along_plus_y():
    # az = 0, el = 0: x to the right, z up, the viewer at negative y
    p = Camera(0, 0).project(np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0], [0, 1, 0]]))
    np.testing.assert_allclose(p[0], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(p[1], [0, 1, 0], atol=1e-12)
    assert p[2, 2] > p[3, 2]  # the point at negative y is nearer


def test_top_view_is_the_plan():
    # el = 90: looking down, x right, y up, z towards the viewer
    p = Camera(0, 90).project(np.array([[1.0, 0, 0], [0, 1, 0], [0, 0, 1]]))
    np.testing.assert_allclose(p, np.eye(3), atol=1e-12)


def test_default_view_puts_the_min_corner_nearest_and_at_the_bottom():
    corners = box_corners()
    floor = corners[corners[:, 2] < 0]
    projected = Camera().project(floor)
    nearest = np.argmax(projected[:, 2])
    np.testing.assert_allclose(floor[nearest, :2], [-0.5, -0.5])
    assert np.argmin(projected[:, 1]) == nearest


def test_rotation_wraps_azimuth_and_clamps_elevation():
    cam = Camera(170, 80).rotated(20, 30)
    assert cam.azimuth == pytest.approx(-170)
    assert cam.elevation == 90
    assert Camera(-170, -80).rotated(-20, -30) == Camera(170, -90)
    assert Camera().rotated(7.5, 0).rotated(-7.5, 0) == Camera()


def test_zoom_multiplies_within_limits():
    assert Camera().zoomed(2).zoomed(2).zoom == 4
    assert Camera().zoomed(100).zoom == 8
    assert Camera().zoomed(0.001).zoom == 0.25


def test_to_box_maps_bounds_onto_the_aspect_box_and_flat_axes_to_zero():
    pts = np.array([[10.0, -2.0, 5.0], [20.0, 2.0, 5.0], [15.0, 0.0, 5.0]])
    box = to_box(pts, (10, 20, -2, 2, 5, 5))
    half = np.array(BOX_ASPECT) / 2
    np.testing.assert_allclose(box[0], [-half[0], -half[1], 0])
    np.testing.assert_allclose(box[1], [half[0], half[1], 0])
    np.testing.assert_allclose(box[2], [0, 0, 0])


def test_the_zoom_keys_step_through_levels_written_exactly_and_come_back():
    # the + key's zoom after 3 presses was 1.953125, written '1.95' in the border (not the
    # factor `bezsurf plot --zoom` redraws); after 10 presses in (8, clipped) 10 out left 0.859
    from tui.render.camera import ZOOM_LEVELS

    top = len(ZOOM_LEVELS) - 1
    for presses in range(1, len(ZOOM_LEVELS) + 3):
        cam = Camera()
        seen = []
        for _ in range(presses):
            cam = cam.zoom_stepped(1)
            seen.append(cam.zoom)
        assert all(float(f"{z:.3g}") == z for z in seen)
        highest = min(ZOOM_LEVELS.index(1.0) + presses, top)
        assert cam.zoom == ZOOM_LEVELS[highest]
        for _ in range(presses):
            cam = cam.zoom_stepped(-1)
        # back to 1 unless the presses in went past the top (the keys stop there)
        assert cam.zoom == ZOOM_LEVELS[max(highest - presses, 0)]
        assert cam.zoom == 1.0 or highest == top
    assert ZOOM_LEVELS[0] == 0.25 and ZOOM_LEVELS[-1] == 8.0
    assert all(1.05 < b / a < 1.35 for a, b in zip(ZOOM_LEVELS, ZOOM_LEVELS[1:]))


@pytest.mark.parametrize("zoom, up, down", [(1.0625, 1.25, 1.0), (8.0, 8.0, 7.45), (0.25, 0.328, 0.25),
                                            (1.25, 1.56, 1.0), (7.5, 8.0, 7.45)])
def test_a_zoom_between_levels_steps_to_the_next_level_each_way(zoom, up, down):
    assert Camera(zoom=zoom).zoom_stepped(1).zoom == up
    assert Camera(zoom=zoom).zoom_stepped(-1).zoom == down
