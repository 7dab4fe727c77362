"""Reading a mesh file in a child process, for the formats whose meshio reader runs in C code
that no time limit inside the process can interrupt (HDF5 under Exodus, MED, CGNS, ...).

:func:`engine.io.meshfiles.time_limit` stops meshio's endless *Python* loops by raising an
exception in the reading thread. A damaged Exodus file (netCDF-4, HDF5 underneath) can keep the
HDF5 library busy in C code instead, where that exception is never raised (a fuzzed file hung a
test run for 13 minutes) and Ctrl-C does not reach. Those formats are read by a small program
(:mod:`engine.io.mesh_child`) in a child process, which is killed when it runs over the limit.

The child is started with :class:`subprocess.Popen` (fork and exec in C, safe in a process with
threads: the TUI reads files in a worker thread), runs ``python -I -S`` on a script that
imports only numpy and meshio, and finds them on the parent's ``sys.path``. Its start-up (an
interpreter, numpy, meshio: a few tenths of a second, seconds on a busy machine) is not
counted in the read's limit: the limit starts when the child says it begins reading. The
child ends itself at the limit too (an alarm whose default action the kernel carries out) and
when the parent dies, so a stuck read never outlives bezsurf.
"""

from __future__ import annotations

import json
import os
import selectors
import subprocess
import sys
from pathlib import Path

import numpy as np

from engine.io.errors import DataFileError

#: meshio's file types whose readers work through HDF5 (h5py or netCDF4): read in a child process
HDF5_FILETYPES = frozenset({"exodus", "cgns", "h5m", "hmf", "med", "xdmf"})

#: what the readers of those types import when they read, imported by the child before the
#: read's time starts
PRELOAD = {"exodus": ("netCDF4",), "cgns": ("h5py",), "h5m": ("h5py",), "hmf": ("h5py",), "med": ("h5py",),
           "xdmf": ("h5py",)}

#: how long the child may take to start (an interpreter, numpy and meshio) before it reads: only
#: a broken installation or a machine under extreme load takes longer
START_SECONDS = 120.0

_CHILD = Path(__file__).with_name("mesh_child.py")


class MeshRead:
    """What the child read: ``points`` (an ``(n, d)`` float array) and ``point_data`` (name ->
    array of ``n`` numbers), as :class:`meshio.Mesh` has them."""

    def __init__(self, points: np.ndarray, point_data: dict[str, np.ndarray]):
        self.points, self.point_data = points, point_data


class ChildFailed(Exception):
    """meshio raised in the child: ``kind`` is ``"memory"``, ``"exit"`` (meshio's ``exit(1)``) or
    ``"error"``; ``message`` is the exception's text, ``printed`` what the child printed."""

    def __init__(self, kind: str, message: str, printed: str):
        super().__init__(message)
        self.kind, self.message, self.printed = kind, message, printed


class ChildTimeout(Exception):
    """The child did not finish reading within the limit (it was killed)."""


def filetypes(path: Path) -> list[str]:
    """meshio's file types for ``path``'s suffix (``[]`` if meshio does not know it)."""
    import meshio

    table = meshio._helpers.extension_to_filetypes  # meshio's own suffix table, as meshfiles uses it
    double = "".join(path.suffixes[-2:]).lower()
    return list(table.get(double, ())) or list(table.get(path.suffix.lower(), ()))


def needs_child(path: Path) -> bool:
    """Whether ``path`` is read in a child process: an HDF5-based format, on POSIX (the wait uses
    a selector on a pipe), with an interpreter to run the child (``sys.executable`` is empty in
    some embedded Pythons). Otherwise it is read in the process, under the Python-level limit."""
    return os.name == "posix" and bool(sys.executable) and any(t in HDF5_FILETYPES for t in filetypes(path))


def read_in_child(path: Path, seconds: float) -> MeshRead:
    """Read ``path`` with ``meshio.read`` in a child process, killed after ``seconds`` of reading.

    Raises
    ------
    ChildTimeout
        The read ran over ``seconds`` (the child is killed and waited for).
    ChildFailed
        meshio raised in the child.
    OSError
        The child could not be started, or ended before it read (a broken installation): the
        message names the file and what the child printed.
    """
    job = {"path": [p for p in sys.path if p and os.path.isabs(p)], "file": str(path), "seconds": seconds,
           "preload": sorted({m for t in filetypes(path) for m in PRELOAD.get(t, ())})}
    command = [sys.executable, "-I", "-S", str(_CHILD), json.dumps(job)]
    with subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                          close_fds=True) as child:
        try:
            started = _first_byte(child, START_SECONDS)
            if started != b"R":
                raise _ended_early(path, child)
            try:
                out, err = child.communicate(timeout=seconds)
            except subprocess.TimeoutExpired:
                raise ChildTimeout() from None
        finally:  # a time limit, Ctrl-C or SIGTERM in the parent: the child never outlives the read
            if child.poll() is None:
                child.kill()
                child.communicate()
    printed = err.decode("utf-8", "replace")
    if out[:1] == b"E":
        try:
            failure = json.loads(out[1:].decode("utf-8", "replace"))
            raise ChildFailed(str(failure["kind"]), str(failure["message"]), printed)
        except (ValueError, KeyError, TypeError):
            pass  # a report cut short: said below as a child that ended early
    if out[:1] != b"D" or child.returncode != 0:
        raise _ended_early(path, child, printed)
    import io

    try:
        with np.load(io.BytesIO(out[1:]), allow_pickle=False) as archive:
            names = json.loads(str(archive["names"]))
            arrays = [archive[f"arr_{i}"] for i in range(len(names) + 1)]
    except (ValueError, KeyError, OSError) as exc:  # pragma: no cover - the child wrote it whole
        raise OSError(f"{path}: the process reading it sent an unreadable result ({exc})") from None
    return MeshRead(arrays[0], dict(zip(names, arrays[1:])))


def _first_byte(child: subprocess.Popen, seconds: float) -> bytes:
    """The first byte the child writes, waiting at most ``seconds`` (``b""`` if none: it ended,
    or did not start in time). Read from the descriptor, not the buffered file, so that
    ``communicate`` afterwards gets every other byte."""
    fd = child.stdout.fileno()
    # a selector, not select.select: that refuses descriptors past 1023 (a process with many files open)
    with selectors.DefaultSelector() as selector:
        selector.register(fd, selectors.EVENT_READ)
        ready = selector.select(seconds)
    return os.read(fd, 1) if ready else b""


def _ended_early(path: Path, child: subprocess.Popen, printed: str | None = None) -> OSError:
    """The error for a child that ended (or hung at start-up) before it gave a result."""
    if printed is None:
        if child.poll() is None:
            child.kill()
        _, err = child.communicate()
        printed = err.decode("utf-8", "replace")
    lines = [line.strip() for line in printed.splitlines() if line.strip()]
    how = f"exit status {child.returncode}" if child.returncode is not None and child.returncode >= 0 \
        else f"signal {-child.returncode}" if child.returncode is not None else "no answer"
    last = f": {lines[-1][:300]}" if lines else ""
    return OSError(f"{path}: the process started to read it ended before it gave a result ({how}){last}")
