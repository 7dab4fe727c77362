"""``bezsurf dem``: LAS/LAZ tiles and text files to GeoTIFF, Zarr, netCDF and .npy rasters."""

from __future__ import annotations

import numpy as np
import pytest

import engine
from tui.cli.main import main

laspy = pytest.importorskip("laspy")
pytest.importorskip("rioxarray")
from scale_data import write_las  # noqa: E402

CELL = 40.0


def survey(n: int = 2500, seed: int = 0):
    rng = np.random.default_rng(seed)
    x = 500000 + 1000 * rng.random(n)
    y = 5600000 + 1000 * rng.random(n)
    return x, y, 100 + 10 * np.sin(x / 100) + 5 * np.cos(y / 150)


def write_laz(path, x, y, z, epsg: int | None = 25832) -> None:
    write_las(path, x, y, z, offsets=(500000, 5600000, 0), epsg=epsg)


@pytest.fixture
def tiles(tmp_path):
    """Four LAZ files, one per quadrant, and the points as they read back (scaled to 1 mm)."""
    x, y, z = survey()
    folder = tmp_path / "tiles"
    folder.mkdir()
    for k, east in enumerate((x < 500500, x >= 500500)):
        for m, north in enumerate((y < 5600500, y >= 5600500)):
            keep = east & north
            write_laz(folder / f"t{k}{m}.laz", x[keep], y[keep], z[keep])
    parts = [laspy.read(p) for p in sorted(folder.glob("*.laz"))]
    points = [np.concatenate([np.asarray(getattr(p, a)) for p in parts]) for a in "xyz"]
    return folder, points


def run(capsys, *argv):
    code = main(["dem", *map(str, argv)])
    captured = capsys.readouterr()
    return code, captured.err


def test_a_directory_of_laz_tiles_becomes_a_geotiff_equal_to_the_global_surface(tiles, tmp_path, capsys):
    import rasterio

    folder, (x, y, z) = tiles
    out = tmp_path / "dem.tif"
    code, err = run(capsys, "--data", folder, "--cell", CELL, "--tile", 16, "--out", out)
    assert code == 0, err
    with rasterio.open(out) as raster:
        assert raster.crs.to_epsg() == 25832
        values = raster.read(1)
        a, _, xmin, _, e, ymax = raster.transform[:6]
    assert (a, e) == (CELL, -CELL)
    xs = xmin + (np.arange(values.shape[1]) + 0.5) * CELL
    ys = ymax - (np.arange(values.shape[0]) + 0.5) * CELL
    np.testing.assert_allclose([xmin, ymax], [x.min(), y.max()])
    reference = engine.reconstruct(x, y, z).grid(xs, ys)
    np.testing.assert_array_equal(np.isnan(values), np.isnan(reference))
    np.testing.assert_allclose(values, reference, rtol=1e-9)


@pytest.mark.parametrize("suffix", [".zarr", ".nc", ".npy"])
def test_text_data_to_each_format_carries_x_and_y(suffix, tmp_path, capsys):
    import xarray as xr

    x, y, z = survey(1500, seed=1)
    data = tmp_path / "points.csv"
    np.savetxt(data, np.column_stack([x, y, z]), delimiter=",", header="x,y,z", comments="")
    out = tmp_path / f"dem{suffix}"
    code, err = run(capsys, "--data", data, "--cell", CELL, "--tile", 16, "--crs", "EPSG:25832", "--out", out, "--quiet")
    assert code == 0, err
    if suffix == ".npy":  # it carries no CRS: said, not dropped in silence
        assert err.startswith("bezsurf: warning: --crs EPSG:25832 is not recorded: a .npy raster") and err.count("\n") == 1
    else:
        assert err == ""
    if suffix == ".zarr":
        dem = xr.open_zarr(out)["z"].load()
        assert dem.encoding["chunks"] == (16, 16)
    elif suffix == ".nc":
        dem = xr.open_dataset(out)["z"].load()
    else:
        xy = np.load(out.with_name("dem.xy.npz"))
        dem = xr.DataArray(np.load(out), dims=("y", "x"), coords={"y": xy["y"], "x": xy["x"]})
    x, y, z = (np.loadtxt(data, delimiter=",", skiprows=1)[:, k] for k in range(3))
    reference = engine.reconstruct(x, y, z).grid(dem.x.values, dem.y.values)
    np.testing.assert_allclose(dem.values, reference, rtol=1e-9)
    assert np.isclose(dem.x.values[0], x.min() + CELL / 2) and np.isclose(dem.y.values[0], y.max() - CELL / 2)


@pytest.mark.parametrize("suffix", [".tif", ".nc", ".zarr", ".npy"])
def test_text_data_without_a_crs_writes_every_format_with_none(suffix, tmp_path, capsys):
    import rasterio
    import xarray as xr

    x, y, z = survey(400, seed=2)
    data = tmp_path / "points.csv"
    np.savetxt(data, np.column_stack([x, y, z]), delimiter=",", header="x,y,z", comments="")
    out = tmp_path / f"dem{suffix}"
    code, err = run(capsys, "--data", data, "--cell", 100, "--out", out, "--quiet")
    assert code == 0, err  # a GeoTIFF once took attrs["crs"] == "" for a CRS: a traceback
    if suffix == ".tif":
        with rasterio.open(out) as raster:
            assert raster.crs is None and raster.shape == (10, 10)
            values = raster.read(1)
    elif suffix == ".npy":
        values = np.load(out)
    else:
        dem = (xr.open_zarr(out) if suffix == ".zarr" else xr.open_dataset(out))["z"].load()
        assert "crs" not in dem.attrs
        values = dem.values
    assert np.isfinite(values).any()


def test_files_with_different_crs_are_refused_before_any_work(tiles, tmp_path, capsys):
    folder, _ = tiles
    x, y, z = survey(50, seed=3)
    write_laz(folder / "other.laz", x, y, z, epsg=4326)
    out = tmp_path / "dem.tif"
    code, err = run(capsys, "--data", f"{folder}/*.laz", "--cell", CELL, "--out", out)
    assert code == 2
    assert "do not share one CRS" in err and err.count("\n") == 1
    assert not out.exists()


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--data", "nowhere/*.laz", "--cell", "1"], "no file matches"),
        (["--data", "missing.laz", "--cell", "1"], "no such file"),
        (["--data", "halton:50", "--function", "franke", "--cell", "0", ], "greater than 0"),
        (["--data", "halton:300", "--function", "franke", "--cell", "0.1", "--estimator", "multiquadric"],
         "cannot be tiled"),
        (["--data", "halton:50", "--function", "franke", "--cell", "0.1", "--bounds", "1,0,0,1"], "XMIN < XMAX"),
        # a cell mistaken by orders of magnitude: refused at once (it hung building 1.5e13 tasks)
        (["--data", "halton:50", "--function", "franke", "--cell", "1e-9"], "more than 1,048,576"),
        # the cluster's own workers run the tiles: --workers was ignored without a word
        (["--data", "halton:50", "--function", "franke", "--cell", "0.1", "--workers", "4", "--scheduler",
          "tcp://127.0.0.1:9"], "--workers 4 has no effect with --scheduler"),
    ],
)
def test_bad_input_is_one_line_and_exit_2_with_no_output(argv, message, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, err = run(capsys, *argv, "--out", "dem.tif")
    assert code == 2
    assert message in err and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def test_an_unknown_output_format_is_refused(tmp_path, capsys):
    code, err = run(capsys, "--data", "halton:50", "--function", "franke", "--cell", "0.1", "--out", tmp_path / "dem.png")
    assert code == 2 and "unknown raster format .png" in err


def test_an_unreachable_scheduler_is_one_line_and_exit_2(tmp_path, capsys):
    code, err = run(capsys, "--data", "halton:50", "--function", "franke", "--cell", "0.1",
                    "--scheduler", "tcp://127.0.0.1:9", "--out", tmp_path / "dem.tif")
    assert code == 2
    assert "cannot connect" in err and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def test_a_generated_set_with_a_function_gives_a_raster(tmp_path, capsys):
    out = tmp_path / "dem.npy"
    code, err = run(capsys, "--data", "halton:400", "--function", "franke", "--cell", "0.05", "--tile", 16, "--out", out)
    assert code == 0, err
    assert "400 points -> 20 x 20 raster in 4 tiles" in err
    assert np.load(out).shape == (20, 20)


def test_by_default_tiles_reading_their_own_files_run_on_worker_processes(tiles, tmp_path, capsys, monkeypatch):
    """Without --scheduler (and no scheduler in dask's configuration), LAZ input is computed on
    --workers processes, started for the input passes and again for the tiles, and the raster
    is the global one."""
    import dask

    from engine.tiled import local

    started = []
    real = local.processes

    def spy(workers=None):
        started.append(workers)
        return real(workers)

    monkeypatch.setattr(local, "processes", spy)
    folder, (x, y, z) = tiles
    out = tmp_path / "dem.npy"
    with dask.config.set(scheduler=None):  # the tests' synchronous default off: the command's own choice
        code, err = run(capsys, "--data", folder, "--cell", CELL, "--out", out, "--workers", 2, "--quiet")
    assert code == 0, err
    assert started == [2, 1]  # the input passes' workers, then fresh ones for the tiles (one tile: one)
    grid = np.load(tmp_path / "dem.xy.npz")
    reference = engine.reconstruct(x, y, z).grid(grid["x"], grid["y"])
    values = np.load(out)
    np.testing.assert_array_equal(np.isnan(values), np.isnan(reference))
    np.testing.assert_allclose(values, reference, rtol=1e-9, equal_nan=True)


def test_no_more_worker_processes_start_than_there_are_tasks(tiles, tmp_path, capsys, monkeypatch):
    import dask

    from engine.tiled import local

    started = []
    real = local.processes
    monkeypatch.setattr(local, "processes", lambda workers=None: started.append(workers) or real(workers))
    folder, _ = tiles
    with dask.config.set(scheduler=None):
        code, err = run(capsys, "--data", folder, "--cell", CELL, "--tile", 16, "--out", tmp_path / "dem.nc",
                        "--workers", 64, "--quiet")
    assert code == 0, err
    assert started == [4, 4]  # 4 files, then 4 tiles: it started 64 processes twice (25 s for 7)


def test_an_unreadable_file_met_in_a_worker_process_is_one_line_and_exit_2(tiles, tmp_path, capsys):
    """The reader's error crosses back from the worker process whole (DataFileError itself does
    not survive pickling) and is one line naming the file."""
    import dask

    folder, _ = tiles
    whole = (folder / "t00.laz").read_bytes()
    (folder / "t99.laz").write_bytes(whole[: len(whole) // 2])  # its header intact, its points cut short
    with dask.config.set(scheduler=None):
        code, err = run(capsys, "--data", folder, "--cell", CELL, "--out", tmp_path / "dem.tif", "--workers", 2)
    assert code == 2
    assert "t99.laz" in err and err.count("\n") == 1
    assert not (tmp_path / "dem.tif").exists()


@pytest.mark.parametrize("suffix", [".tif", ".zarr"])
def test_an_existing_raster_is_replaced_only_with_force_and_never_an_input(suffix, tmp_path, capsys):
    import xarray as xr

    out = tmp_path / f"dem{suffix}"
    if suffix == ".zarr":  # a directory: someone's data until --force says otherwise
        out.mkdir()
        (out / "precious").write_text("keep")
    else:
        out.write_bytes(b"precious")
    argv = ["--data", "halton:200", "--function", "franke", "--cell", 0.1, "--out", out, "--quiet"]
    code, err = run(capsys, *argv)
    assert code == 2 and "exists: add --force to replace it" in err and err.count("\n") == 1
    assert (out / "precious").read_text() == "keep" if suffix == ".zarr" else out.read_bytes() == b"precious"
    code, err = run(capsys, *argv, "--force")
    assert code == 0, err
    if suffix == ".zarr":
        assert not (out / "precious").exists() and xr.open_zarr(out)["z"].shape == (10, 10)
    points = tmp_path / "points.npy"
    np.save(points, np.column_stack(survey(300, seed=4)))
    before = points.read_bytes()
    code, err = run(capsys, "--data", points, "--cell", CELL, "--out", points, "--force")
    assert code == 2 and "is the input file" in err and points.read_bytes() == before


def test_bounds_that_start_with_a_minus_sign_are_read_as_bounds(tmp_path, capsys):
    import xarray as xr

    out = tmp_path / "dem.nc"
    code, err = run(capsys, "--data", "halton:100", "--function", "franke", "--cell", 0.25,
                    "--bounds", "-1,-0.5,2,1.5", "--out", out, "--quiet")
    assert code == 0, err  # was "argument --bounds: expected one argument"
    dem = xr.open_dataset(out)["z"].load()
    assert dem.shape == (8, 12) and np.isclose(float(dem.x[0]), -0.875) and np.isclose(float(dem.y[0]), 1.375)


@pytest.mark.parametrize("extra, warned", [(["--bounds", "5,5,6,6"], True), (["--cell", "10"], True),
                                           (["--bounds", "0.5,0.5,3,3"], False), ([], False)])
def test_a_raster_wholly_outside_the_points_is_written_with_a_warning(extra, warned, tmp_path, capsys):
    import xarray as xr

    argv = ["--data", "halton:50", "--function", "franke", "--cell", "0.1", "--out", tmp_path / "dem.nc", "--quiet"]
    code, err = run(capsys, *argv, *extra)
    assert code == 0
    assert (err == "bezsurf: warning: every node of the raster lies outside the points' extent, so every value is NaN "
                   "(check --bounds and --cell)\n") if warned else err == ""
    values = xr.open_dataset(tmp_path / "dem.nc")["z"].values
    assert np.isnan(values).all() == warned


def test_a_worker_process_that_dies_is_one_line_and_exit_2(tiles, tmp_path, capsys, monkeypatch):
    import dask

    from engine.tiled import sources
    from scale_data import killed_reader

    # every file read kills its worker process (SIGKILL), as the OOM killer would
    monkeypatch.setattr(sources, "FileReader", lambda columns=None, drop_nan=False: killed_reader)
    folder, _ = tiles
    out = tmp_path / "dem.tif"
    with dask.config.set(scheduler=None):
        code, err = run(capsys, "--data", folder, "--cell", CELL, "--out", out, "--workers", 2, "--quiet")
    assert code == 2  # was a 25-line BrokenProcessPool traceback, exit 1
    assert "a worker process died" in err and f"{out} was not written" in err and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == [folder]
