"""``bezsurf dem`` and the CRS of LAS/LAZ tiles: files without one, and ``--crs`` against theirs."""

from __future__ import annotations

import numpy as np
import pytest

from tui.cli.main import main

laspy = pytest.importorskip("laspy")
rasterio = pytest.importorskip("rasterio")
from scale_data import write_las as _write_las  # noqa: E402


def write_las(path, x, y, z, epsg) -> None:
    _write_las(path, x, y, z, scale=0.01, offsets=(500000, 5200000, 0), epsg=epsg)


@pytest.fixture
def survey(tmp_path):
    """Two tiles, the first with EPSG:25832 in its header, the second's CRS given by ``epsg``."""

    def make(epsg):
        rng = np.random.default_rng(1)
        x, y = 500000 + 1000 * rng.random(600), 5200000 + 1000 * rng.random(600)
        folder = tmp_path / f"tiles-{epsg}"
        folder.mkdir()
        write_las(folder / "a.las", x[x < 500500], y[x < 500500], np.sin(x[x < 500500] / 50), 25832)
        write_las(folder / "b.las", x[x >= 500500], y[x >= 500500], np.sin(x[x >= 500500] / 50), epsg)
        return folder

    return make


def run(capsys, *argv):
    code = main(["dem", *map(str, argv)])
    return code, capsys.readouterr().err


def test_a_tile_without_a_crs_is_taken_to_be_in_the_one_crs_given(survey, tmp_path, capsys):
    folder = survey(None)
    out = tmp_path / "dem.tif"
    code, err = run(capsys, "--data", folder, "--cell", 50, "--out", out, "--quiet")
    assert code == 2 and "b.las: no CRS" in err and "give --crs" in err and err.count("\n") == 1
    assert not out.exists()
    # it was refused even then, with "reproject them to one CRS first"
    code, err = run(capsys, "--data", folder, "--cell", 50, "--crs", "EPSG:25832", "--out", out, "--quiet")
    assert code == 0 and err == ""
    with rasterio.open(out) as raster:
        assert raster.crs.to_epsg() == 25832 and np.isfinite(raster.read(1)).any()


def test_a_crs_other_than_the_files_labels_the_raster_with_a_warning(survey, tmp_path, capsys):
    folder = survey(25832)
    out = tmp_path / "dem.tif"
    code, err = run(capsys, "--data", folder, "--cell", 50, "--crs", "EPSG:4326", "--out", out, "--quiet")
    assert code == 0  # UTM metres were labelled as degrees in silence
    assert err == ("bezsurf: warning: --crs EPSG:4326 replaces the files' CRS (EPSG:25832) in the raster's label; "
                   "the points are not reprojected\n")
    with rasterio.open(out) as raster:
        assert raster.crs.to_epsg() == 4326
    code, err = run(capsys, "--data", folder, "--cell", 50, "--crs", "EPSG:25832", "--out", out, "--quiet", "--force")
    assert code == 0 and err == ""  # the same CRS: nothing to say


def test_tiles_of_two_crs_are_still_refused_whatever_crs_is_given(survey, tmp_path, capsys):
    folder = survey(32632)
    code, err = run(capsys, "--data", folder, "--cell", 50, "--crs", "EPSG:25832", "--out", tmp_path / "dem.tif")
    assert code == 2 and "do not share one CRS" in err and "reproject them" in err and err.count("\n") == 1
