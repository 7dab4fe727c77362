"""The global multiquadric's cost against its size, beside one scipy RBF solve of the same size.

Run by hand (not in CI), on one BLAS thread as the test suite runs it::

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_multiquadric.py
    python benchmarks/bench_multiquadric.py          # BLAS's default threads, for comparison

``engine.multiquadric.fit_multiquadric`` searches its shape by Rippa's leave-one-out errors (one
symmetric factorisation per shape tried, one inverse per shape accepted, about 15-25 in all);
scipy's ``RBFInterpolator(kernel="multiquadric", epsilon=ε)`` solves one system for a given
shape. The ratio says what the cross-validated choice of shape costs. Sites: scipy's
``test_dense`` layout (the unit square's corners and uniform points, ``RandomState(4321)``),
values cos 2πx sin 2πy; best of 3 (2 at 904), CPU seconds (``time.process_time``) and wall.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _common  # noqa: E402,F401  (puts the repository root on sys.path)
import numpy as np  # noqa: E402
from scipy.interpolate import RBFInterpolator  # noqa: E402

from engine.multiquadric import fit_multiquadric  # noqa: E402

SIZES = (100, 300, 600, 904)


def best(run, repeat: int) -> tuple[float, float]:
    """(CPU, wall) seconds, each the best of ``repeat`` runs."""
    cpu, wall = np.inf, np.inf
    for _ in range(repeat):
        c, w = time.process_time(), time.perf_counter()
        run()
        cpu, wall = min(cpu, time.process_time() - c), min(wall, time.perf_counter() - w)
    return cpu, wall


def main(sizes: tuple[int, ...] = SIZES) -> int:
    print(f"{'sites':>6} {'ours CPU s':>11} {'ours wall s':>12} {'scipy CPU s':>12} {'ratio (CPU)':>12}  shape")
    for n in sizes:
        rng = np.random.RandomState(4321)
        sites = np.r_[np.array([(0, 0), (0, 1), (1, 0), (1, 1)], dtype=float), rng.rand(n - 4, 2)] - 0.5
        z = np.cos(2 * np.pi * sites[:, 0]) * np.sin(2 * np.pi * sites[:, 1])
        repeat = 2 if n > 600 else 3
        fit = fit_multiquadric(sites, z)
        ours = best(lambda: fit_multiquadric(sites, z), repeat)
        theirs = best(lambda: RBFInterpolator(sites, z, kernel="multiquadric", epsilon=fit.shape, degree=2), repeat)
        print(f"{n:>6} {ours[0]:>11.3f} {ours[1]:>12.3f} {theirs[0]:>12.3f} {ours[0] / theirs[0]:>12.1f}  {fit.shape:.3g}")
    return 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description="The multiquadric's fit against one scipy RBF solve, by size.")
    parser.add_argument("--sizes", type=lambda text: tuple(int(n) for n in text.split(",")), default=SIZES,
                        help="comma-separated site counts, each ≥ 5 (default 100,300,600,904)")
    raise SystemExit(main(parser.parse_args().sizes))
