"""Replay the coarse families (bench_accuracy --coarse) for variant estimators of the default.

Run by hand: ``python benchmarks/coarse_variants.py [--only NAME ...]``, or ``--calming`` for the
measurements behind the calmed ``auto`` (its own table, no variants). Prints, per variant,
the win rates and median ratios against the better of scipy CT and matplotlib min_E, and the
worst ratio to today's default (the adoption rule of issue 12's follow-up: no case > 1.25 ×).
References and the default are cached in /tmp/coarse_refs.json between runs (delete it after
changing the default); each variant's errors go to /tmp/acc2/NAME.json.
"""
from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402

import bench_accuracy as ba  # noqa: E402
import engine  # noqa: E402
from engine import multiquadric as mq  # noqa: E402
from engine.energy import BLEND, energy_system, minimise, remove_plane  # noqa: E402

CACHE = Path("/tmp/coarse_refs.json")


def shape_scan(points, z, count=48):
    """LOO RMS for a fine geometric scan of shapes: (log_shapes, loo, solutions)."""
    squared = ((points[:, None, :] - points[None, :, :]) ** 2).sum(axis=2)
    tail = mq._tail_columns(points)
    rhs = np.concatenate([z, np.zeros(tail.shape[1])])
    logs = np.linspace(np.log(mq.SHAPE_RANGE[0]), np.log(mq.SHAPE_RANGE[1]), count)
    out = [mq._solve(squared, tail, rhs, float(np.exp(s))) for s in logs]
    return logs, out


def mq_tolerant(tolerance, side):
    """Shape: the flattest (side='flat') or sharpest ('sharp') scanned shape whose LOO is within
    (1 + tolerance) of the best fit's LOO."""
    def estimate(tri, z):
        pts = tri.unit_points
        best = mq.fit_multiquadric(pts, z)
        logs, out = shape_scan(pts, z)
        ok = [(s, r) for s, r in zip(logs, out) if r is not None and r[0] <= (1 + tolerance) * best.loo_rms]
        if not ok:
            return best.derivatives()
        s, r = min(ok, key=lambda t: t[0]) if side == "flat" else max(ok, key=lambda t: t[0])
        n = len(pts)
        fit = mq.MultiquadricFit(pts, float(np.exp(s)), r[1][:n], r[1][n:], r[0])
        return fit.derivatives()
    return estimate


def blend_with_energy(weight, blend=BLEND):
    """g = w g_mq + (1 − w) g_min-energy; Hessians of the multiquadric."""
    def estimate(tri, z):
        g_mq, h_mq = mq.estimate_multiquadric(tri, z)
        residual, slope = remove_plane(tri.unit_points, z)
        system = energy_system(tri, residual, "bezier-c1", hessians=h_mq)
        g_e = minimise(system, blend, g_mq - slope) + slope
        return weight * g_mq + (1 - weight) * g_e, h_mq
    return estimate


def min_energy_blend(blend):
    def estimate(tri, z):
        g_mq, h_mq = mq.estimate_multiquadric(tri, z)
        residual, slope = remove_plane(tri.unit_points, z)
        system = energy_system(tri, residual, "bezier-c1", hessians=h_mq)
        return minimise(system, blend, g_mq - slope) + slope, h_mq
    return estimate


VARIANTS = {
    "flat5": mq_tolerant(0.05, "flat"), "flat15": mq_tolerant(0.15, "flat"), "flat30": mq_tolerant(0.30, "flat"),
    "sharp5": mq_tolerant(0.05, "sharp"), "sharp15": mq_tolerant(0.15, "sharp"),
    "mix0.8": blend_with_energy(0.8), "mix0.6": blend_with_energy(0.6), "mix0.4": blend_with_energy(0.4),
    "me1": min_energy_blend(1.0), "me3": min_energy_blend(3.0),
}


def references():
    if CACHE.exists():
        return json.loads(CACHE.read_text())
    import matplotlib.tri as mtri
    refs = {}
    for spec, make in ba.COARSE_SETS.items():
        x, y = make()
        proto = ba.GridProtocol(x, y)
        mpl_tri = mtri.Triangulation(x, y)
        for fname, f in ba.coarse_functions().items():
            z = f(x, y)
            truth = f(proto.gx, proto.gy)
            case = {}
            for ref in ("scipy CT", "mpl min_E"):
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    case[ref] = proto.errors(ba.reference_grid_values(ref, proto, z, mpl_tri), truth)[:2]
            surf = engine.reconstruct(x, y, z)
            case["default"] = proto.errors(surf.grid(proto.xs, proto.ys), truth)[:2]
            refs[f"{spec}|{fname}"] = case
    CACHE.write_text(json.dumps(refs))
    return refs


def coarse_cases():
    """Every (data set, function) case of the coarse families, with its sites, values and grid."""
    for spec, make in ba.COARSE_SETS.items():
        x, y = make()
        proto = ba.GridProtocol(x, y)
        for fname, f in ba.coarse_functions().items():
            yield spec, fname, f, x, y, f(x, y), proto


def measure(name, estimate, refs):
    registry = ba.private_registry([engine.DerivativeEstimator(name=f"variant-{name}", estimate=estimate)])
    engine.registry.set_default_registry(registry)
    errs = {}
    try:
        for spec, fname, f, x, y, z, proto in coarse_cases():
            surf = engine.reconstruct(x, y, z, estimator=f"variant-{name}")
            errs[f"{spec}|{fname}"] = proto.errors(surf.grid(proto.xs, proto.ys), f(proto.gx, proto.gy))[:2]
    finally:
        engine.registry.set_default_registry(None)
    return errs


def summary(errs, refs):
    line = []
    for m, label in ((0, "max"), (1, "rms")):
        ratios = np.array([errs[k][m] / min(refs[k]["scipy CT"][m], refs[k]["mpl min_E"][m]) for k in refs])
        to_default = np.array([errs[k][m] / refs[k]["default"][m] for k in refs])
        worst = list(refs)[int(np.argmax(to_default))]
        line.append(f"{label}: wins {int((ratios < 1).sum())}/{len(ratios)} median {np.median(ratios):.3f} "
                    f"worst/default {to_default.max():.2f} ({worst}) over1.25 {int((to_default > 1.25).sum())}")
    return " | ".join(line)


def calming() -> None:
    """The measurements behind the calmed ``auto`` (engine/selection.py): per case ρ (the
    multiquadric's leave-one-out RMS / std z), the multiquadric's (as registered: the split) and
    the default's errors over the best of auto's four candidates, and the exact convex blend
    w·s + (1 − w)·S_energy of the two surfaces on the grid: its ratio at w = min(1, 1/ρ²) and the
    largest w (step 0.05) that keeps the blend within 1.25 × the best candidate (max and RMS)."""
    from engine import selection
    from engine.triangulation import triangulate

    registry = ba.private_registry([
        engine.DerivativeEstimator(
            name=f"candidate-{name}",
            estimate=(lambda nm: lambda tri, z: selection._ESTIMATES[nm](selection._Fold(tri, z)))(name),
            fitted=mq.fitted_function if name == "multiquadric" else None)
        for name in ba.CANDIDATE_ESTIMATORS])
    engine.registry.set_default_registry(registry)
    print("| data | function | ρ | multiquadric / best (max, RMS) | default / best | blend at w = min(1, 1/ρ²) | largest w within 1.25 × |")
    print("|---|---|---:|---:|---:|---:|---:|")
    try:
        for spec, fname, f, x, y, z, proto in coarse_cases():
            truth = f(proto.gx, proto.gy)[proto.inside]
            grids = {name: engine.reconstruct(x, y, z, estimator=f"candidate-{name}").grid(proto.xs, proto.ys)[proto.inside]
                     for name in ba.CANDIDATE_ESTIMATORS}
            default = engine.reconstruct(x, y, z).grid(proto.xs, proto.ys)[proto.inside]

            def errors(values):
                d = np.abs(values - truth)
                return np.array([d.max(), np.sqrt(np.mean(d * d))])

            best = np.min([errors(v) for v in grids.values()], axis=0)
            rho = selection.resolution(mq.fit_multiquadric(triangulate(x, y).unit_points, z), z)

            def blend(w):
                return errors(w * grids["multiquadric"] + (1 - w) * grids["energy"]) / best

            ok = [w for w in np.linspace(0, 1, 21) if blend(w).max() <= 1.25]
            r_mq, r_default, r_blend = errors(grids["multiquadric"]) / best, errors(default) / best, blend(selection.multiquadric_weight(rho))
            print(f"| {spec} | {fname} | {rho:.3f} | {r_mq[0]:.2f}, {r_mq[1]:.2f} | {r_default[0]:.2f}, {r_default[1]:.2f} | "
                  f"{r_blend[0]:.2f}, {r_blend[1]:.2f} | {f'{max(ok):.2f}' if ok else '–'} |", flush=True)
    finally:
        engine.registry.set_default_registry(None)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--only", nargs="*")
    parser.add_argument("--calming", action="store_true", help="the table behind the calmed auto, nothing else")
    args = parser.parse_args()
    if args.calming:
        calming()
        return
    refs = references()
    print("default", summary({k: v["default"] for k, v in refs.items()}, refs), flush=True)
    for name, estimate in VARIANTS.items():
        if args.only and name not in args.only:
            continue
        errs = measure(name, estimate, refs)
        Path("/tmp/acc2").mkdir(exist_ok=True)
        Path(f"/tmp/acc2/{name}.json").write_text(json.dumps(errs))
        print(name, summary(errs, refs), flush=True)


def loo_errors(points, z, shape):
    """Rippa's leave-one-out errors e_k of the multiquadric with this shape (n,)."""
    squared = ((points[:, None, :] - points[None, :, :]) ** 2).sum(axis=2)
    tail = mq._tail_columns(points)
    n, m = len(points), tail.shape[1]
    system = np.zeros((n + m, n + m))
    system[:n, :n] = np.sqrt(1.0 + shape * shape * squared)
    system[:n, n:] = tail
    system[n:, :n] = tail.T
    inverse = np.linalg.inv(system)
    c = inverse[:, :n] @ z
    return c[:n] / np.diag(inverse)[:n]


def _alt(kind, tri, z, g_mq, h_mq):
    residual, slope = remove_plane(tri.unit_points, z)
    if kind == "me":
        return minimise(energy_system(tri, residual, "bezier-c1", hessians=h_mq), BLEND, g_mq - slope) + slope
    if kind == "energy":
        return minimise(energy_system(tri, residual, "bezier-c1"), 0.0, np.zeros_like(g_mq)) + slope
    from engine.derivatives import CUBIC_NEIGHBOURS, estimate_weighted
    return estimate_weighted(tri, z, k=CUBIC_NEIGHBOURS, degree=3)[0]


def loo_weighted(kind, tau, spread=False, cap=1.0):
    """Per site: w = 1 / (1 + (|e_k| / (tau std z))²) on the multiquadric, 1 − w on ``kind``."""
    def estimate(tri, z):
        pts = tri.unit_points
        fit = mq.fit_multiquadric(pts, z)
        g_mq, h_mq = fit.derivatives()
        e = np.abs(loo_errors(pts, z, fit.shape))
        if spread:
            indptr, indices = tri.vertex_neighbors
            e = np.array([max(e[i], e[indices[indptr[i]:indptr[i + 1]]].max()) for i in range(len(e))])
        scale = np.std(z)
        if scale == 0:
            return g_mq, h_mq
        w = 1.0 - cap * (1.0 - 1.0 / (1.0 + (e / (tau * scale)) ** 2))
        return w[:, None] * g_mq + (1 - w[:, None]) * _alt(kind, tri, z, g_mq, h_mq), h_mq
    return estimate


for _kind in ("me", "energy", "cubic"):
    for _tau in (0.05, 0.1, 0.2, 0.3, 0.5):
        VARIANTS[f"loo-{_kind}-{_tau}"] = loo_weighted(_kind, _tau)
        VARIANTS[f"loon-{_kind}-{_tau}"] = loo_weighted(_kind, _tau, spread=True)
for _tau in (0.05, 0.1, 0.2):
    for _cap in (0.3, 0.5):
        VARIANTS[f"loocap{_cap}-me-{_tau}"] = loo_weighted("me", _tau, cap=_cap)


def mq_criterion(criterion):
    """The multiquadric with its shape minimising criterion(errors, points) (scan + golden)."""
    def estimate(tri, z):
        points = tri.unit_points
        n = len(points)
        squared = ((points[:, None, :] - points[None, :, :]) ** 2).sum(axis=2)
        tail = mq._tail_columns(points)
        rhs = np.concatenate([z, np.zeros(tail.shape[1])])
        tried = {}
        from scipy.spatial import ConvexHull
        interior = np.ones(n, dtype=bool)
        interior[ConvexHull(points).vertices] = False

        def score(s):
            if s not in tried:
                r = mq.loo_errors(squared, tail, rhs, float(np.exp(s)))
                tried[s] = None if r is None else (criterion(r[0], interior), r[1])
            return np.inf if tried[s] is None else tried[s][0]

        mq.search_log_shape(score)
        s = min((s for s in tried if tried[s] is not None), key=lambda s: tried[s][0])
        sol = tried[s][1]
        return mq.MultiquadricFit(points, float(np.exp(s)), sol[:n], sol[n:], tried[s][0]).derivatives()
    return estimate


VARIANTS.update({
    "crit-rms": mq_criterion(lambda e, i: np.sqrt(np.mean(e * e))),
    "crit-max": mq_criterion(lambda e, i: np.abs(e).max()),
    "crit-mean": mq_criterion(lambda e, i: np.abs(e).mean()),
    "crit-l4": mq_criterion(lambda e, i: np.mean(e ** 4)),
    "crit-int": mq_criterion(lambda e, i: np.sqrt(np.mean(e[i] ** 2)) if i.any() else np.sqrt(np.mean(e * e))),
    "crit-med": mq_criterion(lambda e, i: np.median(np.abs(e))),
    "crit-log": mq_criterion(lambda e, i: np.mean(np.log(np.abs(e) + 1e-300))),
})


def loo_local(tau, cap=1.0, kind="me"):
    """Per site: w = 1 / (1 + (|e_k| / (tau · local range of z))²), the range over the site and
    its Delaunay neighbours."""
    def estimate(tri, z):
        pts = tri.unit_points
        fit = mq.fit_multiquadric(pts, z)
        g_mq, h_mq = fit.derivatives()
        e = np.abs(loo_errors(pts, z, fit.shape))
        indptr, indices = tri.vertex_neighbors
        local = np.array([np.ptp(np.append(z[indices[indptr[i]:indptr[i + 1]]], z[i])) for i in range(len(z))])
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(local > 0, e / (tau * local), 0.0)
        w = 1.0 - cap * (1.0 - 1.0 / (1.0 + r ** 2))
        return w[:, None] * g_mq + (1 - w[:, None]) * _alt(kind, tri, z, g_mq, h_mq), h_mq
    return estimate


for _tau in (0.05, 0.1, 0.2, 0.3, 0.5, 1.0):
    VARIANTS[f"local-{_tau}"] = loo_local(_tau)
    VARIANTS[f"localcap-{_tau}"] = loo_local(_tau, cap=0.5)


def projected(blend, subdivisions=3, hull_blend=None, power=1.0, lattice=None, select=False, skip_boundary=1.0, loo_tau=None):
    """Gradients whose bezier-c1 surface is the least-squares fit (over the triangles) of the
    multiquadric interpolant, pulled towards its gradients by blend · a_i."""
    import scipy.sparse as sp
    from scipy.sparse.linalg import spsolve
    from engine import bezier
    from engine.energy import _composite_rule, colour_sites

    def estimate(tri, z):
        pts = tri.unit_points
        n = len(pts)
        fit = mq.fit_multiquadric(pts, z)
        g_mq, h_mq = fit.derivatives()
        lam, rule = _composite_rule(subdivisions)
        if lattice:
            m = lattice
            lam = np.array([(i, j, m - i - j) for i in range(m + 1) for j in range(m + 1 - i)], float) / m
            lam = lam[(lam < 1).all(axis=1)]  # not the vertices: the surface interpolates there
            rule = np.full(len(lam), 1.0 / len(lam))
        tris = tri.triangles
        ntri, nq = len(tris), len(lam)
        simplex = np.repeat(np.arange(ntri), nq)
        bary = np.tile(lam, (ntri, 1))
        corners = pts[tris]  # (ntri, 3, 2)
        xy = np.einsum("tqk,tkd->tqd", np.broadcast_to(lam, (ntri, nq, 3)), corners).reshape(-1, 2)
        area = np.abs(bezier._doubled_area(corners)) / 2
        tw = area ** power
        if skip_boundary < 1:
            tw = np.where((tri.neighbors < 0).any(axis=1), skip_boundary * tw, tw)
        weight = np.repeat(tw, nq) * np.tile(rule, ntri)
        base = bezier.values_bezier_c1(bezier.build_bezier_c1(tri, z, np.zeros((n, 2))), tri, simplex, bary)
        target = fit(xy) - base
        colour = colour_sites(tri)
        rows, cols, vals = [], [], []
        for c in range(colour.max() + 1):
            hit_t, slot = np.nonzero(colour[tris] == c)
            if not len(hit_t):
                continue
            for comp in range(2):
                g = np.zeros((n, 2))
                g[colour == c, comp] = 1.0
                v = bezier.values_bezier_c1(bezier.build_bezier_c1(tri, np.zeros(n), g), tri, simplex, bary).reshape(ntri, nq)
                site = tris[hit_t, slot]
                r = (hit_t[:, None] * nq + np.arange(nq)).ravel()
                rows.append(r)
                cols.append(np.repeat(2 * site + comp, nq))
                vals.append(v[hit_t].ravel())
        A = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(ntri * nq, 2 * n)).tocsr()
        AtW = A.T.multiply(weight[None, :]).tocsr()
        normal = (AtW @ A).tocsr()
        d = normal.diagonal().reshape(-1, 2).mean(axis=1)
        d = np.where(d > 0, d, d[d > 0].mean())
        per_site = np.full(n, blend)
        if loo_tau is not None and np.std(z) > 0:
            e = np.abs(loo_errors(pts, z, fit.shape))
            per_site = per_site * (1 + (e / (loo_tau * np.std(z))) ** 2)
        if hull_blend is not None:
            from scipy.spatial import ConvexHull
            per_site[ConvexHull(pts).vertices] = hull_blend
        wts = np.repeat(per_site * d, 2)
        rhs = AtW @ target + wts * g_mq.ravel()
        g = spsolve((normal + sp.diags(wts)).tocsc(), rhs).reshape(n, 2)
        if select:
            dev_p = np.abs(A @ g.ravel() - target).max()
            dev_m = np.abs(A @ g_mq.ravel() - target).max()
            if dev_m <= dev_p:
                return g_mq, h_mq
        return g, h_mq
    return estimate


for _b in (1e-3, 1e-2, 0.1, 1.0):
    VARIANTS[f"proj-{_b}"] = projected(_b)
    for _h in (1.0, 10.0, 1e4):
        VARIANTS[f"projh{_h:g}-{_b}"] = projected(_b, hull_blend=_h)
    VARIANTS[f"projL-{_b}"] = projected(_b, lattice=6)
    VARIANTS[f"projnb-{_b}"] = projected(_b, skip_boundary=0.0)
    VARIANTS[f"projnb0.1-{_b}"] = projected(_b, skip_boundary=0.1)
    VARIANTS[f"projnbh-{_b}"] = projected(_b, skip_boundary=0.0, hull_blend=1e4)
    VARIANTS[f"projLs-{_b}"] = projected(_b, lattice=6, select=True)
    VARIANTS[f"projs-{_b}"] = projected(_b, select=True)
    for _p in (0.0, 0.5):
        VARIANTS[f"projp{_p}-{_b}"] = projected(_b, power=_p)
        VARIANTS[f"projph{_p}-{_b}"] = projected(_b, power=_p, hull_blend=1e4)

for _sb in (0.03, 0.05, 0.1, 0.2, 0.3):
    for _b in (0.01, 0.03, 0.1, 0.3):
        VARIANTS[f"pnb{_sb}-{_b}"] = projected(_b, skip_boundary=_sb)
        VARIANTS[f"pnbp0-{_sb}-{_b}"] = projected(_b, skip_boundary=_sb, power=0.5)

for _t in (0.03, 0.1, 0.3):
    VARIANTS[f"pnbl{_t}"] = projected(0.01, skip_boundary=0.05, loo_tau=_t)
    VARIANTS[f"pnbl{_t}-0.1"] = projected(0.01, skip_boundary=0.1, loo_tau=_t)

from engine.projection import estimate_projected  # noqa: E402

VARIANTS["engine-projected"] = estimate_projected

if __name__ == "__main__":
    main()
