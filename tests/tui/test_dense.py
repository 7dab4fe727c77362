"""Labelled contours, and dense triangulations drawn at the pane's resolution."""

import functools

import numpy as np
import pytest

from tui.render.draw import PX, PY, _thin, draw_scene
from tui.render.pipeline import build, load_data, scene_for
from tui.render.raster import segment_pixels
from tui.render.views import contour_view

from test_axes import check_labels, overlaps


def test_contour_levels_are_written_on_their_curves(plane_grid):
    xs, ys, Z = plane_grid
    scene = contour_view(xs, ys, Z, levels=[0.5, 1.0, 1.5])
    picture = draw_scene(scene, 100, 30)
    labels = {item[2]: item for item, kind in zip(picture.cells.items, picture.cells.kinds) if kind == "label"}
    wpx, hpx = picture.layout.data_pixels
    xmin, xmax, ymin, ymax = scene.bounds[:4]
    for level in scene.contours:
        text = {0.5: "0.5", 1.0: "1", 1.5: "1.5"}[level.level]
        col, row, label, *_ = labels[text]
        # the label's cells lie on the curve: some point of the path falls inside them
        path = level.paths[0]
        px = (path[:, 0] - xmin) / (xmax - xmin) * (wpx - 1) / PX
        py = (path[:, 1] - ymin) / (ymax - ymin) * (hpx - 1) / PY
        inside = (px >= col - 0.5) & (px < col + len(label) + 0.5) & (np.floor(py) == row)
        assert inside.any(), text
    assert not overlaps(picture.cells.boxes("label"))


@pytest.mark.parametrize("size", [(60, 16), (80, 24), (76, 46), (110, 34), (140, 44), (240, 70)])
def test_contour_labels_never_overlap_and_stay_inside(table1_build, size):
    picture = draw_scene(scene_for("contour", table1_build), *size)
    check_labels(picture)
    # and two labels on one row are two cells apart at least ("0.9⠤0.8" reads as one)
    labels = sorted(picture.cells.boxes("label"))
    assert all(b0 - a1 >= 3 for (ra, _, a1), (rb, b0, _) in zip(labels, labels[1:]) if ra == rb), labels
    # nor stacked on the rows just above or below one another ("0.9 / 1 / 1.1" hid the curves)
    on_curves = [box for box in labels if box[0] < picture.layout.canvas_rows]
    for i, (ra, a0, a1) in enumerate(on_curves):
        for rb, b0, b1 in on_curves[i + 1:]:
            assert not (abs(ra - rb) == 1 and a0 < b1 + 3 and b0 < a1 + 3), ((ra, a0, a1), (rb, b0, b1))


@pytest.mark.parametrize("size", [(52, 10), (60, 16), (80, 24)])
def test_a_small_contour_keeps_its_curves_visible(table1_build, size):
    """At 80x24 the app's contour pane is 6 rows: 11 labels covered the curves they named. At
    most one label per CELLS_PER_LABEL cells; the legend still lists the levels."""
    from tui.render.draw import CELLS_PER_LABEL

    picture = draw_scene(scene_for("contour", table1_build), *size, title=False)
    layout = picture.layout
    labels = picture.cells.boxes("label")
    on_curves = [b for b in labels if b[0] < layout.canvas_rows and b[2] < layout.data_cols]
    assert 1 <= len(on_curves) <= max(3, layout.data_cols * layout.canvas_rows // CELLS_PER_LABEL)
    assert picture.cells.boxes("legend")


def test_subdot_edges_as_dots_leave_the_picture_unchanged():
    rng = np.random.default_rng(3)
    start = rng.uniform(0, 60, (4000, 2))
    end = start + rng.normal(0, 0.6, (4000, 2))  # most edges shorter than a dot
    whole = set(zip(*segment_pixels(start, end, 64, 64)[:2]))
    a, b = start.copy(), end.copy()
    index, dots, dense = _thin(a, b)
    thinned = set(zip(*segment_pixels(a[index], b[index], 64, 64)[:2]))
    assert dots > 2000 and dense and len(index) < 0.8 * len(start)
    # a sub-dot edge drawn as a dot lights (about) the dot it starts in, which the edge lit too
    assert len(thinned - whole) <= 0.05 * len(whole) and len(thinned & whole) >= 0.8 * len(whole)


@pytest.mark.parametrize("size", [(80, 24), (100, 30)])
def test_a_dense_triplot_draws_the_edges_it_can_show_and_the_sites_and_says_so(size):
    """2,000 sites in a small pane: every cell crossed by several edges was a wall of dots
    (0.76-0.86 of the dots lit, sites unmarked). Now the short edges are left to their sites
    (one dot each), the long ones (hull slivers, gaps in the data) are drawn: a readable scatter."""
    from tui.render.draw import SEEN_EDGE, to_plain

    built = build(load_data("halton:2000"), "franke")
    scene = scene_for("triplot", built)
    picture = draw_scene(scene, *size)
    assert "thinned to the pane" in picture.title and "short edges as sites" in picture.note
    wpx, hpx = picture.layout.data_pixels
    lit = picture.canvas.lit()[:hpx, :wpx]
    assert lit.mean() < 0.3, lit.mean()
    # every site lights its own dot, in the site colour
    xmin, xmax, ymin, ymax = scene.bounds[:4]
    ix = np.rint((scene.sites[:, 0] - xmin) / (xmax - xmin) * (wpx - 1)).astype(int)
    iy = np.rint((scene.sites[:, 1] - ymin) / (ymax - ymin) * (hpx - 1)).astype(int)
    assert lit[iy, ix].all()
    # what is drawn as lines are exactly the edges at least SEEN_EDGE dots long (in the line colour)
    sx, sy = (wpx - 1) / (xmax - xmin), (hpx - 1) / (ymax - ymin)
    d = scene.lines.end - scene.lines.start
    length = np.hypot(d[:, 0] * sx, d[:, 1] * sy)
    long = length >= SEEN_EDGE
    assert 0 < long.sum() < 0.2 * len(length)
    count = int(picture.note.split()[0])
    assert count == len(length) - long.sum()
    colours = np.concatenate(picture.canvas._rgb)
    line = np.array((102, 178, 255))
    assert (colours == line).all(axis=1).sum() >= long.sum()  # at least a dot per long edge
    assert len(to_plain(picture.ansi()).split("\n")) == size[1]


def test_a_sparse_triplot_marks_its_sites(table1_build):
    picture = draw_scene(scene_for("triplot", table1_build), 140, 44)
    assert picture.note == "" and "thinned" not in picture.title
    colours = np.concatenate(picture.canvas._rgb)
    assert (colours == (255, 96, 96)).all(axis=1).any()


@pytest.mark.parametrize("size", [(120, 40), (140, 44), (55, 40), (61, 23), (97, 31)])
def test_triplot_dots_never_pass_the_frame(table1_build, size):
    from tui.render.draw import to_plain

    plain = to_plain(draw_scene(scene_for("triplot", table1_build), *size, title=False).ansi()).split("\n")
    top = next(i for i, row in enumerate(plain) if "┌" in row)
    bottom = next(i for i, row in enumerate(plain) if "└" in row)
    left, right = plain[top].index("┌"), plain[top].index("┐")
    for row in plain[top + 1:bottom]:
        assert len(row) == size[0] and row[right] in "│┤" and row[left] in "│┤"
        assert all(ch == " " for ch in row[right + 1:])


@functools.cache
def dense_scene(view: str, spec: str):
    return scene_for(view, build(load_data(spec), "franke"))


@pytest.mark.parametrize("view, spec", [("triplot", "halton:2000"), ("trimesh", "halton:6000")])
@pytest.mark.parametrize("width", [100, 80, 60, 44])
def test_a_thinned_picture_s_title_keeps_saying_so_at_any_width(view, spec, width):
    """``bezsurf plot`` cut the title at the picture's width: at 100 columns 'triplot:
    uniform:2000, 2000 sites, 3977 triangles · thinned to the pane: 5644 short edges a…', at 60
    '…, 3977 triangles ·…': the one line saying what the picture leaves out lost it. The view's
    wording goes first."""
    from tui.render.draw import to_plain

    picture = draw_scene(dense_scene(view, spec), width, 24)
    assert picture.note  # thinned at every one of these widths
    line = to_plain(picture.ansi()).split("\n")[0].strip()
    assert "…" not in line and "thinned" in line, line
    assert line.startswith(f"{view}: ")
    if width >= 100:
        assert line.endswith(f"thinned to the pane: {picture.note}")
