"""The status line keeps what matters at every width: the build's accuracy last of all."""

from __future__ import annotations

from tui import BezsurfApp
from tui.widgets.status_line import LEVELS, status_text

from tui_helpers import ready, settle


async def test_a_narrow_terminal_keeps_the_errors_and_what_is_being_built():
    """At 40 to 79 columns the one-line form was cut at the terminal's edge: at 60 columns
    "… 15 ms · max" lost both errors, at 40 everything after "franke ·". Each width now shows
    the longest form that fits, the accuracy kept to the last, the whole line in the tooltip."""
    app = BezsurfApp(show_timings=False)
    async with app.run_test(size=(80, 24)) as pilot:
        await ready(pilot)
        for width in (70, 60, 40, 30):
            await pilot.resize_terminal(width, 24)
            await settle(pilot)
            room = app.status.content_size.width
            text = app.status.text
            assert len(text) <= room and "max " in text and "RMS " in text, (width, text)
            assert app.status.tooltip == status_text(app.built, False, 0)
        # a build running: "⟳ building …" is on the line too, beside the errors
        await pilot.resize_terminal(100, 24)
        await settle(pilot)
        app.status.busy = "building halton:1000 / franke…"
        await pilot.pause()
        rendered = str(app.status.render())
        assert "⟳ building halton:1000" in rendered and "RMS " in rendered
        assert len(rendered) <= app.status.content_size.width


def test_every_form_keeps_the_residual_of_a_data_file(table1_build):
    from dataclasses import replace

    built = replace(table1_build, function=None, max_error=None, rms_error=None, residual=3e-16)
    forms = [status_text(built, False, level) for level in range(LEVELS)]
    assert all("residual 3" in form for form in forms)
    assert [len(f) for f in forms] == sorted((len(f) for f in forms), reverse=True)
