"""Accuracy regression on the paper's data: the default must not get worse, and must stay at
or below scipy's CloughTocher2DInterpolator on at least five of the six functions."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CloughTocher2DInterpolator

import engine

#: max errors of the default (auto + bezier-c1) on table1, 33 x 33 grid, as measured when the
#: default was chosen (benchmarks/RESULTS.md); a change that makes any of them worse fails here.
#: Re-measured when bezier-c1 took scipy's affine-invariant directions instead of the edge
#: normals and unit coordinates from the hull's centroid and radius (issue 13): franke
#: 0.077677 -> 0.080463, saddle 0.018335 -> 0.019194, gentle 0.0023488 -> 0.0028007 (the
#: largest errors sit in hull triangles, where the direction is now the median), steep
#: 0.015944 -> 0.015469, sphere 0.0020638 -> 0.0020193, cliff unchanged.
#: Re-measured when auto (multiquadric up to 300 sites) began to hand its interpolant to the
#: schemes, which build the full element on the 4-split at the edge midpoints (issue 12: 42 ->
#: 52 of 65 coarse cases below both CT and min_E in max error, benchmarks/RESULTS.md): franke
#: 0.080463 -> 0.077929, saddle 0.019194 -> 0.013802, gentle 0.0028007 -> 0.00019646, steep
#: 0.015469 -> 0.012689; worse: cliff 0.038466 -> 0.039973 (+3.9 %) and sphere 0.0020193 ->
#: 0.002077 (+2.9 %), whose maxima sit on or next to the hull at x = 1, where the surface now
#: follows the multiquadric between the sites and the multiquadric is the less accurate there.
#: Re-measured when the multiquadric's shape search began to accept systems down to reciprocal
#: condition 1e-13 (was 1e-11; engine.multiquadric.MIN_RCOND): sphere 0.002077 -> 0.0015239,
#: the other five unchanged (their shapes were well conditioned already).
#: Re-measured when the multiquadric began to stretch its kernel along straight fronts
#: (engine/multiquadric.py, "Straight fronts"; RESULTS.md follow-up 8): cliff 0.039973 ->
#: 0.010823, the other five unchanged (their gradients are not one-directional)
COMMITTED_MAX_ERRORS = {
    "franke": 0.077929,
    "cliff": 0.010823,
    "saddle": 0.013802,
    "gentle": 0.00019646,
    "steep": 0.012689,
    "sphere": 0.0015239,
}


def clough_tocher_max_error(x, y, f, grid=33):
    ct = CloughTocher2DInterpolator(np.column_stack([x, y]), f(x, y))
    X, Y = np.meshgrid(np.linspace(x.min(), x.max(), grid), np.linspace(y.min(), y.max(), grid))
    return float(np.nanmax(np.abs(ct(X, Y) - f(X, Y))))


@pytest.mark.parametrize("name", list(COMMITTED_MAX_ERRORS))
def test_default_max_error_on_table1_does_not_regress(name):
    x, y = engine.datasets.table1()
    f = engine.functions()[name]
    summary = engine.errors(engine.reconstruct(x, y, f(x, y)), f, grid=33)
    assert summary.points == 33 * 33
    assert summary.max_error <= COMMITTED_MAX_ERRORS[name] * (1 + 1e-4)


def test_default_is_at_least_as_good_as_scipy_on_five_of_six_functions():
    x, y = engine.datasets.table1()
    wins = []
    for name, f in engine.functions().items():
        if name not in COMMITTED_MAX_ERRORS:
            continue
        ours = engine.errors(engine.reconstruct(x, y, f(x, y)), f).max_error
        wins.append(ours <= clough_tocher_max_error(x, y, f))
    assert sum(wins) >= 5, wins


def reference_errors(x, y, f, grid=33):
    """Max and RMS errors of scipy's CT and matplotlib's min_E on the nodes inside the hull."""
    mtri = pytest.importorskip("matplotlib.tri")
    X, Y = np.meshgrid(np.linspace(x.min(), x.max(), grid), np.linspace(y.min(), y.max(), grid))
    truth = f(X, Y)
    ct = CloughTocher2DInterpolator(np.column_stack([x, y]), f(x, y))(X, Y)
    tri = mtri.Triangulation(x, y)
    min_e = np.ma.filled(mtri.CubicTriInterpolator(tri, f(x, y), kind="min_E")(X, Y), np.nan)
    out = {}
    for name, values in (("ct", ct), ("min_E", min_e)):
        err = np.abs(values - truth)
        err = err[np.isfinite(err)]
        out[name] = (float(err.max()), float(np.sqrt(np.mean(err * err))))
    return out


def test_default_beats_scipy_and_matplotlib_on_five_of_six_functions_in_max_and_rms():
    """The issue's target on the paper's data: better than both CT and min_E, max and RMS."""
    x, y = engine.datasets.table1()
    wins_max = wins_rms = 0
    for name in COMMITTED_MAX_ERRORS:
        f = engine.functions()[name]
        ours = engine.errors(engine.reconstruct(x, y, f(x, y)), f, grid=33)
        refs = reference_errors(x, y, f)
        wins_max += ours.max_error < min(r[0] for r in refs.values())
        wins_rms += ours.rms_error < min(r[1] for r in refs.values())
    assert wins_max >= 5 and wins_rms >= 5, (wins_max, wins_rms)


def test_errors_grid_is_validated():
    x, y = engine.datasets.table1()
    surf = engine.reconstruct(x, y, x)
    with pytest.raises(ValueError, match="grid"):
        engine.errors(surf, lambda a, b: a, grid=1)


def test_errors_are_never_measured_on_fewer_nodes_in_silence():
    x, y = engine.datasets.halton(50)
    surf = engine.reconstruct(x, y, x + y)
    with pytest.raises(ValueError, match="no node of the 2 x 2 grid .* lies inside their convex hull"):
        engine.errors(surf, lambda a, b: a + b, grid=2)  # the corners: halton has none of them
    with pytest.raises(ValueError, match=r"f is NaN or infinite at \d+ of the \d+ grid nodes inside the hull"):
        engine.errors(surf, lambda a, b: np.where(a > 0.5, np.nan, a + b))
    with pytest.raises(ValueError, match=r"f returned values of shape \(3,\)"):
        engine.errors(surf, lambda a, b: np.ones(3))
    assert engine.errors(surf, lambda a, b: a + b, grid=5).max_error < 1e-12


def test_errors_of_complex_values_are_the_modulus_not_the_real_part():
    """A complex surface (or function) was measured on its real part alone, after numpy's
    ComplexWarning: an imaginary part off by 1 gave no error at all."""
    import warnings

    x, y = engine.datasets.halton(40)
    f = lambda a, b: np.sin(3 * a) + 1j * b  # noqa: E731
    surf = engine.reconstruct(x, y, f(x, y))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        exact = engine.errors(surf, f)
        shifted = engine.errors(surf, lambda a, b: f(a, b) + 1j)
        real_only = engine.errors(engine.reconstruct(x, y, np.sin(3 * x)), f)
    assert exact.max_error < 0.01
    assert shifted.max_error == pytest.approx(1.0, abs=0.01) and shifted.rms_error == pytest.approx(1.0, abs=0.01)
    real = engine.reconstruct(x, y, np.sin(3 * x))
    xs, ys = np.linspace(x.min(), x.max(), 33), np.linspace(y.min(), y.max(), 33)
    grid = real.grid(xs, ys)
    inside = np.isfinite(grid)
    modulus = np.abs(grid - f(*np.meshgrid(xs, ys)))[inside]  # the missing imaginary part counts
    assert real_only.max_error == pytest.approx(modulus.max()) and real_only.max_error > 0.9


def test_errors_of_huge_values_do_not_overflow_in_the_rms():
    """Errors beyond 1e154 made the RMS inf (their squares overflow), with a RuntimeWarning."""
    import warnings

    x, y = engine.datasets.halton(50)
    f = engine.TestFunction(name="big", f=lambda a, b: 1e160 * np.sin(7 * a) * b)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        big = engine.errors(engine.reconstruct(x, y, f(x, y)), f)
    small = engine.errors(engine.reconstruct(x, y, f(x, y) / 1e160), lambda a, b: f(a, b) / 1e160)
    assert big.rms_error == pytest.approx(1e160 * small.rms_error, rel=1e-6)  # the fits round differently
    assert big.max_error == pytest.approx(1e160 * small.max_error, rel=1e-6)
