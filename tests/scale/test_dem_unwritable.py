"""An output in a directory that takes no new file (/proc here; a read-only file system, /sys)
is refused before any work, naming --out: the raster was computed whole and then refused, and
for a .zarr the message named the temporary directory ('/sys/.x.zarr.tmp-HOST-PID-….zarr:
Operation not permitted'), not the target."""

from __future__ import annotations

import os

import numpy as np
import pytest

from tui.cli.main import main


def unwritable_directory() -> str:
    try:
        with open("/proc/bezsurf-probe", "w"):
            pass
    except OSError:
        return "/proc"
    os.remove("/proc/bezsurf-probe")
    pytest.skip("no directory here refuses new files")


def points_never_read(tmp_path, monkeypatch, checked: str):
    """A small CSV of points for ``dem``, and the tiled engine's ``prepare`` made to fail the
    test if it runs: ``checked`` must be refused before any point is read."""
    import engine.tiled as tiled

    def no_work(*args, **kwargs):
        raise AssertionError(f"the points were read before {checked} was checked")

    monkeypatch.setattr(tiled, "prepare", no_work)
    data = tmp_path / "points.csv"
    rng = np.random.default_rng(0)
    np.savetxt(data, np.column_stack([*rng.random((2, 50)), rng.random(50)]), delimiter=",", header="x,y,z", comments="")
    return data


@pytest.mark.parametrize("suffix", [".tif", ".zarr", ".npy", ".nc"])
def test_an_output_where_no_file_can_be_made_is_refused_before_any_work(tmp_path, capsys, monkeypatch, suffix):
    data = points_never_read(tmp_path, monkeypatch, "the output")
    target = f"{unwritable_directory()}/dem{suffix}"
    code = main(["dem", "--data", str(data), "--cell", "0.1", "--out", target, "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith(f"bezsurf: error: --out {target}: cannot write in /proc: "), err
    assert len(err.strip().splitlines()) == 1 and ".tmp-" not in err


def test_a_scratch_directory_where_no_file_can_be_made_is_refused_before_any_work(tmp_path, capsys, monkeypatch):
    """--scratch, where a table's blocks go, was first written after a whole pass over the points
    (Parquet) and its error named a temporary directory ('/proc/bezsurf-blocks-HOST-PID-…: No such
    file or directory'), not the option."""
    data = points_never_read(tmp_path, monkeypatch, "--scratch")
    scratch = unwritable_directory()
    code = main(["dem", "--data", str(data), "--cell", "0.1", "--out", str(tmp_path / "dem.npy"), "--scratch", scratch,
                 "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith(f"bezsurf: error: --scratch {scratch}: cannot write in {scratch}: "), err
    assert len(err.strip().splitlines()) == 1 and "bezsurf-blocks" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["points.csv"]
