"""``load(path)``: scattered points from any supported file, chosen by the file's suffix.

=====================  ==================================================================
suffix                 read by
=====================  ==================================================================
.csv .tsv .txt .dat    :mod:`engine.io.text` (also .xyz .pts .asc and unknown suffixes)
.npy .npz              :mod:`engine.io.arrays`
.ply .obj .off .vtk …  :mod:`engine.io.meshfiles` (meshio; any format meshio reads)
.las .laz              :mod:`engine.io.lidar` (laspy, optional extra ``lidar``)
=====================  ==================================================================

meshio has no reader for ``.xyz``; such files are whitespace-separated ``x y z`` text, so
they go to the text reader.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from engine.io import arrays, lidar, meshfiles, text
from engine.io.columns import ColumnSpec
from engine.io.errors import DataFileError
from engine.io.pointset import PointSet, finish

TEXT_SUFFIXES = frozenset({".csv", ".tsv", ".tab", ".txt", ".dat", ".xyz", ".pts", ".asc", ".text", ""})
LIDAR_SUFFIXES = frozenset({".las", ".laz"})


def load(
    path: str | Path,
    columns: ColumnSpec = None,
    drop_nan: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> PointSet:
    """Read scattered points ``(x, y, z)`` from a file, the format chosen by its suffix.

    Parameters
    ----------
    path : str or Path
        A text (.csv .tsv .txt .xyz …), NumPy (.npy .npz), mesh (.ply .obj .vtk …, through
        meshio) or LAS/LAZ file (the ``lidar`` extra).
    columns : str or sequence, optional
        Which columns hold x, y, z: header names or 0-based indices (``"lon,lat,height"``,
        ``"0,1,3"``); default ``x,y,z`` or the first three.
    drop_nan : bool, optional
        Leave out rows with NaN, empty or infinite values instead of failing on them.
    progress : callable, optional
        Called as ``progress(bytes_read, file_size)`` after each chunk of a text file, for a
        front end's progress bar (the engine draws nothing).

    Returns
    -------
    PointSet
        ``x``, ``y``, ``z`` as float arrays, and how many rows ``drop_nan`` left out.

    Raises
    ------
    DataFileError
        A ``ValueError`` naming the file, the line and the problem (bad values, NaN rows with
        their line numbers, a truncated or damaged file).
    OSError
        The file cannot be opened.

    Examples
    --------
    >>> import engine, tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "pts.csv"
    >>> _ = p.write_text("x,y,z\\n0,0,1\\n1,0,2\\n0,1,3\\n")
    >>> engine.load(p).z
    array([1., 2., 3.])
    """
    path = _path(path)
    values, row_names, row_word = _read(path, columns, ("x", "y", "z"), progress)
    return finish(path, *values, drop_nan=drop_nan, row_names=row_names, row_word=row_word)


def load_xy(
    path: str | Path, columns: ColumnSpec = None, drop_nan: bool = False,
    progress: Callable[[int, int], None] | None = None, report: Callable[[str], None] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Read query points ``(x, y)`` (two columns) with the same formats and rules as :func:`load`;
    ``report``, if given, is told in one sentence how many rows ``drop_nan`` left out."""
    path = _path(path)
    (x, y), row_names, row_word = _read(path, columns, ("x", "y"), progress)
    points = finish(path, x, y, np.zeros_like(x), drop_nan=drop_nan, row_names=row_names, row_word=row_word)
    if report is not None and points.dropped:
        report(f"{path}: left out {points.dropped} query row(s) with NaN or missing values (--drop-nan)")
    return points.x, points.y


def _path(path: str | Path) -> Path:
    """``path`` as a Path; an empty string is refused (``Path("")`` is the current directory)."""
    if isinstance(path, str) and not path.strip():
        raise ValueError("no data file given (the path is empty)")
    return Path(path)


def _read(path: Path, columns: ColumnSpec, want: Sequence[str], progress: Callable[[int, int], None] | None):
    """(list of columns, row-naming function or None, word for a row)."""
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    if path.is_dir():
        raise DataFileError(path, "is a directory, not a data file")
    if not path.is_file():  # a FIFO would block the second opening for ever: readers open a file more than once
        raise DataFileError(path, f"is not a regular file ({_kind_of_special(path)}): save the data to a file "
                            "and give its path")
    if path.is_file() and path.stat().st_size == 0:
        raise DataFileError(path, "no data rows (the file is empty)", [1])
    suffix = path.suffix.lower()
    if suffix == ".npy":
        return arrays.read_npy(path, columns, want), None, "row"
    if suffix == ".npz":
        return arrays.read_npz(path, columns, want), None, "row"
    if suffix in LIDAR_SUFFIXES:
        return lidar.read_las(path, columns, want), None, "point"
    double = "".join(path.suffixes[-2:]).lower()  # meshio's compressed .vol.gz, .post.gz, .dato.gz
    if len(path.suffixes) > 1 and double in meshfiles.meshio_suffixes() or suffix not in TEXT_SUFFIXES and suffix in meshfiles.meshio_suffixes():
        return meshfiles.read_mesh_points(path, columns, want), None, "vertex"
    table = text.read_table(path, columns, want, progress or None)  # False (tiled sources): none
    return list(table.values), table.line_of, "line"


def _kind_of_special(path: Path) -> str:
    """What a path that exists but is neither a regular file nor a directory is, in words."""
    import stat

    mode = path.stat().st_mode
    for test, name in ((stat.S_ISFIFO, "a named pipe"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "a special file"  # pragma: no cover - every POSIX kind is named above
