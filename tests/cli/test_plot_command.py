"""``bezsurf plot``: the same renderer as the app, to standard output, .txt, .html, figures."""

import os
import re

import numpy as np
import pytest

from tui.cli.main import main

ANSI = re.compile(r"\x1b\[")


@pytest.mark.parametrize("view", ["triplot", "trimesh", "mesh", "surf", "contour"])
def test_every_view_to_a_text_file(tmp_path, view):
    out = tmp_path / f"{view}.txt"
    assert main(["plot", view, "--size", "70x24", "--out", str(out)]) == 0
    text = out.read_text()
    assert not ANSI.search(text)
    rows = text.rstrip("\n").split("\n")
    assert len(rows) == 24 and max(len(r) for r in rows) == 70
    assert rows[0].strip().startswith(view)


def test_the_command_draws_what_the_app_draws(tmp_path):
    """One renderer, two front ends: plot's text is render_scene's text for the same scene."""
    from tui.render.camera import Camera
    from tui.render.draw import render_scene, to_plain
    from tui.render.pipeline import build, load_data, scene_for

    out = tmp_path / "t.txt"
    main(["plot", "trimesh", "--function", "cliff", "--size", "80x30", "--azimuth", "20", "--elevation", "50", "--out", str(out)])
    scene = scene_for("trimesh", build(load_data("table1"), "cliff"))
    expected = to_plain(render_scene(scene, 80, 30, camera=Camera(20, 50)))
    assert out.read_text() == expected + "\n"


def test_stdout_is_plain_when_piped_and_coloured_when_asked(capsys):
    assert main(["plot", "surf", "--size", "60x20", "--color", "never"]) == 0
    plain = capsys.readouterr().out
    assert not ANSI.search(plain) and "surf: franke" in plain
    assert main(["plot", "surf", "--size", "60x20", "--color", "always"]) == 0
    assert ANSI.search(capsys.readouterr().out)


def test_html_output(tmp_path):
    out = tmp_path / "c.html"
    assert main(["plot", "contour", "--data", "halton:200", "--function", "saddle", "--size", "80x30", "--out", str(out)]) == 0
    html = out.read_text()
    assert html.startswith("<!DOCTYPE html>") and "contour: saddle" in html and "<span" in html


def test_data_file_reconstructs_its_own_z(tmp_path):
    rng = np.random.default_rng(1)
    x, y = rng.random(60), rng.random(60)
    path = tmp_path / "scan.csv"
    np.savetxt(path, np.column_stack([x, y, x * y]), delimiter=",", header="x,y,z", comments="")
    out = tmp_path / "m.txt"
    assert main(["plot", "mesh", "--data", str(path), "--size", "60x20", "--out", str(out)]) == 0
    assert "mesh: scan.csv" in out.read_text()


@pytest.mark.parametrize(
    "argv, message",
    [
        (["plot", "surf", "--size", "big"], "--size must look like 120x40"),
        (["plot", "surf", "--size", "5x5"], "too small"),
        (["plot", "surf", "--out", "x.jpeg"], "use a .txt, .html, .png, .svg or .pdf file"),
        (["plot", "surf", "--function", "nope"], "unknown test function 'nope'"),
        (["plot", "surf", "--data", "halton:x"], "N and SEED must be integers"),
        (["plot", "surf", "--grid", "1"], "argument --grid: expected an integer from 2 to 2000"),
    ],
)
def test_bad_arguments_give_one_clear_line(capsys, argv, message):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_function_with_a_data_file_is_refused(tmp_path, capsys):
    path = tmp_path / "p.csv"
    np.savetxt(path, np.array([[0, 0, 0], [1, 0, 1], [0, 1, 1], [1, 1, 2.0]]), delimiter=",")
    assert main(["plot", "surf", "--data", str(path), "--function", "cliff"]) == 2
    assert "brings its own z" in capsys.readouterr().err


def test_png_goes_through_the_figures_module(tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "s.png"
    assert main(["plot", "surf", "--grid", "12", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_png_without_matplotlib_names_the_extra(tmp_path, capsys, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_figures(name, *args, **kwargs):
        if name == "tui.render.figure" or name.startswith("matplotlib"):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_figures)
    monkeypatch.delitem(__import__("sys").modules, "tui.render.figure", raising=False)
    assert main(["plot", "surf", "--out", str(tmp_path / "s.svg")]) == 2
    assert "figures extra" in capsys.readouterr().err
    assert not (tmp_path / "s.svg").exists()


@pytest.mark.parametrize("name", ["{x}.csv", "{code}.csv", "<b>&.csv"])
def test_html_title_is_the_file_name_as_it_is(tmp_path, name):
    """A data file named ``{x}.csv`` ended ``plot --out p.html`` in a KeyError traceback, and
    ``{code}.csv`` put the whole picture into the page's <title> (Rich fills the page template
    with str.format)."""
    import html

    data = tmp_path / name
    data.write_text("x,y,z\n0,0,0\n1,0,1\n0,1,1\n")
    out = tmp_path / "p.html"
    assert main(["plot", "surf", "--data", str(data), "--size", "40x12", "--out", str(out)]) == 0
    page = out.read_text()
    title = re.search(r"<title>(.*?)</title>", page, re.S).group(1)
    assert html.unescape(title).startswith(f"surf: {name} ") and "\n" not in title


def test_a_data_file_name_reaches_the_terminal_with_its_control_characters_escaped(tmp_path, capsys):
    name = "\x1b[2J\x1b]0;TITLE\x07.csv"
    data = tmp_path / name
    data.write_text("x,y,z\n0,0,0\n1,0,1\n0,1,1\n")
    assert main(["plot", "triplot", "--data", str(data), "--size", "60x12", "--color", "always"]) == 0
    out = capsys.readouterr().out
    assert "\x1b[2J" not in out and "\x1b]" not in out and "\x07" not in out
    assert "\\x1b[2J\\x1b]0;TITLE\\x07.csv" in out


@pytest.mark.parametrize("view", ["mesh", "surf"])
def test_the_title_names_the_grid_drawn_not_the_app_s_pane(tmp_path, view):
    """Without --grid the grid follows --size; the title said "on a grid fitted to the pane"
    (plot has no pane) and never which grid was drawn."""
    from tui.render.views import auto_grid

    out = tmp_path / "v.txt"
    assert main(["plot", view, "--size", "60x20", "--out", str(out)]) == 0
    n = auto_grid(view, 60, 20)
    first = out.read_text().splitlines()[0].strip()
    assert first == f"{view}: franke on a {n}x{n} grid"


@pytest.mark.parametrize("suffix", [".png", ".svg"])
def test_a_figure_into_a_named_pipe(tmp_path, suffix):
    """``--out pipe.png`` (a FIFO a viewer reads) said 'cannot write: File or stream is not
    seekable' with '[Errno None]' in front, and the reader got nothing."""
    import os
    import threading

    pytest.importorskip("matplotlib")
    fifo = tmp_path / f"pipe{suffix}"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_bytes()), daemon=True)
    reader.start()
    assert main(["plot", "surf", "--grid", "8", "--out", str(fifo), "--force"]) == 0
    reader.join(10)
    start = b"\x89PNG\r\n\x1a\n" if suffix == ".png" else b"<?xml"
    assert got and got[0].startswith(start) and len(got[0]) > 1000


@pytest.mark.parametrize("view", ["triplot", "trimesh", "surf", "contour"])
@pytest.mark.parametrize("name", ["数据文件测试数据.csv", "e\u0301chantillon😀.csv"])
def test_a_file_name_of_wide_or_combining_characters_keeps_every_row_as_wide_as_asked(tmp_path, view, name):
    """The title row of a file named in CJK (each character two cells) came out wider than
    --size (52 cells for 40), so a terminal wrapped it and the picture slid; a decomposed é (as
    macOS names files) made it a cell short. Rows are measured in cells, not characters."""
    import unicodedata

    from rich.cells import cell_len

    data = tmp_path / name
    data.write_text("x,y,z\n0,0,0\n1,0,1\n0,1,1\n")
    for width, height in ((40, 10), (61, 12)):
        out = tmp_path / f"{view}{width}.txt"
        assert main(["plot", view, "--data", str(data), "--size", f"{width}x{height}", "--out", str(out)]) == 0
        rows = out.read_text().rstrip("\n").split("\n")
        assert len(rows) == height and {cell_len(row) for row in rows} == {width}, [cell_len(r) for r in rows]
        assert f"{view}: {unicodedata.normalize('NFC', name)[:4]}" in unicodedata.normalize("NFC", rows[0])


@pytest.mark.parametrize("env", [{"NO_COLOR": "1"}, {"TERM": "dumb"}])
def test_color_always_means_colours_even_with_no_color_or_a_dumb_terminal(capsys, monkeypatch, env):
    """``--color always`` printed no colour at all with NO_COLOR set or TERM=dumb (Rich's own
    detection won; a command-line flag overrides NO_COLOR, as no-color.org says); auto still
    gives none to a dumb terminal or with NO_COLOR."""
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    assert main(["plot", "surf", "--size", "40x12", "--color", "always"]) == 0
    coloured = capsys.readouterr().out
    assert re.search(r"\x1b\[[0-9;]*m", coloured) and "surf: franke" in coloured
    assert main(["plot", "surf", "--size", "40x12", "--color", "auto"]) == 0
    assert not ANSI.search(capsys.readouterr().out)  # not a terminal: plain


@pytest.mark.parametrize("label", ["costs $5 and $6", "a$^$b"])
def test_a_figure_title_shows_a_label_s_dollar_signs_as_they_are(tmp_path, label):
    """matplotlib read a plugin label's '$' as mathtext: "costs $5 and $6" was titled "costs
    5and6" in italics, and "a$^$b" ended plot in a parse error dumped into one line."""
    import xml.etree.ElementTree as ET

    import engine
    from tui.render.figure import render_figure

    pytest.importorskip("matplotlib")
    x, y = engine.datasets.table1()
    f = engine.TestFunction(name="dollars", f=lambda x, y: x + y, label=label)
    out = tmp_path / "t.svg"
    render_figure("surf", engine.reconstruct(x, y, f(x, y)), f, out, grid=8)
    texts = ["".join(t.itertext()) for t in ET.parse(out).iter("{http://www.w3.org/2000/svg}text")]
    assert f"surf: {label}" in texts


def test_overlapping_scans_are_refused_or_averaged_with_duplicates_mean(tmp_path, capsys):
    """The picture commands take --duplicates as grid, eval, export and dem do: a data file with
    a site measured twice at different heights is refused by default, naming it, and averaged
    with --duplicates mean (for plot, the app and its served pages alike: tui.render.pipeline)."""
    import warnings

    import engine
    from engine.validation import DuplicateSitesWarning
    from tui.render.pipeline import build, load_data

    x, y = engine.datasets.halton(60)
    rows = np.vstack([np.column_stack([x, y, np.sin(3 * x) + y]), [[x[0], y[0], 5.0]]])
    data = tmp_path / "scans.csv"
    np.savetxt(data, rows, delimiter=",", header="x,y,z", comments="")
    out = tmp_path / "surf.txt"
    assert main(["plot", "surf", "--data", str(data), "--size", "40x12", "--out", str(out)]) == 2
    assert "duplicate sites with different values" in capsys.readouterr().err and not out.exists()
    assert main(["plot", "surf", "--data", str(data), "--size", "40x12", "--out", str(out), "--duplicates", "mean"]) == 0
    assert out.exists()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DuplicateSitesWarning)
        built = build(load_data(str(data), duplicates="mean"), None)
    assert built.surface(x[0], y[0]) == pytest.approx((np.sin(3 * x[0]) + y[0] + 5.0) / 2)


@pytest.mark.parametrize("azimuth", [-37.5, 0.0, 30.0, 100.0, -150.0, 170.0])
def test_a_figure_is_seen_from_where_the_terminal_picture_is(azimuth):
    """``--azimuth`` is MATLAB's angle in the terminal and in figures alike: matplotlib counts
    its ``azim`` from +x, MATLAB from -y, so a PNG at -37.5° was turned a quarter turn from
    the terminal's picture (the corner (x_max, y_min) in front instead of (x_min, y_min))."""
    pytest.importorskip("matplotlib")
    import engine
    from mpl_toolkits.mplot3d import proj3d

    from tui.render.camera import Camera, to_box
    from tui.render.figure import draw_figure

    x, y = engine.datasets.table1()
    surface = engine.reconstruct(x, y, x + y)
    fig = draw_figure("mesh", surface, None, azimuth=azimuth, elevation=30.0, grid=4)
    ax = fig.axes[0]
    fig.canvas.draw()
    corners = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
    u, v, _ = proj3d.proj_transform(*corners.T, ax.get_proj())
    terminal = Camera(azimuth=azimuth, elevation=30.0).project(to_box(corners, (0, 1, 0, 1, 0, 2)))
    assert np.argmin(v) == np.argmin(terminal[:, 1])  # the corner lowest on screen (in front)
    assert np.argmin(u) == np.argmin(terminal[:, 0]) and np.argmax(u) == np.argmax(terminal[:, 0])


@pytest.mark.parametrize("view", ["surf", "contour", "triplot"])
def test_a_long_plugin_label_is_wrapped_inside_the_figure(view):
    """A plugin's label of 200 characters ran off both sides of the figure's title; now it is
    wrapped (at most three lines, an ellipsis after) and stays within the figure."""
    pytest.importorskip("matplotlib")
    import engine
    from tui.render.figure import TITLE_LINES, draw_figure

    label = "a remarkably long label for a test function, written with far too many words in it " * 3
    x, y = engine.datasets.table1()
    f = engine.TestFunction(name="wordy", f=lambda x, y: x + y, label=label)
    fig = draw_figure(view, engine.reconstruct(x, y, f(x, y)), f, grid=8)
    fig.canvas.draw()
    title = fig.axes[0].title
    box = title.get_window_extent(fig.canvas.get_renderer())
    assert box.x0 >= 0 and box.x1 <= fig.bbox.width and box.y1 <= fig.bbox.height
    lines = title.get_text().split("\n")
    assert 1 < len(lines) <= TITLE_LINES and lines[-1].endswith("…")
    assert " ".join(lines).startswith(f"{view}: a remarkably long label")


@pytest.mark.parametrize("view", ["triplot", "surf", "contour"])
def test_a_narrow_terminal_gets_a_picture_that_fits_or_one_clear_line(capsys, monkeypatch, view):
    """In a 16-column terminal ``plot`` drew at the terminal's width though ``--size 16x10`` was
    refused as too small (at least 20x8); below the renderer's 12 columns the picture came out
    wider than the terminal and wrapped. Now the minimum is the renderer's, the same for both,
    and a terminal under it is told what to do."""
    import shutil
    import sys

    from tui.render.draw import MIN_WIDTH

    monkeypatch.setattr(sys.stdout, "isatty", lambda: True)
    monkeypatch.setattr(shutil, "get_terminal_size", lambda fallback=None: os.terminal_size((16, 10)))
    assert main(["plot", view, "--color", "never"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 9 and all(len(line) <= 16 for line in lines) and any(line.strip() for line in lines)
    assert main(["plot", view, "--size", "16x9", "--color", "never"]) == 0
    assert capsys.readouterr().out.splitlines() == lines
    monkeypatch.setattr(shutil, "get_terminal_size", lambda fallback=None: os.terminal_size((MIN_WIDTH - 2, 10)))
    assert main(["plot", view, "--color", "never"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and "the terminal is 10x10 characters" in captured.err and "--size" in captured.err


@pytest.mark.parametrize("view", ["triplot", "surf"])
def test_figure_ticks_at_utm_coordinates_are_short_with_one_offset(view):
    """At UTM coordinates the figures' x ticks read 450000 450200 … and y 5.2000 … ×1e6 (in
    3-D the two ran into each other at the box's corner); as in the terminal, an offset is
    written once (+4.5e5, +5.2e6) and the labels are a few digits."""
    pytest.importorskip("matplotlib")
    import engine
    from tui.render.figure import draw_figure

    x, y = np.random.default_rng(3).random((2, 80))
    surface = engine.reconstruct(450000 + 1000 * x, 5200000 + 1000 * y, 300 + 20 * x * y)
    fig = draw_figure(view, surface, None, grid=10)
    fig.canvas.draw()
    ax = fig.axes[0]
    for axis, offset in ((ax.xaxis, "+4.5e5"), (ax.yaxis, "+5.2e6")):
        labels = [t.get_text() for t in axis.get_ticklabels() if t.get_text()]
        assert labels and all(len(label) <= 5 for label in labels), labels
        assert len(set(labels)) == len(labels)
        assert axis.get_major_formatter().get_offset().replace("\N{MINUS SIGN}", "-") == offset


def test_a_data_file_s_figure_is_titled_by_its_file_as_in_the_terminal(tmp_path):
    pytest.importorskip("matplotlib")
    import xml.etree.ElementTree as ET

    x, y = np.random.default_rng(4).random((2, 30))
    data = tmp_path / "scan.csv"
    np.savetxt(data, np.column_stack([x, y, x * y]), delimiter=",", header="x,y,z", comments="")
    assert main(["plot", "contour", "--data", str(data), "--grid", "8", "--out", str(tmp_path / "c.svg")]) == 0
    texts = ["".join(t.itertext()) for t in ET.parse(tmp_path / "c.svg").iter("{http://www.w3.org/2000/svg}text")]
    assert "contour: scan.csv" in texts  # it was "contour: 30 data sites"


def test_a_contour_figure_draws_the_levels_of_the_terminal_picture():
    """``plot contour`` and ``plot contour --out c.png`` of one surface labelled different
    curves: the figure took matplotlib's ``levels=10`` (for franke on table1 ten levels
    against the text picture's six, 0.2 … 1.2)."""
    pytest.importorskip("matplotlib")
    from tui.render.figure import draw_figure
    from tui.render.pipeline import axis2_scene, build, load_data

    built = build(load_data("table1"), "franke")
    fig = draw_figure("contour", built.surface, built.function, grid=33)
    (drawn,) = [c for c in fig.axes[0].collections if hasattr(c, "levels")]
    scene = axis2_scene("contour", built, 33)
    np.testing.assert_allclose(drawn.levels, scene.info["levels"])


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--zoom", "100"], "argument --zoom: expected a number from 0.25 to 8, got '100'"),
        (["--zoom", "1e300"], "argument --zoom: expected a number from 0.25 to 8, got '1e300'"),
        (["--zoom", "0.01"], "argument --zoom: expected a number from 0.25 to 8, got '0.01'"),
        (["--zoom", "0"], "argument --zoom: expected a number greater than 0, got '0'"),
        (["--zoom", "nan"], "argument --zoom: expected a finite number, got 'nan'"),
        (["--elevation", "95"], "argument --elevation: expected a number from -90 to 90, got '95'"),
        (["--elevation", "-100"], "argument --elevation: expected a number from -90 to 90, got '-100'"),
        (["--zoom", "2", "--out", "f.png"], "--zoom 2: a figure (--out .png) is drawn whole"),
    ],
)
def test_zoom_and_elevation_outside_what_the_camera_draws_are_refused(tmp_path, monkeypatch, capsys, argv, message):
    """Before, --zoom 100 (or 1e300) was drawn at 8, --zoom 0.01 at 0.25, --elevation 95 at 90
    and a figure at zoom 1 whatever --zoom said, all without a word (exit 0)."""
    monkeypatch.chdir(tmp_path)
    assert main(["plot", "surf", "--size", "60x20", "--out", "s.txt", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert os.listdir(tmp_path) == []


def test_the_zoom_range_is_the_cameras():
    from tui.cli.plot import ELEVATION_RANGE, ZOOM_RANGE
    from tui.render.camera import MAX_ZOOM, MIN_ZOOM, Camera

    assert ZOOM_RANGE == (MIN_ZOOM, MAX_ZOOM)
    assert Camera(elevation=ELEVATION_RANGE[1]).rotated(0, 10).elevation == ELEVATION_RANGE[1]
    assert Camera(elevation=ELEVATION_RANGE[0]).rotated(0, -10).elevation == ELEVATION_RANGE[0]


def test_the_ends_of_the_zoom_range_are_drawn_as_the_app_draws_them(tmp_path):
    from tui.render.camera import Camera
    from tui.render.draw import render_scene, to_plain
    from tui.render.pipeline import build, load_data, scene_for

    scene = scene_for("surf", build(load_data("table1"), "franke"))
    pictures = []
    for zoom in (0.25, 8.0):
        out = tmp_path / f"s{zoom}.txt"
        assert main(["plot", "surf", "--size", "60x20", "--zoom", str(zoom), "--out", str(out)]) == 0
        assert out.read_text() == to_plain(render_scene(scene, 60, 20, camera=Camera(zoom=zoom))) + "\n"
        pictures.append(out.read_text())
    assert pictures[0] != pictures[1]


@pytest.mark.parametrize("command", [["plot", "surf", "--size", "60x20"], ["plot", "mesh", "--out", "m.png"],
                                     ["tui"], ["serve", "--port", "1"]])
def test_a_grid_finer_than_the_views_draw_is_one_line_before_anything_runs(tmp_path, monkeypatch, capsys, command):
    """``bezsurf plot surf --grid 1000`` took 1.4 GB for a 100 x 40 picture (a minute of a
    loaded machine), --grid 2000 (the option's limit, for ``bezsurf report``) ~5.6 GB; ``bezsurf
    tui --grid 2000`` opened the app, which drew it the same way."""
    from tui.render.views import VIEW_GRID_MAX

    monkeypatch.chdir(tmp_path)
    assert main([*command, "--grid", str(VIEW_GRID_MAX + 1)]) == 2
    err = capsys.readouterr().err
    assert f"--grid {VIEW_GRID_MAX + 1}: the views draw at most {VIEW_GRID_MAX} x {VIEW_GRID_MAX} nodes" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1 and os.listdir(tmp_path) == []


@pytest.mark.parametrize("command", ["plot", "tui", "serve"])
def test_the_views_help_states_the_grid_bound_they_enforce(command, capsys):
    """The help said "(at most 500) …, 2 to 2000": the views' bound and the option's, both."""
    from tui.render.views import VIEW_GRID_MAX

    with pytest.raises(SystemExit):
        main([command, "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert f"2 to {VIEW_GRID_MAX}" in text and "2000" not in text


def test_the_app_s_unlit_and_aspect_kept_views_can_be_drawn_again(tmp_path):
    """A 3-D pane's border names what differs from MATLAB's view ("az -52.5° el 37.5° · unlit ·
    aspect kept") for drawing it again with bezsurf plot, which had no option for the last two."""
    from tui.render.camera import Camera
    from tui.render.draw import render_scene, to_plain
    from tui.render.pipeline import build, load_data, scene_for

    scene = scene_for("surf", build(load_data("table1"), "franke"))
    pictures = set()
    for light, aspect in (("on", "fill"), ("off", "fill"), ("on", "keep")):
        out = tmp_path / f"{light}-{aspect}.html"
        assert main(["plot", "surf", "--size", "60x20", "--light", light, "--aspect", aspect, "--out", str(out)]) == 0
        camera = Camera(lighting=light == "on", keep_aspect=aspect == "keep")
        from tui.render.draw import to_html

        page = to_html(render_scene(scene, 60, 20, camera=camera), title=scene.title)
        assert out.read_text() == (page if page.endswith("\n") else page + "\n")  # (colours: html, not txt)
        pictures.add(out.read_text())
    assert len(pictures) == 3
    assert main(["plot", "surf", "--light", "off", "--out", str(tmp_path / "s.png")]) == 2


@pytest.mark.parametrize("view", ["triplot", "trimesh", "contour", "surf"])
def test_data_on_standard_input_is_titled_stdin_as_the_rest_of_the_cli_names_it(monkeypatch, capsys, view):
    """``plot --data -`` titled the picture by its spool's name: 'triplot: stdin.npy, 30 sites'."""
    import io
    import sys

    x, y = np.random.default_rng(5).random((2, 30))
    buffer = io.BytesIO()
    np.save(buffer, np.column_stack([x, y, x + y]))

    class Piped(io.TextIOWrapper):
        def isatty(self):
            return False

    monkeypatch.setattr(sys, "stdin", Piped(io.BytesIO(buffer.getvalue()), encoding="utf-8"))
    capsys.readouterr()
    assert main(["plot", view, "--data", "-", "--size", "80x24", "--grid", "8"]) == 0
    title = capsys.readouterr().out.splitlines()[0]
    assert f"{view}: <stdin>" in title and "stdin.npy" not in title


def test_a_figure_of_data_on_standard_input_is_titled_stdin(monkeypatch, tmp_path):
    pytest.importorskip("matplotlib")
    import io
    import sys
    import xml.etree.ElementTree as ET

    x, y = np.random.default_rng(6).random((2, 30))
    text = "".join(f"{a} {b} {a * b}\n" for a, b in zip(x.tolist(), y.tolist()))

    class Piped(io.TextIOWrapper):
        def isatty(self):
            return False

    monkeypatch.setattr(sys, "stdin", Piped(io.BytesIO(text.encode()), encoding="utf-8"))
    assert main(["plot", "contour", "--data", "-", "--grid", "8", "--out", str(tmp_path / "c.svg")]) == 0
    texts = ["".join(t.itertext()) for t in ET.parse(tmp_path / "c.svg").iter("{http://www.w3.org/2000/svg}text")]
    assert "contour: <stdin>" in texts  # it was "contour: stdin"


@pytest.mark.parametrize("argv", [[], ["--size", "60x16"], ["--out", "-"]])
def test_a_picture_for_a_closed_standard_output_is_one_line(monkeypatch, capsys, argv):
    """``bezsurf plot surf >&-`` (Python's sys.stdout is None then) ended in a traceback:
    'NoneType' object has no attribute 'isatty'."""
    import sys

    monkeypatch.setattr(sys, "stdout", None)
    assert main(["plot", "surf", "--grid", "8", *argv]) == 2
    err = capsys.readouterr().err
    assert err.strip() == "bezsurf: error: standard output is closed: give --out FILE for the picture"


@pytest.mark.parametrize("suffix", [".txt", ".svg"])
def test_a_picture_into_a_file_needs_no_standard_output(monkeypatch, capsys, tmp_path, suffix):
    """``bezsurf plot surf --out surf.txt >&-`` had the same traceback, writing nothing."""
    import sys

    if suffix == ".svg":
        pytest.importorskip("matplotlib")
    monkeypatch.setattr(sys, "stdout", None)
    out = tmp_path / f"surf{suffix}"
    assert main(["plot", "surf", "--grid", "8", "--out", str(out)]) == 0
    assert out.stat().st_size > 0 and f"wrote {out}" in capsys.readouterr().err
