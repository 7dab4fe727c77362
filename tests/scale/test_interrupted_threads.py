"""Ctrl-C in the middle of ``bezsurf dem --data points.npy --out dem.zarr``: points held in
memory are computed on dask's threads, whose running tasks go on after the interrupt; they
wrote their Zarr chunks after the command had removed its temporary directory, leaving a hidden
partial raster beside the target. The command's thread pool is now drained first, as its
process pool was."""

from __future__ import annotations

import os
import threading
import time

import numpy as np
import pytest

from tui.cli.main import main

pytest.importorskip("zarr")
from test_interrupted_output import interrupt_once_chunks_are_written  # noqa: E402


def test_an_interrupted_zarr_on_threads_leaves_nothing_beside_the_target(tmp_path, monkeypatch, sigint_handled):
    import dask

    import engine.tiled as tiled

    running = []  # tiles being computed right now
    original = tiled.tile_values

    def slow_tile(*args, **kwargs):
        running.append(1)
        try:
            time.sleep(0.3)
            return original(*args, **kwargs)
        finally:
            running.pop()

    monkeypatch.setattr(tiled, "tile_values", slow_tile)
    rng = np.random.default_rng(0)
    x, y = rng.random((2, 3000)) * 100
    data = tmp_path / "points.npy"
    np.save(data, np.column_stack([x, y, np.sin(x / 9) + y / 50]))
    stop, fired = threading.Event(), []
    watcher = threading.Thread(target=interrupt_once_chunks_are_written, args=(tmp_path, stop, fired), daemon=True)
    watcher.start()
    try:
        with dask.config.set(scheduler=None):  # the command's own choice: threads, for points in memory
            code = main(["dem", "--data", str(data), "--cell", "2", "--tile", "16", "--out", str(tmp_path / "dem.zarr"),
                         "--workers", "2", "--quiet"])
    finally:
        stop.set()
        watcher.join()
    assert fired, "no chunk was seen in a temporary Zarr before the run ended"
    assert code == 130
    deadline = time.monotonic() + 20
    while running and time.monotonic() < deadline:  # before: these went on, writing their chunks
        time.sleep(0.05)
    time.sleep(0.2)  # and their store steps
    assert sorted(p.name for p in tmp_path.iterdir()) == ["points.npy"], os.listdir(tmp_path)
