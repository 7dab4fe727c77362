"""Files too large to read whole — one LAS/LAZ file, or one ``.npy`` array, of 10⁹ points — cut
into ranges of rows for the tables' partition.

A :class:`engine.tiled.sources.FileSource` reads each file whole, in its summary pass, its
occupancy pass and every tile that touches the file's bounds: a survey delivered as one file
of 10⁹ points asked each of those tasks for ~24 GB of coordinates (and laspy's records beside
them); ``bezsurf dem`` read one ``.npy`` whole into the command's process, then sorted copies
of it. A set of files of which one holds more than :data:`CHUNK_POINTS` rows is therefore cut
into :class:`FileRange` pieces instead, each read at most :data:`CHUNK_POINTS` rows at a time
by its format's range reader (:data:`READERS`: laspy's ``seek`` / ``read_points``,
:func:`engine.io.lidar.read_las_range`; a slice of numpy's memory map,
:func:`engine.io.arrays.read_npy_range`), and goes the way of a large CSV or Parquet table
(:class:`engine.tiled.partition.TableSource`): the first pass summarizes each range (LAS
decoded once, its floats kept; a memory map is simply read again by the second pass), the
second writes it sorted by block, and the tiles read blocks, never the file. Sets of smaller
files (a survey's tiles) keep the file-per-task path.

A ``.npz`` archive is cut too (:func:`engine.io.arrays.read_npz_range`), though numpy memory-maps
no member of a zip (``np.load`` ignores ``mmap_mode`` for archives): a member ``np.savez`` stored
is a ``.npy`` file lying contiguous in the archive, memory-mapped there; a compressed one
(``np.savez_compressed``) is streamed, each range decompressing the member up to its rows, and
its floats are kept by the first pass for the second, as a LAZ range's are.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from engine.tiled.sources import FileReader, FileSource, TaskInputError

#: rows read from a file at once, at most; a file holding more is cut into ranges (a set
#: holding one is partitioned). 2²⁰ points are 24 MiB of x, y, z and ~30 of laspy's records;
#: a pass's task over 10⁶ rows of a table peaked 146 MiB above its start
#: (:data:`engine.tiled.partition.MAX_PIECE_ROWS`, the tables' largest piece, is the same)
CHUNK_POINTS = 1 << 20

LAS_SUFFIXES = frozenset({".las", ".laz"})
NPY_SUFFIXES = frozenset({".npy"})
NPZ_SUFFIXES = frozenset({".npz"})


@dataclass(frozen=True)
class Format:
    """How a format is read in ranges: ``rows(path)`` its row count by its header (0 when the
    header cannot be read: the whole-file reader then says what is wrong); ``columns(path,
    columns, want)`` ``(rows, chosen)`` with every check of its whole-file reader;
    ``read(path, chosen, start, stop)`` the chosen columns of rows ``[start, stop)``; ``word``
    what a row is called in messages (as :func:`engine.load` calls it); ``kept``: whether the
    first pass keeps a range's floats for the second (a decoded LAZ range) rather than the
    second reading it again (a memory map)."""

    rows: Callable[[Path], int]
    columns: Callable
    read: Callable
    word: str
    kept: bool


def _las_rows(path: Path) -> int:
    import laspy

    try:
        with laspy.open(path) as reader:
            return int(reader.header.point_count)
    except Exception:  # a damaged header: the reader of the path chosen says what is wrong
        return 0


def _format(path: str) -> Format:
    """The :class:`Format` of ``path`` by its suffix (LAS/LAZ, ``.npy`` or ``.npz``)."""
    suffix = Path(path).suffix.lower()
    if suffix in LAS_SUFFIXES:
        from engine.io.lidar import las_dimensions, read_las_range

        return Format(_las_rows, las_dimensions, read_las_range, "point", kept=True)
    if suffix in NPZ_SUFFIXES:
        from engine.io.arrays import npz_columns, npz_deflated, npz_rows, read_npz_range

        return Format(npz_rows, npz_columns, read_npz_range, "row", kept=npz_deflated(Path(path)))
    from engine.io.arrays import npy_columns, npy_rows, read_npy_range

    return Format(npy_rows, npy_columns, read_npy_range, "row", kept=False)


@dataclass(frozen=True)
class FileRange:
    """Rows ``[start, stop)`` of a LAS/LAZ, ``.npy`` or ``.npz`` file, its columns ``chosen`` (from
    its header by ``columns``: laspy's dimension names, ``x``, ``y``, ``z`` scaled by default; an
    array's field names or column indices; an archive's ``(array, key)`` pairs): a task's share
    of the file."""

    path: str
    chosen: tuple
    start: int
    stop: int

    @property
    def kept(self) -> bool:
        """Whether the first pass keeps this range's floats for the second (:class:`Format`)."""
        return _format(self.path).kept

    def read(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        from engine.io.errors import DataFileError

        try:
            x, y, z = _format(self.path).read(Path(self.path), self.chosen, self.start, self.stop)
        except DataFileError as exc:  # a plain ValueError crosses back from a worker process whole
            raise TaskInputError(str(exc)) from None
        return x, y, z

    def nonfinite(self) -> tuple[int, np.ndarray]:
        """How many of the range's rows hold a non-finite value, and the first five (0-based rows
        of the file)."""
        x, y, z = self.read()
        bad = np.flatnonzero(~(np.isfinite(x) & np.isfinite(y) & np.isfinite(z)))
        return len(bad), self.start + bad[:5]


def in_ranges(paths: Sequence[str]) -> bool:
    """Whether every path is of a format read in ranges (LAS/LAZ, ``.npy``, ``.npz``)."""
    return bool(paths) and all(Path(p).suffix.lower() in LAS_SUFFIXES | NPY_SUFFIXES | NPZ_SUFFIXES for p in paths)


def file_ranges(paths: Sequence[str], columns=None, piece_points: int | None = None) -> list[FileRange]:
    """Each file cut into ranges of at most ``piece_points`` rows (default :func:`piece_size` of
    all the files' rows); a file holding none gives no piece.

    Raises
    ------
    engine.io.DataFileError
        A file that is not of its suffix's format, whose header is damaged, that is shorter
        than its header says, or that lacks the chosen ``columns`` (its reader's words).
    """
    found = [(str(p), *_format(str(p)).columns(Path(p), columns, ("x", "y", "z"))) for p in paths]
    step = piece_points or piece_size(sum(count for _, count, _ in found))
    return [FileRange(path, tuple(chosen), start, min(start + step, count))
            for path, count, chosen in found for start in range(0, count, step)]


def nonfinite_problem(pieces: Sequence[FileRange], run):
    """The first file of ``pieces`` holding non-finite rows, as :func:`engine.load` says it (how
    many, the first five), or ``None``; one task a piece (``run`` computes a list of dask
    objects): what the first pass, each task seeing its range alone, cannot say."""
    import dask

    from engine.io.errors import DataFileError
    from engine.io.pointset import nonfinite_message

    found = run([dask.delayed(piece.nonfinite)() for piece in pieces])
    by_path: dict[str, list] = {}
    for piece, (count, rows) in zip(pieces, found):
        by_path.setdefault(piece.path, []).append((count, rows))
    for path, parts in by_path.items():
        count = sum(c for c, _ in parts)
        if count:
            rows = np.concatenate([r for _, r in parts])[:5]
            return DataFileError(path, nonfinite_message(count, rows.tolist(), _format(path).word), lines=rows)
    return None


def piece_size(total: int) -> int:
    """Rows of a piece for ``total`` rows: the tables' :func:`engine.tiled.partition.rows_a_piece`
    (about :data:`engine.tiled.partition.PIECES` pieces), never more than :data:`CHUNK_POINTS`."""
    from engine.tiled.partition import rows_a_piece

    return max(1, min(CHUNK_POINTS, rows_a_piece(total)))


def too_large(source: FileSource) -> bool:
    """Whether ``source`` is LAS/LAZ, ``.npy`` or ``.npz`` files read by :class:`FileReader`, one of them
    holding more than :data:`CHUNK_POINTS` rows (by its header; a header that cannot be read is
    left to the readers to describe)."""
    if not isinstance(source.reader, FileReader) or not in_ranges(source.paths):
        return False
    return any(count > CHUNK_POINTS for count in _counts(source).values())


def too_large_file(path: str) -> bool:
    """Whether ``path`` is a LAS/LAZ, ``.npy`` or ``.npz`` file holding more than :data:`CHUNK_POINTS` rows."""
    return in_ranges([path]) and _format(path).rows(Path(path)) > CHUNK_POINTS


def _counts(source: FileSource) -> dict[str, int]:
    """The row count in each file's header (:func:`engine.tiled.sources.file_source` read the
    LAS ones beside the CRS; the others are read here once, and kept on the source)."""
    counts = dict(source.points or {})
    for path in source.paths:
        if path not in counts:
            counts[path] = _format(path).rows(Path(path))
    source.points = counts
    return counts


def as_table(source: FileSource, scratch: str | None = None):
    """``source``'s files as a :class:`engine.tiled.partition.TableSource` of :class:`FileRange`
    pieces (its ``columns``, ``drop_nan`` and CRS), the blocks written under ``scratch``."""
    from engine.tiled.partition import TableSource

    reader = source.reader
    return TableSource(list(source.paths), reader.columns, reader.drop_nan,
                       scratch=scratch if scratch is not None else source.scratch, crs=source.crs)


def chunked(source: FileSource, scratch: str | None = None, cluster: bool = False):
    """``source`` as :func:`as_table` when it is :func:`too_large`, else ``source`` itself.

    On a cluster (``cluster``) the blocks must go to storage every worker reads: without a
    ``scratch`` directory (given, or the source's) the files keep the file-per-task path, whose
    tasks read the files themselves."""
    if not too_large(source):
        return source
    if cluster and scratch is None and source.scratch is None:
        return source
    return as_table(source, os.fspath(scratch) if scratch is not None else None)
