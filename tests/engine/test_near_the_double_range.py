"""Sites and values near the largest double (1.8e308): a correct surface, or one ValueError that
names what overflows, and never a RuntimeWarning.

Before: sites at 1e308 · (1 + small) overflowed the mean in the collinearity check
(engine.validation.check_not_collinear): 'overflow encountered in reduce' and 'invalid value
encountered in divide' reached the user, and the NaN let collinear sites past it, to Qhull's
'initial simplex is flat'. Coordinates or values whose differences overflow were 'spans more
than the floating-point range', which named neither the array nor the numbers.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, note, settings
from hypothesis import strategies as st

import engine

WORDS = ("collinear", "too coarse", "overflow", "same point", "coincide", "apart", "non-finite")


def build(x, y, z, **options):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no RuntimeWarning
        warnings.simplefilter("ignore", engine.FewSitesWarning)
        return engine.reconstruct(x, y, z, **options)


@settings(deadline=None, max_examples=60, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(3, 30),
    mantissa=st.floats(1.0, 1.79),
    exponent=st.integers(290, 308),
    sign=st.sampled_from([1.0, -1.0]),
    log_relative=st.floats(-13, -0.5),
    collinear=st.booleans(),
)
def test_sites_near_the_largest_double_build_or_say_why(seed, n, mantissa, exponent, sign, log_relative, collinear):
    rng = np.random.default_rng(seed)
    base = sign * mantissa * 10.0**exponent
    u, v = rng.random(n), rng.random(n)
    if collinear:
        v = 0.5 * u
    with np.errstate(over="ignore"):  # the test's own data may leave the range: then refused as such
        x, y = base * (1 + 10**log_relative * u), base * (1 + 10**log_relative * v)
    z = np.sin(3 * u) + v
    note(f"base={base:g} relative={10**log_relative:g}")
    try:
        surf = build(x, y, z)
    except ValueError as exc:
        assert any(word in str(exc) for word in WORDS), exc
        event(f"{next(word for word in WORDS if word in str(exc))} (drawn collinear: {collinear})")
        if collinear and np.isfinite(x).all() and np.isfinite(y).all() and len(np.unique(x)) > 2:
            # sites on a line are said to be, whatever their magnitude (Qhull's message before)
            assert "collinear" in str(exc) or "too coarse" in str(exc), exc
        return
    assert not collinear, "sites meant on a line, off it by rounding only, were built"
    event("built")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        np.testing.assert_allclose(surf(surf.x, surf.y), surf.z, rtol=0, atol=1e-10)
        gx, gy = surf.gradient(surf.x, surf.y)
    assert np.isfinite(gx).all() and np.isfinite(gy).all()


def test_sites_at_1e308_are_built_without_warnings():
    rng = np.random.default_rng(3)
    x, y = 1e308 * (1 + 1e-3 * rng.random(20)), 1e308 * (1 + 1e-3 * rng.random(20))
    surf = build(x, y, x / 1e308 - y / 1e308)  # a plane of slope 1e-308: z = (x - y) / 1e308
    np.testing.assert_allclose(surf(surf.x, surf.y), surf.z, rtol=0, atol=1e-15)
    # exact on the plane (the engine works in differences, which are exact here)
    q = np.array([1e308 * (1 + 4e-4), 1e308 * (1 + 5e-4)])
    np.testing.assert_allclose(surf(q[0], q[1]), q[0] / 1e308 - q[1] / 1e308, atol=1e-15)


def test_collinear_sites_at_1e308_are_called_collinear():
    t = np.linspace(0, 1e-6, 7)
    x, y = 1e308 * (1 + t), 1e308 * (1 + 2 * t)
    with pytest.raises(ValueError, match="collinear"):
        build(x, y, t)


@pytest.mark.parametrize("name", ["x", "y"])
def test_coordinates_whose_differences_overflow_are_named(name):
    far, near = np.array([-1e308, 1e308, 0.0]), np.array([0.0, 1.0, 2.0])
    x, y = (far, near) if name == "x" else (near, far)
    with pytest.raises(ValueError, match=rf"^{name} runs from -1e\+308 to 1e\+308: differences of the sites' coordinates overflow"):
        build(x, y, np.zeros(3))


def test_values_whose_differences_overflow_are_named():
    x, y = np.array([0.0, 1, 0, 1]), np.array([0.0, 0, 1, 1])
    with pytest.raises(ValueError, match=r"^z runs from -1\.5e\+308 to 1\.5e\+308: differences of the values overflow"):
        build(x, y, np.array([-1.5e308, 1.5e308, 0.0, 1.0]))


def test_values_near_1e308_with_finite_differences_are_built():
    """z = 1e308 + small variation: the values are scaled by a power of two inside
    (engine.surface.scaled_values), so nothing overflows."""
    rng = np.random.default_rng(4)
    x, y = rng.random(30), rng.random(30)
    z = 1e308 * (1 + 1e-5 * np.sin(3 * x + y))
    surf = build(x, y, z)
    np.testing.assert_allclose(surf(surf.x, surf.y), z, rtol=1e-15)
    tri = surf.triangulation
    centroids = np.stack([tri.x[tri.triangles].mean(axis=1), tri.y[tri.triangles].mean(axis=1)])
    inside = surf(*centroids)
    assert np.isfinite(inside).all() and np.abs(inside / 1e308 - 1).max() < 1e-4
