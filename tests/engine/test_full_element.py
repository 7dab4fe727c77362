"""The full elements: bezier-c1 and Clough–Tocher with cross-boundary derivatives at the edge
midpoints from an estimator's fitted function (``build_full``), and the plumbing that hands the
multiquadric's interpolant to them.

Checked: interpolation at the sites, exact reproduction of cubics (which the reduced elements
miss, tests/engine/test_bezier.py), the prescribed midpoint slope, C1 across every interior
edge for any fitted function, gradients against finite differences, and that without one nothing
changes (the large-n and tiled paths build exactly as before).
"""

from __future__ import annotations

import warnings
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import engine
from engine import bezier, multiquadric
from engine.triangulation import triangulate

from tests.engine.test_bezier import (bumps, edge_samples, gradients_and_central_differences, random_polynomial,
                                     random_queries)

FULL = {
    "bezier-c1": (bezier.build_bezier_c1, bezier.evaluate_bezier_c1),
    "clough-tocher": (bezier.build_clough_tocher, bezier.evaluate_clough_tocher),
    "bezier-c1-split": (bezier.build_bezier_c1_split, bezier.evaluate_bezier_c1),
    "clough-tocher-split": (bezier.build_clough_tocher_split, bezier.evaluate_clough_tocher),
}
SPLIT = ["bezier-c1-split", "clough-tocher-split"]
VALUES = {"bezier-c1": bezier.values_bezier_c1, "clough-tocher": bezier.values_clough_tocher}


@pytest.fixture(scope="module")
def tri():
    rng = np.random.default_rng(20240611)  # tests/engine/test_bezier.py's sites
    x, y = rng.random(60), rng.random(60)
    return triangulate(x, y)


class field_of:
    """A test function ``f(p) -> (values, gradients)`` as an estimator's fitted function."""

    def __init__(self, f):
        self.f = f

    def __call__(self, points):
        return self.f(points)[0]

    def gradient(self, points):
        return self.f(points)[1]


def waves(p):
    """A smooth field unrelated to ``bumps``: C1 must hold whatever the field says."""
    x, y = p[:, 0], p[:, 1]
    return np.sin(7 * x) * np.cos(5 * y), np.stack([7 * np.cos(7 * x) * np.cos(5 * y), -5 * np.sin(7 * x) * np.sin(5 * y)], axis=1)


@pytest.mark.parametrize("name", FULL)
def test_full_element_interpolates_values_and_gradients_at_the_sites(name, tri):
    build, evaluate_net = FULL[name]
    z, g = bumps(tri.unit_points)
    simplex = np.repeat(np.arange(tri.ntriangles), 3)
    bary = np.tile(np.eye(3), (tri.ntriangles, 1))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        values, gradients = evaluate_net(build(tri, z, g, field_of(waves)), tri, simplex, bary)
    sites = tri.triangles.reshape(-1)
    np.testing.assert_allclose(values, z[sites], rtol=0, atol=1e-13)
    np.testing.assert_allclose(gradients, g[sites], rtol=0, atol=1e-11)


@pytest.mark.parametrize("degree", [2, 3])
@pytest.mark.parametrize("name", FULL)
def test_full_element_reproduces_cubics_given_their_gradients(name, degree, tri):
    rng = np.random.default_rng(10 + degree)
    poly = random_polynomial(rng, degree)
    build, evaluate_net = FULL[name]
    net = build(tri, *poly(tri.unit_points), field_of(poly))
    simplex, bary, points = random_queries(tri, rng)
    values, gradients = evaluate_net(net, tri, simplex, bary)
    expected, expected_gradient = poly(points)
    np.testing.assert_allclose(values, expected, rtol=0, atol=1e-11)
    np.testing.assert_allclose(gradients, expected_gradient, rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", ["bezier-c1", "clough-tocher"])
def test_reduced_element_misses_the_cubic_the_full_one_reproduces(name, tri):
    """Guard for the test above: the cubic is not reproduced by the reduced element."""
    rng = np.random.default_rng(13)
    cubic = random_polynomial(rng, 3)
    build, evaluate_net = FULL[name]
    simplex, bary, points = random_queries(tri, rng)
    values, _ = evaluate_net(build(tri, *cubic(tri.unit_points)), tri, simplex, bary)
    assert np.abs(values - cubic(points)[0]).max() > 1e-6


@pytest.mark.parametrize("name", FULL)
def test_full_element_is_c1_across_every_interior_edge_for_any_field(name, tri):
    build, evaluate_net = FULL[name]
    net = build(tri, *bumps(tri.unit_points), field_of(waves))
    t, bary_t, u, bary_u = edge_samples(tri)
    value_t, grad_t = evaluate_net(net, tri, t, bary_t)
    value_u, grad_u = evaluate_net(net, tri, u, bary_u)
    np.testing.assert_allclose(value_t, value_u, rtol=0, atol=1e-13)
    assert np.abs(grad_t - grad_u).max() < 1e-9 * np.abs(grad_t).max()
    # and the fitted function changed the surface (the cross-boundary derivative is not the reduced one)
    reduced = evaluate_net(SCHEME_BUILD[name.removesuffix("-split")](tri, *bumps(tri.unit_points)), tri, t, bary_t)[1]
    assert np.abs(reduced - grad_t).max() > 1e-3 * np.abs(grad_t).max()


SCHEME_BUILD = {"bezier-c1": bezier.build_bezier_c1, "clough-tocher": bezier.build_clough_tocher}


def mesh_edges(mesh):
    """``edge_samples``'s view of a mesh: its interior edges (t, i, u, j) and triangles."""
    t, i = np.nonzero(mesh.neighbors >= 0)
    u = mesh.neighbors[t, i]
    keep = t < u
    t, i, u = t[keep], i[keep], u[keep]
    j = np.argmax(mesh.neighbors[u] == t[:, None], axis=1)
    return SimpleNamespace(interior_edges=np.column_stack([t, i, u, j]), triangles=mesh.triangles)


@pytest.mark.parametrize("name", SPLIT)
def test_split_is_c1_across_every_edge_of_the_split(name, tri):
    """The coarse edges' halves and the new edges inside each triangle alike."""
    build, evaluate_net = FULL[name]
    split = build(tri, *bumps(tri.unit_points), field_of(waves))
    mesh = split.mesh
    assert mesh.ntriangles == 4 * tri.ntriangles and mesh.npoints == tri.npoints + len(tri.edges)
    t, bary_t, u, bary_u = edge_samples(mesh_edges(mesh))
    value_t, grad_t = evaluate_net(split.net, mesh, t, bary_t)
    value_u, grad_u = evaluate_net(split.net, mesh, u, bary_u)
    np.testing.assert_allclose(value_t, value_u, rtol=0, atol=1e-13)
    assert np.abs(grad_t - grad_u).max() < 1e-9 * np.abs(grad_t).max()


@pytest.mark.parametrize("name", SPLIT)
def test_split_interpolates_the_fitted_function_at_the_edge_midpoints(name, tri):
    build, evaluate_net = FULL[name]
    split = build(tri, *bumps(tri.unit_points), field_of(waves))
    simplex = np.repeat(np.arange(tri.ntriangles), 3)
    bary = np.tile(np.full((3, 3), 0.5) - 0.5 * np.eye(3), (tri.ntriangles, 1))  # (0, ½, ½), ...
    values, gradients = evaluate_net(split, tri, simplex, bary)
    points = np.einsum("ma,mad->md", bary, tri.unit_points[tri.triangles[simplex]])
    np.testing.assert_allclose(values, waves(points)[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(gradients, waves(points)[1], rtol=0, atol=1e-10)
    np.testing.assert_allclose(VALUES[name.removesuffix("-split")](split, tri, simplex, bary), values, rtol=0, atol=1e-12)


def test_split_locates_each_point_in_the_sub_triangle_holding_it(tri):
    rng = np.random.default_rng(19)
    mesh = bezier.MidpointRefinement.of(tri)
    simplex, bary, points = random_queries(tri, rng, m=2000)
    sub, local = mesh.locate(simplex, bary)
    assert local.min() >= -1e-12 and np.allclose(local.sum(axis=1), 1.0)
    np.testing.assert_allclose(np.einsum("ma,mad->md", local, mesh.unit_points[mesh.triangles[sub]]), points, atol=1e-12)
    assert set(np.unique(sub % 4)) == {0, 1, 2, 3}


def test_full_clough_tocher_is_c1_across_its_split_edges(tri):
    net = bezier.build_clough_tocher(tri, *bumps(tri.unit_points), field_of(waves))
    s = np.array([0.05, 0.3, 0.6, 0.95])
    for a in range(3):
        bary = np.empty((len(s), 3))
        bary[:, a] = 1 / 3 + s * 2 / 3
        bary[:, (a + 1) % 3] = bary[:, (a + 2) % 3] = (1 - bary[:, a]) / 2
        simplex = np.repeat(np.arange(tri.ntriangles), len(s))
        bary = np.tile(bary, (tri.ntriangles, 1))
        v1, g1 = bezier.evaluate_clough_tocher(net, tri, simplex, bary, micro=np.full(len(simplex), (a + 1) % 3))
        v2, g2 = bezier.evaluate_clough_tocher(net, tri, simplex, bary, micro=np.full(len(simplex), (a + 2) % 3))
        np.testing.assert_allclose(v1, v2, rtol=0, atol=1e-13)
        assert np.abs(g1 - g2).max() < 1e-9 * np.abs(g1).max()


def test_bezier_c1_cross_boundary_slope_at_each_midpoint_is_the_fields():
    """On every edge the blend is P_i, whose derivative along the Goodman–Said direction at the
    midpoint is the field's slope there (interior and hull edges alike)."""
    rng = np.random.default_rng(14)
    tri = triangulate(rng.random(40), rng.random(40))
    z, g = bumps(tri.unit_points)
    net = bezier.build_bezier_c1(tri, z, g, field_of(waves))
    vertices = tri.unit_points[tri.triangles]
    directions = bezier.goodman_said_directions(tri)
    for i in range(3):
        bary = np.full((tri.ntriangles, 3), 0.5)
        bary[:, i] = 0.0
        _, gradient = bezier.evaluate_bezier_c1(net, tri, np.arange(tri.ntriangles), bary)
        vector = np.einsum("ta,tax->tx", directions[:, i], vertices)
        midpoints = np.einsum("ta,tax->tx", bary, vertices)
        expected = (waves(midpoints)[1] * vector).sum(axis=1)
        np.testing.assert_allclose((gradient * vector).sum(axis=1), expected, rtol=0, atol=1e-10)


@pytest.mark.parametrize("name", FULL)
def test_full_element_gradient_matches_finite_differences_of_values(name, tri):
    rng = np.random.default_rng(15)
    build, evaluate_net = FULL[name]
    net = build(tri, *bumps(tri.unit_points), field_of(bumps))
    gradients, finite = gradients_and_central_differences(net, evaluate_net, tri, rng)
    np.testing.assert_allclose(gradients, finite, rtol=0, atol=1e-6 * np.abs(gradients).max())


@pytest.mark.parametrize("bad", [lambda p: (p[:1, 0], p[:1]), lambda p: (p[:, 0], np.full_like(p, np.nan))])
@pytest.mark.parametrize("name", FULL)
def test_a_fitted_function_giving_the_wrong_shape_or_nan_is_refused(name, bad, tri):
    build, _ = FULL[name]
    with pytest.raises(ValueError, match="fitted function gave"):
        build(tri, *bumps(tri.unit_points), field_of(bad))


# ---- the multiquadric's field and the plumbing ------------------------------------------------


def test_multiquadric_gradient_is_the_derivative_of_its_values():
    rng = np.random.default_rng(16)
    points = rng.random((40, 2)) - 0.5
    fit = multiquadric.fit_multiquadric(points, np.sin(3 * points[:, 0]) + points[:, 1] ** 2)
    at = rng.random((50, 2)) - 0.5
    np.testing.assert_allclose(fit.gradient(at), fit.derivatives(at)[0], rtol=0, atol=1e-10)
    h = 1e-4  # the flat shapes' weights are large: values carry ~1e-11 of rounding
    for axis in range(2):
        step = np.zeros(2)
        step[axis] = h
        finite = (fit(at + step) - fit(at - step)) / (2 * h)
        np.testing.assert_allclose(fit.gradient(at)[:, axis], finite, rtol=0, atol=1e-5)


def test_fitted_function_reuses_the_fit_the_estimate_made(monkeypatch):
    x, y = engine.datasets.halton(50)
    tri = triangulate(x, y)
    z = np.cos(3 * x) * y
    calls = []
    real_fit = multiquadric.fit_multiquadric
    monkeypatch.setattr(multiquadric, "fit_multiquadric", lambda *a: calls.append(1) or real_fit(*a))
    gradients, _ = multiquadric.estimate_multiquadric(tri, z)
    fitted = multiquadric.fitted_function(tri, z)
    assert len(calls) == 1
    np.testing.assert_allclose(fitted.gradient(tri.unit_points), gradients, rtol=0, atol=1e-10)
    np.testing.assert_allclose(fitted(tri.unit_points), z, rtol=0, atol=1e-9)
    multiquadric.fitted_function(tri, z)  # taken once: a second call fits again
    assert len(calls) == 2
    assert multiquadric.fitted_function(tri, z, max_sites=49) is None


@pytest.mark.parametrize("scheme", ["bezier-c1", "clough-tocher"])
def test_reconstruct_with_the_multiquadric_builds_the_split_full_element(scheme):
    x, y = engine.datasets.halton(60)
    z = np.exp(-4 * ((x - 0.4) ** 2 + (y - 0.6) ** 2))
    surf = engine.reconstruct(x, y, z, estimator="multiquadric", scheme=scheme)
    tri = surf.triangulation
    fit = multiquadric.fit_multiquadric(tri.unit_points, surf.z)
    expected = FULL[scheme + "-split"][0](tri, surf.z, surf._unit_gradients, fit)
    assert isinstance(surf._net, bezier.RefinedNet)
    np.testing.assert_array_equal(surf._net.net.ordinates, expected.net.ordinates)
    # the surface is closer to the interpolant than the reduced element on the same gradients
    reduced = SCHEME_BUILD[scheme](tri, surf.z, surf._unit_gradients)
    simplex, bary, points = random_queries(tri, np.random.default_rng(20))
    split_values = FULL[scheme][1](surf._net, tri, simplex, bary)[0]
    reduced_values = FULL[scheme][1](reduced, tri, simplex, bary)[0]
    assert np.abs(split_values - fit(points)).max() < 0.2 * np.abs(reduced_values - fit(points)).max()


def test_without_a_field_the_build_is_the_reduced_element_bit_for_bit():
    """auto above its global limit (the cubic fit), exact gradients and the C0 scheme build
    exactly what ``build`` builds (so the large-n and tiled paths are unchanged)."""
    rng = np.random.default_rng(17)
    x, y = rng.random(400), rng.random(400)
    z = np.sin(4 * x) * y
    surf = engine.reconstruct(x, y, z)
    tri = surf.triangulation
    np.testing.assert_array_equal(surf._net.ordinates, bezier.build_bezier_c1(tri, surf.z, surf._unit_gradients).ordinates)
    exact = engine.reconstruct(x, y, z, gradients=(4 * np.cos(4 * x) * y, np.sin(4 * x)))
    np.testing.assert_array_equal(exact._net.ordinates, bezier.build_bezier_c1(tri, surf.z, exact._unit_gradients).ordinates)
    c0 = engine.reconstruct(x[:60], y[:60], z[:60], estimator="multiquadric", scheme="bezier")
    np.testing.assert_array_equal(c0._net.ordinates, bezier.build_bezier(c0.triangulation, c0.z, c0._unit_gradients).ordinates)


class FieldPlugin:
    """An estimator with the exact gradients and the fitted function of a cubic, and a scheme
    without ``build_full``."""

    def __init__(self, poly):
        self.poly = poly

    def estimate(self, triangulation, z):
        return self.poly(triangulation.unit_points)[1], None

    def fitted(self, triangulation, z):
        return field_of(self.poly)

    @engine.hookimpl
    def bezsurf_derivative_estimators(self, register):
        register(engine.DerivativeEstimator(name="cubic-field", estimate=self.estimate, fitted=self.fitted))

    @engine.hookimpl
    def bezsurf_patch_schemes(self, register):
        register(engine.PatchScheme(name="reduced-only", build=bezier.build_bezier_c1,
                                    evaluate=bezier.evaluate_bezier_c1))


def test_a_plugin_estimators_fitted_function_reaches_schemes_with_build_full_only():
    from engine.registry import build_registry, set_default_registry

    rng = np.random.default_rng(18)
    poly = random_polynomial(rng, 3)
    set_default_registry(build_registry([("field-plugin", FieldPlugin(poly), "test")], entry_points=False))
    try:
        x, y = rng.random(50), rng.random(50)
        unit = triangulate(x, y).unit_points
        z = poly(unit)[0]  # a cubic of the unit coordinates, as the plugin's gradients say
        full = engine.reconstruct(x, y, z, estimator="cubic-field")
        reduced = engine.reconstruct(x, y, z, estimator="cubic-field", scheme="reduced-only")
        simplex, bary, points = random_queries(full.triangulation, rng)
        expected = poly(points)[0]
        values_full = bezier.evaluate_bezier_c1(full._net, full.triangulation, simplex, bary)[0]
        values_reduced = bezier.evaluate_bezier_c1(reduced._net, reduced.triangulation, simplex, bary)[0]
        assert np.abs(values_full - expected).max() < 1e-10
        assert np.abs(values_reduced - expected).max() > 1e-6
    finally:
        set_default_registry(None)


def test_multiquadric_values_and_gradients_in_passes_equal_one_pass(monkeypatch):
    rng = np.random.default_rng(21)
    points = rng.random((30, 2)) - 0.5
    fit = multiquadric.fit_multiquadric(points, np.cos(4 * points[:, 0]) * points[:, 1])
    at = rng.random((500, 2)) - 0.5
    whole = fit(at), fit.gradient(at)
    monkeypatch.setattr(multiquadric, "_rows_per_pass", lambda n: 7)
    # equal to the rounding of sums over large weights (the flat shapes'), not bit for bit: two
    # orders of summation of n terms differ by at most 2 n u Σ|λ_j| max|term_j / λ_j| (recursive
    # summation's bound), with |φ| <= sqrt(1 + 2ε²) on the square and |∇φ| <= ε
    # (Σ|λ| = 1.1e7 here: 1.9e-9 and 1.0e-10 measured against bounds of 2.1e-7 and 9.7e-8)
    bound = 2 * len(points) * np.finfo(float).eps * np.abs(fit.weights).sum()
    np.testing.assert_allclose(fit(at), whole[0], rtol=0, atol=bound * np.sqrt(1 + 2 * fit.shape ** 2))
    np.testing.assert_allclose(fit.gradient(at), whole[1], rtol=0, atol=bound * fit.shape)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(8, 80), seed=st.integers(0, 2**31 - 1), scheme=st.sampled_from(["bezier-c1", "clough-tocher"]))
def test_split_reproduces_cubics_and_is_c1_on_any_sites(n, seed, scheme):
    """For random sites: the split full element, given a random cubic's values, gradients and
    fitted function, is that cubic (values and gradients) and C1 across every edge of the split."""
    rng = np.random.default_rng(seed)
    tri = triangulate(rng.random(n), rng.random(n))
    cubic = random_polynomial(rng, 3)
    build, evaluate_net = FULL[scheme + "-split"]
    split = build(tri, *cubic(tri.unit_points), field_of(cubic))
    simplex, bary, points = random_queries(tri, rng, m=200)
    values, gradients = evaluate_net(split, tri, simplex, bary)
    expected, expected_gradient = cubic(points)
    scale = 1.0 + np.abs(expected).max()
    assert np.abs(values - expected).max() < 1e-9 * scale
    assert np.abs(gradients - expected_gradient).max() < 1e-6 * (1.0 + np.abs(expected_gradient).max())
    t, bary_t, u, bary_u = edge_samples(mesh_edges(split.mesh))
    grad_t = evaluate_net(split.net, split.mesh, t, bary_t)[1]
    grad_u = evaluate_net(split.net, split.mesh, u, bary_u)[1]
    assert np.abs(grad_t - grad_u).max() < 1e-7 * (1.0 + np.abs(grad_t).max())


def test_auto_on_sites_without_a_well_conditioned_multiquadric_searches_the_shapes_once(monkeypatch):
    """Nearly coincident sites, too many to be stray copies (multiquadric.fit_spread_out): the
    estimate falls back to the cubic fit and the scheme to the reduced element, without a second
    (failing) shape search."""
    calls = []
    real_fit = multiquadric.fit_multiquadric

    def counted(*args):
        calls.append(1)
        return real_fit(*args)

    monkeypatch.setattr(multiquadric, "fit_multiquadric", counted)
    rng = np.random.default_rng(22)
    x, y = rng.random(30), rng.random(30)
    x[1:8:2], y[1:8:2] = x[0:8:2] + 1e-9, y[0:8:2]  # four pairs a rounding error apart: no shape is trusted
    z = np.sin(3 * x) + y
    surf = engine.reconstruct(x, y, z)
    assert len(calls) == 1
    assert isinstance(surf._net, bezier.ControlNet)  # reduced: auto took the cubic fit
    np.testing.assert_array_equal(surf._net.ordinates, bezier.build_bezier_c1(surf.triangulation, surf.z, surf._unit_gradients).ordinates)
