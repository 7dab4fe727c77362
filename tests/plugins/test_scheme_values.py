"""A plugin scheme's optional ``values``: checked at registration, used for values-only
evaluation (grids and ``surf(x, y)``), guarded like ``evaluate``."""

from __future__ import annotations

import types

import numpy as np
import pytest

import engine
from engine import bezier
from engine.registry import PluginError


@pytest.fixture
def scheme_plugin(plugin):
    """``scheme_plugin(scheme) -> registry``: a plugin registering ``scheme`` (conftest's ``plugin``)."""

    def register(scheme: engine.PatchScheme):
        @engine.hookimpl
        def bezsurf_patch_schemes(register):
            register(scheme)

        module = types.ModuleType(scheme.name)
        module.bezsurf_patch_schemes = bezsurf_patch_schemes
        return plugin(scheme.name, module)

    return register


def _sites():
    x, y = engine.datasets.halton(200)
    return x, y, np.sin(3 * x) + y**2


def test_a_values_that_is_not_callable_is_refused(scheme_plugin):
    scheme = engine.PatchScheme(name="odd", build=bezier.build_bezier_c1, evaluate=bezier.evaluate_bezier_c1,
                                values=3)
    registry = scheme_plugin(scheme)
    assert "bezier" in registry.schemes
    [problem] = registry.plugins["odd"].errors
    assert "'odd': values must be callable or None, got int" in problem
    assert "odd" not in registry.schemes


def test_plugin_values_serve_grids_and_point_values_but_not_gradients(scheme_plugin):
    calls = {"values": 0, "evaluate": 0}

    def values(*args):
        calls["values"] += 1
        return bezier.values_bezier_c1(*args)

    def evaluate(*args):
        calls["evaluate"] += 1
        return bezier.evaluate_bezier_c1(*args)

    scheme_plugin(engine.PatchScheme(name="counted", build=bezier.build_bezier_c1, evaluate=evaluate, values=values))
    surf = engine.reconstruct(*_sites(), estimator="cubic", scheme="counted")
    xs = np.linspace(0, 1, 40)
    surf.grid(xs, xs)
    surf(xs, xs)
    assert calls == {"values": 2, "evaluate": 0}
    surf.grid_gradient(xs, xs)
    surf.gradient(xs, xs)
    assert calls == {"values": 2, "evaluate": 2}


def test_misbehaving_values_fail_naming_the_plugin(scheme_plugin):
    def values(net, triangulation, simplex, bary):
        return bezier.values_bezier_c1(net, triangulation, simplex, bary)[:, None]  # (m, 1), not (m,)

    scheme_plugin(engine.PatchScheme(name="flaky", build=bezier.build_bezier_c1, evaluate=bezier.evaluate_bezier_c1,
                                     values=values))
    surf = engine.reconstruct(*_sites(), estimator="cubic", scheme="flaky")
    message = r"plugin 'flaky': scheme 'flaky' \(values\) returned values of shape \(\d+, 1\); expected \(\d+,\)"
    with pytest.raises(PluginError, match=message):
        surf.grid(np.linspace(0, 1, 9), np.linspace(0, 1, 9))
    with pytest.raises(PluginError, match=message):
        surf(np.array([0.4, 0.5]), np.array([0.5, 0.5]))
    assert np.isfinite(surf.grid_gradient(np.linspace(0.2, 0.8, 5), np.linspace(0.2, 0.8, 5))[0]).all()
