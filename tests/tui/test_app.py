"""Pilot tests: every button and key, asserting on what the app drew and reported."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from textual.widgets import Button, Footer, Select

import engine
from tui import BezsurfApp
from tui.render.camera import Camera
from tui.render.views import auto_grid
from tui.widgets.controls import FILE_TRIMESH_NOTE, GRID_FIT, trimesh_id
from tui.widgets.plot_pane import BUSY_AFTER, TITLE_MARGIN, fit_title

from tui_helpers import Notes, ready, settle, shown

BIG = (140, 44)  # the size a person tries first (issue 11), wide enough for side-by-side axes


def make_app(**kwargs) -> BezsurfApp:
    return BezsurfApp(show_timings=False, **kwargs)

async def open_in_dialog(pilot, typed: str) -> None:
    """Press ``o``, type ``typed`` into the open dialog's path and press Enter, as a user does."""
    await pilot.press("o")
    await settle(pilot)
    pilot.app.screen.query_one("#data-path").value = typed
    await pilot.press("enter")
    await settle(pilot)



async def test_startup_draws_triplot_and_surf_reports_the_build_and_offers_every_control():
    """The first screen (one app for both halves: nothing here changes its state)."""
    app = make_app()
    async with app.run_test(size=BIG) as pilot:
        await ready(pilot)
        surf = app.built.surface
        tri = surf.triangulation
        assert app.axis1.scene.info == {"sites": 36, "triangles": tri.ntriangles, "edges": len(tri.edges)}
        # surf's grid follows the pane: the renderer's auto_grid at Axis 2's size, said in the border
        n = auto_grid("surf", *app.axis2.content_size)
        assert n > 33 and app.axis2.drawn.grid == (n, n)
        fine = app.axis2.scene.refine(n).info["Z"]
        np.testing.assert_allclose(fine, surf.grid(np.linspace(0, 1, n), np.linspace(0, 1, n)))
        assert app.axis2.full_title == f"surf: franke on a {n}x{n} grid (fits the pane)"
        # the border says as much as fits (Textual cuts nothing), the tooltip all of it
        assert app.axis2.border_title == fit_title("Axis 2", app.axis2.full_title, app.axis2.outer_size.width)
        assert len(app.axis2.border_title) <= app.axis2.outer_size.width - TITLE_MARGIN
        assert app.axis2.border_title.startswith(f"Axis 2 · surf: franke on a {n}x{n} grid")
        assert app.axis2.tooltip == f"Axis 2 · {app.axis2.full_title}"
        assert app.query_one("#grid", Select).value == GRID_FIT and app.grid_size is None
        expected = engine.errors(surf, engine.functions()["franke"])
        status = app.status.text
        for part in ("table1", "36 sites", f"{tri.ntriangles} triangles", "franke",
                     f"{engine.DEFAULT_ESTIMATOR} + {engine.DEFAULT_SCHEME}", "built in –",
                     f"max err {expected.max_error:.1e}", f"RMS {expected.rms_error:.1e}"):
            assert part in status
        # the picture handed to the pane is the scene at the pane's size
        assert (app.axis1.drawn.width, app.axis1.drawn.height) == tuple(app.axis1.content_size)
        assert "0.4" in app.axis1.drawn.plain and "x" in app.axis2.drawn.plain.split()
        assert app.controls.values("function") == list(engine.functions())
        for control in ("#triplot", "#mesh", "#surf", "#contour", "#clear", "#open"):
            assert str(app.query_one(control, Button).label).strip()
        for name in engine.functions():
            assert app.query_one(f"#{trimesh_id(name)}", Button)
        for select in ("#function", "#estimator", "#scheme", "#data", "#grid"):
            assert app.query_one(select, Select).value is not Select.NULL
        # every key has a binding with a tooltip; the footer shows those no control shows
        bindings = {b.id: b for b in BezsurfApp.BINDINGS}
        assert all(b.tooltip and b.id for b in bindings.values())
        footer = {(b.binding.key, b.binding.description) for b in app.screen.active_bindings.values() if b.binding.show}
        assert footer == {("left", "rotate"), ("plus", "zoom"), ("equals_sign", "zoom"), ("l", "light"),
                          ("a", "aspect"), ("r", "reset"), ("question_mark", "keys"), ("q", "quit")}
        # and each control names its own key in its label
        for control, key in (("#triplot", "t"), ("#mesh", "m"), ("#surf", "s"), ("#contour", "c"),
                             ("#clear", "x"), ("#open", "o")):
            assert f"[{key}]" in str(app.query_one(control, Button).label) and bindings[control[1:]].key == key
        labels = [str(label.render()) for label in app.query("#controls .control-label")]
        for name, key in (("Function", "f"), ("trimesh", "1-9"), ("Data set", "d"), ("Estimator", "e"),
                          ("Scheme", "p"), ("Grid", "g")):
            assert any(label.startswith(name) and label.endswith(f"[{key}]") for label in labels), (name, labels)


# listed in the menu or not; above the default's global multiquadric (300 sites), whose fit on
# 100 sites costs seconds of CPU and says nothing about which data set was built
@pytest.mark.parametrize("data", ["halton:1000", "uniform:500"])
async def test_the_data_set_given_at_startup_is_the_one_built(data):
    """``bezsurf tui --data …``: the data menu's initial table1 must not override it (listed
    choice or not)."""
    app = make_app(data=data)
    async with app.run_test(size=BIG) as pilot:
        await ready(pilot)
        assert app.built.data.spec == data and app.settings.data == data
        assert app.query_one("#data", Select).value == data
        assert f"{data} │" in app.status.text


async def test_axis2_buttons_draw_their_views_and_clear_empties_both_axes():
    app = make_app()
    async with app.run_test(size=BIG) as pilot:
        await ready(pilot)
        for view in ("mesh", "contour", "surf"):
            await pilot.click(f"#{view}")
            await settle(pilot)
            assert shown(app.axis2, view)
            assert app.axis2_view == view
        await pilot.click("#clear")
        await settle(pilot)
        assert shown(app.axis1, "empty") and shown(app.axis2, "empty")
        assert app.axis1_view is None and app.axis2_view is None
        await pilot.click("#triplot")
        await settle(pilot)
        assert shown(app.axis1, "triplot") and shown(app.axis2, "empty")


async def test_trimesh_buttons_lift_the_triangles_to_each_function():
    app = make_app()
    async with app.run_test(size=BIG) as pilot:
        await ready(pilot)
        for name, f in engine.functions().items():
            await pilot.click(f"#{trimesh_id(name)}")
            await settle(pilot)
            assert shown(app.axis1, "trimesh") and app.axis1.scene.info["function"] == name
            start = app.axis1.scene.lines.start
            np.testing.assert_allclose(start[:, 2], f(start[:, 0], start[:, 1]))


async def test_keys_draw_their_views():
    app = make_app()
    notes = Notes(app)
    names = list(engine.functions())
    async with app.run_test(size=BIG) as pilot:
        await ready(pilot)
        for key, view in (("m", "mesh"), ("c", "contour"), ("s", "surf")):
            await pilot.press(key)
            await settle(pilot)
            assert shown(app.axis2, view)
        for k in range(1, 7):
            await pilot.press(str(k))
            await settle(pilot)
            assert shown(app.axis1, "trimesh") and app.axis1.scene.info["function"] == names[k - 1]
        await pilot.press("x")
        await settle(pilot)
        assert shown(app.axis1, "empty") and shown(app.axis2, "empty")
        await pilot.press("t")
        await settle(pilot)
        assert shown(app.axis1, "triplot")
        assert len(names) < 9  # so that key 9 has no function
        await pilot.press("9")  # a warning, nothing else
        await settle(pilot)
        assert notes.count("no function 9") == 1
        assert shown(app.axis1, "triplot")


async def test_arrows_rotate_and_plus_minus_zoom_the_3d_views_and_leave_2d_views_alone():
    app = make_app(axis1="trimesh")
    async with app.run_test(size=BIG) as pilot:
        await ready(pilot, "trimesh", "surf")
        before = app.axis2.drawn.plain
        await pilot.press("left", "left", "up")
        expected = Camera().rotated(-15, 7.5)
        await settle(pilot)
        assert app.axis1.drawn.camera == expected and app.axis2.drawn.camera == expected
        assert app.axis2.drawn.plain != before
        await pilot.press("plus")
        await settle(pilot)
        assert app.axis2.drawn.camera.zoom == pytest.approx(1.25)
        await pilot.press("minus", "minus")
        await settle(pilot)
        assert app.axis2.drawn.camera.zoom == pytest.approx(0.8)
        await pilot.press("r")
        await settle(pilot)
        assert app.axis2.drawn.camera == Camera()
        assert app.axis2.drawn.plain == before  # back to MATLAB's view, same picture
        await pilot.press("t", "c")  # both axes 2-D: rotating turns the camera, redraws nothing
        await settle(pilot)
        drawn = app.axis1.drawn, app.axis2.drawn
        await pilot.press("right")
        await settle(pilot)
        assert (app.axis1.drawn, app.axis2.drawn) == drawn and drawn[0].scene.view == "triplot"
        assert drawn[1].scene.view == "contour" and app.camera == Camera().rotated(7.5, 0)


async def test_changing_the_function_estimator_scheme_and_data_rebuilds():
    app = make_app()
    async with app.run_test(size=BIG) as pilot:
        await ready(pilot)
        app.query_one("#function", Select).value = "cliff"
        await settle(pilot)
        assert app.built.function_name == "cliff"
        assert "cliff" in app.status.text and app.axis2.scene.info["function"] == "cliff"
        cliff = engine.functions()["cliff"]
        np.testing.assert_allclose(app.built.surface.z, cliff(app.built.surface.x, app.built.surface.y))
        app.query_one("#estimator", Select).value = "lsq"
        await settle(pilot)
        assert app.built.surface.estimator == "lsq"
        app.query_one("#scheme", Select).value = "clough-tocher"
        await settle(pilot)
        assert app.built.surface.scheme == "clough-tocher"
        assert "lsq + clough-tocher" in app.status.text
        app.query_one("#data", Select).value = "halton:1000"
        await settle(pilot)
        assert app.built.data.spec == "halton:1000"
        assert "1000 sites" in app.status.text and app.axis1.scene.info["sites"] == 1000


async def test_grid_select_changes_the_surface_views_only():
    app = make_app(axis2="mesh")
    async with app.run_test(size=BIG) as pilot:
        await ready(pilot, "triplot", "mesh")
        built = app.built
        app.query_one("#grid", Select).value = 17
        await settle(pilot)
        assert shown(app.axis2, "mesh") and app.axis2.scene.info["grid"] == (17, 17)
        assert app.built is built
        assert len(app.axis2.scene.lines) == 2 * 16 * 17
        assert app.axis2.full_title == "mesh: franke on a 17x17 grid" and app.axis2.border_title.endswith("17x17 grid")
        app.query_one("#grid", Select).value = GRID_FIT  # back to following the pane
        await settle(pilot)
        n = auto_grid("mesh", *app.axis2.content_size)
        assert app.grid_size is None and app.axis2.drawn.grid == (n, n) != (17, 17)
        assert app.axis2.full_title.endswith(f"on a {n}x{n} grid (fits the pane)")


async def test_function_menu_opens_from_the_keyboard():
    app = make_app()
    async with app.run_test(size=BIG) as pilot:
        await ready(pilot)
        await pilot.press("f")
        select = app.query_one("#function", Select)
        assert select.expanded
        await pilot.press("down", "enter")
        await settle(pilot)
        assert app.built.function_name == list(engine.functions())[1]


async def test_newest_request_wins():
    app = make_app()
    async with app.run_test(size=BIG) as pilot:
        await ready(pilot)
        for name in ("cliff", "saddle", "steep"):
            app.query_one("#function", Select).value = name
        await settle(pilot)
        assert app.settings.function == "steep"
        assert app.built.function_name == "steep" and "steep" in app.status.text
        assert app.axis2.scene.info["function"] == "steep"


async def test_open_dialog_accepts_a_data_spec():
    app = make_app()
    async with app.run_test(size=BIG) as pilot:
        await ready(pilot)
        await pilot.press("o")
        await settle(pilot)
        assert app.screen.query("#data-path")
        await pilot.press(*"uniform:50", "enter")
        await settle(pilot)
        assert app.built.data.spec == "uniform:50" and app.settings.data == "uniform:50"
        assert "50 sites" in app.status.text
        assert app.query_one("#data", Select).value == "uniform:50"  # offered in the menu now


async def test_open_dialog_accepts_a_file_whose_z_is_reconstructed(tmp_path):
    rng = np.random.default_rng(2)
    x, y = rng.random(40), rng.random(40)
    path = tmp_path / "scan.csv"
    np.savetxt(path, np.column_stack([x, y, x - y]), delimiter=",", header="x,y,z", comments="")
    app = make_app()
    async with app.run_test(size=BIG) as pilot:
        await ready(pilot)
        await open_in_dialog(pilot, str(path))
        assert app.built.data.is_file
        assert "scan.csv" in app.status.text and "z from file" in app.status.text and "residual" in app.status.text
        assert app.built.residual < 1e-9
        assert app.query_one("#function", Select).disabled


async def test_opening_a_data_file_again_after_editing_it_shows_the_new_contents(tmp_path):
    """A file re-opened (with ``o``, or from the data menu after another data set) is read
    again when it has changed: the app showed the first contents for ever, with the status
    line naming the file as if it were the new one."""
    rng = np.random.default_rng(4)
    x, y = rng.random(30), rng.random(30)
    path = tmp_path / "scan.csv"

    def write(offset: float) -> None:
        np.savetxt(path, np.column_stack([x, y, x + offset]), delimiter=",", header="x,y,z", comments="")

    write(0.0)
    app = make_app()
    async with app.run_test(size=BIG) as pilot:
        await ready(pilot)
        app.open_data(str(path))
        await settle(pilot)
        assert app.built.data.is_file and float(np.max(app.built.surface.z)) < 1.5
        write(100.0)
        await open_in_dialog(pilot, str(path))
        np.testing.assert_allclose(app.built.surface.z, x + 100.0)
        assert shown(app.axis2, "surf") and np.nanmin(app.axis2.scene.info["Z"]) > 99
        write(-50.0)
        app.open_data("table1")
        await settle(pilot)
        app.query_one("#data", Select).value = str(path)
        await settle(pilot)
        np.testing.assert_allclose(app.built.surface.z, x - 50.0)


def rendered(widget) -> list[str]:
    """The rows of text ``widget`` puts on the screen, its border included."""
    from textual.geometry import Region

    return [strip.text for strip in widget.render_lines(Region(0, 0, *widget.outer_size))]


@pytest.mark.parametrize("name", ["\x1b[2J\x1b[41mPWN.csv", "[red on blue]r.csv", "[@click=app.quit]q.csv"])
async def test_a_data_file_name_is_shown_as_it_is_never_as_terminal_codes_or_markup(tmp_path, name):
    """A file's name reached the terminal raw in the pane titles and the status line (a name
    with ``ESC [2J`` cleared the screen), and was read as Textual markup in the titles
    ("[red on blue]r.csv" showed as a red "r.csv"; "[@click=app.quit]" made the title quit)."""
    path = tmp_path / name
    path.write_text("x,y,z\n0,0,0\n1,0,1\n0,1,1\n")
    shown_name = name.replace("\x1b", "\\x1b")
    app = make_app()
    notes = Notes(app)
    async with app.run_test(size=BIG, notifications=True) as pilot:
        await ready(pilot)
        app.open_data(str(path))
        await settle(pilot)
        assert app.built.data.is_file and not notes.messages
        for widget in (app.axis1, app.axis2, app.status):
            text = "\n".join(rendered(widget))
            assert "\x1b" not in text and shown_name in text, (widget, text[:200])
        app.open_data(str(tmp_path / f"missing {name}"))  # a notification quotes the name
        await settle(pilot)
        await pilot.pause()  # the toast is mounted after the notification (call_later)
        assert notes.count("missing") == 1
        toasts = app.screen.query("Toast")
        text = "\n".join("\n".join(rendered(toast)) for toast in toasts)
        assert f"missing {shown_name}" in text.replace("\n", "") and "\x1b" not in text


async def test_a_data_file_s_trimesh_is_of_its_own_z_never_a_test_function_at_its_coordinates(tmp_path):
    """The test functions live on [0, 1]^2 and are sampled at generated sites: evaluated at a
    file's (say UTM) coordinates they are meaningless, so for a file trimesh shows its z."""
    rng = np.random.default_rng(3)
    x, y = 4.5e5 + 100 * rng.random(30), 5.2e6 + 100 * rng.random(30)
    z = 0.01 * (x - 4.5e5) + 0.02 * (y - 5.2e6)
    path = tmp_path / "utm.csv"
    np.savetxt(path, np.column_stack([x, y, z]), delimiter=",", header="x,y,z", comments="")
    app = make_app()
    notes = Notes(app)
    async with app.run_test(size=BIG) as pilot:
        await ready(pilot)
        await pilot.press("2")  # trimesh of cliff on table1's generated sites
        await settle(pilot)
        assert shown(app.axis1, "trimesh") and app.axis1.scene.info["function"] == "cliff"
        app.open_data(str(path))
        await settle(pilot)
        # the cliff trimesh became the file's z, and the panel offers only that
        assert app.built.data.is_file and app.axis1_view == ("trimesh", None)
        assert shown(app.axis1, "trimesh") and app.axis1.scene.info["function"] == "utm.csv"
        start = app.axis1.scene.lines.start
        np.testing.assert_allclose(start[:, 2], 0.01 * (start[:, 0] - 4.5e5) + 0.02 * (start[:, 1] - 5.2e6))
        assert not app.query_one("#trimesh-buttons").display and app.query_one("#trimesh-data").display
        note = app.query_one("#trimesh-note")
        assert "generated sites" in str(note.render())
        # the note wraps inside the control column, whole (it was one line cut at the column's edge)
        column = app.query_one("#controls").scrollable_content_region
        assert note.region.x + note.region.width <= column.x + column.width
        assert note.region.width * note.region.height >= len(FILE_TRIMESH_NOTE)
        await pilot.press("t")
        await settle(pilot)
        await pilot.press("3")  # saddle: refused with the reason, axis 1 unchanged
        await settle(pilot)
        assert notes.count("Test functions apply to generated sites") == 1 and shown(app.axis1, "triplot")
        await pilot.press("1")
        await settle(pilot)
        assert shown(app.axis1, "trimesh") and app.axis1.scene.info["function"] == "utm.csv"
        await pilot.press("t")
        await settle(pilot)
        await pilot.click("#trimesh-data")
        await settle(pilot)
        assert shown(app.axis1, "trimesh") and app.axis1.scene.info["function"] == "utm.csv"
        app.open_data("table1")  # generated sites again: one button per function
        await settle(pilot)
        assert app.query_one("#trimesh-buttons").display and not app.query_one("#trimesh-data").display
        await pilot.press("3")
        await settle(pilot)
        assert app.axis1.scene.info["function"] == "saddle"


async def test_bad_data_is_reported_and_the_state_kept(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y,z\n1,2,3\nfoo,bar,baz\n")
    app = make_app()
    notes = Notes(app)
    async with app.run_test(size=BIG) as pilot:
        await ready(pilot)
        built = app.built
        app.open_data(str(bad))
        await settle(pilot)
        assert notes.count("bad.csv") == 1
        assert app.built is built and app.settings.data == "table1"
        assert app.query_one("#data", Select).value == "table1"
        assert shown(app.axis1, "triplot") and shown(app.axis2, "surf")
        # a PLY cut after its header (issue 10 §4: once "building broken.ply" for ever)
        ply = tmp_path / "broken.ply"
        ply.write_text("ply\nformat ascii 1.0\nelement vertex 3\n")
        app.open_data(str(ply))
        await settle(pilot)
        assert notes.count("broken.ply") == 1 and app.status.busy == ""
        assert app.built is built and app.settings.data == "table1"
        # what could not be read is not offered in the data menu (choosing it failed again)
        app.open_data("halton:abc")
        await settle(pilot)
        assert notes.count("halton:abc") == 1
        assert not {str(bad), str(ply), "halton:abc"} & set(app.controls.values("data"))
        assert app.query_one("#data", Select).value == "table1"
        await pilot.press("q")  # and q still quits
        await pilot.pause()
        assert app.return_code == 0 and not app.is_running


class BrokenPlugin:
    """A plugin whose test function raises when sampled."""

    @engine.hookimpl
    def bezsurf_test_functions(self, register):
        def explode(x, y):
            raise RuntimeError("this plugin is broken")

        register(engine.TestFunction(name="broken", f=explode))


@pytest.fixture
def broken_registry():
    from engine.registry import build_registry, set_default_registry

    set_default_registry(build_registry([("broken", BrokenPlugin(), "test")]))
    try:
        yield
    finally:
        set_default_registry(None)


async def test_a_plugin_that_raises_leaves_the_app_alive_with_a_notification(broken_registry):
    app = make_app(axis2="mesh")
    notes = Notes(app)
    async with app.run_test(size=BIG) as pilot:
        await ready(pilot, "triplot", "mesh")
        built, status = app.built, app.status.text
        assert "broken" in app.controls.values("function")
        app.query_one("#function", Select).value = "broken"
        await settle(pilot)
        assert notes.count("this plugin is broken") == 1
        # the plugin named as the command line names it, without Python's class name in front
        assert notes.count(": plugin 'broken': test function 'broken' raised RuntimeError") == 1
        assert notes.count("PluginError") == 0
        assert app.built is built and app.status.text == status
        assert app.query_one("#function", Select).value == "franke"
        await pilot.click(f"#{trimesh_id('broken')}")
        await settle(pilot)
        assert notes.count("this plugin is broken") == 2
        assert shown(app.axis1, "triplot") and app.axis1_view == ("triplot", None)
        await pilot.press("s")  # and the app still works
        await settle(pilot)
        assert shown(app.axis2, "surf")


def titles_fit(pane, view: str) -> bool:
    """The pane's border names ``view`` and fits its width, with nothing cut by Textual."""
    title = pane.border_title
    return (len(title) <= pane.outer_size.width - TITLE_MARGIN and "…" not in title
            and title.removeprefix(f"{pane.label} · ").startswith(f"{view}:") and pane.full_title.startswith(view))


async def test_the_footer_fits_at_80_columns_whatever_has_focus():
    """Every key the footer shows is on screen at 80 x 24 (it used to scroll, cutting "function"
    to "funct" and hiding the camera keys), with the plot, a button or a menu focused."""
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await ready(pilot)
        footer = app.query_one(Footer)
        for focus in ("#axis2", "#mesh", "#function", "#axis1"):
            app.set_focus(app.query_one(focus))
            await settle(pilot)
            shown = {b.binding.action for b in app.screen.active_bindings.values() if b.binding.show}
            # a focus change recomposes the footer after the next refresh: wait for its keys
            for _ in range(100):
                keys = list(footer.query("FooterKey"))
                if len(keys) > len(shown):  # (and the palette's)
                    break
                await pilot.pause(0.02)
            assert len(keys) >= len(shown) >= 5, (focus, len(keys), shown)  # (a menu takes the arrows)
            assert footer.max_scroll_x == 0 and footer.virtual_size.width <= footer.size.width, focus
            for key in keys:
                assert footer.region.x <= key.region.x and key.region.right <= footer.region.right, (focus, key.region)
            # and no two keys share a column
            spans = sorted((key.region.x, key.region.right) for key in keys)
            assert all(a_end <= b_start for (_, a_end), (b_start, _) in zip(spans, spans[1:])), (focus, spans)
        # ? opens the keys panel, which lists the keys the footer leaves out, and closes it
        app.set_focus(app.query_one("#axis2"))
        await pilot.press("question_mark")
        await settle(pilot)
        assert app.screen.query("HelpPanel")
        await pilot.press("question_mark")
        await settle(pilot)
        assert not app.screen.query("HelpPanel")


async def test_layout_side_by_side_when_wide_and_stacked_when_narrow_and_titles_always_fit():
    app = make_app()
    async with app.run_test(size=BIG) as pilot:
        await ready(pilot)
        a1, a2 = app.axis1.region, app.axis2.region
        assert a2.x > a1.x and a2.y == a1.y
        assert titles_fit(app.axis1, "triplot") and titles_fit(app.axis2, "surf")
        await pilot.resize_terminal(80, 24)
        await settle(pilot)
        assert app.axis2.region.y > app.axis1.region.y
        a1, a2 = app.axis1.region, app.axis2.region
        assert a2.x == a1.x and a1.width >= 40
        for pane in (app.axis1, app.axis2):
            assert (pane.drawn.width, pane.drawn.height) == tuple(pane.content_size)
            assert pane.drawn.plain.count("\n") == pane.drawn.height - 1
        assert len(app.status.text) <= 78 and "max" in app.status.text
        # 80 columns: the long titles lose words, never the view, the function or the grid
        assert titles_fit(app.axis1, "triplot") and titles_fit(app.axis2, "surf")
        n = app.axis2.drawn.grid[0]
        assert app.axis2.border_title == f"Axis 2 · surf: franke on a {n}x{n} grid"  # no parenthesis
        assert app.axis2.full_title == f"surf: franke on a {n}x{n} grid (fits the pane)"
        await pilot.press("1", "c")
        await settle(pilot)
        assert titles_fit(app.axis1, "trimesh") and titles_fit(app.axis2, "contour")
        for size, views in ((BIG, ("trimesh", "contour")), ((240, 70), ("trimesh", "mesh"))):
            await pilot.resize_terminal(*size)
            if views[1] == "mesh":
                await pilot.press("m")
            await settle(pilot)
            assert titles_fit(app.axis1, views[0]) and titles_fit(app.axis2, views[1])
        assert app.axis2.border_title == f"Axis 2 · {app.axis2.full_title}"  # room for all of it at 240
        assert app.axis2.region.x > app.axis1.region.x


def test_fit_title_examples():
    import doctest

    import tui.widgets.plot_pane as plot_pane

    result = doctest.testmod(plot_pane)
    assert result.attempted >= 3 and result.failed == 0


async def test_theme_change_redraws_for_a_light_background():
    app = make_app()
    async with app.run_test(size=BIG) as pilot:
        await ready(pilot)
        assert app.axis1.drawn.dark
        app.theme = "textual-light"
        await settle(pilot)
        assert not app.axis1.drawn.dark and not app.axis2.drawn.dark


async def test_a_drawing_failure_is_a_notification_not_a_crash_and_a_slow_one_says_drawing(monkeypatch):
    import tui.render.draw as draw

    app = make_app()
    notes = Notes(app)
    async with app.run_test(size=BIG) as pilot:
        await ready(pilot)
        drawn = app.axis2.drawn

        def broken(*args, **kwargs):
            raise RuntimeError("renderer bug")

        monkeypatch.setattr(draw, "draw_scene", broken)
        await pilot.press("m")
        await settle(pilot)
        assert notes.count("renderer bug") == 1
        assert app.axis2.drawn is drawn  # the old picture stays
        monkeypatch.undo()
        await pilot.press("c")
        await settle(pilot)
        assert shown(app.axis2, "contour")
        # a drawing slower than BUSY_AFTER says so in the border until its picture is up
        release, real = threading.Event(), draw.draw_scene

        def slow(*args, **kwargs):
            release.wait(10)
            return real(*args, **kwargs)

        monkeypatch.setattr(draw, "draw_scene", slow)
        await pilot.press("s")
        await pilot.pause(2 * BUSY_AFTER)
        assert app.axis2.border_subtitle == "drawing…" and app.axis2_view == "surf"
        assert app.axis2.view == "contour"  # the old picture stays until the new one is drawn
        release.set()
        await settle(pilot)
        assert shown(app.axis2, "surf") and app.axis2.border_subtitle == ""


async def test_unknown_start_up_settings_fall_back_to_the_default_with_a_notification():
    app = make_app(function="nope", grid=40)
    notes = Notes(app)
    async with app.run_test(size=BIG) as pilot:
        await ready(pilot)
        assert notes.count("nope") == 1
        assert app.built.function_name == "franke" and app.settings.function == "franke"
        assert app.query_one("#grid", Select).value == 40 and app.axis2.scene.info["grid"] == (40, 40)


def test_bezsurf_tui_follows_the_pane_unless_given_a_grid():
    from tui.cli.main import build_parser

    assert build_parser().parse_args(["tui"]).grid is None
    assert build_parser().parse_args(["tui", "--grid", "40"]).grid == 40


@pytest.mark.parametrize("key", ["q", "ctrl+c"])
async def test_q_and_ctrl_c_quit(key):
    app = make_app()
    async with app.run_test(size=BIG) as pilot:
        await ready(pilot)
        await pilot.press(key)
        await pilot.pause()
        assert app.return_code == 0 and not app.is_running


# A build that never returns must not keep bezsurf alive after ``q``: neither a reader stuck on
# a file that never ends (a FIFO, a dead network mount) nor an estimator plugin whose hook hangs.
# The apps run headless, one after the other, in a child process, which has to end by itself.
HANGING_BUILDS = r"""
import asyncio, threading, time
import engine
import tui.render.pipeline as pipeline
from engine.registry import build_registry, set_default_registry
from tui import BezsurfApp

entered = threading.Event()


def hang(*args, **kwargs):
    entered.set()
    time.sleep(600)


async def press_q_during_the_build(pilot):
    assert await asyncio.to_thread(entered.wait, 120), "the build never reached the hanging call"
    assert pilot.app.status.busy.startswith("building")
    await pilot.press("q")


def run(app):
    entered.clear()
    app.run(headless=True, size=(120, 40), auto_pilot=press_q_during_the_build)
    print("quit", app.return_code, flush=True)


read = pipeline.load_data
pipeline.load_data = lambda spec, **options: hang() if spec == "stuck.ply" else read(spec, **options)
run(BezsurfApp(data="stuck.ply"))


class Sleepy:
    @engine.hookimpl
    def bezsurf_derivative_estimators(self, register):
        register(engine.DerivativeEstimator(name="sleepy", estimate=hang))


set_default_registry(build_registry([("sleepy", Sleepy(), "test")]))
run(BezsurfApp(estimator="sleepy"))
"""


def test_q_quits_while_a_reader_or_a_plugin_hangs_the_build():
    import os
    import subprocess
    import sys
    import time

    started = time.monotonic()
    # the limits are far from the 600 s a waited-for call takes, not near the run's own few
    # seconds: at load 13 the run took 17 s of wall time, and 30 s was the limit
    done = subprocess.run([sys.executable, "-c", HANGING_BUILDS], capture_output=True, text=True, timeout=400,
                          env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split() == ["quit", "0", "quit", "0"]
    assert time.monotonic() - started < 300  # the 600 s calls were abandoned, not waited for


def test_one_triangle_is_one_triangle_in_the_status_line_and_the_triplot_title():
    """Three sites gave "1 triangles" in the status line and in triplot's title."""
    from tui.render.pipeline import axis1_scene, build, load_data
    from tui.widgets.status_line import status_text

    built = build(load_data("halton:3"), "franke")
    assert " │ 1 triangle │ " in status_text(built, show_timings=False)
    assert axis1_scene("triplot", built).title == "triplot: halton:3, 3 sites, 1 triangle"


class LongNamesPlugin:
    """Test functions with names as long as names may be (64 characters)."""

    @engine.hookimpl
    def bezsurf_test_functions(self, register):
        for name in ("wrongshape", "a_rather_long_function_name", "x" * 64):
            register(engine.TestFunction(name=name, f=lambda x, y: x + y))


async def test_a_long_function_name_keeps_its_trimesh_button_on_one_row():
    """A plugin function of 9+ letters made its trimesh button several rows tall, the key on a
    row of its own and the name broken mid-word ("7" / "wrongsha" / "pe"; 9 rows for 64)."""
    from textual.geometry import Region

    from engine.registry import build_registry, set_default_registry

    set_default_registry(build_registry([("long", LongNamesPlugin(), "test")]))
    try:
        app = make_app()
        async with app.run_test(size=BIG) as pilot:
            await ready(pilot)
            for key, name in enumerate(("wrongshape", "a_rather_long_function_name", "x" * 64), start=7):
                button = app.query_one(f"#{trimesh_id(name)}", Button)
                rows = [strip.text for strip in button.render_lines(Region(0, 0, *button.outer_size))]
                assert button.outer_size.height == 1 and rows[0].strip().startswith(f"{key} {name[:5]}"), rows
                assert name in str(button.tooltip)
    finally:
        set_default_registry(None)


@pytest.mark.parametrize("driver", [None, "textual.drivers.web_driver:WebDriver"])
def test_bezsurf_tui_without_a_terminal_says_so_instead_of_running_for_ever(monkeypatch, capsys, driver):
    """``bezsurf < /dev/null 2> log`` (a script, cron) ran the app for ever, writing its control
    codes into the log, with no way to quit it; bezsurf serve's pages (TEXTUAL_DRIVER, pipes on
    purpose) still get the app."""
    import io
    import sys

    from tui.cli.main import main

    started = []
    monkeypatch.setattr(BezsurfApp, "run", lambda self, *a, **k: started.append(self))
    monkeypatch.setattr(sys, "__stdin__", io.StringIO(""))  # not a terminal, whatever pytest runs in
    if driver is None:
        monkeypatch.delenv("TEXTUAL_DRIVER", raising=False)
    else:
        monkeypatch.setenv("TEXTUAL_DRIVER", driver)
    code = main(["tui"])
    err = capsys.readouterr().err
    if driver is None:
        assert code == 2 and not started and err.count("\n") == 1 and "needs a terminal" in err and "bezsurf plot" in err
    else:
        assert code == 0 and len(started) == 1


@pytest.mark.parametrize("typed", ["~/my scan.csv", "'{dir}/my scan.csv' ", '"{dir}/my scan.csv"', "{dir}/my\\ scan.csv"])
async def test_the_open_dialog_reads_a_path_as_typed_in_a_shell_or_dropped_on_the_terminal(tmp_path, monkeypatch,
                                                                                           typed):
    """"~/scan.csv" typed in the dialog said "no such file" (no shell expands ~ there), and so
    did a file dropped on the terminal, which pastes its path quoted or with backslashes."""
    monkeypatch.setenv("HOME", str(tmp_path))
    path = tmp_path / "my scan.csv"
    path.write_text("x,y,z\n0,0,0\n1,0,1\n0,1,1\n1,1,3\n")
    app = make_app()
    notes = Notes(app)
    async with app.run_test(size=BIG) as pilot:
        await ready(pilot)
        await open_in_dialog(pilot, typed.format(dir=tmp_path))
        assert not notes.messages and app.built.data.is_file and "my scan.csv" in app.status.text
        assert app.built.data.spec == str(path)


async def test_the_keys_panel_says_what_ctrl_c_does_and_it_does_it():
    """The keys panel listed ^c as "Copy selected text" (Textual's screen binding), but with
    nothing selected ctrl+c quits the app: now one binding, described as both."""
    app = make_app()
    async with app.run_test(size=BIG) as pilot:
        await ready(pilot)
        await pilot.press("question_mark")
        await pilot.pause()
        assert app.screen.query("HelpPanel")
        binding = app.active_bindings["ctrl+c"].binding
        assert "copy" in binding.description and "quit" in binding.description
        copied = []
        app.copy_to_clipboard = copied.append
        app.screen.get_selected_text = lambda: "0.25"
        await pilot.press("ctrl+c")
        await pilot.pause()
        assert copied == ["0.25"] and app.is_running
        app.screen.get_selected_text = lambda: None
        await pilot.press("ctrl+c")
        await pilot.pause()
        assert app.return_code == 0 and not app.is_running


async def test_a_turned_3d_view_says_where_it_is_seen_from():
    """The app set its sub_title to the camera's angles, but it has no header: they were shown
    nowhere, and a view turned with the arrow keys could not be drawn again with ``bezsurf plot
    --azimuth --elevation``. Each 3-D pane says them in its bottom border once off the default."""
    app = make_app(axis1="trimesh", axis2="contour")
    async with app.run_test(size=BIG) as pilot:
        await ready(pilot, axis1="trimesh", axis2="contour")
        assert str(app.axis1.border_subtitle) == ""  # MATLAB's default view: nothing to say
        for key in ("left", "left", "up", "plus", "l"):
            await pilot.press(key)
        await settle(pilot)
        assert str(app.axis1.border_subtitle) == "az -52.5° el 37.5° zoom 1.25 · unlit"
        assert app.axis1.drawn.camera.azimuth == -52.5
        assert str(app.axis2.border_subtitle) == ""  # contour is 2-D: no camera
        await pilot.press("r", "l")
        await settle(pilot)
        assert str(app.axis1.border_subtitle) == ""


async def test_a_data_file_s_messages_name_no_test_function(tmp_path):
    """A file is built from its own z: "Could not build scan.csv / franke / …" and "building
    scan.csv / franke / …" said it was sampled from the function still selected in the menu."""
    collinear = tmp_path / "line.csv"
    t = np.linspace(0.0, 1.0, 10)
    np.savetxt(collinear, np.column_stack([t, 2 * t, t * t]), delimiter=",", header="x,y,z", comments="")
    app = make_app()
    notes = Notes(app)
    async with app.run_test(size=BIG) as pilot:
        await ready(pilot)
        busy = []
        app.status.watch_busy = lambda: busy.append(app.status.busy)
        app.open_data(str(collinear))
        await settle(pilot)
        assert busy[0] == f"building {collinear} / auto + bezier-c1…"
        [note] = [m for m in notes.messages if "line.csv" in m]
        assert note.startswith(f"Could not build {collinear} / auto + bezier-c1: ") and "franke" not in note
        assert "collinear" in note
        app.open_data("halton:abc")  # a generated set still names its function
        await settle(pilot)
        assert any(m.startswith("Could not build halton:abc / franke / auto + bezier-c1") for m in notes.messages)


async def test_a_trimesh_key_pressed_while_the_engine_loads_is_kept(monkeypatch):
    """Pressed in the first second, before the test functions were known, "2" said "there is
    no function 2: 0 are registered" and was lost; it now shows function 2's trimesh."""
    import threading

    release = threading.Event()
    functions = engine.functions

    def slow_functions(*args, **kwargs):
        assert release.wait(30)
        return functions(*args, **kwargs)

    monkeypatch.setattr(engine, "functions", slow_functions)
    app = make_app()
    notes = Notes(app)
    async with app.run_test(size=BIG) as pilot:
        await pilot.pause()
        assert not app.engine_ready
        await pilot.press("2")
        release.set()
        await settle(pilot)
        assert app.axis1_view == ("trimesh", "cliff") and shown(app.axis1, "trimesh")
        assert not notes.count("there is no function")


async def test_a_result_that_arrives_while_the_app_closes_is_dropped_not_raised():
    """A build (or the engine) finishing after ``q`` meets widgets being removed: with textual
    8.0 a page closed while the app started ended it with NoMatches and status 1. Each worker
    result is delivered only while the widgets are there."""
    app = make_app()
    async with app.run_test(size=BIG) as pilot:
        await ready(pilot)
        built, settings, generation = app.built, app.settings, app._build_generation
        await app.query_one("#status").remove()  # as the app's closing removes it
        app._build_done(generation, settings, built)
        app._build_failed(generation, settings, ValueError("late"))
        app._engine_failed(RuntimeError("late"))
        assert app.built is built


async def test_a_file_with_nan_rows_is_refused_with_advice_the_app_can_follow_and_opens_with_the_box_ticked(tmp_path):
    """The readers' message ends "fix them, or pass --drop-nan (drop_nan=True)": in the app
    there is nothing to pass (the dialog had no such choice). The notification now points at
    the open dialog's box, and ticking it reads the file without those rows."""
    path = tmp_path / "holes.csv"
    path.write_text("x,y,z\n0,0,1\n1,0,2\n0,1,nan\n1,1,3\n0.5,0.5,2\n0.2,0.8,\n")
    app = make_app()
    notes = Notes(app)
    async with app.run_test(size=BIG) as pilot:
        await ready(pilot)
        await open_in_dialog(pilot, str(path))
        (message,) = [m for m in notes.messages if "holes.csv" in m]
        assert "--drop-nan" not in message and "drop_nan" not in message, message
        assert "open the file again (o) with “leave out rows with NaN or missing values” ticked" in message
        assert not app.built.data.is_file  # kept the previous surface
        await pilot.press("o")
        await settle(pilot)
        app.screen.query_one("#data-path").value = str(path)
        await pilot.click("#data-drop-nan")
        await pilot.press("enter")
        await settle(pilot)
        assert app.built.data.is_file and len(app.built.surface.x) == 4
        assert "holes.csv" in app.status.text


def test_bezsurf_tui_with_a_bad_data_file_fails_on_the_command_line_and_a_good_one_is_read_once(
        monkeypatch, capsys, tmp_path):
    """``bezsurf tui --data holes.csv`` (NaN rows) opened the app on table1 with a notification
    ("Showing table1 / franke instead"), its advice for the command line just left. It is one
    line naming the file and line, exit 2, as ``--data nosuch.csv`` is; with --drop-nan the app
    opens with the rows read on the command line (not read a second time)."""
    from tui.cli.main import main
    from tui.render import pipeline

    bad = tmp_path / "holes.csv"
    bad.write_text("x,y,z\n0,0,1\n1,0,2\n0,1,nan\n1,1,3\n0.5,0.5,2\n")
    started = []
    monkeypatch.setattr(BezsurfApp, "run", lambda self, *a, **k: started.append(self))
    monkeypatch.setenv("TEXTUAL_DRIVER", "textual.drivers.web_driver:WebDriver")  # as if on a terminal
    code = main(["tui", "--data", str(bad)])
    err = capsys.readouterr().err
    assert code == 2 and not started and err.count("\n") == 1
    assert "holes.csv" in err and "line 4" in err and "--drop-nan" in err
    reads = []
    load_data = pipeline.load_data
    monkeypatch.setattr(pipeline, "load_data", lambda *a, **k: reads.append(a) or load_data(*a, **k))
    assert main(["tui", "--data", str(bad), "--drop-nan"]) == 0 and len(started) == 1 and len(reads) == 1
    app = started[0]
    assert app._load_data(str(bad)).x.size == 4 and len(reads) == 1  # the app has it already


async def test_the_open_dialog_of_a_short_terminal_scrolls_to_what_it_cannot_show():
    """At 50 x 16 the dialog showed its sentence and the path field only: the file tree, the
    NaN box and the Open / Cancel buttons were cut off, out of reach (Tab focused them unseen).
    The dialog scrolls: each control focused is shown."""
    app = make_app()
    async with app.run_test(size=(50, 16)) as pilot:
        await settle(pilot)
        await pilot.press("o")
        await settle(pilot)
        dialog = app.screen.query_one("#data-dialog")
        for control in ("#data-tree", "#data-drop-nan", "#data-open", "#data-cancel"):
            widget = app.screen.query_one(control)
            widget.focus()
            await pilot.pause()
            await pilot.pause()
            assert widget.region.intersection(dialog.content_region).height >= 1, control  # on screen
        await pilot.press("escape")


def test_a_piped_file_read_again_with_other_options_keeps_the_name_it_was_given(tmp_path):
    """``bezsurf tui --data <(zcat scan.xyz.gz)`` spools the pipe to a temporary copy; the app's
    titles call it by the pipe's path, also once read again with NaN rows left out."""
    from tui.render.pipeline import load_data

    copy = tmp_path / "63"
    x, y = np.random.default_rng(7).random((2, 12))
    np.savetxt(copy, np.column_stack([x, y, x - y]))
    app = BezsurfApp(data=str(copy), data_set=load_data(str(copy), name="/dev/fd/63"))
    assert app._load_data(str(copy)).label == "63" and app._load_data(str(copy)).name == "/dev/fd/63"
    app.read_options["drop_nan"] = True  # as the open dialog's box sets it: a second reading
    again = app._load_data(str(copy))
    assert again.name == "/dev/fd/63" and again.label == "63"
