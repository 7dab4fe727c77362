""".npz archives holding more rows than :data:`engine.tiled.ranges.CHUNK_POINTS`: read in ranges of
rows, never whole, as a large ``.npy`` is (tests/scale/test_large_npy.py): a stored member
(``np.savez``) from a memory map of the archive at the member's data, a compressed one
(``np.savez_compressed``) streamed; the raster that of the global surface and of the archive
read whole; damaged archives and arrays of the wrong dtype or shape refused in one line naming
the file, as when read whole."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest

import engine
import engine.tiled as tiled
from engine.io import arrays
from engine.tiled import partition, ranges
from engine.tiled.partition import BlockSource
from engine.tiled.sources import FileReader, FileSource, file_source
from scale_data import FILE_CELL, FILE_CHUNK, FILE_POINTS, check_read_in_ranges, file_points, returned_lengths
from test_tiled_exact import assert_same_raster

POINTS, CHUNK, CELL = FILE_POINTS, FILE_CHUNK, FILE_CELL


points = file_points


def column_reads(monkeypatch) -> list[int]:
    """The rows of every array read out of the archive into floats (the whole-archive reader and
    the range reader both convert through ``arrays._as_float``)."""
    return returned_lengths(monkeypatch, arrays, "_as_float")


def save(path, layout: str, x, y, z) -> tuple:
    """The points in an archive of ``layout``; returns them as the archive holds them."""
    stack = np.column_stack([x, y, z])
    if layout == "xyz":
        np.savez(path, x=x, y=y, z=z)
    elif layout == "xyz-compressed":
        np.savez_compressed(path, x=x, y=y, z=z)
    elif layout == "one-array":
        np.savez(path, stack)
    elif layout == "one-array-F":
        np.savez(path, points=np.asfortranarray(stack))
    elif layout == "one-array-F-compressed":
        np.savez_compressed(path, np.asfortranarray(stack))
    elif layout == "fields-compressed":
        array = np.zeros(len(x), dtype=[("t", "f8"), ("z", "f4"), ("x", "f8"), ("y", "f8")])
        array["x"], array["y"], array["z"], array["t"] = x, y, z, np.nan  # t is never chosen
        np.savez_compressed(path, array)
        z = array["z"].astype(float)
    return x, y, z


LAYOUTS = ["xyz", "xyz-compressed", "one-array", "one-array-F", "one-array-F-compressed", "fields-compressed"]


@pytest.mark.parametrize("layout", LAYOUTS)
def test_a_large_npz_read_in_ranges_gives_the_global_raster_and_that_of_the_archive_read_whole(tmp_path, chunk, layout,
                                                                                               monkeypatch):
    path = tmp_path / "big.npz"
    held = save(path, layout, *points())
    assert ranges.too_large_file(str(path))
    check_read_in_ranges(path, held, monkeypatch, CELL)


@pytest.mark.parametrize("layout", ["xyz", "xyz-compressed"])
def test_no_read_of_a_large_npz_materialises_more_rows_than_a_chunk(tmp_path, chunk, layout, monkeypatch):
    """A stored archive is read again by the second pass (its memory map), a compressed one's
    ranges are decompressed once and kept: before, every task read all of every array."""
    path = tmp_path / "big.npz"
    save(path, layout, *points())
    sizes = column_reads(monkeypatch)
    streamed = returned_lengths(monkeypatch, arrays, "_exactly")
    dem = tiled.grid(str(path), cell=CELL, tile=16).values
    assert np.isfinite(dem).sum() > 0.9 * dem.size
    assert max(sizes) <= chunk
    passes = 1 if layout.endswith("compressed") else 2
    assert sum(sizes) == passes * 3 * POINTS
    assert (max(streamed) <= chunk) if passes == 1 else not streamed  # a stored member is never streamed
    sizes.clear()
    monkeypatch.setattr(ranges, "CHUNK_POINTS", 10 * POINTS)  # the path before: every task reads it whole
    assert np.isfinite(tiled.grid(str(path), cell=CELL, tile=16).values).any()
    assert max(sizes) == POINTS


def test_bezsurf_dem_on_a_large_npz_equals_the_global_surface_and_never_holds_it_whole(tmp_path, chunk, monkeypatch,
                                                                                       capsys):
    """dem read a .npz whole into its own process: here its passes and tiles run in this process
    (dask's synchronous scheduler), so every read is seen."""
    from tui.cli.main import main

    path = tmp_path / "big.npz"
    x, y, z = save(path, "xyz", *points())
    sizes = column_reads(monkeypatch)
    out, scratch = tmp_path / "dem.npy", tmp_path / "scratch"
    scratch.mkdir()
    code = main(["dem", "--data", str(path), "--cell", str(CELL), "--tile", "16", "--out", str(out),
                 "--scratch", str(scratch), "--quiet"])
    assert code == 0, capsys.readouterr().err
    assert sizes and max(sizes) <= chunk
    heights = np.load(out)
    with np.load(out.with_name(out.stem + ".xy.npz")) as xy:
        assert_same_raster(heights, engine.reconstruct(x, y, z).grid(xy["x"], xy["y"]))
    assert not list(scratch.iterdir())  # the blocks are gone with the run


def test_bezsurf_dem_chooses_arrays_of_a_large_npz_by_name_and_keeps_its_crs(tmp_path, chunk, monkeypatch, capsys):
    from tui.cli.main import main

    x, y, z = points(8)
    junk = np.full(POINTS, np.nan)  # arrays not chosen are never read: their NaN is no problem
    path = tmp_path / "wide.npz"
    np.savez(path, t=junk, lon=x, lat=y, h=z.astype(np.float32), q=junk[:5])
    sizes = column_reads(monkeypatch)
    out = tmp_path / "dem.npy"
    code = main(["dem", "--data", str(path), "--columns", "lon,lat,h", "--cell", str(CELL), "--tile", "16",
                 "--out", str(out), "--quiet"])
    assert code == 0, capsys.readouterr().err
    assert max(sizes) <= chunk and len(sizes) > 3
    heights = np.load(out)
    with np.load(out.with_name(out.stem + ".xy.npz")) as xy:
        expected = engine.reconstruct(x, y, np.float32(z).astype(float)).grid(xy["x"], xy["y"])
    assert_same_raster(heights, expected)
    labelled = tiled.prepare(file_source([str(path)], FileReader("lon,lat,h"), crs="EPSG:32633"), cell=CELL, tile=16,
                             crs="EPSG:32633")
    assert isinstance(labelled.source, BlockSource) and labelled.crs == "EPSG:32633"


def test_nan_rows_of_a_large_npz_are_refused_as_engine_load_says_or_left_out_with_drop_nan(tmp_path, chunk,
                                                                                          monkeypatch):
    x, y, z = points()
    z[[10, 20_000]], x[29_999] = np.nan, np.inf
    path = tmp_path / "big.npz"
    np.savez_compressed(path, x=x, y=y, z=z)
    with pytest.raises(ValueError) as whole:
        engine.load(path)
    with pytest.raises(ValueError) as chunked:
        tiled.prepare(file_source([str(path)], FileReader()), cell=CELL, tile=16)
    assert str(chunked.value) == str(whole.value)
    assert "rows 10, 20000, 29999" in str(chunked.value)
    kept = tiled.prepare(file_source([str(path)], FileReader(None, True)), cell=CELL, tile=16)
    assert isinstance(kept.source, BlockSource) and kept.facts.count == POINTS - 3
    monkeypatch.setattr(ranges, "CHUNK_POINTS", 10 * POINTS)
    whole_kept = tiled.prepare(file_source([str(path)], FileReader(None, True)), cell=CELL, tile=16)
    assert_same_raster(tiled.as_dataarray(kept).values, tiled.as_dataarray(whole_kept).values)


def _corrupt_compressed_member(path, name: str) -> None:
    """Bytes in the middle of a compressed member's stream overwritten (its header intact)."""
    with zipfile.ZipFile(path) as archive:
        info = archive.getinfo(name)
    data = bytearray(path.read_bytes())
    middle = info.header_offset + 30 + len(info.filename) + len(info.extra) + info.compress_size // 2
    data[middle : middle + 64] = bytes(range(64))
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("damage, words", [
    ("truncated", "not a readable .npz archive"),
    ("stream", "not a readable .npz archive"),
    ("dtype", "z has dtype <U1, not numbers"),
    ("shape", "array 'z' has shape (15000, 2), expected 1-D"),
    ("lengths", "arrays have different lengths (x: 30000, y: 30000, z: 29999)"),
])
def test_a_damaged_large_npz_is_one_line_and_exit_2_naming_it(tmp_path, chunk, capsys, damage, words):
    from tui.cli.main import main

    x, y, z = points()
    path = tmp_path / "big.npz"
    if damage == "dtype":
        np.savez(path, x=x, y=y, z=np.full(POINTS, "a"))
    elif damage == "shape":
        np.savez(path, x=x, y=y, z=z.reshape(-1, 2))
    elif damage == "lengths":
        np.savez(path, x=x, y=y, z=z[1:])
    else:
        np.savez_compressed(path, x=x, y=y, z=z)
        if damage == "truncated":
            path.write_bytes(path.read_bytes()[: path.stat().st_size * 2 // 3])
        else:
            _corrupt_compressed_member(path, "y.npy")
    code = main(["dem", "--data", str(path), "--cell", str(CELL), "--out", str(tmp_path / "dem.tif")])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and path.name in err and words in err, err
    assert not (tmp_path / "dem.tif").exists()
    if damage in ("dtype", "shape", "lengths"):  # the very words of the archive read whole
        with pytest.raises(ValueError, match=words.replace("(", r"\(").replace(")", r"\)")):
            engine.load(path)


def test_a_large_npz_rewritten_between_the_passes_is_refused(tmp_path, chunk, monkeypatch):
    """A stored archive's second pass reads the memory map again: one replaced after the first is refused."""
    path = tmp_path / "big.npz"
    x, y, z = save(path, "xyz", *points())
    real = partition.first_pass

    def rewriting(*args):
        summary = real(*args)
        np.savez(path, x=x, y=y, z=z + 1)  # the same size, written anew
        return summary

    monkeypatch.setattr(partition, "first_pass", rewriting)
    with pytest.raises(ValueError, match=r"big\.npz: changed since this run first read it"):
        tiled.prepare(str(path), cell=CELL, tile=16)


def test_a_small_npz_and_a_npy_named_npz_are_read_as_they_are(tmp_path, chunk):
    """An archive of at most a chunk's rows is read whole; a .npy array named .npz in ranges of its map."""
    x, y, z = points()
    np.savez(tmp_path / "small.npz", x=x[:CHUNK], y=y[:CHUNK], z=z[:CHUNK])
    assert isinstance(tiled.prepare(str(tmp_path / "small.npz"), cell=CELL, tile=16).source, FileSource)
    np.save(tmp_path / "array.npy", np.column_stack([x, y, z]))
    (tmp_path / "array.npy").rename(tmp_path / "array.npz")
    named = tiled.prepare(str(tmp_path / "array.npz"), cell=CELL, tile=16)
    assert isinstance(named.source, BlockSource)
    assert_same_raster(tiled.as_dataarray(named).values,
                       tiled.as_dataarray(tiled.prepare((x, y, z), cell=CELL, tile=16)).values)
