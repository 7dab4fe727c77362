"""A worker killed in the middle of a run: dask reschedules its tiles, the raster is complete
and identical (a real distributed.LocalCluster on the loopback address, two worker processes)."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

import engine.tiled as tiled
from scale_data import random_points

distributed = pytest.importorskip("distributed")


@pytest.mark.slow
def test_a_worker_killed_mid_run_leaves_the_raster_complete_and_identical():
    x, y, z = random_points(3000, seed=12)
    expected = tiled.grid((x, y, z), cell=0.02, tile=8).values  # synchronous, in this process
    # no dashboard, and the scheduler's HTTP server (there even so) on a free port, not 8787
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None,
                                  scheduler_kwargs={"dashboard_address": ":0"}, silence_logs=50) as cluster, \
            distributed.Client(cluster) as client:
        dem = tiled.grid((x, y, z), cell=0.02, tile=8, client=client)  # 49 tiles
        before = set(client.run(os.getpid).values())
        future = client.compute(dem.data)
        deadline = time.monotonic() + 30
        while client.run_on_scheduler(_tasks_in_memory) < 4 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not future.done(), "the run ended before the worker could be killed"
        victim = sorted(before)[0]
        os.kill(victim, signal.SIGKILL)
        values = future.result(timeout=120)
        after = set(client.run(os.getpid).values())
    assert victim not in after  # the worker really died (its nanny started a new one)
    assert values.shape == expected.shape
    np.testing.assert_array_equal(np.isnan(values), np.isnan(expected))
    np.testing.assert_allclose(values, expected, rtol=1e-12, equal_nan=True)


def _tasks_in_memory(dask_scheduler) -> int:
    """Tile tasks finished so far (run on the scheduler). Dask fuses each tile's task into its
    ``from-value`` chunk, which is released once concatenated into the raster."""
    from dask.utils import key_split

    return sum(1 for key, t in dask_scheduler.tasks.items()
               if key_split(key) == "from-value" and t.state in ("memory", "released"))
