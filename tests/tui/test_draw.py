"""Drawing scenes with plotext: exact pixel placement, sizes, labels, hidden parts, colours,
determinism."""

import os
import subprocess
import sys

import numpy as np
import pytest
from rich.text import Text

from tui.render.camera import Camera
from tui.render.draw import PixelCanvas, canvas_size, render_scene, to_html, to_plain
from tui.render.scene import Faces, Lines, Scene
from tui.render.views import contour_view, mesh_view, surf_view


def cells(ansi: str) -> list[list[tuple[str, tuple | None]]]:
    """The picture as rows of (character, foreground RGB or None)."""
    out = []
    for line in ansi.split("\n"):
        text = Text.from_ansi(line)
        colours = [None] * len(text.plain)
        for span in text.spans:
            style = span.style
            if not isinstance(style, str) and style.color is not None and style.color.triplet is not None:
                for i in range(span.start, min(span.end, len(colours))):
                    colours[i] = tuple(style.color.triplet)
        out.append(list(zip(text.plain, colours)))
    return out


def is_braille(ch: str) -> bool:
    return 0x2800 < ord(ch) <= 0x28FF


def square_scene() -> Scene:
    x = np.array([0.0, 1, 1, 0])
    y = np.array([0.0, 0, 1, 1])
    start = np.column_stack([x, y])
    end = np.roll(start, -1, axis=0)
    return Scene("triplot", "square", 2, (0, 1, 0, 1, 0, 1), lines=Lines(start, end))


@pytest.mark.parametrize("size", [(40, 12), (61, 23), (120, 40)])
def test_2d_pixels_land_exactly_inside_plotexts_frame(size):
    """A square on the data bounds must light the first and last canvas rows and columns:
    this pins canvas_size() to plotext's own layout arithmetic."""
    width, height = size
    plain = to_plain(render_scene(square_scene(), width, height)).split("\n")
    assert len(plain) == height and all(len(row) == width for row in plain)
    top = next(i for i, row in enumerate(plain) if "┌" in row)
    bottom = next(i for i, row in enumerate(plain) if "└" in row)
    left = plain[top].index("┌") + 1
    right = plain[top].index("┐") - 1
    rows = plain[top + 1 : bottom]
    assert all(is_braille(row[left]) and is_braille(row[right]) for row in rows)
    assert all(is_braille(ch) for ch in rows[0][left : right + 1])
    assert all(is_braille(ch) for ch in rows[-1][left : right + 1])
    assert all(ch == " " for row in rows[1:-1] for ch in row[left + 1 : right])
    # and the computed canvas matches: frame, tick labels and title taken off
    ytick = left - 1
    assert canvas_size(width, height, frame=True, title=True, xticks=True, ytick_width=ytick, labels=True) == (
        right - left + 1, len(rows))


def test_2d_views_have_ticks_and_title():
    plain = to_plain(render_scene(square_scene(), 60, 20))
    assert plain.splitlines()[0].strip() == "square"
    for label in ("0", "0.5", "1"):
        assert label in plain
    assert "┬" in plain and "┤" in plain  # tick marks on both axes


def test_no_title_row_when_asked():
    plain = to_plain(render_scene(square_scene(), 60, 20, title=False))
    assert "square" not in plain and "┌" in plain.splitlines()[0]


def test_3d_views_label_the_x_y_z_axes(plane_grid):
    xs, ys, Z = plane_grid
    plain = to_plain(render_scene(mesh_view(xs, ys, Z, "plane"), 100, 40))
    words = plain.split()
    for name in ("x", "y", "z"):
        assert name in words
    assert "2" in words and "0.5" in words  # z and x ticks


def test_surf_has_a_colour_bar_with_the_height_range(plane_grid):
    xs, ys, Z = plane_grid
    ansi = render_scene(surf_view(xs, ys, Z), 100, 40)
    grid = cells(ansi)
    bar = [row for row in grid if any(ch == "█" for ch, _ in row)]
    assert len(bar) >= 30  # the bar spans the canvas height
    top_colour = next(c for ch, c in bar[0] if ch == "█")
    bottom_colour = next(c for ch, c in bar[-1] if ch == "█")
    assert top_colour[0] > 200 and top_colour[2] < 100  # yellow at the top
    assert bottom_colour[2] > bottom_colour[0]  # blue at the bottom
    words = to_plain(ansi).split()
    assert "2" in words and "0" in words


def test_contour_legend_lists_every_level(plane_grid):
    xs, ys, Z = plane_grid
    scene = contour_view(xs, ys, Z, levels=[0.5, 1.0, 1.5])
    plain = to_plain(render_scene(scene, 100, 30))
    for label in ("── 0.5", "── 1 ", "── 1.5"):
        assert label in plain


def two_layers(filled: bool) -> Scene:
    """A unit square at z = 1 (yellow, top of the colour range) over one at z = 0 (blue)."""
    sq = np.array([[0, 0], [1, 0], [1, 1], [0, 0], [1, 1], [0, 1]], dtype=float).reshape(2, 3, 2)
    top = np.concatenate([sq, np.ones((2, 3, 1))], axis=2)
    bottom = np.concatenate([sq, np.zeros((2, 3, 1))], axis=2)
    faces = Faces(np.concatenate([bottom, top]) if filled else top)
    lines = None
    if not filled:  # a line across the bottom layer, hidden under the top one from above
        lines = Lines(np.array([[0.05, 0.5, 0.0]]), np.array([[0.95, 0.5, 0.0]]), values=np.array([[0.0, 0.0]]))
    return Scene("surf" if filled else "mesh", "", 3, (0, 1, 0, 1, 0, 1), faces=faces, lines=lines,
                 filled=filled, color_range=(0.0, 1.0))


def surface_colours(ansi: str):
    return [c for row in cells(ansi) for ch, c in row if ch in "▀▄" and c is not None]


@pytest.mark.parametrize("elevation, expect", [(90, "top"), (-90, "bottom")])
def test_surf_shows_only_the_nearer_of_two_overlapping_layers(elevation, expect):
    ansi = render_scene(two_layers(True), 60, 30, camera=Camera(0, elevation), title=False)
    colours = surface_colours(ansi)
    assert len(colours) > 100
    yellow = sum(1 for r, g, b in colours if r > 150 and g > 150 and b < 100)
    blue = sum(1 for r, g, b in colours if b > r + 50)
    if expect == "top":
        assert yellow > 0.95 * len(colours) and blue == 0
    else:
        assert blue > 0.95 * len(colours) and yellow == 0


def test_hidden_line_removal_in_wireframes():
    from tui.render.draw import _render_3d  # noqa: F401  (same entry point as render_scene)

    def braille_count(elevation: float) -> int:
        plain = to_plain(render_scene(two_layers(False), 60, 30, camera=Camera(0, elevation), title=False))
        return sum(1 for ch in plain if is_braille(ch))

    # the only non-axis line lies under the top square: hidden from above, visible from below
    seen_from_below = braille_count(-90)
    seen_from_above = braille_count(90)
    assert seen_from_below > seen_from_above + 15


def test_rendering_is_deterministic_within_and_across_processes(table1_build):
    from tui.render.pipeline import axis2_scene

    scene = axis2_scene("mesh", table1_build, grid=17)
    first = render_scene(scene, 90, 30)
    assert render_scene(scene, 90, 30) == first
    code = (
        "from tui.render.pipeline import build, load_data, axis2_scene;"
        "from tui.render.draw import render_scene;"
        "import sys; sys.stdout.write(render_scene(axis2_scene('mesh', build(load_data('table1'), 'franke'), grid=17), 90, 30))"
    )
    env = {**os.environ, "PYTHONHASHSEED": "12345"}
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True).stdout
    assert other == first


def test_light_and_dark_palettes_differ_for_lines():
    dark = render_scene(square_scene(), 40, 12, dark=True)
    light = render_scene(square_scene(), 40, 12, dark=False)
    assert to_plain(dark) == to_plain(light) and dark != light


def test_sizes_down_to_the_minimum_are_respected(table1_build):
    from tui.render.pipeline import axis1_scene

    for view in ("triplot", "trimesh"):
        scene = axis1_scene(view, table1_build)
        for w, h in ((12, 5), (30, 9), (200, 60)):
            rows = to_plain(render_scene(scene, w, h)).split("\n")
            assert len(rows) == h and max(len(r) for r in rows) == w


def test_pixel_canvas_encodes_braille_and_picks_the_cell_colour_by_priority():
    canvas = PixelCanvas(2, 1)
    canvas.add(np.array([0, 1]), np.array([3, 0]), (10, 10, 10), 0.0)  # dots 1 and 8 of cell 0
    canvas.add(np.array([0]), np.array([0]), (200, 0, 0), 5.0)  # dot 7, higher priority
    cols, rows, glyphs, rgb = canvas.cells()
    assert cols.tolist() == [0] and rows.tolist() == [0]
    assert glyphs.tolist() == [chr(0x2800 + 0x01 + 0x80 + 0x40)]
    assert rgb.tolist() == [[200, 0, 0]]


def test_html_export_keeps_colours_and_escapes_text():
    html = to_html(render_scene(square_scene(), 40, 12), title="a <b> square")
    assert html.startswith("<!DOCTYPE html>")
    assert "<title>a &lt;b&gt; square</title>" in html
    assert "color: #" in html and "⣀" in html


def test_the_renderer_uses_only_plotexts_public_api():
    from pathlib import Path

    import tui.render

    for module in Path(tui.render.__file__).parent.glob("*.py"):
        source = module.read_text(encoding="utf-8")
        assert "plotext._" not in source and "_figure_class" not in source, module.name


def test_pictures_drawn_in_threads_at_once_equal_those_drawn_one_by_one(table1_build):
    """plotext 5 draws on one module-level figure: the renderer must not let two threads
    (the app's two panes) mix their pictures."""
    from concurrent.futures import ThreadPoolExecutor

    from tui.render.pipeline import scene_for

    jobs = [(view, size) for view in ("triplot", "contour") for size in ((60, 20), (90, 30), (120, 40))] * 3
    scenes = {view: scene_for(view, table1_build, grid=17) for view in ("triplot", "contour")}
    alone = {(view, size): render_scene(scenes[view], *size) for view, size in set(jobs)}
    with ThreadPoolExecutor(max_workers=6) as pool:
        together = list(pool.map(lambda job: render_scene(scenes[job[0]], *job[1]), jobs))
    assert together == [alone[job] for job in jobs]


def test_html_keeps_every_column_whatever_font_draws_the_braille():
    """Few monospace fonts have braille (DejaVu Sans Mono, Menlo, Consolas do not): a browser
    drew the dots from a proportional font, wider than a column, so each row with braille ran
    longer than the next (a surf's colour bar a staircase). Each braille character is now in a
    box one column wide, each wide character in one two columns wide; the rows read as drawn."""
    import html as html_module
    import re

    from tui.render.views import surf_view

    xs = ys = np.linspace(0.0, 1.0, 9)
    scene = surf_view(xs, ys, np.add.outer(ys, xs), name="数据")
    ansi = render_scene(scene, 50, 16)
    page = to_html(ansi, title="数据")
    assert "<title>数据</title>" in page  # the title as it is
    code = page.split("<pre><code>", 1)[1].split("</code></pre>", 1)[0]
    assert "pre i { font-style: normal; display: inline-block; width: 1ch; }" in page
    outside = re.sub(r"<i>[\u2800-\u28ff]</i>", "", code)
    assert not re.search(r"[\u2800-\u28ff]", outside)  # every braille character boxed
    assert '<i class="w">数</i><i class="w">据</i>' in code
    text = html_module.unescape(re.sub(r"<[^>]+>", "", code))
    assert text.splitlines() == to_plain(ansi).splitlines()  # nothing else changed
