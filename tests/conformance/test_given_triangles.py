"""``reconstruct(..., triangles=...)``: bad meshes are refused with a ValueError that names the
problem, good ones (clockwise, flat triangles, holes) are used as given."""

from __future__ import annotations

import numpy as np
import pytest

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
