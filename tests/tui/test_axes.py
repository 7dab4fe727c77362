"""Clean axes: labels never overlap, stay inside their box, read with few digits, and never
repeat (offset notation at UTM coordinates)."""

import math
from collections import Counter

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from tui.render.camera import Camera
from tui.render.draw import draw_scene, to_plain
from tui.render.pipeline import scene_for
from tui.render.views import contour_view, mesh_view, surf_view, triplot_view

SIZES = [(80, 24), (100, 30), (140, 44), (200, 60), (240, 70), (60, 40), (85, 56)]
ANGLES = [(-37.5, 30), (0, 0), (45, 10), (90, 60), (180, 89), (-120, -30), (150, 45), (-80, 5)]


def overlaps(boxes) -> list:
    """Pairs of (row, first, last) boxes on one row whose columns intersect."""
    bad = []
    for i, (row, a0, a1) in enumerate(boxes):
        for row2, b0, b1 in boxes[i + 1:]:
            if row == row2 and a0 <= b1 and b0 <= a1:
                bad.append(((row, a0, a1), (row2, b0, b1)))
    return bad


def check_labels(picture) -> None:
    layout = picture.layout
    labels = picture.cells.boxes("label")
    legend = picture.cells.boxes("legend")
    assert not overlaps(labels + legend)
    for row, first, last in labels:  # tick labels and axis names: inside the data area
        assert 0 <= row < layout.canvas_rows and 0 <= first <= last < layout.data_cols
    for row, first, last in legend:  # the legend: right of it, inside the canvas
        assert 0 <= row < layout.canvas_rows and layout.data_cols <= first <= last < layout.canvas_cols


@pytest.mark.parametrize("view", ["surf", "mesh", "trimesh"])
def test_3d_labels_never_overlap_and_stay_inside_at_any_size_and_angle(table1_build, view):
    scene = scene_for(view, table1_build)
    for size in SIZES:
        for az, el in ANGLES:
            picture = draw_scene(scene, *size, camera=Camera(az, el))
            check_labels(picture)
            assert len(picture.cells.boxes("label")) >= 6, (size, az, el)  # ticks are not all dropped


@settings(max_examples=40, deadline=None)
@given(width=st.integers(40, 240), height=st.integers(12, 70),
       az=st.floats(-180, 180), el=st.floats(-90, 90), keep=st.booleans())
def test_3d_labels_never_overlap_property(table1_build_cached, width, height, az, el, keep):
    picture = draw_scene(table1_build_cached, width, height, camera=Camera(az, el, keep_aspect=keep))
    check_labels(picture)


@pytest.fixture(scope="module")
def table1_build_cached(table1_build):
    return scene_for("surf", table1_build)


def utm_grid(n: int = 21):
    xs = np.linspace(450_010.0, 450_990.0, n)
    ys = np.linspace(5_200_020.0, 5_201_480.0, n)
    X, Y = np.meshgrid(xs, ys)
    return xs, ys, 100.0 + 0.01 * (X - 450_000) + 0.002 * (Y - 5_200_000)


def tick_rows(plain: str) -> tuple[list[str], list[str]]:
    """x tick labels (the row under the frame) and y tick labels (left of the frame) of a 2-D plot."""
    lines = plain.split("\n")
    bottom = next(i for i, line in enumerate(lines) if "└" in line)
    xlabels = lines[bottom + 1].split()
    ylabels = [line.split("┤")[0].strip() for line in lines if "┤" in line.split("│")[0]]
    return xlabels, ylabels


@pytest.mark.parametrize("size", [(80, 24), (140, 44), (240, 70)])
def test_2d_ticks_at_utm_coordinates_use_an_offset_and_never_repeat(size):
    xs, ys, Z = utm_grid()
    plain = to_plain(draw_scene(contour_view(xs, ys, Z, "utm"), *size).ansi())
    xlabels, ylabels = tick_rows(plain)
    for labels in (xlabels, ylabels):
        assert len(labels) >= 2 and len(set(labels)) == len(labels)
        assert max(len(s) for s in labels) <= 4  # few digits: 250, not 450250
    assert plain.count("+4.5e5") == 1 and plain.count("+5.2e6") == 1
    assert "e+05" not in plain and "e+06" not in plain


def test_3d_ticks_at_utm_coordinates_use_an_offset_and_never_repeat():
    xs, ys, Z = utm_grid()
    picture = draw_scene(mesh_view(xs, ys, Z, "utm"), 140, 44)
    texts = [item[2] for item, kind in zip(picture.cells.items, picture.cells.kinds) if kind == "label"]
    assert "x +4.5e5" in texts and "y +5.2e6" in texts
    counts = Counter(texts)
    assert all(n == 1 or text in ("0",) for text, n in counts.items()), counts
    assert all(len(t) <= 5 for t in texts if not t.startswith(("x", "y", "z")))  # 1250, 107.5


def test_colour_bar_is_thin_with_a_few_labels(plane_grid):
    xs, ys, Z = plane_grid
    for size in SIZES:
        picture = draw_scene(surf_view(xs, ys, Z), *size)
        legend = picture.cells.boxes("legend")
        bar = [b for b, item in zip(legend, [i for i, k in zip(picture.cells.items, picture.cells.kinds) if k == "legend"])
               if item[2] == "██"]
        labels = len(legend) - len(bar)
        assert bar and all(last - first + 1 == 2 for _, first, last in bar)
        assert 2 <= labels <= 5
        assert picture.layout.canvas_cols - picture.layout.data_cols <= 8


def test_2d_labels_fit_their_row_at_every_size():
    x = np.array([0.0, 1, 0, 1, 0.5])
    y = np.array([0.0, 0, 1, 1, 0.5])
    tris = np.array([[0, 1, 4], [1, 3, 4], [3, 2, 4], [2, 0, 4]])
    scene = triplot_view(x * 1000 + 12_345.0, y * 3 - 1.5, tris)
    for size in SIZES:
        plain = to_plain(draw_scene(scene, *size).ansi())
        xlabels, ylabels = tick_rows(plain)
        assert len(set(xlabels)) == len(xlabels) >= 2 and len(set(ylabels)) == len(ylabels) >= 2
        assert all(len(line) == size[0] for line in plain.split("\n"))


def frame_lines(plain: str) -> tuple[list[str], int, int, int]:
    """The lines of a 2-D plot, the indices of its frame's top and bottom lines, and the
    column of its y axis."""
    lines = plain.split("\n")
    top = next(i for i, line in enumerate(lines) if "┌" in line)
    bottom = next(i for i, line in enumerate(lines) if "└" in line)
    return lines, top, bottom, lines[top].index("┌")


@pytest.mark.parametrize("size", SIZES)
@pytest.mark.parametrize("which", ["triplot", "contour", "utm contour"])
def test_2d_axis_names_sit_beside_their_axes(table1_build, which, size):
    if which == "utm contour":
        scene, xname, yname, yoffset = contour_view(*utm_grid(), "utm"), "x +4.5e5", "y", "+5.2e6"
    else:
        scene, xname, yname, yoffset = scene_for(which, table1_build), "x", "y", ""
    lines, top, bottom, axis = frame_lines(to_plain(draw_scene(scene, *size).ansi()))
    # y: once, in the tick labels' column right against the axis, on a row of its own (no
    # tick there), in the middle half of the axis
    rows = [i for i in range(top + 1, bottom) if lines[i][:axis].strip() == yname]
    assert len(rows) == 1, (rows, lines)
    row = rows[0]
    assert lines[row][axis - 1 - len(yname):axis] == yname + " " and lines[row][axis] == "│"
    assert abs(row - (top + bottom) / 2) <= (bottom - top) / 4 + 0.5
    # its offset above it, level with the frame's top edge; nothing else in that corner
    assert lines[top][:axis].strip() == yoffset
    # x: centred in the row under the x tick labels, alone there (the y name is not there)
    names = lines[bottom + 2]
    assert names.strip() == xname
    centre = (names.index(xname) + len(xname) / 2)
    assert abs(centre - (axis + lines[bottom].rindex("┘")) / 2) <= 2
    # the tick labels are intact and none touches another on its row
    xlabels, ylabels = tick_rows("\n".join(lines))
    assert len(set(xlabels)) == len(xlabels) >= 2 and len(set(ylabels)) == len(ylabels) >= 2
    assert all(len(line) == size[0] for line in lines)


def _read_back(label: str, extra: str) -> float:
    """The value a tick label stands for, with the axis' factor (``×1e4``) and offset (``+4.5e5``)."""
    value = float(label)
    for part in extra.split():
        if part.startswith("×1e"):
            value *= 10.0 ** int(part[3:])
        else:
            value += float(part)
    return value


@settings(max_examples=200, deadline=None)
@given(lo=st.floats(-1e7, 1e7), span_exp=st.floats(-2, 6), count=st.integers(2, 6))
def test_tick_labels_read_back_exactly_and_never_repeat(lo, span_exp, count):
    from tui.render.ticks import nice_ticks, tick_labels

    hi = lo + 10.0 ** span_exp
    ticks = nice_ticks(lo, hi, count)
    labels, extra = tick_labels(ticks, (lo, hi))
    assert len(set(labels)) == len(labels)
    for tick, label in zip(ticks, labels):
        assert _read_back(label, extra) == pytest.approx(tick, abs=1e-6 * (hi - lo))
    assert not any("e" in s for s in labels), (labels, extra)  # the exponent is written once, in extra
    if max(abs(lo), abs(hi)) / (hi - lo) >= 1000:  # a narrow axis far from 0: an offset, short labels
        assert any(part[0] in "+-" for part in extra.split()), (labels, extra)
        assert max(len(s) for s in labels) <= 6, (labels, extra)


@settings(max_examples=100, deadline=None)
@given(exponent=st.floats(8, 16), relative=st.floats(-13, -4), count=st.integers(3, 6))
@example(exponent=15.0, relative=math.log10(961.5 / 1e15), count=5)  # 1e15 + [18.5, 980]: one tick before
def test_an_axis_far_from_zero_gets_several_ticks_once_floats_tell_them_apart(exponent, relative, count):
    """Coordinates 1e15 + [18.5, 980] (a span of 7700 float steps) had one tick, "18.5" with
    "+1e15", as if all were one value: the one-tick rule took spans under 1e-12 of their size
    for rounding. It is 1e-14 (~45 float steps) now."""
    from tui.render.ticks import nice_ticks, tick_labels

    lo = 10.0 ** exponent
    hi = lo + lo * 10.0 ** relative
    ticks = nice_ticks(lo, hi, count)
    assert len(ticks) >= 2, (lo, hi, ticks)
    labels, extra = tick_labels(ticks, (lo, hi))
    assert len(set(labels)) == len(labels), (labels, extra)
    for tick, label in zip(ticks, labels):  # exact up to the float steps at this size
        assert _read_back(label, extra) == pytest.approx(tick, abs=1e-6 * (hi - lo) + 8 * np.spacing(hi))


def test_a_single_tick_at_utm_coordinates_reads_as_its_neighbours_do():
    """A pane narrow enough for one x tick (surf beside its colour bar in a 140x44 app) writes
    it as ``500`` with ``x +4.5e5`` like the y axis, not ``4.505`` with ``×1e5``."""
    from tui.render.ticks import tick_labels

    assert tick_labels(np.array([450500.0]), axis=(450000.6, 450799.0)) == (["500"], "+4.5e5")
    xs = np.linspace(450_000.6, 450_799.0, 21)
    ys = np.linspace(5_200_003.0, 5_200_597.0, 21)
    X, Y = np.meshgrid(xs, ys)
    scene = surf_view(xs, ys, 300 + 0.01 * (X - 450_000), "utm")
    for size in [(53, 42), (60, 30), (45, 20)]:
        picture = draw_scene(scene, *size, title=False)
        texts = [item[2] for item, kind in zip(picture.cells.items, picture.cells.kinds) if kind == "label"]
        assert not any("×" in t for t in texts), (size, texts)
        assert "x +4.5e5" in texts and "y +5.2e6" in texts, (size, texts)


@pytest.mark.parametrize("view", ["surf", "trimesh"])
def test_z_name_is_never_stacked_between_tick_labels(table1_build, view):
    """``1 / z / 0.5`` on three rows of one column reads as a list of ticks (issue 11's "1 / y
    0.5 / 0" stacked): z's name has a blank row above and below it among the tick labels, or
    sits over the top of the z axis."""
    scene = scene_for(view, table1_build)
    for size in [(80, 24), (60, 22), (140, 44), (100, 30)]:
        for az, el in ANGLES[:3]:
            for keep in (False, True):
                picture = draw_scene(scene, *size, camera=Camera(az, el, keep_aspect=keep))
                boxes = picture.cells.boxes("label")
                texts = [item[2] for item, kind in zip(picture.cells.items, picture.cells.kinds) if kind == "label"]
                names = [b for b, t in zip(boxes, texts) if t == "z" or t.startswith("z ")]
                assert len(names) == 1, (size, az, el, keep, texts)
                row, first, last = names[0]
                for (r, a, b), text in zip(boxes, texts):
                    if abs(r - row) == 1 and a <= last + 1 and first - 1 <= b:
                        raise AssertionError(f"z's name against {text!r} at {size}, az {az}, el {el}, keep {keep}")


def _axis_labels(picture):
    """``(axis, (row, first, last), text)`` of every tick label and axis name of a 3-D picture."""
    boxes = iter(picture.cells.boxes("label"))
    return [(group, next(boxes), item[2])
            for item, kind, group in zip(picture.cells.items, picture.cells.kinds, picture.cells.groups)
            if kind == "label"]


@pytest.mark.parametrize("view", ["surf", "mesh", "trimesh"])
def test_3d_tick_labels_of_different_axes_never_read_as_one(table1_build, view):
    """The previous session's lead: at MATLAB's view the y tick ``1`` sat in the column of the z
    tick labels, as far under ``0.25`` as the z ticks are apart (``1 0.75 0.5 0.25 1`` read
    down one column), and the x and y ticks at the front corner read ``0  0``. Labels of
    different axes whose columns meet are more than twice as far apart in rows as the z ticks
    are (at 1.7 times y's 1 still read as z's next tick), and two
    on one row have three blanks between them; an axis that would have no number at all
    then (a small pane: two ticks an axis, both at crowded corners) gets one between them."""
    scene = scene_for(view, table1_build)
    for size in [(80, 24), (100, 36), (140, 44), (57, 40), (45, 31), (47, 20), (28, 8)]:
        for az, el in ANGLES:
            labels = _axis_labels(draw_scene(scene, *size, camera=Camera(az, el), title=False))
            groups = {g for g, _, _ in labels}
            assert "z" in groups and groups & {"x", "y"}, (size, az, el, labels)  # (seen edge-on, y has none)
            ticks = {axis: [t for g, _, t in labels if g == axis and not t.startswith(axis)] for axis in "xyz"}
            if (az, el) == (-37.5, 30) and size[0] >= 45:  # (28 x 8 has no room for y's 0.5 either)
                assert all(ticks[axis] for axis in "xyz"), (size, labels)
            zrows = sorted(r for g, (r, _, _), t in labels if g == "z" and t != "z" and not t.startswith("z "))
            step = min(np.diff(zrows)) if len(zrows) > 1 else 2
            for i, (g1, (r1, a1, b1), t1) in enumerate(labels):
                for g2, (r2, a2, b2), t2 in labels[i + 1:]:
                    if g1 == g2:
                        continue
                    if r1 == r2:
                        assert a2 - b1 > 3 or a1 - b2 > 3, (size, az, el, t1, t2)
                    elif a1 <= b2 + 1 and a2 <= b1 + 1:  # in one column
                        assert abs(r1 - r2) > 2 * step, (size, az, el, g1, t1, g2, t2)


@pytest.mark.parametrize("scale", [5e-13, 1e-200])
def test_heights_spanning_less_than_1e_12_get_ticks_and_levels_like_any_other(plane_grid, scale):
    """Heights in [0, 5e-13] (a residual, a gradient in SI units) read as one value: the z axis
    and the colour bar had the one tick "0" and the contour one level, though the picture
    showed the plane's slope. Tiny is not flat: flat is relative (FLAT), as for big heights."""
    from tui.render.ticks import nice_ticks
    from tui.render.views import contour_levels

    xs, ys, Z = plane_grid
    Z = Z * scale
    assert len(nice_ticks(0.0, 2 * scale, 5)) == 5
    assert len(contour_levels(float(Z.min()), float(Z.max()))) >= 5
    picture = draw_scene(surf_view(xs, ys, Z), 80, 24)
    texts = [item[2] for item, kind, group in zip(picture.cells.items, picture.cells.kinds, picture.cells.groups)
             if kind == "label" and group == "z"]
    assert len(texts) >= 3 and any("×1e" in t for t in texts), texts  # two ticks or more, and z's factor
    assert len(contour_view(xs, ys, Z).contours) >= 5


def test_every_axis_of_a_small_3d_pane_at_utm_coordinates_has_a_number():
    """A surf of a UTM scan in a 55 x 40 pane named its y axis "y +5.2e6" with no number at
    all: its two ticks (500, 1000) sat at crowded corners and the round number between them
    was the same two again. The finer round numbers are tried, the middle first."""
    xs = np.linspace(450_000.3, 450_997.2, 21)
    ys = np.linspace(5_200_007.3, 5_201_499.3, 21)
    X, Y = np.meshgrid(xs, ys)
    Z = 100 + 0.01 * (X - 450_000) + np.sin((Y - 5_200_000) / 200)
    picture = draw_scene(surf_view(xs, ys, Z, "utm"), 55, 40, title=False)
    labels = _axis_labels(picture)
    for axis in "xyz":
        assert [t for g, _, t in labels if g == axis and not t.startswith(axis)], (axis, labels)


@pytest.mark.parametrize("size", [(45, 31), (47, 20)])
def test_a_small_utm_survey_keeps_a_number_on_every_axis_of_a_small_pane(size):
    """A 60 m x 42 m survey at UTM coordinates: the round numbers tried between y's two
    crowded ticks were compared with numpy's default tolerance, 1e-5 of 5.2e6 (52 m), so every
    one of them (5 m apart) counted as a tick already tried, and y had no number."""
    xs = np.linspace(450_000.3, 450_060.2, 21)
    ys = np.linspace(5_200_007.3, 5_200_049.3, 21)
    X, Y = np.meshgrid(xs, ys)
    Z = 100 + 0.1 * (X - 450_000) + np.sin((Y - 5_200_000) / 10)
    labels = _axis_labels(draw_scene(surf_view(xs, ys, Z, "utm"), *size, title=False))
    for axis in "xyz":
        assert [t for g, _, t in labels if g == axis and not t.startswith(axis)], (axis, labels)
