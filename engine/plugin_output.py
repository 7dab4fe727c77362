"""What plugin code prints is held back, never mixed into bezsurf's output or sent to the terminal.

A plugin that prints as it runs (a debug line, an escape sequence) would put its text into
``bezsurf grid --out -``'s CSV or ``bezsurf plugins --json``'s JSON, or send control characters
to the terminal. While plugin code runs, ``sys.stdout`` and ``sys.stderr`` are stand-ins
(:class:`Routed`) that send the writes of plugin code to a :class:`Hold` and everything else
(the app's threads, the caller) to the real stream; the caller then reports what was held,
escaped, in one line naming the plugin. Plugin code is the thread running it and every thread
started while it runs (a plugin's own worker thread): those are the threads not yet alive
when the hold began.

Writes below Python's streams (``os.write(1, ...)``, ``os.write(2, ...)``, a C library, a
child process), through ``sys.__stdout__`` / ``sys.__stderr__``, and those of a thread the
plugin leaves running after its call (one abandoned at its time limit) are caught only while
:func:`own_stdout` is in force, as it is for every command but the app (``tui.cli.main``):
file descriptors 1 and 2 then point at scratch files, bezsurf's own output and messages go to
duplicates of the original descriptors (standard output from the main thread alone), and
what reached a scratch file or came from another thread is reported at the end, escaped,
naming the plugin that was running when it was written where one was.

A plugin is arbitrary code in bezsurf's process, so this is a guard against accidents and
careless plugins, not a sandbox: code that looks for the duplicated descriptors, opens
``/dev/tty``, or ends the process by a signal or through C (``os.kill``, ``ctypes``) is not
stopped. ``os._exit`` called by plugin code is (:func:`held_exit`): it raises
:class:`PluginExit` in the plugin's code instead, which is reported like any exception (from
a thread the plugin left running, only while :func:`own_stdout` is in force: the thread ends).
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
_guard: "_OutputGuard | None" = None  # own_stdout's state while it is in force

#: how much of what a plugin printed a message quotes
QUOTE = 200


class Routed:
    """A stand-in for ``sys.stdout`` or ``sys.stderr``: plugin code's writes go to its hold,
    every other thread's to ``stream``; anything else (``flush``, ``buffer``, ``isatty``) is the
    stream's. ``main_only`` (:func:`own_stdout`): a write from any thread but the one that
    entered :func:`own_stdout` (the main thread, for the command line) that no hold claims is
    held as well, as stray output."""

    def __init__(self, stream: Any, main_only: bool = False, kept: bool = False):
        # kept: own_stdout's, which held_output leaves in place when its last block ends
        self.stream, self.main_only, self.kept = stream, main_only, kept or main_only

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
        any other thread writing standard output) the descriptor the stream stands for (1 or
        2), which is a scratch file then, so that ``os.write(sys.stdout.fileno(), ...)`` is held
        as ``os.write(1, ...)`` is."""
        thread = threading.current_thread()
        if _guard is not None and (fd := _guard.stands_for(self)) is not None and (
                _hold_of(thread) is not None or self.main_only and thread is not _guard.owner):
            return fd
        return self.stream.fileno()

    def _held_here(self) -> bool:
        """Whether what this thread writes here is held (plugin code, or a stray thread)."""
        thread = threading.current_thread()
        return _hold_of(thread) is not None or (
            self.main_only and _guard is not None and thread is not _guard.owner)

    def close(self) -> None:
        """Not for plugin code: ``sys.stdout.close()`` in a hook would end bezsurf's output."""
        if not self._held_here():
            self.stream.close()

    def detach(self) -> Any:
        """Refused to plugin code, as :meth:`close` is (the stream is bezsurf's)."""
        if self._held_here():
            raise ValueError("plugin code may not detach bezsurf's standard streams")
        return self.stream.detach()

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

    @property
    def raw(self) -> Any:
        """``sys.stdout.buffer.raw``: for plugin code this routed buffer itself (its writes are
        held), for bezsurf the real one."""
        return self if self._routed._held_here() else self._routed.stream.buffer.raw

    def close(self) -> None:
        if not self._routed._held_here():
            self._routed.stream.buffer.close()

    def detach(self) -> Any:
        return self._routed.detach() if self._routed._held_here() else self._routed.stream.buffer.detach()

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
        guard = _guard
        starts = guard.sizes() if guard is not None else None
        try:
            with held_exit():
                return code()
        finally:
            if starts is not None and guard is _guard:  # what went to file descriptors 1 and 2 meanwhile
                self.write(guard.claim(starts))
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
                    if isinstance(stream, Routed) and not stream.kept:
                        setattr(sys, name, stream.stream)


class PluginExit(BaseException):
    """Plugin code called ``os._exit``: raised in that code instead (:func:`held_exit`), so that
    it is reported like any exception of the plugin's and bezsurf goes on (and, at the end,
    exits with its own status)."""


_real_exit = os._exit
_exit_users = 0  # how many held_exit blocks are open


def _exit(status: int) -> None:
    """``os._exit`` while plugin code runs: plugin code (in bezsurf's process, not a child it
    forked, whose ``os._exit`` ends the child as it should) gets :class:`PluginExit`."""
    if _hold_of(threading.current_thread()) is not None and os.getpid() == _pid:
        raise PluginExit(f"os._exit({status!r}) called; bezsurf does not end")
    _real_exit(status)


_pid = os.getpid()


@contextlib.contextmanager
def held_exit() -> Iterator[None]:
    """``os._exit`` is :func:`_exit` while the block runs (on any thread: the plugin's)."""
    global _exit_users, _pid
    with _lock:
        _exit_users += 1
        if _exit_users == 1:
            _pid = os.getpid()
            os._exit = _exit
    try:
        yield
    finally:
        with _lock:
            _exit_users -= 1
            if _exit_users == 0 and os._exit is _exit:
                os._exit = _real_exit


class _Scratch:
    """File descriptor ``fd`` pointed at an unlinked scratch file (``sink``); ``claim`` hands
    a hold the bytes written since a start; the rest is reported at the end."""

    def __init__(self, fd: int, sink: int):
        self.fd, self.sink = fd, sink
        self.claimed: list[tuple[int, int]] = []

    def size(self) -> int:
        return os.fstat(self.sink).st_size

    def claim(self, start: int) -> bytes:
        end = self.size()
        with _lock:
            self.claimed.append((start, end))
        return os.pread(self.sink, end - start, start) if end > start else b""

    def unclaimed(self) -> str:
        """The bytes of the scratch file no hold claimed, in order."""
        parts, at = [], 0
        for start, end in sorted(self.claimed) + [(self.size(), self.size())]:
            if start > at:
                parts.append(os.pread(self.sink, start - at, at))
            at = max(at, end)
        return _decode(b"".join(parts)).strip()


class _OutputGuard:
    """:func:`own_stdout`'s state: the scratch files of the descriptors it holds (1, 2), the
    routed streams standing for each, and the stray output of threads not bezsurf's main one."""

    def __init__(self, scratches: list[_Scratch]):
        self.scratches, self.owner = scratches, threading.current_thread()
        self.stray = Hold("code on a thread of its own")
        self.streams: dict[int, int] = {}  # id(routed stream) -> the descriptor it stands for

    def stands_for(self, routed: Routed) -> int | None:
        fd = self.streams.get(id(routed))
        return fd if any(s.fd == fd for s in self.scratches) else None

    def sizes(self) -> list[int]:
        return [s.size() for s in self.scratches]

    def claim(self, starts: list[int]) -> str:
        return "".join(_decode(s.claim(start)) for s, start in zip(self.scratches, starts))


def _decode(data: bytes) -> str:
    return data.decode("utf-8", "replace")


def _scratch_for(fd: int) -> tuple[int, _Scratch] | None:
    """Point ``fd`` at a new unlinked scratch file: (a duplicate of the original, its scratch),
    or ``None`` if ``fd`` is not open."""
    try:
        own = os.dup(fd)
    except OSError:
        return None
    try:
        sink_file = tempfile.TemporaryFile()  # unlinked at once: nothing left behind, even on SIGKILL
        sink = os.dup(sink_file.fileno())
        sink_file.close()
        os.dup2(sink, fd)
    except OSError:
        os.close(own)
        return None
    return own, _Scratch(fd, sink)


def _stream_on(original: Any, fd: int, own: int) -> Any:
    """A text stream like ``original`` on descriptor ``own`` (a duplicate of ``fd``), if
    ``original`` writes to ``fd`` itself (not a test's capture); else ``original``."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        if original.fileno() == fd:
            # unbuffered as it was (python -u, PYTHONUNBUFFERED); standard error always, as messages
            raw = isinstance(original.buffer, io.RawIOBase) or fd == 2
            return io.TextIOWrapper(open(os.dup(own), "wb", buffering=0 if raw else -1), encoding=original.encoding,
                                    errors=original.errors, line_buffering=original.line_buffering, write_through=raw)
    return original


@contextlib.contextmanager
def own_stdout(release: bool = True, descriptors: bool | tuple[int, ...] = True) -> Iterator[None]:
    """While the block runs, only the thread that entered it (bezsurf's main thread) writes to
    standard output, and only bezsurf's own code to standard error.

    File descriptors 1 and 2 point at unlinked scratch files, so ``os.write(1, ...)``,
    ``os.write(2, ...)``, C code and child processes that inherit them write there;
    ``sys.stdout`` becomes a :class:`Routed` (``main_only``) over a stream on a duplicate of
    the original descriptor 1, so writes of other threads are held, and ``sys.stderr`` a
    :class:`Routed` over one on a duplicate of descriptor 2 (bezsurf's progress bars draw from
    a thread of their own; plugin code's writes are held). ``sys.__stdout__`` and
    ``sys.__stderr__`` are those routed streams too. At the end, what plugin code printed
    after its time limit, what other threads printed and what reached the descriptors
    outside any plugin call are each reported in one :class:`PluginOutputWarning`, escaped.

    ``release=False`` leaves all this in place (the process ends next: a thread abandoned at its
    time limit cannot write into the output even then). ``descriptors`` are the descriptors
    to point at scratch files (``True``: 1 and 2; ``False`` or a tuple without 1 when the
    output is written to descriptor 1 by its name, ``--out /dev/stdout``); without file
    descriptors (a closed stdout) only the Python-level part applies.
    """
    global _guard
    original = sys.stdout
    if original is None or _guard is not None:  # pythonw, or already in force (main inside main)
        yield
        return
    wanted = (1, 2) if descriptors is True else () if descriptors is False else tuple(descriptors)
    originals = {1: sys.stdout, 2: sys.stderr}
    dunders = {1: sys.__stdout__, 2: sys.__stderr__}
    for stream in originals.values():
        with contextlib.suppress(Exception):
            stream.flush()
    owned: dict[int, int] = {}
    scratches = []
    for fd in wanted:
        if originals.get(fd) is not None and (made := _scratch_for(fd)) is not None:
            owned[fd], scratch = made
            scratches.append(scratch)
    streams = {fd: _stream_on(originals[fd], fd, owned[fd]) if fd in owned else originals[fd] for fd in (1, 2)}
    _guard = _OutputGuard(scratches)
    routed = {1: Routed(streams[1], main_only=True)}
    if streams[2] is not None:
        routed[2] = Routed(streams[2], kept=True)
    for fd, stream in routed.items():
        _guard.streams[id(stream)] = fd
    sys.stdout = routed[1]
    if 2 in routed:
        sys.stderr = routed[2]
    for fd, name in ((1, "__stdout__"), (2, "__stderr__")):
        # shutil.get_terminal_size asks sys.__stdout__'s descriptor, which is a scratch file now;
        # and plugin code writing to sys.__stderr__ is held as sys.stderr is
        if fd in routed and streams[fd] is not originals[fd]:
            setattr(sys, name, routed[fd])
    # os._exit from a thread plugin code left running (or a hook abandoned at its time limit)
    # is that thread's PluginExit until the process ends (release=False) or the block does
    exits = held_exit()
    exits.__enter__()
    try:
        yield
    finally:
        report = _late_reports()
        if release:
            exits.__exit__(None, None, None)
            for fd, name in ((1, "stdout"), (2, "stderr")):
                if fd not in routed:
                    continue
                with contextlib.suppress(Exception):
                    routed[fd].flush()
                if getattr(sys, name) is routed[fd]:
                    setattr(sys, name, originals[fd])
                if getattr(sys, f"__{name}__") is routed[fd]:
                    setattr(sys, f"__{name}__", dunders[fd])
                routed[fd].stream = originals[fd]  # one kept meanwhile (a logging handler's) still works
                if streams[fd] is not originals[fd]:
                    with contextlib.suppress(Exception):
                        streams[fd].close()
            for fd, own in owned.items():
                os.dup2(own, fd)
                os.close(own)
            for scratch in scratches:
                os.close(scratch.sink)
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
        for scratch in _guard.scratches:
            if text := scratch.unclaimed():
                reports.append(printed_message(
                    "code outside any plugin call (a plugin's thread, a library or a child process, writing to "
                    f"file descriptor {scratch.fd})", text))
    return reports
