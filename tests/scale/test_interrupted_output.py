"""Ctrl-C (or SIGTERM) in the middle of ``bezsurf dem --out dem.zarr``: exit 130 (143), and
nothing is left beside the target. The worker processes write the Zarr chunks: the tasks they
were running when the run was stopped finish after it, and wrote their chunks into the
temporary directory the command had just removed, leaving a hidden, partial raster
(``.dem.zarr.tmp-HOST-PID-….zarr``) until the next run there. The pool is now drained first."""

from __future__ import annotations

import os
import signal
import threading
import time

import pytest

from tui.cli.main import main

pytest.importorskip("laspy")
pytest.importorskip("zarr")
from test_dem_cli import tiles  # noqa: E402,F401  (the fixture: four LAZ files)


def interrupt_once_chunks_are_written(directory, stop: threading.Event, fired: list) -> None:
    """SIGINT to this process as soon as a worker has written a chunk into a temporary Zarr
    (``fired`` then holds the chunk's path: a test can tell "never sent" from "not acted on")."""
    while not stop.is_set():
        for entry in directory.glob(".dem.zarr.tmp-*"):
            # a chunk of the array z: zarr 3 writes z/c/0/0, zarr 2 z/0.0 (beside its .z* metadata)
            chunks = [os.path.join(root, name) for root, _, files in os.walk(entry / "z") for name in files
                      if not name.startswith((".z", "zarr.json"))]
            if chunks:
                fired.append(chunks[0])
                os.kill(os.getpid(), signal.SIGINT)
                return
        time.sleep(0.01)


def test_a_zarr_raster_interrupted_midway_leaves_nothing_beside_the_target(tiles, tmp_path, capsys, monkeypatch,  # noqa: F811
                                                                            sigint_handled):
    import dask

    from engine.tiled import sources
    from scale_data import SlowReader

    monkeypatch.setattr(sources, "FileReader", SlowReader)  # each file read by a task takes 0.1 s more
    folder, _ = tiles
    out = tmp_path / "dem.zarr"
    stop, fired = threading.Event(), []
    watcher = threading.Thread(target=interrupt_once_chunks_are_written, args=(tmp_path, stop, fired), daemon=True)
    watcher.start()
    try:
        with dask.config.set(scheduler=None):  # the command's own processes, which write the chunks
            code = main(["dem", "--data", str(folder), "--cell", "10", "--tile", "16", "--out", str(out),
                         "--workers", "2", "--quiet"])
    finally:
        stop.set()
        watcher.join()
    assert fired, "no chunk was seen in a temporary Zarr before the run ended"
    assert code == 130
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tiles"]
