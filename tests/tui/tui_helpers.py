"""Waiting on the app's own signals in pilot tests: its message queue and its workers.

No polling: :func:`settle` alternates ``pilot.pause()`` (every pending message handled) with
``app.workers.wait_for_complete()`` (every running worker done) until a pause starts no new
worker, so the app has done everything it was asked. Each wait is capped (``TIMEOUT``) so a
hang fails the test instead of stalling the suite; the cap is no speed limit (on a loaded
machine everything is slow), only the guard against waiting for ever.
"""

from __future__ import annotations

import asyncio

from textual.worker import WorkerCancelled, WorkerState

TIMEOUT = 60.0  # a hang guard only: at a load of 15 on 2 cores a build of 3 s of CPU took 20 s
#: the app's own worker groups (loading, building, drawing); Textual's widgets run their own
#: long-lived workers (DirectoryTree's loader waits for ever), which are not the app's work
APP_GROUPS = ("engine", "build", "draw")


def shown(pane, view: str) -> bool:
    """The pane shows ``view`` and its latest picture is of that scene."""
    return pane.view == view and pane.drawn is not None and pane.drawn.scene is pane.scene


async def settle(pilot, timeout: float = TIMEOUT) -> None:
    """Let the app handle its messages and finish its workers, and whatever those start."""
    app = pilot.app

    async def run() -> None:
        while True:
            await pilot.pause()
            ours = [w for w in app.workers if w.group in APP_GROUPS]
            running = [w for w in ours if w.state == WorkerState.RUNNING]
            if running:
                try:
                    await app.workers.wait_for_complete(running)
                except WorkerCancelled:  # superseded by a newer request: wait for that one next
                    pass
            elif not any(w.state == WorkerState.PENDING for w in ours):
                return

    await asyncio.wait_for(run(), timeout)


async def ready(pilot, axis1: str = "triplot", axis2: str = "surf") -> None:
    """Wait for the first surface and both axes' pictures, and check they are the ones asked."""
    await settle(pilot)
    app = pilot.app
    assert app.built is not None, "the first build did not finish"
    assert shown(app.axis1, axis1) and shown(app.axis2, axis2), (app.axis1.view, app.axis2.view)


class Notes:
    """The app's notifications, recorded by wrapping its public :meth:`App.notify`."""

    def __init__(self, app) -> None:
        self.messages: list[str] = []
        notify = app.notify

        def recording(message, *args, **kwargs):
            self.messages.append(str(message))
            return notify(message, *args, **kwargs)

        app.notify = recording

    def count(self, text: str) -> int:
        """How many notifications mention ``text``."""
        return sum(text in message for message in self.messages)
