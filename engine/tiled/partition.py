"""Large tables (CSV, Parquet) partitioned with Dask into blocks of bins, in two passes.

A table too large for one process reaches the tiles in three steps, none of which holds all
the points anywhere:

1. The input is cut into *pieces*, one task each: Parquet row groups in slices of at most
   :func:`rows_a_piece` rows (read with pyarrow), text through :func:`read_table`, a
   :class:`dask.dataframe.DataFrame` in byte ranges of ``blocksize``, LAS/LAZ, ``.npy`` or ``.npz`` files
   too large to read whole in ranges of rows (:mod:`engine.tiled.ranges`, read with laspy or from
   numpy's memory map). The first pass measures
   each piece (count, extremes, convex-hull vertices: :func:`engine.tiled.plan.summarize`);
   text is parsed (LAS decoded) here, once, and its floats kept in a scratch ``.npy``.
2. Once the global facts are known, the second pass gives every point the id of its *block*
   — a square of bins about the size of a tile — and writes each piece sorted by block to one
   ``.npy``, returning which bins hold points (the occupancy the certificates need: no third
   pass) and either where each block starts in it (an *index of pieces*: ordered input, whose
   pieces each span a few blocks) or, when the pieces are in random order and the index would
   list more than :data:`DENSE` pieces per block, the points per block, summed over a tree of
   tasks; then a *shuffle* stage, one task per range of blocks holding about
   :data:`GROUP_POINTS` points, gathers that range's slice of every piece into one file
   (:func:`gather_group`), so that each block is one slice of one file. Dask schedules every
   step; the points move through storage, only counts and the index through the scheduler.
3. A tile task reads the blocks its tile *plus halo* touches (:class:`BlockSource`,
   memory-mapped slices), so the halo points, which belong to neighbouring tiles, reach it
   without being stored twice: a halo that has to widen (:mod:`engine.tiled.tile`) simply
   reads more blocks, which fixed halo copies could not serve. The task carries only the index
   rows of the blocks its first rectangle touches (:meth:`BlockSource.for_tile`); the rest of
   the index is read from storage if the halo widens.

Values cross every step as float64 unchanged (CSV parsed by pandas correctly rounded, as
:func:`engine.load` parses it), so tiles see the very sites the global surface would.
"""

from __future__ import annotations

import io
import math
import os
import shutil
import weakref
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from engine.io.npy_headers import load_npy
from engine.tiled.plan import Bins, GlobalFacts, Summary, summarize
from engine.tiled.sources import file_stamp, points_in_bins
from engine.tiled.stale import make_directory

#: suffixes read as tables through dask.dataframe (one large file, or a glob of them)
TEXT_SUFFIXES = frozenset({".csv", ".tsv", ".txt", ".xyz"})
PARQUET_SUFFIXES = frozenset({".parquet", ".pq"})
TABLE_SUFFIXES = TEXT_SUFFIXES | PARQUET_SUFFIXES
#: bytes of text per partition (pandas parses ~10⁶ rows of x, y, z in a few seconds)
BLOCKSIZE = 64 * 2**20
#: rows of a Parquet piece (one task of each pass): 2¹⁸ rows are 6 MiB of x, y, z, so a
#: worker's share stays small and even one row group of 10⁶ rows keeps 2 cores busy
PIECE_ROWS = 1 << 18
#: pieces to keep to on large inputs, their rows growing up to MAX_PIECE_ROWS (a pass's task
#: over 10⁶ rows peaked 146 MiB above its start, over 2¹⁸ rows 63: points and temporaries)
PIECES = 1024
MAX_PIECE_ROWS = 1 << 20
#: pieces per block on average above which the second pass shuffles the points into one file
#: per range of blocks: an index of pieces in random order lists every piece for every block
#: (at 10⁹ points 3 800 pieces × 15 300 blocks), and a tile reads a slice of each. Measured at
#: 10⁷ random points (169 blocks, local disk): a tile's first read costs 0.13 ms more per piece
#: in its blocks (8 → 13 ms at 38 pieces a block, 10 → 29 ms at 153); after the shuffle it reads
#: only its rectangle's bins, one file, 3.4–4.9 ms (71 849 points, not the 253 103 of its
#: blocks). The shuffle, sorting each block by bin too, costs ~0.5 CPU s per 10⁶ points (~35 ms
#: a tile's worth; 0.2 by block alone): even at 200–300 pieces a block on local disk, but shared
#: storage pays per slice and per byte, so the shuffle starts earlier
DENSE = 64
#: points per file of the shuffle, one task each (2²¹ points are 48 MiB; the task holds them,
#: one piece's slice and their bins: workers peaked at 331 MiB with it at 10⁷, 161 without)
GROUP_POINTS = 1 << 21
#: points a shuffle task holds at a time (:func:`gather_group` gathers its group in parts of
#: whole blocks): ~110 bytes a point with its bins and sort, so ~28 MiB a task, where the
#: whole group of 2²¹ points took 225 MiB on each of the command's threads
PART_POINTS = 1 << 18


def is_table(paths: Sequence[str]) -> bool:
    """Whether every path is a table this module partitions (CSV-like text, or Parquet)."""
    return bool(paths) and all(Path(p).suffix.lower() in TABLE_SUFFIXES for p in paths)


def read_table(paths: Sequence[str], columns=None, drop_nan: bool = False, blocksize: int | str = BLOCKSIZE):
    """A lazy ``x, y, z`` float64 :class:`dask.dataframe.DataFrame` of the tables ``paths``.

    Columns are chosen as every reader chooses them (``columns="x,y,z"``, header names, or the
    first three; :mod:`engine.io.columns`), from the first file's header or schema. Text
    tables share the layout (delimiter, header) of the first one.

    Raises
    ------
    engine.io.DataFileError
        The first file's columns cannot be resolved, or the files mix text and Parquet.
    """
    import dask.dataframe as dd

    from engine.io import columns as column_choice
    from engine.io.errors import DataFileError

    paths = [str(p) for p in paths]
    kinds = {Path(p).suffix.lower() in PARQUET_SUFFIXES for p in paths}
    if len(kinds) > 1:
        raise DataFileError(paths[0], "mixes Parquet and text tables in one --data; convert them to one kind")
    if kinds == {True}:
        import pyarrow.parquet as pq

        try:
            names = pq.read_schema(paths[0]).names
        except Exception as exc:  # pyarrow's ArrowInvalid and friends: not a Parquet file
            raise DataFileError(paths[0], f"not a readable Parquet file ({_first_line(exc)})") from None
        use = column_choice.resolve(paths[0], columns, names, len(names))
        # row groups gathered into partitions of at most ``blocksize`` (dask's default, 256 MiB,
        # would make one partition of a 10⁷-point file)
        frame = dd.read_parquet(paths, columns=[names[i] for i in use], split_row_groups="adaptive",
                                blocksize=blocksize)
        frame = frame.rename(columns=dict(zip([names[i] for i in use], "xyz")))
        return frame.astype("float64")
    from engine.io.text import sniff

    layout = sniff(Path(paths[0]))
    header_line = layout.first_data_line - 1 if layout.header is not None else layout.first_data_line
    use = column_choice.resolve(paths[0], columns, layout.header, layout.ncols, line=header_line)
    try:
        frame = _read_csv(paths, layout, use, blocksize)
    except ValueError as exc:  # dask parses a sample at once: pandas' errors come from here
        raise (_text_problem(paths, columns, drop_nan)
               or DataFileError(paths[0], f"cannot be read as a table of numbers ({_first_line(exc)})")) from None
    frame = frame[list(use)]
    frame.columns = ["x", "y", "z"]
    if drop_nan:
        frame = frame.dropna()
    return frame


#: text tables up to this size are read again, line by line, to name the line a parse error or a
#: non-finite value is on (pandas' messages name none); a larger one is first checked in ranges of
#: :data:`LOCATE_SPAN` bytes, in parallel, and read line by line from the first range that fails
LOCATE_BYTES = 1 << 30
#: bytes of a range of a large text table checked by one task when locating its first problem
LOCATE_SPAN = 64 * 2**20


def _text_problem(paths: Sequence[str], columns, drop_nan: bool, run=None):
    """The first problem of the text tables ``paths`` with its line numbers
    (:func:`engine.io.text.first_problem`, streaming them in order; a table larger than
    :data:`LOCATE_BYTES` from the first of its ranges that fails, :func:`_large_text_problem`),
    or ``None`` when none is found. ``run`` computes a list of dask objects (default
    ``dask.compute``)."""
    from engine.io.text import first_problem

    for path in paths:
        if os.path.getsize(path) > LOCATE_BYTES:
            found = _large_text_problem(path, columns, drop_nan, run)
        else:
            found = first_problem(path, columns, drop_nan=drop_nan)
        if found is not None:
            return found
    return None


def _large_text_problem(path: str, columns, drop_nan: bool, run=None):
    """:func:`engine.io.text.first_problem` of a large text table without reading all of it line
    by line: its ranges of about :data:`LOCATE_SPAN` bytes, each starting at the start of a line,
    are parsed as the first pass parses them (pandas), one task each, and counted in lines
    (``\n``, ``\r\n``, lone ``\r``: Python's universal newlines); the table is read line by
    line from the first range that fails, knowing its first line's number. UTF-16/32 tables,
    whose line ends are not single bytes, are not located (``None``)."""
    import dask

    from engine.io import columns as column_choice
    from engine.io.text import first_problem, sniff

    layout = sniff(Path(path))
    if layout.encoding not in ("utf-8-sig", "latin-1"):
        return None
    header_line = layout.first_data_line - 1 if layout.header is not None else layout.first_data_line
    use = column_choice.resolve(path, columns, layout.header, layout.ncols, line=header_line)
    spans = _line_spans(path, LOCATE_SPAN)
    run = run or (lambda objs: dask.compute(*objs))
    checked = run([dask.delayed(_check_span)(path, a, b, layout, use, drop_nan) for a, b in spans])
    line = 1
    for (a, _), (lines, bad) in zip(spans, checked):
        if bad:
            return first_problem(path, columns, drop_nan=drop_nan, start=(a, line) if a else None)
        line += lines
    return None


def _line_spans(path: str, span: int) -> list[tuple[int, int]]:
    """Byte ranges ``[a, b)`` covering the file, each of about ``span`` bytes and starting at the
    start of a line (after a ``\n``; a file of lone ``\r`` line ends is one range)."""
    size = os.path.getsize(path)
    starts = [0]
    with open(path, "rb") as handle:
        while starts[-1] + span < size:
            handle.seek(starts[-1] + span)
            at = handle.tell()
            while True:  # the next line end past the cut
                piece = handle.read(1 << 16)
                if not piece:
                    break
                found = piece.find(b"\n")
                if found >= 0:
                    at += found + 1
                    break
                at += len(piece)
            if at >= size:
                break
            starts.append(at)
    return list(zip(starts, [*starts[1:], size]))


def _check_span(path: str, a: int, b: int, layout, use, drop_nan: bool) -> tuple[int, bool]:
    """``(lines, bad)`` of the bytes ``[a, b)`` of a text table: how many lines they hold, and
    whether pandas fails on them as the first pass parses them (or finds a non-finite value,
    unless ``drop_nan``). The first range holds the header (skipped as the first pass skips it)."""
    import pandas as pd

    with open(path, "rb") as handle:
        handle.seek(a)
        data = handle.read(b - a)
    lines = data.count(b"\n") + data.count(b"\r") - data.count(b"\r\n")
    if data and not data.endswith((b"\n", b"\r")):
        lines += 1  # a last line without its line end
    try:
        frame = pd.read_csv(io.BytesIO(data), **_csv_options(layout, use, skip=a == 0))
        values = frame[list(use)].to_numpy(dtype=float)
    except (ValueError, IndexError, KeyError):
        return lines, True
    return lines, (not drop_nan) and not bool(np.isfinite(values).all())


def _csv_options(layout, use, skip: bool = True) -> dict:
    """pandas' ``read_csv`` options for a text table of this layout (the first pass's, and the
    check of a range of a large table's); ``skip`` the lines up to the header's end."""
    from engine.io.text import MISSING

    return dict(
        sep=layout.delimiter if layout.delimiter is not None else r"\s+", header=None,
        skiprows=layout.first_data_line - 1 if skip else 0, names=list(range(layout.ncols)), usecols=list(use),
        dtype="float64", na_values=sorted(MISSING), keep_default_na=True, skip_blank_lines=True,
        comment="#",  # as engine.io.text reads them: a '#' starts a comment, a line of one is blank
        engine="c" if layout.delimiter is not None else "python",
        encoding=layout.encoding.replace("utf-8-sig", "utf-8"), **_exact_floats(),
    )


def _read_csv(paths, layout, use, blocksize):
    import dask.dataframe as dd

    return dd.read_csv(paths, blocksize=blocksize, **_csv_options(layout, use),
                       sample=min(256_000, int(blocksize)) if isinstance(blocksize, int) else 256_000)


def _exact_floats() -> dict:
    """pandas' option for correctly rounded parsing, so a tiled raster reads each number as
    ``engine.load`` does: pandas 3.1's default parser is correctly rounded (it deprecates
    ``float_precision``; measured equal to Python's ``float`` on 6·10⁵ values of 10 and 17
    digits); before it only ``round_trip`` is (pandas 3.0.6's default read 40 % of 2·10⁵
    17-digit values one unit in the last place off)."""
    import pandas as pd

    major, minor = (int(part) for part in pd.__version__.split(".")[:2])
    return {} if (major, minor) >= (3, 1) else {"float_precision": "round_trip"}


def _first_line(exc: BaseException) -> str:
    """The message's first line (dask's wrapper: the original message's)."""
    text = str(exc).strip()
    if "Original Message:" in text:
        text = text.split("Original Message:", 1)[1].strip()
    return text.splitlines()[0] if text else type(exc).__name__


#: what :func:`_finite`'s refusal says (a pass's task sees one piece: the run then says it whole)
NONFINITE = "row(s) hold missing or non-finite values"


def _finite(x: np.ndarray, y: np.ndarray, z: np.ndarray, where: str, drop_nan: bool):
    """``x, y, z`` with non-finite rows refused naming the file (or left out with ``drop_nan``)."""
    good = np.isfinite(x) & np.isfinite(y) & np.isfinite(z)
    if not good.all():
        if not drop_nan:
            raise ValueError(f"{where}: {int((~good).sum())} {NONFINITE}; leave them out with --drop-nan")
        x, y, z = x[good], y[good], z[good]
    return x, y, z


def _points_of(frame, where: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``x, y, z`` of one text partition (a pandas frame), refusing non-finite values."""
    return _finite(*(frame[c].to_numpy(dtype=float) for c in "xyz"), where, False)


@dataclass(frozen=True)
class ParquetPiece:
    """Rows ``[start, stop)`` of one row group of a Parquet file: a task's share of the input.

    Read with pyarrow alone (no pandas in the workers): a row group's columns are decoded
    (a few ms for 10⁶ rows) and sliced, so a large row group feeds several tasks.
    """

    path: str
    columns: tuple[str, str, str]
    row_group: int
    start: int
    stop: int

    def read(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        import pyarrow as pa
        import pyarrow.parquet as pq

        try:
            # streamed in batches through a 1 MiB buffer, the rows before ``start`` decoded and
            # dropped: a piece holds its own rows, not its row group's (measured: pyarrow's pool
            # peaked at 20-26 MiB for a 2¹⁸-row piece of a 10⁶-row group, 59 read whole); one
            # thread, since the pieces are dask's tasks, one per core already
            reader = pq.ParquetFile(self.path, buffer_size=1 << 20, pre_buffer=False)
            parts, at = [], 0
            for batch in reader.iter_batches(batch_size=1 << 16, row_groups=[self.row_group], columns=list(self.columns),
                                             use_threads=False):
                if at + batch.num_rows > self.start:
                    parts.append(batch.slice(max(self.start - at, 0), self.stop - max(at, self.start)))
                at += batch.num_rows
                if at >= self.stop:
                    break
            table = pa.Table.from_batches(parts) if parts else None
        except Exception as exc:  # pyarrow's errors: a plain ValueError crosses back from a worker intact
            raise ValueError(f"{self.path}: not a readable Parquet file ({_first_line(exc)})") from None
        if table is None:
            return np.zeros(0), np.zeros(0), np.zeros(0)
        return tuple(_float_column(table.column(c)) for c in self.columns)  # type: ignore[return-value]


def _float_column(column) -> np.ndarray:
    """A pyarrow column as float64 (nulls NaN), read from its buffer: ``to_numpy`` imports
    pandas (0.23 s and ~40 MiB in each worker that reads a piece) for what is a copy at most."""
    import pyarrow as pa
    import pyarrow.compute as pc

    array = pc.cast(column, pa.float64()).combine_chunks()
    if array.null_count:
        array = pc.fill_null(array, float("nan"))
    return np.frombuffer(array.buffers()[1], dtype=np.float64, count=len(array), offset=array.offset * 8)


@dataclass(frozen=True)
class RawPiece:
    """A text partition as parsed by the first pass: ``(3, m)`` float64 in a scratch ``.npy``
    (text is parsed once; the second pass reads the floats back)."""

    path: str

    def read(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        data = load_npy(self.path)
        return data[0], data[1], data[2]


def parquet_pieces(paths: Sequence[str], columns=None, piece_rows: int | None = None) -> list[ParquetPiece]:
    """The pieces of Parquet files: each row group cut into slices of at most ``piece_rows``.

    Columns are chosen as every reader chooses them (``columns="x,y,z"``, names, or the first
    three; :mod:`engine.io.columns`) from the first file's schema; every file must have them.

    Raises
    ------
    engine.io.DataFileError
        A file that is not Parquet, or lacks the columns.
    """
    import pyarrow.parquet as pq

    from engine.io import columns as column_choice
    from engine.io.errors import DataFileError

    metas, chosen = [], None
    for path in paths:
        try:
            meta = pq.ParquetFile(path).metadata
        except Exception as exc:  # pyarrow's ArrowInvalid and friends: not a Parquet file
            raise DataFileError(path, f"not a readable Parquet file ({_first_line(exc)})") from None
        names = meta.schema.names
        if chosen is None:
            chosen = tuple(names[i] for i in column_choice.resolve(path, columns, names, len(names)))
        elif not set(chosen) <= set(names):
            raise DataFileError(path, f"has no column(s) {', '.join(c for c in chosen if c not in names)} "
                                f"(the first file's {', '.join(chosen)})")
        metas.append((path, meta))
    piece_rows = piece_rows or rows_a_piece(sum(meta.num_rows for _, meta in metas))
    pieces = []
    for path, meta in metas:
        for group in range(meta.num_row_groups):
            rows = meta.row_group(group).num_rows
            for start in range(0, rows, piece_rows):
                pieces.append(ParquetPiece(str(path), chosen, group, start, min(start + piece_rows, rows)))
    return pieces


def rows_a_piece(total: int) -> int:
    """Rows of a Parquet piece for ``total`` rows: :data:`PIECE_ROWS`, or a larger power of two
    (up to :data:`MAX_PIECE_ROWS`) to keep to about :data:`PIECES` pieces: a shuffle reads a
    slice of every piece per range of blocks, so at 10⁹ points pieces of 2¹⁸ rows (3 815 of
    them) would make slices of ~550 points; of 2²⁰ rows (one per row group of 10⁶, 1 000)
    slices of ~2 100."""
    wanted = 1 << max(0, int(-(-total // PIECES) - 1).bit_length())  # the power of two at or above
    return int(min(MAX_PIECE_ROWS, max(PIECE_ROWS, wanted)))


def blocks_of(ux: np.ndarray, uy: np.ndarray, bins: Bins, block: int) -> np.ndarray:
    """Block id of unit points: blocks are ``block × block`` bins, numbered row-major."""
    bx, by = bins.index(ux, uy)
    return (by // block) * block_columns(bins, block) + bx // block


def block_columns(bins: Bins, block: int) -> int:
    return math.ceil(bins.shape[1] / block)


def first_pass(piece, where: str, drop_nan: bool) -> Summary:
    """The summary of one piece (a task of the first pass)."""
    return summarize(*_finite(*piece.read(), where, drop_nan)[:2])


def first_pass_kept(piece, raw: str, where: str, drop_nan: bool) -> Summary:
    """The summary of one piece read by its own reader (a range of a LAS/LAZ file), its floats
    kept in ``raw`` for the second pass, as text's are: a LAZ range is decompressed once."""
    x, y, z = _finite(*piece.read(), where, drop_nan)
    np.save(raw, np.stack([x, y, z]))
    return summarize(x, y)


def first_pass_text(frame, raw: str, where: str) -> Summary:
    """The summary of one text partition, its floats kept in ``raw`` for the second pass."""
    x, y, z = _points_of(frame, where)
    np.save(raw, np.stack([x, y, z]))
    return summarize(x, y)


def second_pass(piece, out: str, norm, bins: Bins, block: int, where: str, drop_nan: bool, dense: bool = False):
    """Write one piece sorted by block to ``out`` (``(3, m)`` float64 ``.npy``).

    Returns, for an index of pieces (``dense`` false), the blocks present and where each starts
    in ``out`` (``keys`` (b,), ``starts`` (b + 1,)); for a shuffle (``dense``), the number of
    points in every block ((B,) int64), the start of every block kept beside ``out``
    (``.starts.npy``, for :func:`gather_group`). Either way, which bins hold a point, as the
    rectangle of bins the piece spans and its bit-packed occupancy
    (:func:`occupancy_of`): the shuffle by tile and the occupancy count in one read.
    """
    x, y, z = _finite(*piece.read(), where, drop_nan)
    bx, by = bins.index(*norm.to_unit(x, y))
    key = (by // block) * block_columns(bins, block) + bx // block
    if dense:  # by bin inside each block (row-major): the shuffle then merges sorted runs
        order = np.argsort(key * (block * block) + (by % block) * block + bx % block, kind="stable")
    else:
        order = np.argsort(key, kind="stable")
    key = key[order]
    data = np.empty((3, len(x)))  # filled in place: no stack of sorted copies (the pass runs beside others)
    for row, values in enumerate((x, y, z)):
        np.take(values, order, out=data[row])
    del x, y, z, order
    np.save(out, data)
    del data
    occupied = occupancy_of(bx, by)
    if isinstance(piece, RawPiece):
        os.unlink(piece.path)  # the parsed text has been written out by block
    if dense:
        total = block_count(bins, block)
        np.save(_starts_path(out), np.searchsorted(key, np.arange(total + 1)))
        return np.bincount(key, minlength=total), occupied
    keys, starts = np.unique(key, return_index=True)
    return keys, np.append(starts, len(key)), occupied


def occupancy_of(bx: np.ndarray, by: np.ndarray):
    """Which bins hold a point: ``(by0, bx0, shape, bits)``, the rectangle of bins the points
    span and its bit-packed occupancy (a piece of ordered input spans a few blocks: its share
    of the occupancy stays small, not the whole grid's 2²⁰ bits)."""
    if len(bx) == 0:
        return 0, 0, (0, 0), np.zeros(0, np.uint8)
    by0, bx0 = int(by.min()), int(bx.min())
    shape = (int(by.max()) - by0 + 1, int(bx.max()) - bx0 + 1)
    occupied = np.zeros(shape, dtype=bool)
    occupied[by - by0, bx - bx0] = True
    return by0, bx0, shape, np.packbits(occupied)


def add_occupancy(grid: np.ndarray, part) -> np.ndarray:
    """``grid`` (nby, nbx) booleans with the bins of an :func:`occupancy_of` part set."""
    by0, bx0, shape, bits = part
    if shape[0] and shape[1]:
        rect = np.unpackbits(bits, count=shape[0] * shape[1]).astype(bool).reshape(shape)
        grid[by0 : by0 + shape[0], bx0 : bx0 + shape[1]] |= rect
    return grid


def block_count(bins: Bins, block: int) -> int:
    return block_columns(bins, block) * math.ceil(bins.shape[0] / block)


def _starts_path(piece_path: str) -> str:
    return piece_path[: -len(".npy")] + ".starts.npy"


def merge_counts(parts, shape: tuple[int, int]):
    """Sum the per-block counts and join the occupancy of several second-pass results (one
    node of the tree :func:`tree_reduce` builds, so no process receives every piece's)."""
    counts, occupied = None, np.zeros(shape, dtype=bool)
    for part in parts:
        if isinstance(part[1], np.ndarray) and part[1].shape == shape:  # an inner node's result
            part_counts, grid = part
            occupied |= grid
        else:
            part_counts, occupancy = part
            add_occupancy(occupied, occupancy)
        counts = part_counts.copy() if counts is None else counts + part_counts
    return counts, occupied


def merge_occupancy(parts, shape: tuple[int, int]) -> np.ndarray:
    """The (nby, nbx) booleans of the bins that hold a point, from :func:`occupancy_of` parts
    or grids of inner nodes (one node of a :func:`tree_reduce` tree)."""
    occupied = np.zeros(shape, dtype=bool)
    for part in parts:
        if isinstance(part, np.ndarray):
            occupied |= part
        else:
            add_occupancy(occupied, part)
    return occupied


def tree_reduce(tasks: list, combine, fanin: int = 16, **kwargs):
    """A dask tree of ``combine(parts, **kwargs)`` over ``tasks``, ``fanin`` at a node."""
    import dask

    while True:  # at least one level, so that even one task's result is combined
        tasks = [dask.delayed(combine)(tasks[k : k + fanin], **kwargs) for k in range(0, max(len(tasks), 1), fanin)]
        if len(tasks) == 1:
            return tasks[0]


def group_ranges(counts: np.ndarray, target: int) -> list[tuple[int, int]]:
    """Consecutive ranges of block keys holding about ``target`` points each (a block holding
    more is a range of its own), leaving out ranges with no point: what one task of the
    shuffle gathers into one file (as dask's ``set_index`` cuts divisions from quantiles)."""
    ranges, first, held = [], 0, 0
    for key, count in enumerate(counts.tolist()):
        if count and held and held + count > target:  # empty blocks join the range before them
            ranges.append((first, key))
            first, held = key, 0
        held += count
    ranges.append((first, len(counts)))
    return [(a, b) for a, b in ranges if counts[a:b].sum()]


def gather_group(first: int, stop: int, directory: str, pieces: int, out: str, norm=None, bins: Bins | None = None,
                 block: int = 0, part_points: int | None = None):
    """One task of the shuffle: the points of blocks ``[first, stop)`` from every piece file
    ``piece-{k}.npy`` (``k < pieces``; each holds them as one contiguous slice, found in its
    ``.starts.npy``: it is sorted by block), sorted by block into ``out`` (within a block, in
    the order of the pieces, as a stable sort of their concatenation); returns where each
    block starts there ((stop - first + 1,)).

    The group is gathered in *parts*, consecutive runs of whole blocks holding at most
    ``part_points`` points (:data:`PART_POINTS`; a larger block is a part of its own), each
    written into its place in ``out`` before the next is read: the task holds one part, not
    the group (the group of 2²¹ points held ~110 bytes a point, 225 MiB, on each of the
    command's threads). In a part, a counting sort: each piece's slice is copied straight to
    its place (the block's start, plus the points the earlier pieces put in the block).

    With the bins (``norm``, ``bins``, ``block``), each block is then sorted by bin, row by row
    (stable), and the task returns ``(block starts, offsets)``: ``offsets[j, m]`` is where local
    bin ``m`` (row-major in the block, ``block²`` of them) of block ``first + j`` starts, from
    the block's start (int32, ``block² + 1`` a block), so a tile reads only its bins' rows.
    The file is the same, byte for byte, whatever the parts.
    """
    paths, starts = [], []
    for k in range(pieces):
        path = os.path.join(directory, f"piece-{k}.npy")
        where = np.array(load_npy(_starts_path(path), "r")[first : stop + 1], dtype=np.int64)
        if where[-1] > where[0]:
            paths.append(path)
            starts.append(where)
    counts = np.diff(np.array(starts), axis=1) if starts else np.zeros((0, stop - first), np.int64)
    sizes = counts.sum(axis=0)
    block_start = np.concatenate([[0], np.cumsum(sizes)])
    total = int(block_start[-1])
    offsets = np.zeros((stop - first, block * block + 1), np.int32) if norm is not None else None
    with open(out, "wb") as handle:  # the .npy header numpy.save writes for a (3, total) float64 array
        np.lib.format.write_array_header_1_0(handle, {"descr": "<f8", "fortran_order": False, "shape": (3, total)})
        header = handle.tell()
        handle.truncate(header + 3 * 8 * total)
    fd = os.open(out, os.O_WRONLY)
    try:
        for a, b in group_ranges(sizes, part_points or PART_POINTS):
            data = _gathered_part(paths, starts, counts[:, a:b], a, b, block_start[a : b + 1] - block_start[a])
            if norm is not None:
                data, offsets[a:b] = _sorted_by_bin(data, first + a, first + b, block_start[a : b + 1] - block_start[a],
                                                    norm, bins, block)
            for row in range(3):  # rows of the (3, total) array: x, then y, then z
                _write_all(fd, data[row], header + 8 * (row * total + int(block_start[a])))
            del data
    finally:
        os.close(fd)
    if norm is None:
        return block_start
    return block_start, offsets


def _gathered_part(paths, starts, counts, a: int, b: int, part_start):
    """Blocks ``a:b`` (of the group) from every piece, by block, in the pieces' order."""
    earlier = np.cumsum(counts, axis=0) - counts  # points of block j in the pieces before piece p
    data = np.empty((3, int(part_start[-1])))
    for p, (path, where) in enumerate(zip(paths, starts)):
        s0, s1 = int(where[a]), int(where[b])
        if s1 == s0:
            continue
        shift = part_start[:-1] + earlier[p] - (where[a:b] - s0)
        data[:, np.arange(s1 - s0) + np.repeat(shift, counts[p])] = load_npy(path, "r")[:, s0:s1]
    return data


def _sorted_by_bin(data, first: int, stop: int, block_start, norm, bins: Bins, block: int):
    """Blocks ``[first, stop)`` (their points in ``data``, by block) sorted by bin, row-major, in
    each block (stable), and where each block's bins start from the block's start."""
    keys = np.repeat(np.arange(first, stop), np.diff(block_start))
    bx, by = bins.index(*norm.to_unit(data[0], data[1]))
    columns = block_columns(bins, block)
    key = (keys - first) * (block * block) + (by - (keys // columns) * block) * block + (bx - (keys % columns) * block)
    del bx, by, keys
    order = np.argsort(key, kind="stable")
    key = key[order]
    data = data[:, order]
    del order
    grid = np.arange(stop - first)[:, None] * (block * block) + np.arange(block * block + 1)[None, :]
    return data, (np.searchsorted(key, grid) - block_start[:-1, None]).astype(np.int32)


def _write_all(fd: int, values: np.ndarray, at: int) -> None:
    data = memoryview(np.ascontiguousarray(values)).cast("B")
    while len(data):  # pwrite may write less than asked
        done = os.pwrite(fd, data, at)
        data, at = data[done:], at + done


def _grid_only(bins: Bins) -> Bins:
    """The bins' layout without their (not yet known, and large) occupancy tables: what the
    passes need to number the bins, shipped to every piece's task."""
    empty = np.zeros((0, 0), bool)
    return Bins(bins.origin, bins.width, bins.shape, empty, np.zeros((0, 0), np.int64))


@dataclass
class TableSource:
    """Tables (or LAS/LAZ and ``.npy`` files too large to read whole, :mod:`engine.tiled.ranges`) not yet
    partitioned: :func:`engine.tiled.prepare` reads their summaries (the first pass), then calls
    :meth:`partition` to shuffle them into a :class:`BlockSource`.

    ``shuffle`` chooses how the second pass stores the points (default ``None``: by the
    pieces' extents, :meth:`dense`): ``False`` keeps each piece sorted by block in its own
    file (the index lists each block's slice in every piece that holds points of it), ``True``
    gathers every range of blocks from all pieces into one file of about ``group_points``
    points (a shuffle by block; each block is then one slice of one file).
    """

    paths: list[str]
    columns: object = None
    drop_nan: bool = False
    blocksize: int | str = BLOCKSIZE
    scratch: str | None = None  # where the blocks go (shared storage on a cluster)
    crs: str | None = None
    piece_rows: int | None = None  # rows of a Parquet piece, points of a LAS one [rows_a_piece(all rows)]
    shuffle: bool | None = None  # gather blocks into group files [by the pieces' extents]
    group_points: int | None = None  # points of a group file of the shuffle [GROUP_POINTS]
    part_points: int | None = None  # points a shuffle task holds at a time [PART_POINTS]
    frame: object = field(default=None, repr=False)
    _pieces: list | None = field(default=None, repr=False)
    _summaries: list | None = field(default=None, repr=False)
    _directory: str | None = field(default=None, repr=False)
    _removal: object = field(default=None, repr=False)
    _stamps: dict | None = field(default=None, repr=False)  # each path's file_stamp when its pieces were cut

    def parquet(self) -> bool:
        return Path(self.paths[0]).suffix.lower() in PARQUET_SUFFIXES

    def in_ranges(self) -> bool:
        """LAS/LAZ, ``.npy`` or ``.npz`` files too large to read whole, in ranges of rows (:mod:`engine.tiled.ranges`)."""
        from engine.tiled.ranges import in_ranges

        return in_ranges(self.paths)

    def _read_again(self) -> bool:
        """Whether the second pass reads some of the input again (Parquet row groups, ranges of a
        memory map) rather than the floats the first pass kept (parsed text, decoded LAS: the
        pieces :meth:`summaries` left are then :class:`RawPiece`)."""
        return self.parquet() or not all(isinstance(piece, RawPiece) for piece in self.pieces())

    def dataframe(self):
        """The text tables as a lazy :class:`dask.dataframe.DataFrame` of ``x, y, z``."""
        if self.frame is None:
            self.frame = read_table(self.paths, self.columns, self.drop_nan, self.blocksize)
        return self.frame

    def pieces(self) -> list:
        """What the first pass reads, one task each: Parquet slices, or text partitions."""
        if self._pieces is None:
            self._stamps = {path: file_stamp(path) for path in self.paths}
            kinds = {Path(p).suffix.lower() in PARQUET_SUFFIXES for p in self.paths}
            if len(kinds) > 1:
                from engine.io.errors import DataFileError

                raise DataFileError(self.paths[0], "mixes Parquet and text tables in one --data; convert them to one kind")
            if self.parquet():
                self._pieces = parquet_pieces(self.paths, self.columns, self.piece_rows)
            elif self.in_ranges():
                from engine.tiled.ranges import file_ranges

                self._pieces = file_ranges(self.paths, self.columns, self.piece_rows)
                self._warn_if_empty()
            else:
                self._pieces = list(self.dataframe().to_delayed())
        return self._pieces

    def _where(self) -> str:
        return self.paths[0] if len(self.paths) == 1 else f"{self.paths[0]} (or another of {len(self.paths)} files)"

    def _warn_if_empty(self) -> None:
        """Say which LAS/LAZ, ``.npy`` or ``.npz`` files hold no points (they give no piece), as a set of files read
        whole says it (:class:`engine.tiled.EmptyFilesWarning`)."""
        import warnings

        from engine.tiled import EmptyFilesWarning

        held = {piece.path for piece in self._pieces}
        empty = [p for p in self.paths if str(p) not in held]
        if empty:
            shown = ", ".join(empty[:3]) + (f" and {len(empty) - 3} more" if len(empty) > 3 else "")
            warnings.warn(f"left out {len(empty)} of the {len(self.paths)} files, which hold no points: {shown}",
                          EmptyFilesWarning, stacklevel=4)

    def _scratch(self) -> str:
        if self._directory is None:
            # named after this process: a later run removes what a killed one left (engine.tiled.stale)
            self._directory = make_directory(self.scratch, "bezsurf-blocks-")
            self._removal = weakref.finalize(self, shutil.rmtree, self._directory, True)  # until a BlockSource owns it
        return self._directory

    def summaries(self, run) -> list[Summary]:
        """The first pass: one task per piece (count, extremes, hull vertices)."""
        import dask

        pieces = self.pieces()
        directory = None if self.parquet() else self._scratch()
        raws = [None if directory is None else os.path.join(directory, f"raw-{k}.npy") for k in range(len(pieces))]
        if self.parquet():
            tasks = [dask.delayed(first_pass)(piece, self._where(), self.drop_nan) for piece in pieces]
        elif self.in_ranges():  # a decoded LAS range is kept for the second pass, a memory map read again
            tasks = [dask.delayed(first_pass_kept)(piece, raw, piece.path, self.drop_nan) if piece.kept
                     else dask.delayed(first_pass)(piece, piece.path, self.drop_nan) for piece, raw in zip(pieces, raws)]
        else:  # read once: the floats are kept for the second pass
            tasks = [dask.delayed(first_pass_text)(part, raw, self._where()) for part, raw in zip(pieces, raws)]
        try:
            summaries = list(run(tasks))
        except ValueError as exc:  # pandas' parse errors (ParserError is a ValueError), non-finite rows
            located = self._problem(run, exc)
            if located is not None:  # the same words and line (row) numbers as engine.load's
                raise located from None
            text = _first_line(exc)
            if any(str(p) in text for p in self.paths):
                raise
            raise ValueError(f"{self._where()}: cannot be read as a table of numbers ({text})") from None
        self._check_unchanged()
        if not self.parquet():
            self._pieces = [RawPiece(raw) if not self.in_ranges() or piece.kept else piece
                            for piece, raw in zip(pieces, raws)]
        self._summaries = summaries
        return summaries

    def _problem(self, run, exc: ValueError):
        """What :func:`engine.load` would say of the input whose first pass failed with ``exc``
        (text: the line of a parse error or of a non-finite value; ranges of files, when ``exc``
        is :func:`_finite`'s: how many rows hold a non-finite value, the first five), or ``None``."""
        if self.parquet():
            return None
        if self.in_ranges():  # a damaged range says what is wrong itself: the file is not read again
            from engine.tiled.ranges import nonfinite_problem

            return nonfinite_problem(self.pieces(), run) if NONFINITE in str(exc) else None
        return _text_problem(self.paths, self.columns, self.drop_nan, run)

    def _check_unchanged(self) -> None:
        """Refuse tables that changed since their pieces were cut: the pieces are byte ranges or row
        groups of what the files were then, and the global facts hold only for the points the
        first pass read (Parquet is read again by the second)."""
        for path, stamp in (self._stamps or {}).items():
            if file_stamp(path) != stamp:
                raise ValueError(f"{path}: changed since this run first read it (its size, modification time or "
                                 "inode differ); run again once the files are complete")

    def index_entries(self, norm, bins: Bins, block: int) -> int:
        """An upper bound on the entries of an index of pieces: for each piece, the blocks its
        extremes span (from the first pass). Pieces of ordered input (LiDAR strips, a sorted
        table) span a few blocks each; pieces in random order span them all."""
        total = 0
        for s in self._summaries or ():
            if s.count == 0:
                continue
            ux0, uy0 = norm.to_unit(s.xmin, s.ymin)
            ux1, uy1 = norm.to_unit(s.xmax, s.ymax)
            bx0, bx1 = bins.bin_range(float(min(ux0, ux1)), float(max(ux0, ux1)), 0)
            by0, by1 = bins.bin_range(float(min(uy0, uy1)), float(max(uy0, uy1)), 1)
            total += ((max(bx1, bx0 + 1) - 1) // block - bx0 // block + 1) * ((max(by1, by0 + 1) - 1) // block - by0 // block + 1)
        return total

    def dense(self, norm, bins: Bins, block: int) -> bool:
        """Whether an index of pieces would list more than :data:`DENSE` pieces per block on
        average (then the points are shuffled into one file per range of blocks)."""
        return self.index_entries(norm, bins, block) > DENSE * block_count(bins, block)

    def partition(self, norm, bins: Bins, block: int, run) -> "BlockSource":
        """The second pass: each piece sorted by block into one ``.npy`` under the scratch
        directory, with the index of its blocks, and (when the index would be dense, or
        ``shuffle``) the shuffle gathering each range of blocks into one file; ``run``
        computes a list of dask objects."""
        import dask

        directory = self._scratch()
        keep = BlockSource(directory, block, "piece", np.zeros(1, np.int64), np.zeros((0, 3), np.int64))
        self._removal.detach()  # the BlockSource owns (removes) the directory from now on
        grid, where = _grid_only(bins), self._where()
        dense = self.shuffle if self.shuffle is not None else self.dense(norm, grid, block)
        outs = [os.path.join(directory, f"piece-{k}.npy") for k in range(len(self.pieces()))]
        tasks = [dask.delayed(second_pass)(piece, out, norm, grid, block, where, self.drop_nan, dense)
                 for piece, out in zip(self.pieces(), outs)]
        total = block_count(bins, block)
        if not dense:
            occupied = np.zeros(bins.shape, dtype=bool)
            found = []
            for k, (keys, starts, part) in enumerate(run(tasks)):
                found.append(np.column_stack([keys, np.full(len(keys), k), starts[:-1], starts[1:]]))
                add_occupancy(occupied, part)
            entries = np.concatenate(found) if found else np.zeros((0, 4), np.int64)
            entries = entries[np.argsort(entries[:, 0], kind="stable")]
            keep.set_index("piece", np.searchsorted(entries[:, 0], np.arange(total + 1)), entries[:, 1:])
        else:
            (counts, occupied), = run([tree_reduce(tasks, merge_counts, shape=bins.shape)])
            ranges = group_ranges(counts, self.group_points or GROUP_POINTS)
            groups = [dask.delayed(gather_group)(a, b, directory, len(outs), os.path.join(directory, f"group-{g}.npy"),
                                                 norm, grid, block, self.part_points)
                      for g, (a, b) in enumerate(ranges)]
            spans = np.zeros((total, 3), np.int64)
            offsets = np.zeros((total, block * block + 1), np.int32)
            for g, ((a, b), (starts, within)) in enumerate(zip(ranges, run(groups))):
                spans[a:b] = np.column_stack([np.full(b - a, g), starts[:-1], starts[1:]])
                offsets[a:b] = within
            for out in outs:  # every block is in its group's file now
                for path in (out, _starts_path(out)):
                    if os.path.exists(path):
                        os.unlink(path)
            full = spans[:, 2] > spans[:, 1]
            keep.set_index("group", np.concatenate([[0], np.cumsum(full)]), spans[full], offsets)
        if self._read_again():  # read again by this pass
            self._check_unchanged()
        keep.counts, keep.crs = occupied, self.crs
        return keep


class BlockSource:
    """Sites shuffled into blocks of ``block × block`` bins, stored as ``.npy`` files
    ``{prefix}-{k}.npy`` (``(3, m)`` float64, sorted by block) under ``directory``: either
    the pieces of the input (a block in several), or after a shuffle one file per range of
    blocks (a block in one). The index is a compressed table: block ``key``'s slices are the
    rows ``spans[ptr[key]:ptr[key + 1]]``, each ``(file k, start, stop)``; it is also stored in
    the directory (``index-ptr.npy``, ``index-spans.npy``). After a shuffle (``by_bin``) each
    block is also sorted by bin, row-major, and ``offsets[key]`` (``index-bins.npy``) says
    where each of its ``block²`` bins starts, so a read takes only the rectangle's bins.

    A tile reads the blocks its rectangle of bins touches (memory-mapped slices: only those
    points are read). Tile tasks get a *view* (:meth:`for_tile`) holding only the index rows of
    the blocks their first rectangle touches; a halo that widens past them reads the other
    blocks' rows from the stored index, memory-mapped.

    The scratch directory is removed when this object (the one in the client process) is
    garbage-collected, or by :meth:`cleanup`. ``counts`` (client side only) says which bins
    hold a point.
    """

    def __init__(self, directory: str, block: int, prefix: str, ptr: np.ndarray, spans: np.ndarray, counts=None):
        self.directory, self.block, self.prefix, self.counts = directory, block, prefix, counts
        self.ptr, self.spans = ptr, spans
        self.offsets: np.ndarray | None = None  # (B, block² + 1) where each bin starts in its block, if sorted by bin
        self.by_bin = False
        self.part: dict[int, np.ndarray] | None = None  # a view's own rows (else ptr/spans)
        self.part_offsets: dict[int, np.ndarray] | None = None
        self.crs, self._owner = None, None
        self._finalizer = weakref.finalize(self, shutil.rmtree, directory, True)

    def set_index(self, prefix: str, ptr: np.ndarray, spans: np.ndarray, offsets: np.ndarray | None = None) -> None:
        self.prefix, self.ptr, self.spans = prefix, np.asarray(ptr, np.int64), np.asarray(spans, np.int64)
        np.save(os.path.join(self.directory, "index-ptr.npy"), self.ptr)
        np.save(os.path.join(self.directory, "index-spans.npy"), self.spans)
        self.offsets, self.by_bin = offsets, offsets is not None
        if offsets is not None:  # each block one slice, sorted by bin: the bins' starts in it
            np.save(os.path.join(self.directory, "index-bins.npy"), offsets)

    @property
    def keys(self) -> frozenset:
        """The blocks that hold points."""
        ptr, _ = self._table()
        return frozenset(np.flatnonzero(np.diff(ptr)).tolist())

    @property
    def entries(self) -> int:
        """Rows of the index this object holds (a view: only its blocks')."""
        if self.part is not None:
            return sum(len(rows) for rows in self.part.values())
        return len(self.spans)

    def for_tile(self, keys) -> "BlockSource":
        """A view for one tile task: the index rows of blocks ``keys`` only."""
        ptr, spans = self._table()
        view = BlockSource.__new__(BlockSource)
        keys = [k for k in keys if k < len(ptr) - 1]
        view.__setstate__({"directory": self.directory, "block": self.block, "prefix": self.prefix, "ptr": None,
                           "spans": None, "part": {k: np.array(spans[ptr[k] : ptr[k + 1]]) for k in keys},
                           "by_bin": self.by_bin, "offsets": None,
                           "part_offsets": {k: np.array(self.offsets[k]) for k in keys} if self.by_bin else None})
        view._owner = self  # keeps the directory while the graph holds the view (never pickled)
        return view

    def __getstate__(self):  # what workers get: the directory and index, never the finalizer
        return {"directory": self.directory, "block": self.block, "prefix": self.prefix, "ptr": self.ptr,
                "spans": self.spans, "part": self.part, "by_bin": self.by_bin, "offsets": self.offsets,
                "part_offsets": self.part_offsets}

    def __setstate__(self, state):
        self.__dict__.update(state, counts=None, crs=None, _finalizer=None, _owner=None)

    def __dask_tokenize__(self):
        return ("BlockSource", self.directory, self.prefix, None if self.part is None else tuple(sorted(self.part)))

    def cleanup(self) -> None:
        if self._finalizer is not None:
            self._finalizer()

    def _table(self) -> tuple[np.ndarray, np.ndarray]:
        """The whole index: held (the client's), or the stored one, memory-mapped (a view's)."""
        if self.ptr is None:
            self.ptr = load_npy(os.path.join(self.directory, "index-ptr.npy"), "r")
            self.spans = load_npy(os.path.join(self.directory, "index-spans.npy"), "r")
        return self.ptr, self.spans

    def rows(self, key: int) -> np.ndarray:
        """The index rows ``(file, start, stop)`` of block ``key``."""
        if self.part is not None and key in self.part:
            return self.part[key]
        ptr, spans = self._table()
        return spans[ptr[key] : ptr[key + 1]] if key < len(ptr) - 1 else np.zeros((0, 3), np.int64)

    def read(self, facts: GlobalFacts, covered):
        return points_in_bins(self._blocks(facts, covered), facts, covered)

    def bin_offsets(self, key: int) -> np.ndarray:
        """Where each bin of block ``key`` starts in its slice (for blocks sorted by bin)."""
        if self.part_offsets is not None and key in self.part_offsets:
            return self.part_offsets[key]
        if self.offsets is None:
            self.offsets = load_npy(os.path.join(self.directory, "index-bins.npy"), "r")
        return self.offsets[key]

    def _blocks(self, facts: GlobalFacts, covered):
        """The points of each stored block under the rectangle, one file at a time: whole blocks,
        or (blocks sorted by bin) the runs of the rectangle's bins in each of the block's rows."""
        ranges: dict[int, list[tuple[int, int]]] = {}
        bx0, bx1, by0, by1 = covered
        columns, size = block_columns(facts.bins, self.block), self.block
        for key in self.blocks_under(facts, covered):
            rows = self.rows(key).tolist()
            if not (self.by_bin and len(rows) == 1):
                for k, a, b in rows:
                    ranges.setdefault(k, []).append((a, b))
                continue
            (k, a, _), = rows
            offsets = self.bin_offsets(key)
            cy, cx = divmod(key, columns)
            c0, c1 = max(bx0, cx * size) - cx * size, min(bx1, (cx + 1) * size) - cx * size
            for row in range(max(by0, cy * size) - cy * size, min(by1, (cy + 1) * size) - cy * size):
                start, stop = int(offsets[row * size + c0]), int(offsets[row * size + c1]) if c1 > c0 else 0
                if stop > start:
                    ranges.setdefault(k, []).append((a + start, a + stop))
        for k, spans in sorted(ranges.items()):
            yield _read_spans(os.path.join(self.directory, f"{self.prefix}-{k}.npy"), spans)

    def blocks_under(self, facts: GlobalFacts, covered) -> list[int]:
        """The keys of the blocks that the rectangle of bins ``covered`` touches."""
        bx0, bx1, by0, by1 = covered
        columns = block_columns(facts.bins, self.block)
        return [cy * columns + cx
                for cy in range(by0 // self.block, (max(by1, by0 + 1) - 1) // self.block + 1)
                for cx in range(bx0 // self.block, (max(bx1, bx0 + 1) - 1) // self.block + 1)]


def _read_spans(path: str, spans) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Columns ``[a, b)`` of a stored file, for each span (memory-mapped: only they are read;
    adjacent spans, a run of blocks of one file, are read as one slice)."""
    data = load_npy(path, "r")
    spans = sorted(spans)
    joined = [list(spans[0])]
    for a, b in spans[1:]:
        if a == joined[-1][1]:
            joined[-1][1] = b
        else:
            joined.append([a, b])
    parts = np.concatenate([data[:, a:b] for a, b in joined], axis=1)
    return parts[0], parts[1], parts[2]
