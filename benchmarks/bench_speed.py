"""Build time, evaluation time and peak memory against scipy, at 10⁴–10⁶ uniform sites.

Run by hand (not in CI)::

    python benchmarks/bench_speed.py                          # n = 1e4, 1e5, 1e6 (several minutes)
    python benchmarks/bench_speed.py --sizes 1e4,1e5          # smaller
    python benchmarks/bench_speed.py --json speed.json --markdown speed.md
    python benchmarks/bench_speed.py --skip-slow speed.json   # reuse CT's ~100 s random-query run at 1e6

Every step runs in a fresh child interpreter (``--child``) so its peak memory can be read from
``resource.getrusage(RUSAGE_SELF).ru_maxrss``, which sees Qhull's C allocations (tracemalloc does
not). A step's memory is that peak minus the child's resident size just before the step (after
the imports and the input arrays); the absolute peak is recorded too. Times are wall-clock
``time.perf_counter``, best of a few repeats at 10⁴ and 10⁵, one run at 10⁶.

Sites: ``engine.datasets.uniform(n, seed=0)``, values Franke's function. Queries: 10⁶ uniform
random points (seed 1) and a 1000 × 1000 grid over the sites' bounding box.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _common  # noqa: E402

HERE = Path(__file__).resolve()
QUERIES = 1_000_000
GRID = 1000
TARGET_BUILD = 1.3  # ours / Delaunay
TARGET_RANDOM = 20.0  # CT time / ours time at 1e6
TARGET_GRID = 1.0  # CT time / ours time ≥ this
SLOW_N = 1_000_000


# =========================================================================== child side


def _current_rss_mib() -> float:
    """Resident set size now (Linux /proc/self/statm), in MiB."""
    import os

    with open("/proc/self/statm") as fh:
        pages = int(fh.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def run_child(spec: dict) -> dict:
    """Run one step and return its measurements (called in a fresh interpreter)."""
    import numpy as np
    from scipy.interpolate import CloughTocher2DInterpolator
    from scipy.spatial import Delaunay

    import engine

    imports_rss = _common.max_rss_mib()
    n = int(spec["n"])
    repeats = int(spec.get("repeats", 1))
    x, y = engine.datasets.uniform(n, seed=0)
    franke = engine.functions()["franke"]
    z = franke(x, y)
    points = np.column_stack([x, y])
    out: dict = {"imports_maxrss_mib": imports_rss}

    def mark() -> float:
        return _current_rss_mib()

    step = spec["step"]
    base = mark()
    out["baseline_rss_mib"] = base
    if step == "delaunay":
        out["seconds"], _ = _common.best_time(lambda: Delaunay(points), repeats)
    elif step == "delaunay_unit":
        from engine.triangulation import Normalization

        norm = Normalization.fit(x, y)
        unit = np.column_stack(norm.to_unit(x, y))
        out["seconds"], _ = _common.best_time(lambda: Delaunay(unit), repeats)
    elif step == "ct_build":
        out["seconds"], _ = _common.best_time(lambda: CloughTocher2DInterpolator(points, z), repeats)
    elif step == "ours_build":
        build = lambda: engine.reconstruct(x, y, z, estimator=spec.get("estimator"), scheme=spec.get("scheme"))  # noqa: E731
        out["seconds"], surf = _common.best_time(build, repeats)
        out["residual"] = surf.residual()
    elif step == "ours_stages":
        out["stages"] = _stages(engine, x, y, z, spec.get("estimator"), spec.get("scheme"))
    elif step in ("ct_eval", "ours_eval"):
        out.update(_evaluation(step, spec, points, x, y, z, franke, repeats))
    else:
        raise SystemExit(f"unknown step {step!r}")
    out["maxrss_mib"] = _common.max_rss_mib()
    out["peak_mib"] = out["maxrss_mib"] - base
    return out


def _stages(engine, x, y, z, estimator, scheme) -> dict:
    """Time each stage of ``engine.reconstruct`` separately (the same calls, in order)."""
    from engine.registry import default_registry
    from engine.triangulation import triangulate
    from engine.validation import validate_sites

    registry = default_registry()
    est = registry.get("estimators", estimator or engine.DEFAULT_ESTIMATOR)
    sch = registry.get("schemes", scheme or engine.DEFAULT_SCHEME)
    times = {}
    t = time.perf_counter()
    xs, ys, zs = validate_sites(x, y, z)
    times["validate"] = time.perf_counter() - t
    t = time.perf_counter()
    tri = triangulate(xs, ys)  # reconstruct overlaps this with the estimate below
    times["triangulate"] = time.perf_counter() - t
    t = time.perf_counter()
    g, _ = est.estimate(tri, zs)
    times["estimate"] = time.perf_counter() - t
    t = time.perf_counter()
    sch.build(tri, zs, g)
    times["build net"] = time.perf_counter() - t
    return times


def _evaluation(step, spec, points, x, y, z, franke, repeats) -> dict:
    """Build once, then time random-query and grid evaluation (first call and best of repeats)."""
    import numpy as np

    import engine

    out: dict = {}
    rng = np.random.default_rng(1)
    q = rng.random((QUERIES, 2))
    xs = np.linspace(x.min(), x.max(), GRID)
    ys = np.linspace(y.min(), y.max(), GRID)
    t = time.perf_counter()
    if step == "ct_eval":
        from scipy.interpolate import CloughTocher2DInterpolator

        interp = CloughTocher2DInterpolator(points, z)
        out["build_seconds"] = time.perf_counter() - t
        # scipy computes the per-simplex barycentric transforms lazily, on the first
        # evaluation: time that one-off set-up on its own so both timings below are warm.
        t = time.perf_counter()
        interp.tri.transform  # noqa: B018
        out["setup_seconds"] = time.perf_counter() - t
        random_eval = lambda: interp(q)  # noqa: E731
        gx, gy = np.meshgrid(xs, ys)
        grid_eval = lambda: interp(gx, gy)  # noqa: E731
    else:
        surf = engine.reconstruct(x, y, z, estimator=spec.get("estimator"), scheme=spec.get("scheme"))
        random_eval = lambda: surf(q)  # noqa: E731
        grid_eval = lambda: surf.grid(xs, ys)  # noqa: E731
        out["build_seconds"] = time.perf_counter() - t
    out["after_build_maxrss_mib"] = _common.max_rss_mib()
    truth_q = franke(q[:, 0], q[:, 1])
    if spec.get("random", True):
        t = time.perf_counter()
        values = random_eval()
        out["random_first_seconds"] = time.perf_counter() - t
        rep = int(spec.get("random_repeats", repeats))
        out["random_seconds"] = (min(out["random_first_seconds"], _common.best_time(random_eval, rep - 1)[0])
                                 if rep > 1 else out["random_first_seconds"])
        values = np.asarray(values, dtype=float).ravel()
        out["random_nan"] = int(np.isnan(values).sum())
        out["random_max_error"] = float(np.nanmax(np.abs(values - truth_q)))
        out["random_checksum"] = float(np.nansum(values))
    t = time.perf_counter()
    zg = grid_eval()
    out["grid_first_seconds"] = time.perf_counter() - t
    # The grid is cheap: always at least two calls, so both sides are compared warm (CT's lazy
    # set-up is timed apart; ours, the first call, is shown in brackets).
    grid_repeats = max(repeats, 2)
    out["grid_seconds"] = min(out["grid_first_seconds"], _common.best_time(grid_eval, grid_repeats - 1)[0])
    gx, gy = np.meshgrid(xs, ys)
    zg = np.asarray(zg, dtype=float)
    out["grid_nan"] = int(np.isnan(zg).sum())
    out["grid_max_error"] = float(np.nanmax(np.abs(zg - franke(gx, gy))))
    return out


# =========================================================================== parent side


def child(spec: dict, timeout: float | None = None) -> dict:
    """Run one step in a fresh interpreter and parse its JSON answer."""
    cmd = [sys.executable, str(HERE), "--child", json.dumps(spec)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        raise RuntimeError(f"step {spec} failed:\n{proc.stderr[-3000:]}")
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    result.update(spec)
    return result


def repeats_for(n: int) -> int:
    return 5 if n <= 10_000 else (3 if n <= 100_000 else 1)


def plan(sizes: list[int], estimators: list[str], schemes: list[str], default_est: str, default_sch: str,
         skip_slow: dict | None) -> list[dict]:
    import engine

    limits = {name: e.parameters.get("max_sites", math.inf) for name, e in engine.estimators().items()}
    steps: list[dict] = []
    for n in sizes:
        r = repeats_for(n)
        steps.append({"step": "delaunay", "n": n, "repeats": r})
        steps.append({"step": "delaunay_unit", "n": n, "repeats": r})
        steps.append({"step": "ct_build", "n": n, "repeats": r})
        steps.append({"step": "ours_build", "n": n, "repeats": r, "estimator": default_est, "scheme": default_sch})
        steps.append({"step": "ours_stages", "n": n, "estimator": default_est, "scheme": default_sch})
        if n <= 100_000:
            for e in estimators:
                if n > limits.get(e, math.inf):
                    continue  # dense O(n³) (multiquadric, mq-projected, cv-select): it refuses more sites
                if e != default_est:
                    steps.append({"step": "ours_build", "n": n, "repeats": r, "estimator": e, "scheme": default_sch})
            for s in schemes:
                if s != default_sch:
                    steps.append({"step": "ours_build", "n": n, "repeats": r, "estimator": default_est, "scheme": s})
        steps.append({"step": "ours_eval", "n": n, "repeats": r, "estimator": default_est, "scheme": default_sch})
        slow = n >= SLOW_N
        reuse = skip_slow is not None and slow
        steps.append({"step": "ct_eval", "n": n, "repeats": r, "random": not reuse,
                      "random_repeats": 1 if n >= 100_000 else r})
    return steps


def reused_ct_random(path: str, n: int) -> dict | None:
    """CT's random-query measurement at ``n`` from a previous run's JSON."""
    data = json.loads(Path(path).read_text())
    for s in data.get("steps", []):
        if s["step"] == "ct_eval" and s["n"] == n and "random_seconds" in s:
            return {k: s[k] for k in s if k.startswith("random_")} | {"random_reused_from": path,
                                                                       "random_reused_date": data["machine"]["date"]}
    return None


def summarise(steps: list[dict], default_est: str, default_sch: str) -> list[dict]:
    """Per n: the headline numbers, ratios and verdicts."""
    rows = []
    for n in sorted({s["n"] for s in steps}):
        at = [s for s in steps if s["n"] == n]

        def one(step, **kw):
            for s in at:
                if s["step"] == step and all(s.get(k) == v for k, v in kw.items()):
                    return s
            return None

        d = one("delaunay")
        du = one("delaunay_unit")
        ct = one("ct_build")
        ours = one("ours_build", estimator=default_est, scheme=default_sch)
        oe = one("ours_eval")
        ce = one("ct_eval")
        row = {"n": n}
        if d and ct and ours:
            row.update(delaunay_s=d["seconds"], ct_build_s=ct["seconds"], ours_build_s=ours["seconds"],
                       build_ratio=ours["seconds"] / d["seconds"], ct_ratio=ct["seconds"] / d["seconds"],
                       delaunay_mib=d["peak_mib"], ct_mib=ct["peak_mib"], ours_mib=ours["peak_mib"],
                       memory_ratio=ours["peak_mib"] / ct["peak_mib"])
            if du:
                row.update(delaunay_unit_s=du["seconds"], build_ratio_unit=ours["seconds"] / du["seconds"])
        if oe and ce:
            row.update(ours_random_s=oe.get("random_seconds"), ct_random_s=ce.get("random_seconds"),
                       ours_grid_s=oe["grid_seconds"], ct_grid_s=ce["grid_seconds"],
                       ours_random_first_s=oe.get("random_first_seconds"),
                       ours_grid_first_s=oe.get("grid_first_seconds"),
                       ct_random_reused=ce.get("random_reused_from"), ct_setup_s=ce.get("setup_seconds"))
            if oe.get("random_seconds") and ce.get("random_seconds"):
                row["random_speedup"] = ce["random_seconds"] / oe["random_seconds"]
                row["random_speedup_first"] = ce["random_seconds"] / oe["random_first_seconds"]
            row["grid_speedup"] = ce["grid_seconds"] / oe["grid_seconds"]
            row["grid_speedup_first"] = ce["grid_seconds"] / oe["grid_first_seconds"]
            row["nan_agree"] = (oe.get("random_nan") == ce.get("random_nan")) and oe["grid_nan"] == ce["grid_nan"]
        rows.append(row)
    return rows


def verdict(ok: bool | None) -> str:
    return "n/a" if ok is None else ("PASS" if ok else "MISS")


#: below this, a step's peak is within the noise floor of the method (the import high-water mark)
MEMORY_FLOOR_MIB = 50.0


def memory_verdict(r: dict) -> str:
    if max(r["ct_mib"], r["ours_mib"]) < MEMORY_FLOOR_MIB:
        return "(floor)"
    return verdict(r["memory_ratio"] <= 1.0)


def print_tables(console, steps: list[dict], summary: list[dict], default_est: str, default_sch: str) -> None:
    from rich.table import Table

    f = _common.fmt
    console.print("\n[bold]Build[/bold]: seconds (best of repeats; 1 run at 1e6) and peak memory above baseline, MiB")
    t = Table()
    for c in ("n", "Delaunay s", "Delaunay unit s", "CT build s", "ours s", "ours/Delaunay", "target ≤ 1.3",
              "ours/Del. unit", "CT/Delaunay",
              "Delaunay MiB", "CT MiB", "ours MiB", "ours/CT mem", "target ≤ 1"):
        t.add_column(c, justify="right")
    for r in summary:
        if "build_ratio" not in r:
            continue
        t.add_row(f"{r['n']:.0e}", f(r["delaunay_s"]), f(r.get("delaunay_unit_s", math.nan)), f(r["ct_build_s"]),
                  f(r["ours_build_s"]), f"{r['build_ratio']:.2f}", verdict(r["build_ratio"] <= TARGET_BUILD),
                  f"{r.get('build_ratio_unit', math.nan):.2f}", f"{r['ct_ratio']:.2f}",
                  f"{r['delaunay_mib']:.0f}", f"{r['ct_mib']:.0f}", f"{r['ours_mib']:.0f}",
                  f"{r['memory_ratio']:.2f}", memory_verdict(r))
    console.print(t)

    console.print("\n[bold]Evaluation[/bold]: 1e6 random queries and a 1000×1000 grid, seconds. CT warm "
                  "(+ its one-off lazy barycentric-transform set-up); ours best of repeats \\[first call, incl. the "
                  "lazy bucket index]; speedup = CT warm / ours best (one run at 1e6, so first call)")
    t = Table()
    for c in ("n", "CT random s", "ours random s", "speedup", "target ≥ 20× at 1e6", "CT grid s", "ours grid s",
              "speedup", "target ≥ 1×", "NaN agree"):
        t.add_column(c, justify="right")
    for r in summary:
        if "grid_speedup" not in r:
            continue
        sp = r.get("random_speedup")
        ct_random = f(r["ct_random_s"]) + (" (reused)" if r.get("ct_random_reused") else "") if r.get("ct_random_s") else "-"
        ct_random += f" +{f(r['ct_setup_s'])}" if r.get("ct_setup_s") is not None else ""
        t.add_row(f"{r['n']:.0e}", ct_random,
                  f"{f(r['ours_random_s'])} [{f(r['ours_random_first_s'])}]" if r.get("ours_random_s") else "-",
                  f"{sp:.1f}×" if sp else "-",
                  verdict(sp >= TARGET_RANDOM if sp else None) if r["n"] >= SLOW_N else "-",
                  f(r["ct_grid_s"]), f"{f(r['ours_grid_s'])} [{f(r['ours_grid_first_s'])}]",
                  f"{r['grid_speedup']:.2f}×", verdict(r["grid_speedup"] >= TARGET_GRID), str(r.get("nan_agree")))
    console.print(t)

    console.print("\n[bold]Build per estimator and scheme[/bold] (seconds, peak MiB above baseline)")
    t = Table()
    for c in ("n", "estimator", "scheme", "s", "× Delaunay", "MiB"):
        t.add_column(c, justify="right")
    for s in steps:
        if s["step"] != "ours_build":
            continue
        d = next(x for x in steps if x["step"] == "delaunay" and x["n"] == s["n"])
        is_default = s["estimator"] == default_est and s["scheme"] == default_sch
        t.add_row(f"{s['n']:.0e}", s["estimator"], s["scheme"], f(s["seconds"]), f"{s['seconds'] / d['seconds']:.2f}",
                  f"{s['peak_mib']:.0f}", style="bold" if is_default else None)
    console.print(t)

    console.print("\n[bold]Stages of the default build[/bold] (seconds, one run each, each stage alone; "
                  "in reconstruct the estimate runs beside triangulate, so the build is less than the sum)")
    t = Table()
    stage_rows = [s for s in steps if s["step"] == "ours_stages"]
    names = list(stage_rows[0]["stages"]) if stage_rows else []
    for c in ["n", *names, "total"]:
        t.add_column(c, justify="right")
    for s in stage_rows:
        total = sum(s["stages"].values())
        t.add_row(f"{s['n']:.0e}", *(f"{f(v)} ({100 * v / total:.0f}%)" for v in s["stages"].values()), f(total))
    console.print(t)

    console.print("\n[bold]Sanity[/bold]: max |S − franke| on the queries (ours vs CT)")
    t = Table()
    for c in ("n", "ours random", "CT random", "ours grid", "CT grid", "NaN random ours/CT", "NaN grid ours/CT"):
        t.add_column(c, justify="right")
    for n in sorted({s["n"] for s in steps}):
        oe = next((s for s in steps if s["step"] == "ours_eval" and s["n"] == n), None)
        ce = next((s for s in steps if s["step"] == "ct_eval" and s["n"] == n), None)
        if oe and ce:
            t.add_row(f"{n:.0e}", f(oe.get("random_max_error", math.nan)), f(ce.get("random_max_error", math.nan)),
                      f(oe["grid_max_error"]), f(ce["grid_max_error"]),
                      f"{oe.get('random_nan')}/{ce.get('random_nan')}", f"{oe['grid_nan']}/{ce['grid_nan']}")
    console.print(t)


def markdown(steps: list[dict], summary: list[dict], default_est: str, default_sch: str) -> str:
    f = _common.fmt
    out = ["#### Build time and peak memory (default `%s × %s`)\n" % (default_est, default_sch),
           "| n | Delaunay s | Delaunay, unit coords s | CT build s | ours s | ours / Delaunay (≤ 1.3) "
           "| ours / Delaunay unit | CT / Delaunay | Delaunay MiB | CT MiB | ours MiB | ours / CT memory (≤ 1) |",
           "|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---|"]
    for r in summary:
        if "build_ratio" in r:
            out.append(f"| {r['n']:.0e} | {f(r['delaunay_s'])} | {f(r.get('delaunay_unit_s', math.nan))} | "
                       f"{f(r['ct_build_s'])} | {f(r['ours_build_s'])} | "
                       f"{r['build_ratio']:.2f} {verdict(r['build_ratio'] <= TARGET_BUILD)} | "
                       f"{r.get('build_ratio_unit', math.nan):.2f} | {r['ct_ratio']:.2f} | "
                       f"{r['delaunay_mib']:.0f} | {r['ct_mib']:.0f} | {r['ours_mib']:.0f} | "
                       f"{r['memory_ratio']:.2f} {memory_verdict(r)} |")
    out += ["", "#### Evaluation: 10⁶ random queries and a 1000 × 1000 grid\n",
            "| n | CT random s | ours random s [first call] | speedup (≥ 20× at 1e6) | CT grid s | "
            "ours grid s [first call] | speedup (≥ 1×) | NaN pattern agrees |",
            "|---:|---:|---:|---|---:|---:|---|---|"]
    for r in summary:
        if "grid_speedup" not in r:
            continue
        sp = r.get("random_speedup")
        ct_random = (f(r["ct_random_s"]) + (" (reused)" if r.get("ct_random_reused") else "")) if r.get("ct_random_s") else "-"
        ct_random += f" (+{f(r['ct_setup_s'])} set-up)" if r.get("ct_setup_s") is not None else ""
        target = verdict(sp >= TARGET_RANDOM if sp else None) if r["n"] >= SLOW_N else ""
        out.append(f"| {r['n']:.0e} | {ct_random} | "
                   f"{f(r['ours_random_s']) if r.get('ours_random_s') else '-'} [{f(r.get('ours_random_first_s'))}] | "
                   f"{f'{sp:.1f}×' if sp else '-'} {target} | {f(r['ct_grid_s'])} | "
                   f"{f(r['ours_grid_s'])} [{f(r['ours_grid_first_s'])}] | {r['grid_speedup']:.2f}× "
                   f"{verdict(r['grid_speedup'] >= TARGET_GRID)} | {r.get('nan_agree')} |")
    out += ["", "#### Build per estimator and scheme\n", "| n | estimator | scheme | s | × Delaunay | MiB |",
            "|---:|---|---|---:|---:|---:|"]
    for s in steps:
        if s["step"] == "ours_build":
            d = next(x for x in steps if x["step"] == "delaunay" and x["n"] == s["n"])
            bold = "**" if (s["estimator"] == default_est and s["scheme"] == default_sch) else ""
            out.append(f"| {s['n']:.0e} | {bold}{s['estimator']}{bold} | {bold}{s['scheme']}{bold} | {f(s['seconds'])} | "
                       f"{s['seconds'] / d['seconds']:.2f} | {s['peak_mib']:.0f} |")
    stage_rows = [s for s in steps if s["step"] == "ours_stages"]
    if stage_rows:
        names = list(stage_rows[0]["stages"])
        out += ["", "#### Stages of the default build (one run each, each stage alone: in `reconstruct` an estimator "
                "that needs only the sites runs beside Qhull, so the build takes less than the sum)\n", "| n | " + " | ".join(names) + " | total |",
                "|---:|" + "---:|" * (len(names) + 1)]
        for s in stage_rows:
            total = sum(s["stages"].values())
            out.append(f"| {s['n']:.0e} | " + " | ".join(f"{f(v)} s ({100 * v / total:.0f}%)" for v in s["stages"].values())
                       + f" | {f(total)} s |")
    out += ["", "#### Sanity: max |S − franke| over the queries, and NaN counts (outside the hull)\n",
            "| n | ours random | CT random | ours grid | CT grid | NaN random ours / CT | NaN grid ours / CT |",
            "|---:|---:|---:|---:|---:|---:|---:|"]
    for n in sorted({s["n"] for s in steps}):
        oe = next((s for s in steps if s["step"] == "ours_eval" and s["n"] == n), None)
        ce = next((s for s in steps if s["step"] == "ct_eval" and s["n"] == n), None)
        if oe and ce:
            out.append(f"| {n:.0e} | {f(oe.get('random_max_error', math.nan))} | {f(ce.get('random_max_error', math.nan))} | "
                       f"{f(oe['grid_max_error'])} | {f(ce['grid_max_error'])} | {oe.get('random_nan')} / {ce.get('random_nan')} | "
                       f"{oe['grid_nan']} / {ce['grid_nan']} |")
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", default="1e4,1e5,1e6", help="comma-separated site counts (default 1e4,1e5,1e6)")
    parser.add_argument("--skip-slow", metavar="JSON", help="reuse CT's random-query time at 1e6 from this earlier --json")
    parser.add_argument("--json", metavar="FILE", help="write all measurements as JSON (updated after every step)")
    parser.add_argument("--markdown", metavar="FILE", help="also write the tables as markdown")
    parser.add_argument("--from-json", metavar="FILE", help="print the tables (and --markdown) of an earlier --json run")
    parser.add_argument("--child", metavar="SPEC", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)

    if args.child:
        print(json.dumps(run_child(json.loads(args.child))))
        return 0

    from rich.console import Console

    import engine

    console = Console(width=None if sys.stdout.isatty() else 200, emoji=False, highlight=False)
    if args.from_json:
        data = json.loads(Path(args.from_json).read_text())
        console.print(f"[bold]bench_speed[/bold] (from {args.from_json}) {data['machine']['date']}: "
                      f"{_common.describe_machine(data['machine'])}")
        default_est, default_sch = next((s["estimator"], s["scheme"]) for s in data["steps"] if s["step"] == "ours_eval")
        summary = summarise(data["steps"], default_est, default_sch)
        print_tables(console, data["steps"], summary, default_est, default_sch)
        if args.markdown:
            Path(args.markdown).write_text(markdown(data["steps"], summary, default_est, default_sch))
        return 0
    info = _common.machine_info()
    console.print(f"[bold]bench_speed[/bold] {info['date']}: {_common.describe_machine(info)}")
    sizes = [int(float(s)) for s in args.sizes.split(",") if s.strip()]
    default_est, default_sch = engine.DEFAULT_ESTIMATOR, engine.DEFAULT_SCHEME
    reuse = None
    if args.skip_slow:
        reuse = {n: reused_ct_random(args.skip_slow, n) for n in sizes if n >= SLOW_N}
        missing = [n for n, v in reuse.items() if v is None]
        if missing:
            parser.error(f"--skip-slow {args.skip_slow}: no CT random-query measurement at n = {missing}")
    steps_plan = plan(sizes, list(engine.estimators()), list(engine.schemes()), default_est, default_sch, reuse)
    done: list[dict] = []
    started = time.perf_counter()
    command = "python benchmarks/bench_speed.py " + " ".join(argv if argv is not None else sys.argv[1:])
    for spec in steps_plan:
        t = time.perf_counter()
        result = child(spec)
        if spec["step"] == "ct_eval" and not spec["random"] and reuse:
            result.update(reuse[spec["n"]])
        done.append(result)
        label = " ".join(str(spec.get(k)) for k in ("estimator", "scheme") if spec.get(k))
        console.log(f"n={spec['n']:.0e} {spec['step']} {label}: {time.perf_counter() - t:.1f} s wall, "
                    f"peak {result['peak_mib']:.0f} MiB")
        _common.write_json(args.json, {"machine": info, "command": command, "steps": done, "partial": True})
    summary = summarise(done, default_est, default_sch)
    print_tables(console, done, summary, default_est, default_sch)
    info["loadavg_at_end"] = [round(v, 2) for v in __import__("os").getloadavg()]
    console.print(f"total {time.perf_counter() - started:.0f} s; load average at end {info['loadavg_at_end']}")
    _common.write_json(args.json, {"machine": info, "command": command, "steps": done, "summary": summary})
    if args.markdown:
        Path(args.markdown).write_text(markdown(done, summary, default_est, default_sch))
    return 0


if __name__ == "__main__":
    sys.exit(main())
