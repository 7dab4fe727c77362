"""One BLAS thread for the engine's small dense solves.

The multiquadric's shape search factors and inverts one dense ``(n + 6)²`` system per shape
(``n`` ≤ 2000, :mod:`engine.multiquadric`). OpenBLAS splits such calls over every core, and
its threads spin while they wait for one another: on a 2-core machine already busy, or beside
the engine's own Qhull thread (``reconstruct`` estimates while it triangulates), they mostly
wait. Measured on this project's 2-core machine at load 12 (benchmarks/RESULTS.md, "BLAS
threads"): the default build at 300 sites took 0.27 s on the wall on one BLAS thread and
1.2–3.4 s on two; the multiquadric at 1000 sites 4.0 s and 28.9 s.

So those solves run on one thread, whatever the process's default, through threadpoolctl.
OpenBLAS's count is process-wide; threadpoolctl (3.8 and later) lets one Python thread at a
time change it and ignores the others meanwhile, so overlapping fits in several threads cannot
restore each other's counts out of order, and a limit the caller set with threadpoolctl in
another thread stays in force.
"""

from __future__ import annotations

import threading

from threadpoolctl import ThreadpoolController

_controller: ThreadpoolController | None = None
_controller_lock = threading.Lock()


def one_blas_thread():
    """A context manager: the block runs with every loaded BLAS library on one thread."""
    global _controller
    with _controller_lock:
        if _controller is None:  # scans the loaded libraries once, after scipy's are in
            _controller = ThreadpoolController()
    return _controller.limit(limits=1, user_api="blas")
