"""Reading points from mesh/point-cloud files through meshio: PLY, OBJ, OFF, VTK, VTU, STL, ...

Only the vertices are used (a scan saved as a mesh is still scattered points); faces are
ignored. Columns are chosen among the vertex coordinates ``x``, ``y``, ``z`` (or 0, 1, 2).
"""

from __future__ import annotations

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

    try:
        mesh = meshio.read(path)
    except Exception as exc:  # meshio raises assorted errors on malformed files
        message = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise DataFileError(path, f"meshio could not read it as {path.suffix or 'a mesh'}: {message}") from None
    points = np.asarray(mesh.points, dtype=float)
    if points.ndim != 2 or len(points) == 0:
        raise DataFileError(path, "no data rows (the file has no vertices)")
    if points.shape[1] < len(want):
        raise DataFileError(path, f"vertices have {points.shape[1]} coordinate(s), need {len(want)}")
    names = ["x", "y", "z"][: points.shape[1]]
    chosen = column_choice.resolve(path, columns, names, points.shape[1], want)
    return [np.ascontiguousarray(points[:, i]) for i in chosen]
