"""Tables whose pieces are in random order: shuffled into one file per range of blocks, each
tile task carrying only the index rows of the blocks it reads, the raster the same whichever
path the points took, and equal to the global surface."""

from __future__ import annotations

import gc
import os

import numpy as np
import pytest

import engine
import engine.tiled as tiled
from engine.tiled import partition
from engine.tiled.partition import BlockSource, TableSource
from scale_data import clustered_points, random_points
from test_tiled_exact import assert_same_raster

pd = pytest.importorskip("pandas")
pytest.importorskip("pyarrow")


def write_parquet(path, x, y, z, rows: int) -> None:
    pd.DataFrame({"x": x, "y": y, "z": z}).to_parquet(path, row_group_size=rows)


def views_of(monkeypatch) -> list:
    """Every view :func:`engine.tiled.as_dataarray` hands a tile task."""
    made = []
    real = BlockSource.for_tile

    def record(self, keys):
        view = real(self, keys)
        made.append((sorted(keys), view))
        return view

    monkeypatch.setattr(BlockSource, "for_tile", record)
    return made


@pytest.mark.parametrize("points", [random_points, clustered_points])
def test_the_shuffle_gives_the_same_raster_as_the_index_of_pieces_and_the_global_one(tmp_path, points):
    x, y, z = (v[np.random.default_rng(0).permutation(4000)] for v in points(4000, seed=31))  # in random order
    data = tmp_path / "points.parquet"
    write_parquet(data, x, y, z, rows=500)  # 8 pieces in random order: every piece in every block
    rasters = {}
    for shuffle in (False, True):
        source = TableSource([str(data)], scratch=str(tmp_path), shuffle=shuffle, group_points=700)
        prepared = tiled.prepare(source, cell=0.02, tile=9)
        blocks = prepared.source
        assert blocks.prefix == ("group" if shuffle else "piece")
        per_block = np.diff(blocks.ptr)
        if shuffle:  # one slice of one file per block, several files
            assert per_block.max() == 1 and blocks.spans[:, 0].max() >= 4
        else:
            assert per_block.max() == 8
        dem = tiled.as_dataarray(prepared)
        rasters[shuffle] = dem.values
        del prepared, blocks
    np.testing.assert_array_equal(rasters[True], rasters[False])
    reference = engine.reconstruct(x, y, z).grid(dem.x.values, dem.y.values)
    assert_same_raster(rasters[True], reference)


def test_each_tile_task_carries_only_its_blocks_index_rows(tmp_path, monkeypatch):
    from engine.tiled.tile import INITIAL_HALO

    x, y, z = random_points(20_000, seed=32)
    data = tmp_path / "points.parquet"
    write_parquet(data, x, y, z, rows=1000)  # 20 pieces, each spread over every block
    made = views_of(monkeypatch)
    for shuffle in (False, True):
        made.clear()
        source = TableSource([str(data)], scratch=str(tmp_path), shuffle=shuffle, group_points=3000)
        prepared = tiled.prepare(source, cell=0.01, tile=10)
        tiled.as_dataarray(prepared)
        blocks = prepared.source
        total = len(blocks.ptr) - 1
        # the first rectangle: a tile's bins (at most a block and one) and the halo either side
        side = -(-(blocks.block + 1 + 2 * INITIAL_HALO) // blocks.block) + 1
        assert len(made) == prepared.tiles >= 100 and side**2 < total
        for keys, view in made:
            assert len(keys) <= side**2 and set(view.part) == set(keys)
            assert view.entries <= len(keys) * (1 if shuffle else 20)
            assert view.ptr is None  # the whole index does not travel with the task
        if shuffle:
            assert blocks.entries == len(blocks.keys)
        else:  # dense: nearly every piece in every block (edge blocks may miss a piece)
            assert 15 * len(blocks.keys) < blocks.entries <= 20 * len(blocks.keys)
        del prepared, blocks


def test_a_view_reads_rows_of_other_blocks_from_the_stored_index(tmp_path):
    x, y, z = random_points(3000, seed=33)
    data = tmp_path / "points.parquet"
    write_parquet(data, x, y, z, rows=300)
    prepared = tiled.prepare(TableSource([str(data)], scratch=str(tmp_path), shuffle=False), cell=0.01, tile=10)
    blocks = prepared.source
    keys = sorted(blocks.keys)
    view = blocks.for_tile(keys[:1])
    import pickle

    view = pickle.loads(pickle.dumps(view))  # as a worker gets it
    for key in keys:  # a widened halo asks for blocks beyond the view's own
        np.testing.assert_array_equal(view.rows(key), blocks.rows(key))
    whole = (0, prepared.facts.bins.shape[1], 0, prepared.facts.bins.shape[0])
    got = np.sort(view.read(prepared.facts, whole)[0])
    np.testing.assert_array_equal(got, np.sort(x))


def test_random_pieces_are_shuffled_by_default_and_ordered_ones_are_not(tmp_path, monkeypatch):
    assert partition.DENSE < 100
    monkeypatch.setattr(partition, "PIECE_ROWS", 50)  # 100 pieces: more than DENSE a block
    x, y, z = random_points(5000, seed=34)
    shuffled = tmp_path / "random.parquet"
    write_parquet(shuffled, x, y, z, rows=5000)
    order = np.lexsort((x, np.floor(y * 5)))  # strips along x, as a survey flown in lines
    ordered = tmp_path / "ordered.parquet"
    write_parquet(ordered, x[order], y[order], z[order], rows=5000)
    prefixes = {}
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    for name, path in (("random", shuffled), ("ordered", ordered)):
        prepared = tiled.prepare(TableSource([str(path)], scratch=str(scratch)), cell=0.02, tile=10)
        blocks = prepared.source
        prefixes[name] = blocks.prefix
        stored = sorted(os.listdir(blocks.directory))
        if blocks.prefix == "group":  # the pieces are gone once gathered
            assert not any(p.startswith("piece") for p in stored)
        del prepared, blocks
        gc.collect()
    assert prefixes == {"random": "group", "ordered": "piece"}
    assert os.listdir(scratch) == []


def test_group_ranges_hold_about_the_target_and_skip_empty_ranges():
    counts = np.array([5, 0, 0, 7, 3, 12, 0, 0, 1])
    ranges = partition.group_ranges(counts, target=8)
    assert ranges == [(0, 3), (3, 4), (4, 5), (5, 8), (8, 9)]
    assert sum(counts[a:b].sum() for a, b in ranges) == counts.sum()
    assert partition.group_ranges(np.zeros(4, np.int64), 8) == []


def test_a_shuffled_csv_gives_the_global_raster_and_leaves_nothing_behind(tmp_path):
    x, y, z = random_points(2500, seed=35)
    data = tmp_path / "points.csv"
    np.savetxt(data, np.column_stack([x, y, z]), delimiter=",", header="x,y,z", comments="")
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    source = TableSource([str(data)], blocksize=20_000, scratch=str(scratch), shuffle=True, group_points=600)
    prepared = tiled.prepare(source, cell=0.025, tile=8)
    stored = sorted(os.listdir(prepared.source.directory))
    assert stored[0].startswith("group-") and not any(p.startswith(("raw-", "piece-")) for p in stored)
    dem = tiled.as_dataarray(prepared)
    points = engine.load(data)
    reference = engine.reconstruct(points.x, points.y, points.z).grid(dem.x.values, dem.y.values)
    assert_same_raster(dem.values, reference)
    del prepared, dem
    gc.collect()
    assert os.listdir(scratch) == []


def test_on_a_distributed_client_the_tiles_get_their_views_and_the_raster_is_global(tmp_path):
    distributed = pytest.importorskip("distributed")
    x, y, z = random_points(3000, seed=36)
    data = tmp_path / "points.parquet"
    write_parquet(data, x, y, z, rows=300)
    # no dashboard, and the scheduler's HTTP server (there even so) on a free port, not 8787
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None,
                                  scheduler_kwargs={"dashboard_address": ":0"}, silence_logs=50) as cluster, \
            distributed.Client(cluster) as client:
        dem = tiled.grid(TableSource([str(data)], scratch=str(tmp_path), shuffle=True, group_points=500),
                         cell=0.02, tile=10, client=client)
        values = client.compute(dem.data).result()
    reference = engine.reconstruct(x, y, z).grid(dem.x.values, dem.y.values)
    assert_same_raster(values, reference)


def test_one_piece_shuffled_still_gives_the_occupancy_and_the_global_raster(tmp_path):
    x, y, z = random_points(1500, seed=37)
    data = tmp_path / "points.parquet"
    write_parquet(data, x, y, z, rows=5000)  # one piece
    prepared = tiled.prepare(TableSource([str(data)], scratch=str(tmp_path), shuffle=True, group_points=400),
                             cell=0.03, tile=8)
    assert prepared.source.prefix == "group" and prepared.facts.bins.occupied.any()
    dem = tiled.as_dataarray(prepared)
    assert_same_raster(dem.values, engine.reconstruct(x, y, z).grid(dem.x.values, dem.y.values))


def test_a_tree_of_merges_sums_counts_and_joins_occupancy_at_every_size():
    import dask

    shape = (3, 4)
    for pieces in (1, 2, 16, 17, 300):
        rng = np.random.default_rng(pieces)
        parts, grid, total = [], np.zeros(shape, bool), np.zeros(5, np.int64)
        for _ in range(pieces):
            counts = rng.integers(0, 9, 5)
            bx, by = rng.integers(0, 4, 3), rng.integers(0, 3, 3)
            parts.append((counts, partition.occupancy_of(bx, by)))
            grid[by, bx] = True
            total += counts
        (counts, occupied), = dask.compute(partition.tree_reduce(parts, partition.merge_counts, shape=shape))
        np.testing.assert_array_equal(counts, total)
        np.testing.assert_array_equal(occupied, grid)


def test_pieces_grow_with_the_input_to_keep_their_number_near_pieces(tmp_path, monkeypatch):
    assert partition.rows_a_piece(1000) == partition.PIECE_ROWS  # small inputs: pieces of PIECE_ROWS
    assert partition.rows_a_piece(10**9) == partition.MAX_PIECE_ROWS  # 10⁹ rows: 1 000 pieces, not 3 815
    assert partition.rows_a_piece(partition.PIECES * partition.PIECE_ROWS * 2) == 2 * partition.PIECE_ROWS
    assert partition.rows_a_piece(partition.PIECES * partition.PIECE_ROWS * 2 + 1) == 4 * partition.PIECE_ROWS
    monkeypatch.setattr(partition, "PIECES", 4)
    monkeypatch.setattr(partition, "PIECE_ROWS", 128)
    x, y, z = random_points(2000, seed=38)
    data = tmp_path / "points.parquet"
    write_parquet(data, x, y, z, rows=2000)
    pieces = partition.parquet_pieces([str(data)])
    assert [p.stop - p.start for p in pieces] == [512, 512, 512, 464]  # 2000 / 4 rounded up to 2⁹
    dem = tiled.grid(TableSource([str(data)], scratch=str(tmp_path)), cell=0.04, tile=8)
    assert_same_raster(dem.values, engine.reconstruct(x, y, z).grid(dem.x.values, dem.y.values))


def test_after_a_shuffle_a_tile_reads_only_the_bins_of_its_rectangle(tmp_path, monkeypatch):
    x, y, z = random_points(8000, seed=39)
    data = tmp_path / "points.parquet"
    write_parquet(data, x, y, z, rows=1000)
    prepared = tiled.prepare(TableSource([str(data)], scratch=str(tmp_path), shuffle=True, group_points=2000),
                             cell=0.01, tile=16)
    blocks, facts = prepared.source, prepared.facts
    assert blocks.by_bin and blocks.block > 2
    sliced = []
    real = partition._read_spans
    monkeypatch.setattr(partition, "_read_spans", lambda path, spans: sliced.append(sum(b - a for a, b in spans))
                        or real(path, spans))
    rows, cols = prepared.layout.chunks()
    for r in range(len(rows)):
        for c in range(len(cols)):
            cover = tiled.first_cover(facts, prepared.layout, r, c)
            sliced.clear()
            got = blocks.for_tile(blocks.blocks_under(facts, cover)).read(facts, cover)
            bx, by = facts.bins.index(*facts.normalization.to_unit(x, y))
            inside = (bx >= cover[0]) & (bx < cover[1]) & (by >= cover[2]) & (by < cover[3])
            assert sum(sliced) == len(got[0]) == inside.sum()  # nothing read beyond the rectangle
            np.testing.assert_array_equal(np.sort(got[0]), np.sort(x[inside]))


def test_a_shuffle_task_holds_a_part_of_its_group_and_writes_the_same_file(tmp_path, monkeypatch):
    """A shuffle task held its whole group (2²¹ points, ~225 MiB on each of the command's threads,
    whatever n); it now gathers the group in parts of whole blocks, each written into its place
    before the next is read. The file is the same, byte for byte, and the task's peak a part's."""
    import tracemalloc

    x, y, z = random_points(40_000, seed=33)
    data = tmp_path / "points.parquet"
    write_parquet(data, x, y, z, rows=5000)  # 8 pieces, each spread over every block
    real, peaks, files = partition.gather_group, [], {}

    def measured(*args):
        tracemalloc.start()
        try:
            result = real(*args)
            peaks.append(tracemalloc.get_traced_memory()[1])
        finally:
            tracemalloc.stop()
        with open(args[4], "rb") as written:
            files[part] = (written.read(), result)
        return result

    monkeypatch.setattr(partition, "gather_group", measured)
    rasters = {}
    for part in (10**9, 3000):  # the group whole (as before), then parts of about 3 000 points
        source = TableSource([str(data)], scratch=str(tmp_path), shuffle=True, group_points=10**9, part_points=part)
        prepared = tiled.prepare(source, cell=0.01, bounds=(0.4, 0.4, 0.6, 0.6), tile=10)  # blocks of ~600 points
        rasters[part] = tiled.as_dataarray(prepared).values
        del prepared
        gc.collect()
    (whole, (starts, offsets)), (parted, (starts2, offsets2)) = files[10**9], files[3000]
    assert whole == parted and len(whole) > 40_000 * 24
    np.testing.assert_array_equal(starts, starts2)
    np.testing.assert_array_equal(offsets, offsets2)
    np.testing.assert_array_equal(rasters[10**9], rasters[3000])
    assert peaks[1] < peaks[0] / 3, peaks  # the group's 40 000 points held at once, then ~3 000
