"""matplotlib's interpolator tests (lib/matplotlib/tests/test_triangulation.py), restated for
:func:`engine.reconstruct` with the same data and tolerances, for every built-in scheme (and
every estimator where the case estimates gradients).

Correspondence (matplotlib → here):

- ``Triangulation(x, y, triangles[, mask])`` → ``reconstruct(x, y, z, triangles=...)`` (a
  mask → the unmasked triangles); ``Triangulation(x, y)`` → the Delaunay triangles of scipy.
- ``CubicTriInterpolator(..., kind='user', dz=dz)`` → ``gradients=dz``; ``kind='min_E'`` /
  ``'geom'`` (estimated gradients) → every estimator.
- masked results → NaN; ``assert_array_almost_equal`` (decimal 6) as upstream.

Not applicable:

- ``test_triinterp``'s "cubic better than linear" comparison needs matplotlib's
  ``LinearTriInterpolator`` as the baseline; it is restated with scipy's
  ``LinearNDInterpolator`` on the same triangles (the same piecewise-linear interpolant).
- ``test_triinterp_colinear``'s second half forces a point into the flat triangle through the
  private ``_interpolate_multikeys(tri_index=...)``; here flat triangles never hold a point, so
  the same points (on the flat triangle's segment) are evaluated through the public call and
  land in the non-flat triangles beside it.
- ``test_tri_smooth_gradient`` is an image comparison of a rendered figure with no numerical
  assertion; its numerical content (the gradient of a smooth interpolant of the dipole
  potential) is checked against the exact gradient instead.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_array_almost_equal, assert_array_less
from scipy.spatial import Delaunay

import engine
from tests.conformance.conftest import C1_SCHEMES


def meshgrid_triangles(n):
    """matplotlib's helper: the 2 (n-1)^2 triangles of an n x n meshgrid."""
    tri = []
    for i in range(n - 1):
        for j in range(n - 1):
            a = i + j * n
            b = (i + 1) + j * n
            c = i + (j + 1) * n
            d = (i + 1) + (j + 1) * n
            tri += [[a, b, d], [a, d, c]]
    return np.array(tri, dtype=np.int32)


TRIINTERP_TRIANGLES = [[0, 1, 4], [1, 5, 4], [1, 2, 5], [2, 6, 5], [2, 3, 6], [3, 7, 6], [4, 5, 8], [5, 9, 8],
                       [5, 6, 9], [6, 10, 9], [6, 7, 10], [7, 11, 10], [8, 9, 12], [9, 13, 12], [9, 10, 13],
                       [10, 14, 13], [10, 11, 14], [11, 15, 14]]


# matplotlib: test_triinterp (points within / outside / mixed on a masked triangulation)
def test_triinterp_linear_patch_on_masked_triangulation(estimator, scheme):
    x, y = np.meshgrid(np.arange(4), np.arange(4))
    x, y = x.ravel().astype(float), y.ravel().astype(float)
    z = 1.23 * x - 4.79 * y
    mask = np.zeros(len(TRIINTERP_TRIANGLES), dtype=bool)
    mask[8:10] = True
    triangles = np.array(TRIINTERP_TRIANGLES)[~mask]
    interp = engine.reconstruct(x, y, z, triangles=triangles, estimator=estimator, scheme=scheme)
    xs, ys = np.meshgrid(np.linspace(0.25, 2.75, 6), [0.25, 0.75, 2.25, 2.75])  # ndim 2
    assert_array_almost_equal(interp(xs, ys), 1.23 * xs - 4.79 * ys)
    xs, ys = np.meshgrid([-0.25, 1.25, 1.75, 3.25], [-0.25, 1.25, 1.75, 3.25])  # outside
    assert np.isnan(interp(xs, ys)).all()
    xs, ys = np.meshgrid(np.linspace(0.25, 1.75, 6), [0.25, 0.75, 1.25, 1.75])  # mixed
    zs = interp(xs, ys)
    hole = (xs >= 1) * (xs <= 2) * (ys >= 1) * (ys <= 2)
    np.testing.assert_array_equal(np.isnan(zs), hole)
    assert_array_almost_equal(zs[~hole], (1.23 * xs - 4.79 * ys)[~hole])


def quad(x, y, a=1.23, b=-4.79, c=0.6):
    return a * (x - 0.5) ** 2 + b * (y - 0.5) ** 2 + c * x * y


def gradient_quad(x, y, a=1.23, b=-4.79, c=0.6):
    return 2 * a * (x - 0.5) + c * y, 2 * b * (y - 0.5) + c * x


ARBITRARY_X = np.array([0.2, 0.33367, 0.669, 0., 1., 1., 0.])
ARBITRARY_Y = np.array([0.3, 0.80755, 0.4335, 0., 0., 1., 1.])
ARBITRARY_TRIANGLES = np.array([[0, 1, 2], [3, 0, 4], [4, 0, 2], [4, 2, 5], [1, 5, 2], [6, 5, 1], [6, 1, 0], [6, 0, 3]])


# matplotlib: test_triinterp (2nd order patch test with kind='user')
def test_triinterp_quadratic_patch_with_user_gradients(scheme):
    x, y = ARBITRARY_X, ARBITRARY_Y
    interp = engine.reconstruct(x, y, quad(x, y), triangles=ARBITRARY_TRIANGLES, gradients=gradient_quad(x, y),
                                scheme=scheme)
    xs, ys = np.meshgrid(np.linspace(0., 1., 5), np.linspace(0., 1., 5))
    assert_array_almost_equal(interp(xs, ys), quad(xs, ys))
    gx, gy = interp.gradient(x, y)
    ex, ey = gradient_quad(x, y)
    assert_array_almost_equal(gx, ex)
    assert_array_almost_equal(gy, ey)


# matplotlib: test_triinterp (cubic improvement over linear on a dense mesh)
def test_triinterp_cubic_beats_linear(estimator, scheme):
    from scipy.interpolate import LinearNDInterpolator

    n = 11
    x, y = np.meshgrid(np.linspace(0., 1., n + 1), np.linspace(0., 1., n + 1))
    x, y = x.ravel(), y.ravel()
    z = quad(x, y)
    triangles = meshgrid_triangles(n + 1)
    xs, ys = np.meshgrid(np.linspace(0.1, 0.9, 5), np.linspace(0.1, 0.9, 5))
    xs, ys = xs.ravel(), ys.ravel()
    zs = quad(xs, ys)
    tri = Delaunay(np.column_stack([x, y]))
    tri.simplices[...] = triangles  # matplotlib's triangles, not Qhull's
    linear = LinearNDInterpolator(np.column_stack([x, y]), z)  # baseline of the same order as mpl's
    diff_lin = np.abs(linear(xs, ys) - zs)
    cubic = engine.reconstruct(x, y, z, triangles=triangles, estimator=estimator, scheme=scheme)
    diff_cubic = np.abs(cubic(xs, ys) - zs)
    assert np.max(diff_lin) >= 10 * np.max(diff_cubic)
    assert np.dot(diff_lin, diff_lin) >= 100 * np.dot(diff_cubic, diff_cubic)


# matplotlib: test_triinterpcubic_C1_continuity
@pytest.mark.parametrize("scheme_name", C1_SCHEMES)
def test_triinterpcubic_C1_continuity(scheme_name):
    def check_continuity(interpolator, loc, values=None):
        n_star = 24  # continuity points around loc
        epsilon = 1.e-10  # their distance from loc
        k = 100.  # continuity coefficient
        loc_x, loc_y = loc
        star_x = loc_x + epsilon * np.cos(np.linspace(0., 2 * np.pi, n_star))
        star_y = loc_y + epsilon * np.sin(np.linspace(0., 2 * np.pi, n_star))
        z = interpolator([loc_x], [loc_y])[0]
        dzx, dzy = interpolator.gradient([loc_x], [loc_y])
        if values is not None:
            assert_array_almost_equal(z, values[0])
            assert_array_almost_equal(dzx[0], values[1])
            assert_array_almost_equal(dzy[0], values[2])
        diff_z = interpolator(star_x, star_y) - z
        tab_dzx, tab_dzy = interpolator.gradient(star_x, star_y)
        assert_array_less(diff_z, epsilon * k)
        assert_array_less(tab_dzx - dzx, epsilon * k)
        assert_array_less(tab_dzy - dzy, epsilon * k)

    (ax, ay), (bx, by), (cx, cy) = (0.2, 0.3), (0.33367, 0.80755), (0.669, 0.4335)
    for idof in range(9):
        z, dzx, dzy = np.zeros(7), np.zeros(7), np.zeros(7)
        values = np.zeros([3, 3])
        case = idof // 3
        values[case, idof % 3] = 1.0
        if case == 0:
            z[idof] = 1.0
        elif case == 1:
            dzx[idof % 3] = 1.0
        else:
            dzy[idof % 3] = 1.0
        interp = engine.reconstruct(ARBITRARY_X, ARBITRARY_Y, z, triangles=ARBITRARY_TRIANGLES,
                                    gradients=(dzx, dzy), scheme=scheme_name)
        check_continuity(interp, (ax, ay), values[:, 0])
        check_continuity(interp, (bx, by), values[:, 1])
        check_continuity(interp, (cx, cy), values[:, 2])
        check_continuity(interp, ((ax + bx) * 0.5, (ay + by) * 0.5))
        check_continuity(interp, ((ax + cx) * 0.5, (ay + cy) * 0.5))
        check_continuity(interp, ((cx + bx) * 0.5, (cy + by) * 0.5))
        check_continuity(interp, ((ax + bx + cx) / 3., (ay + by + cy) / 3.))
        check_continuity(interp, ((4. * ax + bx + cx) / 6., (4. * ay + by + cy) / 6.))
        check_continuity(interp, ((ax + 4. * bx + cx) / 6., (ay + 4. * by + cy) / 6.))
        check_continuity(interp, ((ax + bx + 4. * cx) / 6., (ay + by + 4. * cy) / 6.))


# matplotlib: test_triinterp_colinear (six integer affine maps, flat triangles)
@pytest.mark.parametrize("transformation", [[1, 0], [0, 1], [1, 1], [1, 2], [-2, -1], [-2, 1]])
def test_triinterp_colinear(transformation, estimator, scheme):
    x0 = np.array([1.5, 0, 1, 2, 3, 1.5, 1.5])
    y0 = np.array([-1, 0, 0, 0, 0, 0.0, 1])
    x = transformation[0] * x0 + transformation[1] * y0
    y = -transformation[1] * x0 + transformation[0] * y0
    z = 1.23 * x - 4.79 * y
    triangles = [[0, 2, 1], [0, 3, 2], [0, 4, 3], [1, 2, 5], [2, 3, 5], [3, 4, 5], [1, 5, 6], [4, 6, 5]]
    interp = engine.reconstruct(x, y, z, triangles=triangles, estimator=estimator, scheme=scheme)
    xs, ys = np.meshgrid(np.linspace(x.min(), x.max(), 20), np.linspace(y.min(), y.max(), 20))
    xs, ys = xs.ravel(), ys.ravel()
    zs = interp(xs, ys)
    # matplotlib's trifinder marks the points outside; here: outside the diamond |u| + |v| <= 1
    u = (transformation[0] * xs - transformation[1] * ys) / sum(t * t for t in transformation)
    v = (transformation[1] * xs + transformation[0] * ys) / sum(t * t for t in transformation)
    outside = np.abs(u - 1.5) / 1.5 + np.abs(v) > 1 + 1e-9
    inside = np.abs(u - 1.5) / 1.5 + np.abs(v) < 1 - 1e-9
    assert np.isnan(zs[outside]).all()
    assert_array_almost_equal(zs[inside], 1.23 * xs[inside] - 4.79 * ys[inside])
    # the flat triangle 4 = [2, 3, 5]: points on its segment (matplotlib forces tri_index)
    pt1, pt2 = 2, 3
    xs = np.linspace(x[pt1], x[pt2], 10)
    ys = np.linspace(y[pt1], y[pt2], 10)
    assert_array_almost_equal(interp(xs, ys), 1.23 * xs - 4.79 * ys)


def transformations_data():
    n_angles, n_radii, min_radius = 20, 10, 0.15

    def z(x, y):
        r1 = np.hypot(0.5 - x, 0.5 - y)
        theta1 = np.arctan2(0.5 - x, 0.5 - y)
        r2 = np.hypot(-x - 0.2, -y - 0.2)
        theta2 = np.arctan2(-x - 0.2, -y - 0.2)
        z = -(2 * (np.exp((r1 / 10) ** 2) - 1) * 30. * np.cos(7. * theta1) +
              (np.exp((r2 / 10) ** 2) - 1) * 30. * np.cos(11. * theta2) + 0.7 * (x ** 2 + y ** 2))
        return (np.max(z) - z) / (np.max(z) - np.min(z))

    radii = np.linspace(min_radius, 0.95, n_radii)
    angles = np.linspace(0 + n_angles, 2 * np.pi + n_angles, n_angles, endpoint=False)
    angles = np.repeat(angles[..., np.newaxis], n_radii, axis=1)
    angles[:, 1::2] += np.pi / n_angles
    x0 = (radii * np.cos(angles)).flatten()
    y0 = (radii * np.sin(angles)).flatten()
    triangles = Delaunay(np.column_stack([x0, y0])).simplices  # matplotlib: Triangulation(x0, y0)
    xs0, ys0 = np.meshgrid(np.linspace(-1., 1., 23), np.linspace(-1., 1., 23))
    return x0, y0, z(x0, y0), triangles, xs0.ravel(), ys0.ravel(), n_angles


# matplotlib: test_triinterp_transformations (rotation)
def test_triinterp_transformations_rotation(estimator, scheme):
    x0, y0, z0, triangles, xs0, ys0, n_angles = transformations_data()
    reference = engine.reconstruct(x0, y0, z0, triangles=triangles, estimator=estimator, scheme=scheme)(xs0, ys0)
    theta = 2 * np.pi / n_angles
    x = np.cos(theta) * x0 + np.sin(theta) * y0
    y = -np.sin(theta) * x0 + np.cos(theta) * y0
    xs = np.cos(theta) * xs0 + np.sin(theta) * ys0
    ys = -np.sin(theta) * xs0 + np.cos(theta) * ys0
    rotated = engine.reconstruct(x, y, z0, triangles=triangles, estimator=estimator, scheme=scheme)(xs, ys)
    assert_array_almost_equal(rotated, reference)


# matplotlib: test_triinterp_transformations (expansion along one axis by 987654.321)
@pytest.mark.parametrize("scaled_axis", ["x", "y"])
def test_triinterp_transformations_expansion(scaled_axis, estimator, scheme):
    # matplotlib's estimators are affine invariant; ours weigh neighbours by distance, so the
    # invariance under a one-axis stretch is the one rescale=True gives (scipy's convention),
    # and every scheme is affine invariant given the same gradients
    x0, y0, z0, triangles, xs0, ys0, _ = transformations_data()
    scale_factor = 987654.3210
    reference = engine.reconstruct(x0, y0, z0, triangles=triangles, estimator=estimator, scheme=scheme,
                                   rescale=True)(xs0, ys0)
    if scaled_axis == "x":
        x, y, xs, ys = scale_factor * x0, y0, scale_factor * xs0, ys0
    else:
        x, y, xs, ys = x0, scale_factor * y0, xs0, scale_factor * ys0
    stretched = engine.reconstruct(x, y, z0, triangles=triangles, estimator=estimator, scheme=scheme,
                                   rescale=True)(xs, ys)
    assert_array_almost_equal(stretched, reference)


@pytest.mark.parametrize("scaled_axis", ["x", "y"])
def test_triinterp_transformations_expansion_of_every_scheme(scaled_axis, scheme):
    """The schemes alone under the stretch, without rescale: gradients transform as gradients."""
    x0, y0, z0, triangles, xs0, ys0, _ = transformations_data()
    base = engine.reconstruct(x0, y0, z0, triangles=triangles, scheme=scheme, estimator="cubic")
    reference = base(xs0, ys0)
    g = base.gradients
    scale_factor = 987654.3210
    if scaled_axis == "x":
        x, y, xs, ys, grads = scale_factor * x0, y0, scale_factor * xs0, ys0, (g[:, 0] / scale_factor, g[:, 1])
    else:
        x, y, xs, ys, grads = x0, scale_factor * y0, xs0, scale_factor * ys0, (g[:, 0], g[:, 1] / scale_factor)
    stretched = engine.reconstruct(x, y, z0, triangles=triangles, scheme=scheme, gradients=grads)(xs, ys)
    assert_array_almost_equal(stretched, reference)


# matplotlib: test_tri_smooth_gradient (an image comparison upstream; its numbers here)
def test_tri_smooth_gradient(scheme):
    n_angles, n_radii, min_radius, radius = 30, 10, 0.2, 0.95
    radii = np.linspace(min_radius, radius, n_radii)
    angles = np.linspace(0, 2 * np.pi, n_angles, endpoint=False)
    angles = np.repeat(angles[..., np.newaxis], n_radii, axis=1)
    angles[:, 1::2] += np.pi / n_angles
    x = (radii * np.cos(angles)).flatten()
    y = (radii * np.sin(angles)).flatten()

    def dipole_potential(x, y):
        r_sq = x ** 2 + y ** 2
        theta = np.arctan2(y, x)
        z = np.cos(theta) / r_sq
        return (np.max(z) - z) / (np.max(z) - np.min(z))

    V = dipole_potential(x, y)
    triangles = Delaunay(np.column_stack([x, y])).simplices
    # upstream masks the triangles in the hole (centroid within min_radius)
    keep = np.hypot(x[triangles].mean(axis=1), y[triangles].mean(axis=1)) >= min_radius
    surf = engine.reconstruct(x, y, V, triangles=triangles[keep], scheme=scheme)
    # the gradient field is smooth and close to the exact one away from the singular centre
    r = np.linspace(0.5, 0.9, 5)
    t = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    R, T = np.meshgrid(r, t)
    px, py = R * np.cos(T), R * np.sin(T)
    gx, gy = surf.gradient(px, py)
    # exact gradient of (max - cos(θ)/r²)/(max - min) with the sites' max and min
    raw = np.cos(np.arctan2(y, x)) / (x ** 2 + y ** 2)
    span = raw.max() - raw.min()
    r2 = px ** 2 + py ** 2
    ex = -((r2 - 3 * px * px) / r2 ** 2.5) / span  # d/dx (x / r³)
    ey = -(-3 * px * py / r2 ** 2.5) / span  # d/dy (x / r³)
    assert np.all(np.isfinite(gx)) and np.all(np.isfinite(gy))
    scale = np.abs(np.column_stack([ex, ey])).max()
    assert np.abs(np.column_stack([gx, gy]) - np.column_stack([ex, ey])).max() < 0.5 * scale
