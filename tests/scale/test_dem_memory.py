"""``bezsurf dem`` never holds the raster in its own process on this machine: the tile tasks write
their blocks into the output (``.npy``) or a spool (``.tif``, ``.nc``) themselves
(:mod:`engine.tiled.spool`). It held every tile and then their join, twice the raster: at 10⁸
points 1.5 GiB of the command's 2 GiB peak, growing with the raster where the workers stayed flat.
"""

from __future__ import annotations

import os
import tracemalloc

import numpy as np
import pytest

import engine.tiled
from engine.tiled import spool
from engine.tiled.tile import tile_bounds
from tui.cli.main import main

#: 400 sites on the unit square gridded at 2000 × 2000 nodes (30.5 MiB) in tiles of 125 × 125
ARGV = ["--data", "halton:400", "--function", "franke", "--estimator", "cubic", "--cell", "0.0005", "--bounds", "0,0,1,1", "--tile", "125",
        "--quiet", "--force"]
SIDE = 2000
RASTER_BYTES = SIDE * SIDE * 8


def marked_tile(facts, layout, source, row, col):
    """A tile's block without its surface (what is measured is the command around the tiles):
    each node holds its tile's number, so the test sees every block in its place."""
    j0, j1, i0, i1 = tile_bounds(layout, row, col)
    return np.full((j1 - j0, i1 - i0), float(1000 * row + col))


def expected_marks(tile: int = 125) -> np.ndarray:
    rows, cols = np.divmod(np.arange(SIDE), tile)[0], np.divmod(np.arange(SIDE), tile)[0]
    return 1000.0 * rows[:, None] + cols[None, :]


@pytest.mark.parametrize("suffix", [".npy", ".tif", ".nc"])
def test_the_command_never_holds_the_raster(suffix, tmp_path, monkeypatch):
    """Peak bytes Python allocated in the command's process (numpy's arrays included) while it
    grids 2000 × 2000 nodes: a band of tiles, not the raster. Before: every tile, then their
    join (and the GeoTIFF's copy), 2-3 × the raster."""
    if suffix != ".npy":
        pytest.importorskip("xarray")
        reader = pytest.importorskip("rioxarray" if suffix == ".tif" else "netCDF4")
    monkeypatch.setattr(engine.tiled, "tile_values", marked_tile)
    out = tmp_path / f"dem{suffix}"
    assert main(["dem", *ARGV, "--cell", "0.1", "--out", str(tmp_path / f"warm{suffix}")]) == 0  # imports done
    tracemalloc.start()
    try:
        assert main(["dem", *ARGV, "--out", str(out)]) == 0
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 0.25 * RASTER_BYTES, f"{peak / 2**20:.1f} MiB traced for a {RASTER_BYTES / 2**20:.1f} MiB raster"
    if suffix == ".npy":
        values = np.load(out)
    elif suffix == ".tif":
        values = reader.open_rasterio(out).values[0]
    else:
        import xarray as xr

        with xr.open_dataarray(out) as dem:
            values = dem.values
    np.testing.assert_array_equal(values, expected_marks())
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([out.name, f"warm{suffix}"] + (
        ["dem.xy.npz", "warm.xy.npz"] if suffix == ".npy" else []))  # no spool left


def test_tiles_written_by_their_tasks_are_the_bytes_numpy_save_writes(tmp_path):
    """The .npy is the header and the rows the tasks wrote, equal to np.save of the raster as
    dask computes it, and the spool reads back the same values."""
    x, y = np.random.default_rng(0).random((2, 300))
    z = np.sin(3 * x) + y
    out = tmp_path / "dem.npy"
    assert main(["dem", "--data", _saved(tmp_path, x, y, z), "--cell", "0.03", "--tile", "16", "--out", str(out),
                 "--quiet"]) == 0
    prepared = engine.tiled.prepare((x, y, z), 0.03, tile=16)
    expected = tmp_path / "expected.npy"
    np.save(expected, engine.tiled.as_dask_array(prepared).compute())
    assert out.read_bytes() == expected.read_bytes()
    raw = tmp_path / "raster.raw"
    raw.touch()
    spool.allocate(raw, 0, prepared.shape[0] * prepared.shape[1] * spool.NODE_BYTES)
    import dask

    assert all(done is None for done in dask.compute(*spool.write_tasks(prepared, raw)))
    np.testing.assert_array_equal(spool.read_back(prepared, raw).compute(), np.load(expected))


def _saved(tmp_path, x, y, z) -> str:
    path = tmp_path / "points.npy"
    np.save(path, np.column_stack([x, y, z]))
    return str(path)


def test_a_disk_without_room_for_the_raster_is_refused_before_any_tile(tmp_path, capsys, monkeypatch):
    """The raster's bytes are reserved before the tiles: ENOSPC is one line naming --out, exit 2,
    nothing left behind (it surfaced, if at all, once every tile had been computed)."""
    import errno

    computed = []
    monkeypatch.setattr(spool, "computed_and_written", lambda *a: computed.append(a))

    def full(fd, offset, length):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "posix_fallocate", full)
    for suffix in (".npy", ".tif"):
        out = tmp_path / f"dem{suffix}"
        code = main(["dem", "--data", "halton:400", "--function", "franke", "--cell", "0.01", "--quiet", "--out", str(out)])
        err = capsys.readouterr().err
        assert code == 2, err
        assert err.startswith(f"bezsurf: error: --out {out}: cannot write the raster's"), err
        assert "No space left" in err and err.count("\n") == 1
        assert not computed and list(tmp_path.iterdir()) == []


def test_a_full_disk_met_writing_a_zarr_names_the_output(tmp_path, capsys, monkeypatch):
    """A Zarr's chunks are written as they come (their compressed size is not known ahead): a
    full disk then is one line naming --out, exit 2, and the partial store is removed. It said
    "No space left on device" and nothing else."""
    import errno

    pytest.importorskip("zarr")
    import tui.cli.dem as dem

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(dem, "_run", full)
    out = tmp_path / "dem.zarr"
    code = main(["dem", "--data", "halton:400", "--function", "franke", "--cell", "0.05", "--quiet", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert err == f"bezsurf: error: --out {out}: cannot write in {tmp_path}: No space left on device\n"
    assert list(tmp_path.iterdir()) == []


def test_a_zarr_larger_than_the_free_disk_is_refused_before_any_tile_unless_forced(tmp_path, capsys, monkeypatch):
    """A Zarr's room was never checked ahead (the other formats reserve theirs): a disk too small
    met it, if at all, once chunks had been written for minutes. Its uncompressed size bounds it
    (heights compress little): without --force, one line naming --out, exit 2, before any tile."""
    import collections
    import shutil

    pytest.importorskip("zarr")
    import tui.cli.dem as dem

    computed = []
    monkeypatch.setattr(engine.tiled, "tile_values", lambda *a: computed.append(a) or marked_tile(*a))
    usage = collections.namedtuple("usage", "total used free")
    monkeypatch.setattr(dem.shutil, "disk_usage", lambda path: usage(10**6, 10**6 - 2000, 2000))  # 2 kB free
    out = tmp_path / "dem.zarr"
    argv = ["dem", "--data", "halton:400", "--function", "franke", "--cell", "0.05", "--quiet", "--out", str(out)]
    code = main(argv)  # 20 × 20 nodes: 3.1 kB uncompressed
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith(f"bezsurf: error: --out {out}: a 20 × 20 raster takes up to "), err
    assert f"is free in {tmp_path}" in err and "--force" in err and err.count("\n") == 1, err
    assert not computed and list(tmp_path.iterdir()) == []
    monkeypatch.setattr(dem.shutil, "disk_usage", shutil.disk_usage)
    assert main(argv + ["--force"]) == 0 and computed  # --force tries it (a full disk is met cleanly, above)


def test_the_spool_a_killed_run_left_is_removed_by_the_next(tmp_path):
    """A GeoTIFF's spool beside --out (the raster's bytes) stays when its run is killed outright;
    the next run there removes it, not one a running process owns."""
    import socket
    import subprocess
    import sys

    pytest.importorskip("rioxarray")
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    host = socket.gethostname()
    stale = tmp_path / f".dem.tif.spool-{host}-{child.pid}-abc123.raw"
    running = tmp_path / f".dem.tif.spool-{host}-{os.getpid()}-def456.raw"
    stale.write_bytes(b"\0" * 64), running.write_bytes(b"\0" * 64)
    assert main(["dem", "--data", "halton:400", "--function", "franke", "--cell", "0.05", "--quiet",
                 "--out", str(tmp_path / "dem.tif")]) == 0
    assert not stale.exists() and running.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["dem.tif", running.name])
