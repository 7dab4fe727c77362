"""Reading points from mesh/point-cloud files through meshio: PLY, OBJ, OFF, VTK, VTU, STL, ...

Only the vertices are used (a scan saved as a mesh is still scattered points); faces are
ignored. Columns are chosen among the vertex coordinates ``x``, ``y``, ``z`` (or 0, 1, 2).
"""

from __future__ import annotations

import contextlib
import io
from pathlib import Path
from typing import Sequence

import numpy as np

from engine.io import columns as column_choice
from engine.io.errors import DataFileError


def meshio_suffixes() -> frozenset[str]:
    """File suffixes meshio can read (lower case, with the dot)."""
    import meshio

    return frozenset(meshio._helpers.extension_to_filetypes)  # meshio's own suffix table


def read_mesh_points(path: Path, columns: column_choice.ColumnSpec, want: Sequence[str]) -> list[np.ndarray]:
    """The vertex coordinates of a mesh file, as 1-D float arrays."""
    import meshio

    _check_header(path)
    chatter = io.StringIO()
    try:
        # meshio prints its complaints and calls exit(1) on some broken files (an empty .ply or
        # .vtk): keep both from reaching the user, and say it once, naming the file
        with contextlib.redirect_stdout(chatter), contextlib.redirect_stderr(chatter):
            mesh = meshio.read(path)
    except (KeyboardInterrupt, MemoryError):
        raise
    except BaseException as exc:  # assorted errors on malformed files, and SystemExit
        raise DataFileError(path, f"meshio could not read it as {path.suffix or 'a mesh'}: "
                            f"{_reason(exc, chatter.getvalue())}") from None
    try:
        points = np.asarray(mesh.points, dtype=float)
    except (TypeError, ValueError):
        raise DataFileError(path, "its vertices are not numbers") from None
    if points.ndim != 2 or len(points) == 0:
        raise DataFileError(path, "no data rows (the file has no vertices)")
    if points.shape[1] < len(want):
        raise DataFileError(path, f"vertices have {points.shape[1]} coordinate(s), need {len(want)}")
    names = ["x", "y", "z"][: points.shape[1]]
    chosen = column_choice.resolve(path, columns, names, points.shape[1], want)
    return [np.ascontiguousarray(points[:, i]) for i in chosen]


#: how much of a PLY file may be header: real headers are a few hundred bytes
PLY_HEADER_LIMIT = 1 << 20


def _check_header(path: Path) -> None:
    """Refuse a PLY file whose header never ends, or an OFF file with nothing after ``OFF``:
    meshio reads lines until it finds them and, at the end of a truncated file, loops for ever.
    (Other meshio formats with such loops, Nastran, Tecplot, SU2, MDPA, FLAC3D, Medit, Gmsh,
    are not guarded yet.)"""
    suffix = path.suffix.lower()
    if suffix not in (".ply", ".off"):
        return
    with open(path, "rb") as handle:
        head = handle.read(PLY_HEADER_LIMIT)
    if suffix == ".off":
        lines = [line.strip() for line in head.splitlines()[1:]]
        if not any(line and not line.startswith(b"#") for line in lines):
            raise DataFileError(path, "truncated OFF: no vertex count after the OFF line", [2])
        return
    if not head.startswith(b"ply"):
        raise DataFileError(path, "not a PLY file (it does not start with 'ply')", [1])
    if b"end_header" not in head:
        raise DataFileError(path, "truncated PLY: the header has no end_header line")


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
