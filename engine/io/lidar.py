"""Reading LAS/LAZ lidar point clouds through laspy (the optional ``lidar`` extra).

``x``, ``y``, ``z`` are laspy's scaled coordinates (metres, usually); any other point
dimension (``intensity``, ``gps_time``, ...) can be chosen with ``columns``. LAZ needs a
compression backend as well; the ``lidar`` extra brings lazrs (``pip install "laspy[lazrs]"``
otherwise).

:func:`read_las` reads a whole file; :func:`las_dimensions` and :func:`read_las_range` read a
large one in bounded ranges of points (``reader.seek`` / ``read_points``), as the tiled path
cuts a 10⁹-point file (:mod:`engine.tiled.ranges`), with the same checks and messages.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from engine.io import columns as column_choice
from engine.io.errors import DataFileError


def read_las(path: Path, columns: column_choice.ColumnSpec, want: Sequence[str]) -> list[np.ndarray]:
    """The chosen dimensions of a LAS/LAZ file as 1-D float arrays."""
    laspy = _opened_laspy(path)
    _check_length(laspy, path)
    try:
        las = laspy.read(path)
    except Exception as exc:  # laspy's LaspyException, numpy's errors on cut records, I/O errors
        raise _unreadable(path, exc) from None
    claimed, found = int(las.header.point_count), len(las.points)
    if found < claimed:
        raise DataFileError(path, f"truncated: the header says {claimed} points but the file holds {found}")
    names = _dimension_names(las.point_format)
    chosen = column_choice.resolve(path, columns, names, len(names), want)
    return [np.asarray(getattr(las, names[i]), dtype=float) for i in chosen]


def las_dimensions(path: Path, columns: column_choice.ColumnSpec, want: Sequence[str]) -> tuple[int, tuple[str, ...]]:
    """``(points, dimensions)``: the header's point count and the names of the dimensions
    ``columns`` chooses (``x``, ``y``, ``z`` scaled), read from the header alone.

    Raises
    ------
    engine.io.DataFileError
        Not a LAS file, a header laspy cannot read, an uncompressed file shorter than its
        header says, or ``columns`` naming no dimension of it.
    """
    laspy = _opened_laspy(path)
    _check_length(laspy, path)
    try:
        with laspy.open(path) as reader:
            header = reader.header
            claimed, point_format = int(header.point_count), header.point_format
    except Exception as exc:
        raise _unreadable(path, exc) from None
    names = _dimension_names(point_format)
    chosen = column_choice.resolve(path, columns, names, len(names), want)
    return claimed, tuple(names[i] for i in chosen)


def read_las_range(path: Path, dimensions: Sequence[str], start: int, stop: int) -> list[np.ndarray]:
    """Points ``[start, stop)`` of a LAS/LAZ file, the ``dimensions`` (from :func:`las_dimensions`)
    as 1-D float arrays: only those points are decoded and held (a LAZ file is decompressed from
    the start of the compressed chunk holding ``start``).

    Raises
    ------
    engine.io.DataFileError
        Damaged or cut-short point records, or fewer points than the range asks for.
    """
    laspy = _opened_laspy(path)
    try:
        with laspy.open(path) as reader:
            claimed = int(reader.header.point_count)
            reader.seek(start)
            points = reader.read_points(stop - start)
    except Exception as exc:
        raise _unreadable(path, exc) from None
    if len(points) < stop - start:
        raise DataFileError(path, f"truncated: the header says {claimed} points but the file holds {start + len(points)}")
    return [np.asarray(getattr(points, name), dtype=float) for name in dimensions]


def _opened_laspy(path: Path):
    """laspy, once ``path`` is known to start as a LAS file does."""
    try:
        import laspy
    except ImportError:
        raise DataFileError(
            path,
            "reading LAS/LAZ files needs laspy: pip install 'bezsurf[lidar]' (or pip install laspy; "
            "for .laz also lazrs: pip install 'laspy[lazrs]')",
        ) from None
    with open(path, "rb") as handle:
        signature = handle.read(4)
    if signature != b"LASF":
        raise DataFileError(path, "not a LAS file (it does not start with the signature LASF)")
    return laspy


def _dimension_names(point_format) -> list[str]:
    """``x, y, z`` (scaled) first, then the other dimensions (the raw ``X, Y, Z`` left out)."""
    return ["x", "y", "z"] + [n for n in point_format.dimension_names if n.lower() not in ("x", "y", "z")]


def _unreadable(path: Path, exc: Exception) -> DataFileError:
    """The one-line error for laspy's failure to read ``path`` (LaspyException, lazrs' errors,
    numpy's on cut records, I/O errors)."""
    message = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    if "laz" in message.lower():
        return DataFileError(path, f"laspy could not read it: {message} "
                             "(for .laz install a backend: pip install 'laspy[lazrs]')")
    return DataFileError(path, f"not a readable LAS file: its header or point records are damaged "
                         f"or cut short (laspy: {message})")


def _check_length(laspy, path: Path) -> None:
    """Refuse an uncompressed LAS file shorter than its header says, before laspy allocates the
    points: a damaged count of 10⁹ points in a 397-byte file was "laspy: MemoryError" (tens of
    GB asked for). A header laspy cannot read is left to :func:`laspy.read` to describe."""
    try:
        with laspy.open(path) as reader:
            header = reader.header
            if header.are_points_compressed:  # LAZ: its size says nothing of the count
                return
            claimed, start, record = int(header.point_count), int(header.offset_to_point_data), int(header.point_format.size)
    except Exception:  # a damaged header: laspy.read says what is wrong with it
        return
    size = path.stat().st_size
    if record > 0 and start + claimed * record > size:
        found = max(0, size - start) // record
        raise DataFileError(path, f"truncated: the header says {claimed} points but the file holds {found}")
