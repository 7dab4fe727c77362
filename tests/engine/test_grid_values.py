"""The values-only grid path: ``surf.grid(xs, ys)`` (scan chunks, affine barycentric coordinates,
each scheme's ``values``) gives what generic evaluation ``surf(X, Y)`` gives, node for node."""

from __future__ import annotations

import numpy as np
import pytest

import engine
from engine import bezier
from engine.registry import build_registry, set_default_registry

SCHEMES = ("bezier", "bezier-c1", "clough-tocher")


@pytest.fixture(scope="module")
def sites():
    x, y = engine.datasets.uniform(600, seed=7)
    return x, y, engine.functions()["franke"](x, y)


def _uneven_axis(lo: float, hi: float, n: int) -> np.ndarray:
    """Nodes crowded towards ``lo``: not evenly spaced, so the scan takes the binary search."""
    return lo + (hi - lo) * (np.geomspace(1.0, 11.0, n) - 1.0) / 10.0


def _assert_grid_matches_pointwise(surf, xs, ys):
    z = surf.grid(xs, ys)
    X, Y = np.meshgrid(xs, ys)
    reference = surf(X, Y)
    assert z.shape == (len(ys), len(xs))
    assert np.array_equal(np.isnan(z), np.isnan(reference))
    inside = ~np.isnan(reference)
    assert inside.any() and (~inside).any()
    scale = np.max(np.abs(surf.z))
    assert np.max(np.abs(z[inside] - reference[inside])) <= 1e-12 * scale


@pytest.mark.parametrize("scheme", SCHEMES)
def test_grid_values_match_pointwise_evaluation_on_an_even_grid_beyond_the_hull(sites, scheme):
    surf = engine.reconstruct(*sites, scheme=scheme)
    _assert_grid_matches_pointwise(surf, np.linspace(-0.1, 1.1, 241), np.linspace(-0.05, 1.05, 199))


@pytest.mark.parametrize("scheme", SCHEMES)
def test_grid_values_match_pointwise_evaluation_on_uneven_and_descending_axes(sites, scheme):
    surf = engine.reconstruct(*sites, scheme=scheme)
    xs = _uneven_axis(-0.1, 1.1, 173)
    ys = np.linspace(1.1, -0.1, 151)  # descending
    _assert_grid_matches_pointwise(surf, xs, ys)
    _assert_grid_matches_pointwise(surf, xs[::-1], _uneven_axis(-0.2, 1.0, 90))


@pytest.mark.parametrize("scheme", SCHEMES)
def test_grid_interpolates_the_data_at_nodes_that_are_sites(scheme):
    # sites on a subset of the grid's own nodes: the grid must return z there exactly
    axis = np.linspace(0.0, 1.0, 61)
    rng = np.random.default_rng(3)
    picked = rng.choice(len(axis) ** 2, size=400, replace=False)
    x, y = axis[picked % len(axis)], axis[picked // len(axis)]
    z = engine.functions()["franke"](x, y)
    surf = engine.reconstruct(x, y, z, scheme=scheme)
    grid = surf.grid(axis, axis).ravel()
    assert np.max(np.abs(grid[picked] - z)) <= 1e-12 * np.max(np.abs(z))


@pytest.mark.parametrize("scheme", SCHEMES)
def test_grid_gradients_match_pointwise_gradients(sites, scheme):
    surf = engine.reconstruct(*sites, scheme=scheme)
    xs, ys = np.linspace(-0.1, 1.1, 67), _uneven_axis(0.0, 1.0, 53)
    z, gx, gy = surf.grid_gradient(xs, ys)
    X, Y = np.meshgrid(xs, ys)
    rx, ry = surf.gradient(X, Y)
    np.testing.assert_allclose(z, surf(X, Y), rtol=0, atol=1e-12, equal_nan=True)
    np.testing.assert_allclose(gx, rx, rtol=0, atol=1e-10, equal_nan=True)
    np.testing.assert_allclose(gy, ry, rtol=0, atol=1e-10, equal_nan=True)
    # the values-only path gives the same numbers, to rounding
    np.testing.assert_allclose(surf.grid(xs, ys), z, rtol=0, atol=1e-13, equal_nan=True)


@pytest.mark.parametrize("scheme", SCHEMES)
def test_scheme_values_equal_evaluate_grouped_by_triangle_and_shuffled(sites, scheme):
    # grouped (grid chunks, long runs: power form) and shuffled (point by point: de Casteljau)
    surf = engine.reconstruct(*sites, scheme=scheme)
    obj = engine.schemes()[scheme]
    ux, uy = surf.triangulation.normalization.to_unit(np.linspace(0, 1, 400), np.linspace(0, 1, 400))
    nodes, simplex, bary = next(iter(surf._locator.scan_grid(ux, uy)))
    assert bezier._runs(simplex) is not None  # the grouped case really takes the per-triangle path
    shuffle = np.random.default_rng(0).permutation(len(simplex))
    assert bezier._runs(simplex[shuffle]) is None
    for s, b in ((simplex, bary), (simplex[shuffle], bary[shuffle])):
        expected = obj.evaluate(surf._net, surf.triangulation, s, b)[0]
        np.testing.assert_allclose(obj.values(surf._net, surf.triangulation, s, b), expected, rtol=0, atol=1e-13)


def test_cubic_power_form_agrees_with_de_casteljau():
    rng = np.random.default_rng(5)
    ordinates = rng.normal(size=(10, 50))
    lam = rng.dirichlet([1, 1, 1], size=50).T
    power = bezier.cubic_power_form({index: ordinates[k] for k, index in enumerate(bezier.CUBIC_INDICES)})
    expected = bezier._cubic_value_rows(ordinates, lam)[0]
    np.testing.assert_allclose(bezier._horner_cubic(power, lam[1], lam[2]), expected, rtol=0, atol=1e-14)
    # a missing ordinate is a zero one
    without = {index: ordinates[k] for k, index in enumerate(bezier.CUBIC_INDICES) if index != (1, 1, 1)}
    ordinates[bezier._B111] = 0.0
    np.testing.assert_allclose(bezier._horner_cubic(bezier.cubic_power_form(without), lam[1], lam[2]),
                               bezier._cubic_value_rows(ordinates, lam)[0], rtol=0, atol=1e-14)


def test_values_at_the_vertices_are_the_data_despite_the_blend_singularity(sites):
    surf = engine.reconstruct(*sites)  # bezier-c1: the blend's weights all vanish at a vertex
    tri = surf.triangulation
    simplex = np.repeat(np.arange(tri.ntriangles), 3)
    bary = np.tile(np.eye(3), (tri.ntriangles, 1))
    values = bezier.values_bezier_c1(surf._net, tri, simplex, bary)
    np.testing.assert_allclose(values, surf.z[tri.triangles.ravel()], rtol=0, atol=1e-14)


# ----------------------------------------------------------------------------------------------
# plugin schemes without a values path fall back to evaluate


class _EvaluateOnly:
    """bezier-c1 re-registered without ``values``: the engine must fall back to ``evaluate``."""

    calls = 0

    @staticmethod
    def evaluate(net, triangulation, simplex, bary):
        _EvaluateOnly.calls += 1
        return bezier.evaluate_bezier_c1(net, triangulation, simplex, bary)

    @engine.hookimpl
    def bezsurf_patch_schemes(self, register):
        register(engine.PatchScheme(name="evaluate-only", build=bezier.build_bezier_c1, evaluate=self.evaluate))


@pytest.fixture
def evaluate_only():
    set_default_registry(build_registry([("evaluate_only", _EvaluateOnly(), "test")], entry_points=False))
    try:
        yield
    finally:
        set_default_registry(None)


def test_plugin_scheme_without_values_grids_through_evaluate(sites, evaluate_only):
    assert engine.schemes()["evaluate-only"].values is None
    surf = engine.reconstruct(*sites, scheme="evaluate-only")
    xs, ys = np.linspace(-0.1, 1.1, 131), _uneven_axis(1.1, -0.1, 97)
    before = _EvaluateOnly.calls
    _assert_grid_matches_pointwise(surf, xs, ys)
    assert _EvaluateOnly.calls > before
    builtin = engine.reconstruct(*sites)
    np.testing.assert_allclose(surf.grid(xs, ys), builtin.grid(xs, ys), rtol=0, atol=1e-13, equal_nan=True)


@pytest.mark.parametrize("grouped", [True, False])
def test_values_just_outside_a_triangle_follow_evaluates_clipping_rule(sites, grouped):
    # a locator may report coordinates slightly below zero, near a vertex (two of them) or an
    # edge (one); the blend must be taken at clipped coordinates there, as evaluate does
    surf = engine.reconstruct(*sites)
    tri = surf.triangulation
    eps = 1e-9
    offsets = np.array([
        [1 + 2 * eps, -eps, -eps], [-eps, 1 + 2 * eps, -eps], [-eps, -eps, 1 + 2 * eps],  # at vertices
        [0.5 + eps, 0.5, -eps], [-eps, 0.3, 0.7 + eps], [0.6, -eps, 0.4 + eps],  # across edges
        [1 + eps, -eps, 0.0], [0.0, 1.0, 0.0], [1 / 3, 1 / 3, 1 / 3],
        [0.2, 0.3, 0.5], [0.1, 0.1, 0.8], [0.45, 0.1, 0.45],
    ])
    simplex = np.repeat(np.arange(tri.ntriangles), len(offsets))
    bary = np.tile(offsets, (tri.ntriangles, 1))
    if not grouped:
        order = np.random.default_rng(1).permutation(len(simplex))
        simplex, bary = simplex[order], bary[order]
    assert (bezier._runs(simplex) is not None) == grouped
    expected = bezier.evaluate_bezier_c1(surf._net, tri, simplex, bary)[0]
    values = bezier.values_bezier_c1(surf._net, tri, simplex, bary)
    assert np.all(np.isfinite(values))
    np.testing.assert_allclose(values, expected, rtol=0, atol=1e-13)


def test_a_grid_with_an_empty_axis_is_empty_shaped_as_meshgrid():
    x, y = engine.datasets.halton(40)
    for z in (x + y, x + 1j * y):
        surf = engine.reconstruct(x, y, z)
        for xs, ys in (([], [0.5]), ([0.2, 0.4], []), ([], [])):
            assert surf.grid(xs, ys).shape == np.meshgrid(xs, ys)[0].shape == surf(*np.meshgrid(xs, ys)).shape
            assert all(g.shape == (len(ys), len(xs)) for g in surf.grid_gradient(xs, ys))
