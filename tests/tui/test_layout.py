"""Where the 3-D views go in the pane: they fill it, keep their size while turning, and keep
their proportions only when asked."""

import re

import numpy as np
import pytest

from tui.render.camera import Camera, box_corners, turning_bound
from tui.render.draw import draw_scene, fit_projection, render_scene, to_plain
from tui.render.pipeline import scene_for

SIZES = [(80, 24), (140, 44), (240, 70)]


def fill(picture) -> tuple[float, float]:
    """Fractions of the data area's width and height the drawn picture's bounding box covers."""
    c0, r0, c1, r1 = picture.drawn_box()
    return (c1 - c0 + 1) / picture.layout.data_cols, (r1 - r0 + 1) / picture.layout.canvas_rows


#: what a picture is drawn with: braille dots and the half and full blocks of surf; labels
#: are letters, digits and signs
GRAPHIC = re.compile("[\u2801-\u28ff\u2580-\u259f]")


def drawn_cells(ansi: str, data_cols: int) -> tuple[int, int, int, int]:
    """``(first column, first line, width, height)`` in characters of the graphic cells of a
    rendered picture in its leftmost ``data_cols`` columns (the colour bar is right of them),
    read off the text itself."""
    lines = to_plain(ansi).split("\n")
    hits = [(row, m.start()) for row, line in enumerate(lines) for m in GRAPHIC.finditer(line[:data_cols])]
    rows = [r for r, _ in hits]
    cols = [c for _, c in hits]
    return min(cols), min(rows), max(cols) - min(cols) + 1, max(rows) - min(rows) + 1


@pytest.mark.parametrize("view", ["surf", "mesh", "trimesh"])
@pytest.mark.parametrize("size", SIZES)
@pytest.mark.parametrize("title", [True, False])  # bezsurf plot, the app's panes
def test_3d_views_fill_the_pane_at_matlabs_view(table1_build, view, size, title):
    """The issue's target, measured on the rendered text: the drawn cells' bounding box
    covers >= 85 % of the data area in both directions (the issue asks it of one, and
    >= 60 % of the other)."""
    scene = scene_for(view, table1_build)
    picture = draw_scene(scene, *size, title=title)
    layout = picture.layout
    _, _, width, height = drawn_cells(picture.ansi(), layout.data_cols)
    assert width / layout.data_cols >= 0.85 and height / layout.canvas_rows >= 0.85, (width, height)
    assert (width / layout.data_cols, height / layout.canvas_rows) == pytest.approx(fill(picture), abs=1e-9)


@pytest.mark.parametrize("elevation", [30.0, 60.0, -20.0, 89.0])
def test_the_fit_does_not_change_while_the_view_turns(table1_build, elevation):
    scene = scene_for("surf", table1_build)
    fits = {
        (p.scale, p.vscale, p.centre)
        for p in (fit_projection(scene.bounds, Camera(az, elevation), 300, 200, (10, 10, 8, 2))
                  for az in np.arange(-180.0, 180.0, 7.5))
    }
    assert len(fits) == 1
    # and what is drawn, read off the rendered text: the box's outline turns (face-on, its
    # floor seen from above is 1/sqrt(2) of its diagonal, the bound), the picture is never
    # shrunk to fit
    heights = [drawn_cells(render_scene(scene, 140, 44, camera=Camera(az, elevation)), 131)[3]
               for az in np.arange(-180.0, 180.0, 15.0)]
    assert 0.6 * 43 <= min(heights) and max(heights) <= 43, heights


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
    content = np.concatenate([rng.uniform(-0.5, 0.5, (200, 3)), box_corners()])
    for el in (-70.0, -5.0, 0.0, 30.0, 80.0):
        half_u, low, high = turning_bound(Camera(0.0, el))
        for az in np.arange(0.0, 360.0, 5.0):
            q = Camera(az, el).project(content)
            assert np.all(np.abs(q[:, 0]) <= half_u + 1e-12)
            assert np.all((q[:, 1] >= low - 1e-12) & (q[:, 1] <= high + 1e-12))


def test_stretched_by_default_proportions_kept_on_request(table1_build):
    scene = scene_for("mesh", table1_build)
    stretched = fit_projection(scene.bounds, Camera(), 400, 100, (0, 0))
    kept = fit_projection(scene.bounds, Camera().with_aspect_kept(), 400, 100, (0, 0))
    assert stretched.scale > 1.5 * stretched.vscale  # a wide pane: stretched sideways
    assert kept.scale == kept.vscale == pytest.approx(stretched.vscale)
    width, height = fill(draw_scene(scene, 200, 30, camera=Camera().with_aspect_kept()))
    assert height > 0.75 and width < 0.6  # the box keeps its shape, the pane's sides stay empty
