"""``bezsurf dem`` at the edges of its options: rasters of one row or column, cells too small to
count, rasters too large for memory."""

from __future__ import annotations

import numpy as np
import pytest

from tui.cli.main import main

pytest.importorskip("rioxarray")


def run(capsys, *argv):
    code = main(["dem", *map(str, argv)])
    return code, capsys.readouterr().err


@pytest.mark.parametrize("bounds, shape", [("0,0.2,1,0.6", (1, 2)), ("0.2,0,0.6,1", (2, 1)), ("0.2,0.2,0.6,0.6", (1, 1))])
def test_a_geotiff_of_one_row_or_one_column_carries_its_cell_and_origin(bounds, shape, tmp_path, capsys):
    import rasterio

    out = tmp_path / "dem.tif"
    code, err = run(capsys, "--data", "halton:200", "--function", "franke", "--cell", 0.5, "--bounds", bounds,
                    "--out", out, "--quiet")
    assert code == 0, err
    assert err == ""  # rioxarray warned "The given matrix is equal to Affine.identity"
    xmin, _, _, ymax = (float(b) for b in bounds.split(","))
    with rasterio.open(out) as raster:
        assert raster.shape == shape
        # it was the identity (origin 0, 0, pixels 1 × 1): one node says nothing of the spacing
        assert tuple(raster.transform)[:6] == (0.5, 0.0, xmin, 0.0, -0.5, ymax)
        assert np.isfinite(raster.read(1)).all()


def test_the_transform_of_a_geotiff_is_its_cell_and_bounds_exactly(tmp_path, capsys):
    import rasterio

    out = tmp_path / "dem.tif"
    code, err = run(capsys, "--data", "halton:200", "--function", "franke", "--cell", 0.1,
                    "--bounds", "1e12,1e12,1e12+1,1e12+1".replace("1e12+1", repr(1e12 + 1)), "--out", out, "--quiet")
    assert code == 0, err
    with rasterio.open(out) as raster:
        assert tuple(raster.transform)[:6] == (0.1, 0.0, 1e12, 0.0, -0.1, 1e12 + 1)


@pytest.mark.parametrize("cell", ["1e-300", "5e-324"])
def test_a_cell_too_small_to_count_its_nodes_is_one_line_and_exit_2(cell, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, err = run(capsys, "--data", "halton:50", "--function", "franke", "--cell", cell, "--out", "dem.tif")
    assert code == 2  # was an OverflowError traceback, exit 1
    assert "more than 1,048,576" in err and err.count("\n") == 1 and len(err) < 400
    assert list(tmp_path.iterdir()) == []


def test_a_raster_larger_than_free_memory_is_refused_before_any_tile(tmp_path, capsys, monkeypatch):
    import engine.tiled

    def never(*args, **kwargs):
        raise AssertionError("the tiles were built")

    monkeypatch.setattr(engine.tiled, "as_dataarray", never)
    monkeypatch.chdir(tmp_path)
    # 10¹² nodes (8 TB) in 15 259 tiles of 8192²: it ran silently until killed
    code, err = run(capsys, "--data", "halton:50", "--function", "franke", "--cell", "1e-6", "--tile", 8192,
                    "--out", "dem.tif", "--quiet")
    assert code == 2
    # written by the tiles' tasks, not held: it is the disk's room that is short
    assert "GiB on disk (its spool and the output)" in err and "B is free in ." in err and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def test_a_raster_gathered_from_a_cluster_larger_than_free_memory_is_refused(tmp_path):
    """From a cluster the tiles come back to this process (its workers may not see --out): there
    the memory is what is short, and .zarr is the way out."""
    from engine.tiled.plan import Layout
    from tui.cli.dem import _check_fits

    layout = Layout.make((0, 0, 1, 1), 1e-6, 8192)
    with pytest.raises(ValueError, match="GiB of memory is free.*zarr"):
        _check_fits(layout, ".tif", True, tmp_path / "dem.tif", cluster=True)
    _check_fits(layout, ".zarr", True, tmp_path / "dem.zarr", cluster=True)  # chunk by chunk: never refused


def test_a_raster_larger_than_free_memory_but_not_disk_is_written_on_this_machine(tmp_path, monkeypatch):
    """On this machine a raster need not fit in memory (the tasks write it): only the disk is asked."""
    import os

    from engine.tiled.plan import Layout
    from tui.cli.dem import _check_fits

    monkeypatch.setattr(os, "sysconf", lambda name: 1 if name == "SC_AVPHYS_PAGES" else 4096)  # 4 kB free
    _check_fits(Layout.make((0, 0, 1, 1), 1e-3, 256), ".tif", False, tmp_path / "dem.tif", cluster=False)
    with pytest.raises(ValueError, match="free memory|of memory is free"):
        _check_fits(Layout.make((0, 0, 1, 1), 1e-3, 256), ".tif", False, tmp_path / "dem.tif", cluster=True)


def test_a_big_raster_needs_force_and_zarr_is_not_held_in_memory(tmp_path, capsys, monkeypatch):
    from tui.cli import data_commands

    monkeypatch.setattr(data_commands, "BIG_BYTES", 1000)  # a 20 × 20 raster is "big" (6.4 kB)
    argv = ["--data", "halton:200", "--function", "franke", "--cell", 0.05, "--quiet"]
    code, err = run(capsys, *argv, "--out", tmp_path / "dem.nc")
    assert code == 2 and "add --force" in err and err.count("\n") == 1
    assert not (tmp_path / "dem.nc").exists()
    code, err = run(capsys, *argv, "--out", tmp_path / "dem.nc", "--force")
    assert code == 0, err
    code, err = run(capsys, *argv, "--out", tmp_path / "dem.zarr")  # written tile by tile
    assert code == 0, err


def test_an_output_among_the_files_of_a_glob_or_directory_is_refused_even_with_force(tmp_path, capsys):
    rng = np.random.default_rng(1)
    folder = tmp_path / "points"
    folder.mkdir()
    for k in range(2):
        x, y = rng.random((2, 200))
        np.save(folder / f"p{k}.npy", np.column_stack([x + k, y, x + y]))
    before = (folder / "p0.npy").read_bytes()
    for data in (f"{folder}/*.npy", folder):
        code, err = run(capsys, "--data", data, "--cell", 0.1, "--out", folder / "p0.npy", "--force", "--quiet")
        assert code == 2  # the glob's first file was replaced by the raster
        assert "is one of the input files of --data" in err and err.count("\n") == 1
        assert (folder / "p0.npy").read_bytes() == before


def test_the_coordinates_beside_a_npy_raster_replace_a_file_only_with_force_and_never_an_input(tmp_path, capsys):
    argv = ["--data", "halton:100", "--function", "franke", "--cell", 0.1, "--out", tmp_path / "dem.npy", "--quiet"]
    sidecar = tmp_path / "dem.xy.npz"
    sidecar.write_bytes(b"precious")
    code, err = run(capsys, *argv)
    assert code == 2 and "dem.xy.npz, which exists: add --force" in err and err.count("\n") == 1
    assert sidecar.read_bytes() == b"precious" and not (tmp_path / "dem.npy").exists()
    code, err = run(capsys, *argv, "--force")
    assert code == 0, err
    assert set(np.load(sidecar)) == {"x", "y"}
    # the data itself in FILE.xy.npz: silently replaced by the raster's coordinates, even without --force
    rng = np.random.default_rng(2)
    x, y = rng.random((2, 200))
    data = tmp_path / "survey.xy.npz"
    np.savez(data, x=x, y=y, z=x + y)
    before = data.read_bytes()
    code, err = run(capsys, "--data", data, "--cell", 0.1, "--out", tmp_path / "survey.npy", "--force", "--quiet")
    assert code == 2 and "is one of the input files" in err and data.read_bytes() == before


def test_a_raster_written_into_a_directory_of_tables_is_not_read_as_data_next_time(tmp_path, capsys):
    rng = np.random.default_rng(3)
    folder = tmp_path / "survey"
    folder.mkdir()
    for k in range(2):
        x, y = rng.random((2, 300))
        np.savetxt(folder / f"part{k}.csv", np.column_stack([x + k, y, x + y]), delimiter=",", header="x,y,z",
                   comments="")
    argv = ["--data", folder, "--cell", 0.1, "--quiet", "--force"]
    for out in ("dem.tif", "dem.nc", "dem.npy"):
        code, err = run(capsys, *argv, "--out", folder / out)
        assert code == 0, err
    (folder / "dem.tif.aux.xml").write_text("<PAMDataset/>")  # what gdalinfo -stats leaves beside it
    # the second run read dem.tif as a table: "this is a binary file, not delimited text"
    code, err = run(capsys, *argv, "--out", folder / "dem.tif")
    assert code == 0, err


@pytest.mark.parametrize("bounds", [None, "0,0,1,1"])
def test_the_raster_is_checked_against_the_room_for_it_once(bounds, tmp_path, capsys, monkeypatch):
    """With --bounds the raster's size is known before any point is read, and it was checked then
    and again, the same layout, after the passes over the points; now once, either way."""
    import tui.cli.dem as dem

    checked = []
    real = dem._check_fits
    monkeypatch.setattr(dem, "_check_fits", lambda layout, *rest: checked.append((layout.nx, layout.ny)) or
                        real(layout, *rest))
    out = tmp_path / "dem.npy"
    code, err = run(capsys, "--data", "halton:200", "--function", "franke", "--cell", 0.1, "--out", out, "--quiet",
                    *(["--bounds", bounds] if bounds else []))
    assert code == 0, err
    assert checked == [np.load(out).shape[::-1]]
