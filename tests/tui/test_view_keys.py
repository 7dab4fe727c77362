"""The app's keys for the renderer's options: ``l`` lighting, ``a`` aspect kept, ``r`` reset."""

from __future__ import annotations

from tui import BezsurfApp

from tui_helpers import ready, settle


async def test_l_switches_the_light_a_the_aspect_and_r_resets_only_the_angle_and_zoom():
    """One app: the first half ends where it started (light on, aspect free), the second
    half starts from there."""
    app = BezsurfApp(show_timings=False)
    async with app.run_test(size=(140, 44)) as pilot:
        await ready(pilot)
        assert app.camera.lighting and not app.camera.keep_aspect
        lit = app.axis2.drawn.ansi
        await pilot.press("l")
        await settle(pilot)
        assert not app.axis2.drawn.camera.lighting and app.axis2.drawn.ansi != lit
        await pilot.press("a")
        await settle(pilot)
        assert app.axis2.drawn.camera.keep_aspect and app.camera.keep_aspect
        await pilot.press("l", "a")
        await settle(pilot)
        assert app.axis2.drawn.camera.lighting and not app.axis2.drawn.camera.keep_aspect
        assert app.axis2.drawn.ansi == lit

        await pilot.press("l", "a", "left", "plus", "r")
        await settle(pilot)
        camera = app.camera
        assert (camera.azimuth, camera.elevation, camera.zoom) == (-37.5, 30.0, 1.0)
        assert not camera.lighting and camera.keep_aspect
        assert app.axis2.drawn.camera == camera  # and the pane drew with it


def test_bezsurf_tui_help_lists_every_key_of_the_app():
    """``bezsurf tui --help`` listed the keys "also shown in the app's footer" without the
    footer's l (light), a (aspect) and ? (every key)."""
    from tui.app import BezsurfApp
    from tui.cli.tui_command import EPILOG

    words = EPILOG.split("examples:")[0].split()
    names = {"left": "arrows", "right": "arrows", "up": "arrows", "down": "arrows", "plus": "+", "minus": "-",
             "question_mark": "?", "ctrl+c": "q"}
    for binding in BezsurfApp.BINDINGS:
        key = binding.key.split(",")[0]
        key = "1-9" if key.isdigit() else names.get(key, key)
        assert key in words, (binding.key, binding.description)


def test_the_border_writes_the_zoom_bezsurf_plot_redraws():
    """The border wrote the zoom in 3 digits: ``--zoom 1.0625`` read '1.06', and a zoom a hair
    off 1 read 'zoom 1', as if the default view's. Each written value is the camera's own."""
    from tui.render.camera import Camera
    from tui.widgets.plot_pane import camera_label

    for zoom in (0.25, 0.328, 1.0625, 1.953125, 7.5, 1.0001, 0.9999, 1 + 2**-40):
        written = camera_label(Camera(zoom=zoom)).split("zoom ")[1]
        assert float(written) == zoom, (zoom, written)
    assert camera_label(Camera(zoom=7.45)).endswith("zoom 7.45")


async def test_plus_pressed_three_times_is_the_zoom_the_border_says():
    app = BezsurfApp(show_timings=False)
    async with app.run_test(size=(140, 44)) as pilot:
        await ready(pilot)
        await pilot.press("plus", "plus", "plus")
        await settle(pilot)
        assert app.axis2.drawn.camera.zoom == 1.95
        assert str(app.axis2.border_subtitle).endswith("zoom 1.95")
