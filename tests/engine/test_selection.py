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
