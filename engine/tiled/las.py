"""LAS/LAZ files too large to read whole, cut into ranges of points for the tables' partition.

A :class:`engine.tiled.sources.FileSource` reads each file whole, in its summary pass, its
occupancy pass and every tile that touches the file's bounds: a survey delivered as one LAS
file of 10⁹ points asked each of those tasks for ~24 GB of coordinates (and laspy's records
beside them). A set of files of which one holds more than :data:`CHUNK_POINTS` points is
therefore cut into :class:`LasPiece` ranges of points instead — each read with laspy's own
``seek`` / ``read_points`` (:func:`engine.io.lidar.read_las_range`), at most
:data:`CHUNK_POINTS` at a time — and goes the way of a large CSV or Parquet table
(:class:`engine.tiled.partition.TableSource`): the first pass summarizes each range and keeps
its floats, the second writes it sorted by block, and the tiles read blocks, never the file.
Sets of smaller files (a survey's tiles) keep the file-per-task path.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from engine.tiled.sources import FileReader, FileSource, TaskInputError

#: points read from a LAS/LAZ file at once, at most; a file holding more is cut into ranges
#: (a set holding one is partitioned). 2²⁰ points are 24 MiB of x, y, z and ~30 of laspy's
#: records; a pass's task over 10⁶ rows of a table peaked 146 MiB above its start
#: (:data:`engine.tiled.partition.MAX_PIECE_ROWS`, the tables' largest piece, is the same)
CHUNK_POINTS = 1 << 20

LAS_SUFFIXES = frozenset({".las", ".laz"})


@dataclass(frozen=True)
class LasPiece:
    """Points ``[start, stop)`` of a LAS/LAZ file, its ``dimensions`` (chosen by ``columns``
    from its header: ``x``, ``y``, ``z`` scaled by default): a task's share of the file."""

    path: str
    dimensions: tuple[str, ...]
    start: int
    stop: int

    def read(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        from engine.io.errors import DataFileError
        from engine.io.lidar import read_las_range

        try:
            x, y, z = read_las_range(Path(self.path), self.dimensions, self.start, self.stop)
        except DataFileError as exc:  # a plain ValueError crosses back from a worker process whole
            raise TaskInputError(str(exc)) from None
        return x, y, z


def is_lidar(paths: Sequence[str]) -> bool:
    """Whether every path is a LAS/LAZ file."""
    return bool(paths) and all(Path(p).suffix.lower() in LAS_SUFFIXES for p in paths)


def las_pieces(paths: Sequence[str], columns=None, piece_points: int | None = None) -> list[LasPiece]:
    """Each file cut into ranges of at most ``piece_points`` points (default
    :func:`piece_size` of all the files' points); a file holding none gives no piece.

    Raises
    ------
    engine.io.DataFileError
        A file that is not LAS, whose header is damaged, that is shorter than its header says
        (uncompressed), or that lacks the chosen ``columns``.
    """
    from engine.io.lidar import las_dimensions

    found = [(str(p), *las_dimensions(Path(p), columns, ("x", "y", "z"))) for p in paths]
    step = piece_points or piece_size(sum(count for _, count, _ in found))
    return [LasPiece(path, dimensions, start, min(start + step, count))
            for path, count, dimensions in found for start in range(0, count, step)]


def piece_size(total: int) -> int:
    """Points of a piece for ``total`` points: the tables' :func:`engine.tiled.partition.rows_a_piece`
    (about :data:`engine.tiled.partition.PIECES` pieces), never more than :data:`CHUNK_POINTS`."""
    from engine.tiled.partition import rows_a_piece

    return max(1, min(CHUNK_POINTS, rows_a_piece(total)))


def too_large(source: FileSource) -> bool:
    """Whether ``source`` is LAS/LAZ files read by :class:`FileReader`, one of them holding more
    than :data:`CHUNK_POINTS` points (by its header; a header that cannot be read is left to
    the readers to describe)."""
    if not isinstance(source.reader, FileReader) or not is_lidar(source.paths):
        return False
    return any(count > CHUNK_POINTS for count in _counts(source).values())


def _counts(source: FileSource) -> dict[str, int]:
    """The point count in each file's header (:func:`engine.tiled.sources.file_source` read
    them beside the CRS; else read here once, and kept on the source)."""
    if source.points is None or not set(source.paths) <= set(source.points):
        import laspy

        counts = {}
        for path in source.paths:
            try:
                with laspy.open(path) as reader:
                    counts[path] = int(reader.header.point_count)
            except Exception:  # a damaged header: the reader of the path chosen says what is wrong
                counts[path] = 0
        source.points = counts
    return source.points


def as_table(source: FileSource, scratch: str | None = None):
    """``source``'s files as a :class:`engine.tiled.partition.TableSource` of :class:`LasPiece`
    ranges (its ``columns``, ``drop_nan`` and CRS), the blocks written under ``scratch``."""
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
