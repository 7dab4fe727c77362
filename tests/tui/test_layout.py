"""Where the 3-D views go in the pane: they fill it, keep their size while turning, and keep
their proportions only when asked."""

import numpy as np
import pytest

from tui.render.camera import Camera, to_box, turning_bound
from tui.render.draw import draw_scene, fit_projection
from tui.render.pipeline import scene_for

SIZES = [(80, 24), (140, 44), (240, 70)]


def fill(picture) -> tuple[float, float]:
    """Fractions of the data area's width and height the drawn picture's bounding box covers."""
    c0, r0, c1, r1 = picture.drawn_box()
    return (c1 - c0 + 1) / picture.layout.data_cols, (r1 - r0 + 1) / picture.layout.canvas_rows


@pytest.mark.parametrize("view", ["surf", "mesh", "trimesh"])
@pytest.mark.parametrize("size", SIZES)
def test_3d_views_fill_the_pane_at_matlabs_view(table1_build, view, size):
    scene = scene_for(view, table1_build)
    width, height = fill(draw_scene(scene, *size))
    binding, other = max(width, height), min(width, height)
    assert binding >= 0.85 and other >= 0.60, (width, height)


@pytest.mark.parametrize("elevation", [30.0, 60.0, -20.0, 89.0])
def test_the_fit_does_not_change_while_the_view_turns(table1_build, elevation):
    scene = scene_for("surf", table1_build)
    content = to_box(scene.faces.triangles.reshape(-1, 3), scene.bounds)
    fits = {
        (p.scale, p.vscale, p.centre)
        for p in (fit_projection(scene.bounds, Camera(az, elevation), 300, 200, (10, 10, 8, 2), content)
                  for az in np.arange(-180.0, 180.0, 7.5))
    }
    assert len(fits) == 1


@pytest.mark.parametrize("view", ["surf", "mesh", "trimesh"])
def test_nothing_drawn_leaves_the_data_area_at_any_angle(table1_build, view):
    """The canvas would clip what falls outside it: so check the projected points instead,
    the corners of the box's floor, the top of the z axis and every vertex of the scene."""
    scene = scene_for(view, table1_build)
    x0, x1, y0, y1, z0, z1 = scene.bounds
    corners = np.array([[x, y, z] for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)])
    points = np.concatenate([corners, scene.faces.triangles.reshape(-1, 3)])
    for az in np.arange(-180.0, 180.0, 22.5):
        for el in (-60.0, 0.0, 30.0, 90.0):
            picture = draw_scene(scene, 100, 36, camera=Camera(az, el))
            wpx, hpx = picture.layout.data_pixels
            p = picture.projection(points)
            left = np.argmin(p[:8:2, 0])  # the z axis stands on the leftmost floor corner
            p = np.delete(p, [k for k in range(1, 8, 2) if k != 2 * left + 1], axis=0)
            assert p[:, 0].min() >= -0.5 and p[:, 0].max() <= wpx - 0.5
            assert p[:, 1].min() >= -0.5 and p[:, 1].max() <= hpx - 0.5


def test_turning_bound_contains_every_point_at_every_azimuth():
    rng = np.random.default_rng(7)
    content = rng.uniform(-0.5, 0.5, (200, 3)) * np.array([1.0, 1.0, 0.75])
    for el in (-70.0, -5.0, 0.0, 30.0, 80.0):
        half_u, low, high = turning_bound(Camera(0.0, el), content=content)
        for az in np.arange(0.0, 360.0, 5.0):
            q = Camera(az, el).project(content)
            assert np.all(np.abs(q[:, 0]) <= half_u + 1e-12)
            assert np.all((q[:, 1] >= low - 1e-12) & (q[:, 1] <= high + 1e-12))


def test_stretched_by_default_proportions_kept_on_request(table1_build):
    scene = scene_for("mesh", table1_build)
    content = to_box(scene.lines.start, scene.bounds)
    stretched = fit_projection(scene.bounds, Camera(), 400, 100, (0, 0), content)
    kept = fit_projection(scene.bounds, Camera().with_aspect_kept(), 400, 100, (0, 0), content)
    assert stretched.scale > 1.5 * stretched.vscale  # a wide pane: stretched sideways
    assert kept.scale == kept.vscale == pytest.approx(stretched.vscale)
    width, height = fill(draw_scene(scene, 200, 30, camera=Camera().with_aspect_kept()))
    assert height > 0.75 and width < 0.6  # the box keeps its shape, the pane's sides stay empty
