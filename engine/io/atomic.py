"""Outputs that appear whole or not at all: write to a temporary file beside the target, then
rename it over the target.

``os.replace`` within one directory is atomic on POSIX and Windows, so a reader (or a crash,
or Ctrl-C) never sees a half-written file, and an existing file is only replaced by a
complete new one. On any exception the temporary file is removed and the target is left as
it was.

The temporary name keeps the target's suffix (``.out.csv.tmp-k2j3.csv``) because some
writers pick the format from it (meshio) or append one if missing (``numpy.save``).
"""

from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Iterator


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path to write to; on success it is renamed to ``path``.

    For writers that want a file name (``meshio.write``, ``numpy.save``)::

        with atomic_path("surface.obj") as tmp:
            meshio.write(tmp, mesh)
    """
    target = Path(path)
    directory = target.parent if str(target.parent) else Path(".")
    if not directory.is_dir():
        raise FileNotFoundError(f"{target}: directory {directory} does not exist")
    fd, name = tempfile.mkstemp(dir=directory, prefix=f".{target.name}.tmp-", suffix=target.suffix)
    os.close(fd)
    temporary = Path(name)
    try:
        yield temporary
        _fsync(temporary)
        os.chmod(temporary, _default_mode(target))
        os.replace(temporary, target)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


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
