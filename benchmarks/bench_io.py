"""Loading a multi-million-point file: time and peak memory of ``engine.load``.

Run by hand (not part of the test suite; it writes ~130 MB to a temporary directory)::

    python benchmarks/bench_io.py            # 2e6 points
    python benchmarks/bench_io.py 500000     # another size

For each format it reports the wall time of ``load`` and the peak of memory allocated during
it (tracemalloc, which numpy reports its buffers to), against the size of the result itself
(``3 n`` float64). A reader that copies the data twice would peak at 2x the result or more;
the text reader's peak is the result plus one chunk of lines.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _common  # noqa: E402,F401  (puts the repository root on sys.path)
import numpy as np  # noqa: E402

import engine  # noqa: E402


def make_files(directory: Path, n: int) -> dict[str, Path]:
    rng = np.random.default_rng(0)
    points = rng.random((n, 3))
    files = {"csv": directory / "points.csv", "npy": directory / "points.npy", "xyz": directory / "points.xyz"}
    with open(files["csv"], "w") as handle:
        handle.write("x,y,z\n")
        np.savetxt(handle, points, delimiter=",", fmt="%.9f")
    np.savetxt(files["xyz"], points, fmt="%.9f")
    np.save(files["npy"], points)
    return files


def measure(path: Path) -> tuple[float, float, int]:
    start = time.perf_counter()
    data = engine.load(path, progress=False)
    seconds = time.perf_counter() - start
    del data
    tracemalloc.start()
    data = engine.load(path, progress=False)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return seconds, peak / 2**20, data.n


def main(n: int = 2_000_000) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        files = make_files(Path(tmp), n)
        result_mb = 3 * n * 8 / 2**20
        print(f"{n} points; the result itself is {result_mb:.0f} MiB")
        print(f"{'format':8} {'file MiB':>9} {'seconds':>8} {'peak MiB':>9} {'peak/result':>12}")
        for name, path in files.items():
            seconds, peak, count = measure(path)
            assert count == n
            size = path.stat().st_size / 2**20
            print(f"{name:8} {size:9.0f} {seconds:8.2f} {peak:9.0f} {peak / result_mb:12.2f}")


def _count(text: str) -> int:
    """A point count such as ``500000`` or ``2e6``."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (value >= 1 and value == int(value)):
        raise argparse.ArgumentTypeError(f"not a whole number of points ≥ 1: {text!r}")
    return int(value)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description="Time and peak memory of engine.load on csv, npy and xyz files.")
    parser.add_argument("n", nargs="?", type=_count, default=2_000_000, help="points (default 2e6)")
    main(parser.parse_args().n)
