"""Accuracy of every estimator × scheme against scipy and matplotlib, side by side.

Run by hand (not in CI)::

    python benchmarks/bench_accuracy.py            # full run (a few minutes)
    python benchmarks/bench_accuracy.py --quick    # table1 and halton:100 only, small scans
    python benchmarks/bench_accuracy.py --json acc.json --markdown acc.md

Protocol (Franke 1979; Renka & Cline 1984): sample each of the six test functions at the sites,
reconstruct, and measure the maximum and RMS absolute error on the 33 × 33 grid over the sites'
bounding box, counting only grid nodes inside the convex hull. Our surfaces are measured with
``engine.errors``; the references on the same grid nodes, inside the hull as scipy's
``Delaunay.find_simplex`` decides (the nodes each method actually covered are counted and any
difference is reported).

References: scipy ``CloughTocher2DInterpolator``, matplotlib ``CubicTriInterpolator``
(``kind='min_E'`` and ``'geom'``, on a ``matplotlib.tri.Triangulation`` of the same points) and
scipy ``RBFInterpolator(kernel='thin_plate_spline')`` (global, dense: small sets only).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import types
import warnings
from functools import partial
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _common  # noqa: E402  (puts the repository root on sys.path)
import numpy as np  # noqa: E402
from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

import engine  # noqa: E402
from engine.datasets import clustered  # noqa: E402
from engine.derivatives import estimate_polyharmonic, estimate_weighted  # noqa: E402

GRID = 33
FULL_SETS = ("table1", "halton:100", "halton:1000")
LARGE_SETS = ("uniform:10000", "uniform:100000")
CUBIC_KS = (10, 13, 17, 20, 25)
RBF_KS = (20, 30, 40, 50)
SCAN_SETS = ("table1", "halton:100", "halton:1000", "uniform:10000")
CROSSOVER_NS = (100, 150, 200, 300, 400, 500, 1000)
REFERENCES_SMALL = ("scipy CT", "mpl min_E", "mpl geom", "scipy RBF tps")
REFERENCES_LARGE = ("scipy CT", "mpl min_E")


def default_label() -> str:
    return f"{engine.DEFAULT_ESTIMATOR} × {engine.DEFAULT_SCHEME}"


# --------------------------------------------------------------------------- grid and references


class GridProtocol:
    """The 33 × 33 grid over the sites' bounding box and which nodes lie inside the hull."""

    def __init__(self, x: np.ndarray, y: np.ndarray, grid: int = GRID):
        from scipy.spatial import Delaunay

        self.xs = np.linspace(x.min(), x.max(), grid)
        self.ys = np.linspace(y.min(), y.max(), grid)
        self.gx, self.gy = np.meshgrid(self.xs, self.ys)
        self.points = np.column_stack([x, y])
        self.delaunay = Delaunay(self.points)
        self.inside = self.delaunay.find_simplex(np.column_stack([self.gx.ravel(), self.gy.ravel()])) >= 0
        self.inside = self.inside.reshape(self.gx.shape)

    def errors(self, approx: np.ndarray, truth: np.ndarray) -> tuple[float, float, int]:
        """(max, rms, nodes used): nodes inside the hull where the method gave a value. A method
        that leaves an inside node undefined shows it in the node count."""
        approx = np.ma.filled(np.ma.asarray(approx, dtype=float), np.nan)
        diff = np.abs(approx - truth)
        use = self.inside & np.isfinite(diff)
        if not use.any():
            return math.nan, math.nan, 0
        d = diff[use]
        return float(d.max()), float(np.sqrt(np.mean(d * d))), int(use.sum())


def reference_grid_values(name: str, proto: GridProtocol, z: np.ndarray, mpl_tri) -> np.ndarray:
    """One reference interpolant's values on the protocol grid."""
    from scipy.interpolate import CloughTocher2DInterpolator, RBFInterpolator

    if name == "scipy CT":
        return CloughTocher2DInterpolator(proto.delaunay, z)(proto.gx, proto.gy)
    if name in ("mpl min_E", "mpl geom"):
        from matplotlib.tri import CubicTriInterpolator

        kind = name.split()[1]
        return CubicTriInterpolator(mpl_tri, z, kind=kind)(proto.gx, proto.gy)
    if name == "scipy RBF tps":
        rbf = RBFInterpolator(proto.points, z, kernel="thin_plate_spline")
        out = rbf(np.column_stack([proto.gx.ravel(), proto.gy.ravel()])).reshape(proto.gx.shape)
        return out
    raise ValueError(name)


# --------------------------------------------------------------------------- one data set


def measure_set(spec: str, ours: list[tuple[str, str]], exact_schemes: list[str], references: tuple[str, ...],
                console: Console) -> dict:
    """Errors of every method on one data set: {'rows': [{method, kind, f: {max, rms, nodes}}]}."""
    import matplotlib.tri as mtri

    x, y = engine.datasets.sites(spec)
    proto = GridProtocol(x, y)
    mpl_tri = mtri.Triangulation(x, y)
    functions = engine.functions()
    rows: list[dict] = []

    def add(method: str, kind: str, fname: str, err: tuple[float, float, int], seconds: float) -> None:
        row = next((r for r in rows if r["method"] == method), None)
        if row is None:
            row = {"method": method, "kind": kind, "functions": {}, "seconds": 0.0}
            rows.append(row)
        row["functions"][fname] = {"max": err[0], "rms": err[1], "nodes": err[2]}
        row["seconds"] += seconds

    for fname, f in functions.items():
        z = f(x, y)
        truth = f(proto.gx, proto.gy)
        for est, sch in ours:
            started = time.perf_counter()
            surf = engine.reconstruct(x, y, z, estimator=est, scheme=sch)
            e = engine.errors(surf, f, grid=GRID)
            add(f"{est} × {sch}", "ours", fname, (e.max_error, e.rms_error, e.points), time.perf_counter() - started)
        if f.gradient is not None:
            grads = f.gradient(x, y)
            for sch in exact_schemes:
                started = time.perf_counter()
                surf = engine.reconstruct(x, y, z, scheme=sch, gradients=grads)
                e = engine.errors(surf, f, grid=GRID)
                add(f"exact × {sch}", "exact", fname, (e.max_error, e.rms_error, e.points), time.perf_counter() - started)
        for ref in references:
            started = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                values = reference_grid_values(ref, proto, z, mpl_tri)
            add(ref, "reference", fname, proto.errors(values, truth), time.perf_counter() - started)
        console.log(f"{spec}: {fname} done")
    return {"data": spec, "n": len(x), "inside_nodes": int(proto.inside.sum()), "rows": rows}


def wins(result: dict, rivals: tuple[str, ...] = ("scipy CT", "mpl min_E")) -> dict:
    """On how many functions the default beats every rival (strictly), in max and in RMS."""
    by_name = {r["method"]: r for r in result["rows"]}
    ours = by_name[default_label()]["functions"]
    out = {"max": 0, "rms": 0, "functions": len(ours), "lost_max": [], "lost_rms": []}
    for fname, err in ours.items():
        for metric in ("max", "rms"):
            if all(err[metric] < by_name[r]["functions"][fname][metric] for r in rivals):
                out[metric] += 1
            else:
                out[f"lost_{metric}"].append(fname)
    return out


# --------------------------------------------------------------------------- parameter scans


def private_registry(estimators: list) -> "engine.registry.Registry":
    """A private registry with the built-ins and the benchmark's temporary ``estimators``,
    registered as a plugin like anyone's."""

    class BenchmarkEstimators:
        @engine.hookimpl
        def bezsurf_derivative_estimators(self, register):
            for estimator in estimators:
                register(estimator)

    return engine.registry.build_registry([("bench_accuracy", BenchmarkEstimators(), "benchmarks/bench_accuracy.py")],
                                          entry_points=False, warn=False)


def scan_parameters(sets: tuple[str, ...], cubic_ks, rbf_ks, console: Console) -> dict:
    """Mean log10 max (and RMS) error over the six functions, per neighbour count and data set,
    with the default scheme, through temporary estimators in a private registry."""
    names: list[tuple[str, str, int]] = []
    scanned: list[engine.DerivativeEstimator] = []
    for k in cubic_ks:
        name = f"cubic-k{k}"
        scanned.append(engine.DerivativeEstimator(name=name, estimate=partial(estimate_weighted, k=k, degree=3)))
        names.append((name, "cubic", k))
    for k in rbf_ks:
        name = f"rbf-k{k}"
        scanned.append(engine.DerivativeEstimator(
            name=name, estimate=partial(estimate_polyharmonic, k=k, power=3, degree=2)))
        names.append((name, "rbf", k))

    @engine.hookimpl
    def bezsurf_derivative_estimators(register):
        for estimator in scanned:
            register(estimator)

    table: dict[str, dict[str, dict[str, float]]] = {name: {} for name, _, _ in names}
    registry = engine.registry.Registry(on_problem=lambda text: None)
    scan = types.ModuleType("scan")
    scan.bezsurf_derivative_estimators = bezsurf_derivative_estimators
    registry.register(scan, "scan")
    engine.registry.set_default_registry(registry)
    try:
        for spec in sets:
            x, y = engine.datasets.sites(spec)
            for name, _, _ in names:
                logs_max, logs_rms = [], []
                for f in engine.functions().values():
                    surf = engine.reconstruct(x, y, f(x, y), estimator=name)
                    e = engine.errors(surf, f, grid=GRID)
                    logs_max.append(math.log10(e.max_error))
                    logs_rms.append(math.log10(e.rms_error))
                table[name][spec] = {"max": float(np.mean(logs_max)), "rms": float(np.mean(logs_rms))}
            console.log(f"scan {spec} done")
    finally:
        engine.registry.set_default_registry(None)
    return {"sets": list(sets), "rows": [{"estimator": fam, "k": k, "name": name, "scores": table[name]}
                                         for name, fam, k in names]}


def scan_crossover(ns, console: Console) -> dict:
    """Where ``auto`` should switch from the global ``multiquadric`` to the local ``cubic``:
    both on halton:N (default scheme), mean log10 max / RMS error over the six functions, on
    how many functions cubic wins, and the mean build time of each."""
    from engine.derivatives import AUTO_GLOBAL_LIMIT

    rows = []
    for n in ns:
        x, y = engine.datasets.halton(n)
        errs, seconds = {}, {}
        for est in ("cubic", "multiquadric"):
            start = time.perf_counter()
            surfs = [(engine.reconstruct(x, y, f(x, y), estimator=est), f) for f in engine.functions().values()]
            seconds[est] = (time.perf_counter() - start) / len(surfs)
            errs[est] = [engine.errors(surf, f, grid=GRID) for surf, f in surfs]
        row = {"n": n, "seconds": seconds}
        for est, es in errs.items():
            row[est] = {"max": float(np.mean([math.log10(e.max_error) for e in es])),
                        "rms": float(np.mean([math.log10(e.rms_error) for e in es]))}
        row["cubic_wins_max"] = sum(a.max_error < b.max_error for a, b in zip(errs["cubic"], errs["multiquadric"]))
        row["cubic_wins_rms"] = sum(a.rms_error < b.rms_error for a, b in zip(errs["cubic"], errs["multiquadric"]))
        row["auto_uses"] = "multiquadric" if n <= AUTO_GLOBAL_LIMIT else "cubic"
        rows.append(row)
        console.log(f"crossover halton:{n} done")
    return {"limit": AUTO_GLOBAL_LIMIT, "rows": rows}


# --------------------------------------------------------------------------- coarse families (issue 12)

#: the harder functions, on [0, 1]², from the literature: Renka & Brown (1999, ACM TOMS 792,
#: "Algorithm 792: accuracy tests of ACM algorithms for interpolation of scattered data in the
#: plane"), their F7, F8 and F10, plus four of the kinds issue 12 names
HARD_FUNCTIONS = {
    # Renka & Brown F7: oscillatory, 1.6 periods each way
    "rb-oscillating": lambda x, y: 2 * np.cos(10 * x) * np.sin(10 * y) + np.sin(10 * x * y),
    # Renka & Brown F8: ridges along x = 1/2 and y = 1/2
    "rb-ridges": lambda x, y: (np.exp(-(5 - 10 * x) ** 2 / 2) + 0.75 * np.exp(-(5 - 10 * y) ** 2 / 2)
                               + 0.75 * np.exp(-(5 - 10 * x) ** 2 / 2) * np.exp(-(5 - 10 * y) ** 2 / 2)),
    # Renka & Brown F10: damped radial wave
    "rb-wave": lambda x, y: (np.exp(-0.04 * np.hypot(80 * x - 40, 90 * y - 45))
                             * np.cos(0.15 * np.hypot(80 * x - 40, 90 * y - 45))),
    # a steep front (Franke's cliff at more than twice the slope)
    "front": lambda x, y: np.tanh(20 * (y - x)),
    # two periods of oscillation each way
    "waves": lambda x, y: np.cos(4 * np.pi * x) * np.cos(4 * np.pi * y),
    # a narrow peak, off the sites' centre (width 0.1)
    "peak": lambda x, y: np.exp(-50 * ((x - 0.35) ** 2 + (y - 0.6) ** 2)),
    # large curvature at the boundary x = 0 (f_xx = 64 there, 0.02 at x = 1)
    "boundary": lambda x, y: np.exp(-8 * x),
}


COARSE_SETS = {
    "table1 (36)": lambda: engine.datasets.table1(),
    "halton:64": lambda: engine.datasets.halton(64),
    "uniform:50 (seed 3)": lambda: engine.datasets.uniform(50, seed=3),
    "clustered:60": lambda: clustered(60),
    "halton:100": lambda: engine.datasets.halton(100),
}


def holes_sites() -> tuple[np.ndarray, np.ndarray]:
    """A 9 × 9 grid on the unit square with two rectangular holes cut out (one inside, one at the
    edge y = 0): gridded data with gaps, 68 sites."""
    g = np.linspace(0, 1, 9)
    X, Y = (a.ravel() for a in np.meshgrid(g, g))
    hole = ((X > 0.2) & (X < 0.55) & (Y > 0.3) & (Y < 0.65)) | ((X > 0.6) & (X < 0.85) & (Y > 0.05) & (Y < 0.3))
    return X[~hole].copy(), Y[~hole].copy()


#: node sets no rule of auto was chosen on (``--coarse --holdout``): two more clustered seeds and
#: a grid with holes, the same 13 functions, to check the coarse verdict does not pass by luck
HOLDOUT_SETS = {
    "clustered:60 (seed 1)": lambda: clustered(60, seed=1),
    "clustered:45 (seed 2)": lambda: clustered(45, seed=2),
    "grid 9x9 with holes (68)": holes_sites,
}
#: auto's candidates, measured each on its own to check that auto is never far behind the best
CANDIDATE_ESTIMATORS = ("multiquadric", "min-energy", "energy", "cubic")


def coarse_functions() -> dict:
    """Franke's six (the registry's) and the harder ones above: name -> f(x, y)."""
    out = {name: f for name, f in engine.functions().items()}
    out.update(HARD_FUNCTIONS)
    return out


def measure_coarse(console: Console, sets: dict | None = None) -> dict:
    """Every coarse set × function: the default, each of auto's candidates (through a private
    registry), scipy CT and matplotlib min_E, max and RMS error on the 33 × 33 grid (inside
    the hull), and build seconds."""
    import matplotlib.tri as mtri
    from engine import multiquadric, selection

    # each candidate as registered: the multiquadric with its fitted function (the 4-split full
    # element), the others reduced
    registry = private_registry([
        engine.DerivativeEstimator(
            name=f"candidate-{name}",
            estimate=(lambda nm: lambda tri, z: selection._ESTIMATES[nm](selection._Fold(tri, z)))(name),
            fitted=multiquadric.fitted_function if name == "multiquadric" else None)
        for name in CANDIDATE_ESTIMATORS])
    engine.registry.set_default_registry(registry)
    cases = []
    try:
        for spec, make in (COARSE_SETS if sets is None else sets).items():
            x, y = make()
            proto = GridProtocol(x, y)
            mpl_tri = mtri.Triangulation(x, y)
            for fname, f in coarse_functions().items():
                z = f(x, y)
                truth = f(proto.gx, proto.gy)
                case = {"data": spec, "n": len(x), "function": fname, "errors": {}, "seconds": {}}

                def record(label, values, seconds):
                    e = proto.errors(values, truth)
                    case["errors"][label] = {"max": e[0], "rms": e[1]}
                    case["seconds"][label] = seconds

                for label, est in [("default", None)] + [(c, f"candidate-{c}") for c in CANDIDATE_ESTIMATORS]:
                    started = time.perf_counter()
                    surf = engine.reconstruct(x, y, z, estimator=est)
                    seconds = time.perf_counter() - started
                    record(label, surf.grid(proto.xs, proto.ys), seconds)
                for ref in ("scipy CT", "mpl min_E"):
                    started = time.perf_counter()
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        values = reference_grid_values(ref, proto, z, mpl_tri)
                    record(ref, values, time.perf_counter() - started)
                tri = engine.triangulation.triangulate(x, y)
                started = time.perf_counter()
                case["chosen"] = selection.select_estimator(tri, z)
                # cv-select's surface is the chosen candidate's (tests/engine/test_selection.py)
                case["errors"]["cv-select"] = case["errors"][case["chosen"]]
                case["seconds"]["cv-select"] = time.perf_counter() - started + case["seconds"][case["chosen"]]
                cases.append(case)
            console.log(f"coarse {spec} done")
    finally:
        engine.registry.set_default_registry(None)
    return {"cases": cases, "summary": summarise_coarse(cases)}


def summarise_coarse(cases: list[dict]) -> dict:
    """For the default and for cv-select: win rates against both references, median ratio to
    the better of them, and the worst ratio to the best of the candidates."""
    out = {}
    for method in ("default", "cv-select") + CANDIDATE_ESTIMATORS:
        out[method] = {}
        for metric in ("max", "rms"):
            ratios = [c["errors"][method][metric] / min(c["errors"]["scipy CT"][metric], c["errors"]["mpl min_E"][metric])
                      for c in cases]
            to_best = [c["errors"][method][metric] / min(c["errors"][k][metric] for k in CANDIDATE_ESTIMATORS)
                       for c in cases]
            out[method][metric] = {
                "wins": int(sum(r < 1 for r in ratios)), "cases": len(cases),
                "median_ratio": float(np.median(ratios)),
                "worst_to_best_candidate": float(max(to_best)),
                "over_1_25": [f"{c['data']} {c['function']}" for c, r in zip(cases, to_best) if r > 1.25],
            }
    return out


def markdown_coarse(result: dict) -> str:
    cases, summary = result["cases"], result["summary"]
    out = ["| data | function | default max | CT max | min_E max | ratio | default RMS | CT RMS | min_E RMS | ratio | default / best candidate (max, RMS) | cv-select chose | its ratio (max, RMS) | build s (default, cv-select, CT, min_E) |",
           "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|"]
    for c in cases:
        e, sec = c["errors"], c["seconds"]
        cells = [c["data"], c["function"]]
        to_best = []
        for metric in ("max", "rms"):
            ref = min(e["scipy CT"][metric], e["mpl min_E"][metric])
            r = e["default"][metric] / ref
            cells += [_common.fmt(e["default"][metric]), _common.fmt(e["scipy CT"][metric]),
                      _common.fmt(e["mpl min_E"][metric]), f"**{r:.2f}**" if r < 1 else f"{r:.2f}"]
            to_best.append(e["default"][metric] / min(e[k][metric] for k in CANDIDATE_ESTIMATORS))
        cv = [e["cv-select"][m] / min(e["scipy CT"][m], e["mpl min_E"][m]) for m in ("max", "rms")]
        cells += [f"{to_best[0]:.2f}, {to_best[1]:.2f}", c["chosen"], f"{cv[0]:.2f}, {cv[1]:.2f}",
                  f"{sec['default']:.3f}, {sec['cv-select']:.2f}, {sec['scipy CT']:.3f}, {sec['mpl min_E']:.3f}"]
        out.append("| " + " | ".join(cells) + " |")
    out.append("")
    out.append("| method | max: wins over both | median ratio | worst / best candidate | RMS: wins over both | median ratio | worst / best candidate |")
    out.append("|---|---:|---:|---:|---:|---:|---:|")
    for method, by_metric in summary.items():
        cells = []
        for metric in ("max", "rms"):
            s = by_metric[metric]
            cells += [f"{s['wins']}/{s['cases']} ({100 * s['wins'] / s['cases']:.0f} %)", f"{s['median_ratio']:.2f}",
                      f"{s['worst_to_best_candidate']:.2f}"]
        out.append(f"| {method} | " + " | ".join(cells) + " |")
    out.append("")
    for method in ("default", "cv-select"):
        for metric in ("max", "rms"):
            over = summary[method][metric]["over_1_25"]
            out.append(f"- {method}, {metric}: more than 1.25 × the best candidate on {len(over)} cases"
                       + (f": {', '.join(over)}" if over else ""))
    return "\n".join(out)


def print_coarse(console: Console, result: dict) -> None:
    console.print("\n[bold]Coarse families (issue 12): default vs scipy CT and matplotlib min_E[/bold]")
    console.print(markdown_coarse(result))


# --------------------------------------------------------------------------- output


def committed_k() -> dict[str, int]:
    from engine import derivatives

    return {"cubic": derivatives.CUBIC_NEIGHBOURS, "rbf": derivatives.SPLINE_NEIGHBOURS}


def print_set(console: Console, result: dict) -> None:
    fnames = list(result["rows"][0]["functions"])
    console.print(f"\n[bold]{result['data']}[/bold] (n = {result['n']}): max | RMS error on the {GRID}×{GRID} grid, "
                  f"{result['inside_nodes']} nodes in the hull; (n) = nodes covered when fewer; green = best non-exact")
    table = Table()
    table.add_column("method")
    for fname in fnames:
        table.add_column(f"{fname}\nmax", justify="right")
        table.add_column("\nrms", justify="right")
    table.add_column("s", justify="right")
    best = {(fn, m): min(r["functions"][fn][m] for r in result["rows"] if r["kind"] != "exact")
            for fn in fnames for m in ("max", "rms")}
    for row in result["rows"]:
        is_default = row["method"] == default_label()
        cells = []
        for fn in fnames:
            for m in ("max", "rms"):
                err = row["functions"][fn]
                text = _common.fmt(err[m])
                if err["nodes"] != result["inside_nodes"]:
                    text += f" ({err['nodes']})"
                if row["kind"] != "exact" and err[m] == best[(fn, m)]:
                    text = f"[green]{text}[/green]"
                cells.append(text)
        name = row["method"] + (" (default)" if is_default else "")
        table.add_row(name, *cells, f"{row['seconds']:.2f}",
                      style="bold reverse" if is_default else ("dim" if row["kind"] == "exact" else None))
    console.print(table)


def print_wins(console: Console, results: list[dict]) -> None:
    console.print(f"\n[bold]Default ({default_label()}) beats BOTH scipy CT and matplotlib min_E[/bold] "
                  "(target ≥ 5 of 6 each)")
    table = Table()
    for col in ("data", "n", "max wins", "RMS wins", "max lost on", "RMS lost on", "verdict"):
        table.add_column(col)
    for r in results:
        w = r["wins"]
        ok = w["max"] >= 5 and w["rms"] >= 5
        table.add_row(r["data"], str(r["n"]), f"{w['max']}/{w['functions']}", f"{w['rms']}/{w['functions']}",
                      ", ".join(w["lost_max"]) or "-", ", ".join(w["lost_rms"]) or "-",
                      "[green]PASS[/green]" if ok else "[red]MISS[/red]")
    console.print(table)


def print_scan(console: Console, scan: dict) -> None:
    committed = committed_k()
    for metric in ("max", "rms"):
        console.print(f"\n[bold]Neighbour counts: mean log10 {metric} error over the six functions[/bold] "
                      f"(scheme {engine.DEFAULT_SCHEME}; lower is better; * = committed; k is capped at n - 1 / n)")
        table = Table()
        table.add_column("estimator")
        for spec in scan["sets"]:
            table.add_column(spec, justify="right")
        for family in ("cubic", "rbf"):
            rows = [r for r in scan["rows"] if r["estimator"] == family]
            best = {spec: min(r["scores"][spec][metric] for r in rows) for spec in scan["sets"]}
            for r in rows:
                cells = []
                for spec in scan["sets"]:
                    v = r["scores"][spec][metric]
                    cells.append(f"[green]{v:.3f}[/green]" if v == best[spec] else f"{v:.3f}")
                star = " *" if committed[family] == r["k"] else ""
                table.add_row(f"{family} k={r['k']}{star}", *cells)
        console.print(table)


def print_crossover(console: Console, cross: dict) -> None:
    console.print(f"\n[bold]auto's switch from multiquadric (mq) to cubic[/bold] (halton:N, scheme "
                  f"{engine.DEFAULT_SCHEME}; committed AUTO_GLOBAL_LIMIT = {cross['limit']}): mean log10 error "
                  "over six functions, build seconds per function")
    table = Table()
    for col in ("n", "cubic max", "mq max", "cubic rms", "mq rms", "cubic wins max", "cubic wins rms",
                "cubic s", "mq s", "auto uses"):
        table.add_column(col, justify="right")
    for r in cross["rows"]:
        table.add_row(str(r["n"]), f"{r['cubic']['max']:.3f}", f"{r['multiquadric']['max']:.3f}",
                      f"{r['cubic']['rms']:.3f}", f"{r['multiquadric']['rms']:.3f}", f"{r['cubic_wins_max']}/6",
                      f"{r['cubic_wins_rms']}/6", f"{r['seconds']['cubic']:.3g}",
                      f"{r['seconds']['multiquadric']:.3g}", r["auto_uses"])
    console.print(table)


def markdown(results: list[dict], scan: dict | None, cross: dict | None = None) -> str:
    """The same tables as GitHub markdown, for RESULTS.md."""
    out: list[str] = []
    for r in results:
        fnames = list(r["rows"][0]["functions"])
        out.append(f"#### {r['data']} (n = {r['n']}, {r['inside_nodes']} grid nodes in the hull)\n")
        for metric in ("max", "rms"):
            out.append(f"{metric.upper() if metric == 'rms' else 'Max'} error:\n")
            out.append("| method | " + " | ".join(fnames) + " |")
            out.append("|---|" + "---:|" * len(fnames))
            best = {fn: min(x["functions"][fn][metric] for x in r["rows"] if x["kind"] != "exact") for fn in fnames}
            for row in r["rows"]:
                is_default = row["method"] == default_label()
                cells = []
                for fn in fnames:
                    err = row["functions"][fn]
                    text = _common.fmt(err[metric])
                    if err["nodes"] != r["inside_nodes"]:
                        text += f" [{err['nodes']} nodes]"
                    if row["kind"] != "exact" and err[metric] == best[fn]:
                        text = f"_{text}_"
                    if is_default:
                        text = f"**{text}**"
                    cells.append(text)
                name = f"**{row['method']} (default)**" if is_default else row["method"]
                out.append(f"| {name} | " + " | ".join(cells) + " |")
            out.append("")
    out.append(f"#### Win counts: default ({default_label()}) strictly below BOTH scipy CT and matplotlib min_E\n")
    out.append("| data | n | max wins | RMS wins | max lost on | RMS lost on | target ≥ 5/6 each |")
    out.append("|---|---:|---:|---:|---|---|---|")
    for r in results:
        w = r["wins"]
        ok = w["max"] >= 5 and w["rms"] >= 5
        out.append(f"| {r['data']} | {r['n']} | {w['max']}/{w['functions']} | {w['rms']}/{w['functions']} | "
                   f"{', '.join(w['lost_max']) or '-'} | {', '.join(w['lost_rms']) or '-'} | {'PASS' if ok else 'MISS'} |")
    out.append("")
    if scan:
        committed = committed_k()
        for metric in ("max", "rms"):
            out.append(f"#### Neighbour counts: mean log10 {metric} error over six functions "
                       f"(scheme {engine.DEFAULT_SCHEME}; lower is better; * committed; _best_ per column)\n")
            out.append("| estimator | " + " | ".join(scan["sets"]) + " |")
            out.append("|---|" + "---:|" * len(scan["sets"]))
            for family in ("cubic", "rbf"):
                rows = [x for x in scan["rows"] if x["estimator"] == family]
                best = {s: min(x["scores"][s][metric] for x in rows) for s in scan["sets"]}
                for x in rows:
                    cells = [f"_{x['scores'][s][metric]:.3f}_" if x["scores"][s][metric] == best[s]
                             else f"{x['scores'][s][metric]:.3f}" for s in scan["sets"]]
                    star = " *" if committed[family] == x["k"] else ""
                    out.append(f"| {family} k={x['k']}{star} | " + " | ".join(cells) + " |")
            out.append("")
    if cross:
        out.append(f"#### auto's switch from multiquadric (mq) to cubic (halton:N, scheme {engine.DEFAULT_SCHEME}; "
                   f"committed AUTO_GLOBAL_LIMIT = {cross['limit']}): mean log10 error over six functions, "
                   "build seconds per function\n")
        out.append("| n | cubic max | mq max | cubic RMS | mq RMS | cubic wins (max) | cubic wins (RMS) | cubic s | mq s | auto uses |")
        out.append("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|")
        for r in cross["rows"]:
            out.append(f"| {r['n']} | {r['cubic']['max']:.3f} | {r['multiquadric']['max']:.3f} | {r['cubic']['rms']:.3f} | "
                       f"{r['multiquadric']['rms']:.3f} | {r['cubic_wins_max']}/6 | {r['cubic_wins_rms']}/6 | "
                       f"{r['seconds']['cubic']:.3g} | {r['seconds']['multiquadric']:.3g} | {r['auto_uses']} |")
        out.append("")
    return "\n".join(out)


# --------------------------------------------------------------------------- long strips

#: functions of the square's coordinates (u, v) sampled on a strip stretched along u
STRIP_FUNCTIONS = {
    "quadratic": lambda u, v: 1 + 2 * u - 3 * v + 0.5 * u * u - 2 * u * v + 4 * v * v,
    "sin 3u + (v-0.3)^2": lambda u, v: np.sin(3 * u) + (v - 0.3) ** 2,
}
STRIP_ASPECTS = (1e3, 1e4, 1e6, 1e7)


STRIP_CANDIDATES = ("default", "cubic", "scipy CT", "mpl min_E")


def _strip_values(name: str, x, y, z, gx, gy) -> np.ndarray:
    """One candidate's values at the grid ``(gx, gy)`` from the sites ``(x, y, z)``."""
    from matplotlib.tri import CubicTriInterpolator
    from matplotlib.tri import Triangulation as MplTriangulation
    from scipy.interpolate import CloughTocher2DInterpolator

    if name == "default":
        return engine.reconstruct(x, y, z)(gx, gy)
    if name == "cubic":
        return engine.reconstruct(x, y, z, estimator="cubic")(gx, gy)
    if name == "scipy CT":
        return CloughTocher2DInterpolator(np.column_stack([x, y]), z)(gx, gy)
    return np.ma.filled(CubicTriInterpolator(MplTriangulation(x, y), z, kind="min_E")(gx, gy), np.nan)


def measure_strips(console: Console) -> list[dict]:
    """Halton sites of the unit square stretched ``aspect`` times along x and rotated by 0.7
    rad, no ``rescale``: max error on the square's 33 × 33 grid (inside the hull) of the default,
    the cubic fit, scipy CT and matplotlib min_E."""
    angle = 0.7
    c, s = np.cos(angle), np.sin(angle)
    gu, gv = np.meshgrid(np.linspace(0, 1, GRID), np.linspace(0, 1, GRID))
    rows = []
    for fname, f in STRIP_FUNCTIONS.items():
        for aspect in STRIP_ASPECTS:
            for n in (50, 200):
                u, v = engine.datasets.halton(n)
                x, y = c * aspect * u - s * v, s * aspect * u + c * v
                gx, gy = c * aspect * gu - s * gv, s * aspect * gu + c * gv
                z, truth = f(u, v), f(gu, gv)
                row = {"function": fname, "aspect": aspect, "n": n}
                for name in STRIP_CANDIDATES:
                    try:
                        with warnings.catch_warnings():
                            warnings.simplefilter("ignore")
                            row[name] = float(np.nanmax(np.abs(_strip_values(name, x, y, z, gx, gy) - truth)))
                    except Exception as exc:  # a reference that cannot take the strip at all
                        row[name] = f"{type(exc).__name__}"
                rows.append(row)
                console.log(f"strip {fname} {aspect:.0e} n={n}: " + ", ".join(f"{k} {row[k]}" for k in STRIP_CANDIDATES))
    return rows


def markdown_strips(rows: list[dict]) -> str:
    names = STRIP_CANDIDATES
    lines = ["| function | aspect | n | " + " | ".join(names) + " |", "|---|---:|---:|" + "---:|" * len(names)]
    for r in rows:
        cells = [f"{r[k]:.2g}" if isinstance(r[k], float) else r[k] for k in names]
        lines.append(f"| {r['function']} | {r['aspect']:.0e} | {r['n']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


# --------------------------------------------------------------------------- main


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="table1 and halton:100 only; small scans; no large n")
    parser.add_argument("--no-scan", action="store_true", help="skip the neighbour-count scan")
    parser.add_argument("--no-large", action="store_true", help="skip uniform:10000 and uniform:100000")
    parser.add_argument("--coarse", action="store_true", help="only the coarse families of issue 12 (5 sets x 13 functions)")
    parser.add_argument("--holdout", action="store_true",
                        help="with --coarse: the held-out node sets (HOLDOUT_SETS) instead of the five")
    parser.add_argument("--strips", action="store_true",
                        help="only sites on long strips (10^3 to 10^7 : 1, rotated, no rescale)")
    parser.add_argument("--json", metavar="FILE", help="also write all numbers as JSON")
    parser.add_argument("--markdown", metavar="FILE", help="also write the tables as markdown")
    args = parser.parse_args(argv)

    console = Console(width=None if sys.stdout.isatty() else 220, emoji=False, highlight=False)
    info = _common.machine_info()
    console.print(f"[bold]bench_accuracy[/bold] {info['date']}: {_common.describe_machine(info)}")
    started = time.perf_counter()
    if args.strips:
        strips = measure_strips(console)
        console.print(markdown_strips(strips))
        _common.write_json(args.json, {"machine": info, "grid": GRID, "default": default_label(), "strips": strips,
                                       "seconds": time.perf_counter() - started})
        if args.markdown:
            Path(args.markdown).write_text(markdown_strips(strips) + "\n")
        return 0
    if args.coarse:
        coarse = measure_coarse(console, HOLDOUT_SETS if args.holdout else None)
        print_coarse(console, coarse)
        _common.write_json(args.json, {"machine": info, "grid": GRID, "default": default_label(), "coarse": coarse,
                                       "seconds": time.perf_counter() - started})
        if args.markdown:
            Path(args.markdown).write_text(markdown_coarse(coarse) + "\n")
        return 0

    ests = list(engine.estimators())
    schs = list(engine.schemes())
    ours = [(e, s) for e in ests for s in schs]
    sets = FULL_SETS[:2] if args.quick else FULL_SETS
    results = []
    for spec in sets:
        r = measure_set(spec, ours, schs, REFERENCES_SMALL, console)
        r["wins"] = wins(r)
        results.append(r)
        print_set(console, r)
    if not (args.quick or args.no_large):
        for spec in LARGE_SETS:
            r = measure_set(spec, [(engine.DEFAULT_ESTIMATOR, engine.DEFAULT_SCHEME)], [], REFERENCES_LARGE, console)
            r["wins"] = wins(r)
            results.append(r)
            print_set(console, r)
    print_wins(console, results)

    scan = None
    if not args.no_scan:
        scan_sets = SCAN_SETS[:2] if args.quick else SCAN_SETS
        scan = scan_parameters(scan_sets, CUBIC_KS, RBF_KS, console)
        print_scan(console, scan)
        cross = scan_crossover(CROSSOVER_NS[:2] if args.quick else CROSSOVER_NS, console)
        print_crossover(console, cross)
    else:
        cross = None

    elapsed = time.perf_counter() - started
    console.print(f"total {elapsed:.0f} s")
    payload = {"machine": info, "grid": GRID, "default": default_label(), "results": results, "scan": scan, "crossover": cross,
               "seconds": elapsed, "command": "python benchmarks/bench_accuracy.py " + " ".join(argv or sys.argv[1:])}
    _common.write_json(args.json, payload)
    if args.markdown:
        Path(args.markdown).write_text(markdown(results, scan, cross) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
