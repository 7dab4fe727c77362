"""Tiled rasters (``engine.tiled``, ``bezsurf dem``) against the global reconstruct + grid.

Uniform random terrain, n points on [0, √n]² (one point per unit area), raster with cell 1
(about n nodes). Each case runs in a fresh interpreter so that its peak resident memory
(``ru_maxrss``) is its own:

* ``global``: ``engine.reconstruct(x, y, z).grid(xs, ys)`` on the same nodes;
* ``tiled``: ``engine.tiled.grid(...).compute()`` on dask's threaded scheduler (2 threads),
  checked equal to the global raster when both ran (max relative difference printed);
* ``tile``: one interior tile's task alone (sites read, halo, time, peak memory above the
  process after the global facts).

    python benchmarks/bench_tiled.py --n 1000000 --tile 512 --json tiled.json
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def points(n: int, seed: int = 0):
    import numpy as np

    rng = np.random.default_rng(seed)
    side = float(np.sqrt(n))
    x, y = rng.random((2, n)) * side
    return x, y, 50 + 10 * np.sin(x / 37) * np.cos(y / 53) + 0.01 * x, side


def maxrss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def case_global(n: int, tile: int, triangulator: str = "qhull") -> dict:
    import numpy as np

    import engine

    x, y, z, side = points(n)
    base = maxrss_mib()
    t0 = time.perf_counter()
    surf = engine.reconstruct(x, y, z, triangulator=triangulator)
    t1 = time.perf_counter()
    xs = 0 + (np.arange(int(np.ceil(side))) + 0.5)
    ys = side - (np.arange(int(np.ceil(side))) + 0.5)
    values = surf.grid(xs, ys)
    t2 = time.perf_counter()
    np.save(f"/tmp/bench_tiled_global_{n}_{triangulator}.npy", values)
    return {"build_s": t1 - t0, "grid_s": t2 - t1, "wall_s": t2 - t0, "peak_mib": maxrss_mib(), "data_mib": base}


def case_tiled(n: int, tile: int, triangulator: str = "qhull", workers: int = 2) -> dict:
    import dask
    import numpy as np

    import engine.tiled as tiled

    x, y, z, side = points(n)
    base = maxrss_mib()
    t0 = time.perf_counter()
    prepared = tiled.prepare((x, y, z), cell=1.0, bounds=(0, 0, side, side), tile=tile, triangulator=triangulator)
    t1 = time.perf_counter()
    dem = tiled.as_dataarray(prepared)
    with dask.config.set(scheduler="threads", num_workers=workers):
        values = dem.data.compute()
    t2 = time.perf_counter()
    out = {"prepare_s": t1 - t0, "tiles_s": t2 - t1, "wall_s": t2 - t0, "peak_mib": maxrss_mib(),
           "data_mib": base, "tiles": prepared.tiles, "shape": list(values.shape)}
    reference = Path(f"/tmp/bench_tiled_global_{n}_{triangulator}.npy")
    if reference.exists():
        ref = np.load(reference)
        if ref.shape == values.shape:
            inside = ~np.isnan(ref)
            out["same_nan"] = bool(np.array_equal(np.isnan(ref), np.isnan(values)))
            out["max_rel_diff"] = float(np.max(np.abs(values[inside] - ref[inside]) / np.abs(ref[inside])))
    return out


def case_tile(n: int, tile: int, triangulator: str = "qhull") -> dict:
    import engine.tiled as tiled
    from engine.tiled.tile import tile_values

    x, y, z, side = points(n)
    prepared = tiled.prepare((x, y, z), cell=1.0, bounds=(0, 0, side, side), tile=tile, triangulator=triangulator)
    rows, cols = prepared.layout.chunks()
    r, c = len(rows) // 2, len(cols) // 2
    del x, y, z
    base = maxrss_mib()
    stats: dict = {}
    t0 = time.perf_counter()
    tile_values(prepared.facts, prepared.layout, prepared.source, r, c, stats)
    elapsed = time.perf_counter() - t0
    return {"tile_s": elapsed, "nodes": rows[r] * cols[c], "extra_peak_mib": maxrss_mib() - base, **stats}


CASES = {"global": case_global, "tiled": case_tiled, "tile": case_tile}


def run_child(name: str, n: int, tile: int, triangulator: str) -> dict:
    code = (f"import sys; sys.path.insert(0, {str(ROOT)!r}); sys.path.insert(0, {str(ROOT / 'benchmarks')!r}); "
            f"import json, bench_tiled as b; print(json.dumps(b.CASES[{name!r}]({n}, {tile}, {triangulator!r})))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    if done.returncode:
        raise SystemExit(f"{name} n={n}: failed\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, nargs="+", default=[1_000_000])
    parser.add_argument("--tile", type=int, default=512)
    parser.add_argument("--triangulator", default="qhull", choices=("qhull", "triangle"),
                        help="the same backend on both sides")
    parser.add_argument("--skip-global", action="store_true", help="only the tiled cases (e.g. at 10^7)")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    results = []
    for n in args.n:
        row = {"n": n, "tile": args.tile, "triangulator": args.triangulator}
        for name in ("global", "tiled", "tile"):
            if name == "global" and args.skip_global:
                continue
            row[name] = run_child(name, n, args.tile, args.triangulator)
            print(n, name, json.dumps(row[name]), flush=True)
        if "global" in row:
            row["wall_ratio"] = row["tiled"]["wall_s"] / row["global"]["wall_s"]
            row["peak_ratio"] = row["tiled"]["peak_mib"] / row["global"]["peak_mib"]
            print(n, "ratios", f"wall {row['wall_ratio']:.2f}", f"peak {row['peak_ratio']:.2f}", flush=True)
        results.append(row)
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
