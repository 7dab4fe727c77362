"""Waiting for the app's workers in pilot tests."""

from __future__ import annotations

import time


def shown(pane, view: str) -> bool:
    """The pane shows ``view`` and its latest picture is of that scene."""
    return pane.view == view and pane.drawn is not None and pane.drawn.scene is pane.scene


async def until(pilot, condition, timeout: float = 20.0, what: str = "condition") -> None:
    """Let the app run until ``condition()`` holds (fail after ``timeout`` seconds)."""
    started = time.monotonic()
    while not condition():
        if time.monotonic() - started > timeout:
            raise AssertionError(f"timed out waiting for {what}")
        await pilot.pause(0.05)


async def ready(pilot, axis1: str = "triplot", axis2: str = "surf") -> None:
    """Wait for the first surface and both axes' pictures."""
    app = pilot.app
    await until(pilot, lambda: app.built is not None, what="the first build")
    await until(pilot, lambda: shown(app.axis1, axis1) and shown(app.axis2, axis2), what=f"{axis1} and {axis2}")


async def idle(pilot, timeout: float = 20.0) -> None:
    """Wait until no worker is running and the panes show their latest scenes."""
    app = pilot.app
    await pilot.pause(0.1)  # let posted messages (Select.Changed, ...) start their work

    def quiet() -> bool:
        busy = any(not w.is_finished for w in app.workers)
        panes = all(p.drawn is not None and p.drawn.scene is p.scene and not p.border_subtitle for p in (app.axis1, app.axis2))
        return not busy and panes and not app.status.busy

    await until(pilot, quiet, timeout, "the app to be idle")
