"""What a run killed outright (SIGKILL) leaves — scratch blocks, a half-written Zarr — is removed
by the next run; what a running process owns is not."""

from __future__ import annotations

import os
import socket
import subprocess
import sys

import numpy as np
import pytest

import engine.tiled as tiled
from tui.cli.main import main


@pytest.fixture(scope="module")
def dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_scratch_blocks_of_a_killed_run_are_removed_by_the_next(dead_pid, tmp_path):
    host = socket.gethostname()
    stale = tmp_path / f"bezsurf-blocks-{host}-{dead_pid}-abc123"  # as a SIGKILLed run left it: it stayed
    stale.mkdir()
    (stale / "piece-0.npy").write_bytes(b"\0" * 64)
    running = tmp_path / f"bezsurf-blocks-{host}-{os.getpid()}-def456"
    other_host = tmp_path / f"bezsurf-blocks-not-{host}-{dead_pid}-ghi789"  # shared storage: not ours to judge
    running.mkdir(), other_host.mkdir()
    rng = np.random.default_rng(0)
    x, y = rng.random((2, 300))
    data = tmp_path / "points.csv"
    np.savetxt(data, np.column_stack([x, y, x + y]), delimiter=",", header="x,y,z", comments="")
    dem = tiled.grid(str(data), cell=0.1, tile=16, scratch=str(tmp_path))
    assert np.isfinite(dem.values).any()
    assert not stale.exists() and running.exists() and other_host.exists()


def test_a_zarr_half_written_by_a_killed_run_is_removed_by_the_next(dead_pid, tmp_path, capsys):
    host = socket.gethostname()
    stale = tmp_path / f".dem.zarr.tmp-{host}-{dead_pid}-k2j3x9.zarr"
    stale.mkdir()
    (stale / "chunk").write_bytes(b"\0" * 64)
    code = main(["dem", "--data", "halton:100", "--function", "franke", "--cell", "0.1",
                 "--out", str(tmp_path / "dem.zarr"), "--quiet"])
    assert code == 0, capsys.readouterr().err
    assert not stale.exists() and (tmp_path / "dem.zarr").is_dir()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dem.zarr"]
