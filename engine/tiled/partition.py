"""Large tables (CSV, Parquet) partitioned with :mod:`dask.dataframe` into blocks of bins.

A table too large for one process reaches the tiles in three steps, none of which holds all
the points anywhere:

1. :func:`read_table` opens it as a :class:`dask.dataframe.DataFrame` of ``x, y, z`` (a CSV
   in byte ranges of ``blocksize``, Parquet by row groups), and the summary pass measures each
   partition (count, extremes, convex-hull vertices: :func:`engine.tiled.plan.summarize`).
2. Once the global facts are known, every point gets the id of its *block* — a square of
   bins about the size of a tile — and the partitions are written out grouped by block
   (``to_parquet(partition_on="block")``: a shuffle by tile through storage, one small
   Parquet piece per partition and block).
3. A tile task reads the blocks its tile *plus halo* touches (:class:`BlockSource`), so the
   halo points, which belong to neighbouring tiles, reach it without being stored twice: a
   halo that has to widen (:mod:`engine.tiled.tile`) simply reads more blocks, which fixed
   halo copies could not serve.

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


def _points_of(frame, where: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``x, y, z`` of one partition, refusing non-finite values with the file named."""
    x, y, z = (frame[c].to_numpy(dtype=float) for c in "xyz")
    bad = ~(np.isfinite(x) & np.isfinite(y) & np.isfinite(z))
    if bad.any():
        raise ValueError(f"{where}: {int(bad.sum())} row(s) hold missing or non-finite values; "
                         "leave them out with --drop-nan")
    return x, y, z


def summarize_partition(frame, where: str) -> Summary:
    """The :class:`Summary` of one partition (a task of the summary pass)."""
    x, y, _ = _points_of(frame, where)
    return summarize(x, y)


def blocks_of(ux: np.ndarray, uy: np.ndarray, bins: Bins, block: int) -> np.ndarray:
    """Block id of unit points: blocks are ``block × block`` bins, numbered row-major."""
    bx, by = bins.index(ux, uy)
    return (by // block) * block_columns(bins, block) + bx // block


def block_columns(bins: Bins, block: int) -> int:
    return math.ceil(bins.shape[1] / block)


def with_blocks(frame, norm, bins: Bins, block: int, where: str):
    """The partition with a ``block`` column (the key of the shuffle)."""
    import pandas as pd

    x, y, z = _points_of(frame, where)
    ux, uy = norm.to_unit(x, y)
    return pd.DataFrame({"x": x, "y": y, "z": z, "block": blocks_of(ux, uy, bins, block)})


def _count_block(directory: str, key: int, norm, bins: Bins) -> np.ndarray:
    x, y, _ = _read_block(directory, key)
    return bins.count(*norm.to_unit(x, y))


def _read_block(directory: str, key: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    import pyarrow.parquet as pq

    table = pq.read_table(os.path.join(directory, f"block={key}"), columns=["x", "y", "z"])
    return tuple(table.column(c).to_numpy().astype(float, copy=False) for c in "xyz")  # type: ignore[return-value]


@dataclass
class TableSource:
    """Tables not yet partitioned: :func:`engine.tiled.prepare` reads their summaries, then
    calls :meth:`partition` to shuffle them into a :class:`BlockSource`."""

    paths: list[str]
    columns: object = None
    drop_nan: bool = False
    blocksize: int | str = BLOCKSIZE
    scratch: str | None = None  # where the blocks go (shared storage on a cluster)
    crs: str | None = None
    frame: object = field(default=None, repr=False)

    def dataframe(self):
        if self.frame is None:
            self.frame = read_table(self.paths, self.columns, self.drop_nan, self.blocksize)
        return self.frame

    def _where(self) -> str:
        return self.paths[0] if len(self.paths) == 1 else f"{self.paths[0]} (or another of {len(self.paths)} files)"

    def summaries(self, run) -> list[Summary]:
        """The summary pass: one task per partition (the first read of the tables)."""
        import dask

        tasks = [dask.delayed(summarize_partition)(part, self._where()) for part in self.dataframe().to_delayed()]
        try:
            return list(run(tasks))
        except ValueError as exc:  # pandas' parse errors (ParserError is a ValueError)
            text = _first_line(exc)
            if any(str(p) in text for p in self.paths):
                raise
            raise ValueError(f"{self._where()}: cannot be read as a table of numbers ({text})") from None

    def partition(self, norm, bins: Bins, block: int, run) -> "BlockSource":
        """Shuffle the points by block into Parquet pieces under a new scratch directory;
        ``run`` computes a list of dask objects (the local scheduler, or a client's)."""
        import dask

        directory = tempfile.mkdtemp(prefix="bezsurf-blocks-", dir=self.scratch)
        keep = BlockSource(directory, block, (), None)  # removes the directory if anything fails
        frame = self.dataframe()
        keyed = frame.map_partitions(with_blocks, norm, bins, block, self._where(),
                                     meta={"x": "f8", "y": "f8", "z": "f8", "block": "i8"})
        run([keyed.to_parquet(directory, partition_on=["block"], write_index=False, compute=False)])
        keys = sorted(int(name.split("=", 1)[1]) for name in os.listdir(directory) if name.startswith("block="))
        counts = sum(run([dask.delayed(_count_block)(directory, k, norm, bins) for k in keys]))
        keep.keys = frozenset(keys)
        keep.counts = counts
        return keep


class BlockSource:
    """Sites shuffled into blocks of ``block × block`` bins, one Parquet directory per block
    (``directory/block=K``); a tile reads the blocks its rectangle of bins touches.

    The scratch directory is removed when this object (the one in the client process) is
    garbage-collected, or by :meth:`cleanup`.
    """

    def __init__(self, directory: str, block: int, keys, counts):
        self.directory, self.block, self.keys, self.counts = directory, block, frozenset(keys), counts
        self.crs = None
        self._finalizer = weakref.finalize(self, shutil.rmtree, directory, True)

    def __getstate__(self):  # what workers get: the directory, never the finalizer
        return {"directory": self.directory, "block": self.block, "keys": self.keys}

    def __setstate__(self, state):
        self.__dict__.update(state, counts=None, crs=None, _finalizer=None)

    def cleanup(self) -> None:
        if self._finalizer is not None:
            self._finalizer()

    def read(self, facts: GlobalFacts, covered):
        return points_in_bins(self._blocks(facts, covered), facts, covered)

    def _blocks(self, facts: GlobalFacts, covered):
        """The points of each stored block under the rectangle, one block at a time."""
        bx0, bx1, by0, by1 = covered
        columns = block_columns(facts.bins, self.block)
        for cy in range(by0 // self.block, (max(by1, by0 + 1) - 1) // self.block + 1):
            for cx in range(bx0 // self.block, (max(bx1, bx0 + 1) - 1) // self.block + 1):
                key = cy * columns + cx
                if key in self.keys:
                    yield _read_block(self.directory, key)
