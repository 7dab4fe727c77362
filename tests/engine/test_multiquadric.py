"""The global multiquadric estimator: Rippa's leave-one-out identity, its derivatives, its
limits, and the accuracy that makes it the default on sparse data."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import engine
from stray_copies import sin_3x_plus_y2, with_stray_copy
from engine import multiquadric
from engine.multiquadric import IllConditionedError, fit_multiquadric


def unit_sites(n, seed=0):
    x, y = engine.datasets.halton(n, seed=seed)
    return np.column_stack([x, y]) - 0.5


def test_fit_interpolates_the_data():
    p = unit_sites(60)
    z = np.sin(3 * p[:, 0]) * np.cos(2 * p[:, 1])
    fit = fit_multiquadric(p, z)
    assert np.max(np.abs(fit(p) - z)) < 1e-9


def test_rippa_identity_equals_refitting_without_each_site():
    """loo_rms must be the RMS of the errors of the interpolants built without site k."""
    p = unit_sites(30)
    z = np.exp(p[:, 0]) * np.sin(2 * p[:, 1])
    fit = fit_multiquadric(p, z)
    errors = []
    for k in range(len(p)):
        keep = np.arange(len(p)) != k
        partial = fixed_shape_fit(p[keep], z[keep], fit.shape)
        errors.append(partial(p[k : k + 1])[0] - z[k])
    assert fit.loo_rms == pytest.approx(np.sqrt(np.mean(np.square(errors))), rel=1e-5)


def test_chosen_shape_minimises_the_leave_one_out_error_over_the_scan():
    p = unit_sites(50, seed=2)
    z = engine.functions()["franke"](p[:, 0] + 0.5, p[:, 1] + 0.5)
    fit = fit_multiquadric(p, z)
    squared = ((p[:, None, :] - p[None, :, :]) ** 2).sum(axis=2)
    rhs = np.concatenate([z, np.zeros(6)])
    for shape in np.geomspace(*multiquadric.SHAPE_RANGE, 40):
        result = multiquadric._solve(squared, multiquadric._tail_columns(p), rhs, shape)
        if result is not None:
            assert fit.loo_rms <= result[0] * (1 + 1e-9)



def test_the_search_reaches_the_flat_end_of_the_well_conditioned_shapes(monkeypatch):
    """The leave-one-out error can fall steeply just before the flat shapes become ill-conditioned,
    between two scanned shapes (benchmarks/RESULTS.md, "Coarse families", follow-up 5): on these
    50 sites the scan alone ends at a sharp local minimum (ε 7.3, LOO RMS 0.45), the end of the
    accepted shapes (ε 1.15) has 0.33. The bisection stops within 0.7 % of ε of the end, where the
    error is within 3 % of a fine scan's minimum."""
    from engine.triangulation import triangulate

    x, y = engine.datasets.uniform(50, seed=3)
    z = 2 * np.cos(10 * x) * np.sin(10 * y) + np.sin(10 * x * y)  # Renka & Brown's F7
    p = triangulate(x, y).unit_points
    squared = ((p[:, None, :] - p[None, :, :]) ** 2).sum(axis=2)
    rhs = np.concatenate([z, np.zeros(6)])
    fine = [multiquadric._solve(squared, multiquadric._tail_columns(p), rhs, s)
            for s in np.geomspace(*multiquadric.SHAPE_RANGE, 400)]
    best = min(r[0] for r in fine if r is not None)
    assert fit_multiquadric(p, z).loo_rms <= 1.05 * best
    monkeypatch.setattr(multiquadric, "SHAPE_EDGE", 0)  # the scan and the golden section only
    assert fit_multiquadric(p, z).loo_rms > 1.3 * best

@pytest.mark.parametrize("n", [36, 250])
def test_shapes_skipped_as_flatter_than_an_ill_conditioned_one_are_ill_conditioned(monkeypatch, n):
    """The search factors no shape flatter than one found ill-conditioned; each shape it so
    skipped is indeed ill-conditioned, so the skip cannot change the choice."""
    p = unit_sites(n, seed=1)
    z = np.cos(2 * np.pi * p[:, 0]) * np.sin(2 * np.pi * p[:, 1])
    factored = []
    real_factor = multiquadric._factor
    monkeypatch.setattr(multiquadric, "_factor", lambda sq, tail, shape: factored.append(shape) or real_factor(sq, tail, shape))
    asked = []
    real_search = multiquadric.search_log_shape
    monkeypatch.setattr(multiquadric, "search_log_shape", lambda score: real_search(lambda s: asked.append(s) or score(s)))
    fit_multiquadric(p, z)
    skipped = sorted(set(np.exp(asked)) - set(factored))
    assert skipped, "no shape was skipped: the case does not test the skip"
    squared = ((p[:, None, :] - p[None, :, :]) ** 2).sum(axis=2)
    for shape in skipped:
        assert real_factor(squared, multiquadric._tail_columns(p), shape) is None, shape


def fixed_shape_fit(p, z, shape):
    squared = ((p[:, None, :] - p[None, :, :]) ** 2).sum(axis=2)
    _, solution = multiquadric._solve(squared, multiquadric._tail_columns(p), np.concatenate([z, np.zeros(6)]), shape)
    return multiquadric.MultiquadricFit(p, shape, solution[: len(p)], solution[len(p) :], 0.0)


def test_derivatives_match_finite_differences_of_the_interpolant():
    """At a well-conditioned shape (so that differences of values are not rounding)."""
    p = unit_sites(40, seed=4)
    z = np.cos(2 * p[:, 0] + p[:, 1]) + p[:, 0] * p[:, 1] ** 2
    fit = fixed_shape_fit(p, z, 3.0)
    at = np.array([[0.1, -0.2], [0.3, 0.25], [-0.35, 0.05]])
    g, h = fit.derivatives(at)
    step = 1e-5
    ex, ey = np.array([step, 0.0]), np.array([0.0, step])
    fd_gx = (fit(at + ex) - fit(at - ex)) / (2 * step)
    fd_gy = (fit(at + ey) - fit(at - ey)) / (2 * step)
    np.testing.assert_allclose(g, np.column_stack([fd_gx, fd_gy]), atol=1e-7)
    gxp, _ = fit.derivatives(at + ex)
    gxm, _ = fit.derivatives(at - ex)
    gyp, _ = fit.derivatives(at + ey)
    gym, _ = fit.derivatives(at - ey)
    fd_h = np.column_stack([(gxp[:, 0] - gxm[:, 0]), (gyp[:, 0] - gym[:, 0]), (gyp[:, 1] - gym[:, 1])]) / (2 * step)
    np.testing.assert_allclose(h, fd_h, atol=1e-5)


def test_quadratic_data_gives_exact_derivatives():
    p = unit_sites(25, seed=5)
    q = lambda x, y: 0.3 - x + 2 * y + 1.5 * x * x - 0.7 * x * y + 0.2 * y * y  # noqa: E731
    g, h = fit_multiquadric(p, q(p[:, 0], p[:, 1])).derivatives()
    np.testing.assert_allclose(g[:, 0], -1 + 3 * p[:, 0] - 0.7 * p[:, 1], atol=1e-9)
    np.testing.assert_allclose(g[:, 1], 2 - 0.7 * p[:, 0] + 0.4 * p[:, 1], atol=1e-9)
    np.testing.assert_allclose(h, np.tile([3.0, -0.7, 0.4], (len(p), 1)), atol=1e-7)


@pytest.mark.parametrize("n", [3, 4, 5])
def test_fewer_than_six_sites_fall_back_to_a_linear_tail(n):
    x, y = engine.datasets.halton(n)
    surf = engine.reconstruct(x, y, 1 + 2 * x - y, estimator="multiquadric")
    np.testing.assert_allclose(surf.gradients, np.tile([2.0, -1.0], (n, 1)), atol=1e-9)


def test_too_many_sites_is_a_clear_error():
    x, y = engine.datasets.halton(multiquadric.MAX_SITES + 1)
    with pytest.raises(ValueError, match=f"up to {multiquadric.MAX_SITES} sites; got {multiquadric.MAX_SITES + 1}"):
        engine.reconstruct(x, y, x, estimator="multiquadric")


def test_nearly_coincident_sites_are_left_out_of_the_fit_not_of_the_surface():
    """A copy of a site 1e-8 away leaves no well-conditioned shape for the full system; the
    estimate fits the sites without it, takes the derivatives at every site, and the surface
    still passes through both values. Before, auto fell back to the cubic fit there."""
    x0, y0 = engine.datasets.table1()
    x, y = np.append(x0, x0[3] + 1e-8), np.append(y0, y0[3])

    def f(x, y):
        return np.sin(3 * x) + y

    z = f(x, y)
    with pytest.raises(IllConditionedError, match="nearly coincident"):
        fit_multiquadric(np.column_stack([x, y]), z)
    auto, without_copy, cubic = (engine.reconstruct(*data, estimator=name) for data, name in [
        ((x, y, z), "auto"), ((x0, y0, f(x0, y0)), "auto"), ((x, y, z), "cubic")])
    assert auto.residual() < 1e-12
    np.testing.assert_allclose(auto.gradients[:-1], without_copy.gradients, rtol=0, atol=1e-10)
    np.testing.assert_allclose(auto.gradients[-1], auto.gradients[3], rtol=0, atol=1e-6)
    assert engine.errors(auto, f).max_error < 0.5 * engine.errors(cubic, f).max_error


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(20, 70), k=st.integers(0, 69),
       exponent=st.floats(-8.5, -3.5), angle=st.floats(0, 2 * np.pi))
@example(seed=0, n=40, k=7, exponent=-6, angle=0.0)  # 9.3 x the error without the copy, before
def test_a_near_duplicate_site_leaves_the_default_as_accurate(seed, n, k, exponent, angle):
    """The default with a copy of a site moved by 3e-9 … 3e-4: within 1.5 × (and 1e-4) of
    its max error without the copy (multiquadric.fit_spread_out). Before, 5–25 × at 1e-6: the
    close pair left only sharp shapes well conditioned."""
    x, y, near_x, near_y = with_stray_copy(seed, n, k, exponent, angle)
    f = sin_3x_plus_y2
    with_copy, without = (engine.errors(engine.reconstruct(a, b, f(a, b)), f).max_error for a, b in [(near_x, near_y), (x, y)])
    assert with_copy <= 1.5 * without + 1e-4


def test_dense_clusters_are_fitted_whole_and_auto_keeps_the_cubic_fit():
    """Three clusters of 25 sites 1e-4 across: leaving all but one site of each out would give a
    multiquadric through three sites (gradients wrong by 3); they are not stray copies, so all
    are fitted, no shape is well conditioned, and auto takes the cubic fit (exact to 1e-9)."""
    rng = np.random.default_rng(1)
    points = np.concatenate([centre + 1e-4 * rng.random((25, 2)) for centre in ([0, 0], [1, 0.3], [0.2, 1])])
    x, y = points.T
    z = np.sin(3 * x) + y * y
    exact = np.column_stack([3 * np.cos(3 * x), 2 * y])
    with pytest.raises(IllConditionedError):
        multiquadric.fit_spread_out(points, z)
    auto, cubic = (engine.reconstruct(x, y, z, estimator=name) for name in ("auto", "cubic"))
    np.testing.assert_array_equal(auto.gradients, cubic.gradients)
    np.testing.assert_allclose(auto.gradients, exact, rtol=0, atol=1e-9)


def test_without_close_pairs_the_spread_out_fit_is_the_fit():
    points = engine.datasets.halton(64)
    points = np.column_stack(points)
    z = np.sin(3 * points[:, 0]) * points[:, 1]
    fit, spread_out = multiquadric.fit_multiquadric(points, z), multiquadric.fit_spread_out(points, z)
    assert spread_out.sites is None and spread_out.shape == fit.shape
    np.testing.assert_array_equal(spread_out.weights, fit.weights)


def test_axes_in_different_units_build_and_rescale_resolves_them():
    """Sites spanning 10⁶ in x and 10⁻³ in y are a strip 10⁹ : 1 in the isotropic unit
    coordinates. The multiquadric fits it (its tail in the strip's own axes; it refused before,
    as nearly one line) and interpolates; a function that is not quadratic across the strip is
    resolved only with ``rescale=True`` (max error 0.55 without, 1.3e-3 with)."""
    p = np.random.default_rng(7).random((40, 2)) * [1e6, 1e-3]
    f = lambda x, y: x / 1e6 + np.sin(y * 3e3)  # noqa: E731
    z = f(p[:, 0], p[:, 1])
    gx, gy = np.meshgrid(np.linspace(0, 1e6, 40), np.linspace(0, 1e-3, 40))
    for rescale in (False, True):
        surf = engine.reconstruct(p[:, 0], p[:, 1], z, estimator="multiquadric", rescale=rescale)
        np.testing.assert_allclose(surf(p[:, 0], p[:, 1]), z, rtol=0, atol=1e-10)
    assert np.nanmax(np.abs(surf(gx, gy) - f(gx, gy))) < 5e-3


@pytest.mark.parametrize("spec", ["table1", "halton:100"])
def test_gradients_are_closer_to_exact_than_every_local_estimator_on_sparse_data(spec):
    """The reason it is the default up to AUTO_GLOBAL_LIMIT sites: its gradients have the
    smallest RMS error of all estimators on at least five of the six functions (on table1
    the local spline is 0.5 % closer on the cliff's tanh front)."""
    x, y = engine.datasets.sites(spec)
    best = []
    for name in ("franke", "cliff", "saddle", "gentle", "steep", "sphere"):
        f = engine.functions()[name]
        exact = np.column_stack(f.gradient(x, y))
        errors = {
            est: np.sqrt(np.mean((engine.reconstruct(x, y, f(x, y), estimator=est).gradients - exact) ** 2))
            for est in ("lsq", "renka", "cubic", "rbf", "multiquadric")
        }
        best.append(min(errors, key=errors.get))
    assert best.count("multiquadric") >= 5, best


@pytest.mark.parametrize("lattice", [False, True])
def test_the_fit_does_not_depend_on_the_order_of_the_sites(lattice):
    """The dense system is solved with the sites in (x, y) order: shuffled sites give the same
    shape, leave-one-out error and weights to the last bit (before: the factorisation's rounding
    moved a 20 × 14 lattice's surface by 5e-8, and a tile holding the sites in another order
    differed from the global surface by as much)."""
    rng = np.random.default_rng(0)
    if lattice:
        i, j = (a.ravel().astype(float) for a in np.meshgrid(np.arange(20), np.arange(14)))
        points = np.column_stack([3 * i / 60 - 0.5, 0.7 * j / 60 - 0.1])
        z = np.sin(i / 2.3) * np.cos(j / 1.7)
    else:
        points = rng.random((250, 2)) - 0.5
        z = np.sin(3 * points[:, 0]) * np.cos(2 * points[:, 1])
    shuffle = rng.permutation(len(z))
    fit, shuffled = (multiquadric.fit_multiquadric(points[k], z[k]) for k in (np.arange(len(z)), shuffle))
    assert (shuffled.shape, shuffled.loo_rms) == (fit.shape, fit.loo_rms)
    np.testing.assert_array_equal(shuffled.weights, fit.weights[shuffle])
    np.testing.assert_array_equal(shuffled.tail, fit.tail)


def _strip(n, seed, aspect, angle):
    """halton sites of the unit square stretched ``aspect`` times along x, then rotated:
    ``(x, y, u, v)`` with ``(u, v)`` the square's coordinates."""
    u, v = engine.datasets.halton(n, seed=seed)
    c, s = np.cos(angle), np.sin(angle)
    return c * aspect * u - s * v, s * aspect * u + c * v, u, v


@settings(max_examples=15, deadline=None)
@given(n=st.integers(20, 120), seed=st.integers(0, 50), log_aspect=st.floats(1, 7), angle=st.floats(0, np.pi),
       coef=st.lists(st.floats(-5, 5), min_size=6, max_size=6))
@example(n=100, seed=0, log_aspect=4, angle=0.0, coef=[1, 2, -3, 0.5, -2, 4])  # error 1.0 before
@example(n=120, seed=0, log_aspect=7, angle=0.7, coef=[1, 2, -3, 0.5, -2, 4])  # 1.1 before
def test_sites_in_a_long_strip_keep_the_quadratic_tail(n, seed, log_aspect, angle, coef):
    """Sites up to 10⁷ times longer than wide, at any angle, no rescale: the default still
    reproduces a quadratic (of the square's coordinates, so it curves across the strip). Before
    the tail's frame, the monomials' unisolvency test failed from 10⁴ : 1 and the tail dropped
    to a plane (max error 1.0–1.4 on this quadratic, scipy CT 0.8–1.4). (At 10⁸ : 1 the
    sites' own validation starts calling some such strips collinear.)"""
    x, y, u, v = _strip(n, seed, 10.0**log_aspect, angle)
    a, b, c, d, e, f = coef
    q = lambda u, v: a + b * u + c * v + d * u * u + e * u * v + f * v * v  # noqa: E731
    surf = engine.reconstruct(x, y, q(u, v))
    gu, gv = np.meshgrid(np.linspace(0.05, 0.95, 15), np.linspace(0.05, 0.95, 15))
    gx, gy = _strip_points(gu, gv, 10.0**log_aspect, angle)
    values = surf(gx, gy)
    inside = np.isfinite(values)
    assert inside.sum() > 50
    np.testing.assert_allclose(values[inside], q(gu, gv)[inside], rtol=0, atol=1e-6 * (1 + np.abs(coef).sum()))


def _strip_points(u, v, aspect, angle):
    c, s = np.cos(angle), np.sin(angle)
    return c * aspect * u - s * v, s * aspect * u + c * v


def test_a_strip_curving_across_is_as_accurate_as_at_a_thousand_to_one():
    """sin 3u + (v − 0.3)² on halton:100 stretched 10⁴ : 1 and rotated: max error 8.1e-4 as at
    10³ : 1 (0.83 before the tail's frame; scipy CT 0.26, the cubic fit 5.5e-3)."""
    f = lambda u, v: np.sin(3 * u) + (v - 0.3) ** 2  # noqa: E731
    gu, gv = np.meshgrid(np.linspace(0, 1, 33), np.linspace(0, 1, 33))
    errors = {}
    for aspect in (1e3, 1e4):
        x, y, u, v = _strip(100, 0, aspect, 0.4)
        surf = engine.reconstruct(x, y, f(u, v))
        errors[aspect] = np.nanmax(np.abs(surf(*_strip_points(gu, gv, aspect, 0.4)) - f(gu, gv)))
    assert errors[1e3] < 2e-3
    assert errors[1e4] <= 1.1 * errors[1e3]


def test_the_tail_frame_is_the_unit_coordinates_below_its_aspect():
    """On the benchmark's node sets (aspect ≤ 1.5) no frame is used, so nothing moves."""
    p = unit_sites(100)
    assert multiquadric._tail_frame(p) is None
    assert fit_multiquadric(p, np.sin(3 * p[:, 0])).tail_frame is None
    long = p * np.array([100.0, 1.0])
    centre, w = multiquadric._tail_frame(long)
    r = (long - centre) @ w
    np.testing.assert_allclose(r.mean(axis=0), 0.0, atol=1e-12)
    np.testing.assert_allclose(r.T @ r / len(r), np.eye(2), atol=1e-9)  # unit spread, principal axes
