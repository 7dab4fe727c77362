""".npy arrays holding more rows than :data:`engine.tiled.ranges.CHUNK_POINTS`: read in ranges of
rows from numpy's memory map, never whole, by every pass and by ``bezsurf dem``'s own process;
the raster that of the global surface and of the file read whole; damaged, NaN-holding or
changing files refused as when read whole."""

from __future__ import annotations

import numpy as np
import pytest

import engine
import engine.tiled as tiled
from engine.io import arrays
from engine.tiled import partition, ranges
from engine.tiled.partition import BlockSource
from engine.tiled.sources import FileReader, FileSource, file_source
from scale_data import FILE_CELL, FILE_CHUNK, FILE_POINTS, check_read_in_ranges, dem_on_a_cluster, file_points, returned_lengths
from test_tiled_exact import assert_same_raster

POINTS, CHUNK, CELL = FILE_POINTS, FILE_CHUNK, FILE_CELL


points = file_points


@pytest.fixture
def big(tmp_path):
    """One (30 000, 3) float64 array over 100 × 100 m, and its points."""
    x, y, z = points()
    path = tmp_path / "big.npy"
    np.save(path, np.column_stack([x, y, z]))
    return path, (x, y, z)


def column_reads(monkeypatch) -> list[int]:
    """Record the rows of every column read out of a .npy array into floats (the whole-file
    reader and the range reader both convert through it)."""
    return returned_lengths(monkeypatch, arrays, "_as_float")


def read_dem(out):
    heights = np.load(out)
    with np.load(out.with_name(out.stem + ".xy.npz")) as xy:
        return heights, xy["x"], xy["y"]


@pytest.mark.parametrize("layout", ["C", "F", "fields"])
def test_a_large_npy_read_in_ranges_gives_the_global_raster_and_that_of_the_file_read_whole(big, chunk, layout,
                                                                                             monkeypatch):
    """Any layout read_npy accepts: (n, 3) in either memory order (a Fortran-ordered array's rows
    are strided slices of its map), or a structured array read by its fields x, y, z."""
    path, (x, y, z) = big
    if layout == "fields":
        array = np.zeros(POINTS, dtype=[("t", "f8"), ("z", "f4"), ("x", "f8"), ("y", "f8")])
        array["x"], array["y"], array["z"], array["t"] = x, y, z, np.nan  # t is not chosen: never read
        z = array["z"].astype(float)
    else:
        array = np.array(np.column_stack([x, y, z]), order=layout)
    np.save(path, array)
    check_read_in_ranges(path, (x, y, z), monkeypatch, CELL)


def test_no_read_of_a_large_npy_materialises_more_rows_than_a_chunk(big, chunk, monkeypatch):
    path, _ = big
    sizes = column_reads(monkeypatch)
    dem = tiled.grid(str(path), cell=CELL, tile=16).values
    assert np.isfinite(dem).sum() > 0.9 * dem.size
    assert max(sizes) <= chunk
    assert sum(sizes) == 2 * 3 * POINTS  # x, y, z of each row, by the first pass and again by the second
    sizes.clear()
    monkeypatch.setattr(ranges, "CHUNK_POINTS", 10 * POINTS)  # the path before: every task reads it whole
    assert np.isfinite(tiled.grid(str(path), cell=CELL, tile=16).values).any()
    assert max(sizes) == POINTS


def test_bezsurf_dem_on_a_large_npy_equals_the_global_surface_and_never_holds_it_whole(big, chunk, tmp_path,
                                                                                       monkeypatch, capsys):
    """dem read a .npy whole into its own process (then sorted copies of it by bin): here the
    passes and the tiles run in this process (dask's synchronous scheduler), so every read is seen."""
    from tui.cli.main import main

    path, (x, y, z) = big
    sizes = column_reads(monkeypatch)
    out, scratch = tmp_path / "dem.npy", tmp_path / "scratch"
    scratch.mkdir()
    written, real = [], partition.second_pass

    def writing(piece, out, *rest):
        written.append(out)
        return real(piece, out, *rest)

    monkeypatch.setattr(partition, "second_pass", writing)
    code = main(["dem", "--data", str(path), "--cell", str(CELL), "--tile", "16", "--out", str(out),
                 "--scratch", str(scratch), "--quiet"])
    assert code == 0, capsys.readouterr().err
    assert sizes and max(sizes) <= chunk
    heights, xs, ys = read_dem(out)
    assert_same_raster(heights, engine.reconstruct(x, y, z).grid(xs, ys))
    assert written and all(p.startswith(str(scratch)) for p in written)  # the blocks went under --scratch
    assert not list(scratch.iterdir())  # and are gone with the run


def test_bezsurf_dem_on_a_cluster_cuts_a_large_npy_into_blocks_beside_the_output(big, chunk, tmp_path, monkeypatch,
                                                                                 capsys):
    """With --scheduler the blocks go beside --out, as a large LAS file's: dem read the array
    whole in the client's process and scattered it to the workers."""
    path, (x, y, z) = big
    sizes = column_reads(monkeypatch)
    out = tmp_path / "dem.npy"
    code = dem_on_a_cluster(["--data", str(path), "--cell", str(CELL), "--tile", "16", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    assert sizes and max(sizes) <= chunk
    heights, xs, ys = read_dem(out)
    assert_same_raster(heights, engine.reconstruct(x, y, z).grid(xs, ys))


def test_bezsurf_dem_chooses_columns_of_a_wide_large_npy(tmp_path, chunk, monkeypatch, capsys):
    from tui.cli.main import main

    x, y, z = points(8)
    junk = np.full(POINTS, np.nan)  # unchosen columns are never read: their NaN is no problem
    path = tmp_path / "wide.npy"
    np.save(path, np.column_stack([x, junk, junk, y, z]).astype(np.float32))
    sizes = column_reads(monkeypatch)
    out = tmp_path / "dem.npy"
    code = main(["dem", "--data", str(path), "--columns", "0,3,4", "--cell", str(CELL), "--tile", "16",
                 "--out", str(out), "--quiet"])
    assert code == 0, capsys.readouterr().err
    assert max(sizes) <= chunk
    heights, xs, ys = read_dem(out)
    x, y, z = (np.float32(v).astype(float) for v in (x, y, z))
    assert_same_raster(heights, engine.reconstruct(x, y, z).grid(xs, ys))


@pytest.mark.parametrize("damage", ["truncated", "header"])
def test_a_damaged_large_npy_is_one_line_and_exit_2_naming_it(big, chunk, tmp_path, capsys, damage):
    from tui.cli.main import main

    path, _ = big
    whole = path.read_bytes()
    if damage == "truncated":
        path.write_bytes(whole[: len(whole) * 2 // 3])  # the header intact, the rows cut short
    else:
        path.write_bytes(whole[:10] + b"{'descr': <f8'," + whole[25:])
    code = main(["dem", "--data", str(path), "--cell", str(CELL), "--out", str(tmp_path / "dem.tif")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and path.name in err and "not a readable .npy array" in err, err
    assert not (tmp_path / "dem.tif").exists()


def test_nan_rows_of_a_large_npy_are_refused_as_engine_load_says_or_left_out_with_drop_nan(big, chunk, monkeypatch):
    path, (x, y, z) = big
    data = np.column_stack([x, y, z])
    data[[10, 20_000, 29_999], [2, 0, 1]] = [np.nan, np.inf, np.nan]
    np.save(path, data)
    with pytest.raises(ValueError) as whole:
        engine.load(path)
    with pytest.raises(ValueError) as chunked:
        tiled.prepare(file_source([str(path)], FileReader()), cell=CELL, tile=16)
    assert str(chunked.value) == str(whole.value)  # "3 rows with NaN, ... (rows 10, 20000, 29999); ..."
    assert "rows 10, 20000, 29999" in str(chunked.value)
    kept = tiled.prepare(file_source([str(path)], FileReader(None, True)), cell=CELL, tile=16)
    assert isinstance(kept.source, BlockSource) and kept.facts.count == POINTS - 3
    monkeypatch.setattr(ranges, "CHUNK_POINTS", 10 * POINTS)
    whole_kept = tiled.prepare(file_source([str(path)], FileReader(None, True)), cell=CELL, tile=16)
    assert_same_raster(tiled.as_dataarray(kept).values, tiled.as_dataarray(whole_kept).values)


def test_a_large_npy_rewritten_between_the_passes_is_refused(big, chunk, monkeypatch):
    """The second pass reads the memory map again: a file replaced after the first is refused."""
    path, (x, y, z) = big
    real = partition.first_pass

    def rewriting(*args):
        summary = real(*args)
        np.save(path, np.column_stack([x, y, z + 1]))  # the same size, written anew
        return summary

    monkeypatch.setattr(partition, "first_pass", rewriting)
    with pytest.raises(ValueError, match=r"big\.npy: changed since this run first read it"):
        tiled.prepare(str(path), cell=CELL, tile=16)


def test_a_small_npy_is_still_read_whole_and_a_large_npz_is_cut_too(big, chunk, tmp_path):
    """A file of at most a chunk's rows is read whole; an archive's arrays are cut into ranges as an
    array's rows are (tests/scale/test_npz_ranges.py; before, np.load read them whole)."""
    path, (x, y, z) = big
    np.savez(tmp_path / "big.npz", x=x, y=y, z=z)
    np.save(tmp_path / "small.npy", np.column_stack([x, y, z])[:CHUNK])
    assert isinstance(tiled.prepare(str(tmp_path / "small.npy"), cell=CELL, tile=16).source, FileSource)
    assert isinstance(tiled.prepare(str(tmp_path / "big.npz"), cell=CELL, tile=16).source, BlockSource)
    assert ranges.too_large_file(str(path)) and ranges.too_large_file(str(tmp_path / "big.npz"))
