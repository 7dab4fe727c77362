"""CSV and Parquet input partitioned with dask.dataframe: shuffled into blocks of bins, each tile
reading only the blocks its tile and halo touch, and the raster still equal to the global one."""

from __future__ import annotations

import gc
import os

import numpy as np
import pytest

import engine
import engine.tiled as tiled
from engine.tiled import partition
from engine.tiled.partition import TableSource
from scale_data import clustered_points, random_points
from test_tiled_exact import assert_same_raster
from tui.cli.main import main

pd = pytest.importorskip("pandas")
pytest.importorskip("pyarrow")


def write_csv(path, x, y, z) -> None:
    np.savetxt(path, np.column_stack([x, y, z]), delimiter=",", header="x,y,z", comments="")


def test_a_csv_in_several_partitions_gives_the_global_raster_and_leaves_no_blocks(tmp_path):
    x, y, z = random_points(3000, seed=21)
    data = tmp_path / "points.csv"
    write_csv(data, x, y, z)
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    source = TableSource([str(data)], blocksize=25_000, scratch=str(scratch))
    assert source.dataframe().npartitions >= 4
    prepared = tiled.prepare(source, cell=0.02, tile=8)
    blocks = prepared.source
    assert len(blocks.keys) > 4 and len(os.listdir(scratch)) == 1
    dem = tiled.as_dataarray(prepared)
    values = dem.values
    points = engine.load(data)  # the global path's own reader: the same floats
    reference = engine.reconstruct(points.x, points.y, points.z).grid(dem.x.values, dem.y.values)
    assert_same_raster(values, reference)
    del prepared, blocks, dem
    gc.collect()
    assert os.listdir(scratch) == []  # the shuffled blocks go with the source


def test_parquet_files_with_row_groups_give_the_global_raster(tmp_path):
    x, y, z = clustered_points(2400, seed=22)
    frame = pd.DataFrame({"east": x, "north": y, "height": z, "intensity": np.arange(len(x))})
    for k in range(3):  # three files, two row groups each
        part = frame.iloc[k * 800 : (k + 1) * 800]
        part.to_parquet(tmp_path / f"part{k}.parquet", row_group_size=len(part) // 2 + 1)
    source = TableSource([str(p) for p in sorted(tmp_path.glob("*.parquet"))], columns="east,north,height")
    assert len(source.pieces()) >= 6  # a piece per row group
    dem = tiled.grid(source, cell=0.02, bounds=(0, 0, 1, 1), tile=9, scheme="clough-tocher")
    reference = engine.reconstruct(x, y, z, scheme="clough-tocher").grid(dem.x.values, dem.y.values)
    assert_same_raster(dem.values, reference)


def test_a_tile_reads_only_the_blocks_near_it(tmp_path, monkeypatch):
    x, y, z = random_points(6000, seed=23)
    data = tmp_path / "points.parquet"
    pd.DataFrame({"x": x, "y": y, "z": z}).to_parquet(data, row_group_size=1000)
    prepared = tiled.prepare(str(data), cell=0.01, tile=10, scratch=str(tmp_path))
    blocks = prepared.source
    read = []
    real = partition.BlockSource.blocks_under
    monkeypatch.setattr(partition.BlockSource, "blocks_under",
                        lambda self, facts, covered: [k for k in real(self, facts, covered) if k in self.keys and not read.append(k)])
    from engine.tiled.tile import tile_values

    stats: dict = {}
    tile_values(prepared.facts, prepared.layout, blocks, 0, 0, stats)  # the north-west corner
    assert stats["sites"] < len(x) / 10
    assert 0 < len(set(read)) <= 4 < len(blocks.keys) / 4


def test_rows_with_missing_values_are_refused_naming_the_file_or_dropped(tmp_path):
    x, y, z = random_points(400, seed=24)
    data = tmp_path / "holes.csv"
    write_csv(data, x, y, z)
    text = data.read_text().splitlines()
    text[100] = text[100].rsplit(",", 1)[0] + ",NA"
    data.write_text("\n".join(text) + "\n")
    with pytest.raises(ValueError, match=r"holes\.csv: 1 line with NaN, missing or infinite values \(line 101\)"):
        tiled.grid(TableSource([str(data)]), cell=0.05)
    dem = tiled.grid(TableSource([str(data)], drop_nan=True), cell=0.05, tile=7)
    points = engine.load(data, drop_nan=True)
    assert len(points.x) == len(x) - 1
    reference = engine.reconstruct(points.x, points.y, points.z).grid(dem.x.values, dem.y.values)
    np.testing.assert_allclose(dem.values, reference, rtol=1e-9)


def test_dem_reads_parquet_and_a_garbled_csv_is_one_line(tmp_path, capsys):
    x, y, z = random_points(900, seed=25)
    data = tmp_path / "points.parquet"
    pd.DataFrame({"x": x, "y": y, "z": z}).to_parquet(data)
    out = tmp_path / "dem.npy"
    assert main(["dem", "--data", str(data), "--cell", "0.02", "--tile", "16", "--out", str(out), "--quiet"]) == 0
    reference = engine.reconstruct(x, y, z).grid(*(np.load(tmp_path / "dem.xy.npz")[a] for a in "xy"))
    np.testing.assert_allclose(np.load(out), reference, rtol=1e-9)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dem.npy", "dem.xy.npz", "points.parquet"]
    capsys.readouterr()
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y,z\n1,2,3\n4,five,6\n7,8,9\n")
    code = main(["dem", "--data", str(bad), "--cell", "1", "--out", str(tmp_path / "bad.tif")])
    err = capsys.readouterr().err
    assert code == 2 and "bad.csv" in err and err.count("\n") == 1
    assert not (tmp_path / "bad.tif").exists()


def test_a_large_row_group_is_cut_into_pieces_each_task_reading_a_slice(tmp_path):
    x, y, z = random_points(3000, seed=26)
    data = tmp_path / "one_group.parquet"
    pd.DataFrame({"x": x, "y": y, "z": z}).to_parquet(data, row_group_size=10_000)  # one row group
    source = TableSource([str(data)], piece_rows=700, scratch=str(tmp_path))
    pieces = source.pieces()
    assert [p.stop - p.start for p in pieces] == [700, 700, 700, 700, 200]
    dem = tiled.grid(source, cell=0.02, tile=12)
    assert_same_raster(dem.values, engine.reconstruct(x, y, z).grid(dem.x.values, dem.y.values))


def test_non_finite_parquet_values_are_refused_naming_the_file_or_dropped(tmp_path):
    x, y, z = random_points(500, seed=27)
    z[17] = np.nan
    data = tmp_path / "holes.parquet"
    pd.DataFrame({"x": x, "y": y, "z": z}).to_parquet(data)
    with pytest.raises(ValueError, match=r"holes\.parquet: 1 row\(s\) hold missing"):
        tiled.grid(TableSource([str(data)]), cell=0.05)
    dem = tiled.grid(TableSource([str(data)], drop_nan=True), cell=0.05, tile=7)
    keep = np.isfinite(z)
    reference = engine.reconstruct(x[keep], y[keep], z[keep]).grid(dem.x.values, dem.y.values)
    assert_same_raster(dem.values, reference)


@pytest.mark.parametrize("row, cell, expected", [
    (20, "five", "line 22, column 2 (y): 'five' is not a number"),  # in the sample dask parses at once
    (15000, "five", "line 15002, column 2 (y): 'five' is not a number"),  # past it: in a task
    (15000, "nan", "1 line with NaN, missing or infinite values (line 15002)"),
])
def test_dem_names_the_line_of_a_bad_cell_as_engine_load_does(row, cell, expected, tmp_path, capsys):
    x, y, z = random_points(20000, seed=27)
    x, y, z = (a.tolist() for a in (x, y, z))
    lines = ["x,y,z"] + [f"{a!r},{b!r},{c!r}" for a, b, c in zip(x, y, z)]
    lines[row + 1] = f"{x[row]!r},{cell},{z[row]!r}" if cell == "five" else f"{x[row]!r},{y[row]!r},{cell}"
    data = tmp_path / "points.csv"
    data.write_text("\n".join(lines) + "\n")
    assert data.stat().st_size > 256_000 * 2  # the bad line past the sample in the second case
    code = main(["dem", "--data", str(data), "--cell", "0.05", "--out", str(tmp_path / "dem.tif")])
    err = capsys.readouterr().err
    assert code == 2 and err == f"bezsurf: error: {data}: {expected}" + (
        "; fix them, or pass --drop-nan (drop_nan=True) to leave those rows out\n" if cell == "nan" else "\n"), err
    with pytest.raises(Exception) as loaded:  # the same words as the in-memory reader's
        engine.load(data)
    assert expected in str(loaded.value)


def test_dem_reads_a_table_with_comment_and_blank_lines_as_engine_load_does(tmp_path):
    """``#`` starts a comment and blank lines are skipped, in every text reader: dem refused such
    a table ("could not convert string to float: '# strip 2'") that engine.load reads."""
    x, y, z = random_points(3000, seed=31)
    lines = [f"{a!r},{b!r},{c!r}" + ("  # checked" if k % 97 == 0 else "") for k, (a, b, c) in
             enumerate(zip(x.tolist(), y.tolist(), z.tolist()))]
    for k in range(0, 3000, 500):
        lines.insert(k, f"# strip {k // 500}" if k % 1000 else "")
    data = tmp_path / "strips.csv"
    data.write_text("# survey 2026\nx,y,z\n" + "\n".join(lines) + "\n")
    points = engine.load(data)
    assert len(points.x) == 3000
    out = tmp_path / "dem.npy"
    assert main(["dem", "--data", str(data), "--cell", "0.05", "--out", str(out), "--quiet"]) == 0
    dem = tiled.grid((points.x, points.y, points.z), cell=0.05)
    np.testing.assert_array_equal(np.load(out), dem.values)


def test_the_table_options_parse_every_number_as_engine_load_does():
    """Whatever pandas is installed, the options dem reads a text table with give each value
    the float Python (and engine.load) gives it: pandas 3.0's default parser read 40 % of
    17-digit values one unit in the last place off, and the tiled raster then differed from the
    global one."""
    import io

    import pandas as pd

    rng = np.random.default_rng(0)
    values = rng.random(20_000) * 10.0 ** rng.integers(-3, 7, 20_000)
    text = "\n".join(repr(v) for v in values.tolist())
    read = pd.read_csv(io.StringIO(text), header=None, dtype="float64", engine="c", **partition._exact_floats())
    np.testing.assert_array_equal(read[0].to_numpy(), values)
