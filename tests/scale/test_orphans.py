"""A run killed outright (SIGKILL, the OOM killer) leaves no worker processes behind."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

SCRIPT = """
import os, signal, dask
from engine.tiled import local
with local.processes(2):
    pids = dask.compute(*[dask.delayed(os.getpid, pure=False)() for _ in range(8)])
    print(*sorted(set(pids)), flush=True)
    os.kill(os.getpid(), signal.SIGKILL)  # as the OOM killer would: no clean-up runs
"""


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as handle:
            return handle.read().rsplit(")", 1)[1].split()[0] != "Z"  # a zombie has exited
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_the_workers_of_a_killed_run_exit_with_it():
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    # not subprocess.run: it waits for the end of the output, which orphaned workers hold open
    run = subprocess.Popen([sys.executable, "-c", SCRIPT], env=env, stdout=subprocess.PIPE, text=True)
    pids = [int(p) for p in run.stdout.readline().split()]
    assert run.wait(timeout=60) == -9 and pids
    run.stdout.close()
    deadline = time.monotonic() + 4
    while any(map(_alive, pids)) and time.monotonic() < deadline:
        time.sleep(0.1)
    left = [pid for pid in pids if _alive(pid)]
    for pid in left:  # the test leaves nothing running either way
        os.kill(pid, 9)
    assert not left, f"worker processes {left} outlived the run"  # they waited on their queue for ever
