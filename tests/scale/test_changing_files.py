"""Files that change while a tiled run reads them: refused naming the file, never a raster mixed
of global facts from one version and points from another."""

from __future__ import annotations

import numpy as np
import pytest

import engine.tiled as tiled
from engine.tiled.sources import FileReader, file_source
from scale_data import write_las

laspy = pytest.importorskip("laspy")


@pytest.fixture
def survey(tmp_path):
    rng = np.random.default_rng(3)
    x, y = rng.random((2, 1200)) * 100
    z = np.sin(x / 10) + y / 10
    folder = tmp_path / "survey"
    folder.mkdir()
    for name, keep in (("a.las", x < 50), ("b.las", x >= 50)):
        write_las(folder / name, x[keep], y[keep], z[keep])
    return folder, rng


def test_a_file_replaced_after_the_summary_pass_is_refused_by_the_tiles(survey):
    folder, rng = survey
    prepared = tiled.prepare(str(folder), cell=2, tile=16)
    # the copy of b.las completes (or someone rewrites it) while the run goes on
    x, y = rng.random((2, 1500)) * 50 + 50
    write_las(folder / "b.las", x, y, np.zeros(1500))
    # it computed a raster of the old facts and the new points, the surface of neither
    with pytest.raises(ValueError, match=r"b\.las: changed since this run first read it"):
        tiled.as_dataarray(prepared).compute()


class GrowingReader(FileReader):
    """Reads the file, then appends to it, as a copy still in progress would."""

    def __call__(self, path):
        points = super().__call__(path)
        with open(path, "ab") as handle:
            handle.write(b"\0" * 8)
        return points


def test_a_file_that_grows_while_the_summary_reads_it_is_refused(survey):
    folder, _ = survey
    source = file_source(sorted(str(p) for p in folder.iterdir()), GrowingReader())
    with pytest.raises(ValueError, match=r"[ab]\.las: changed while it was being read"):
        tiled.prepare(source, cell=2, tile=16)


def test_files_left_alone_give_the_raster_as_before(survey):
    folder, _ = survey
    dem = tiled.grid(str(folder), cell=2, tile=16)
    assert np.isfinite(dem.values).sum() > 0.9 * dem.size


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_a_table_that_changes_during_its_first_pass_is_refused(suffix, tmp_path, monkeypatch):
    from engine.tiled import partition

    rng = np.random.default_rng(4)
    x, y = rng.random((2, 600))
    path = tmp_path / f"points{suffix}"
    if suffix == ".csv":
        np.savetxt(path, np.column_stack([x, y, x + y]), delimiter=",", header="x,y,z", comments="")
    else:
        pq = pytest.importorskip("pyarrow.parquet")
        import pyarrow as pa

        pq.write_table(pa.table({"x": x, "y": y, "z": x + y}), path)
    first_pass = partition.first_pass if suffix == ".parquet" else partition.first_pass_text

    def appending(*args):  # a copy still in progress: more rows arrive while the pass reads
        summary = first_pass(*args)
        with open(path, "ab") as handle:
            handle.write(b"0.5,0.5,1\n" if suffix == ".csv" else b"\0")
        return summary

    monkeypatch.setattr(partition, "first_pass" if suffix == ".parquet" else "first_pass_text", appending)
    with pytest.raises(ValueError, match=rf"points\{suffix}: changed since this run first read it"):
        tiled.prepare(str(path), cell=0.1, tile=16)
