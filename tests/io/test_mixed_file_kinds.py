"""Several files read together (``bezsurf dem --data 'tiles/*'``): a text file beside LAS files
that carry a CRS has none of its own, so it is refused unless ``--crs`` says which it is in
(docs/scale.md: files without a CRS, mixed with files that have one, are refused)."""

from __future__ import annotations

import numpy as np
import pytest

from tui.cli.main import main

laspy = pytest.importorskip("laspy")
pytest.importorskip("pyproj")
pytest.importorskip("rasterio")


@pytest.fixture
def mixed(tmp_path):
    """tiles/a.las (EPSG:25832 in its header) and tiles/b.csv (the other half, UTM as well)."""
    from pyproj import CRS

    rng = np.random.default_rng(1)
    x, y = 500000 + 1000 * rng.random(300), 5200000 + 1000 * rng.random(300)
    west = x < 500500
    folder = tmp_path / "tiles"
    folder.mkdir()
    header = laspy.LasHeader(point_format=3, version="1.4")
    header.scales, header.offsets = [0.01] * 3, [500000, 5200000, 0]
    header.add_crs(CRS.from_epsg(25832))
    las = laspy.LasData(header)
    las.x, las.y, las.z = x[west], y[west], np.sin(x[west] / 50)
    las.write(folder / "a.las")
    np.savetxt(folder / "b.csv", np.c_[x[~west], y[~west], np.sin(x[~west] / 50)], delimiter=",",
               header="x,y,z", comments="")
    return folder


def test_a_csv_beside_las_files_with_a_crs_is_refused_naming_both(mixed, tmp_path, capsys):
    out = tmp_path / "dem.tif"
    code = main(["dem", "--data", str(mixed / "*"), "--cell", "50", "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    # it was accepted in silence, the CSV's points taken to be in a.las's CRS
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err
    assert "a.las: EPSG:25832" in err and "b.csv: no CRS" in err and "give --crs" in err
    assert not out.exists()


def test_the_mix_is_read_once_crs_says_which_crs_the_csv_is_in(mixed, tmp_path, capsys):
    import rasterio

    out = tmp_path / "dem.tif"
    code = main(["dem", "--data", str(mixed), "--cell", "50", "--crs", "EPSG:25832", "--out", str(out), "--quiet"])
    assert code == 0 and capsys.readouterr().err == ""
    with rasterio.open(out) as raster:
        assert raster.crs.to_epsg() == 25832 and np.isfinite(raster.read(1)).any()


def test_text_files_alone_need_no_crs(mixed, tmp_path, capsys):
    (mixed / "a.las").unlink()
    out = tmp_path / "dem.npy"
    code = main(["dem", "--data", str(mixed), "--cell", "50", "--out", str(out), "--quiet"])
    assert code == 0 and capsys.readouterr().err == "" and np.isfinite(np.load(out)).any()
