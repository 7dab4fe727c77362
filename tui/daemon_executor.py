"""Thread workers that never keep bezsurf running after the user quits.

Textual runs ``@work(thread=True)`` workers through the event loop's default executor. The
standard :class:`~concurrent.futures.ThreadPoolExecutor` is joined twice on the way out: by
``asyncio.run`` (``loop.shutdown_default_executor``) and at interpreter exit. A worker stuck in
a plugin's hook or in a reader that never returns would then keep the process alive after
``q``. This executor runs each job on a daemon thread and joins nothing, so quitting is never
blocked by work whose result nobody wants any more.
"""

from __future__ import annotations

import threading
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any, Callable


class DaemonThreadExecutor(ThreadPoolExecutor):
    """Each job on its own daemon thread; :meth:`shutdown` never waits.

    A :class:`ThreadPoolExecutor` subclass only because ``loop.set_default_executor`` accepts
    nothing else; none of the pool is used. Workers are few (a build and one drawing per axis,
    each cancelling its predecessor), so a thread per job costs nothing that matters.
    """

    def __init__(self, name: str = "bezsurf-worker") -> None:
        super().__init__(max_workers=1, thread_name_prefix=name)
        self._name = name

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future:
        future: Future = Future()

        def run() -> None:
            if not future.set_running_or_notify_cancel():
                return
            try:
                result = fn(*args, **kwargs)
            except BaseException as exc:  # handed to whoever awaits the future, like the pool does
                future.set_exception(exc)
            else:
                future.set_result(result)

        threading.Thread(target=run, name=self._name, daemon=True).start()
        return future

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """Join nothing: a job still running is abandoned (its thread dies with the process)."""
