"""The projected multiquadric (engine/projection.py, estimator ``mq-projected``): exact on
quadratics, its gradients differ from the multiquadric's only where that pays, and the
accuracy it was kept for on two coarse cases of benchmarks/RESULTS.md (errors, not timing)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from stray_copies import sin_3x_plus_y2, with_stray_copy

import engine
from engine.multiquadric import MultiquadricFit, _quadratic_basis, estimate_multiquadric, fit_multiquadric, fit_spread_out
from engine.projection import estimate_projected, leave_one_out_errors
from engine.triangulation import triangulate


@settings(max_examples=15, deadline=None)
@given(coef=st.lists(st.floats(-5, 5), min_size=6, max_size=6), seed=st.integers(0, 50))
def test_exact_on_quadratics(coef, seed):
    x, y = engine.datasets.uniform(30, seed=seed)
    a, b, c, d, e, f = coef
    q = lambda x, y: a + b * x + c * y + d * x * x + e * x * y + f * y * y  # noqa: E731
    surf = engine.reconstruct(x, y, q(x, y), estimator="mq-projected")
    gx, gy = np.meshgrid(np.linspace(x.min(), x.max(), 9), np.linspace(y.min(), y.max(), 9))
    values = surf.grid(gx[0], gy[:, 0])
    inside = np.isfinite(values)
    scale = 1 + np.abs(coef).sum()
    assert inside.sum() > 20
    np.testing.assert_allclose(values[inside], q(gx, gy)[inside], atol=1e-7 * scale)


def test_constant_data_gives_zero_gradients():
    x, y = engine.datasets.halton(40)
    g, _ = estimate_projected(triangulate(x, y), np.full(40, 2.5))
    np.testing.assert_allclose(g, 0.0, atol=1e-9)


def test_leave_one_out_errors_are_those_of_refitting_without_the_site():
    x, y = engine.datasets.halton(30)
    z = np.sin(3 * x) * np.cos(2 * y)
    tri = triangulate(x, y)
    fit = fit_multiquadric(tri.unit_points, z)
    errors = leave_one_out_errors(fit, z)
    for k in (0, 7, 19):
        keep = np.arange(30) != k
        pts = tri.unit_points[keep]
        n = len(pts)
        phi = np.sqrt(1 + fit.shape**2 * ((pts[:, None] - pts[None]) ** 2).sum(axis=2))
        tail = _quadratic_basis(pts)
        system = np.block([[phi, tail], [tail.T, np.zeros((6, 6))]])
        sol = np.linalg.solve(system, np.concatenate([z[keep], np.zeros(6)]))
        refit = MultiquadricFit(pts, fit.shape, sol[:n], sol[n:], 0.0)
        assert errors[k] == pytest.approx(abs(refit(tri.unit_points[k : k + 1])[0] - z[k]), rel=1e-3, abs=1e-12)  # flat shapes: rcond ~1e-11


def test_a_site_the_fit_left_out_has_the_fits_own_error_and_the_rest_rippas():
    """A stray copy is left out of the fit (fit_spread_out): its leave-one-out error is the
    fit's error there, the other sites' are Rippa's over the sites the fit was made on."""
    _, _, near_x, near_y = with_stray_copy(3, 40, 7, -6, 0.5)
    z = sin_3x_plus_y2(near_x, near_y) + np.where(np.arange(41) == 40, 0.01, 0.0)  # the copy disagrees
    tri = triangulate(near_x, near_y)
    fit = fit_spread_out(tri.unit_points, z)
    left_out = np.setdiff1d(np.arange(41), fit.kept)
    assert len(left_out) == 1
    errors = leave_one_out_errors(fit, z)
    assert errors.shape == (41,)
    refit = fit_multiquadric(tri.unit_points[fit.kept], z[fit.kept])
    np.testing.assert_allclose(errors[fit.kept], leave_one_out_errors(refit, z[fit.kept]), rtol=1e-6, atol=1e-12)
    assert errors[left_out[0]] == pytest.approx(abs(fit(tri.unit_points[left_out])[0] - z[left_out[0]]), rel=1e-6)
    assert errors[left_out[0]] > 0.005


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(20, 70), k=st.integers(0, 69),
       exponent=st.floats(-8.5, -3.5), angle=st.floats(0, 2 * np.pi))
@example(seed=1, n=40, k=7, exponent=-6, angle=0.0)  # 6.6 x the error without the copy, before
@example(seed=100, n=54, k=10, exponent=-4.0, angle=3.5)  # 1.62 x: a copy at a corner of the hull
def test_a_near_duplicate_site_leaves_it_as_accurate(seed, n, k, exponent, angle):
    """mq-projected with a copy of a site moved by 3e-9 … 3e-4: within 2 × (and 1e-4) of its
    max error without the copy (1.09 × at most over 60 random draws). Before, 2.3–6.9 × at 1e-6
    (6 seeds): it fitted the multiquadric through the close pair, where only sharp shapes are
    well conditioned. A copy on the hull still changes which triangles have a hull edge, which
    the projection weights by BOUNDARY_WEIGHT: 1.62 × with a copy at a hull corner (the fuzz
    profile's draw above)."""
    x, y, near_x, near_y = with_stray_copy(seed, n, k, exponent, angle)
    f = sin_3x_plus_y2
    with_copy, without = (engine.errors(engine.reconstruct(a, b, f(a, b), estimator="mq-projected"), f).max_error
                          for a, b in [(near_x, near_y), (x, y)])
    assert with_copy <= 2 * without + 1e-4


def test_keeps_the_multiquadric_gradients_where_it_cannot_predict_its_data():
    """Sites with a large leave-one-out error are pulled towards the multiquadric's gradients:
    on a steep front the change there is smaller than at the calm sites."""
    x, y = engine.datasets.halton(64)
    z = np.tanh(20 * (y - x))
    tri = triangulate(x, y)
    g_mq, _ = estimate_multiquadric(tri, z)
    g, _ = estimate_projected(tri, z)
    loo = leave_one_out_errors(fit_multiquadric(tri.unit_points, z), z)
    change = np.linalg.norm(g - g_mq, axis=1) / (np.linalg.norm(g_mq, axis=1) + 1e-12)
    worst = loo > np.quantile(loo, 0.75)
    assert np.median(change[worst]) < np.median(change[~worst])


def waves(x, y):
    return np.cos(4 * np.pi * x) * np.cos(4 * np.pi * y)


def steep(x, y):
    return engine.functions()["steep"](x, y)


@pytest.mark.parametrize("data, f", [("halton:100", waves), ("halton:64", steep)], ids=["halton100-waves", "halton64-steep"])
def test_more_accurate_than_the_multiquadric_on_coarse_data(data, f):
    """RESULTS.md (coarse families, follow-up): max / RMS error 0.43 / 0.43 x the reduced
    bezier-c1 element's on the multiquadric's gradients on halton:100 waves, 0.34 / 0.50 x on
    halton:64 steep; pinned with a margin. (The multiquadric estimator itself now also hands its
    interpolant to the scheme, which builds the split full element: better than both.)"""
    from engine import bezier
    from engine.surface import Surface

    x, y = engine.datasets.sites(data)
    mq = engine.reconstruct(x, y, f(x, y), estimator="multiquadric")
    reduced = bezier.build_bezier_c1(mq.triangulation, mq.z, mq._unit_gradients)
    base = engine.errors(Surface(mq.triangulation, mq.z, mq._unit_gradients, None, "multiquadric",
                                 engine.schemes()["bezier-c1"], reduced, 0.0), f, grid=33)
    proj = engine.errors(engine.reconstruct(x, y, f(x, y), estimator="mq-projected"), f, grid=33)
    assert proj.max_error < 0.6 * base.max_error
    assert proj.rms_error < 0.7 * base.rms_error
