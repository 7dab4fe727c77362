"""Reading LAS/LAZ lidar point clouds through laspy (the optional ``lidar`` extra).

``x``, ``y``, ``z`` are laspy's scaled coordinates (metres, usually); any other point
dimension (``intensity``, ``gps_time``, ...) can be chosen with ``columns``. LAZ needs a
compression backend as well; the ``lidar`` extra brings lazrs (``pip install "laspy[lazrs]"``
otherwise).
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from engine.io import columns as column_choice
from engine.io.errors import DataFileError


def read_las(path: Path, columns: column_choice.ColumnSpec, want: Sequence[str]) -> list[np.ndarray]:
    """The chosen dimensions of a LAS/LAZ file as 1-D float arrays."""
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
    _check_length(laspy, path)
    try:
        las = laspy.read(path)
    except Exception as exc:  # laspy's LaspyException, numpy's errors on cut records, I/O errors
        message = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        if "laz" in message.lower():
            raise DataFileError(path, f"laspy could not read it: {message} "
                                "(for .laz install a backend: pip install 'laspy[lazrs]')") from None
        raise DataFileError(path, f"not a readable LAS file: its header or point records are damaged "
                            f"or cut short (laspy: {message})") from None
    claimed, found = int(las.header.point_count), len(las.points)
    if found < claimed:
        raise DataFileError(path, f"truncated: the header says {claimed} points but the file holds {found}")
    names = ["x", "y", "z"] + [n for n in las.point_format.dimension_names if n.lower() not in ("x", "y", "z")]
    chosen = column_choice.resolve(path, columns, names, len(names), want)
    return [np.asarray(getattr(las, names[i]), dtype=float) for i in chosen]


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
