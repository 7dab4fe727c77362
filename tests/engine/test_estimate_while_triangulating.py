"""Estimators that need only the sites run while Qhull triangulates: same results, the data's
errors first, and plugins that need the triangles still get them."""

from __future__ import annotations

import numpy as np
import pytest

import engine
from engine.derivatives import CUBIC_NEIGHBOURS, estimate_weighted
from engine.registry import build_registry, set_default_registry
from engine.triangulation import Sites, Triangulation, triangulate


class _Recorder:
    """Two plugin estimators that record what they were given; one of them can fail."""

    seen: dict[str, type] = {}

    @staticmethod
    def points_only(sites, z):
        _Recorder.seen["points-only"] = type(sites)
        return estimate_weighted(sites, z, k=CUBIC_NEIGHBOURS, degree=3)

    @staticmethod
    def with_triangles(triangulation, z):
        _Recorder.seen["with-triangles"] = type(triangulation)
        assert triangulation.ntriangles > 0
        return estimate_weighted(triangulation, z, k=CUBIC_NEIGHBOURS, degree=3)

    @staticmethod
    def failing(sites, z):
        raise RuntimeError("estimator broke")

    @engine.hookimpl
    def bezsurf_derivative_estimators(self, register):
        register(engine.DerivativeEstimator(name="points-only", estimate=self.points_only, needs_triangulation=False))
        register(engine.DerivativeEstimator(name="with-triangles", estimate=self.with_triangles))
        register(engine.DerivativeEstimator(name="failing", estimate=self.failing, needs_triangulation=False))


@pytest.fixture
def recorder():
    set_default_registry(build_registry([("recorder", _Recorder(), "test")], entry_points=False))
    _Recorder.seen.clear()
    try:
        yield _Recorder
    finally:
        set_default_registry(None)


@pytest.fixture(autouse=True)
def overlap_small_sets(monkeypatch):
    """Small sets are estimated after Qhull; let these small tests take the overlapped path."""
    monkeypatch.setattr("engine.surface.OVERLAP_MIN_SITES", 0)


def test_small_sets_are_estimated_after_triangulating(recorder, monkeypatch):
    monkeypatch.setattr("engine.surface.OVERLAP_MIN_SITES", 1000)
    x, y = engine.datasets.halton(400, seed=2)
    engine.reconstruct(x, y, x * y, estimator="points-only")
    assert recorder.seen["points-only"] is Triangulation


def test_a_points_only_estimator_gets_sites_and_the_same_answer(recorder):
    x, y = engine.datasets.halton(400, seed=2)
    z = engine.functions()["franke"](x, y)
    surf = engine.reconstruct(x, y, z, estimator="points-only")
    assert recorder.seen["points-only"] is Sites
    serial, _ = estimate_weighted(triangulate(x, y), z, k=CUBIC_NEIGHBOURS, degree=3)
    np.testing.assert_allclose(surf.triangulation.normalization.gradient_to_unit(surf.gradients), serial, rtol=1e-14, atol=1e-15)
    np.testing.assert_array_equal(surf.triangulation.unit_points, triangulate(x, y).unit_points)


def test_an_estimator_that_needs_the_triangulation_gets_it(recorder):
    x, y = engine.datasets.halton(50)
    engine.reconstruct(x, y, x * y, estimator="with-triangles")
    assert recorder.seen["with-triangles"] is Triangulation


def test_the_built_in_default_runs_beside_qhull():
    assert not engine.estimators()["auto"].needs_triangulation
    assert engine.estimators()["lsq"].needs_triangulation  # it fits over Delaunay rings


def test_a_problem_with_the_sites_is_reported_before_the_estimators_failure(recorder):
    x, y = engine.datasets.halton(30)
    x, y = np.append(x, x[4] + 1e-13), np.append(y, y[4])  # nearly coincident: Qhull's check
    with pytest.raises(ValueError) as info:
        engine.reconstruct(x, y, x + y, estimator="failing")
    assert "estimator broke" not in str(info.value)
    assert "coincid" in str(info.value) or "duplicate" in str(info.value) or "close" in str(info.value)


def test_the_estimators_failure_is_reported_when_the_sites_are_fine(recorder):
    x, y = engine.datasets.halton(30)
    with pytest.raises(engine.PluginError, match="estimator 'failing'.*estimator broke"):
        engine.reconstruct(x, y, x + y, estimator="failing")


def test_exact_duplicates_are_merged_and_estimated_on_the_merged_sites(recorder):
    x, y = engine.datasets.halton(40)
    x2, y2 = np.append(x, x[7]), np.append(y, y[7])
    z2 = np.append(x * y, x[7] * y[7])
    with pytest.warns(engine.validation.DuplicateSitesWarning):
        surf = engine.reconstruct(x2, y2, z2, estimator="points-only")
    assert surf.triangulation.npoints == 40 and surf.gradients.shape == (40, 2)
    assert surf.residual() < 1e-12
