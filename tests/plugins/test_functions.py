"""The built-in test functions: values, analytic derivatives and registration."""

from __future__ import annotations

import math

import numpy as np
import pytest

from engine.registry import Registry
from plugins import functions as builtin

NAMES = ["franke", "cliff", "saddle", "gentle", "steep", "sphere"]
LABELS = ["Franke's exponential", "Cliff", "Saddle", "Gentle", "Steep", "Sphere"]
BY_NAME = {f.name: f for f in builtin.FUNCTIONS}

H = 1e-5  # central-difference step: truncation ~ H² f''' and rounding ~ eps / H are both < 1e-8 here


@pytest.fixture(scope="module")
def points() -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(1979)
    xy = rng.uniform(0.0, 1.0, size=(2, 200))
    return xy[0], xy[1]


def assert_close(actual, expected):
    expected = np.asarray(expected)
    scale = max(1.0, float(np.max(np.abs(expected))))
    np.testing.assert_allclose(actual, expected, rtol=1e-6, atol=1e-6 * scale)


@pytest.mark.parametrize("name", NAMES)
def test_gradient_matches_central_differences_of_f(name, points):
    tf = BY_NAME[name]
    x, y = points
    fx, fy = tf.gradient(x, y)
    assert_close(fx, (tf.f(x + H, y) - tf.f(x - H, y)) / (2 * H))
    assert_close(fy, (tf.f(x, y + H) - tf.f(x, y - H)) / (2 * H))


@pytest.mark.parametrize("name", NAMES)
def test_hessian_matches_central_differences_of_gradient(name, points):
    tf = BY_NAME[name]
    x, y = points
    fxx, fxy, fyy = tf.hessian(x, y)
    gx_right, gy_right = tf.gradient(x + H, y)
    gx_left, gy_left = tf.gradient(x - H, y)
    gx_up, gy_up = tf.gradient(x, y + H)
    gx_down, gy_down = tf.gradient(x, y - H)
    assert_close(fxx, (gx_right - gx_left) / (2 * H))
    assert_close(fyy, (gy_up - gy_down) / (2 * H))
    # fxy checked both ways: d/dy of fx and d/dx of fy
    assert_close(fxy, (gx_up - gx_down) / (2 * H))
    assert_close(fxy, (gy_right - gy_left) / (2 * H))


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize(
    "shape_x, shape_y, shape", [((), (), ()), ((7,), (7,), (7,)), ((3, 1), (1, 4), (3, 4))]
)
def test_values_and_derivatives_have_the_broadcast_input_shape(name, shape_x, shape_y, shape):
    tf = BY_NAME[name]
    x = np.full(shape_x, 0.3)
    y = np.full(shape_y, 0.6)
    assert tf(x, y).shape == shape
    assert np.shape(tf.f(x, y)) == shape
    for part in (*tf.gradient(x, y), *tf.hessian(x, y)):
        assert part.shape == shape  # an ndarray, or a numpy scalar for scalar input
        assert np.all(np.isfinite(part))


def test_derivative_outputs_are_independent_arrays():
    # a caller scaling fxx in place must not change fyy (cliff's fxx == fyy)
    fxx, _, fyy = BY_NAME["cliff"].hessian(np.array([0.2]), np.array([0.25]))
    before = fyy.copy()
    fxx *= 2
    np.testing.assert_array_equal(fyy, before)


# --- known values, worked out by hand from the formulas ----------------------------------------


def test_franke_at_origin():
    expected = (
        0.75 * math.exp(-(4 + 4) / 4)
        + 0.75 * math.exp(-1 / 49 - 1 / 10)
        + 0.5 * math.exp(-(49 + 9) / 4)
        - 0.2 * math.exp(-16 - 49)
    )
    assert BY_NAME["franke"](0.0, 0.0) == pytest.approx(expected, rel=1e-14)


def test_franke_gradient_at_origin():
    # each bump A exp(-E) contributes -dE/dx * A exp(-E); at (0, 0):
    # bump 1: dE/dx = 9(9x-2)/2 = -9; bump 2: 18(9x+1)/49 = 18/49; bump 3: 9(9x-7)/2 = -31.5;
    # bump 4: 18(9x-4) = -72.  y: bump 1: -9; bump 2: 9/10; bump 3: 9(9y-3)/2 = -13.5; bump 4: -126.
    g = [0.75 * math.exp(-2), 0.75 * math.exp(-1 / 49 - 0.1), 0.5 * math.exp(-14.5), -0.2 * math.exp(-65)]
    fx = 9 * g[0] - 18 / 49 * g[1] + 31.5 * g[2] + 72 * g[3]
    fy = 9 * g[0] - 0.9 * g[1] + 13.5 * g[2] + 126 * g[3]
    got = BY_NAME["franke"].gradient(0.0, 0.0)
    assert got[0] == pytest.approx(fx, rel=1e-13)
    assert got[1] == pytest.approx(fy, rel=1e-13)


def test_cliff_on_the_diagonal():
    t = np.linspace(0, 1, 5)
    np.testing.assert_allclose(BY_NAME["cliff"](t, t), 1 / 9, rtol=1e-15)
    fx, fy = BY_NAME["cliff"].gradient(t, t)
    np.testing.assert_allclose(fx, -1.0, rtol=1e-15)  # -sech²(0)
    np.testing.assert_allclose(fy, 1.0, rtol=1e-15)
    for part in BY_NAME["cliff"].hessian(t, t):  # -18 tanh(0) sech²(0) = 0
        np.testing.assert_allclose(part, 0.0, atol=1e-15)


def test_cliff_far_from_the_diagonal_is_flat_without_warnings():
    with np.errstate(over="raise", divide="raise", invalid="raise"):
        fx, fy = BY_NAME["cliff"].gradient(np.array([0.0, 1.0, -1e3]), np.array([1.0, 0.0, 1e3]))
    expected = 4 * math.exp(-18) / (1 + math.exp(-18)) ** 2  # sech²(9)
    np.testing.assert_allclose(fy[:2], expected, rtol=1e-12)
    assert fy[2] == 0.0 and fx[2] == 0.0


def test_saddle_at_its_centre_line():
    f = BY_NAME["saddle"]
    assert f(1 / 3, 0.0) == pytest.approx(2.25 / 6, rel=1e-15)
    fx, fy = f.gradient(1 / 3, 0.0)
    assert fx == pytest.approx(0.0, abs=1e-15) and fy == pytest.approx(0.0, abs=1e-15)
    fxx, fxy, fyy = f.hessian(1 / 3, 0.0)
    # fxx = N R'' with N = 2.25, R'' = -D''/D² = -108/36; fyy = N''/D = -5.4²/6
    assert fxx == pytest.approx(2.25 * -108 / 36, rel=1e-13)
    assert fxy == pytest.approx(0.0, abs=1e-15)
    assert fyy == pytest.approx(-(5.4**2) / 6, rel=1e-13)


@pytest.mark.parametrize("name, k", [("gentle", 81 / 16), ("steep", 81 / 4)])
def test_gaussian_peaks_at_the_centre(name, k):
    f = BY_NAME[name]
    assert f(0.5, 0.5) == pytest.approx(1 / 3, rel=1e-15)
    fx, fy = f.gradient(0.5, 0.5)
    assert fx == 0.0 and fy == 0.0
    fxx, fxy, fyy = f.hessian(0.5, 0.5)
    # exp(-k r²)/3 has second derivative -2k/3 at the centre
    assert fxx == pytest.approx(-2 * k / 3, rel=1e-14)
    assert fyy == pytest.approx(-2 * k / 3, rel=1e-14)
    assert fxy == 0.0
    # and one value off centre: r² = 0.5 at a corner
    assert f(0.0, 0.0) == pytest.approx(math.exp(-k * 0.5) / 3, rel=1e-14)


def test_sphere_values():
    f = BY_NAME["sphere"]
    assert f(0.5, 0.5) == pytest.approx(8 / 9 - 0.5, rel=1e-15)
    assert f(0.0, 0.0) == pytest.approx(math.sqrt(64 - 81 * 0.5) / 9 - 0.5, rel=1e-15)
    fxx, fxy, fyy = f.hessian(0.5, 0.5)
    assert fxx == pytest.approx(-9 * 64 / 8**3, rel=1e-15)  # curvature of a radius-8/9 sphere: -9/8
    assert fyy == pytest.approx(-9 / 8, rel=1e-15)
    assert fxy == 0.0


def test_sphere_is_nan_outside_its_disc_without_warnings():
    f = BY_NAME["sphere"]
    with np.errstate(over="raise", divide="raise", invalid="raise"):
        assert np.isnan(f(2.0, 2.0))
        assert all(np.isnan(part) for part in (*f.gradient(2.0, 2.0), *f.hessian(2.0, 2.0)))


# --- the paper's misprints are not what we compute ---------------------------------------------


def test_saddle_uses_franke_frequency_5_4_not_the_papers_4_5():
    y = np.linspace(0, 1, 11)
    got = BY_NAME["saddle"](1 / 3, y)
    np.testing.assert_allclose(got, (1.25 + np.cos(5.4 * y)) / 6, rtol=1e-15)
    papers = (1.25 + np.cos(4.5 * y)) / 6
    assert np.max(np.abs(got - papers)) > 0.05


def test_sphere_divides_the_root_by_9_unlike_the_paper():
    got = BY_NAME["sphere"](0.5, 0.5)
    papers = math.sqrt(64 - 0 / 9 - 0.5)  # sqrt(64 - 81 r²/9 - 0.5) at r = 0
    assert got == pytest.approx(8 / 9 - 0.5)
    assert abs(got - papers) > 1


# --- registration ------------------------------------------------------------------------------


def test_hook_registers_the_six_functions_in_order():
    registered = []
    builtin.bezsurf_test_functions(register=registered.append)
    assert [f.name for f in registered] == NAMES
    assert [f.label for f in registered] == LABELS
    assert all(f.domain == (0.0, 1.0, 0.0, 1.0) for f in registered)
    assert all(f.gradient is not None and f.hessian is not None for f in registered)


def test_the_registry_finds_the_module_through_its_entry_point_and_hook():
    registry = Registry(entry_points=False)
    assert registry.problems == []
    assert list(registry.functions) == NAMES
    info = registry.plugins["plugins.functions"]
    assert (info.builtin, info.origin, info.registered) == (True, "built-in", {"functions": NAMES})
    assert all(registry.owner("functions", n) == "plugins.functions" for n in NAMES)
    assert [registry.functions[n].title for n in NAMES] == LABELS
