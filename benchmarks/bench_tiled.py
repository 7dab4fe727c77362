"""Tiled rasters (``bezsurf dem``) against the global reconstruct + grid and GDAL's ``gdal_grid``.

Uniform random terrain, n points on [0, √n]² (one point per unit area) written once to
Parquet (and to CSV for GDAL), raster of cell 1 over [0, √n]² (about n nodes). Each case runs
in a fresh process, so that its peak resident memory (``VmHWM``) and CPU time are its own:

* ``global``: read the Parquet file, ``engine.reconstruct(x, y, z, triangulator=…)``,
  ``.grid(xs, ys)`` on the raster's nodes (the same backend as the tiled side);
* ``dem``: ``bezsurf dem --data points.parquet ... --out dem.npy`` (the command itself, in a
  child process: the points are partitioned in pieces, no process holds them all) on its
  default scheduler, dask's processes scheduler with ``--workers`` processes started once:
  peak memory *per worker* (each process's ``VmHWM``, sampled every 0.05 s; the main process's
  is reported beside it), CPU of the command and its workers;
* ``dem-threads``: the same on dask's threaded scheduler (``DASK_SCHEDULER=threads``): one
  process, its peak is the whole run's;
* ``dem-cluster``: the same command on a ``distributed.LocalCluster`` of ``--workers``
  single-threaded worker processes (``--scheduler``): peak memory *per worker*, CPU summed
  over the workers and the client (cluster start-up, ~3 s, not counted: it is an existing
  cluster);
* ``gdal``: ``gdal_grid -a linear:radius=0`` on the same points (CSV through a VRT) and raster
  (radius 0: nodata outside the triangulation, as bezsurf; the default -1 fills those nodes
  with the nearest point's value);
* ``tile``: one interior tile's task alone (sites read, halo, time, CPU, extra peak), for the
  on-paper estimate;
* ``phases``: ``dem``'s steps one by one (pool start, first pass, second pass, tiles, write),
  wall and CPU time each, on processes and on threads (at the smallest ``--n`` only);
* ``las-one-file`` (``--las``, alone): ``dem`` as above on the same points in one LAS file
  (1 mm scale), a 512² window (4 tiles): the command's peaks per process, what a survey
  delivered as one file costs (:mod:`engine.tiled.ranges`; before it, every tile read the whole file);
* ``npy-one-file`` (``--npy``, alone): the same on the points in one (n, 3) float64 ``.npy``
  (before :mod:`engine.tiled.ranges` cut it, the command read it whole into its own process);
* ``npz-one-file``, ``npz-compressed-one-file`` (``--npz``, ``--npz compressed``, alone): the
  same on the points as arrays x, y, z of one ``.npz`` (``np.savez``, ``np.savez_compressed``).

Errors are against the exact terrain at the nodes both rasters define. The load average is
recorded: on a shared machine wall times move with it, CPU times much less.

    python benchmarks/bench_tiled.py --n 1000000 10000000 --results
    python benchmarks/bench_tiled.py --n 10000000 --skip global --results    # without the ~9 GiB global build
    python benchmarks/bench_tiled.py --n 1000000 --ties    # what settling co-circular ties costs
    python benchmarks/bench_tiled.py --n 4000000 --las     # one LAS file of 4·10⁶ points (printed)
    python benchmarks/bench_tiled.py --n 4000000 --las .laz   # the same compressed
    python benchmarks/bench_tiled.py --n 4000000 --npy     # one .npy array of 4·10⁶ rows (printed)
    python benchmarks/bench_tiled.py --n 4000000 --npz [compressed]   # one .npz archive (printed)

``--results`` rewrites the table between the markers in benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Sequence

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
WORK = Path(os.environ.get("BEZSURF_BENCH_DIR", "/tmp/bench_tiled"))
RESULTS = ROOT / "benchmarks" / "RESULTS.md"
START, END = "<!-- bench_tiled:start -->", "<!-- bench_tiled:end -->"


def terrain(x, y):
    import numpy as np

    return 50 + 10 * np.sin(x / 37) * np.cos(y / 53) + 0.01 * x


def side_of(n: int) -> float:
    return float(n) ** 0.5


def nodes(n: int):
    import numpy as np

    side = side_of(n)
    count = int(np.ceil(side - 1e-9))
    return (np.arange(count) + 0.5), side - (np.arange(count) + 0.5)


def data(n: int, seed: int = 0, text: bool = False) -> tuple[Path, Path]:
    """points_n.parquet (row groups of 10⁶) and, with ``text``, points_n.csv (+ .vrt for
    GDAL), made once."""
    import numpy as np
    import pandas as pd

    WORK.mkdir(parents=True, exist_ok=True)
    parquet, csv = WORK / f"points_{n}.parquet", WORK / f"points_{n}.csv"
    # written beside and renamed: an interrupted run must not leave a short file for the next
    if not parquet.exists():
        rng = np.random.default_rng(seed)
        x, y = rng.random((2, n)) * side_of(n)
        partial = parquet.with_suffix(".partial")
        pd.DataFrame({"x": x, "y": y, "z": terrain(x, y)}).to_parquet(partial, row_group_size=1_000_000)
        partial.replace(parquet)
    if text and not csv.exists():
        partial = csv.with_suffix(".partial")
        pd.read_parquet(parquet).to_csv(partial, index=False, float_format="%.17g")
        partial.replace(csv)
    vrt = csv.with_suffix(".vrt")
    vrt.write_text(f'<OGRVRTDataSource><OGRVRTLayer name="{csv.stem}"><SrcDataSource>{csv}</SrcDataSource>'
                   f'<SrcLayer>{csv.stem}</SrcLayer><GeometryType>wkbPoint</GeometryType>'
                   '<GeometryField encoding="PointFromColumns" x="x" y="y" z="z"/></OGRVRTLayer></OGRVRTDataSource>')
    return parquet, csv


def las_data(n: int, suffix: str = ".las") -> Path:
    """points_n.las (or .laz, by ``suffix``): the points of :func:`data` in one LAS 1.2 file
    (format 1, 1 mm scale), made once."""
    import laspy
    import pandas as pd

    path = WORK / f"points_{n}{suffix}"
    if not path.exists():
        frame = pd.read_parquet(data(n)[0])
        header = laspy.LasHeader(point_format=1, version="1.2")
        header.scales, header.offsets = [0.001] * 3, [0.0, 0.0, 0.0]
        las = laspy.LasData(header)
        las.x, las.y, las.z = (frame[c].to_numpy() for c in "xyz")
        partial = WORK / f"points_{n}.partial{suffix}"
        las.write(partial)
        partial.replace(path)
    return path


def npy_data(n: int) -> Path:
    """points_n.npy: the points of :func:`data` as one (n, 3) float64 array, made once."""
    import numpy as np
    import pandas as pd

    path = WORK / f"points_{n}.npy"
    if not path.exists():
        partial = WORK / f"points_{n}.partial.npy"
        np.save(partial, pd.read_parquet(data(n)[0])[["x", "y", "z"]].to_numpy())
        partial.replace(path)
    return path


def npz_data(n: int, compressed: bool = False) -> Path:
    """points_n.npz (``np.savez``: members stored) or points_n.compressed.npz
    (``np.savez_compressed``): the points of :func:`data` as arrays x, y, z, made once."""
    import numpy as np
    import pandas as pd

    path = WORK / f"points_{n}{'.compressed' if compressed else ''}.npz"
    if not path.exists():
        partial = WORK / f"points_{n}.partial.npz"
        frame = pd.read_parquet(data(n)[0])
        (np.savez_compressed if compressed else np.savez)(partial, **{c: frame[c].to_numpy() for c in "xyz"})
        partial.replace(path)
    return path


def high_water_mib(pid: int | str = "self") -> float:
    """A process's peak resident memory (``VmHWM``). Not ``ru_maxrss``: Linux carries that over
    ``exec`` from the parent, so a spawned worker would report its parent's size at the spawn."""
    with open(f"/proc/{pid}/status") as status:
        line = next(line for line in status if line.startswith("VmHWM"))
    return int(line.split()[1]) / 1024


def resident_mib(pid: int | str = "self") -> tuple[float, float]:
    """A process's resident memory now and the file-backed part of it (``VmRSS``, ``RssFile``), MiB."""
    found = {}
    with open(f"/proc/{pid}/status") as status:
        for line in status:
            if line.startswith(("VmRSS", "RssFile")):
                found[line.split(":")[0]] = int(line.split()[1]) / 1024
    return found.get("VmRSS", 0.0), found.get("RssFile", 0.0)


def usage() -> dict:
    me = resource.getrusage(resource.RUSAGE_SELF)
    return {"peak_mib": high_water_mib(), "cpu_s": me.ru_utime + me.ru_stime}


def error_against_exact(values, n: int) -> dict:
    """Max |error| over the nodes the raster defines, and over those 2 cells or more from the
    raster's edge (the hull runs along it: the boundary rows are where sliver triangles are)."""
    import numpy as np

    xs, ys = nodes(n)
    error = np.abs(values - terrain(xs[None, :], ys[:, None]))
    inner = error[2:-2, 2:-2]
    return {"max_error": float(np.nanmax(error)), "max_error_interior": float(np.nanmax(inner))}


# ------------------------------------------------------------------ cases (run in children)


def case_global(n: int, triangulator: str, workers: int, tile: int = 0) -> dict:
    import numpy as np
    import pandas as pd

    import engine

    parquet, _ = data(n)
    t0 = time.perf_counter()
    frame = pd.read_parquet(parquet)
    x, y, z = (frame[c].to_numpy() for c in "xyz")
    surf = engine.reconstruct(x, y, z, triangulator=triangulator)
    t1 = time.perf_counter()
    values = surf.grid(*nodes(n))
    t2 = time.perf_counter()
    np.save(WORK / f"global_{n}_{triangulator}.npy", values)
    return {"build_s": t1 - t0, "grid_s": t2 - t1, "wall_s": t2 - t0, **usage(),
            **error_against_exact(values, n)}


def _dem_argv(n: int, triangulator: str, out: Path, tile: int, window: float | None = None,
              source: Path | None = None) -> list[str]:
    parquet = source or data(n)[0]
    side = window or side_of(n)
    return ["dem", "--data", str(parquet), "--cell", "1", "--bounds", f"0,0,{side!r},{side!r}", "--tile", str(tile),
            "--triangulator", triangulator, "--out", str(out), "--force", "--scratch", str(WORK), "--quiet"]


def case_dem(n: int, triangulator: str, workers: int, tile: int = 0, scheduler: str | None = None,
             environment: dict | None = None, window: float | None = None, source: Path | None = None,
             options: Sequence[str] = ()) -> dict:
    """The command in a child process, its process tree's peaks sampled every 0.05 s (``VmHWM``
    only grows, so the last sample of each process is its peak, to the last 0.05 s)."""
    import numpy as np
    import psutil

    import engine.tiled

    out = WORK / f"dem_{n}_{triangulator}{'_window' if window else ''}{'_' + source.suffix[1:] if source else ''}.npy"
    argv = [*_dem_argv(n, triangulator, out, tile or engine.tiled.DEFAULT_TILE, window, source), *options]
    argv += ["--scheduler", scheduler] if scheduler else ["--workers", str(workers)]
    env = {**os.environ, "PYTHONPATH": str(ROOT), **(environment or {})}
    t0 = time.perf_counter()
    child = subprocess.Popen([sys.executable, "-m", "tui.cli.main", *argv], env=env)
    peaks: dict[int, float] = {}
    spent: dict[int, float] = {}  # each process's own CPU time at its last sample
    main = psutil.Process(child.pid)
    # the command's resident memory once a second (seconds, VmRSS MiB, of it file-backed MiB):
    # where in the run its peak is reached (JSON only)
    timeline: list[tuple[float, float, float]] = []
    while child.poll() is None:
        try:
            for proc in [main, *main.children(recursive=True)]:
                peaks[proc.pid] = max(peaks.get(proc.pid, 0.0), high_water_mib(proc.pid))
                times = proc.cpu_times()
                spent[proc.pid] = times.user + times.system
            if not timeline or time.perf_counter() - t0 - timeline[-1][0] >= 1.0:
                timeline.append((round(time.perf_counter() - t0, 1), *resident_mib(child.pid)))
        except (psutil.Error, OSError, StopIteration):
            pass  # a process ended between the listing and the read
        time.sleep(0.05)
    wall = time.perf_counter() - t0
    if child.returncode:
        raise SystemExit(f"bezsurf dem failed ({child.returncode})")
    # the command's own CPU exactly; its workers' (children of a fork server, which nobody waits
    # for) as last sampled, at most 0.05 s before each ended
    command = resource.getrusage(resource.RUSAGE_CHILDREN)
    spent.pop(child.pid, None)
    main_peak = peaks.pop(child.pid, 0.0)
    values = np.load(out)
    result = {"wall_s": wall, "cpu_s": command.ru_utime + command.ru_stime + sum(spent.values()), "main_peak_mib": main_peak,
              "worker_peak_mib": max(peaks.values(), default=main_peak), "workers_seen": len(peaks),
              "main_rss_timeline": timeline,
              **({} if window else error_against_exact(values, n))}
    result["peak_mib"] = result["worker_peak_mib"]
    reference = WORK / f"global_{n}_{triangulator}.npy"
    if reference.exists() and not window and source is None:
        ref = np.load(reference)
        inside = np.isfinite(ref)
        result["same_nan"] = bool(np.array_equal(inside, np.isfinite(values)))
        result["max_rel_diff"] = float(np.max(np.abs(values[inside] - ref[inside]) / np.abs(ref[inside])))
    return result


def case_dem_window(n: int, triangulator: str, workers: int, tile: int = 0) -> dict:
    """The command's input stage at n: every pass (and the shuffle, above 64 pieces a block) over
    all n points, for a 512² window of the raster (4 tiles); its own peak is the measure."""
    return case_dem(n, triangulator, workers, tile, window=512.0)


def case_las_one_file(n: int, triangulator: str, workers: int, tile: int = 0) -> dict:
    """The command on one LAS file of the n points, for a 512² window of the raster (4 tiles:
    the input's cost is the measure, as in ``dem-window``); sites 1 mm apart at the file's scale
    are averaged (``--duplicates mean``, as a survey's repeats are)."""
    return case_dem(n, triangulator, workers, tile, window=512.0, source=las_data(n), options=("--duplicates", "mean"))


def case_laz_one_file(n: int, triangulator: str, workers: int, tile: int = 0) -> dict:
    """:func:`case_las_one_file` on the same points compressed (LAZ, laspy's lazrs backend)."""
    return case_dem(n, triangulator, workers, tile, window=512.0, source=las_data(n, ".laz"),
                    options=("--duplicates", "mean"))


def case_npy_one_file(n: int, triangulator: str, workers: int, tile: int = 0) -> dict:
    """The command on one ``.npy`` array of the n points, for a 512² window (as ``las-one-file``)."""
    return case_dem(n, triangulator, workers, tile, window=512.0, source=npy_data(n))


def case_npz_one_file(n: int, triangulator: str, workers: int, tile: int = 0) -> dict:
    """The command on one ``.npz`` archive (x, y, z stored, ``np.savez``), for a 512² window."""
    return case_dem(n, triangulator, workers, tile, window=512.0, source=npz_data(n))


def case_npz_compressed_one_file(n: int, triangulator: str, workers: int, tile: int = 0) -> dict:
    """The same on a ``np.savez_compressed`` archive (members deflated, streamed)."""
    return case_dem(n, triangulator, workers, tile, window=512.0, source=npz_data(n, compressed=True))


def case_dem_threads(n: int, triangulator: str, workers: int, tile: int = 0) -> dict:
    """The command on dask's threaded scheduler (dask's own setting, ``DASK_SCHEDULER``)."""
    return case_dem(n, triangulator, workers, tile, environment={"DASK_SCHEDULER": "threads"})


def case_dem_cluster(n: int, triangulator: str, workers: int, tile: int = 0) -> dict:
    from distributed import Client, LocalCluster

    # no dashboard, and the scheduler's HTTP server (there even so) on a free port, not 8787
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None,
                      scheduler_kwargs={"dashboard_address": ":0"}, silence_logs=50) as cluster, Client(cluster) as client:
        result = case_dem(n, triangulator, workers, tile, scheduler=cluster.scheduler_address)
        peaks = client.run(usage)
    result["client_peak_mib"], result["client_cpu_s"] = result.pop("main_peak_mib"), result.pop("cpu_s")
    result["worker_peak_mib"] = max(p["peak_mib"] for p in peaks.values())
    result["workers_seen"] = len(peaks)
    result["cpu_s"] = result["client_cpu_s"] + sum(p["cpu_s"] for p in peaks.values())
    result["peak_mib"] = result["worker_peak_mib"]
    return result


def case_tile(n: int, triangulator: str, workers: int, tile: int = 0) -> dict:
    import pandas as pd

    import engine.tiled as tiled
    from engine.tiled.tile import tile_values

    parquet, _ = data(n)
    frame = pd.read_parquet(parquet)
    side = side_of(n)
    prepared = tiled.prepare(tuple(frame[c].to_numpy() for c in "xyz"), cell=1.0, bounds=(0, 0, side, side),
                             tile=tile or tiled.DEFAULT_TILE, triangulator=triangulator)
    rows, cols = prepared.layout.chunks()
    r, c = len(rows) // 2, len(cols) // 2
    del frame
    before = usage()
    stats: dict = {}
    t0 = time.perf_counter()
    tile_values(prepared.facts, prepared.layout, prepared.source, r, c, stats)
    elapsed = time.perf_counter() - t0
    after = usage()
    # then warm, as a worker's later tiles run (its imports done, its allocator's pages held):
    # the median of three, CPU of this process (with one OpenBLAS thread, as the workers run)
    warm = []
    for _ in range(3):
        w0, c0 = time.perf_counter(), time.process_time()
        tile_values(prepared.facts, prepared.layout, prepared.source, r, c)
        warm.append((time.perf_counter() - w0, time.process_time() - c0))
    warm.sort(key=lambda t: t[1])
    return {"tile_s": elapsed, "tile_cpu_s": after["cpu_s"] - before["cpu_s"], "nodes": int(rows[r] * cols[c]),
            "extra_peak_mib": after["peak_mib"] - before["peak_mib"], "warm_s": warm[1][0], "warm_cpu_s": warm[1][1],
            **stats}


def case_gdal(n: int, triangulator: str, workers: int, tile: int = 0) -> dict:
    import numpy as np
    import rasterio

    _, csv = data(n, text=True)
    xs, _ = nodes(n)
    out = WORK / f"gdal_{n}.tif"
    count = len(xs)
    argv = ["gdal_grid", "-q", "-a", "linear:radius=0:nodata=nan", "-txe", "0", repr(float(count)), "-tye", repr(side_of(n)),
            repr(side_of(n) - count), "-outsize", str(count), str(count), "-of", "GTiff", "-ot", "Float64",
            "-zfield", "z", "-l", csv.stem, str(csv.with_suffix(".vrt")), str(out)]
    t0 = time.perf_counter()
    child = subprocess.Popen(argv)
    _, status, rusage = os.wait4(child.pid, 0)
    wall = time.perf_counter() - t0
    if status:
        raise SystemExit(f"gdal_grid failed: {' '.join(argv)}")
    with rasterio.open(out) as raster:
        values = raster.read(1)
    return {"wall_s": wall, "peak_mib": rusage.ru_maxrss / 1024, "cpu_s": rusage.ru_utime + rusage.ru_stime,
            **error_against_exact(np.where(np.isfinite(values), values, np.nan), n)}


def cpu_of_tree() -> float:
    """CPU seconds of this process and the processes it started: those running (their own time,
    and that of the workers they waited for: the fork server's), and those it waited for."""
    import psutil

    me = psutil.Process()
    reaped = resource.getrusage(resource.RUSAGE_CHILDREN)
    total = sum(me.cpu_times()[:2]) + reaped.ru_utime + reaped.ru_stime
    for kid in me.children(recursive=False):
        try:
            times = kid.cpu_times()
            total += times.user + times.system + times.children_user + times.children_system
            for grandchild in kid.children(recursive=True):
                times = grandchild.cpu_times()
                total += times.user + times.system
        except psutil.Error:
            pass  # ended between the listing and the read
    return total


def plan_of(summaries, n: int, tile: int = 0):
    """The global facts ``engine.tiled.prepare`` plans a run of the benchmark's raster from, step
    by step: the total summary, the normalization, the hull, the bins and the tile layout."""
    import numpy as np

    import engine.tiled as tiled
    from engine.tiled import plan

    total = plan.combine(summaries)
    norm = plan.normalization_of(total, False)
    hull = plan.hull_of(np.column_stack(norm.to_unit(total.hull_x, total.hull_y)), total.count)
    lo = np.array(norm.to_unit(total.xmin, total.ymin), dtype=float)
    hi = np.array(norm.to_unit(total.xmax, total.ymax), dtype=float)
    bins = plan.Bins.plan(lo, hi, total.count)
    side = side_of(n)
    layout = plan.Layout.make((0, 0, side, side), 1.0, tile or tiled.DEFAULT_TILE)
    return total, norm, hull, bins, layout


def case_phases(n: int, triangulator: str, workers: int, tile: int = 0) -> dict:
    """Where ``dem``'s time goes: its steps run here one by one, on the default processes
    scheduler and on threads, wall and CPU time per phase (CPU of this process and of the
    workers, read from /proc between phases)."""
    import dask
    import numpy as np

    import engine.tiled as tiled
    from engine.tiled import local, plan
    from engine.tiled.partition import TableSource

    parquet, _ = data(n)

    result = {}
    # as the command runs a table: the passes on threads of this process, inside the one pool of
    # worker processes that starts beside them and then computes the tiles (tui/cli/dem.py)
    for name, scheduler in (("processes", lambda: local.processes(workers)),
                            ("threads", lambda: local.threads(workers))):
        phases = {}
        marks = [(time.perf_counter(), cpu_of_tree())]

        def mark(phase: str) -> None:
            marks.append((time.perf_counter(), cpu_of_tree()))
            phases[phase] = {"wall_s": marks[-1][0] - marks[-2][0], "cpu_s": marks[-1][1] - marks[-2][1]}

        with scheduler():
            mark("start")  # the processes' start call (they go on starting beside the passes)
            with local.threads(workers):
                source = TableSource([str(parquet)], scratch=str(WORK))
                run = lambda objs: dask.compute(*objs)  # noqa: E731
                summaries = [s for s in source.summaries(run) if s.count]
                mark("first pass")
                total, norm, hull, bins, layout = plan_of(summaries, n, tile)
                mark("facts")
                blocks = source.partition(norm, bins, tiled._block_bins(norm, bins, layout), run)
                mark("second pass")
            estimator, scheme, whole = tiled.resolve_choices(None, None, total.count)
            facts = plan.GlobalFacts(total.count, norm, hull, bins.with_counts(blocks.counts), estimator, scheme,
                                     whole, triangulator)
            values = tiled.as_dataarray(tiled.Prepared(blocks, facts, layout, None)).data.compute()
            mark("tiles")
            np.save(WORK / "phases.npy", values)
            mark("write")
            blocks.cleanup()
        mark("stop")
        result[name] = phases
    return result


def ties_table(sizes: list[int], repeats: int = 2) -> str:
    """The cost of settling co-circular ties (engine.cocircular) in the triangulation: the
    engine's ``triangulate_sites`` as it is, and with ``settle_ties`` left out (the code before
    it), on uniform random sites (no tie: one in-circle test per edge) and on a square lattice
    (every cell a tie), for both backends; CPU time of this process, best of ``repeats``."""
    import numpy as np

    import engine.triangulation as triangulation

    settle = triangulation.settle_ties
    lines = ["| sites | data | triangulator | without settle_ties: wall / CPU s | with: wall / CPU s | "
             "settle_ties' share of CPU | triangles flipped | load avg (start, end) |",
             "|---:|---|---|---:|---:|---:|---:|---|"]
    for n in sizes:
        side = int(round(n ** 0.5))
        rng = np.random.default_rng(0)
        grid = np.meshgrid(np.arange(side, dtype=float), np.arange(side, dtype=float))
        sets = {"uniform": rng.random((2, side * side)) * side, "lattice": np.stack([a.ravel() for a in grid])}
        for kind, (x, y) in sets.items():
            sites = triangulation.unit_sites(x, y)
            for backend in ("qhull", "triangle"):
                load = os.getloadavg()[0]
                timings, flipped = {}, []

                def counted(*a):
                    changed = settle(*a)
                    flipped.append(len(changed))
                    return changed

                for label, patched in (("without", lambda *a: np.zeros(0, dtype=np.intp)), ("with", counted)):
                    best = None
                    for _ in range(repeats):
                        triangulation.settle_ties = patched
                        w0, c0 = time.perf_counter(), time.process_time()
                        tri = triangulation.triangulate_sites(sites, backend)
                        spent = (time.perf_counter() - w0, time.process_time() - c0)
                        triangulation.settle_ties = settle
                        best = spent if best is None or spent[1] < best[1] else best
                    timings[label] = best
                del tri
                (w0, c0), (w1, c1) = timings["without"], timings["with"]
                lines.append(f"| {side * side:.0e} | {kind} | {backend} | {w0:.2f} / {c0:.2f} | {w1:.2f} / {c1:.2f} | "
                             f"{(c1 - c0) / c1:+.0%} | {flipped[-1]} | {load:.1f}, {os.getloadavg()[0]:.1f} |")
                print(lines[-1], flush=True)
    return "\n".join(lines)


CASES = {"global": case_global, "dem": case_dem, "dem-threads": case_dem_threads, "dem-cluster": case_dem_cluster,
         "gdal": case_gdal, "tile": case_tile, "phases": case_phases, "dem-window": case_dem_window,
         "las-one-file": case_las_one_file, "laz-one-file": case_laz_one_file, "npy-one-file": case_npy_one_file,
         "npz-one-file": case_npz_one_file, "npz-compressed-one-file": case_npz_compressed_one_file}
ORDER = ("global", "dem", "dem-threads", "dem-cluster", "gdal", "tile", "phases", "dem-window")


def run_child(name: str, n: int, triangulator: str, workers: int, tile: int) -> dict:
    code = (f"import sys; sys.path.insert(0, {str(ROOT)!r}); sys.path.insert(0, {str(ROOT / 'benchmarks')!r})\n"
            "if __name__ == '__main__':\n"
            f"    import json, bench_tiled as b; print(json.dumps(b.CASES[{name!r}]({n}, {triangulator!r}, {workers}, {tile})))\n")
    load = os.getloadavg()[0]
    # the tile alone runs as in a worker: one OpenBLAS thread (engine.tiled.local.processes)
    blas = {"OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS", "1")} if name == "tile" else {}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(ROOT), **blas})
    if done.returncode:
        raise SystemExit(f"{name} n={n}: failed\n{done.stderr[-3000:]}")
    result = json.loads(done.stdout.strip().splitlines()[-1])
    result["load"] = [round(load, 1), round(os.getloadavg()[0], 1)]
    return result


# ------------------------------------------------------------------ the RESULTS.md table


def table(rows: list[dict]) -> str:
    def get(row, case, key, fmt="{:.1f}"):
        value = row.get(case, {}).get(key)
        return "–" if value is None else fmt.format(value)

    lines = ["| n | case | wall s | CPU s | peak MiB (per worker) | wall / global | peak / global | "
             "max error (exact terrain) | same, 2 cells from the edge | max rel. diff to global | load avg (start, end) |",
             "|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for row in rows:
        g = row.get("global", {})
        for case in ("global", "dem", "dem-threads", "dem-cluster", "gdal"):
            if case not in row:
                continue
            r = row[case]
            ratio = lambda key: ("–" if not g or case == "global" else f"{r[key] / g[key]:.2f}")  # noqa: E731
            label = {"global": "global reconstruct + grid", "dem": f"dem, processes ({row['workers']}, the default)",
                     "dem-threads": f"dem, threads ({row['workers']})",
                     "dem-cluster": f"dem, LocalCluster {row['workers']} × 1", "gdal": "gdal_grid -a linear"}[case]
            lines.append(f"| {row['n']:.0e} | {label} | {get(row, case, 'wall_s')} | {get(row, case, 'cpu_s')} | "
                         f"{get(row, case, 'peak_mib', '{:.0f}')} | {ratio('wall_s')} | {ratio('peak_mib')} | "
                         f"{get(row, case, 'max_error', '{:.1e}')} | {get(row, case, 'max_error_interior', '{:.1e}')} | "
                         f"{get(row, case, 'max_rel_diff', '{:.1e}')} | "
                         f"{r['load'][0]}, {r['load'][1]} |")
    by_n = {row["n"]: row for row in rows}
    small, large = min(by_n, default=None), max(by_n, default=None)
    if small is not None and large != small:
        for case in ("dem", "dem-threads", "dem-cluster", "gdal"):
            if case in by_n[small] and case in by_n[large]:
                a, b = by_n[small][case], by_n[large][case]
                lines.append(f"\n{case}: {large / small:.0f} × the points cost {b['wall_s'] / a['wall_s']:.1f} × the wall "
                             f"time and {b['cpu_s'] / a['cpu_s']:.1f} × the CPU (goal ×10 ± 25 %); peak per worker "
                             f"{a['peak_mib']:.0f} → {b['peak_mib']:.0f} MiB.")
    windows = [row for row in rows if "dem-window" in row]
    if windows:
        lines.append("\n`dem`'s input stage alone (`dem-window`: the passes, and the shuffle above 64 pieces a block, over "
                     "all n points, for a 512² window of the raster):\n")
        lines.append("| n | the command's peak MiB | peak per worker MiB | wall s | CPU s | load avg (start, end) |")
        lines.append("|---:|---:|---:|---:|---:|---|")
        for row in windows:
            w = row["dem-window"]
            lines.append(f"| {row['n']:.0e} | {w['main_peak_mib']:.0f} | {w['worker_peak_mib']:.0f} | {w['wall_s']:.1f} | "
                         f"{w['cpu_s']:.1f} | {w['load'][0]}, {w['load'][1]} |")
    tiles = [row for row in rows if "tile" in row]
    if tiles:
        lines.append("\nOne interior tile's task alone (after the global facts; first run, then warm: the median "
                     "of three more):\n")
        lines.append("| n | tile nodes | sites read | halo (bins) | attempts | wall s | CPU s | warm wall s | "
                     "warm CPU s | extra peak MiB |")
        lines.append("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
        for row in tiles:
            t = row["tile"]
            warm = (f"{t['warm_s']:.2f} | {t['warm_cpu_s']:.2f}" if "warm_s" in t else "– | –")
            lines.append(f"| {row['n']:.0e} | {t['nodes']} | {t['sites']} | {t['halo']} | {t['attempts']} | "
                         f"{t['tile_s']:.2f} | {t['tile_cpu_s']:.2f} | {warm} | {t['extra_peak_mib']:.0f} |")
    phased = [row for row in rows if "phases" in row]
    if phased:
        lines.append("\nWhere `dem`'s time goes (its steps one by one, `case_phases`; CPU of the process and its "
                     "workers):\n")
        lines.append("| n | scheduler | " + " | ".join(f"{p} wall / CPU s" for p in PHASES) + " | total wall / CPU s |")
        lines.append("|---:|---|" + "---:|" * (len(PHASES) + 1))
        for row in phased:
            for name, phases in row["phases"].items():
                if name == "load":
                    continue
                cells = [f"{phases[p]['wall_s']:.2f} / {phases[p]['cpu_s']:.2f}" for p in PHASES]
                wall = sum(v["wall_s"] for v in phases.values())
                spent = sum(v["cpu_s"] for v in phases.values())
                lines.append(f"| {row['n']:.0e} | {name} | " + " | ".join(cells) + f" | {wall:.2f} / {spent:.2f} |")
    return "\n".join(lines)


#: the phases of case_phases, in order ("start": the pool's start call; "stop": its shut-down)
PHASES = ("start", "first pass", "facts", "second pass", "tiles", "write", "stop")


def write_results(rows: list[dict], command: str) -> None:
    text = RESULTS.read_text()
    body = (f"{START}\n`{command}` ({time.strftime('%Y-%m-%d %H:%M', time.gmtime())} UTC, "
            f"{os.cpu_count()} cores, triangulator {rows[0]['triangulator']} on every side)\n\n{table(rows)}\n{END}")
    if START in text and END in text:
        head, rest = text.split(START, 1)
        text = head + body + rest.split(END, 1)[1]
    else:
        text = text.replace("## Tiled rasters on Dask\n", f"## Tiled rasters on Dask\n\n{body}\n", 1)
    RESULTS.write_text(text)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, nargs="+", default=[1_000_000])
    parser.add_argument("--triangulator", default="triangle", choices=("qhull", "triangle"),
                        help="the same backend on both sides [triangle]")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--tile", type=int, default=0, help="nodes along a tile's side [engine.tiled.DEFAULT_TILE]")
    parser.add_argument("--skip", nargs="*", default=[], choices=sorted(CASES), help="cases to leave out")
    parser.add_argument("--json", type=Path, help="write the measurements here too")
    parser.add_argument("--results", action="store_true", help="rewrite the table in benchmarks/RESULTS.md")
    parser.add_argument("--las", nargs="?", const=".las", choices=(".las", ".laz"),
                        help="only measure dem on one LAS (or LAZ) file of the points (las-/laz-one-file, printed)")
    parser.add_argument("--npy", action="store_true",
                        help="only measure dem on one .npy array of the points (npy-one-file, printed)")
    parser.add_argument("--npz", nargs="?", const="stored", choices=("stored", "compressed"),
                        help="only measure dem on one .npz archive of the points, np.savez (stored) or "
                        "np.savez_compressed (npz-one-file, npz-compressed-one-file, printed)")
    parser.add_argument("--ties", action="store_true",
                        help="only measure what settling co-circular ties costs the triangulation (printed)")
    args = parser.parse_args()
    if args.ties:
        print(ties_table(args.n))
        return
    if args.las or args.npy or args.npz:
        if args.npz:
            name = "npz-one-file" if args.npz == "stored" else "npz-compressed-one-file"
        else:
            name = f"{args.las[1:]}-one-file" if args.las else "npy-one-file"
        for n in args.n:
            if args.npz:
                npz_data(n, args.npz == "compressed")
            else:
                las_data(n, args.las) if args.las else npy_data(n)
            result = run_child(name, n, args.triangulator, args.workers, args.tile)
            result.pop("main_rss_timeline", None)
            print(n, name, json.dumps(result))
        return
    rows = []
    for n in args.n:
        data(n)
        for stale in WORK.glob(f"global_{n}_*.npy"):
            stale.unlink()
        row = {"n": n, "triangulator": args.triangulator, "workers": args.workers}
        for name in ORDER:
            if name in args.skip or (name == "gdal" and shutil.which("gdal_grid") is None):
                continue
            if name == "phases" and n != min(args.n):
                continue  # the profile once, at the smallest size (it runs dem twice more)
            row[name] = run_child(name, n, args.triangulator, args.workers, args.tile)
            print(n, name, json.dumps(row[name]), flush=True)
        rows.append(row)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    print(table(rows))
    if args.results:
        write_results(rows, "python benchmarks/bench_tiled.py " + " ".join(sys.argv[1:]))


if __name__ == "__main__":
    main()
