"""The app's screen: Textual's default screen, minus a resize loop that can hang the app.

In textual 8.2 a screen lays itself out at the size of each ``Resize`` it receives and, when
that changed its own region, posts itself another ``Resize`` of that size
(``Screen._refresh_layout``, ``textual/screen.py``: the screen is one of the compositor's
widgets that were resized). Two ``Resize`` events of different sizes in its queue therefore
answer each other: A lays out at A and posts A, B lays out at B and posts B, and so on.
Normally two adjacent ``Resize`` events are merged into the last one and the echo stops. But
while the app is in a batch, ``_refresh_layout`` queues a ``_compositor_refresh`` callback
after each echo, so the two never meet; and a batch that never ends is exactly what exiting
opens (``App._on_exit_app`` begins one). The screen's message loop then never waits (its
queue is never empty), so the asyncio loop runs nothing else: the app never finishes exiting,
its SIGTERM handler never runs, and it spins at 100 % CPU.

That is what a browser page closed during the app's first second did under ``bezsurf serve``:
textual-serve sends ``quit`` when the websocket closes; the app had seen the page's sizes
133 x 44 and (stale, see :mod:`tui.web_driver`) 133 x 39, and exited while its screen was
still being mounted. A screen's size is the app's size (this app has no inline mode), so a
``Resize`` of any other size is stale, superseded by one the app has already taken: this
screen drops those, and the loop cannot start.
"""

from __future__ import annotations

from textual import events
from textual.binding import Binding
from textual.screen import Screen

#: Textual's screens bind ctrl+c to "Copy selected text", which does nothing without a
#: selection and lets the app's own ctrl+c (quit) run: the keys panel (``?``) said "copy" for
#: a key that, in this app, mostly quits. One binding that does and says both.
COPY_OR_QUIT = Binding("ctrl+c,super+c", "copy_or_quit", "copy, or quit", show=False, id="copy-or-quit",
                       tooltip="Copy the selected text; with nothing selected, leave bezsurf")


def copy_or_quit(screen: Screen) -> None:
    """Copy the text selected on ``screen`` (with the mouse); with none, quit the app."""
    text = screen.get_selected_text()
    if text:
        screen.app.copy_to_clipboard(text)
    else:
        screen.app.exit()


class MainScreen(Screen):
    """Textual's default screen that ignores a ``Resize`` whose size is no longer the app's,
    with ctrl+c copying a selection or quitting (:data:`COPY_OR_QUIT`)."""

    BINDINGS = [COPY_OR_QUIT]

    def action_copy_or_quit(self) -> None:
        copy_or_quit(self)

    def on_resize(self, event: events.Resize) -> None:
        if event.size != self.app.size:
            # runs before Screen._on_resize, which lays out; prevent_default skips it
            event.prevent_default()


__all__ = ["COPY_OR_QUIT", "MainScreen", "copy_or_quit"]
