"""``reconstruct(..., triangles=...)``: bad meshes are refused with a ValueError that names the
problem, good ones (clockwise, flat triangles, holes) are used as given."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import Delaunay

import engine

SQUARE_X = np.array([0.0, 1.0, 1.0, 0.0, 0.5])
SQUARE_Y = np.array([0.0, 0.0, 1.0, 1.0, 0.5])
FAN = np.array([[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]])


def build(triangles, z=None):
    z = SQUARE_X + 2 * SQUARE_Y if z is None else z
    return engine.reconstruct(SQUARE_X, SQUARE_Y, z, triangles=triangles, estimator="cubic")


@pytest.mark.parametrize(("triangles", "message"), [
    (np.zeros((0, 3), dtype=int), r"\(ntri, 3\)"),
    (np.array([[0, 1]]), r"\(ntri, 3\)"),
    (np.array([[0, 1, 5]]), "outside"),
    (np.array([[0, -1, 2]]), "outside"),
    (np.array([[0.5, 1, 2]]), "integer"),
    (np.array([[0, 1, 1]]), "repeats a vertex"),
    (np.array([[0, 1, 4], [4, 1, 0]]), "more than once"),
    (np.array([[0, 1, 4], [0, 1, 2], [0, 1, 3]]), "three or more"),
    (np.array([[0, 1, 2], [0, 2, 3], [0, 1, 4]]), "overlap"),  # the fan's triangle over the square's
    (np.array([[0, 1, 2], [1, 2, 4]]), "overlap|same side"),
    # refused in the type given: a cast to int would wrap these (and warn), or raise TypeError
    (np.array([[0, 1, 2 + 2**62]], dtype=np.int64), r"outside \[0, 5\) \(\[0, 1, 4611686018427387906\]\)"),
    (np.array([[0, 1, 2**63]], dtype=np.uint64), r"outside \[0, 5\) \(\[0, 1, 9223372036854775808\]\)"),
    (np.array([[0.0, 1.0, 1e300]]), r"outside \[0, 5\) \(\[0.0, 1.0, 1e\+300\]\)"),
    (np.array([[0, 1, None]], dtype=object), "integer"),
    (np.array([["0", "1", "2"]]), "integer"),
    (np.array([[True, False, True]]), "integer"),
])
def test_bad_triangles_are_refused(triangles, message):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no RuntimeWarning from a cast on the way to the error
        with pytest.raises(ValueError, match=message):
            build(triangles)


def test_clockwise_triangles_are_reordered():
    clockwise = FAN[:, [0, 2, 1]]
    a, b = build(FAN), build(clockwise)
    q = np.random.default_rng(1).random((50, 2))
    np.testing.assert_allclose(a(q), b(q), rtol=0, atol=1e-14)
    np.testing.assert_allclose(b(q), q[:, 0] + 2 * q[:, 1], atol=1e-12)  # linear data reproduced


def test_the_given_triangles_are_used():
    surf = build(FAN)
    np.testing.assert_array_equal(np.sort(surf.triangulation.triangles, axis=1), np.sort(FAN, axis=1))


def test_a_hole_is_outside():
    surf = build(FAN[:3])  # the triangle (3, 0, 4) left out
    assert np.isnan(surf(0.1, 0.5))
    assert np.isfinite(surf(0.9, 0.5))
    assert np.isnan(surf.grid(np.array([0.1, 0.9]), np.array([0.5]))[0, 0])


def test_a_site_that_is_a_vertex_of_no_triangle_is_refused_naming_it():
    """Regression: a site inside the mesh but in no given triangle was accepted and silently
    not interpolated (z = 9 there, the surface 4.0 at it with ``cubic``, 1.0 with ``lsq``)."""
    x, y = engine.datasets.halton(30)
    triangles = Delaunay(np.column_stack([x, y])).simplices
    with pytest.raises(ValueError, match=r"vertex of no given triangle \(first: site 30 at \(x, y\) = \(0.5, 0.5\)\)"):
        engine.reconstruct(np.append(x, 0.5), np.append(y, 0.5), np.append(x + y, 9.0), triangles=triangles,
                           estimator="cubic")


@pytest.mark.parametrize("estimator", ["cubic", "lsq", "rbf", "auto"])
def test_a_delaunay_that_left_out_a_repeated_site_is_used_when_the_repeat_has_its_value(estimator):
    """scipy's ``Delaunay`` leaves an exact repeat of a point out of its simplices (``coplanar``).
    Regression: with a different value the repeat was ignored in silence (its z = 5, the surface
    0.82 there); now that is refused naming both sites, as repeated sites are without triangles,
    and a repeat with the vertex's own value is merged: every input site is interpolated."""
    x, y = engine.datasets.halton(30)
    points = np.vstack([np.column_stack([x, y]), [[x[3], y[3]]]])
    delaunay = Delaunay(points)
    assert delaunay.coplanar.shape[0] == 1  # what the case is about
    with pytest.raises(ValueError, match="sites 3 and 30 share"):
        engine.reconstruct(delaunay, np.append(x + y, 5.0), estimator=estimator)
    z = np.append(x + y, x[3] + y[3])
    surf = engine.reconstruct(delaunay, z, estimator=estimator)
    np.testing.assert_allclose(surf(points), z, atol=1e-12)
    assert surf.triangulation.npoints == 30
    gradients = engine.reconstruct(delaunay, z, gradients=(np.ones(31), 2 * np.ones(31))).gradients
    np.testing.assert_allclose(gradients, np.tile([1.0, 2.0], (30, 1)))
    complex_surf = engine.reconstruct(delaunay, z + 1j * z, estimator=estimator)
    np.testing.assert_allclose(complex_surf(points), z + 1j * z, atol=1e-12)
