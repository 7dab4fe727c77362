"""z is scaled internally by a power of two (issue 10 §2): the surface of ``z · 2^k`` is
``2^k`` times the surface of ``z``, to the last bit, in every evaluation path, and z ≈ 1e±300
neither overflows nor underflows inside the estimators and schemes."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import engine
from engine.surface import VALUE_EXPONENT_BAND, scaled_values

ESTIMATORS = ("lsq", "renka", "cubic", "rbf", "multiquadric", "min-energy", "cv-select", "mq-projected", "auto")
SCHEMES = ("bezier", "bezier-c1", "clough-tocher")


def near_collinear(seed: int = 0, n: int = 10):
    rng = np.random.default_rng(seed)
    x = rng.random(n)
    return x, 0.3 * x + 1e-7 * rng.standard_normal(n)


@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("estimator", ESTIMATORS)
def test_nearly_collinear_sites_with_huge_values_interpolate(estimator, scheme):
    """Regression (issue 10 §2): every site evaluated to NaN, with overflow RuntimeWarnings
    from the estimators and the patches."""
    x, y = near_collinear()
    z = (x + y) * 1e300
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        surf = engine.reconstruct(x, y, z, estimator=estimator, scheme=scheme)
        values = surf(x, y)
        gx, gy = surf.gradient(x, y)
    np.testing.assert_allclose(values, z, rtol=1e-8, atol=0)
    assert np.isfinite(gx).all() and np.isfinite(gy).all()


def test_scaled_values_is_a_power_of_two_and_only_outside_the_band():
    z = np.array([3e300, -1e300, 0.0])
    scaled, e = scaled_values(z)
    assert e == 999 and np.abs(scaled).max() < 1 <= 2 * np.abs(scaled).max()
    np.testing.assert_array_equal(np.ldexp(scaled, e), z)  # exact
    for ordinary in ([0.5, 2.0], [0.0, 0.0], [1e-19, 3e-19], [1e19, -1e18]):
        out, e = scaled_values(np.array(ordinary))
        assert e == 0 and out.tolist() == ordinary
    assert scaled_values(np.array([2.0 ** (VALUE_EXPONENT_BAND + 1)]))[1] == VALUE_EXPONENT_BAND + 2


SITES = engine.datasets.halton(40)
QUERIES = np.random.default_rng(1).random((60, 2)) * 0.8 + 0.1
AXES = (np.linspace(0.05, 0.95, 7), np.linspace(0.1, 0.9, 5))


def every_output(surf: engine.Surface) -> list[np.ndarray]:
    """Everything a Surface returns that depends on z."""
    tri = surf.triangulation
    simplex = np.arange(tri.ntriangles)
    bary = np.tile([0.2, 0.3, 0.5], (tri.ntriangles, 1))
    out = [surf(QUERIES), *surf.gradient(QUERIES), surf.grid(*AXES), *surf.grid_gradient(*AXES),
           *surf.at_barycentric(simplex, bary, gradient=True), surf.gradients, np.asarray(surf.z)]
    if surf.hessians is not None:
        out.append(surf.hessians)
    return out


@settings(max_examples=12, deadline=5000)
@given(k=st.integers(-900, 900), estimator=st.sampled_from(("cubic", "lsq", "multiquadric", "min-energy")),
       scheme=st.sampled_from(SCHEMES))
def test_the_surface_of_z_times_a_power_of_two_is_that_power_times_the_surface(k, estimator, scheme):
    x, y = SITES
    z = np.cos(3 * x) * np.sin(2 * y) + x * y
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        base = every_output(engine.reconstruct(x, y, z, estimator=estimator, scheme=scheme))
        scaled = every_output(engine.reconstruct(x, y, np.ldexp(z, k), estimator=estimator, scheme=scheme))
    for a, b in zip(base, scaled):
        np.testing.assert_array_equal(b, np.ldexp(a, k))


@pytest.mark.parametrize("k", [-1000, 700])
def test_given_triangles_exact_gradients_and_complex_values_are_scaled_too(k):
    x, y = SITES
    z = np.cos(3 * x) * np.sin(2 * y)
    triangles = engine.reconstruct(x, y, z).triangulation.triangles
    gradients = (-3 * np.sin(3 * x) * np.sin(2 * y), 2 * np.cos(3 * x) * np.cos(2 * y))
    big_gradients = tuple(np.ldexp(g, k) for g in gradients)
    cases = [
        (dict(triangles=triangles), dict(triangles=triangles), z),
        (dict(gradients=gradients), dict(gradients=big_gradients), z),
        (dict(triangles=triangles, gradients=gradients), dict(triangles=triangles, gradients=big_gradients), z),
        (dict(), dict(), z + 1j * (x - y)),
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        for plain, big, values in cases:
            base = every_output(engine.reconstruct(x, y, values, **plain))
            scaled = every_output(engine.reconstruct(x, y, np.ldexp(values.real, k) + 1j * np.ldexp(values.imag, k)
                                                     if np.iscomplexobj(values) else np.ldexp(values, k), **big))
            for a, b in zip(base, scaled):
                np.testing.assert_array_equal(b, np.ldexp(a.real, k) + 1j * np.ldexp(a.imag, k)
                                              if np.iscomplexobj(a) else np.ldexp(a, k))


def test_tiny_values_do_not_underflow():
    """z ≈ 1e-300: differences and products of values underflowed to subnormals and zeros."""
    x, y = near_collinear(3, 12)
    z = (np.sin(3 * x) + y) * 1e-300
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        surf = engine.reconstruct(x, y, z)
        np.testing.assert_allclose(surf(x, y), z, rtol=1e-8, atol=0)
        assert np.all(np.isfinite(surf.gradient(x, y)))
