"""Bad input becomes a ValueError that names the problem, never a QhullError or IndexError."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import engine
from engine.validation import DuplicateSitesWarning

# the six-site draws warn that one quadratic decides them (engine.validation.FewSitesWarning):
# these properties check what is built, not what is said
pytestmark = pytest.mark.filterwarnings("ignore::engine.validation.FewSitesWarning")


def sites(n=20, seed=0):
    x, y = engine.datasets.uniform(n, seed=seed)
    return x, y, x + y


@pytest.mark.parametrize("field", [0, 1, 2])
@pytest.mark.parametrize("bad, word", [(np.nan, "NaN"), (np.inf, "infinite")])
def test_non_finite_input_is_named_with_its_index(field, bad, word):
    data = [a.copy() for a in sites()]
    data[field][7] = bad
    with pytest.raises(ValueError, match=rf"{'xyz'[field]} has 1 non-finite.*{word} at index 7"):
        engine.reconstruct(*data)


def test_mismatched_lengths():
    x, y, z = sites()
    with pytest.raises(ValueError, match="same length, got 20, 20 and 19"):
        engine.reconstruct(x, y, z[:-1])


@pytest.mark.parametrize("n", [0, 1, 2])
def test_too_few_sites(n):
    x, y, z = sites()
    with pytest.raises(ValueError, match=f"at least 3 sites.*got {n}"):
        engine.reconstruct(x[:n], y[:n], z[:n])


def test_collinear_sites():
    t = np.linspace(0, 1, 10)
    with pytest.raises(ValueError, match="collinear"):
        engine.reconstruct(t, 2 * t + 1, t)


def test_duplicates_with_equal_values_are_merged_with_a_warning():
    x, y, z = sites()
    x2, y2, z2 = np.append(x, x[3]), np.append(y, y[3]), np.append(z, z[3])
    with pytest.warns(DuplicateSitesWarning, match="merged 1 duplicate.*20"):
        surf = engine.reconstruct(x2, y2, z2)
    assert surf.triangulation.npoints == 20
    assert surf.residual() < 1e-13


def test_duplicates_with_different_values_name_both_indices():
    x, y, z = sites()
    x2, y2, z2 = np.append(x, x[3]), np.append(y, y[3]), np.append(z, z[3] + 1)
    with pytest.raises(ValueError, match=r"duplicate sites with different values: indices 3 and 20"):
        engine.reconstruct(x2, y2, z2)


def test_nearly_coincident_sites_are_reported_not_a_qhull_error():
    x, y, z = sites()
    x2 = np.append(x, x[5] + 1e-17 * max(1, abs(x[5])))
    y2, z2 = np.append(y, y[5]), np.append(z, 9.0)
    try:
        engine.reconstruct(x2, y2, z2)
    except ValueError as exc:
        assert "coincide" in str(exc) or "duplicate" in str(exc)


def test_unknown_estimator_and_scheme_list_what_exists():
    x, y, z = sites()
    with pytest.raises(ValueError, match="unknown estimator 'nope'; available: .*lsq"):
        engine.reconstruct(x, y, z, estimator="nope")
    with pytest.raises(ValueError, match="unknown scheme 'nope'; available: .*bezier-c1"):
        engine.reconstruct(x, y, z, scheme="nope")


def test_bad_exact_gradients():
    x, y, z = sites()
    with pytest.raises(ValueError, match="one \\(gx, gy\\) per site"):
        engine.reconstruct(x, y, z, gradients=(x[:5], y[:5]))
    with pytest.raises(ValueError, match="NaN"):
        engine.reconstruct(x, y, z, gradients=(x * np.nan, y))


def test_points_array_of_wrong_shape():
    with pytest.raises(ValueError, match=r"\(n, 2\)"):
        engine.reconstruct(np.zeros((5, 3)), np.zeros(5))


coordinates = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(coordinates, coordinates, coordinates), min_size=0, max_size=25))
def test_any_finite_input_either_interpolates_or_raises_value_error(rows):
    data = np.array(rows, dtype=float).reshape(-1, 3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DuplicateSitesWarning)
        try:
            surf = engine.reconstruct(data[:, 0], data[:, 1], data[:, 2])
        except ValueError:
            return
    # Hypothesis finds sites 1e-9 apart (relative) with values differing by 1, i.e. slopes of
    # 1e9: there the residual is rounding times that slope, so the bound is loose on purpose.
    scale = max(1.0, np.abs(data[:, 2]).max())
    assert surf.residual() <= 1e-6 * scale


@pytest.mark.parametrize("field", [0, 1, 2])
def test_a_masked_array_that_masks_a_value_is_refused_naming_the_index(field):
    data = list(sites())
    data[field] = np.ma.masked_array(data[field], mask=np.arange(20) == 5)  # numpy.asarray would drop the mask
    with pytest.raises(ValueError, match=rf"{'xyz'[field]} is a masked array with 1 masked value\(s\) \(at index 5\)"):
        engine.reconstruct(*data)
    points = np.ma.masked_array(np.column_stack(sites()[:2]))
    points[3, 1] = np.ma.masked
    with pytest.raises(ValueError, match=r"points is a masked array .* \(at index 3\)"):
        engine.reconstruct(points, sites()[2])
    unmasked = [np.ma.masked_array(a) for a in sites()]  # masks nothing: the same surface
    np.testing.assert_array_equal(engine.reconstruct(*unmasked)(0.5, 0.5), engine.reconstruct(*sites())(0.5, 0.5))


def test_complex_coordinates_are_refused_not_cast():
    x, y, z = sites()
    with pytest.raises(ValueError, match="x holds complex numbers; site coordinates must be real"):
        engine.reconstruct(x + 1j, y, z)
    with pytest.raises(ValueError, match="points holds complex numbers"):
        engine.reconstruct(np.column_stack([x, y]) + 0j, z)
    assert np.iscomplexobj(engine.reconstruct(x, y, z + 1j)(0.5, 0.5))  # complex values are supported


def test_complex_queries_gradients_and_fill_values_are_refused_not_cast():
    x, y, z = sites()
    surf = engine.reconstruct(x, y, z)
    for call, name in ((lambda: surf(0.5 + 1j, 0.5), "query x"), (lambda: surf(np.array([[0.5, 0.5j]])), "the query points"),
                       (lambda: surf.grid([0.5j], [0.5]), "grid axis xs"),
                       (lambda: engine.reconstruct(x, y, z, gradients=(np.ones(20) * 1j, np.zeros(20))), "gradients of real values"),
                       (lambda: engine.reconstruct(x, y, z, fill_value=1j), "fill_value")):
        with pytest.raises(ValueError, match=f"{name} must be real, got complex numbers"):
            call()


def test_a_grid_axis_of_more_than_one_dimension_is_refused_not_flattened():
    """``surf.grid(GX, GY)`` with meshgrid arrays instead of the axes read every row of GX as
    more columns (a 2 x 2 block of zeros became four columns at x = 0, silently)."""
    x, y, z = sites()
    surf = engine.reconstruct(x, y, z)
    gx, gy = np.meshgrid([0.2, 0.4], [0.3, 0.6])
    for call in (lambda: surf.grid(np.zeros((2, 2)), [0.5]), lambda: surf.grid(gx, gy),
                 lambda: surf.grid_gradient([0.5], gy)):
        with pytest.raises(ValueError, match=r"grid axis (xs|ys) must be 1-D, got shape \(2, 2\)"):
            call()
    assert surf.grid(0.5, [0.5]).shape == (1, 1)  # a scalar is a one-node axis



def test_a_generated_data_set_beyond_its_limit_is_refused_before_allocating():
    """``--data halton:99999999999`` (a typo for 9999) ended in numpy's MemoryError (745 GiB)
    and a traceback; the count is checked first."""
    from engine.datasets import MAX_GENERATED

    for spec in (f"halton:{MAX_GENERATED + 1}", "uniform:99999999999:3"):
        with pytest.raises(ValueError, match="a generated data set has at most 1e\\+07 points"):
            engine.datasets.sites(spec)
    with pytest.raises(ValueError, match="at most"):
        engine.datasets.clustered(MAX_GENERATED + 1)


def test_a_fill_value_that_is_not_one_number_is_a_value_error_naming_it():
    """``fill_value=[1, 2]`` raised numpy's TypeError ("only 0-dimensional arrays can be
    converted to Python scalars"), ``fill_value="a"`` a ValueError naming nothing."""
    x, y, z = sites()
    for value, message in (([1, 2], r"fill_value must be one number, got an array of shape \(2,\)"),
                           ("a", "fill_value must be a number, got 'a'"), (1j, "fill_value must be real")):
        with pytest.raises(ValueError, match=message):
            engine.reconstruct(x, y, z, fill_value=value)
    assert engine.reconstruct(x, y, z, fill_value=np.float32(-1))(9.0, 9.0) == -1.0


def test_at_barycentric_refuses_what_is_not_a_point_of_the_triangle():
    """Coordinates (2, -0.5, -0.5) returned the patch's polynomial continued outside its triangle
    (-15.4 on data in [-1, 1]), a triangle index 0.5 was read as 0, NaN coordinates blamed the
    scheme ('scheme 'bezier-c1' (values) returned 1 non-finite values') and an (m, 2) array was
    numpy's reshape error."""
    x, y, z = sites()
    surf = engine.reconstruct(x, y, z)
    inside = [[0.2, 0.3, 0.5]]
    for triangles, bary, message in (
        ([0], [[2.0, -0.5, -0.5]], r"at least 0 and sum to 1 \(point 0 of 1 has \[2.0, -0.5, -0.5\]\)"),
        ([0, 0], [[0.2, 0.3, 0.5], [0.2, 0.3, 0.4]], "point 1 of 2"),
        ([0], [[np.nan, 0.5, 0.5]], "must be finite"),
        ([0.5], inside, "triangle indices must be integers"),
        (["0"], inside, "triangle indices must be integers"),
        ([0], [[0.2, 0.8]], r"must be an \(m, 3\) array, got shape \(1, 2\)"),
        ([0], [[0.2j, 0.3, 0.5]], "barycentric coordinates must be real"),
    ):
        with pytest.raises(ValueError, match=message):
            surf.at_barycentric(triangles, bary)
    corner = surf.triangulation.triangles[0, 0]
    assert surf.at_barycentric([0], [1.0, 0.0, 0.0])[0] == pytest.approx(surf.z[corner])  # one point, (3,)
    assert surf.at_barycentric(np.array([0.0]), [[1 - 2e-10, 1e-10, 1e-10]])[0] == pytest.approx(surf.z[corner])


@pytest.mark.parametrize("rescale", ["no", "False", 0, 1, None, [True]])
def test_rescale_that_is_not_a_bool_is_refused(rescale):
    """Regression: rescale="no" (or "False", 1) was truthy and rescaled the axes in silence,
    and 0 or None did not: the docstring says bool."""
    x, y = engine.datasets.halton(20)
    with pytest.raises(ValueError, match="rescale must be True or False"):
        engine.reconstruct(x, y, x + y, rescale=rescale)
    assert engine.reconstruct(x, y, x + y, rescale=np.bool_(True)).triangulation.npoints == 20


@pytest.mark.parametrize("dtype", [np.float32, ">f4", np.float64])
def test_at_barycentric_takes_coordinates_in_float32_within_their_rounding(dtype):
    """Regression: float32 coordinates (0.2, 0.3, 0.5), as a mesh file stores them, sum to
    1 + 1.5e-8 and were refused as 'a point outside its triangle'; they are the point within
    float32's rounding, so they evaluate as the float64 ones do (to that rounding)."""
    x, y, z = sites()
    surf = engine.reconstruct(x, y, z)
    expected = surf.at_barycentric([0, 1], [[0.2, 0.3, 0.5], [0.6, 0.1, 0.3]])
    got = surf.at_barycentric(np.array([0, 1], dtype=">i4"), np.array([[0.2, 0.3, 0.5], [0.6, 0.1, 0.3]], dtype=dtype))
    np.testing.assert_allclose(got, expected, atol=1e-6)
    with pytest.raises(ValueError, match="at least 0 and sum to 1"):  # farther off than rounding still is outside
        surf.at_barycentric([0], np.array([[0.2, 0.3, 0.6]], dtype=dtype))
