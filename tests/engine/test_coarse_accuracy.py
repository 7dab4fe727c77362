"""The claim of benchmarks/RESULTS.md ("Coarse families") on a few of its cases: on coarse data the
default and min-energy surfaces beat both scipy's CloughTocher2DInterpolator and matplotlib's
CubicTriInterpolator(kind="min_E") in max and RMS error on the 33 x 33 grid (errors only, no
timing; the full table comes from benchmarks/bench_accuracy.py --coarse)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import engine
from engine.datasets import clustered

pytest.importorskip("matplotlib")


def reference_errors(x, y, f):
    """(max, RMS) of scipy CT and matplotlib min_E on the grid nodes inside the hull."""
    import matplotlib.tri as mtri
    from scipy.interpolate import CloughTocher2DInterpolator
    from scipy.spatial import Delaunay

    gx, gy = np.meshgrid(np.linspace(x.min(), x.max(), 33), np.linspace(y.min(), y.max(), 33))
    delaunay = Delaunay(np.column_stack([x, y]))
    inside = delaunay.find_simplex(np.column_stack([gx.ravel(), gy.ravel()])).reshape(gx.shape) >= 0
    truth = f(gx, gy)
    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for values in (CloughTocher2DInterpolator(delaunay, f(x, y))(gx, gy),
                       mtri.CubicTriInterpolator(mtri.Triangulation(x, y), f(x, y), kind="min_E")(gx, gy)):
            d = np.abs(np.ma.filled(np.ma.asarray(values, dtype=float), np.nan) - truth)[inside]
            out.append((d.max(), np.sqrt(np.mean(d * d))))
    return out


def boundary_layer(x, y):
    return np.exp(-8 * x)


def renka_brown_f7(x, y):
    return 2 * np.cos(10 * x) * np.sin(10 * y) + np.sin(10 * x * y)


CASES = [
    ("default", "table1", boundary_layer, 0.5),  # measured 0.27 (max), 0.25 (RMS)
    # 0.35, 0.38 with bezier-c1's edge normals; 0.69, 0.55 with its affine-invariant centroid
    # directions (issue 13), which cost accuracy on these sites
    ("default", "halton:64", engine.functions()["saddle"], 0.8),
    # 0.69, 0.56 with the edge normals; 1.22, 0.89 with the centroid directions: the min-energy
    # fit minimises bezier-c1's energy, so it follows the scheme's change (issue 13)
    pytest.param("min-energy", "halton:64", renka_brown_f7, 0.85, marks=pytest.mark.xfail(
        strict=True, reason="max error 1.22 x the better reference since bezier-c1 became affine invariant")),
]


@pytest.mark.parametrize("estimator, data, f, bound", CASES, ids=["default-table1-boundary", "default-halton64-saddle", "min-energy-halton64-rb-f7"])
def test_beats_both_references_in_max_and_rms(estimator, data, f, bound):
    x, y = engine.datasets.sites(data)
    surf = engine.reconstruct(x, y, f(x, y), estimator=None if estimator == "default" else estimator)
    ours = engine.errors(surf, f, grid=33)
    (ct_max, ct_rms), (me_max, me_rms) = reference_errors(x, y, f)
    assert ours.max_error < bound * min(ct_max, me_max)
    assert ours.rms_error < bound * min(ct_rms, me_rms)


def candidate_errors(x, y, f):
    """Grid errors (max, RMS) of auto's candidates as benchmarks/bench_accuracy.py measures them:
    the multiquadric as registered (its split full element), min-energy, the pure energy and the
    cubic fit on the reduced bezier-c1 element."""
    from engine import bezier, selection
    from engine.surface import Surface

    z = f(x, y)
    mq = engine.reconstruct(x, y, z, estimator="multiquadric")
    out = {"multiquadric": engine.errors(mq, f, grid=33)}
    tri = mq.triangulation
    for name in ("min-energy", "energy", "cubic"):
        g = selection._ESTIMATES[name](selection._Fold(tri, mq.z))[0]
        surf = Surface(tri, mq.z, g, None, name, engine.schemes()["bezier-c1"], bezier.build_bezier_c1(tri, mq.z, g), 0.0)
        out[name] = engine.errors(surf, f, grid=33)
    return out


def steeper_front(x, y):
    return np.tanh(20 * (y - x))


@pytest.mark.parametrize("f, bound", [(engine.functions()["cliff"], 0.4), (steeper_front, 0.85)], ids=["cliff", "front"])
def test_the_default_beats_both_references_on_straight_fronts_across_clustered_sites(f, bound):
    """RESULTS.md (coarse families, follow-up 8): the isotropic multiquadric rang across the gaps
    and lost to the better reference (max 1.41 x on cliff, 1.28 x on the steeper front); stretched
    along the front it measures 0.22 / 0.15 and 0.69 / 0.55 (max / RMS)."""
    x, y = clustered(60)
    ours = engine.errors(engine.reconstruct(x, y, f(x, y)), f, grid=33)
    (ct_max, ct_rms), (me_max, me_rms) = reference_errors(x, y, f)
    assert ours.max_error < bound * min(ct_max, me_max)
    assert ours.rms_error < bound * min(ct_rms, me_rms)


def test_auto_is_within_a_quarter_of_its_best_candidate_on_a_front_across_held_out_clustered_sites():
    """RESULTS.md (coarse families, follow-up 8): on the held-out clustered seed 1 Franke's cliff
    auto (the isotropic multiquadric) was 1.27 x min-energy (max); stretched it is the best."""
    x, y = clustered(60, 1)
    f = engine.functions()["cliff"]
    ours = engine.errors(engine.reconstruct(x, y, f(x, y)), f, grid=33)
    candidates = candidate_errors(x, y, f).values()
    assert ours.max_error < 1.25 * min(e.max_error for e in candidates)
    assert ours.rms_error < 1.25 * min(e.rms_error for e in candidates)


@pytest.mark.parametrize("f", [renka_brown_f7, lambda x, y: np.cos(4 * np.pi * x) * np.cos(4 * np.pi * y)],
                         ids=["rb-oscillating", "waves"])
def test_auto_is_within_a_quarter_of_its_best_candidate_where_the_data_do_not_resolve_the_function(f):
    """RESULTS.md (coarse families): on table1 the multiquadric alone was 1.33 x / 1.42 x the best
    candidate (rb-oscillating, max / RMS) and 1.35 x (waves, max); the calmed auto measures
    1.15 / 1.15 and 1.09 / 0.99."""
    x, y = engine.datasets.table1()
    ours = engine.errors(engine.reconstruct(x, y, f(x, y)), f, grid=33)
    candidates = candidate_errors(x, y, f).values()
    assert ours.max_error < 1.25 * min(e.max_error for e in candidates)
    assert ours.rms_error < 1.25 * min(e.rms_error for e in candidates)


@pytest.mark.parametrize("seed", [0, 1])
def test_auto_is_within_a_quarter_of_its_best_candidate_on_clustered_sites_for_the_sphere(seed):
    """RESULTS.md (coarse families, follow-up 4): on clustered sites close pairs make the flat
    shapes ill-conditioned early, and with the shape search stopped at reciprocal condition 1e-11
    the multiquadric (auto) was 1.71 x / 1.64 x the cubic fit (seed 0, max / RMS) and 1.40 x /
    1.39 x (seed 1, held out); accepting down to 1e-13 it measures 1.21 / 1.08 and 1.09 / 1.00."""
    x, y = clustered(60, seed)
    f = engine.functions()["sphere"]
    ours = engine.errors(engine.reconstruct(x, y, f(x, y)), f, grid=33)
    candidates = candidate_errors(x, y, f).values()
    assert ours.max_error < 1.25 * min(e.max_error for e in candidates)
    assert ours.rms_error < 1.25 * min(e.rms_error for e in candidates)


def test_auto_is_within_a_quarter_of_its_best_candidate_where_the_shape_search_must_reach_the_flat_end():
    """RESULTS.md (coarse families, follow-up 5): on uniform:50 (seed 3) Renka & Brown's F7 the
    shape scan stepped over the end of the well-conditioned shapes, where the leave-one-out error
    is lowest, and auto (the multiquadric at ε 7.3) was 1.26 x the cubic fit (RMS); at the end
    (ε 1.15) it is the best candidate, 0.51 x / 0.53 x the cubic fit (max / RMS)."""
    x, y = engine.datasets.uniform(50, seed=3)
    ours = engine.errors(engine.reconstruct(x, y, renka_brown_f7(x, y)), renka_brown_f7, grid=33)
    candidates = candidate_errors(x, y, renka_brown_f7).values()
    assert ours.max_error < 1.25 * min(e.max_error for e in candidates)
    assert ours.rms_error < 1.25 * min(e.rms_error for e in candidates)
