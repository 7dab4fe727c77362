"""Large tables (CSV, Parquet) partitioned with Dask into blocks of bins, in two passes.

A table too large for one process reaches the tiles in three steps, none of which holds all
the points anywhere:

1. The input is cut into *pieces*, one task each: Parquet row groups in slices of at most
   :data:`PIECE_ROWS` rows (read with pyarrow), text through :func:`read_table`, a
   :class:`dask.dataframe.DataFrame` in byte ranges of ``blocksize``. The first pass measures
   each piece (count, extremes, convex-hull vertices: :func:`engine.tiled.plan.summarize`);
   text is parsed here, once, and its floats kept in a scratch ``.npy``.
2. Once the global facts are known, the second pass gives every point the id of its *block*
   — a square of bins about the size of a tile — and writes each piece sorted by block to one
   ``.npy`` (a shuffle by tile through storage), returning where each block starts in it and
   which bins hold points (the occupancy the certificates need: no third pass).
3. A tile task reads the blocks its tile *plus halo* touches (:class:`BlockSource`,
   memory-mapped slices of the piece files), so the halo points, which belong to neighbouring
   tiles, reach it without being stored twice: a halo that has to widen
   (:mod:`engine.tiled.tile`) simply reads more blocks, which fixed halo copies could not serve.

Values cross every step as float64 unchanged (CSV parsed by pandas correctly rounded, as
:func:`engine.load` parses it), so tiles see the very sites the global surface would.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
import weakref
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from engine.tiled.plan import Bins, GlobalFacts, Summary, summarize
from engine.tiled.sources import points_in_bins

#: suffixes read as tables through dask.dataframe (one large file, or a glob of them)
TEXT_SUFFIXES = frozenset({".csv", ".tsv", ".txt", ".xyz"})
PARQUET_SUFFIXES = frozenset({".parquet", ".pq"})
TABLE_SUFFIXES = TEXT_SUFFIXES | PARQUET_SUFFIXES
#: bytes of text per partition (pandas parses ~10⁶ rows of x, y, z in a few seconds)
BLOCKSIZE = 64 * 2**20
#: rows of a Parquet piece (one task of each pass): 2¹⁸ rows are 6 MiB of x, y, z, so a
#: worker's share stays small and even one row group of 10⁶ rows keeps 2 cores busy
PIECE_ROWS = 1 << 18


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
        raise DataFileError(paths[0], f"cannot be read as a table of numbers ({_first_line(exc)})") from None
    frame = frame[list(use)]
    frame.columns = ["x", "y", "z"]
    if drop_nan:
        frame = frame.dropna()
    return frame


def _read_csv(paths, layout, use, blocksize):
    import dask.dataframe as dd

    from engine.io.text import MISSING

    sep = layout.delimiter if layout.delimiter is not None else r"\s+"
    return dd.read_csv(
        paths, sep=sep, header=None, skiprows=layout.first_data_line - 1, names=list(range(layout.ncols)),
        usecols=list(use), dtype="float64", na_values=sorted(MISSING), keep_default_na=True,
        skip_blank_lines=True, blocksize=blocksize, **_exact_floats(),
        sample=min(256_000, int(blocksize)) if isinstance(blocksize, int) else 256_000,
        engine="c" if layout.delimiter is not None else "python",
        encoding=layout.encoding.replace("utf-8-sig", "utf-8"),
    )


def _exact_floats() -> dict:
    """pandas' option for correctly rounded parsing: pandas 3's default parser is (it deprecates
    ``float_precision``; measured equal to Python's ``float`` on 6·10⁵ values of 10 and 17
    digits), before it only ``round_trip`` is."""
    import pandas as pd

    return {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}


def _first_line(exc: BaseException) -> str:
    """The message's first line (dask's wrapper: the original message's)."""
    text = str(exc).strip()
    if "Original Message:" in text:
        text = text.split("Original Message:", 1)[1].strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _finite(x: np.ndarray, y: np.ndarray, z: np.ndarray, where: str, drop_nan: bool):
    """``x, y, z`` with non-finite rows refused naming the file (or left out with ``drop_nan``)."""
    good = np.isfinite(x) & np.isfinite(y) & np.isfinite(z)
    if not good.all():
        if not drop_nan:
            raise ValueError(f"{where}: {int((~good).sum())} row(s) hold missing or non-finite values; "
                             "leave them out with --drop-nan")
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
        import pyarrow.parquet as pq

        try:
            table = pq.ParquetFile(self.path).read_row_group(self.row_group, columns=list(self.columns))
        except Exception as exc:  # pyarrow's errors: a plain ValueError crosses back from a worker intact
            raise ValueError(f"{self.path}: not a readable Parquet file ({_first_line(exc)})") from None
        table = table.slice(self.start, self.stop - self.start)
        return tuple(np.asarray(table.column(c).to_numpy(), dtype=float) for c in self.columns)  # type: ignore[return-value]


@dataclass(frozen=True)
class RawPiece:
    """A text partition as parsed by the first pass: ``(3, m)`` float64 in a scratch ``.npy``
    (text is parsed once; the second pass reads the floats back)."""

    path: str

    def read(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        data = np.load(self.path)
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

    piece_rows = piece_rows or PIECE_ROWS
    pieces, chosen = [], None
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
        for group in range(meta.num_row_groups):
            rows = meta.row_group(group).num_rows
            for start in range(0, rows, piece_rows):
                pieces.append(ParquetPiece(str(path), chosen, group, start, min(start + piece_rows, rows)))
    return pieces


def blocks_of(ux: np.ndarray, uy: np.ndarray, bins: Bins, block: int) -> np.ndarray:
    """Block id of unit points: blocks are ``block × block`` bins, numbered row-major."""
    bx, by = bins.index(ux, uy)
    return (by // block) * block_columns(bins, block) + bx // block


def block_columns(bins: Bins, block: int) -> int:
    return math.ceil(bins.shape[1] / block)


def first_pass(piece, where: str, drop_nan: bool) -> Summary:
    """The summary of one piece (a task of the first pass)."""
    return summarize(*_finite(*piece.read(), where, drop_nan)[:2])


def first_pass_text(frame, raw: str, where: str) -> Summary:
    """The summary of one text partition, its floats kept in ``raw`` for the second pass."""
    x, y, z = _points_of(frame, where)
    np.save(raw, np.stack([x, y, z]))
    return summarize(x, y)


def second_pass(piece, out: str, norm, bins: Bins, block: int, where: str, drop_nan: bool):
    """Write one piece sorted by block to ``out`` (``(3, m)`` float64 ``.npy``).

    Returns the blocks present and where each starts in ``out`` (``keys`` (b,), ``starts``
    (b + 1,)), and which bins hold a point (bit-packed (nby · nbx,) booleans): the shuffle by
    tile and the occupancy count in one read of the piece.
    """
    x, y, z = _finite(*piece.read(), where, drop_nan)
    ux, uy = norm.to_unit(x, y)
    bx, by = bins.index(ux, uy)
    nby, nbx = bins.shape
    key = (by // block) * block_columns(bins, block) + bx // block
    order = np.argsort(key, kind="stable")
    key = key[order]
    np.save(out, np.stack([x[order], y[order], z[order]]))
    keys, starts = np.unique(key, return_index=True)
    occupied = np.zeros(nby * nbx, dtype=bool)
    occupied[by * nbx + bx] = True
    if isinstance(piece, RawPiece):
        os.unlink(piece.path)  # the parsed text has been written out by block
    return keys, np.append(starts, len(key)), np.packbits(occupied)


@dataclass
class TableSource:
    """Tables not yet partitioned: :func:`engine.tiled.prepare` reads their summaries (the
    first pass), then calls :meth:`partition` to shuffle them into a :class:`BlockSource`."""

    paths: list[str]
    columns: object = None
    drop_nan: bool = False
    blocksize: int | str = BLOCKSIZE
    scratch: str | None = None  # where the blocks go (shared storage on a cluster)
    crs: str | None = None
    piece_rows: int | None = None  # rows of a Parquet piece [PIECE_ROWS]
    frame: object = field(default=None, repr=False)
    _pieces: list | None = field(default=None, repr=False)
    _directory: str | None = field(default=None, repr=False)
    _removal: object = field(default=None, repr=False)

    def parquet(self) -> bool:
        return Path(self.paths[0]).suffix.lower() in PARQUET_SUFFIXES

    def dataframe(self):
        """The text tables as a lazy :class:`dask.dataframe.DataFrame` of ``x, y, z``."""
        if self.frame is None:
            self.frame = read_table(self.paths, self.columns, self.drop_nan, self.blocksize)
        return self.frame

    def pieces(self) -> list:
        """What the first pass reads, one task each: Parquet slices, or text partitions."""
        if self._pieces is None:
            kinds = {Path(p).suffix.lower() in PARQUET_SUFFIXES for p in self.paths}
            if len(kinds) > 1:
                from engine.io.errors import DataFileError

                raise DataFileError(self.paths[0], "mixes Parquet and text tables in one --data; convert them to one kind")
            if self.parquet():
                self._pieces = parquet_pieces(self.paths, self.columns, self.piece_rows)
            else:
                self._pieces = list(self.dataframe().to_delayed())
        return self._pieces

    def _where(self) -> str:
        return self.paths[0] if len(self.paths) == 1 else f"{self.paths[0]} (or another of {len(self.paths)} files)"

    def _scratch(self) -> str:
        if self._directory is None:
            self._directory = tempfile.mkdtemp(prefix="bezsurf-blocks-", dir=self.scratch)
            self._removal = weakref.finalize(self, shutil.rmtree, self._directory, True)  # until a BlockSource owns it
        return self._directory

    def summaries(self, run) -> list[Summary]:
        """The first pass: one task per piece (count, extremes, hull vertices)."""
        import dask

        pieces = self.pieces()
        if self.parquet():
            tasks = [dask.delayed(first_pass)(piece, self._where(), self.drop_nan) for piece in pieces]
        else:
            directory = self._scratch()
            raws = [os.path.join(directory, f"raw-{k}.npy") for k in range(len(pieces))]
            tasks = [dask.delayed(first_pass_text)(part, raw, self._where()) for part, raw in zip(pieces, raws)]
        try:
            summaries = list(run(tasks))
        except ValueError as exc:  # pandas' parse errors (ParserError is a ValueError)
            text = _first_line(exc)
            if any(str(p) in text for p in self.paths):
                raise
            raise ValueError(f"{self._where()}: cannot be read as a table of numbers ({text})") from None
        if not self.parquet():
            self._pieces = [RawPiece(raw) for raw in raws]
        return summaries

    def partition(self, norm, bins: Bins, block: int, run) -> "BlockSource":
        """The second pass: each piece sorted by block into one ``.npy`` under the scratch
        directory, with the index of its blocks; ``run`` computes a list of dask objects."""
        import dask

        directory = self._scratch()
        keep = BlockSource(directory, block, {}, None)  # owns (removes) the directory from now on
        self._removal.detach()
        outs = [os.path.join(directory, f"piece-{k}.npy") for k in range(len(self.pieces()))]
        tasks = [dask.delayed(second_pass)(piece, out, norm, bins, block, self._where(), self.drop_nan)
                 for piece, out in zip(self.pieces(), outs)]
        index: dict[int, list[tuple[str, int, int]]] = {}
        occupied = np.zeros(bins.shape[0] * bins.shape[1], dtype=bool)
        for out, (keys, starts, packed) in zip(outs, run(tasks)):
            for key, a, b in zip(keys.tolist(), starts[:-1].tolist(), starts[1:].tolist()):
                index.setdefault(key, []).append((out, a, b))
            occupied |= np.unpackbits(packed, count=len(occupied)).astype(bool)
        keep.index = index
        keep.keys = frozenset(index)
        keep.counts = occupied.reshape(bins.shape)
        return keep


class BlockSource:
    """Sites shuffled into blocks of ``block × block`` bins: each piece of the input is one
    ``.npy`` sorted by block, and ``index[key]`` lists ``(file, start, stop)``, the block's
    columns in each; a tile reads the blocks its rectangle of bins touches (memory-mapped
    slices: only those points are read).

    The scratch directory is removed when this object (the one in the client process) is
    garbage-collected, or by :meth:`cleanup`. ``counts`` (client side only) says which bins
    hold a point.
    """

    def __init__(self, directory: str, block: int, index, counts):
        self.directory, self.block, self.index, self.counts = directory, block, dict(index), counts
        self.keys = frozenset(self.index)
        self.crs = None
        self._finalizer = weakref.finalize(self, shutil.rmtree, directory, True)

    def __getstate__(self):  # what workers get: the directory and index, never the finalizer
        return {"directory": self.directory, "block": self.block, "index": self.index, "keys": self.keys}

    def __setstate__(self, state):
        self.__dict__.update(state, counts=None, crs=None, _finalizer=None)

    def cleanup(self) -> None:
        if self._finalizer is not None:
            self._finalizer()

    def read(self, facts: GlobalFacts, covered):
        return points_in_bins(self._blocks(facts, covered), facts, covered)

    def _blocks(self, facts: GlobalFacts, covered):
        """The points of each stored block under the rectangle, one piece file at a time."""
        ranges: dict[str, list[tuple[int, int]]] = {}
        for key in self.blocks_under(facts, covered):
            for path, a, b in self.index.get(key, ()):
                ranges.setdefault(path, []).append((a, b))
        for path, spans in ranges.items():
            yield _read_spans(path, spans)

    def blocks_under(self, facts: GlobalFacts, covered) -> list[int]:
        """The keys of the blocks that the rectangle of bins ``covered`` touches."""
        bx0, bx1, by0, by1 = covered
        columns = block_columns(facts.bins, self.block)
        return [cy * columns + cx
                for cy in range(by0 // self.block, (max(by1, by0 + 1) - 1) // self.block + 1)
                for cx in range(bx0 // self.block, (max(bx1, bx0 + 1) - 1) // self.block + 1)]


def _read_spans(path: str, spans) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Columns ``[a, b)`` of a piece file, for each span (memory-mapped: only they are read)."""
    data = np.load(path, mmap_mode="r")
    parts = np.concatenate([data[:, a:b] for a, b in spans], axis=1)
    return parts[0], parts[1], parts[2]
