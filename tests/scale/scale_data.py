"""Data sets for the tiled-raster tests (tests/scale): random, clustered (with empty regions) and anisotropic."""

from __future__ import annotations

import numpy as np


def terrain(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.sin(3 * x) * np.cos(2 * y) + 0.3 * x * y + 2.0


#: the large-file tests (LAS/LAZ, .npy, .npz): their points, the range they patch in (files of more
#: rows are read in ranges of at most this many) and the raster's cell
FILE_POINTS = 30_000
FILE_CHUNK = 4_000
FILE_CELL = 2.0


def file_points(seed: int = 5):
    """The large-file tests' 30 000 points over 100 x 100 m and their terrain."""
    rng = np.random.default_rng(seed)
    x, y = rng.random((2, FILE_POINTS)) * 100
    return x, y, terrain(x / 30, y / 30)


def returned_lengths(monkeypatch, module, name: str) -> list[int]:
    """Patch ``module.name`` to record the length of every value it returns (the rows each read
    converts), and return that list; the tests count what a range reader reads."""
    lengths: list[int] = []
    real = getattr(module, name)

    def recorded(*args, **kwargs):
        value = real(*args, **kwargs)
        lengths.append(len(value))
        return value

    monkeypatch.setattr(module, name, recorded)
    return lengths


def random_points(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    x, y = rng.random((2, n))
    return x, y, terrain(x, y)


def clustered_points(n: int, seed: int = 0):
    """Three tight clusters and a sparse sprinkle: large empty regions inside the hull."""
    rng = np.random.default_rng(seed)
    centres = np.array([[0.2, 0.2], [0.8, 0.3], [0.4, 0.85]])
    k = n // 4
    parts = [c + 0.05 * rng.standard_normal((k, 2)) for c in centres]
    parts.append(rng.random((n - 3 * k, 2)) * 0.9 + 0.05)
    p = np.concatenate(parts)
    return p[:, 0], p[:, 1], terrain(p[:, 0], p[:, 1])


def anisotropic_points(n: int, seed: int = 0):
    """x over 100 units, y over 5: a long thin strip (the unit square holds a sliver)."""
    rng = np.random.default_rng(seed)
    x = 100 * rng.random(n)
    y = 5 * rng.random(n)
    return x, y, terrain(x / 30, y)


DATASETS = {"random": random_points, "clustered": clustered_points, "anisotropic": anisotropic_points}


def killed_reader(path):
    """A file reader whose worker process is killed as it reads (as the OOM killer would end it)."""
    import os
    import signal

    os.kill(os.getpid(), signal.SIGKILL)


def write_las(path, x, y, z, *, scale: float = 0.001, offsets=(0.0, 0.0, 0.0), epsg: int | None = None) -> None:
    """A LAS file (LAZ by the suffix) of these points, point format 3, LAS 1.4: coordinates
    stored as counts of ``scale`` from ``offsets``, the CRS ``EPSG:epsg`` in its header if given."""
    import laspy

    header = laspy.LasHeader(point_format=3, version="1.4")
    header.scales, header.offsets = [scale] * 3, list(offsets)
    if epsg is not None:
        from pyproj import CRS

        header.add_crs(CRS.from_epsg(epsg))
    las = laspy.LasData(header)
    las.x, las.y, las.z = x, y, z
    las.write(path)


class SlowReader:
    """The files' own reader, a tenth of a second slower a file (a run that lasts long enough to
    be interrupted midway); a plain class, so tasks holding it are pickled to worker processes."""

    def __init__(self, columns=None, drop_nan: bool = False):
        self.columns, self.drop_nan = columns, drop_nan

    def __call__(self, path):
        import time

        from engine.tiled.sources import FileReader

        time.sleep(0.1)
        return FileReader(self.columns, self.drop_nan)(path)


def check_read_in_ranges(path, points, monkeypatch, cell: float, tile: int = 16) -> None:
    """A file holding more rows than :data:`engine.tiled.ranges.CHUNK_POINTS` (patched small by
    the test) is partitioned into blocks, and gives the global surface's raster of ``points``
    and the raster of the file read whole by each task (the chunking turned off)."""
    import engine
    from engine import tiled
    from engine.tiled import ranges
    from engine.tiled.partition import BlockSource
    from engine.tiled.sources import FileSource
    from test_tiled_exact import assert_same_raster

    chunked = tiled.prepare(str(path), cell=cell, tile=tile)
    assert isinstance(chunked.source, BlockSource)
    values = tiled.as_dataarray(chunked).values
    dem = tiled.grid(str(path), cell=cell, tile=tile)
    assert_same_raster(values, engine.reconstruct(*points).grid(dem.x.values, dem.y.values))
    monkeypatch.setattr(ranges, "CHUNK_POINTS", 10 * len(points[0]))  # chunking off: read whole by each task
    whole = tiled.prepare(str(path), cell=cell, tile=tile)
    assert isinstance(whole.source, FileSource)
    assert_same_raster(values, tiled.as_dataarray(whole).values)


def dem_on_a_cluster(arguments: list[str]) -> int:
    """``bezsurf dem ARGUMENTS --scheduler --quiet`` on a :class:`distributed.LocalCluster` of one
    worker of two threads in this process (what its tasks read, the test's patches see); its
    exit code."""
    import pytest

    distributed = pytest.importorskip("distributed")
    from tui.cli.main import main

    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None,
                                  scheduler_kwargs={"dashboard_address": ":0"}, silence_logs=50) as cluster:
        return main(["dem", *arguments, "--scheduler", cluster.scheduler_address, "--quiet"])
