"""The multiquadric's dense solves on one BLAS thread (engine/blas_threads.py) against the
process's default BLAS threads, side by side in one run.

Each build runs in a fresh child interpreter with ``OPENBLAS_NUM_THREADS`` unset (OpenBLAS
then takes every core); "default threads" replaces ``engine.blas_threads.one_blas_thread`` by a
context that does nothing. Reports wall and CPU seconds (best of ``--repeats``), the load
average, and the ratio default / one thread::

    python benchmarks/bench_blas_threads.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import _common  # noqa: F401  (puts the repository root on sys.path)

#: (estimator, sites): the default's multiquadric at its largest, and the opt-in ones
CASES = (("auto", 300), ("multiquadric", 1000), ("mq-projected", 600))


def child(estimator: str, n: int, limited: bool) -> dict:
    import contextlib

    import engine
    import engine.blas_threads
    import engine.multiquadric
    import engine.projection

    if not limited:
        for module in (engine.multiquadric, engine.projection):
            module.one_blas_thread = contextlib.nullcontext
    x, y = engine.datasets.uniform(n, seed=1)
    z = engine.functions()["franke"](x, y)
    wall, cpu = time.perf_counter(), time.process_time()
    engine.reconstruct(x, y, z, estimator=estimator)
    return {"wall": time.perf_counter() - wall, "cpu": time.process_time() - cpu}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        print(json.dumps(child(*json.loads(args.child))))
        return 0
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    print(f"load average at start {os.getloadavg()[0]:.1f}, {os.cpu_count()} cores")
    print("| estimator | sites | one thread: wall s | CPU s | default threads: wall s | CPU s | wall ratio |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for estimator, n in CASES:
        best = {}
        for limited in (True, False):
            runs = []
            for _ in range(args.repeats):
                out = subprocess.run([sys.executable, __file__, "--child", json.dumps([estimator, n, limited])],
                                     env=env, capture_output=True, text=True, check=True).stdout
                runs.append(json.loads(out.strip().splitlines()[-1]))
            best[limited] = {k: min(r[k] for r in runs) for k in ("wall", "cpu")}
        one, default = best[True], best[False]
        print(f"| {estimator} | {n} | {one['wall']:.2f} | {one['cpu']:.2f} | {default['wall']:.2f} | "
              f"{default['cpu']:.2f} | {default['wall'] / one['wall']:.1f} |")
    print(f"load average at end {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
