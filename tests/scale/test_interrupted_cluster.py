"""Ctrl-C in the middle of ``bezsurf dem --out dem.zarr --scheduler ADDRESS``: the cluster's
workers write the Zarr chunks, and the tasks they were running kept writing after the command
had removed its temporary directory, so a hidden partial raster (``.dem.zarr.tmp-…``) appeared
beside the target once they finished. The command now cancels its tasks and waits until the
workers have stopped running them before it removes anything."""

from __future__ import annotations

import os
import threading
import time

import pytest

from tui.cli.main import main

distributed = pytest.importorskip("distributed")
pytest.importorskip("laspy")
pytest.importorskip("zarr")
from test_dem_cli import tiles  # noqa: E402,F401  (the fixture: four LAZ files)
from test_interrupted_output import interrupt_once_chunks_are_written  # noqa: E402


def executing(client) -> int:
    return sum(client.run(lambda dask_worker: len(dask_worker.state.executing)).values())


def test_an_interrupted_zarr_on_a_cluster_leaves_nothing_beside_the_target(tiles, tmp_path, monkeypatch,  # noqa: F811
                                                                           sigint_handled):
    from engine.tiled import sources

    original = sources.FileReader

    class SlowReader(original):  # in-process workers: this very class, each file 0.1 s slower
        def __call__(self, path):
            time.sleep(0.1)
            return super().__call__(path)

    monkeypatch.setattr(sources, "FileReader", SlowReader)
    folder, _ = tiles
    out = tmp_path / "dem.zarr"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None,
                                  scheduler_kwargs={"dashboard_address": ":0"}, silence_logs=50) as cluster, \
            distributed.Client(cluster.scheduler_address) as watch:
        stop, fired = threading.Event(), []
        watcher = threading.Thread(target=interrupt_once_chunks_are_written, args=(tmp_path, stop, fired), daemon=True)
        watcher.start()
        try:
            code = main(["dem", "--data", str(folder), "--cell", "10", "--tile", "16", "--out", str(out),
                         "--scheduler", cluster.scheduler_address, "--quiet"])
        finally:
            stop.set()
            watcher.join()
        assert fired, "no chunk was seen in a temporary Zarr before the run ended"
        assert code == 130
        # whatever the workers still ran has finished (before: their chunks recreated the temporary)
        deadline = time.monotonic() + 30
        while executing(watch) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert executing(watch) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tiles"], os.listdir(tmp_path)
