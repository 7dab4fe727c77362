"""``bezsurf dem --scheduler ADDRESS``: when the cluster's workers see ``--out``'s directory (a
shared file system, checked with a token file they read back), the tiles' tasks write the
``.tif``/``.nc``/``.npy`` raster into it themselves, as on this machine, so the command never
holds it (it joined every tile in its memory, 16 bytes a node). When they do not, the raster
comes back to be joined in memory, with a warning, and a ``.zarr`` (whose chunks only the
workers write) is refused before any tile: it was written on the workers' own disks and
renamed here with its chunks missing."""

from __future__ import annotations

import os

import numpy as np
import pytest

from tui.cli.main import main

distributed = pytest.importorskip("distributed")

ARGV = ["--data", "halton:400", "--function", "franke", "--cell", "0.02", "--tile", "16", "--quiet"]


@pytest.fixture(scope="module")
def cluster():
    """Two in-process workers (threads of this process, which the test can watch)."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None,
                                  scheduler_kwargs={"dashboard_address": ":0"}, silence_logs=50) as running:
        yield running


def read(path):
    if path.suffix == ".npy":
        return np.load(path)
    import xarray as xr

    if path.suffix == ".tif":
        import rioxarray

        with rioxarray.open_rasterio(path) as band:
            return band.values[0]
    with xr.open_dataset(path) as ds:
        return ds["z"].values


@pytest.fixture
def warning_of_named_local_schedulers(monkeypatch):
    """dask 2024.8's warning, on any version: a single-machine scheduler chosen by its name while
    a distributed client is active ("Running on a single-machine scheduler when a distributed
    client is active might lead to unexpected results", which reached the user on stderr);
    later versions choose it silently, so a test on them alone could not see it."""
    import warnings

    import dask
    import dask.base

    real = dask.base.get_scheduler

    def get_scheduler(get=None, scheduler=None, collections=None, cls=None):
        name = scheduler if scheduler is not None else dask.config.get("scheduler", None)
        if isinstance(name, str) and name.lower() in dask.base.named_schedulers:
            try:
                distributed.Client.current(allow_global=True)
            except ValueError:  # no client
                pass
            else:
                warnings.warn("Running on a single-machine scheduler when a distributed client is active might "
                              "lead to unexpected results.", UserWarning, stacklevel=2)
        return real(get=get, scheduler=scheduler, collections=collections, cls=cls)

    monkeypatch.setattr(dask.base, "get_scheduler", get_scheduler)


@pytest.mark.parametrize("suffix", [".npy", ".tif", ".nc"])
def test_workers_that_see_the_output_write_the_raster_themselves(suffix, cluster, tmp_path, capsys, monkeypatch,
                                                                 warning_of_named_local_schedulers):
    pytest.importorskip("rioxarray")
    import tui.cli.dem as dem
    from engine.tiled import spool

    local = tmp_path / "local"
    local.mkdir()
    assert main(["dem", *ARGV, "--out", str(local / f"dem{suffix}")]) == 0, capsys.readouterr().err
    written = []
    real = spool.write_block

    def watched(values, path, *rest):
        import threading

        written.append(threading.current_thread().name)  # a worker's thread, not the command's
        return real(values, path, *rest)

    monkeypatch.setattr(spool, "write_block", watched)

    def joined_here(*args, **kwargs):
        raise AssertionError("the tiles came back to the command to be joined")

    monkeypatch.setattr(dem, "_run", joined_here)
    out = tmp_path / f"dem{suffix}"
    code = main(["dem", *ARGV, "--out", str(out), "--scheduler", cluster.scheduler_address])
    err = capsys.readouterr().err
    assert code == 0, err
    assert err == ""
    assert len(written) == 16 and all(not name.startswith("MainThread") for name in written), written
    np.testing.assert_array_equal(read(out), read(local / f"dem{suffix}"))
    left = sorted(p.name for p in tmp_path.iterdir())  # no spool, no probe
    assert left == sorted(["local", out.name] + (["dem.xy.npz"] if suffix == ".npy" else [])), left


@pytest.fixture
def blind_workers(monkeypatch):
    """Workers on other machines: the token file beside --out is not there for them."""

    def run(self, function, *args, **kwargs):
        return {address: None for address in self.scheduler_info()["workers"]}

    monkeypatch.setattr(distributed.Client, "run", run)


def test_workers_that_do_not_see_the_output_send_the_raster_back_with_a_warning(cluster, blind_workers, tmp_path,
                                                                                 capsys):
    out = tmp_path / "dem.npy"
    code = main(["dem", *ARGV, "--out", str(out), "--scheduler", cluster.scheduler_address])
    err = capsys.readouterr().err
    assert code == 0, err
    assert err.startswith(f"bezsurf: warning: 2 of the cluster's 2 workers do not see {tmp_path} ") and \
        err.count("\n") == 1, err
    assert np.load(out).shape == (50, 50) and np.isfinite(np.load(out)).any()


def test_a_zarr_the_workers_cannot_write_beside_out_is_refused_before_any_tile(cluster, blind_workers, tmp_path, capsys,
                                                                              monkeypatch):
    pytest.importorskip("zarr")
    import engine.tiled

    computed = []
    monkeypatch.setattr(engine.tiled, "tile_values", lambda *a: computed.append(a))
    out = tmp_path / "dem.zarr"
    code = main(["dem", *ARGV, "--out", str(out), "--scheduler", cluster.scheduler_address])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith(f"bezsurf: error: --out {out}: 2 of the cluster's 2 workers do not see {tmp_path} ") and \
        err.count("\n") == 1, err
    assert not computed and os.listdir(tmp_path) == []


def test_a_cluster_run_interrupted_while_workers_write_the_spool_leaves_nothing(cluster, tmp_path, monkeypatch,
                                                                                 sigint_handled):
    """Ctrl-C once the first tile is in the GeoTIFF's spool: exit 130, the tasks cancelled and
    awaited, the spool removed, nothing beside the target (nor after the workers stopped)."""
    import signal
    import threading
    import time

    from engine.tiled import spool

    real = spool.write_block
    written = []
    first_taken = threading.Lock()  # the two workers' first tiles end together: one of them interrupts

    def interrupting(values, path, *rest):  # on a worker's thread
        with first_taken:
            first = not written
            written.append(path)
        if not first:
            time.sleep(0.2)  # the other tiles still running when the run stops
        real(values, path, *rest)
        if first:
            os.kill(os.getpid(), signal.SIGINT)  # the command's main thread, waiting for the tiles

    monkeypatch.setattr(spool, "write_block", interrupting)
    out = tmp_path / "dem.tif"
    code = main(["dem", *ARGV, "--out", str(out), "--scheduler", cluster.scheduler_address])
    assert code == 130 and written
    with distributed.Client(cluster.scheduler_address) as watch:
        deadline = time.monotonic() + 30
        while sum(watch.run(lambda dask_worker: len(dask_worker.state.executing)).values()) and \
                time.monotonic() < deadline:
            time.sleep(0.05)
    assert os.listdir(tmp_path) == []


def test_a_cluster_without_workers_yet_sends_the_raster_back_with_a_warning(tmp_path, capsys):
    """An adaptive cluster starts workers for the tasks: with none to ask, a .tif, .nc or .npy
    is sent back to be joined here, as when they do not see --out, said in one line."""
    from tui.cli.dem import _workers_share

    class NoWorkers:
        def run(self, function, *args, **kwargs):
            return {}

    from pathlib import Path

    assert _workers_share(NoWorkers(), Path(tmp_path / "dem.tif"), ".tif", quiet=True) is False
    err = capsys.readouterr().err
    assert err.startswith(f"bezsurf: warning: the cluster has no workers yet, so whether they see {tmp_path} ")
    assert err.count("\n") == 1 and os.listdir(tmp_path) == []


def test_a_zarr_for_a_cluster_without_workers_yet_is_refused_before_any_point_is_read(tmp_path, capsys, monkeypatch):
    """Its chunks are written by workers that may not see --out's directory, and none can be asked
    yet: it was only warned of, and a cluster whose workers then started elsewhere left a Zarr
    here without its chunks (a raster of NaN). Now one line, exit 2, nothing read or written."""
    pytest.importorskip("zarr")
    import tui.cli.dem as dem

    def never(*args, **kwargs):
        raise AssertionError("the data was read")

    monkeypatch.setattr(dem, "_source", never)
    with distributed.LocalCluster(n_workers=0, processes=False, dashboard_address=None,
                                  scheduler_kwargs={"dashboard_address": ":0"}, silence_logs=50) as empty:
        out = tmp_path / "dem.zarr"
        code = main(["dem", *ARGV, "--out", str(out), "--scheduler", empty.scheduler_address])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith(f"bezsurf: error: --out {out}: the cluster has no workers yet, so whether they see "
                          f"{tmp_path} ") and err.count("\n") == 1, err
    assert os.listdir(tmp_path) == []
