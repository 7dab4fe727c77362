"""Replay the coarse families (bench_accuracy --coarse) for variant estimators of the default.

Run by hand: ``python benchmarks/coarse_variants.py [--only NAME ...]``, or ``--calming`` for the
measurements behind the calmed ``auto`` (its own table, no variants). Prints, per variant,
the win rates and median ratios against the better of scipy CT and matplotlib min_E, and the
worst ratio to today's default (the adoption rule of issue 12's follow-up: no case > 1.25 ×).
References and the default are cached in /tmp/coarse_refs.json between runs (delete it after
changing the default); each variant's errors go to /tmp/acc2/NAME.json. The measurements of
RESULTS.md's follow-ups have their own flags: ``--gap-cv`` and ``--rcond`` (follow-up 4),
``--consensus``, ``--kriging``, ``--power-bound``, ``--weighted-loo``, ``--thinned-loo`` and
``--flat-end``
(follow-up 5: each over the coarse and the held-out sets), ``--energy-ratio``,
``--distance-loo`` and ``--variable-shape`` (follow-up 6, the same sets), ``--seed-family``
(follow-up 7), ``--stretch`` (follow-up 8), ``--kernels`` (follow-up 9).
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


def _candidate_registry(extra=()):
    """auto's candidates as bench_accuracy registers them (the multiquadric with its split), and
    ``extra`` estimators (:class:`engine.DerivativeEstimator`, named ``candidate-NAME``)."""
    from engine import selection

    return ba.private_registry([
        engine.DerivativeEstimator(
            name=f"candidate-{name}",
            estimate=(lambda nm: lambda tri, z: selection._ESTIMATES[nm](selection._Fold(tri, z)))(name),
            fitted=mq.fitted_function if name == "multiquadric" else None)
        for name in ba.CANDIDATE_ESTIMATORS] + list(extra))


def _verdict(errs: dict, best: dict, refs: dict) -> str:
    """Wins over both references, median ratio, and cases over 1.25 × the best candidate."""
    line = []
    for m, label in ((0, "max"), (1, "rms")):
        ratios = np.array([errs[k][m] / min(refs[k][0][m], refs[k][1][m]) for k in errs])
        to_best = np.array([errs[k][m] / best[k][m] for k in errs])
        over = [f"{k} {r:.2f}" for k, r in zip(errs, to_best) if r > 1.25]
        line.append(f"{label}: wins {int((ratios < 1).sum())}/{len(ratios)} median {np.median(ratios):.2f} "
                    f"worst/best {to_best.max():.2f}, over 1.25: {len(over)} {over}")
    return "\n    ".join(line)


def _grid_errors(proto, values, truth):
    d = np.abs(np.ma.filled(np.ma.asarray(values, dtype=float), np.nan) - truth)[proto.inside]
    return np.array([d.max(), np.sqrt(np.mean(d * d))])


def gap_cv(group_sizes=(None, 4, 2)) -> None:
    """Idea 1 of follow-up 4: cross-validation that leaves out whole spatial groups. The interior
    sites (hull vertices stay, so the region does not change) are split by k-means (scipy's
    kmeans2, k-means++ seeded 0) into 6 folds (``None``) or groups of about 4 or 2 sites; each
    group is left out in turn, every candidate's surface rebuilt on the rest and evaluated at the
    left-out sites. Printed per group size: the verdict of choosing the candidate with the lowest
    RMS fold error, and of stacking (Breiman 1996: the convex weights of the candidates that
    minimise the fold errors, by NNLS with the weights' sum held at 1), blending the grid values."""
    import warnings

    from scipy.cluster.vq import kmeans2
    from scipy.optimize import nnls
    from scipy.spatial import ConvexHull
    import matplotlib.tri as mtri

    names = ba.CANDIDATE_ESTIMATORS
    engine.registry.set_default_registry(_candidate_registry())
    try:
        grids, best, refs, preds = {}, {}, {}, {g: {} for g in group_sizes}
        for spec, fname, f, x, y, z, proto in coarse_cases():
            key = f"{spec} {fname}"
            truth = f(proto.gx, proto.gy)
            grids[key] = {n: engine.reconstruct(x, y, z, estimator=f"candidate-{n}").grid(proto.xs, proto.ys) for n in names}
            best[key] = np.min([_grid_errors(proto, v, truth) for v in grids[key].values()], axis=0)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                refs[key] = [_grid_errors(proto, ba.reference_grid_values(r, proto, z, mtri.Triangulation(x, y)), truth)
                             for r in ("scipy CT", "mpl min_E")]
            grids[key] = {n: (_grid_errors(proto, v, truth), v, truth, proto) for n, v in grids[key].items()}
            points = np.column_stack([x, y])
            interior = np.setdiff1d(np.arange(len(x)), ConvexHull(points).vertices)
            for g in group_sizes:
                folds = 6 if g is None else max(2, round(len(interior) / g))
                labels = kmeans2(points[interior], folds, seed=0, minit="++")[1]
                p = {n: np.full(len(z), np.nan) for n in names}
                for label in np.unique(labels):
                    out = interior[labels == label]
                    keep = np.ones(len(z), dtype=bool)
                    keep[out] = False
                    for n in names:
                        p[n][out] = engine.reconstruct(x[keep], y[keep], z[keep], estimator=f"candidate-{n}")(x[out], y[out])
                preds[g][key] = (p, z)
    finally:
        engine.registry.set_default_registry(None)
    for g in group_sizes:
        chosen, stacked = {}, {}
        for key, (p, z) in preds[g].items():
            ok = np.all([np.isfinite(p[n]) for n in names], axis=0)
            score = {n: np.sqrt(np.mean((p[n][ok] - z[ok]) ** 2)) for n in names}
            chosen[key] = grids[key][min(names, key=lambda n: score[n])][0]
            a = np.column_stack([p[n][ok] for n in names])
            big = 1e3 * max(1.0, np.abs(a).max())
            w = nnls(np.vstack([a, np.full(len(names), big)]), np.append(z[ok], big))[0]
            w = w / w.sum()
            values = sum(wi * grids[key][n][1] for wi, n in zip(w, names))
            _, _, truth, proto = grids[key][names[0]]
            stacked[key] = _grid_errors(proto, values, truth)
        label = "6 folds" if g is None else f"groups of ~{g}"
        print(f"gap-cv, {label}, choose the lowest score:\n    " + _verdict(chosen, best, refs), flush=True)
        print(f"gap-cv, {label}, stacking:\n    " + _verdict(stacked, best, refs), flush=True)


def rcond_scan(values=(1e-11, 1e-12, 1e-13, 1e-14, 1e-15)) -> None:
    """Follow-up 4: the default (and its multiquadric candidate) with the shape search accepting
    systems down to each reciprocal condition (engine.multiquadric.MIN_RCOND), on the five coarse
    sets and on bench_accuracy's HOLDOUT_SETS: the verdict, and the largest change of the surface
    when the data are shifted by (5e5, 4e6) (rounding of the unit coordinates), over std z."""
    import warnings

    import matplotlib.tri as mtri

    saved = mq.MIN_RCOND
    try:
        for rcond in values:
            mq.MIN_RCOND = rcond
            for label, sets in {"coarse": ba.COARSE_SETS, "holdout": ba.HOLDOUT_SETS}.items():
                engine.registry.set_default_registry(_candidate_registry())
                errs, best, refs, shift = {}, {}, {}, 0.0
                try:
                    for spec, make in sets.items():
                        x, y = make()
                        proto = ba.GridProtocol(x, y)
                        q = np.random.default_rng(0).random((400, 2))
                        for fname, f in ba.coarse_functions().items():
                            z, truth, key = f(x, y), f(proto.gx, proto.gy), f"{spec} {fname}"
                            surf = engine.reconstruct(x, y, z)
                            errs[key] = _grid_errors(proto, surf.grid(proto.xs, proto.ys), truth)
                            best[key] = np.min([_grid_errors(proto, engine.reconstruct(
                                x, y, z, estimator=f"candidate-{n}").grid(proto.xs, proto.ys), truth)
                                for n in ba.CANDIDATE_ESTIMATORS], axis=0)
                            with warnings.catch_warnings():
                                warnings.simplefilter("ignore")
                                refs[key] = [_grid_errors(proto, ba.reference_grid_values(
                                    r, proto, z, mtri.Triangulation(x, y)), truth) for r in ("scipy CT", "mpl min_E")]
                            if label == "coarse":
                                far = engine.reconstruct(x + 5e5, y + 4e6, z)
                                moved = np.nanmax(np.abs(surf(q[:, 0], q[:, 1]) - far(q[:, 0] + 5e5, q[:, 1] + 4e6)))
                                shift = max(shift, moved / max(float(np.std(z)), 1e-300))
                finally:
                    engine.registry.set_default_registry(None)
                extra = f", shift (5e5, 4e6) moves it by <= {shift:.1e} std z" if label == "coarse" else ""
                print(f"MIN_RCOND {rcond:g}, {label}{extra}:\n    " + _verdict(errs, best, refs), flush=True)
    finally:
        mq.MIN_RCOND = saved



# ------------------------------------------------------------------ follow-up 5: signals for the holes


def _hole_cases(groups=None, extra=()):
    """Every case of the coarse and the held-out sets (or of ``groups``, label -> node sets)
    with auto's four candidates' and the default's grid values (NaN outside the hull), the
    truth, the references' errors, the sites and the grid in unit coordinates, and the
    multiquadric's cross-validated shape; also the grid values of the ``extra`` estimators
    (``candidate-NAME``, keyed ``NAME``: measured, never counted as a candidate)."""
    import warnings

    import matplotlib.tri as mtri
    from engine.triangulation import triangulate

    cases = {}
    engine.registry.set_default_registry(_candidate_registry(extra))
    try:
        for label, sets in (groups or {"coarse": ba.COARSE_SETS, "holdout": ba.HOLDOUT_SETS}).items():
            for spec, make in sets.items():
                x, y = make()
                proto, tri = ba.GridProtocol(x, y), triangulate(x, y)
                gunit = np.column_stack(tri.normalization.to_unit(proto.gx.ravel(), proto.gy.ravel()))[proto.inside.ravel()]
                for fname, f in ba.coarse_functions().items():
                    z, truth = f(x, y), f(proto.gx, proto.gy)

                    def values(**kw):
                        grid = engine.reconstruct(x, y, z, **kw).grid(proto.xs, proto.ys)
                        return np.ma.filled(np.ma.asarray(grid, dtype=float), np.nan)[proto.inside]

                    names = (*ba.CANDIDATE_ESTIMATORS, *(e.name.removeprefix("candidate-") for e in extra))
                    grids = {n: values(estimator=f"candidate-{n}") for n in names}
                    grids["default"] = values()
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        refs = [_grid_errors(proto, ba.reference_grid_values(r, proto, z, mtri.Triangulation(x, y)), truth)
                                for r in ("scipy CT", "mpl min_E")]
                    fit = mq.fit_multiquadric(tri.unit_points, z)
                    cases[(label, spec, fname)] = dict(z=z, truth=truth[proto.inside], grids=grids, refs=refs,
                                                       unit=tri.unit_points, gunit=gunit, shape=fit.shape, loo=fit.loo_rms)
    finally:
        engine.registry.set_default_registry(None)
    return cases


def _errors(case, values):
    d = np.abs(values - case["truth"])
    return np.array([d.max(), np.sqrt(np.mean(d * d))])


def _best_errors(case):
    """The (max, RMS) grid errors of the best of auto's candidates on this case, each norm alone."""
    return np.min([_errors(case, case["grids"][n]) for n in ba.CANDIDATE_ESTIMATORS], axis=0)


def _rule_verdict(cases, rule, label) -> None:
    """Print, for the coarse and the held-out sets, the verdict of a rule (case -> grid values)."""
    for group in ("coarse", "holdout"):
        keys = [k for k in cases if k[0] == group]
        errs = {f"{k[1]} {k[2]}": _errors(cases[k], rule(cases[k])) for k in keys}
        best = {f"{k[1]} {k[2]}": _best_errors(cases[k]) for k in keys}
        refs = {f"{k[1]} {k[2]}": cases[k]["refs"] for k in keys}
        print(f"{label} [{group}, {len(keys)} cases]:\n    " + _verdict(errs, best, refs), flush=True)


def _far_nodes(case, spacings):
    """Grid nodes farther than ``spacings`` × h from every site, h = √(hull area / n) (the spacing
    of n evenly spread sites: scale-free); all nodes if fewer than 5 are that far."""
    from scipy.spatial import ConvexHull, cKDTree

    h = np.sqrt(ConvexHull(case["unit"]).volume / len(case["unit"]))
    far = cKDTree(case["unit"]).query(case["gunit"])[0] > spacings * h
    return far if far.sum() >= 5 else np.ones_like(far)


def _consensus(case, names, spacings=None):
    """Each candidate's RMS distance from the candidates' pointwise median on the grid (or on its
    nodes far from the sites)."""
    use = slice(None) if spacings is None else _far_nodes(case, spacings)
    stack = np.array([case["grids"][n][use] for n in names])
    median = np.median(stack, axis=0)
    return dict(zip(names, np.sqrt(np.mean((stack - median) ** 2, axis=1))))


def consensus() -> None:
    """Follow-up 5, idea 1: the candidates' consensus in the holes. Per variant (all four
    candidates or the three distinct ones — min-energy sits between the multiquadric and energy —;
    all grid nodes, or those more than one spacing from a site): *switch* = the default unless the
    multiquadric is the farthest from the pointwise median, then the candidate nearest it;
    *blend* = the default blended towards the nearest other candidate with weight
    w = min(1, (median distance / the multiquadric's distance)²)."""
    cases = _hole_cases()
    for names in (ba.CANDIDATE_ESTIMATORS, ("multiquadric", "energy", "cubic")):
        for spacings in (None, 1.0):
            label = f"{len(names)} candidates, {'all nodes' if spacings is None else 'nodes > 1 spacing from a site'}"

            def switch(case):
                d = _consensus(case, names, spacings)
                return case["grids"][min(d, key=d.get)] if max(d, key=d.get) == "multiquadric" else case["grids"]["default"]

            def blend(case):
                d = _consensus(case, names, spacings)
                spread, own = float(np.median(list(d.values()))), d["multiquadric"]
                w = min(1.0, (spread / own) ** 2) if own > 0 else 1.0
                near = min((n for n in d if n != "multiquadric"), key=d.get)
                return w * case["grids"]["default"] + (1 - w) * case["grids"][near]

            _rule_verdict(cases, switch, f"consensus switch, {label}")
            _rule_verdict(cases, blend, f"consensus blend, {label}")


def _kernel_parts(case, shape):
    """The bordered multiquadric system's inverse and the grid's kernel rows for one shape:
    ``(inverse, kernel rows with tail, n, m)``; ``None`` below MIN_RCOND."""
    p, g = case["unit"], case["gunit"]
    n, tail = len(p), mq._tail_columns(p)
    m = tail.shape[1]
    system = np.zeros((n + m, n + m))
    system[:n, :n] = np.sqrt(1 + shape**2 * ((p[:, None] - p[None]) ** 2).sum(-1))
    system[:n, n:], system[n:, :n] = tail, tail.T
    if 1 / np.linalg.cond(system, 1) < mq.MIN_RCOND:
        return None
    rows = np.hstack([np.sqrt(1 + shape**2 * ((g[:, None] - p[None]) ** 2).sum(-1)), mq._quadratic_basis(g)[:, :m]])
    return np.linalg.inv(system), rows, n, m


def kriging_sd(case, shape=None):
    r"""The multiquadric read as a Gaussian process (kernel K = −φ, conditionally positive
    definite, its quadratic tail the trend): the kriging standard deviation σ·P(x) at the grid
    nodes, with the power function P(x)² = K(x, x) − k(x)ᵀ M_K⁻¹ k(x) and σ² = mean(c_k² / |(M⁻¹)_kk|)
    (the scale at which Rippa's leave-one-out errors have unit variance); also the native norm
    √(−λᵀΦλ) and the leave-one-out RMS error. ``None`` below MIN_RCOND."""
    parts = _kernel_parts(case, case["shape"] if shape is None else shape)
    if parts is None:
        return None
    inverse, rows, n, m = parts
    shape = case["shape"] if shape is None else shape
    coef = inverse @ np.concatenate([case["z"], np.zeros(m)])
    lam, diagonal = coef[:n], np.diag(inverse)[:n]
    sigma2 = float(np.mean(lam**2 / np.abs(diagonal)))
    # M_K = [[-Φ, P], [Pᵀ, 0]] = -S M S with S = diag(I, -I) and k_K = -S (k, p), so
    # P² = -1 + (k, p)ᵀ M⁻¹ (k, p)
    power = np.sqrt(np.maximum(-1.0 + np.einsum("ij,jk,ik->i", rows, inverse, rows), 0.0))
    phi = np.sqrt(1 + shape**2 * ((case["unit"][:, None] - case["unit"][None]) ** 2).sum(-1))
    return dict(power=power, sd=np.sqrt(sigma2) * power, norm=float(np.sqrt(max(-lam @ phi @ lam, 0.0))),
                loo=float(np.sqrt(np.mean((lam / diagonal) ** 2))), values=rows @ coef)


def kriging() -> None:
    """Follow-up 5, idea 2: the multiquadric's kriging variance as the error estimate in the
    holes. Per case (``--kriging`` prints them): ρ, ρ_grid = predicted grid RMS error U / std z,
    U over the multiquadric's actual grid RMS error, D / U with D the RMS difference of the
    multiquadric and energy surfaces; then the verdicts of w = min(1, 1/max(ρ, ρ_grid)²) (the
    calming with the kriging error), a blend towards energy with w = min(1, U²/D²), and the
    Bates–Granger weights with the kriging variance and the disagreement (V_E = max(0, D² − U²),
    w = V_E / (V_E + U²), globally and per node)."""
    cases = _hole_cases()
    parts = {}
    print("| set | data | function | ρ | ρ_grid | U / actual | D / U | multiquadric / best (max, RMS) |")
    print("|---|---|---|---:|---:|---:|---:|---:|")
    for key, case in cases.items():
        k = kriging_sd(case)
        sd = k["sd"]
        d = case["grids"]["multiquadric"] - case["grids"]["energy"]
        u2, d2 = float(np.mean(sd**2)), float(np.mean(d**2))
        parts[key] = (sd, u2, d2)
        best = _best_errors(case)
        mine = _errors(case, case["grids"]["multiquadric"])
        std = float(np.std(case["z"]))
        print(f"| {key[0]} | {key[1]} | {key[2]} | {case['loo'] / std:.3f} | {np.sqrt(u2) / std:.3f} | "
              f"{np.sqrt(u2) / mine[1]:.2f} | {np.sqrt(d2 / u2):.2f} | {mine[0] / best[0]:.2f}, {mine[1] / best[1]:.2f} |", flush=True)
    ident = {id(c): k for k, c in cases.items()}

    def grid_rho(case):
        _, u2, _ = parts[ident[id(case)]]
        w = min(1.0, 1.0 / (max(case["loo"], np.sqrt(u2)) / np.std(case["z"])) ** 2)
        return case["grids"]["default"] if w == 1.0 else w * case["grids"]["multiquadric"] + (1 - w) * case["grids"]["energy"]

    def disagreement(case):
        _, u2, d2 = parts[ident[id(case)]]
        w = min(1.0, u2 / d2) if d2 > 0 else 1.0
        return w * case["grids"]["default"] + (1 - w) * case["grids"]["energy"]

    def bates_granger(case, pointwise=False):
        sd, u2, d2 = parts[ident[id(case)]]
        ve = max(0.0, d2 - u2)
        w = ve / (ve + (sd**2 if pointwise else u2) + 1e-300)
        return w * case["grids"]["default"] + (1 - w) * case["grids"]["energy"]

    _rule_verdict(cases, grid_rho, "calming with ρ_grid")
    _rule_verdict(cases, disagreement, "blend to energy, w = min(1, U²/D²)")
    _rule_verdict(cases, bates_granger, "Bates–Granger, global")
    _rule_verdict(cases, lambda c: bates_granger(c, True), "Bates–Granger, per node")


def _cases_by_group(cases):
    """The coarse cases, then the held-out ones: ``(group, [(key, case), ...])``."""
    for group in ("coarse", "holdout"):
        yield group, [(key, case) for key, case in cases.items() if key[0] == group]


def _print_shape_ratios(label: str, group: str, ratios, shown=lambda name, q: abs(q[0] - 1) > 0.25 or abs(q[1] - 1) > 0.25) -> None:
    """One line: how often a shape criterion's (max, RMS) grid errors are over 1.25 × worse or
    better than plain Rippa's, and the cases ``shown`` picks."""
    r = np.array([q for q, _ in ratios])
    print(f"{label} [{group}, {len(r)} cases]: "
          f"max > 1.25 x worse on {int((r[:, 0] > 1.25).sum())}, better on {int((r[:, 0] < 0.8).sum())}; "
          f"RMS worse on {int((r[:, 1] > 1.25).sum())}, better on {int((r[:, 1] < 0.8).sum())}; "
          + ", ".join(f"{name} {q[0]:.2f}/{q[1]:.2f}" for q, name in ratios if shown(name, q)), flush=True)


def power_bound(count=30) -> None:
    """Follow-up 5, idea 3 (the a-priori bound as a shape criterion, Fasshauer 2007 ch. 17,
    Cavoretto et al. 2016): over a geometric scan of shapes (0.3–40, ``count`` values, those above
    MIN_RCOND), the multiquadric *interpolant's own* grid RMS error at the shape minimising
    Rippa's leave-one-out RMS and at the one minimising RMS(P) · native norm; prints how often the
    bound's shape is more than 1.25 × worse or better, per group, and the worst and best ratio."""
    cases = _hole_cases()
    shapes = np.geomspace(0.3, 40, count)
    for group, members in _cases_by_group(cases):
        ratios = []
        for key, case in members:
            rows = [(kriging_sd(case, s), s) for s in shapes]
            rows = [(k, s) for k, s in rows if k is not None]
            rms = [float(np.sqrt(np.mean((k["values"] - case["truth"]) ** 2))) for k, _ in rows]
            by_loo = int(np.argmin([k["loo"] for k, _ in rows]))
            by_bound = int(np.argmin([np.sqrt(np.mean(k["power"] ** 2)) * k["norm"] for k, _ in rows]))
            ratios.append((rms[by_bound] / rms[by_loo], f"{key[1]} {key[2]}"))
        r = np.array([q for q, _ in ratios])
        print(f"power-function bound shape / leave-one-out shape, interpolant's grid RMS [{group}, {len(r)} cases]: "
              f"> 1.25 x worse on {int((r > 1.25).sum())}, > 1.25 x better on {int((r < 0.8).sum())}, "
              f"median {np.median(r):.2f}, worst {max(ratios)[0]:.2f} ({max(ratios)[1]}), best {min(ratios)[0]:.2f} ({min(ratios)[1]})",
              flush=True)


def _lumped_areas(points):
    """Each site's share of the triangulated hull (a third of each incident triangle's area)."""
    from scipy.spatial import Delaunay

    triangles = Delaunay(points).simplices
    a = points[triangles]
    area = 0.5 * np.abs((a[:, 1, 0] - a[:, 0, 0]) * (a[:, 2, 1] - a[:, 0, 1]) - (a[:, 2, 0] - a[:, 0, 0]) * (a[:, 1, 1] - a[:, 0, 1]))
    shares = np.zeros(len(points))
    np.add.at(shares, triangles.ravel(), np.repeat(area / 3, 3))
    return shares


def weighted_loo(count=40) -> None:
    """Follow-up 5: the shape by an area-weighted leave-one-out error, sqrt(Σ a_k e_k² / Σ a_k)
    with a_k the site's lumped area (the grid RMS is an area integral; sites in a cluster stand
    for little of it, isolated ones for much), against plain Rippa; over a geometric scan of
    ``count`` shapes (0.3–40, above MIN_RCOND), the interpolant's own grid errors."""
    def criterion(case):
        shares = _lumped_areas(case["unit"])

        def weighted(shape, _):
            e = _loo_vector(case, shape)
            return np.sqrt(np.sum(shares * e * e) / shares.sum())

        return weighted, ""

    _compare_shapes("area-weighted / plain leave-one-out shape, interpolant's grid errors", np.geomspace(0.3, 40, count), criterion)


def _loo_vector(case, shape):
    p = case["unit"]
    tail = mq._tail_columns(p)
    squared = ((p[:, None] - p[None]) ** 2).sum(-1)
    return mq.loo_errors(squared, tail, np.concatenate([case["z"], np.zeros(tail.shape[1])]), shape)[0]


def _against_rippa(case, shapes, score):
    """The interpolant's (max, RMS) grid errors at the shape minimising ``score(shape, kriging)``
    over those at the shape minimising Rippa's leave-one-out RMS, over the ``shapes`` above
    MIN_RCOND (``kriging`` is :func:`kriging_sd` at that shape)."""
    rows = []
    for shape in shapes:
        k = kriging_sd(case, shape)
        if k is not None:
            rows.append((k["loo"], score(shape, k), _errors(case, k["values"])))
    return min(rows, key=lambda r: r[1])[2] / min(rows, key=lambda r: r[0])[2]


def _compare_shapes(label: str, shapes, criterion, shown=None) -> None:
    """Per group, each case's :func:`_against_rippa` ratio for the score ``criterion(case)``
    returns (with a note for the case's name), printed by :func:`_print_shape_ratios`."""
    for group, members in _cases_by_group(_hole_cases()):
        ratios = []
        for key, case in members:
            score, note = criterion(case)
            ratios.append((_against_rippa(case, shapes, score), f"{key[1]} {key[2]}{note}"))
        _print_shape_ratios(label, group, ratios, *(() if shown is None else (shown,)))


def _thinned(points, radius):
    """Indices of a subset no two of which are closer than ``radius``: the sites taken greedily,
    the most isolated (farthest from its nearest neighbour) first."""
    from scipy.spatial import cKDTree

    isolation = cKDTree(points).query(points, k=2)[0][:, 1]
    keep: list[int] = []
    for i in np.argsort(-isolation, kind="stable"):
        if all(np.hypot(*(points[i] - points[j])) >= radius for j in keep):
            keep.append(int(i))
    return np.sort(keep)


def thinned_loo(count=40, fraction=0.5) -> None:
    """Follow-up 5: the shape by Rippa's leave-one-out error on a thinned subset of the sites (no
    two closer than ``fraction`` × √(hull area / n), so a cluster counts about as much as the
    area it covers), the interpolant through all sites at that shape, against plain Rippa; over
    a geometric scan of ``count`` shapes (0.3–40, above MIN_RCOND), the interpolant's own grid
    errors."""
    from scipy.spatial import ConvexHull

    def criterion(case):
        p = case["unit"]
        keep = _thinned(p, fraction * np.sqrt(ConvexHull(p).volume / len(p)))
        sub = dict(unit=p[keep], z=case["z"][keep])

        def thin(shape, _):
            if len(keep) <= 8:
                return np.inf
            e = _loo_vector(sub, shape)
            return float(np.sqrt(np.mean(e * e)))

        return thin, f" ({len(p)} -> {len(keep)} sites)"

    _compare_shapes("thinned / plain leave-one-out shape, interpolant's grid errors", np.geomspace(0.3, 40, count), criterion,
                    lambda name, q: abs(q[0] - 1) > 0.25 or abs(q[1] - 1) > 0.25 or "rb-wave" in name)


def flat_end() -> None:
    """Follow-up 5: the default and its candidates with the shape search's flat-end bisection
    off (``SHAPE_EDGE = 0``) and on (the default): the verdicts, and every case that changes."""
    saved = mq.SHAPE_EDGE
    runs = {}
    try:
        for edge in (0, saved):
            mq.SHAPE_EDGE = edge
            mq._KEPT.clear() if hasattr(mq, "_KEPT") else None
            runs[edge] = _hole_cases()
            _rule_verdict(runs[edge], lambda c: c["grids"]["default"], f"default, SHAPE_EDGE = {edge}")
    finally:
        mq.SHAPE_EDGE = saved
    for key, case in runs[saved].items():
        before, after = _errors(runs[0][key], runs[0][key]["grids"]["default"]), _errors(case, case["grids"]["default"])
        if np.any(np.abs(after / before - 1) > 1e-3):
            print(f"  {key[0]} {key[1]} {key[2]}: shape {runs[0][key]['shape']:.3f} -> {case['shape']:.3f}, "
                  f"max {before[0]:.3g} -> {after[0]:.3g}, RMS {before[1]:.3g} -> {after[1]:.3g}")
    # how far the search's leave-one-out error is from the minimum over a fine scan of the
    # well-conditioned shapes (200 over SHAPE_RANGE), with the bisection off and on
    for edge in (0, saved):
        ratios = []
        for key, case in runs[edge].items():
            p = case["unit"]
            tail = mq._tail_columns(p)
            squared = ((p[:, None] - p[None]) ** 2).sum(-1)
            rhs = np.concatenate([case["z"], np.zeros(tail.shape[1])])
            fine = [mq._solve(squared, tail, rhs, s) for s in np.geomspace(*mq.SHAPE_RANGE, 200)]
            ratios.append((case["loo"] / min(r[0] for r in fine if r is not None), f"{key[1]} {key[2]}"))
        print(f"SHAPE_EDGE = {edge}: the search's LOO RMS / a 200-shape scan's minimum, worst {max(ratios)[0]:.3f} "
              f"({max(ratios)[1]}); above 1.01 on {sum(r > 1.01 for r, _ in ratios)} of {len(ratios)}", flush=True)



# ------------------------------------------------------------------ follow-up 6: two more signals


def _separation(cases, signal, label) -> None:
    """How well a per-case ``signal`` (larger = distrust the multiquadric) singles out the cases
    where the default is more than 1.25 × its best candidate: for each of them, its signal and
    the number of cases at least as high where the default *is* the best (within 5 %) and the
    calmer ``energy`` surface more than 1.25 × worse, i.e. where acting on the signal would hurt."""
    rows = []
    for key, case in cases.items():
        ratios = _ratios_to_best(case)
        rows.append((key, float(signal(case)), np.max(ratios["default"]), np.min(ratios["energy"] / ratios["default"])))
    losing = [r for r in rows if r[2] > 1.25]
    safe = [r for r in rows if r[2] <= 1.05 and r[3] > 1.25]
    print(f"{label}: {len(losing)} losing cases, {len(safe)} where the multiquadric must stay", flush=True)
    for key, value, ratio, _ in sorted(losing, key=lambda r: -r[1]):
        above = sum(r[1] >= value for r in safe)
        print(f"  {key[0]} {key[1]} {key[2]}: signal {value:.3g} ({ratio:.2f} x best); "
              f"{above} of {len(safe)} must-stay cases at or above it", flush=True)


def energy_ratio() -> None:
    r"""Follow-up 6, idea 1: the bending energy of the multiquadric's patches over the least
    possible, :math:`E(g_{mq}) / E(g_E)` (the plain energy system of :mod:`engine.energy`, plane
    removed): a surface that bends far more than it must between the sites might be the one
    overshooting in the gaps. Needs nothing but the data."""
    from engine.multiquadric import estimate_multiquadric
    from engine.triangulation import triangulate

    def ratio(case):
        p, z = case["unit"], case["z"]
        tri = triangulate(p[:, 0], p[:, 1])
        residual, slope = remove_plane(tri.unit_points, z)
        system = energy_system(tri, residual, "bezier-c1")
        g_mq = estimate_multiquadric(tri, z)[0]
        g_e = minimise(system, 0.0, np.zeros((tri.npoints, 2))) + slope
        return system(g_mq - slope) / system(g_e - slope)

    _separation(_hole_cases(), ratio, "energy ratio E(g_mq) / E(g_E)")


def distance_loo(count=40) -> None:
    r"""Follow-up 6, idea 2: the shape by a leave-one-out error carried to the grid's distances.
    Site k's leave-one-out error is a prediction at distance :math:`d_k` (its nearest
    neighbour); a grid node x is predicted at :math:`\delta(x)` from the nearest site, larger in
    the holes. Per shape, fit :math:`\log|e_k| = a + p \log d_k` by least squares and score
    :math:`\sqrt{\mathrm{mean}_x\, e^{2(a + p \log \delta(x)) + 2 s^2}}` (:math:`s^2` the
    fit's residual variance, the lognormal mean); against plain Rippa over a geometric scan of
    ``count`` shapes (0.5–40, above MIN_RCOND), the interpolant's own grid errors."""
    from scipy.spatial import cKDTree

    def criterion(case):
        p = case["unit"]
        tree = cKDTree(p)
        log_d = np.log(tree.query(p, k=2)[0][:, 1])
        delta = tree.query(case["gunit"])[0]
        log_delta = np.log(delta[delta > 1e-9])
        design = np.column_stack([np.ones_like(log_d), log_d])

        def carried(shape, _):
            log_e = np.log(np.abs(_loo_vector(case, shape)) + 1e-14)
            (a, slope), *_ = np.linalg.lstsq(design, log_e, rcond=None)
            spread = np.var(log_e - design @ np.array([a, slope]))
            return np.sqrt(np.mean(np.exp(2 * (a + slope * log_delta) + 2 * spread)))

        return carried, ""

    _compare_shapes("distance-carried / plain leave-one-out shape, interpolant's grid errors", np.geomspace(0.5, 40, count), criterion,
                    lambda name, q: abs(q[0] - 1) > 0.5 or abs(q[1] - 1) > 0.5 or "rb-wave" in name)


def _variable_shape_fit(case, scale, shapes):
    """Rippa's leave-one-out shape for the multiquadric with site j's shape ``c · scale[j]``:
    the kernel matrix A_ij = φ_j(|x_i − x_j|) is no longer symmetric, but Rippa's identity
    e_k = a_k / (A⁻¹)_kk holds for any invertible bordered system. ``(grid values, c)`` at the
    best ``c`` of ``shapes`` above MIN_RCOND."""
    p, g, z = case["unit"], case["gunit"], case["z"]
    n, tail = len(p), mq._tail_columns(p)
    m = tail.shape[1]
    squared, grid_squared = ((p[:, None] - p[None]) ** 2).sum(-1), ((g[:, None] - p[None]) ** 2).sum(-1)
    best = (np.inf, None, None)
    for c in shapes:
        eps2 = (c * scale) ** 2
        system = np.zeros((n + m, n + m))
        system[:n, :n] = np.sqrt(1 + squared * eps2[None, :])
        system[:n, n:], system[n:, :n] = tail, tail.T
        if 1 / np.linalg.cond(system, 1) < mq.MIN_RCOND:
            continue
        inverse = np.linalg.inv(system)
        coef = inverse @ np.concatenate([z, np.zeros(m)])
        loo = float(np.sqrt(np.mean((coef[:n] / np.diag(inverse)[:n]) ** 2)))
        if loo < best[0]:
            values = np.sqrt(1 + grid_squared * eps2[None, :]) @ coef[:n] + mq._quadratic_basis(g)[:, :m] @ coef[n:]
            best = (loo, values, c)
    return best[1], best[2]


def variable_shape(count=48) -> None:
    r"""Follow-up 6, idea 3: spatially variable shapes (Kansa & Carlson 1992; Fornberg & Zuev
    2007), sharp kernels in the clusters and flatter ones at isolated sites: site j's shape
    :math:`c\,(\bar\rho / \rho_j)^\beta` with :math:`\rho_j` the distance to its k-th nearest
    neighbour, :math:`\bar\rho` their geometric mean, and one :math:`c` by Rippa's
    leave-one-out error over a geometric scan of ``count`` values (0.5–40); β = 0 is today's
    constant shape over the same scan. For β ∈ {0.5, 1} and k ∈ {1, 3, 6}: how often the
    interpolant's own grid errors are more than 1.25 × worse or better than with β = 0, their
    geometric mean ratio, and the ratio on the six cases where the default is more than 1.25 ×
    its best candidate."""
    from scipy.spatial import cKDTree

    cases = _hole_cases()
    shapes = np.geomspace(0.5, 40, count)
    errors = {}
    for beta, k in [(0.0, 1)] + [(b, k) for b in (0.5, 1.0) for k in (1, 3, 6)]:
        for key, case in cases.items():
            rho = cKDTree(case["unit"]).query(case["unit"], k=k + 1)[0][:, k]
            values, _ = _variable_shape_fit(case, (np.exp(np.log(rho).mean()) / rho) ** beta, shapes)
            errors[(beta, k, key)] = _errors(case, values)
    losing = [key for key, case in cases.items()
              if np.max(_errors(case, case["grids"]["default"]) / _best_errors(case)) > 1.25]
    for beta, k in [(b, k) for b in (0.5, 1.0) for k in (1, 3, 6)]:
        for group, members in _cases_by_group(cases):
            q = np.array([errors[(beta, k, key)] / errors[(0.0, 1, key)] for key, _ in members])
            print(f"beta {beta}, k {k} [{group}, {len(q)} cases]: max > 1.25 x worse on {int((q[:, 0] > 1.25).sum())}, "
                  f"better on {int((q[:, 0] < 0.8).sum())}; RMS worse on {int((q[:, 1] > 1.25).sum())}, better on "
                  f"{int((q[:, 1] < 0.8).sum())}; geometric mean {np.exp(np.log(q).mean(0)).round(2)}, worst {q.max(0).round(2)}")
        print("   the losing cases: " + ", ".join(
            f"{key[1]} {key[2]} {errors[(beta, k, key)][0] / errors[(0.0, 1, key)][0]:.2f}/"
            f"{errors[(beta, k, key)][1] / errors[(0.0, 1, key)][1]:.2f}" for key in losing), flush=True)


def _hole_radius(case) -> float:
    """The largest distance from a grid node inside the hull to the nearest site: the radius of
    the widest hole (unit coordinates)."""
    from scipy.spatial import cKDTree

    return float(cKDTree(case["unit"]).query(case["gunit"])[0].max())


def _variogram_range(case, fraction=0.25, bins=15) -> float:
    """The shortest lag at which the data's empirical semivariogram (the plane removed; pairs
    binned by distance quantiles) reaches ``fraction`` of the residual's variance: a
    correlation length, the scale below which the data say the function varies little."""
    p = case["unit"]
    residual, _ = remove_plane(p, case["z"])
    upper = np.triu_indices(len(p), 1)
    lag = np.sqrt(((p[:, None] - p[None]) ** 2).sum(-1))[upper]
    half_squared = 0.5 * (residual[:, None] - residual[None])[upper] ** 2
    edges = np.quantile(lag, np.linspace(0, 1, bins + 1))
    for low, high in zip(edges[:-1], edges[1:]):
        if half_squared[(lag >= low) & (lag < high)].mean() >= fraction * residual.var():
            return 0.5 * (low + high)
    return float(lag.max())


def _ratios_to_best(case) -> dict:
    """Each candidate's and the default's (max, RMS) grid errors over the best candidate's."""
    best = _best_errors(case)
    return {n: _errors(case, case["grids"][n]) / best for n in (*ba.CANDIDATE_ESTIMATORS, "default")}


def seed_family(seeds=20, sites=60) -> None:
    """Follow-up 7: is the hole a property the data can show? Two signals of a hole wider than
    the function's scale, the widest hole's radius in units of the multiquadric's length 1/ε
    (ε its cross-validated shape) and over the data's correlation length (the semivariogram's
    quarter-variance lag), against the six cases the default loses (``_separation``); then the
    clustered design of the coarse set (``clustered(60, seed)``) over ``seeds`` seeds × the 13
    functions: how often the default and each candidate alone is more than 1.25 × the best
    candidate, and per seed which candidate is best on ``rb-wave``, with the signals."""
    cases = _hole_cases()
    _separation(cases, lambda case: _hole_radius(case) * case["shape"], "hole radius x shape")
    _separation(cases, lambda case: _hole_radius(case) / _variogram_range(case), "hole radius / correlation length")
    family = _hole_cases({"seeds": {f"clustered:{sites} (seed {s})": (lambda s=s: ba.clustered(sites, seed=s))
                                    for s in range(seeds)}})
    ratios = {key: _ratios_to_best(case) for key, case in family.items()}
    for name in ("default", *ba.CANDIDATE_ESTIMATORS):
        over = [key for key, r in ratios.items() if r[name].max() > 1.25]
        print(f"{name}: more than 1.25 x the best candidate on {len(over)} of {len(ratios)} cases "
              f"(worst {max(r[name].max() for r in ratios.values()):.2f})"
              + (": " + ", ".join(f"seed {k[1].split('seed ')[1][:-1]} {k[2]}" for k in over) if name == "default" else ""),
              flush=True)
    wins = sum(bool((_errors(case, case["grids"]["default"]) < np.min(case["refs"], axis=0)).all()) for case in family.values())
    print(f"default below both references in max and RMS on {wins} of {len(family)} cases", flush=True)
    known = {key[1] for key in cases} | {"clustered:60 (seed 0)"}  # seed 0 is the coarse set's clustered:60
    distinct = {**cases, **{key: case for key, case in family.items() if key[1] not in known}}
    _front_rule(distinct)
    for spread in ("mean", "max"):
        _site_calming(distinct, spread)
    for key, case in family.items():
        if key[2] == "rb-wave":
            r = ratios[key]
            print(f"  {key[1]} rb-wave: best {min(ba.CANDIDATE_ESTIMATORS, key=lambda n: r[n].max())}; default "
                  f"{r['default'][0]:.2f}/{r['default'][1]:.2f}, energy {r['energy'][0]:.2f}/{r['energy'][1]:.2f}; "
                  f"hole x shape {_hole_radius(case) * case['shape']:.2f}, rho {case['loo'] / case['z'].std():.3f}", flush=True)


def _gradient_anisotropy(case) -> float:
    """(λ₁ − λ₂) / (λ₁ + λ₂) of Σ ∇z ∇zᵀ over the multiquadric's site gradients: 1 when the
    data vary in one direction only (a straight front, a boundary layer), 0 when isotropic."""
    from engine.multiquadric import estimate_multiquadric
    from engine.triangulation import triangulate

    p = case["unit"]
    gradients = estimate_multiquadric(triangulate(p[:, 0], p[:, 1]), case["z"])[0]
    low, high = np.linalg.eigvalsh(gradients.T @ gradients)
    return float((high - low) / (high + low))


def _front_rule(cases, anisotropy=0.93, sharpest=3.0, weight=0.5) -> None:
    """A straight-front rule, measured and not adopted: where the gradients are one-directional
    (anisotropy ≥ ``anisotropy``) and the cross-validated shape sharp (ε ≥ ``sharpest``; a
    boundary layer is one-directional but smooth, ε ≤ 3), blend the default towards the
    energy surface with ``weight``. How many cases are more than 1.25 × the best candidate
    before and after, and which it makes so."""
    before = after = applied = 0
    hurt = []
    for key, case in cases.items():
        best = _best_errors(case)
        ratio = (_errors(case, case["grids"]["default"]) / best).max()
        if _gradient_anisotropy(case) >= anisotropy and case["shape"] >= sharpest:
            applied += 1
            blended = weight * case["grids"]["default"] + (1 - weight) * case["grids"]["energy"]
            new = (_errors(case, blended) / best).max()
            if new > 1.25 >= ratio:
                hurt.append(f"{key[1]} {key[2]} {ratio:.2f} -> {new:.2f}")
        else:
            new = ratio
        before, after = before + (ratio > 1.25), after + (new > 1.25)
    print(f"front rule (anisotropy >= {anisotropy}, shape >= {sharpest}, weight {weight}) on {len(cases)} cases: "
          f"applied to {applied}; more than 1.25 x the best candidate (max or RMS) on {before} before, {after} after; "
          f"made so: {', '.join(hurt) or 'none'}", flush=True)


def _site_calming(cases, spread="mean") -> None:
    r"""The calming of ``auto`` made local, measured and not adopted: site k's weight
    :math:`w_k = \min(1, v_k / e_k^2)`, :math:`e_k` Rippa's leave-one-out error and :math:`v_k`
    the spread of the data to its Delaunay neighbours j (``"mean"``: the local semivariogram
    mean (z_j − z_k)² / 2; ``"max"``: the largest (z_j − z_k)²), the global rule's
    var z / e² site by site; spread over the grid linearly on the triangles (offline: the grid
    values blended, not the site gradients) between the default and the energy surface."""
    from scipy.spatial import Delaunay

    before = after = wins_before = wins_after = 0
    hurt, fixed = [], []
    for key, case in cases.items():
        p, z, grid = case["unit"], case["z"], case["gunit"]
        delaunay = Delaunay(p)
        pointer, neighbour = delaunay.vertex_neighbor_vertices
        squared = [(z[neighbour[pointer[k]:pointer[k + 1]]] - z[k]) ** 2 for k in range(len(p))]
        v = np.array([q.mean() / 2 if spread == "mean" else q.max() for q in squared])
        e = _loo_vector(case, case["shape"])
        site_weight = np.minimum(1.0, v / np.maximum(e * e, np.finfo(float).tiny))
        simplex = delaunay.find_simplex(grid, tol=1e-9)
        affine = delaunay.transform[np.maximum(simplex, 0)]
        b = np.einsum("nij,nj->ni", affine[:, :2], grid - affine[:, 2])
        w = (np.column_stack([b, 1 - b.sum(1)]) * site_weight[delaunay.simplices[np.maximum(simplex, 0)]]).sum(1)
        w[simplex < 0] = 1.0
        values = w * case["grids"]["default"] + (1 - w) * case["grids"]["energy"]
        best = _best_errors(case)
        old, new = (_errors(case, case["grids"]["default"]) / best).max(), (_errors(case, values) / best).max()
        before, after = before + (old > 1.25), after + (new > 1.25)
        if new > 1.25 >= old:
            hurt.append(f"{key[1]} {key[2]} {old:.2f} -> {new:.2f}")
        if old > 1.25 >= new:
            fixed.append(f"{key[1]} {key[2]}")
        reference = np.min(case["refs"], axis=0)
        wins_before += bool((_errors(case, case["grids"]["default"]) < reference).all())
        wins_after += bool((_errors(case, values) < reference).all())
    print(f"site calming ({spread}) on {len(cases)} cases: more than 1.25 x the best candidate on {before} before, "
          f"{after} after; below both references in max and RMS on {wins_before} before, {wins_after} after; "
          f"fixed {len(fixed)} ({', '.join(fixed)}); made so {len(hurt)} (worst: "
          f"{', '.join(sorted(hurt, key=lambda h: -float(h.rsplit(' ', 1)[1]))[:4])})", flush=True)


#: one-directional functions no rule was chosen on (follow-up 8's fresh family)
FRONTS = {
    "front-rotated": lambda x, y: np.tanh(12 * (x + 0.5 * y - 0.75)),
    "ridge": lambda x, y: np.exp(-30 * (x - y) ** 2),
    "plane-wave": lambda x, y: np.sin(6 * (x + 2 * y)),
    "step-y": lambda x, y: 1 / (1 + np.exp(-25 * (y - 0.4))),
}


def _fresh_sets() -> dict:
    """21 node sets no rule was chosen on: clustered(60) seeds 20–29, clustered(45) seeds 3–7,
    uniform(50) seeds 4–8 and a Halton set of 80."""
    sets = {f"clustered:60 (seed {s})": (lambda s=s: ba.clustered(60, seed=s)) for s in range(20, 30)}
    sets.update({f"clustered:45 (seed {s})": (lambda s=s: ba.clustered(45, seed=s)) for s in range(3, 8)})
    sets.update({f"uniform:50 (seed {s})": (lambda s=s: engine.datasets.uniform(50, seed=s)) for s in range(4, 9)})
    sets["halton:80"] = lambda: engine.datasets.halton(80)
    return sets


def _default_verdict(label, cases, name="default") -> None:
    """How often the default (or the grid values ``name``) is more than 1.25 × its best
    candidate, and beats both references."""
    errs = {k: _errors(c, c["grids"][name]) for k, c in cases.items()}
    over = [k for k, c in cases.items() if (errs[k] / _best_errors(c)).max() > 1.25]
    wins = [sum(bool(errs[k][i] < np.min(c["refs"], axis=0)[i]) for k, c in cases.items()) for i in (0, 1)]
    print(f"{label}: {len(cases)} cases; more than 1.25 x the best candidate (max or RMS) on {len(over)}; "
          f"below both references: max {wins[0]}, RMS {wins[1]}; over: "
          + ", ".join(f"{k[1]} {k[2]}" for k in over[:12]) + (f" and {len(over) - 12} more" if len(over) > 12 else ""),
          flush=True)


def stretch() -> None:
    """Follow-up 8: the multiquadric stretched along straight fronts (engine/multiquadric.py),
    off (``ANISOTROPY`` out of reach: the isotropic fit, as before) and on, over the 20 seeds of
    the clustered design (follow-up 7) and over a fresh family: 21 node sets (``_fresh_sets``)
    × the 13 functions and four one-directional ones (``FRONTS``) no rule was chosen on."""
    from engine import selection

    seeds = {f"clustered:60 (seed {s})": (lambda s=s: ba.clustered(60, seed=s)) for s in range(20)}
    everything = {**ba.coarse_functions(), **FRONTS}
    threshold = mq.ANISOTROPY
    for label, bound in (("isotropic (before)", 2.0), ("stretched (now)", threshold)):
        mq.ANISOTROPY = bound
        mq._KEPT.clear()
        selection._MADE.clear()
        try:
            _default_verdict(f"{label}, clustered(60) seeds 0-19", _hole_cases({"seeds": seeds}))
            original, ba.coarse_functions = ba.coarse_functions, lambda: everything
            try:
                fresh = _hole_cases({"fresh": _fresh_sets()})
            finally:
                ba.coarse_functions = original
            _default_verdict(f"{label}, fresh family", fresh)
            _default_verdict(f"{label}, fresh family, the four new fronts",
                             {k: c for k, c in fresh.items() if k[2] in FRONTS})
        finally:
            mq.ANISOTROPY = threshold


class _ThinPlateFit:
    r"""The thin-plate spline :math:`\varphi(r) = r^2 \log r` with the multiquadric's tail
    (quadratic where the sites are unisolvent for it): the continuous minimiser of the bending
    energy that min_E minimises over the patches, so the calmest smooth interpolant in a hole.
    Its leave-one-out RMS error by Rippa's identity, as the multiquadric's."""

    def __init__(self, points, z):
        n, tail = len(points), mq._tail_columns(points)
        system = np.zeros((n + tail.shape[1],) * 2)
        system[:n, :n] = self._kernel(((points[:, None] - points[None]) ** 2).sum(-1))
        system[:n, n:], system[n:, :n] = tail, tail.T
        inverse = np.linalg.inv(system)
        solution = inverse @ np.concatenate([z, np.zeros(tail.shape[1])])
        self.points, self.weights, self.tail = points, solution[:n], solution[n:]
        self.loo_rms = float(np.sqrt(np.mean((self.weights / np.diag(inverse)[:n]) ** 2)))

    @staticmethod
    def _kernel(squared):
        with np.errstate(divide="ignore", invalid="ignore"):  # r² log r → 0 as r → 0
            return np.where(squared > 0, 0.5 * squared * np.log(squared), 0.0)

    def __call__(self, at):
        d = at[:, None] - self.points[None]
        return self._kernel((d * d).sum(-1)) @ self.weights + mq._quadratic_basis(at)[:, : len(self.tail)] @ self.tail

    def gradient(self, at):
        d = at[:, None] - self.points[None]
        squared = (d * d).sum(-1)
        with np.errstate(divide="ignore", invalid="ignore"):  # ∇ r² log r = (2 log r + 1) d
            factor = np.where(squared > 0, np.log(squared) + 1.0, 0.0)
        gradients = np.einsum("ij,ijd->id", factor * self.weights, d)
        t = self.tail
        gradients += t[1:3]
        if len(t) == 6:
            gradients += np.column_stack([2 * t[3] * at[:, 0] + t[4] * at[:, 1], t[4] * at[:, 0] + 2 * t[5] * at[:, 1]])
        return gradients


def _reml_fit(points, z, count=48):
    r"""The multiquadric with its shape by restricted maximum likelihood instead of Rippa's
    leave-one-out error: the kernel :math:`K = -\varphi` read as a Gaussian process's, on the
    tail's null space :math:`Q` (:math:`Q^T K Q` positive definite), minimising
    :math:`k \log(z^T Q (Q^T K Q)^{-1} Q^T z / k) + \log\det Q^T K Q` over ``count``
    well-conditioned shapes, then stretched as the default is."""
    n, squared = len(points), ((points[:, None] - points[None]) ** 2).sum(-1)
    tail = mq._tail_columns(points)
    null = np.linalg.svd(tail, full_matrices=True)[0][:, tail.shape[1]:]
    rhs = np.concatenate([z, np.zeros(tail.shape[1])])
    best = (np.inf, None, None)
    for shape in np.geomspace(*mq.SHAPE_RANGE, count):
        solved = mq._solve(squared, tail, rhs, float(shape))
        if solved is None:  # the default's conditioning bound
            continue
        try:
            lower = np.linalg.cholesky(null.T @ -np.sqrt(1 + shape * shape * squared) @ null)
        except np.linalg.LinAlgError:
            continue
        w = np.linalg.solve(lower, null.T @ z)
        score = len(w) * np.log(max(w @ w, np.finfo(float).tiny) / len(w)) + 2 * np.log(np.diag(lower)).sum()
        if score < best[0]:
            best = (score, float(shape), solved)
    if best[1] is None:
        return mq.fit_multiquadric(points, z)
    loo, solution = best[2]
    return mq._stretched(mq.MultiquadricFit(points, best[1], solution[:n], solution[n:], loo), z)


def _fitted_estimator(name, fit):
    """A measured estimator from ``fit(points, z)``: its site gradients and its fitted function
    (the 4-split full element, as the multiquadric's), one fit per data set."""
    kept = {}

    def fitted(tri, z):
        key = tri.unit_points.tobytes() + np.asarray(z, dtype=float).tobytes()
        if key not in kept:
            kept.clear()
            kept[key] = fit(tri.unit_points, np.asarray(z, dtype=float))
        return kept[key]

    return engine.DerivativeEstimator(name=f"candidate-{name}", fitted=fitted,
                                      estimate=lambda tri, z: (fitted(tri, z).gradient(tri.unit_points), None))


def kernels() -> None:
    """Follow-up 9: two more ways to be calm in the holes, each over the coarse and the held-out
    sets and the 20 seeds of the clustered design: the thin-plate spline alone
    (``thin-plate``), the default or the thin-plate spline by the lower leave-one-out error
    (``mq-or-thin-plate``), and the multiquadric's shape by restricted maximum likelihood
    (``reml-shape``)."""
    def lower_loo(points, z):
        plate, default = _ThinPlateFit(points, z), mq.fit_multiquadric(points, z)
        return plate if plate.loo_rms < default.loo_rms else default

    extra = [_fitted_estimator("thin-plate", _ThinPlateFit), _fitted_estimator("mq-or-thin-plate", lower_loo),
             _fitted_estimator("reml-shape", _reml_fit)]
    seeds = {f"clustered:60 (seed {s})": (lambda s=s: ba.clustered(60, seed=s)) for s in range(20)}
    cases = {**_hole_cases(extra=extra), **_hole_cases({"seeds": seeds}, extra=extra)}
    for group in ("coarse", "holdout", "seeds"):
        chosen = {k: c for k, c in cases.items() if k[0] == group}
        for name in ("default", "thin-plate", "mq-or-thin-plate", "reml-shape"):
            _default_verdict(f"{name}, {group}", chosen, name)


#: the measurements with a flag of their own: ``--flag``, what it runs, its help (RESULTS.md's follow-ups)
MEASUREMENTS = (
    ("calming", calming, "the table behind the calmed auto, nothing else"),
    ("gap-cv", gap_cv, "follow-up 4: cross-validation by spatial groups"),
    ("rcond", rcond_scan, "follow-up 4: the shape search's conditioning bound"),
    ("consensus", consensus, "follow-up 5: the candidates' consensus in the holes"),
    ("kriging", kriging, "follow-up 5: the multiquadric's kriging variance"),
    ("power-bound", power_bound, "follow-up 5: the power-function bound as shape criterion"),
    ("weighted-loo", weighted_loo, "follow-up 5: the shape by an area-weighted LOO error"),
    ("flat-end", flat_end, "follow-up 5: the shape search's flat end, off and on"),
    ("thinned-loo", thinned_loo, "follow-up 5: the shape by LOO on thinned sites"),
    ("energy-ratio", energy_ratio, "follow-up 6: the patches' energy over the least"),
    ("distance-loo", distance_loo, "follow-up 6: the shape by LOO carried to the grid"),
    ("variable-shape", variable_shape, "follow-up 6: shapes varying with the spacing"),
    ("seed-family", seed_family, "follow-up 7: hole signals, and the clustered design over 20 seeds"),
    ("stretch", stretch, "follow-up 8: the stretched multiquadric, off and on, on 20 seeds and a fresh family"),
    ("kernels", kernels, "follow-up 9: the thin-plate spline, and the shape by maximum likelihood"),
)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--only", nargs="*")
    for flag, _, help in MEASUREMENTS:
        parser.add_argument(f"--{flag}", action="store_true", help=help)
    args = parser.parse_args()
    for flag, run, _ in MEASUREMENTS:
        if getattr(args, flag.replace("-", "_")):
            run()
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
