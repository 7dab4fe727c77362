"""Standard streams a command line can meet: closed (``>&-``, ``2>&-``), a broken pipe, a full disk.

Each is told in one line, or, for a pipe whose reader left, not at all (exit 141, as a process
killed by SIGPIPE). :func:`tui.cli.main.main` installs the stand-ins and calls the rest.
"""

from __future__ import annotations

import io
import sys
from typing import Callable

from tui.cli.common import STDOUT_FAILED  # how a failed write to standard output is told


def quiet_broken_pipe() -> int:
    """Exit as a process killed by SIGPIPE would (128 + 13), with no message: the rest of the
    output goes to /dev/null, so Python's own flush of standard output at exit does not fail
    again (the way the Python documentation, "Note on SIGPIPE", recommends). A full disk behind
    standard output is sent there too, after its one line; a closed one (:class:`ClosedOutput`)
    has no descriptor and nothing buffered."""
    import os

    try:
        fd = sys.stdout.fileno()
    except (OSError, ValueError):  # io.UnsupportedOperation is both
        return 141
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, fd)
    os.close(devnull)
    return 141


class _StandIn(io.TextIOBase):
    """A text stream standing in for a closed standard descriptor: no descriptor, no terminal,
    and ``buffer`` itself, so that bytes written through it are handled as text is."""

    encoding = "utf-8"
    errors = "strict"
    #: what ``fileno`` says is closed
    descriptor = "a standard stream"

    def isatty(self) -> bool:
        return False

    def writable(self) -> bool:
        return True

    def fileno(self) -> int:
        raise io.UnsupportedOperation(f"{self.descriptor} is closed")

    @property
    def buffer(self) -> _StandIn:
        return self


class ClosedOutput(_StandIn):
    """``sys.stdout`` when descriptor 1 was closed as bezsurf started (``bezsurf report >&-``).

    Python leaves ``sys.stdout`` ``None`` then, and each command ended in a traceback
    ('NoneType' object has no attribute 'flush'), even one writing only to its ``--out`` file.
    This stream is closed (``closed`` is true, as commands that can do without it ask:
    :func:`tui.cli.options.standard_output_closed`), has no descriptor, and each write, text or
    bytes (``buffer`` is itself), raises the ``OSError`` the command line reports as one line,
    ``standard output: cannot write: it is closed``.
    """

    closed = True  # type: ignore[assignment]  # io.IOBase's is a property; this one never changes
    descriptor = "standard output"

    def write(self, data) -> int:  # type: ignore[override]  # str, or bytes through .buffer
        import errno

        raise OSError(errno.EBADF, f"{STDOUT_FAILED}: it is closed")

    def writelines(self, lines) -> None:  # type: ignore[override]
        for line in lines:
            self.write(line)

    def flush(self) -> None:
        """Nothing is ever buffered."""


class Discarded(_StandIn):
    """``sys.stderr`` when descriptor 2 was closed (``2>&-``): messages go nowhere, as asked.
    Left ``None``, ``print(..., file=sys.stderr)`` wrote bezsurf's errors and warnings to
    standard output (``print`` takes ``file=None`` for ``sys.stdout``), into the CSV or JSON.
    Also ``sys.stdout`` of the app commands (``serve >&-``), whose output is not bezsurf's:
    textual-serve's banner failed there as a closed standard output."""

    descriptor = "standard error"

    def write(self, data) -> int:  # type: ignore[override]
        return len(data)


def hold_closed_descriptors() -> None:
    """A standard descriptor (0, 1 or 2) closed when bezsurf started is taken by /dev/null
    opened the other way round (1 and 2 read-only, 0 write-only), so each use of it still fails
    as on a closed descriptor (``EBADF``) while no file bezsurf opens is given its number. Else
    the first file opened (a data file, an output's temporary, own_stdout's scratch) was
    descriptor 1 or 2, and what anything wrote there (a library, a child process, a plugin's
    ``os.write(1, ...)``) went into it."""
    import os

    for fd, flags in ((0, os.O_WRONLY), (1, os.O_RDONLY), (2, os.O_RDONLY)):
        try:
            os.fstat(fd)
            continue
        except OSError:
            pass
        try:
            taken = os.open(os.devnull, flags)
        except OSError:  # pragma: no cover - no /dev/null: leave it closed
            continue
        if taken != fd:  # the lower descriptors are open (held here already), so it is fd itself
            os.dup2(taken, fd)
            os.close(taken)
        os.set_inheritable(fd, True)  # as a standard descriptor is: a child finds it closed-like too


def stand_ins_for_closed_streams() -> Callable[[], None]:
    """Stand-ins for a ``None`` ``sys.stdout`` (:class:`ClosedOutput`) or ``sys.stderr``
    (:class:`Discarded`); returns what puts them back (for a caller of :func:`tui.cli.main.main` that goes on)."""
    saved = sys.stdout, sys.stderr
    if sys.stdout is None:
        sys.stdout = ClosedOutput()
    if sys.stderr is None:
        sys.stderr = Discarded()

    def restore() -> None:
        sys.stdout, sys.stderr = saved

    return restore


def flush_standard_output() -> None:
    """Flush standard output now, so that a full disk behind it is one line naming it: left to
    the interpreter's exit (``plugins --json`` on a block-buffered pipe), it was "Exception
    ignored ... OSError: [Errno 28]" and exit status 120."""
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        raise
    except OSError as exc:
        raise OSError(exc.errno, f"{STDOUT_FAILED}: {exc.strerror or exc}") from None


def standard_output_failed(exc: OSError) -> bool:
    """Whether ``exc`` is a failed write to standard output: said so, or one naming no file
    while standard output cannot be flushed either."""
    if str(exc.strerror or exc).startswith(STDOUT_FAILED):
        return True
    if exc.filename is not None or isinstance(exc, BrokenPipeError):
        return False
    try:
        sys.stdout.flush()
    except OSError:
        return True
    return False


def os_error_message(exc: OSError) -> str:
    """An ``OSError`` as one line that starts with the file: ``out.npy: cannot write: Permission
    denied``, not ``[Errno 13] ...`` (``str`` of an ``OSError(errno, text)`` puts the number first)."""
    if exc.filename is not None:
        return f"{exc.filename}: {exc.strerror or exc}"
    return str(exc.strerror) if exc.errno is not None and exc.strerror else str(exc)
