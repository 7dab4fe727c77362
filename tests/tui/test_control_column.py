"""The control column at small sizes: narrower under 100 columns, hidden under 60, and ``h``
hides or shows it, giving its width to the axes.

On an 80-column SSH terminal the column took 26 columns, leaving the two stacked axes 54; at
40 columns it took 26 of 40, leaving 14 (a triplot of 8 braille cells)."""

from __future__ import annotations

from textual.widgets import Select

from tui import BezsurfApp
from tui.app import CONTROLS_MIN_WIDTH

from tui_helpers import ready, settle


def make_app() -> BezsurfApp:
    return BezsurfApp(show_timings=False)


async def test_at_80_columns_the_column_is_narrower_and_its_buttons_still_fit():
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await ready(pilot)
        controls = app.query_one("#controls")
        assert controls.display and controls.region.width == 22
        assert app.axis1.region.width == app.axis2.region.width == 80 - 22
        # the trimesh buttons, two a row, still show their whole label ("4 gentle")
        for button in app.query("#trimesh-buttons Button"):
            label = str(button.label)
            assert "…" not in str(button.render()) and button.region.width >= len(label), label
    async with make_app().run_test(size=(120, 40)) as pilot:  # wide: the column as before
        await ready(pilot)
        assert pilot.app.query_one("#controls").region.width == 26


async def test_h_hides_the_column_giving_its_width_to_the_axes_and_shows_it_again():
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await ready(pilot)
        app.query_one("#mesh").focus()  # a control has focus: it goes to Axis 2 with the column
        await pilot.press("h")
        await settle(pilot)
        assert not app.query_one("#controls").display and app.focused is app.axis2
        assert app.axis1.region.width == app.axis2.region.width == 80
        # the panes were drawn again at their new width
        assert app.axis2.drawn.width == app.axis2.content_size.width
        await pilot.press("m")  # the keys do what they did
        await settle(pilot)
        assert app.axis2.view == "mesh"
        await pilot.press("h")
        await settle(pilot)
        assert app.query_one("#controls").display and app.axis2.region.width == 80 - 22


async def test_a_tiny_terminal_starts_without_the_column_and_a_menu_key_brings_it_back():
    app = make_app()
    async with app.run_test(size=(CONTROLS_MIN_WIDTH - 10, 16)) as pilot:
        await ready(pilot)
        assert not app.query_one("#controls").display
        assert app.axis2.region.width == CONTROLS_MIN_WIDTH - 10
        await pilot.press("f")
        await settle(pilot)
        assert app.query_one("#controls").display
        assert app.query_one("#function", Select).expanded  # the menu opened, where it can be seen
        await pilot.press("escape")
        await settle(pilot)
        await pilot.resize_terminal(100, 30)  # shown by the user: it stays when the terminal grows
        await settle(pilot)
        assert app.query_one("#controls").display


async def test_resizing_below_and_above_the_threshold_hides_and_shows_the_column():
    """Automatic until the user presses h: it follows the terminal's width as it is resized
    (it once followed the size before the resize: hidden one resize late)."""
    app = make_app()
    async with app.run_test(size=(100, 30)) as pilot:
        await ready(pilot)
        for width, shown in ((40, False), (20, False), (100, True), (CONTROLS_MIN_WIDTH, True),
                             (CONTROLS_MIN_WIDTH - 1, False)):
            await pilot.resize_terminal(width, 24)
            await settle(pilot)
            assert app.query_one("#controls").display == shown, width
            assert app.axis2.region.width == width - (22 if shown else 0), width
