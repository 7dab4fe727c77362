"""The data-driven choice ``cv-select`` (engine.selection): what it cross-validates, and that it
keeps the estimators' exactness."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import engine
from engine import selection
from engine.triangulation import triangulate


def test_scores_are_the_leave_one_out_errors_of_the_rebuilt_surfaces():
    """Brute force: drop each cross-validation site, rebuild the bezier-c1 surface with the cubic
    fit through engine.reconstruct, and evaluate it there."""
    x, y = engine.datasets.halton(40, seed=2)
    f = engine.functions()["saddle"]
    z = f(x, y)
    tri = triangulate(x, y)
    left_out = selection.cross_validation_sites(tri.unit_points)
    errors = []
    for k in left_out:
        keep = np.arange(len(x)) != k
        surf = engine.reconstruct(x[keep], y[keep], z[keep], estimator="cubic")
        errors.append(surf(x[k : k + 1], y[k : k + 1])[0] - z[k])
    scores = selection.cross_validation_scores(tri, z, candidates=("cubic",))
    assert scores["cubic"] == pytest.approx(np.sqrt(np.mean(np.square(errors))), rel=1e-9)


def test_left_out_sites_are_interior_and_the_most_isolated():
    x, y = engine.datasets.uniform(80, seed=5)
    tri = triangulate(x, y)
    chosen = selection.cross_validation_sites(tri.unit_points, 10, spread="isolated")
    hull = set(tri.delaunay.convex_hull.ravel())
    assert len(chosen) == 10 and not hull.intersection(chosen)
    from scipy.spatial import cKDTree

    nearest = cKDTree(tri.unit_points).query(tri.unit_points, k=2)[0][:, 1]
    interior = np.setdiff1d(np.arange(80), list(hull))
    assert nearest[chosen].min() >= np.sort(nearest[interior])[-10]


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), n=st.integers(12, 60), c=st.tuples(*[st.floats(-3, 3)] * 6))
def test_selection_is_exact_on_quadratics(seed, n, c):
    """Every candidate but the pure energy is exact on quadratics, and on quadratic data they
    cross-validate to rounding, so the pure energy is never chosen there."""
    x, y = engine.datasets.uniform(n, seed=seed)
    z = c[0] + c[1] * x + c[2] * y + c[3] * x * x + c[4] * x * y + c[5] * y * y
    surf = engine.reconstruct(x, y, z, estimator="cv-select")
    exact = np.column_stack([c[1] + 2 * c[3] * x + c[4] * y, c[2] + c[4] * x + 2 * c[5] * y])
    np.testing.assert_allclose(surf.gradients, exact, atol=1e-6 * (1 + max(map(abs, c))))


def test_the_chosen_candidate_is_used_on_all_the_data():
    x, y = engine.datasets.table1()
    z = engine.functions()["cliff"](x, y)
    tri = triangulate(x, y)
    name = selection.select_estimator(tri, z)
    expected = selection._ESTIMATES[name](selection._Fold(tri, z))[0]
    np.testing.assert_allclose(selection.estimate_selected(tri, z)[0], expected, rtol=1e-12, atol=1e-12)


def test_refuses_more_sites_than_its_limit():
    x, y = engine.datasets.halton(selection.CV_LIMIT + 1)
    with pytest.raises(ValueError, match="cv-select.*Use 'auto'"):
        selection.estimate_selected(triangulate(x, y), x)


def test_interpolates_and_is_c1():
    x, y = engine.datasets.halton(50, seed=8)
    z = engine.functions()["steep"](x, y)
    surf = engine.reconstruct(x, y, z, estimator="cv-select")
    np.testing.assert_allclose(surf(x, y), z, atol=1e-12)
    assert surf.continuity == 1 and surf.scheme == "bezier-c1"


# --------------------------------------------------------------------------- auto: the calmed multiquadric


def rb_oscillating(x, y):
    """Renka & Brown (1999) F7: two periods of an oscillation over the square."""
    return 2 * np.cos(10 * x) * np.sin(10 * y) + np.sin(10 * x * y)


def waves(x, y):
    return np.cos(4 * np.pi * x) * np.cos(4 * np.pi * y)


def test_auto_is_the_multiquadric_bit_for_bit_where_it_resolves_the_data():
    """rho <= 1 (the multiquadric predicts left-out sites better than the mean): nothing changes."""
    x, y = engine.datasets.table1()
    z = engine.functions()["franke"](x, y)
    fit = engine.multiquadric.fit_multiquadric(triangulate(x, y).unit_points, z)
    assert selection.resolution(fit, z) < 1
    auto, mq = (engine.reconstruct(x, y, z, estimator=name) for name in ("auto", "multiquadric"))
    np.testing.assert_array_equal(auto.gradients, mq.gradients)
    np.testing.assert_array_equal(auto.hessians, mq.hessians)
    qx, qy = engine.datasets.halton(300, seed=4)
    np.testing.assert_array_equal(auto(qx, qy), mq(qx, qy))


@pytest.mark.parametrize("f", [rb_oscillating, waves], ids=["rb-oscillating", "waves"])
def test_auto_blends_in_the_energy_surface_by_the_multiquadrics_loo_error(f):
    """rho > 1 on table1 (under-resolved oscillation): the site gradients are
    w g_mq + (1 - w) g_energy with w = 1 / rho², and the fitted function the schemes split
    with is the same blend of the two surfaces."""
    x, y = engine.datasets.table1()
    z = f(x, y)
    tri = triangulate(x, y)
    fit = engine.multiquadric.fit_multiquadric(tri.unit_points, z)
    rho = selection.resolution(fit, z)
    assert rho > 1
    w = selection.multiquadric_weight(rho)
    assert w == pytest.approx(1 / rho**2)
    g, h = selection.estimate_auto(tri, z)
    fitted = selection.auto_fitted(tri, z)
    assert h is None and isinstance(fitted, selection.CalmedFunction) and fitted.weight == w
    g_mq = fit.derivatives()[0]
    g_energy = selection._pure_energy(selection._Fold(tri, z))[0]
    np.testing.assert_allclose(g, w * g_mq + (1 - w) * g_energy, rtol=1e-9, atol=1e-9 * np.abs(g).max())
    at = tri.unit_points[tri.triangles].mean(axis=1)  # centroids
    net = engine.bezier.build_bezier_c1(tri, z, g_energy)
    simplex = np.arange(tri.ntriangles)
    values, slopes = engine.bezier.evaluate_bezier_c1(net, tri, simplex, np.full((len(simplex), 3), 1 / 3))
    np.testing.assert_allclose(fitted(at), w * fit(at) + (1 - w) * values, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(fitted.gradient(at), w * fit.gradient(at) + (1 - w) * slopes, rtol=1e-12, atol=1e-12)
    surf = engine.reconstruct(x, y, z)  # the default, through the engine: interpolates, split full element
    np.testing.assert_allclose(surf(x, y), z, atol=1e-12)
    assert type(surf._net).__name__ == "RefinedNet"
    # at the sites the blend passes through the data and has the blended gradients
    np.testing.assert_allclose(fitted(tri.unit_points), z, atol=1e-10)
    np.testing.assert_allclose(fitted.gradient(tri.unit_points), g, atol=1e-8 * np.abs(g).max())


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), n=st.integers(12, 80))
def test_auto_on_unresolved_data_interpolates_with_the_blended_gradients(seed, n):
    """Noise is the extreme of data that do not resolve a function (rho > 1 in most examples):
    the calmed surface still interpolates, is finite in the hull, and has at the sites the
    gradients the estimate returned; where rho <= 1 it is the multiquadric's."""
    x, y = engine.datasets.uniform(n, seed=seed)
    z = np.random.default_rng(seed).normal(size=n)
    tri = triangulate(x, y)
    fit = engine.multiquadric.fit_multiquadric(tri.unit_points, z)
    w = selection.multiquadric_weight(selection.resolution(fit, z))
    surf = engine.reconstruct(x, y, z)
    np.testing.assert_allclose(surf(x, y), z, atol=1e-10)
    qx, qy = engine.datasets.halton(200, seed=seed % 7)
    values = surf(qx * np.ptp(x) + x.min(), qy * np.ptp(y) + y.min())
    assert np.isfinite(values[~np.isnan(values)]).all()
    g, h = selection.estimate_auto(tri, z)
    selection.auto_fitted(tri, z)  # taken, as the engine does
    if w < 1:
        assert h is None and surf.hessians is None
        np.testing.assert_allclose(surf._unit_gradients, g, rtol=1e-9, atol=1e-9 * np.abs(g).max())
    else:
        np.testing.assert_array_equal(g, fit.derivatives()[0])
