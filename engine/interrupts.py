"""Telling the user's Ctrl-C from a plugin's own ``raise KeyboardInterrupt``.

A plugin that raises ``KeyboardInterrupt`` (or ``SystemExit``) is a broken plugin, reported with
its name; the user's Ctrl-C must still stop the program. Once :func:`watch_user_interrupts` ran,
a real SIGINT raises :class:`UserInterrupt`, which :func:`is_user_interrupt` recognises.
"""

from __future__ import annotations

import signal
import threading
from typing import Any

class UserInterrupt(KeyboardInterrupt):
    """What a real SIGINT raises once :func:`watch_user_interrupts` ran."""


def _sigint(signum: int, frame: Any) -> None:
    raise UserInterrupt


def watch_user_interrupts() -> None:
    """Make Ctrl-C raise :class:`UserInterrupt` (still a ``KeyboardInterrupt``), so it can be told
    from a plugin's own ``raise KeyboardInterrupt``. Replaces only Python's default handler."""
    if threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _sigint)


def is_user_interrupt(exc: BaseException) -> bool:
    """Whether ``exc`` is the user's Ctrl-C: in the main thread (signals reach no other), and a
    :class:`UserInterrupt`, or any ``KeyboardInterrupt`` while another Python handler has SIGINT
    (never swallow a Ctrl-C we cannot tell apart). With SIGINT ignored (``SIG_IGN``) or not
    handled by Python, no ``KeyboardInterrupt`` is the user's."""
    if not isinstance(exc, KeyboardInterrupt) or threading.current_thread() is not threading.main_thread():
        return False
    handler = signal.getsignal(signal.SIGINT)
    return isinstance(exc, UserInterrupt) or (callable(handler) and handler is not _sigint)
