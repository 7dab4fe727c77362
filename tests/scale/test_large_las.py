"""One LAS/LAZ file holding more points than :data:`engine.tiled.ranges.CHUNK_POINTS`: read in
ranges of points, never whole, by every pass; the raster that of the global surface and of the
file read whole; damaged or changing files refused in one line naming the file."""

from __future__ import annotations

import numpy as np
import pytest

import engine
import engine.tiled as tiled
from engine.tiled import partition, ranges
from engine.tiled.partition import BlockSource
from engine.tiled.sources import FileSource
from scale_data import FILE_CELL, FILE_CHUNK, FILE_POINTS, check_read_in_ranges, dem_on_a_cluster, terrain, write_las
from test_tiled_exact import assert_same_raster

laspy = pytest.importorskip("laspy")

POINTS, CHUNK, CELL = FILE_POINTS, FILE_CHUNK, FILE_CELL


def lazrs_or_skip(suffix: str) -> None:
    if suffix == ".laz" and not laspy.LazBackend.detect_available():
        pytest.skip("no LAZ backend (pip install 'laspy[lazrs]')")


@pytest.fixture
def survey(tmp_path, request):
    """One file of 30 000 points over 100 × 100 m (LAS or LAZ by the test's ``suffix``), and
    the points as they read back (scaled to 1 mm)."""
    suffix = getattr(request, "param", ".las")
    lazrs_or_skip(suffix)
    rng = np.random.default_rng(5)
    x, y = rng.random((2, POINTS)) * 100
    path = tmp_path / f"survey{suffix}"
    write_las(path, x, y, terrain(x / 30, y / 30))
    back = laspy.read(path)
    return path, tuple(np.asarray(getattr(back, a)) for a in "xyz")


def largest_read(monkeypatch) -> list[int]:
    """Record the points every laspy read returns (``laspy.read`` reads through it too)."""
    sizes: list[int] = []
    real = laspy.LasReader.read_points

    def recorded(self, n):
        points = real(self, n)
        sizes.append(len(points))
        return points

    monkeypatch.setattr(laspy.LasReader, "read_points", recorded)
    return sizes


@pytest.mark.parametrize("survey", [".las", ".laz"], indirect=True)
def test_a_large_file_read_in_ranges_gives_the_global_raster_and_that_of_the_file_read_whole(survey, chunk,
                                                                                              monkeypatch):
    path, points = survey
    check_read_in_ranges(path, points, monkeypatch, CELL)


def test_no_read_of_a_large_file_returns_more_points_than_a_chunk(survey, chunk, monkeypatch):
    path, _ = survey
    sizes = largest_read(monkeypatch)
    dem = tiled.grid(str(path), cell=CELL, tile=16).values
    assert np.isfinite(dem).sum() > 0.9 * dem.size
    assert sum(sizes) == POINTS  # each point decoded once: the first pass keeps the floats
    assert max(sizes) <= chunk  # read whole, it was one read of 30 000


def test_a_set_of_small_files_is_still_read_file_by_file(tmp_path, chunk, monkeypatch):
    rng = np.random.default_rng(6)
    x, y = rng.random((2, 2 * CHUNK)) * 100
    first = np.arange(2 * CHUNK) < CHUNK
    for k, keep in enumerate((first, ~first)):  # a chunk's 4 000 points each: not more than a chunk
        write_las(tmp_path / f"t{k}.las", x[keep], y[keep], terrain(x[keep] / 30, y[keep] / 30))
    prepared = tiled.prepare(str(tmp_path), cell=CELL, tile=16)
    assert isinstance(prepared.source, FileSource)


def test_a_large_file_keeps_its_crs_and_columns_through_bezsurf_dem(tmp_path, chunk, capsys):
    """The command's own scheduler (the passes on threads, the tiles on worker processes), a
    GeoTIFF in the file's CRS, and ``--columns`` choosing another dimension for z."""
    pytest.importorskip("pyproj")
    rasterio = pytest.importorskip("rasterio")
    import dask

    from tui.cli.main import main

    rng = np.random.default_rng(7)
    x = 500000 + 100 * rng.random(6 * CHUNK)
    y = 5600000 + 100 * rng.random(6 * CHUNK)
    path = tmp_path / "survey.las"
    header = laspy.LasHeader(point_format=3, version="1.4")
    header.scales, header.offsets = [0.001] * 3, [500000, 5600000, 0]
    from pyproj import CRS

    header.add_crs(CRS.from_epsg(25832))
    data = laspy.LasData(header)
    data.x, data.y, data.z = x, y, np.zeros_like(x)
    data.intensity = (1000 * (1 + np.sin(x / 10) * np.cos(y / 15))).astype(np.uint16)
    data.write(path)
    out = tmp_path / "dem.tif"
    with dask.config.set(scheduler=None):
        code = main(["dem", "--data", str(path), "--columns", "x,y,intensity", "--cell", str(CELL), "--tile", "16",
                     "--out", str(out), "--workers", "2", "--quiet"])
    assert code == 0, capsys.readouterr().err
    with rasterio.open(out) as raster:
        assert raster.crs.to_epsg() == 25832
        values = raster.read(1)
        a, _, xmin, _, e, ymax = raster.transform[:6]
    back = laspy.read(path)
    xs = xmin + (np.arange(values.shape[1]) + 0.5) * CELL
    ys = ymax - (np.arange(values.shape[0]) + 0.5) * CELL
    reference = engine.reconstruct(np.asarray(back.x), np.asarray(back.y),
                                   np.asarray(back.intensity, dtype=float)).grid(xs, ys)
    assert_same_raster(values, reference)


def test_nan_in_a_chosen_dimension_is_refused_or_left_out_as_for_a_file_read_whole(survey, chunk, monkeypatch):
    path, _ = survey
    data = laspy.read(path)
    times = np.arange(POINTS, dtype=float)
    times[[10, 20_000]] = np.nan
    data.gps_time = times
    data.write(path)
    # as engine.load says it of the file read whole: how many, and the first of them
    with pytest.raises(ValueError, match=r"survey\.las: 2 points with NaN, missing or infinite values \(points 10, "
                                         r"20000\); fix them, or pass --drop-nan"):
        tiled.prepare(tiled.sources.file_source([str(path)], tiled.sources.FileReader("x,y,gps_time")), cell=CELL)
    chunked = tiled.prepare(tiled.sources.file_source([str(path)], tiled.sources.FileReader("x,y,gps_time", True)),
                            cell=CELL, tile=16)
    assert isinstance(chunked.source, BlockSource) and chunked.facts.count == POINTS - 2
    monkeypatch.setattr(ranges, "CHUNK_POINTS", 10 * POINTS)
    whole = tiled.prepare(tiled.sources.file_source([str(path)], tiled.sources.FileReader("x,y,gps_time", True)),
                          cell=CELL, tile=16)
    assert_same_raster(tiled.as_dataarray(chunked).values, tiled.as_dataarray(whole).values)


@pytest.mark.parametrize("survey", [".las", ".laz"], indirect=True)
def test_a_truncated_large_file_is_one_line_and_exit_2_naming_it(survey, chunk, tmp_path, capsys):
    from tui.cli.main import main

    path, _ = survey
    whole = path.read_bytes()
    path.write_bytes(whole[: len(whole) * 2 // 3])  # the header intact, the points cut short
    code = main(["dem", "--data", str(path), "--cell", str(CELL), "--out", str(tmp_path / "dem.tif")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and path.name in err, err
    if path.suffix == ".las":  # its length says how many points it holds
        assert f"truncated: the header says {POINTS} points but the file holds" in err
    else:
        assert "damaged or cut short" in err or "laspy could not read it" in err
    assert not (tmp_path / "dem.tif").exists()


def test_a_large_file_that_grows_during_the_first_pass_is_refused(survey, chunk, monkeypatch):
    path, _ = survey
    real = partition.first_pass_kept

    def appending(*args):  # a copy still in progress: more bytes arrive while the pass reads
        summary = real(*args)
        with open(path, "ab") as handle:
            handle.write(b"\0" * 8)
        return summary

    monkeypatch.setattr(partition, "first_pass_kept", appending)
    with pytest.raises(ValueError, match=r"survey\.las: changed since this run first read it"):
        tiled.prepare(str(path), cell=CELL, tile=16)


def test_on_a_cluster_without_scratch_a_large_file_is_read_whole_by_the_tasks(survey, chunk):
    """Blocks in this machine's temporary directory would be out of other machines' reach."""
    path, _ = survey
    source = tiled.sources.file_source([str(path)])
    assert ranges.chunked(source, None, cluster=True) is source
    assert ranges.chunked(source, str(path.parent), cluster=True) is not source


def test_an_empty_file_beside_a_large_one_is_left_out_with_a_warning(survey, chunk):
    path, (x, y, z) = survey
    write_las(path.parent / "water.las", np.zeros(0), np.zeros(0), np.zeros(0))
    with pytest.warns(tiled.EmptyFilesWarning, match=r"left out 1 of the 2 files, which hold no points: .*water\.las"):
        prepared = tiled.prepare(str(path.parent), cell=CELL, tile=16)
    assert isinstance(prepared.source, BlockSource) and prepared.facts.count == POINTS


def test_bezsurf_dem_on_a_cluster_cuts_a_large_file_into_blocks_beside_the_output(survey, chunk, tmp_path,
                                                                                   monkeypatch, capsys):
    """With --scheduler the blocks go beside --out (storage the workers are told to share), so
    no task reads the whole file; before, dem gave no scratch and every task read all of it."""
    path, (x, y, z) = survey
    sizes = largest_read(monkeypatch)
    out = tmp_path / "dem.nc"
    code = dem_on_a_cluster(["--data", str(path), "--cell", str(CELL), "--tile", "16", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    assert sizes and max(sizes) <= chunk and sum(sizes) == POINTS
    import gc

    gc.collect()  # the blocks go with the prepared source
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dem.nc", "survey.las"]
    import xarray

    with xarray.open_dataarray(out) as dem:
        assert_same_raster(dem.values, engine.reconstruct(x, y, z).grid(dem.x.values, dem.y.values))
