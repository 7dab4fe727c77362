"""How a plugin tests itself: a registry of the built-ins and this plugin, installed as the
process-wide one for the test and reset after.

Run with ``pytest`` from this directory once bezsurf and this package are installed
(``pip install -e .``). bezsurf's own test-suite runs these too (tests/plugins/test_example_package.py).
A private registry (``entry_points=False``) because the installed entry point has already
registered this very module on the default one.
"""

import numpy as np

import bezsurf_peaks
import engine
from engine.registry import Registry, set_default_registry


def registry_with_plugin() -> Registry:
    registry = Registry(entry_points=False)
    registry.register(bezsurf_peaks, "peaks")
    assert registry.problems == []
    return registry


def test_registers_peaks_and_linear_lsq():
    registry = registry_with_plugin()
    assert registry.owner("functions", "peaks") == "peaks"
    assert registry.owner("estimators", "linear-lsq") == "peaks"


def test_linear_lsq_reproduces_a_plane():
    set_default_registry(registry_with_plugin())
    try:
        x, y = engine.datasets.halton(100)
        surf = engine.reconstruct(x, y, 3 * x - y, estimator="linear-lsq")
        np.testing.assert_allclose(surf.gradients, np.tile([3.0, -1.0], (100, 1)), atol=1e-9)
    finally:
        set_default_registry(None)


def test_peaks_reconstruction_is_accurate_with_many_sites():
    set_default_registry(registry_with_plugin())
    try:
        f = engine.functions()["peaks"]
        x, y = engine.datasets.halton(2000)
        surf = engine.reconstruct(x, y, f(x, y))  # the default estimator
        assert engine.errors(surf, f).max_error < 0.05
    finally:
        set_default_registry(None)
