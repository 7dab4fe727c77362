"""surf lit with the surface's exact normals (Phong shading from a headlight), the lighting
switch, and the grid that follows the pane."""

import numpy as np
import pytest

from tui.render.camera import Camera
from tui.render.colormap import parula
from tui.render.draw import LIGHT, _vertex_normals, draw_scene, phong
from tui.render.pipeline import axis2_scene
from tui.render.views import auto_grid, surf_view


def test_phong_is_brightest_head_on_ambient_at_grazing_light_and_two_sided():
    base = np.array([[0.5, 0.5, 0.5]])
    head_on = phong(base, LIGHT[None])
    side = np.cross(LIGHT, [0.0, 1.0, 0.0])
    grazing = phong(base, side[None])
    behind = phong(base, -LIGHT[None])
    assert head_on.sum() > phong(base, (LIGHT + side)[None]).sum() > grazing.sum()
    np.testing.assert_allclose(grazing, 0.35 * base, atol=1e-12)  # ambient only
    np.testing.assert_allclose(behind, head_on)  # the underside is lit alike


@pytest.mark.parametrize("az, el", [(-37.5, 30), (0, 90), (120, -20)])
def test_normals_from_exact_gradients_match_the_planes_own(plane_grid, az, el):
    xs, ys, Z = plane_grid  # z = x + 2y
    X, Y = np.meshgrid(xs, ys)
    exact = surf_view(xs, ys, Z, gradients=(np.ones_like(X), 2 * np.ones_like(Y)))
    flat = surf_view(xs, ys, Z)
    camera = Camera(az, el)
    np.testing.assert_allclose(_vertex_normals(exact, camera), _vertex_normals(flat, camera), atol=1e-12)


def test_surf_carries_the_surfaces_exact_gradients(table1_build):
    scene = axis2_scene("surf", table1_build, grid=9)
    corners = scene.faces.triangles.reshape(-1, 3)
    gx, gy = table1_build.surface.gradient(corners[:, 0], corners[:, 1])
    np.testing.assert_allclose(scene.faces.gradients.reshape(-1, 2), np.column_stack([gx, gy]), atol=1e-9)


def filled(picture):
    """(columns, rgb) of the cells surf filled (upper half-block colour, or the lower one)."""
    cols, rows, glyphs, fg, bg = picture.cells.fill
    return cols, fg


def bump():
    xs = ys = np.linspace(-1.0, 1.0, 61)
    X, Y = np.meshgrid(xs, ys)
    Z = np.exp(-3 * (X**2 + Y**2))
    return surf_view(xs, ys, Z, gradients=(-6 * X * Z, -6 * Y * Z))


def test_the_side_facing_the_light_is_brighter():
    """A round bump seen from the front (az 0) is mirror-symmetric on screen, colours and all:
    only the light, from the viewer's upper right, tells the sides apart."""
    picture = draw_scene(bump(), 120, 40, camera=Camera(0.0, 30.0))
    cols, rgb = filled(picture)
    middle = (cols.min() + cols.max()) / 2
    brightness = rgb.sum(axis=1)
    assert brightness[cols > middle + 3].mean() > 1.1 * brightness[cols < middle - 3].mean()
    unlit = draw_scene(bump(), 120, 40, camera=Camera(0.0, 30.0, lighting=False))
    cols, rgb = filled(unlit)
    left, right = rgb[cols < middle - 3].sum(axis=1).mean(), rgb[cols > middle + 3].sum(axis=1).mean()
    assert abs(left - right) < 0.03 * left


def test_lighting_off_gives_the_height_colour_map_exactly(plane_grid):
    xs, ys, Z = plane_grid
    picture = draw_scene(surf_view(xs, ys, Z), 100, 40, camera=Camera(lighting=False))
    _, rgb = filled(picture)
    palette = np.rint(parula(np.linspace(0, 1, 4001)) * 255)
    distance = np.abs(rgb[:, None, :] - palette[None]).sum(axis=2).min(axis=1)
    assert distance.max() <= 3  # every cell is a colour of the map (up to interpolation rounding)
    lit = draw_scene(surf_view(xs, ys, Z), 100, 40)
    assert not np.array_equal(filled(lit)[1], rgb)


def test_the_grid_follows_the_pane_unless_the_user_chose_one(table1_build):
    scene = axis2_scene("surf", table1_build)
    grids = [draw_scene(scene, w, h).scene.info["grid"][0] for w, h in ((40, 12), (80, 24), (140, 44), (240, 70))]
    assert grids == sorted(grids) and grids[0] < grids[-1] and grids[-1] <= 121
    assert grids[2] == auto_grid("surf", 140, 44)
    chosen = axis2_scene("surf", table1_build, grid=17)
    assert chosen.refine is None
    assert draw_scene(chosen, 240, 70).scene.info["grid"] == (17, 17)


def test_mesh_grid_leaves_room_between_wires_and_contours_are_fine():
    assert auto_grid("mesh", 240, 70) <= 61 < auto_grid("contour", 240, 70)
    for cols, rows in ((40, 12), (85, 56), (240, 70)):
        # at least ~3 braille dots between neighbouring wires across the width
        assert 2 * cols / auto_grid("mesh", cols, rows) >= 2.5
