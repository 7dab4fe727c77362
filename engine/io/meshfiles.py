"""Reading points from mesh/point-cloud files through meshio: PLY, OBJ, OFF, VTK, VTU, STL, ...
(Exodus and the other HDF5-based formats in a child process: :mod:`engine.io.isolated`)

Only the vertices are used (a scan saved as a mesh is still scattered points); faces are
ignored. Columns are chosen among the vertex coordinates ``x``, ``y``, ``z`` (or 0, 1, 2) and
the other per-vertex values (PLY properties, VTK point data) by name.
"""

from __future__ import annotations

import contextlib
import ctypes
import io
import re
import threading
import warnings
from pathlib import Path
from typing import Iterator, Sequence

import numpy as np

from engine.io import columns as column_choice
from engine.io import isolated
from engine.io.errors import DataFileError


def meshio_suffixes() -> frozenset[str]:
    """File suffixes meshio can read (lower case, with the dot)."""
    import meshio

    return frozenset(meshio._helpers.extension_to_filetypes)  # meshio's own suffix table


def read_mesh_points(path: Path, columns: column_choice.ColumnSpec, want: Sequence[str]) -> list[np.ndarray]:
    """The vertex coordinates of a mesh file, as 1-D float arrays."""
    declared, binary = _check_header(path)
    limit = read_seconds(path.stat().st_size)
    if isolated.needs_child(path):  # HDF5 underneath: C code that no limit in this process stops
        mesh = _read_isolated(path, limit)
    else:
        mesh = _read_here(path, limit, declared, binary)
    return _vertices(path, mesh, columns, want, declared)


def _read_here(path: Path, limit: float, declared: int | None, binary: bool):
    """``meshio.read(path)`` in this process, under :func:`time_limit`."""
    import meshio

    chatter = io.StringIO()
    try:
        with time_limit(limit):
            try:
                # meshio prints its complaints and calls exit(1) on some broken files (an empty
                # .ply or .vtk): keep both from reaching the user, and say it once, naming the file
                # (and its readers' warnings: numpy's "genfromtxt: Empty input file" on a PLY
                # cut after its header reached an engine.load caller before the error)
                with contextlib.redirect_stdout(chatter), contextlib.redirect_stderr(chatter), \
                        warnings.catch_warnings(record=True):
                    mesh = meshio.read(path)
            except (KeyboardInterrupt, ReadTimeout):
                raise
            except MemoryError:  # a damaged count asking for petabytes, or a file beyond this machine
                raise DataFileError(path, OUT_OF_MEMORY) from None
            except BaseException as exc:  # assorted errors on malformed files, and SystemExit
                mesh = _obj_vertices(path) if _obj_count_mismatch(path, exc) else None
                if mesh is None:
                    hint = f" (truncated? its header declares {declared} vertices)" if declared and binary else ""
                    raise _could_not_read(path, exc, chatter.getvalue(), hint) from None
    except ReadTimeout:
        raise _not_finished(path, limit) from None
    return mesh


def _read_isolated(path: Path, limit: float):
    """``meshio.read(path)`` in a child process (:mod:`engine.io.isolated`), its failures told as
    :func:`_read_here` tells them."""
    try:
        return isolated.read_in_child(path, limit)
    except isolated.ChildTimeout:
        raise _not_finished(path, limit) from None
    except isolated.ChildFailed as failed:
        if failed.kind == "memory":
            raise DataFileError(path, OUT_OF_MEMORY) from None
        stand_in = SystemExit() if failed.kind == "exit" else Exception(failed.message)
        raise _could_not_read(path, stand_in, failed.printed) from None


def _not_finished(path: Path, limit: float) -> DataFileError:
    return DataFileError(path, f"meshio did not finish reading it as {path.suffix or 'a mesh'} in {limit:.3g} s: "
                         "the file is probably truncated or damaged")


#: what a read that ran out of memory is told as
OUT_OF_MEMORY = ("meshio ran out of memory reading it: a damaged vertex or cell count, or a file too large "
                 "for the free memory")


def _vertices(path: Path, mesh, columns: column_choice.ColumnSpec, want: Sequence[str],
              declared: int | None) -> list[np.ndarray]:
    """The chosen columns of what meshio read."""
    try:
        points = np.asarray(mesh.points, dtype=float)
    except (TypeError, ValueError):
        raise DataFileError(path, "its vertices are not numbers") from None
    if declared is not None and (points.ndim != 2 or len(points) < declared):
        # meshio's ASCII reader stops at the end of the file: 4 of 5 declared vertices made a surface
        raise DataFileError(path, f"truncated PLY: its header declares {declared} vertices, the file holds "
                            f"{len(points) if points.ndim == 2 else 0}")
    if points.ndim != 2 or len(points) == 0:
        raise DataFileError(path, "no data rows (the file has no vertices)")
    names, values = vertex_columns(points, mesh.point_data)
    if columns is None:  # by name only: a vertex value "intensity" is not z because it comes third
        missing = [w for w in want if not column_choice._matches(names, w)]
        if missing:
            raise DataFileError(path, f"its vertices have no {', '.join(missing)} (vertex columns: "
                                f"{column_choice._some(names)}); choose them with --columns (columns=)")
    chosen = column_choice.resolve(path, columns, names, len(names), want)
    if columns is None and "z" in want and len(names) > 3 and names[chosen[-1]] == "z" \
            and np.ptp(values[chosen[-1]]) == 0:  # a 2-D mesh with its heights as point data
        others = column_choice._some(names[3:])
        warnings.warn(FlatMeshWarning(f"{path}: z is {values[chosen[-1]][0]:g} at every vertex; its other per-vertex "
                                      f"values ({others}) may hold the heights: choose one with --columns x,y,NAME "
                                      "(columns=)"), stacklevel=4)
    return [np.ascontiguousarray(values[i], dtype=float) for i in chosen]


def _obj_count_mismatch(path: Path, exc: BaseException) -> bool:
    """Whether meshio refused an OBJ file only because it has another number of texture
    coordinates (``vt``) or normals (``vn``) than vertices: valid OBJ (a textured scan's seams
    give a vertex several ``vt``), which meshio 5.3 takes for per-vertex data of the wrong length."""
    return path.suffix.lower() == ".obj" and isinstance(exc, ValueError) and "obj:v" in str(exc)


def _obj_vertices(path: Path):
    """The vertices (``v x y z [w | r g b]`` lines) of an OBJ file, as a mesh with no cells or
    point data, parsed by numpy; ``None`` if they are not one table of numbers."""
    import meshio

    with open(path, "rb") as handle:
        lines = [line[1:].decode("latin-1") for line in handle if line[:2] in (b"v ", b"v\t")]
    try:
        points = np.loadtxt(lines, ndmin=2, dtype=float, comments="#")
    except ValueError:
        return None
    return meshio.Mesh(points[:, :3], [])


class FlatMeshWarning(UserWarning):
    """A mesh file's vertices all have one z while it carries other per-vertex values."""


def vertex_columns(points: np.ndarray, point_data: dict) -> tuple[list[str], list[np.ndarray]]:
    """The columns a mesh file holds per vertex: its coordinates ``x``, ``y``, ``z`` and then
    each numeric per-vertex value meshio read (PLY properties, VTK point data) by name.

    meshio makes coordinates only of *consecutive* ``x y z`` properties: a PLY whose vertex
    holds ``x y intensity z`` has 2-D points and ``z`` among the point data, where it is found
    here by name, as ``intensity`` is for ``columns="x,y,intensity"``.
    """
    names = ["x", "y", "z"][: points.shape[1]]
    values = [points[:, i] for i in range(len(names))]
    for key, data in point_data.items():
        data = np.asarray(data)
        if data.shape == (len(points),) and np.issubdtype(data.dtype, np.number) \
                and not np.iscomplexobj(data) and str(key) not in names:
            names.append(str(key))
            values.append(data)
    return names, values


#: how long meshio may take to read a file: a base plus a rate per megabyte (its slowest ASCII
#: readers manage a few MB/s); meshio's readers for Nastran, MDPA and others loop for ever on
#: some truncated files, reading past the end
READ_SECONDS_BASE = 5.0
READ_SECONDS_PER_MB = 2.0


def read_seconds(size: int) -> float:
    """The time limit for reading a mesh file of ``size`` bytes."""
    return READ_SECONDS_BASE + READ_SECONDS_PER_MB * size / 2**20


#: how often a time limit's exception is delivered again after the first (see time_limit)
REFIRE_SECONDS = 0.1


class ReadTimeout(Exception):
    """Raised inside a read that ran over its :func:`time_limit`."""


@contextlib.contextmanager
def time_limit(seconds: float) -> Iterator[None]:
    """Interrupt the block with :class:`ReadTimeout` if it runs longer than ``seconds``.

    meshio's endless loops are Python loops, so an exception raised in the reading thread
    ends them: a timer thread raises it there with ``PyThreadState_SetAsyncExc``. Unlike
    ``signal.alarm`` this works in any thread (the TUI reads files in a worker thread) and
    covers every format meshio reads, present and future, not only the loops found so far.
    It cannot end a read stuck in C code (the HDF5 library under a damaged Exodus file: a
    fuzzed file hung a test run for 13 minutes): the formats meshio reads through HDF5 are
    read in a child process instead, killed at the limit (:mod:`engine.io.isolated`).
    Outside CPython the block runs without a limit.
    """
    set_async = getattr(getattr(ctypes, "pythonapi", None), "PyThreadState_SetAsyncExc", None)
    if set_async is None:  # pragma: no cover - not CPython
        yield
        return
    thread = ctypes.c_ulong(threading.get_ident())
    lock = threading.Lock()
    state = {"active": True, "fired": False}

    def start(delay: float) -> None:
        state["timer"] = timer = threading.Timer(delay, fire)
        timer.daemon = True
        timer.start()

    def fire() -> None:
        with lock:
            if state["active"]:
                state["fired"] = True
                set_async(thread, ctypes.py_object(ReadTimeout))
                # an exception that lands in a gc callback or a __del__ is printed and dropped
                # while the loop goes on: deliver it again until the block has ended
                start(REFIRE_SECONDS)

    with lock:
        start(seconds)
    try:
        yield
    finally:
        with lock:
            state["active"] = False
            state["timer"].cancel()
        if state["fired"]:
            set_async(thread, ctypes.c_void_p(None))  # drop it if it has not been raised yet
            raise ReadTimeout()


#: how much of a PLY file may be header: real headers are a few hundred bytes
PLY_HEADER_LIMIT = 1 << 20


def _check_header(path: Path) -> tuple[int | None, bool]:
    """Refuse a PLY file whose header never ends, or an OFF file with nothing after ``OFF``:
    meshio reads lines until it finds them and, at the end of a truncated file, loops for ever.
    (Other formats with such loops are caught by :func:`time_limit`; these two are common
    enough to fail at once.) For a PLY file, the number of vertices its header declares and
    whether it is binary (``(None, False)`` otherwise)."""
    suffix = path.suffix.lower()
    if suffix not in (".ply", ".off"):
        return None, False
    with open(path, "rb") as handle:
        head = handle.read(PLY_HEADER_LIMIT)
    if suffix == ".off":
        lines = [line.strip() for line in head.splitlines()[1:]]
        if not any(line and not line.startswith(b"#") for line in lines):
            raise DataFileError(path, "truncated OFF: no vertex count after the OFF line", [2])
        return None, False
    if not head.startswith(b"ply"):
        raise DataFileError(path, "not a PLY file (it does not start with 'ply')", [1])
    if b"end_header" not in head:
        raise DataFileError(path, "truncated PLY: the header has no end_header line")
    header = head[: head.index(b"end_header")]
    _check_ply_vertex_order(path, header)
    counts = [words[2] for words in (line.split() for line in header.splitlines())
              if words[:2] == [b"element", b"vertex"] and len(words) == 3]
    return int(counts[0]) if counts and counts[0].isdigit() else None, b"format binary" in header


def _check_ply_vertex_order(path: Path, header: bytes) -> None:
    """Refuse an ASCII PLY whose vertex properties meshio would misread.

    meshio's ASCII reader takes property 0 as x if it is named x, 1 as y if named y, 2 as z if
    named z, and then drops as many properties from the *front* of the rest: "z y x" came back
    as points y (x and z lost), "x a z" as points (x, z) under a dropped "a". It is right
    exactly when the coordinates it found are a prefix (x; x y; x y z), any other property
    following them (z of "x y intensity z" is then found by name, :func:`vertex_columns`).
    """
    lines = [line.split() for line in header.decode("ascii", "replace").splitlines()]
    if not any(words[:2] == ["format", "ascii"] for words in lines):
        return  # meshio's binary reader takes x, y and z by name
    names: list[str] = []
    in_vertex = False
    for words in lines:
        if words[:1] == ["element"]:
            in_vertex = words[1:2] == ["vertex"]
        elif in_vertex and words[:1] == ["property"] and len(words) == 3:  # not "property list ..."
            names.append(words[2])
    matched = [i for i, axis in enumerate("xyz") if names[i : i + 1] == [axis]]
    if matched != list(range(len(matched))) or not matched and any(axis in names for axis in "xyz"):
        raise DataFileError(path, f"its vertex properties come in the order {' '.join(names[:8])}: meshio, "
                            "which reads ASCII PLY, finds the coordinates only in the order x y z from the "
                            "first property; save it with x, y, z first (or as binary PLY)")


def _could_not_read(path: Path, exc: BaseException, chatter: str, hint: str = "") -> DataFileError:
    """The error for a file meshio raised on: its reason, or, when meshio's reader for the format
    needs a package that is not installed (h5py for .cgns, .med, .h5m; netCDF4 for Exodus), which."""
    reason = _reason(exc, chatter)
    missing = re.fullmatch(r"No module named '([A-Za-z0-9_]+)[.'].*", reason)
    if missing:
        package = missing.group(1)
        return DataFileError(path, f"reading {path.suffix or 'such'} files needs the Python package {package}, "
                             f"which is not installed: pip install {package}")
    return DataFileError(path, f"meshio could not read it as {path.suffix or 'a mesh'}: {reason}{hint}")


def _reason(exc: BaseException, chatter: str) -> str:
    """The first line of what went wrong: the exception's message, else what meshio printed."""
    if isinstance(exc, SystemExit):
        lines = [line.strip() for line in chatter.splitlines() if line.strip()]
        return lines[0] if lines else "the file is empty or malformed"
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    if not lines:
        return type(exc).__name__
    # numpy's "Some errors were detected !" says what they were on the next line
    return f"{lines[0]} {lines[1]}" if len(lines) > 1 and lines[0].endswith(("!", ":")) else lines[0]
