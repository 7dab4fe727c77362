"""scipy's ``TestCloughTocher2DInterpolator`` (scipy/interpolate/tests/test_interpnd.py),
restated for :func:`engine.reconstruct`: the same data, seeds and tolerances, run for every
built-in scheme and (where the case estimates gradients) every estimator.

Correspondence (scipy → here):

- ``CloughTocher2DInterpolator(points, values, rescale=...)`` → ``reconstruct(points, values,
  rescale=...)``; the ``tol=`` of scipy's global gradient estimator has no counterpart (each
  estimator here has its own, fixed parameters), so it is dropped.
- ``ip.grad[...] = 0`` → ``reconstruct(..., gradients=(0, 0))``, the exact-gradient bypass.
- ``xp_assert_close(a, b, **kw)`` → ``np.testing.assert_allclose`` with scipy's defaults
  (``rtol=1e-7`` for float64, ``atol=0``) unless the case gives its own.
- ``assert_almost_equal`` → ``np.testing.assert_almost_equal`` (decimal 7).

Every case of the class is restated, for every estimator where it estimates gradients (``lsq``
passed ``test_dense`` only once its neighbourhoods became the nearest sites that give a
well-posed fit: over Delaunay rings its error beside the hull edge was 1.3–1.5 × scipy's
tolerance; see :mod:`engine.derivatives`). ``test_tri_input_rescale`` of
the class (a Delaunay object with ``rescale=True`` must raise) is restated too, since the
message it checks is part of the contract scipy users rely on.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from scipy.interpolate import CloughTocher2DInterpolator
from scipy.spatial import Delaunay

import engine
from tests.conformance.conftest import ESTIMATORS, SCHEMES

#: scipy's seven sites of ``_check_accuracy``: the unit square's corners and three inside
SEVEN_SITES = np.array([(0, 0), (0, 1), (1, 0), (1, 1), (0.25, 0.75), (0.6, 0.8), (0.5, 0.2)], dtype=float)

LINEAR = [
    lambda x, y: 0 * x + 1,
    lambda x, y: 0 + x,
    lambda x, y: -2 + y,
    lambda x, y: 3 + 3 * x + 14.15 * y,
]
QUADRATIC = [
    lambda x, y: x**2,
    lambda x, y: y**2,
    lambda x, y: x**2 - y**2,
    lambda x, y: x * y,
]


def check_accuracy(func, x=None, alternate=False, rescale=False, estimator=None, scheme=None, **kw):
    """scipy's ``_check_accuracy``: build on ``x`` (default the seven sites), evaluate at 50
    points of ``RandomState(1234).rand(50, 2)`` and compare with ``func``."""
    rng = np.random.RandomState(1234)
    if x is None:
        x = SEVEN_SITES
    values = func(x[:, 0], x[:, 1])
    if not alternate:
        ip = engine.reconstruct(x, values, rescale=rescale, estimator=estimator, scheme=scheme)
    else:
        ip = engine.reconstruct(x[:, 0], x[:, 1], values, rescale=rescale, estimator=estimator, scheme=scheme)
    p = rng.rand(50, 2)
    a = ip(p) if not alternate else ip(p[:, 0], p[:, 1])
    b = func(p[:, 0], p[:, 1])
    np.testing.assert_allclose(a, b, **kw)


# scipy: TestCloughTocher2DInterpolator.test_linear_smoketest
@pytest.mark.parametrize("alternate", [False, True], ids=["points", "xy"])
@pytest.mark.parametrize("rescale", [False, True], ids=["plain", "rescale"])
def test_linear_smoketest(estimator, scheme, alternate, rescale):
    for j, func in enumerate(LINEAR):
        check_accuracy(func, alternate=alternate, rescale=rescale, estimator=estimator, scheme=scheme,
                       atol=1e-7, rtol=1e-7, err_msg=f"Function {j}")


# scipy: TestCloughTocher2DInterpolator.test_quadratic_smoketest
@pytest.mark.parametrize("rescale", [False, True], ids=["plain", "rescale"])
def test_quadratic_smoketest(estimator, scheme, rescale):
    for j, func in enumerate(QUADRATIC):
        check_accuracy(func, rescale=rescale, estimator=estimator, scheme=scheme, atol=0.22, rtol=0,
                       err_msg=f"Function {j}")


#: scipy's test_dense functions: its four quadratics and cos(2πx) sin(2πy)
DENSE_FUNCTIONS = QUADRATIC + [lambda x, y: np.cos(2 * np.pi * x) * np.sin(2 * np.pi * y)]


# scipy: TestCloughTocher2DInterpolator.test_dense (its loop over functions as a parameter, so
# the 904-site cases spread over the test workers)
@pytest.mark.parametrize("j", range(len(DENSE_FUNCTIONS)), ids=["x2", "y2", "x2-y2", "xy", "cos-sin"])
@pytest.mark.parametrize("rescale", [False, True], ids=["plain", "rescale"])
@pytest.mark.parametrize("estimator_name", ESTIMATORS)
def test_dense(estimator_name, rescale, j):
    func = DENSE_FUNCTIONS[j]
    rng = np.random.RandomState(4321)  # scipy: "use a different seed than the check!"
    grid = np.r_[np.array([(0, 0), (0, 1), (1, 0), (1, 1)], dtype=float), rng.rand(30 * 30, 2)]
    p = np.random.RandomState(1234).rand(50, 2)
    values = func(grid[:, 0], grid[:, 1])
    # One estimate per (function, estimator); every scheme is built from the same gradients
    # (what the estimator gives), so the global multiquadric (0.6 s of CPU at these 904
    # sites) runs once, not three times.
    first = engine.reconstruct(grid, values, rescale=rescale, estimator=estimator_name, scheme=SCHEMES[0])
    gradients = (first.gradients[:, 0], first.gradients[:, 1])
    for scheme_name in SCHEMES:
        ip = engine.reconstruct(grid, values, rescale=rescale, gradients=gradients, scheme=scheme_name)
        np.testing.assert_allclose(ip(p), func(p[:, 0], p[:, 1]), atol=5e-3, rtol=1e-2,
                                   err_msg=f"Function {j}, {scheme_name}")


# scipy: TestCloughTocher2DInterpolator.test_wrong_ndim
def test_wrong_ndim():
    x = np.random.randn(30, 3)
    y = np.random.randn(30)
    with pytest.raises(ValueError, match=r"\(n, 2\)"):
        engine.reconstruct(x, y)


# scipy: TestCloughTocher2DInterpolator.test_boundary_tri_symmetry
def test_boundary_tri_symmetry(scheme):
    # Interpolation at neighbourless triangles should retain symmetry with mirroring the triangle.
    points = np.array([(0, 0), (1, 0), (0.5, np.sqrt(3) / 2)])  # equilateral
    values = np.array([1, 0, 0], dtype=float)
    zero = (np.zeros(3), np.zeros(3))  # scipy: ip.grad[...] = 0
    ip = engine.reconstruct(points, values, gradients=zero, scheme=scheme)

    # symmetric vs. the bisector
    alpha = 0.3
    p1 = np.array([0.5 * np.cos(alpha), 0.5 * np.sin(alpha)])
    p2 = np.array([0.5 * np.cos(np.pi / 3 - alpha), 0.5 * np.sin(np.pi / 3 - alpha)])
    v1 = ip(p1)
    v2 = ip(p2)
    np.testing.assert_allclose(v1, v2, rtol=1e-7)

    # ... and affine invariant
    rng = np.random.RandomState(1)
    A = rng.randn(2, 2)
    b = rng.randn(2)
    points = A.dot(points.T).T + b[None, :]
    p1 = A.dot(p1) + b
    p2 = A.dot(p2) + b
    ip = engine.reconstruct(points, values, gradients=zero, scheme=scheme)
    w1 = ip(p1)
    w2 = ip(p2)
    np.testing.assert_allclose(w1, v1, rtol=1e-7)
    np.testing.assert_allclose(w2, v2, rtol=1e-7)


# scipy: TestCloughTocher2DInterpolator.test_tri_input (a Delaunay object as points, complex values)
def test_tri_input(estimator, scheme):
    x = np.array([(0, 0), (-0.5, -0.5), (-0.5, 0.5), (0.5, 0.5), (0.25, 0.3)], dtype=np.float64)
    y = np.arange(x.shape[0], dtype=np.float64)
    y = y - 3j * y
    tri = Delaunay(x)
    # lsq too: on fewer than six sites (five here) its quadratic fit becomes a plane fit
    surf = engine.reconstruct(tri, y, estimator=estimator, scheme=scheme)
    np.testing.assert_almost_equal(y, surf(x))
    np.testing.assert_array_equal(surf.triangulation.triangles, tri.simplices)  # its triangles are used


# scipy: TestCloughTocher2DInterpolator.test_tri_input_rescale
def test_tri_input_rescale():
    x = np.array([(0, 0), (-5, -5), (-5, 5), (5, 5), (2.5, 3)], dtype=np.float64)
    y = np.arange(x.shape[0], dtype=np.float64)
    y = y - 3j * y
    tri = Delaunay(x)
    match = "Rescaling is not supported when passing a Delaunay triangulation as ``points``."
    with pytest.raises(ValueError, match=match):
        engine.reconstruct(tri, y, rescale=True)(x)


# scipy: TestCloughTocher2DInterpolator.test_tripoints_input_rescale
def test_tripoints_input_rescale(estimator, scheme):
    x = np.array([(0, 0), (-5, -5), (-5, 5), (5, 5), (2.5, 3)], dtype=np.float64)
    y = np.arange(x.shape[0], dtype=np.float64)
    y = y - 3j * y
    tri = Delaunay(x)
    yi = engine.reconstruct(tri.points, y, estimator=estimator, scheme=scheme)(x)
    yi_rescale = engine.reconstruct(tri.points, y, rescale=True, estimator=estimator, scheme=scheme)(x)
    np.testing.assert_almost_equal(yi, yi_rescale)


# scipy: TestCloughTocher2DInterpolator.test_pickle (complex values)
def test_pickle(scheme):
    rng = np.random.RandomState(1234)
    x = rng.rand(30, 2)
    y = rng.rand(30) + 1j * rng.rand(30)
    ip = engine.reconstruct(x, y, scheme=scheme)
    ip2 = pickle.loads(pickle.dumps(ip))
    np.testing.assert_almost_equal(ip(0.5, 0.5), ip2(0.5, 0.5))


def test_complex_values_are_the_real_and_imaginary_surfaces(scheme):
    """Beyond scipy: the parts share the triangulation, and the complex surface is the real
    part's plus i times the imaginary part's, values, gradients and grids alike."""
    rng = np.random.RandomState(1234)
    x = rng.rand(40, 2)
    re, im = np.sin(3 * x[:, 0]) * x[:, 1], np.cos(2 * x[:, 1]) + x[:, 0]
    both = engine.reconstruct(x, re + 1j * im, scheme=scheme, estimator="cubic")
    real = engine.reconstruct(x, re, scheme=scheme, estimator="cubic")
    imag = engine.reconstruct(x, im, scheme=scheme, estimator="cubic")
    q = rng.rand(100, 2) * 0.6 + 0.2
    np.testing.assert_allclose(both(q), real(q) + 1j * imag(q), rtol=0, atol=1e-13)
    gx, gy = both.gradient(q)
    rx, ry = real.gradient(q)
    ix, iy = imag.gradient(q)
    np.testing.assert_allclose(gx, rx + 1j * ix, atol=1e-12)
    np.testing.assert_allclose(gy, ry + 1j * iy, atol=1e-12)
    xs, ys = np.linspace(0.2, 0.8, 7), np.linspace(0.3, 0.7, 5)
    np.testing.assert_allclose(both.grid(xs, ys), real.grid(xs, ys) + 1j * imag.grid(xs, ys), atol=1e-13)
    assert both.z.dtype.kind == "c" and both.gradients.dtype.kind == "c"


@pytest.mark.parametrize("fill_value", [-1.0, np.nan])
def test_complex_values_outside_the_hull_are_the_fill_value_as_scipy_gives_it(fill_value):
    """scipy: ``fill_value + 0j`` outside; ours filled the imaginary part too (-1 read -1 - 1j)."""
    rng = np.random.RandomState(1234)
    x = rng.rand(30, 2)
    y = rng.rand(30) + 1j * rng.rand(30)
    outside = np.array([[2.0, 2.0], [-1.0, 0.5]])
    ours = engine.reconstruct(x, y, fill_value=fill_value)
    theirs = CloughTocher2DInterpolator(x, y, fill_value=fill_value)(outside)
    np.testing.assert_array_equal(ours(outside), theirs)
    np.testing.assert_array_equal(ours.grid([2.0, 3.0], [2.0]), np.full((1, 2), theirs[0]))
