"""What plugin code prints is held back, never mixed into bezsurf's output or sent to the terminal.

A plugin that prints as it runs (a debug line, an escape sequence) would put its text into
``bezsurf grid --out -``'s CSV or ``bezsurf plugins --json``'s JSON, or send control characters
to the terminal. While plugin code runs, ``sys.stdout`` and ``sys.stderr`` are stand-ins
(:class:`Routed`) that send the writes of plugin code to a :class:`Hold` and everything else
(the app's threads, the caller) to the real stream; the caller then reports what was held,
escaped, in one line naming the plugin. Plugin code is the thread running it and every thread
started while it runs (a plugin's own worker thread): those are the threads not yet alive
when the hold began.

Writes below Python's streams (``os.write(1, ...)``, a C library, a child process) and those
of a thread the plugin leaves running after its call (one abandoned at its time limit) are
caught only while :func:`own_stdout` is in force, as it is for the commands whose standard
output is machine-readable (``tui.cli.main``): file descriptor 1 then points at a scratch
file, bezsurf's own output goes to a duplicate of the original descriptor from the main
thread alone, and what reached the scratch file or came from another thread is reported at
the end, escaped, naming the plugin that was running when it was written where one was.
"""

from __future__ import annotations

import contextlib
import functools
import io
import os
import sys
import tempfile
import threading
import warnings
import weakref
from typing import Any, Callable, Iterator

#: the hold of each thread running plugin code, by thread id
_holds: dict[int, "Hold"] = {}
#: holds whose code runs now (not abandoned), oldest first: the threads started meanwhile are theirs
_open: list["Hold"] = []
#: holds whose code was abandoned at its time limit or left threads running: what they print
#: later is reported by own_stdout
_lingering: list["Hold"] = []
#: the threads plugin code started and left running, and the hold of the code that started them
_adopted: "weakref.WeakKeyDictionary[threading.Thread, Hold]" = weakref.WeakKeyDictionary()
_lock = threading.RLock()
_depth = 0  # how many held_output blocks are open (plugins may load on several threads)
_guard: "_StdoutGuard | None" = None  # own_stdout's state while it is in force

#: how much of what a plugin printed a message quotes
QUOTE = 200


class Routed:
    """A stand-in for ``sys.stdout`` or ``sys.stderr``: plugin code's writes go to its hold,
    every other thread's to ``stream``; anything else (``flush``, ``buffer``, ``isatty``) is the
    stream's. ``main_only`` (:func:`own_stdout`): a write from any thread but the one that
    entered :func:`own_stdout` (the main thread, for the command line) that no hold claims is
    held as well, as stray output."""

    def __init__(self, stream: Any, main_only: bool = False):
        self.stream, self.main_only = stream, main_only

    def write(self, text: str) -> int:
        held = _hold_of(threading.current_thread())
        if held is not None:
            return held.write(text)
        if self.main_only and _guard is not None and threading.current_thread() is not _guard.owner:
            return _guard.stray.write(text)
        return self.stream.write(text)

    def writelines(self, lines: Any) -> None:
        for line in lines:
            self.write(line)

    def fileno(self) -> int:
        """The stream's descriptor for bezsurf; for plugin code (and, under :func:`own_stdout`,
        any other thread) descriptor 1 itself, which is the scratch file then, so that
        ``os.write(sys.stdout.fileno(), ...)`` is held as ``os.write(1, ...)`` is."""
        thread = threading.current_thread()
        if _guard is not None and _guard.sink is not None and self.stream.fileno() != 1 and (
                _hold_of(thread) is not None or self.main_only and thread is not _guard.owner):
            return 1
        return self.stream.fileno()

    @property
    def buffer(self) -> "RoutedBuffer":
        """The binary layer, routed as the text is (``sys.stdout.buffer.write(b"...")``)."""
        return RoutedBuffer(self)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.stream, name)


class RoutedBuffer:
    """``Routed.buffer``: bytes written by plugin code (or, under :func:`own_stdout`, by another
    thread) are held as text, decoded as UTF-8; everything else is the real stream's buffer."""

    def __init__(self, routed: Routed):
        self._routed = routed

    def write(self, data: Any) -> int:
        routed = self._routed
        thread = threading.current_thread()
        held = _hold_of(thread)
        if held is None and routed.main_only and _guard is not None and thread is not _guard.owner:
            held = _guard.stray
        if held is not None:
            held.write(_decode(bytes(data)))
            return len(data)
        return routed.stream.buffer.write(data)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._routed.stream.buffer, name)


def _hold_of(thread: threading.Thread) -> "Hold | None":
    """The hold that claims what ``thread`` writes: its own, else the latest open hold that
    began before the thread started (a thread the plugin code started)."""
    held = _holds.get(thread.ident) or _adopted.get(thread)
    if held is not None or not _open:
        return held
    with _lock:
        for hold in reversed(_open):
            if thread not in hold.before:
                return hold
    return None


class Hold:
    """What the plugin code run by :meth:`run` printed (``what`` names it in later reports)."""

    def __init__(self, what: str = "plugin code") -> None:
        self.what = what
        self.before: set[threading.Thread] = set()
        self._buffer = io.StringIO()
        self._reported = 0
        self.late = ""  # how what it prints later came about, for the report at the end
        self._write_lock = threading.Lock()

    def write(self, text: str) -> int:
        with self._write_lock:
            return self._buffer.write(text)

    def run(self, code: Callable[[], Any]) -> Any:
        """Run ``code`` on this thread with its output held (a hold inside another, a plugin's
        estimator calling a plugin's test function, holds until it ends, then the outer again)."""
        thread = threading.get_ident()
        outer = _holds.get(thread)
        with _lock:
            self.before = set(threading.enumerate())
            _holds[thread] = self
            _open.append(self)
        start = _guard.size() if _guard is not None else None
        try:
            return code()
        finally:
            if start is not None and _guard is not None:  # what went to file descriptor 1 meanwhile
                self.write(_guard.claim(start))
            with _lock:
                if self in _open:
                    _open.remove(self)
                    left = [t for t in threading.enumerate() if t not in self.before and t.is_alive()]
                    for started in left:  # its own threads, still running: what they print is its
                        _adopted.setdefault(started, self)
                    if left and not self.late:
                        self.late, _ = " from a thread it left running", _lingering.append(self)
                if outer is None:
                    _holds.pop(thread, None)
                else:
                    _holds[thread] = outer

    def abandon(self) -> None:
        """The code was left running at its time limit: threads it starts from now on are no
        longer told apart, and what it prints later is reported by :func:`own_stdout`."""
        with _lock:
            if self in _open:
                _open.remove(self)
            self.late = " after its time limit"
            if self not in _lingering:
                _lingering.append(self)

    def text(self) -> str:
        """The held output, stripped ('' if nothing was printed)."""
        with self._write_lock:
            return self._buffer.getvalue().strip()

    def take(self) -> str:
        """What was held since the last :meth:`take`, stripped."""
        with self._write_lock:
            value = self._buffer.getvalue()
            new, self._reported = value[self._reported:], len(value)
        return new.strip()


class PluginOutputWarning(UserWarning):
    """A plugin's object printed while it ran; what it printed is in the message, escaped."""


def printed_message(what: str, text: str, when: str = "") -> str:
    """``"{what} printed '...'{when}; held back, ..."``: the text quoted with ``repr`` (which
    escapes control and bidi characters) and cut at :data:`QUOTE` characters."""
    return (f"{what} printed {text[:QUOTE]!r}{' ...' if len(text) > QUOTE else ''}{when}; held back, so that it "
            "cannot mix with bezsurf's own output")


def call_held(what: str, function: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    """``function(*args, **kwargs)`` with its output held; what it printed becomes one
    :class:`PluginOutputWarning` naming ``what`` (``"plugin 'p': estimator 'e' (estimate)"``).

    For the objects plugins register (an estimator's ``estimate`` printing a debug line into
    ``bezsurf grid --out -``'s CSV), which run on the caller's thread.
    """
    with held_output(what) as hold:
        try:
            return hold.run(functools.partial(function, *args, **kwargs))
        finally:
            if text := hold.text():
                warnings.warn(PluginOutputWarning(printed_message(what, text)), stacklevel=2)


@contextlib.contextmanager
def held_output(what: str = "plugin code") -> Iterator[Hold]:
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
        yield Hold(what)
    finally:
        with _lock:
            _depth -= 1
            if _depth == 0:
                for name in ("stdout", "stderr"):
                    stream = getattr(sys, name)
                    if isinstance(stream, Routed) and not stream.main_only:
                        setattr(sys, name, stream.stream)


class _StdoutGuard:
    """File descriptor 1 pointed at a scratch file (``sink``); ``own``, a duplicate of the
    original, carries bezsurf's output. ``claim(start)`` hands a hold the bytes written since
    ``start``; the rest is reported at the end."""

    def __init__(self, sink: int | None):
        self.sink, self.owner = sink, threading.current_thread()
        self.stray = Hold("code on a thread of its own")
        self.claimed: list[tuple[int, int]] = []

    def size(self) -> int:
        return os.fstat(self.sink).st_size if self.sink is not None else 0

    def claim(self, start: int) -> str:
        if self.sink is None:
            return ""
        end = self.size()
        with _lock:
            self.claimed.append((start, end))
        return _decode(os.pread(self.sink, end - start, start)) if end > start else ""

    def unclaimed(self) -> str:
        """The bytes of the scratch file no hold claimed, in order."""
        if self.sink is None:
            return ""
        parts, at = [], 0
        for start, end in sorted(self.claimed) + [(self.size(), self.size())]:
            if start > at:
                parts.append(os.pread(self.sink, start - at, at))
            at = max(at, end)
        return _decode(b"".join(parts)).strip()


def _decode(data: bytes) -> str:
    return data.decode("utf-8", "replace")


@contextlib.contextmanager
def own_stdout(release: bool = True, descriptors: bool = True) -> Iterator[None]:
    """While the block runs, only the thread that entered it (bezsurf's main thread) writes to
    standard output.

    File descriptor 1 points at an unlinked scratch file, so ``os.write(1, ...)``, C code and
    child processes that inherit it write there; ``sys.stdout`` becomes a :class:`Routed`
    (``main_only``) over a stream on a duplicate of the original descriptor, so writes of other
    threads are held. At the end, what plugin code printed after its time limit, what other
    threads printed and what reached descriptor 1 are each reported in one
    :class:`PluginOutputWarning`, escaped.

    ``release=False`` leaves all this in place (the process ends next: a thread abandoned at its
    time limit cannot write into the output even then). With ``descriptors=False`` (the output
    is written to descriptor 1 by its name, ``--out /dev/stdout``), or without file descriptors
    (a closed stdout), only the Python-level part applies.
    """
    global _guard
    original = sys.stdout
    if original is None or _guard is not None:  # pythonw, or already in force (main inside main)
        yield
        return
    original.flush()
    own, sink = None, None
    with contextlib.suppress(OSError, ValueError, AttributeError):
        if not descriptors:
            raise ValueError("descriptor 1 is the output itself")
        own = os.dup(1)
        sink_file = tempfile.TemporaryFile()  # unlinked at once: nothing left behind, even on SIGKILL
        sink = os.dup(sink_file.fileno())
        sink_file.close()
        os.dup2(sink, 1)
    if own is not None and sink is None:
        os.close(own)
        own = None
    stream = original
    with contextlib.suppress(OSError, ValueError, AttributeError):
        if own is not None and original.fileno() == 1:  # the real stdout, not a test's capture
            raw = isinstance(original.buffer, io.RawIOBase)  # python -u, PYTHONUNBUFFERED: unbuffered as it was
            stream = io.TextIOWrapper(open(os.dup(own), "wb", buffering=0 if raw else -1), encoding=original.encoding,
                                      errors=original.errors, line_buffering=original.line_buffering, write_through=raw)
    _guard = _StdoutGuard(sink)
    routed = sys.stdout = Routed(stream, main_only=True)
    dunder = sys.__stdout__
    if stream is not original:  # shutil.get_terminal_size asks sys.__stdout__'s descriptor, which is the sink now
        sys.__stdout__ = routed
    try:
        yield
    finally:
        report = _late_reports()
        if release:
            with contextlib.suppress(Exception):
                sys.stdout.flush()
            if sys.stdout is routed:
                sys.stdout = original
            if sys.__stdout__ is routed:
                sys.__stdout__ = dunder
            if stream is not original:
                with contextlib.suppress(Exception):
                    stream.close()
            if own is not None:
                os.dup2(own, 1)
                os.close(own)
            if sink is not None:
                os.close(sink)
            _guard = None
        for text in report:
            warnings.warn(PluginOutputWarning(text), stacklevel=3)


def _late_reports() -> list[str]:
    """The sentences for what was held outside any plugin call that reported it."""
    reports = []
    with _lock:
        lingering = list(_lingering)
    for hold in lingering:
        if text := hold.take():
            reports.append(printed_message(hold.what, text, hold.late))
    if _guard is not None:
        if text := _guard.stray.take():
            reports.append(printed_message("a thread that is not bezsurf's (a plugin's own, left running)", text))
        if text := _guard.unclaimed():
            reports.append(printed_message("code outside any plugin call (a plugin's thread, a library or a child "
                                           "process, writing to file descriptor 1)", text))
    return reports
