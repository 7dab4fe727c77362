"""What the process that prepares a tiled raster holds does not grow with the points: the passes
hold a piece at a time, the shuffle a part of a group, the second pass's results are summed over
a tree, the tiles' tasks carry their own blocks' index rows. ``bezsurf dem``'s own process
peaked at 2003 MiB at 10⁸ points in session 10 (the raster, twice, and the shuffle's whole
groups); at 10⁷ and 3·10⁷ it peaked at 233 and 236 MiB, at 10⁸ at 274 (benchmarks/RESULTS.md,
"The command's own memory at 10⁸")."""

from __future__ import annotations

import tracemalloc

import numpy as np

import engine.tiled as tiled
from engine.tiled import spool
from engine.tiled.partition import BlockSource, TableSource
from engine.tiled.tile import tile_bounds
from scale_data import terrain

#: rows of a piece, points of a group file and of a shuffle task's part: small, so that the
#: sizes below make many pieces (15 and 60) and groups
PIECE, GROUP, PART = 1 << 12, 1 << 14, 1 << 12


def marked_tile(facts, layout, source, row, col):
    """A tile's block without its surface, after reading its points (what is measured is the
    process around the tiles, not a surface's size)."""
    j0, j1, i0, i1 = tile_bounds(layout, row, col)
    return np.full((j1 - j0, i1 - i0), float(len(source.read(facts, (0, 1, 0, 1))[0])))


def traced_peak(tmp_path, n: int, monkeypatch) -> tuple[int, int, int]:
    """Peak bytes traced while ``n`` random points, 15 a unit square, in a Parquet table of row
    groups of 2¹³ rows are prepared (both passes and the shuffle, on dask's synchronous
    scheduler: every task runs in this process) and a raster of cell 1 in 16² tiles is written
    from them: the points of a tile, a block, a piece the same whatever ``n`` (as ``dem`` at
    cell 1 on 10⁷ or 10⁸ points); the pieces, groups and tiles grow with ``n``. Returns the
    peak, the pieces and the tiles."""
    import pandas as pd

    side = float(np.sqrt(n / 15))
    rng = np.random.default_rng(n)
    x, y = rng.random((2, n)) * side
    path = tmp_path / f"points-{n}.parquet"
    pd.DataFrame({"x": x, "y": y, "z": terrain(x / side, y / side)}).to_parquet(path, row_group_size=1 << 13)
    monkeypatch.setattr(tiled, "tile_values", marked_tile)
    out = tmp_path / f"dem-{n}.raw"
    out.write_bytes(b"")
    tracemalloc.start()
    try:
        source = TableSource([str(path)], piece_rows=PIECE, shuffle=True, group_points=GROUP, part_points=PART,
                             scratch=str(tmp_path))
        prepared = tiled.prepare(source, cell=1.0, bounds=(0, 0, side, side), tile=16)
        pieces = len(source.pieces())
        assert isinstance(prepared.source, BlockSource) and prepared.facts.count == n
        ny, nx = prepared.shape
        spool.allocate(out, 0, ny * nx * spool.NODE_BYTES)
        import dask

        dask.compute(*spool.write_tasks(prepared, str(out)))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    prepared.source.cleanup()
    assert np.fromfile(out).min() > 0  # every tile read points
    return peak, pieces, prepared.tiles


#: what the process may hold for each piece of the input and each tile of the raster: a piece's
#: summary and tasks, a tile's task in the graph (measured ~15 KiB a tile, its blocks' index rows
#: and dask's own records of a task; ~24 MiB for the 1 600 tiles at 10⁸ points)
PER_ITEM = 24 << 10


def test_the_preparing_process_holds_a_bounded_amount_per_piece_and_tile_and_nothing_per_point(tmp_path,
                                                                                               monkeypatch):
    """4 × the points (60 pieces, not 15; 64 tiles, not 16): the peak grows by less than
    :data:`PER_ITEM` for each piece and tile added (~0.9 MiB measured), nothing for the points
    themselves: holding them would add 4.1 MiB (24 bytes a point), a shuffle task's whole group
    or the second pass's per-piece results held together would grow with them (checked by hand:
    every piece's points kept as numpy copies, 101 KiB a piece or tile). tracemalloc sees
    Python's and numpy's allocations, not pyarrow's buffers (a Parquet piece as read)."""
    traced_peak(tmp_path, 20_000, monkeypatch)  # the imports and first calls' caches, once
    small, pieces, tiles = traced_peak(tmp_path, 60_000, monkeypatch)
    large, more_pieces, more_tiles = traced_peak(tmp_path, 240_000, monkeypatch)
    assert more_pieces > 3 * pieces and more_tiles == 4 * tiles
    added = (more_pieces - pieces) + (more_tiles - tiles)
    assert large - small < PER_ITEM * added, (f"{small / 2**20:.2f} MiB at 6·10⁴ points, {large / 2**20:.2f} at "
                                              f"2.4·10⁵: {(large - small) / added / 1024:.1f} KiB a piece or tile")
