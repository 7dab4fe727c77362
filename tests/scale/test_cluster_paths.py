"""On a cluster the workers run in directories of their own: relative paths given to ``dem`` or
``engine.tiled.grid`` still name the same files (a real LocalCluster whose worker changed directory)."""

from __future__ import annotations

import os

import numpy as np
import pytest

import engine.tiled as tiled
from tui.cli.main import main

distributed = pytest.importorskip("distributed")


@pytest.fixture
def cluster_elsewhere(tmp_path):
    """A one-process cluster whose worker runs in another directory, and this test in ``tmp_path``."""
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None, scheduler_kwargs={"dashboard_address": ":0"},
                                  silence_logs=50) as cluster, distributed.Client(cluster) as client:
        client.run(os.chdir, str(elsewhere))
        yield cluster, client, elsewhere


@pytest.mark.slow
def test_relative_paths_reach_workers_that_run_elsewhere(cluster_elsewhere, tmp_path, capsys, monkeypatch):
    cluster, client, elsewhere = cluster_elsewhere
    monkeypatch.chdir(tmp_path)
    rng = np.random.default_rng(0)
    x, y = rng.random((2, 400))
    np.savetxt("points.csv", np.column_stack([x, y, x + y]), delimiter=",", header="x,y,z", comments="")
    # the scratch blocks (beside --out) and the table were opened relative to the worker's directory:
    # "./bezsurf-blocks-.../raw-0.npy: No such file or directory"
    code = main(["dem", "--data", "points.csv", "--cell", "0.1", "--out", "dem.nc", "--scheduler",
                 cluster.scheduler_address, "--quiet"])
    assert code == 0, capsys.readouterr().err
    assert os.listdir(elsewhere) == []
    dem = tiled.grid("points.csv", cell=0.1, client=client)
    assert np.isfinite(dem.values).any()


def test_the_progress_bar_on_a_cluster_is_drawn_on_stderr_not_stdout(tmp_path, capsys, monkeypatch):
    import sys

    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None,
                                  scheduler_kwargs={"dashboard_address": ":0"}, silence_logs=50) as cluster:
        monkeypatch.setattr(sys.stderr, "isatty", lambda: True)  # a terminal: the bar is shown
        code = main(["dem", "--data", "halton:200", "--function", "franke", "--cell", "0.05",
                     "--out", str(tmp_path / "dem.nc"), "--scheduler", cluster.scheduler_address])
        captured = capsys.readouterr()
    assert code == 0, captured.err
    assert captured.out == ""  # distributed's bar went to stdout: escape codes in a log of the output
    assert "100% Completed" in captured.err
