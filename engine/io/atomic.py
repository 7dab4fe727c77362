"""Outputs that appear whole or not at all: write to a temporary file beside the target, then
rename it over the target.

``os.replace`` within one directory is atomic on POSIX and Windows, so a reader (or a crash,
or Ctrl-C) never sees a half-written file, and an existing file is only replaced by a
complete new one. On any exception the temporary file is removed and the target is left as
it was.

The temporary name keeps the target's suffix (``.out.csv.tmp-4711-k2j3.csv``) because some
writers pick the format from it (meshio) or append one if missing (``numpy.save``); it holds
the writer's process id, so a temporary left by a killed process (SIGKILL runs no clean-up) is
recognised as stale and removed by the next write to the same target.

What is not a regular file is not replaced: a symbolic link is written through (the file it
points to is replaced, the link stays), and a device or FIFO (``/dev/null``, a named pipe) is
written into, never renamed over (that would replace the device with a file): the writer fills
a temporary file, copied into the device once complete (a pipe cannot seek, as STL's writer does).
Errors name the target, never the temporary.
"""

from __future__ import annotations

import os
import re
import stat
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Iterator


#: the target meaning standard output
STDOUT = "-"


@contextmanager
def atomic_path(path: str | Path, suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path to write to; on success it is renamed to ``path``.

    For writers that want a file name (``meshio.write``, ``numpy.save``)::

        with atomic_path("surface.obj") as tmp:
            meshio.write(tmp, mesh)

    ``path`` ``"-"`` is standard output: the complete file is copied there (``suffix`` names
    the temporary's format, as the target's suffix does otherwise).
    """
    if str(path) == STDOUT:
        with _to_stdout(suffix) as temporary:
            yield temporary
        return
    if is_special(path):  # through any link: /dev/stdout links to /proc/PID/fd/1 -> "pipe:[...]", no name to open
        with _to_special(path, suffix or Path(path).suffix) as temporary:
            yield temporary
        return
    target = Path(os.path.realpath(path)) if os.path.islink(path) else Path(path)
    directory = target.parent if str(target.parent) else Path(".")
    if target.is_dir():
        raise IsADirectoryError(f"{path}: is a directory; give a file name")
    if not directory.is_dir():
        if directory.exists():  # --out data.csv/x.csv: said "directory data.csv does not exist"
            raise NotADirectoryError(f"{path}: {directory} is not a directory")
        raise FileNotFoundError(f"{path}: directory {directory} does not exist")
    remove_stale(target)
    try:
        fd, name = tempfile.mkstemp(dir=directory, prefix=f"{_prefix(target)}{os.getpid()}-", suffix=target.suffix)
    except OSError as exc:
        raise OSError(exc.errno, f"{path}: cannot write in {directory}: {exc.strerror or exc}") from None
    os.close(fd)
    temporary = Path(name)
    try:
        yield temporary
        _fsync(temporary)
        os.chmod(temporary, _default_mode(target))
        os.replace(temporary, target)
    except OSError as exc:
        temporary.unlink(missing_ok=True)
        text = str(exc.strerror or exc)
        raise OSError(exc.errno, f"{path}: cannot write: {text}") from None
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


@contextmanager
def _to_stdout(suffix: str) -> Iterator[Path]:
    import shutil
    import sys

    fd, name = tempfile.mkstemp(prefix="bezsurf-", suffix=suffix)
    os.close(fd)
    temporary = Path(name)
    try:
        yield temporary
        try:
            sys.stdout.flush()
            with open(temporary, "rb") as handle:
                shutil.copyfileobj(handle, sys.stdout.buffer)
            sys.stdout.buffer.flush()
        except BrokenPipeError:  # the reader stopped early: the caller ends quietly
            raise
        except OSError as exc:  # a full disk behind the redirection: name it, as a file is named
            raise OSError(exc.errno, f"standard output: cannot write: {exc.strerror or exc}") from None
    finally:
        temporary.unlink(missing_ok=True)


@contextmanager
def _to_special(path: str | Path, suffix: str) -> Iterator[Path]:
    """Write a device or FIFO: the writer gets a regular temporary file (STL's writer seeks back
    to fill in its header, which a pipe cannot), copied into ``path`` once complete."""
    import shutil

    fd, name = tempfile.mkstemp(prefix="bezsurf-", suffix=suffix)
    os.close(fd)
    temporary = Path(name)
    try:
        yield temporary
        with open(temporary, "rb") as source, open(path, "wb") as target:
            shutil.copyfileobj(source, target)
    except BrokenPipeError:  # the reader stopped early: the caller ends quietly
        raise
    except OSError as exc:
        raise OSError(exc.errno, f"{path}: cannot write: {exc.strerror or exc}") from None
    finally:
        temporary.unlink(missing_ok=True)


def is_special(path: str | Path) -> bool:
    """True for an existing file that is not a regular file or a directory (a device, a FIFO,
    a socket): outputs are written into it, never renamed over it."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return not (stat.S_ISREG(mode) or stat.S_ISDIR(mode))


def _prefix(target: Path) -> str:
    return f".{target.name}.tmp-"


def remove_stale(target: Path) -> list[Path]:
    """Remove temporaries of ``target`` left by processes that no longer run; return them."""
    directory = target.parent if str(target.parent) else Path(".")
    pattern = re.compile(re.escape(_prefix(target)) + r"(\d+)-[A-Za-z0-9_]+" + re.escape(target.suffix) + "$")
    removed = []
    try:
        names = os.listdir(directory)
    except OSError:
        return removed
    for name in names:
        match = pattern.match(name)
        if match and not process_running(int(match.group(1))):
            try:
                (directory / name).unlink()
                removed.append(directory / name)
            except OSError:
                pass
    return removed


def process_running(pid: int) -> bool:
    """Whether process ``pid`` runs on this host (ours, or anyone's: it exists but is not ours
    to signal); what decides that a temporary named after it is stale."""
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # it exists but is someone else's
        return True
    return True


@contextmanager
def atomic_write(path: str | Path, mode: str = "w", **open_kwargs) -> Iterator[IO]:
    """Yield an open file (``mode`` "w" or "wb") whose contents replace ``path`` on success.

    >>> import tempfile, pathlib
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "out.txt"
    >>> with atomic_write(out) as f:
    ...     _ = f.write("done\\n")
    >>> out.read_text()
    'done\\n'
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_write mode must be 'w' or 'wb', got {mode!r}")
    if mode == "w":
        open_kwargs.setdefault("encoding", "utf-8")
        open_kwargs.setdefault("newline", "")
    with atomic_path(path) as temporary:
        with open(temporary, mode, **open_kwargs) as handle:
            yield handle


def _fsync(path: Path) -> None:
    with open(path, "rb+") as handle:
        os.fsync(handle.fileno())


def _default_mode(target: Path) -> int:
    """Keep an existing file's permissions; a new file gets the usual 0o666 minus the umask."""
    try:
        return target.stat().st_mode & 0o7777
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask
