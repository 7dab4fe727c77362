"""Work beside the calling thread, on a daemon thread that never holds the process open.

``concurrent.futures.ThreadPoolExecutor`` joins its threads when the interpreter exits, so an
estimator plugin that never returns would keep ``bezsurf tui`` alive after ``q``. A daemon
thread ends with the process; the caller still gets a ``Future`` to wait on. The plugin host
runs plugin code (imports, hooks) this way too and waits at most its time limit
(:mod:`engine.plugin_loading`): a plugin that hangs is abandoned, not waited for.
"""

from __future__ import annotations

import threading
from concurrent.futures import Future
from typing import Any, Callable, TypeVar

T = TypeVar("T")


def run_beside(function: Callable[..., T], *args: Any, name: str = "bezsurf-beside") -> Future[T]:
    """Start ``function(*args)`` on a daemon thread; its result or exception arrives in the future.

    Parameters
    ----------
    function : callable
        What to run.
    *args
        Its arguments.
    name : str, optional
        The thread's name (shown by debuggers and ``py-spy``).

    Returns
    -------
    concurrent.futures.Future
        Resolved with ``function``'s return value, or its exception (``BaseException`` included,
        so a plugin's ``SystemExit`` is re-raised in the caller, not lost in the thread).

    Examples
    --------
    >>> run_beside(sum, [1, 2, 3]).result()
    6
    """
    future: Future[T] = Future()
    future.set_running_or_notify_cancel()

    def work() -> None:
        try:
            future.set_result(function(*args))
        except BaseException as exc:  # handed to the caller, who decides
            future.set_exception(exc)

    threading.Thread(target=work, name=name, daemon=True).start()
    return future
