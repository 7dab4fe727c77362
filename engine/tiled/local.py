"""Dask's processes scheduler on this machine, its worker processes started once for a whole run.

The tile code first held the GIL for most of a task (the estimate beside Triangle), so on Dask's
threaded scheduler two tiles did not run at once (measured at 10⁶ points on 2 cores: CPU time =
wall time). The tile now spends most of its time in numpy and k-d tree calls that release the
GIL, and threads run in parallel too, but processes are still faster on the whole command (at
10⁶, quiet: 7.6 s against 10.5 s; at 10⁷ 65 s against 85 s, benchmarks/RESULTS.md) and hold
less per process (136–144 against 360–469 MiB). Dask's
*processes* scheduler (:func:`dask.multiprocessing.get`) runs tasks in worker
processes. By default it starts a new pool for every ``compute``; a run makes several (the
input passes, then the tiles), so :func:`processes` starts one pool for all of them (from a
fork server, :func:`start_method`), hands it to dask as its ``pool``, and stops it at the end.
Dask schedules; the pool only runs what dask submits. The workers start on a thread beside
the block's own work, and ``bezsurf dem`` reads tables (:func:`passes_on_threads`) on
:func:`threads` of its own process meanwhile: the pool then only ever runs tiles.

What crosses to a worker is small: the global facts and a source that names where the points
are (files, or the blocks the partition pass wrote, :mod:`engine.tiled.partition`); each task
reads its own points. Sources held in memory (:class:`engine.tiled.ArraySource`) would be
pickled into every task, so they keep to threads (:func:`reads_by_itself`).
"""

from __future__ import annotations

import os
from contextlib import contextmanager
from typing import Iterator


def reads_by_itself(source) -> bool:
    """Whether a tile task reads its own points from storage (so processes pay off)."""
    from engine.tiled.partition import BlockSource, TableSource
    from engine.tiled.sources import FileSource

    return isinstance(source, (FileSource, TableSource, BlockSource))


def _ready(main: int | None = None) -> None:
    """Each worker's start: dask's own initialiser (it reseeds the random state), SIGINT left to
    the main process, an exit of its own when the main process ``main`` is gone
    (:func:`_exit_with`), and the imports every tile needs, done while the main process still
    reads the input's facts."""
    import signal

    from dask.multiprocessing import initialize_worker_process

    initialize_worker_process()
    if main is not None:
        _exit_with(main)
    # Ctrl-C is the main process's to handle (it stops the pool); a worker that took it too
    # would print a traceback of its own for every running task
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _keep_freed_memory()
    import engine.tiled.tile  # noqa: F401  (numpy, scipy.spatial, the estimators and schemes)


#: seconds between a worker's checks that the main process still runs
WATCH_SECONDS = 0.5


def _exit_with(main: int) -> None:
    """End this worker once the main process ``main`` has gone, or its parent has (the fork
    server, which exits with the main process).

    A pool's workers wait on its queue for ever: when the main process is killed outright
    (SIGKILL, the OOM killer), nothing tells them, and they stayed, each holding its tile's
    memory, until killed by hand. A daemon thread looks twice a second (Linux's
    ``prctl(PR_SET_PDEATHSIG)`` fires when the *thread* that started a worker ends, which for a
    pool started from a thread of its own is long before the run ends).
    """
    import threading
    import time

    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent and _running(main):
            time.sleep(WATCH_SECONDS)
        os._exit(1)

    threading.Thread(target=watch, name="bezsurf-exit-with-main", daemon=True).start()


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's: the pid was reused, so the main process is gone
        return False
    return True


#: glibc's mallopt parameters (malloc.h) and the values a tile worker sets: blocks below 32 MiB
#: come from the heap, whose freed top is kept (up to 1 GiB) and grown 256 MiB at a time
_MALLOPT = {-3: 32 << 20, -1: 1 << 30, -2: 256 << 20}  # M_MMAP_THRESHOLD, M_TRIM_THRESHOLD, M_TOP_PAD


def _keep_freed_memory() -> bool:
    """Keep a tile's freed temporaries mapped for the next tile (glibc only; elsewhere nothing).

    By default glibc serves each large temporary (a tile's arrays are 1–30 MiB) by ``mmap`` and
    returns it to the system on ``free``, so every tile faults its pages in again: 16 tiles of
    10⁶ points, one after another, took 84 000 minor faults and 0.6–1.0 s of system time, 8 500
    and 0.1–0.5 s with these settings (benchmarks/RESULTS.md, "Tiled rasters"). Set in the
    worker, not by ``MALLOC_*`` variables in the environment, so no other process inherits them.
    Returns whether the allocator took them. A distributed cluster's workers are not touched:
    their allocator is the cluster's to set (distributed's ``nanny.pre-spawn-environ``).
    """
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("c")
    try:
        mallopt = ctypes.CDLL(name).mallopt if name else None
    except (OSError, AttributeError):  # not glibc (musl, macOS): its allocator as it is
        return False
    return mallopt is not None and all([mallopt(parameter, value) == 1 for parameter, value in _MALLOPT.items()])


def start_method():
    """How the workers start: dask's ``multiprocessing.context`` if configured; else from a
    *fork server* where there is one (the workers fork from a clean process that imported the
    tile code once), else ``spawn`` (dask's default: each worker imports it again).

    Not a plain ``fork`` of this process, though it starts workers fastest (0.4 s for two at
    load 10, against 1.9–2.1 s from the fork server and 3.7 s spawned): a fork copies the locks
    of every native thread, and libraries start their own (LAZ decompression's thread pool,
    pyarrow's); a worker forked from a pytest process that had written LAZ files hung for ever
    on such a lock.
    """
    import multiprocessing

    import dask

    configured = dask.config.get("multiprocessing.context", None)
    if configured:
        return multiprocessing.get_context(configured)
    if "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(["engine.tiled.tile"])  # ignored once the server runs
        return context
    return multiprocessing.get_context("spawn")


@contextmanager
def processes(workers: int | None = None) -> Iterator[None]:
    """Within the block, ``dask.compute`` runs on ``workers`` processes (default: all cores),
    started now and once for every ``compute`` inside.

    Tasks are handed out one at a time (dask's ``chunksize`` 1; its default, 6, batches ready
    tasks, which leaves one worker idle at the end of 16 tiles on 2 cores). The start method is
    :func:`start_method`'s.
    """
    from concurrent.futures import ProcessPoolExecutor

    import dask
    from dask.multiprocessing import get as multiprocessing_get

    from engine.background import run_beside

    count = workers or os.cpu_count() or 1
    # one BLAS thread a worker (a core each, as distributed's nanny sets), read by the fork server or
    # spawned workers as they start: OpenBLAS's idle threads spun ~50 ms on the other core after each call
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    pool = ProcessPoolExecutor(count, mp_context=start_method(), initializer=_ready, initargs=(os.getpid(),))
    # the workers start on a thread of their own (the fork server's first start imports the tile
    # code, ~0.5 s), beside the main process's own work: the block runs at once
    started = run_beside(_start, pool, count, name="bezsurf-workers")
    try:
        # the function, not its name: for a name, dask.compute imports distributed (0.25 s and
        # ~30 MiB in this process) to look for a client first
        with dask.config.set(scheduler=multiprocessing_get, pool=pool, num_workers=count, chunksize=1):
            yield
    finally:
        try:
            started.result()
        except Exception:  # a pool that broke while starting: dask has reported it, if used
            pass
        pool.shutdown(wait=True, cancel_futures=True)


def _start(pool, count: int) -> None:
    for _ in range(count):  # each submit starts a worker (up to ``count``) and waits for its fork
        pool.submit(int)


@contextmanager
def threads(workers: int | None = None) -> Iterator[None]:
    """Within the block, dask's threaded scheduler runs on a pool of ``workers`` threads of its
    own (default: all cores), set as the function (see :func:`processes`), inside
    :func:`processes` too (whose ``pool`` it replaces).

    The pool is this block's, not dask's shared one, so that a run stopped midway (Ctrl-C) can
    wait for the tasks still running on it before it removes what they write into
    (``dem``'s temporary Zarr: they went on and left a partial raster beside the target); it
    is shut down, waiting for them, when the block ends.
    """
    from concurrent.futures import ThreadPoolExecutor

    import dask
    from dask.threaded import get

    count = workers or os.cpu_count() or 1
    pool = ThreadPoolExecutor(count, thread_name_prefix="bezsurf-tile")
    try:
        with dask.config.set(scheduler=get, num_workers=count, pool=pool):
            yield
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def passes_on_threads(source) -> bool:
    """Whether the input passes run on threads of the main process, the tiles' worker processes
    starting beside them: tables (:class:`engine.tiled.partition.TableSource`), whose pieces
    are small (2¹⁸ rows) and read by pyarrow or pandas, which release the GIL. Measured at 10⁶
    points: the two passes 0.3 s on threads against 0.9 s on processes (0.45 s more to start
    them, and a second pool for the tiles: the passes leave pyarrow's libraries and buffers
    resident in their workers). LAS/LAZ files are read whole, so they stay in worker processes,
    but for a set holding a file (LAS/LAZ, ``.npy``) too large to read whole: cut into ranges of rows
    (:mod:`engine.tiled.ranges`), its passes are a table's.
    """
    from engine.tiled.ranges import too_large
    from engine.tiled.partition import TableSource
    from engine.tiled.sources import FileSource

    return isinstance(source, TableSource) or (isinstance(source, FileSource) and too_large(source))
