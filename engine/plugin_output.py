"""What plugin code prints is held back, never mixed into bezsurf's output or sent to the terminal.

A plugin that prints as it runs (a debug line, an escape sequence) would put its text into
``bezsurf grid --out -``'s CSV or ``bezsurf plugins --json``'s JSON, or send control characters
to the terminal. While plugin code runs, ``sys.stdout`` and ``sys.stderr`` are stand-ins
(:class:`Routed`) that send the writes of the threads running plugin code to a :class:`Hold`
and everything else (the app's threads, the caller) to the real stream; the caller then
reports what was held, escaped, in one line naming the plugin.

Only Python-level writes are held (``print``, ``sys.stdout.write``); a plugin writing to file
descriptor 1 itself is not stopped.
"""

from __future__ import annotations

import contextlib
import functools
import io
import sys
import threading
import warnings
from typing import Any, Callable, Iterator

#: the hold of each thread running plugin code, by thread id
_holds: dict[int, io.StringIO] = {}
_lock = threading.Lock()
_depth = 0  # how many held_output blocks are open (plugins may load on several threads)


class Routed:
    """A stand-in for ``sys.stdout`` or ``sys.stderr``: a held thread's writes go to its hold,
    every other thread's to ``stream``; anything else (``flush``, ``buffer``, ``isatty``) is the
    stream's."""

    def __init__(self, stream: Any):
        self.stream = stream

    def write(self, text: str) -> int:
        held = _holds.get(threading.get_ident())
        return held.write(text) if held is not None else self.stream.write(text)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.stream, name)


class Hold:
    """What the plugin code run by :meth:`run` printed."""

    def __init__(self) -> None:
        self._buffer = io.StringIO()

    def run(self, code: Callable[[], Any]) -> Any:
        """Run ``code`` on this thread with its output held (a hold inside another, a plugin's
        estimator calling a plugin's test function, holds until it ends, then the outer again)."""
        thread = threading.get_ident()
        outer = _holds.get(thread)
        _holds[thread] = self._buffer
        try:
            return code()
        finally:
            if outer is None:
                _holds.pop(thread, None)
            else:
                _holds[thread] = outer

    def text(self) -> str:
        """The held output, stripped ('' if nothing was printed)."""
        return self._buffer.getvalue().strip()


class PluginOutputWarning(UserWarning):
    """A plugin's object printed while it ran; what it printed is in the message, escaped."""


def call_held(what: str, function: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    """``function(*args, **kwargs)`` with its output held; what it printed becomes one
    :class:`PluginOutputWarning` naming ``what`` (``"plugin 'p': estimator 'e' (estimate)"``).

    For the objects plugins register (an estimator's ``estimate`` printing a debug line into
    ``bezsurf grid --out -``'s CSV), which run on the caller's thread.
    """
    with held_output() as hold:
        try:
            return hold.run(functools.partial(function, *args, **kwargs))
        finally:
            if text := hold.text():  # repr escapes control and bidi characters
                warnings.warn(PluginOutputWarning(
                    f"{what} printed {text[:200]!r}{' ...' if len(text) > 200 else ''}; held back, so that it "
                    "cannot mix with bezsurf's own output"), stacklevel=2)


@contextlib.contextmanager
def held_output() -> Iterator[Hold]:
    """Route the standard streams while the block runs; yield a :class:`Hold` whose
    :meth:`Hold.run` runs plugin code with its output held.

    The streams are put back when the last open block ends, unless something else replaced
    them meanwhile (that replacement is left in place).

    >>> with held_output() as hold:
    ...     hold.run(lambda: print("\\x1b[2J hello"))
    >>> hold.text()
    '\\x1b[2J hello'
    """
    global _depth
    with _lock:
        _depth += 1
        if _depth == 1:
            for name in ("stdout", "stderr"):
                if getattr(sys, name) is not None:  # None under pythonw: nothing to route
                    setattr(sys, name, Routed(getattr(sys, name)))
    try:
        yield Hold()
    finally:
        with _lock:
            _depth -= 1
            if _depth == 0:
                for name in ("stdout", "stderr"):
                    stream = getattr(sys, name)
                    if isinstance(stream, Routed):
                        setattr(sys, name, stream.stream)
