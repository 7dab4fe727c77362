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
