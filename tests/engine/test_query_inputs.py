"""What a script hands the Surface: any array-like of real numbers evaluates as its float64
values would; masked arrays keep their mask; what is not a real number is a ValueError."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import engine


@pytest.fixture(scope="module")
def surf():
    x, y = engine.datasets.halton(60)
    return engine.reconstruct(x, y, np.sin(3 * x) + x * y)


LAYOUTS = ("list", "float32", "float16", "big-endian", "strided", "read-only", "fortran", "0-d")


def _as(layout: str, a: np.ndarray):
    """``a`` (float64, exactly representable in every layout) in another form."""
    if layout == "list":
        return a.tolist()
    if layout == "float32":
        return a.astype(np.float32)
    if layout == "float16":
        return a.astype(np.float16)
    if layout == "big-endian":
        return a.astype(">f8")
    if layout == "strided":
        wide = np.zeros(a.shape + (3,))
        wide[..., 1] = a
        return wide[..., 1]
    if layout == "read-only":
        b = a.copy()
        b.flags.writeable = False
        return b
    if layout == "fortran":
        return np.asfortranarray(a)
    return a


@settings(deadline=None, max_examples=60)
@given(layout=st.sampled_from(LAYOUTS), shape=st.sampled_from([(7,), (3, 4), (1,), (0,), (2, 0)]),
       seed=st.integers(0, 1000))
def test_every_array_like_evaluates_as_its_float64_values(surf, layout, shape, seed):
    rng = np.random.default_rng(seed)
    # multiples of 1/64 in [-0.25, 1.25]: exact in float16, inside and outside the hull
    px = np.round(rng.uniform(-0.25, 1.25, shape) * 64) / 64
    py = np.round(rng.uniform(-0.25, 1.25, shape) * 64) / 64
    if layout == "0-d":
        px, py = np.float64(px.ravel()[0] if px.size else 0.5), np.array(py.ravel()[0] if py.size else 0.5)
    expected = surf(np.ascontiguousarray(px, dtype=float), np.ascontiguousarray(py, dtype=float))
    gx, gy = surf.gradient(np.asarray(px, dtype=float), np.asarray(py, dtype=float))
    qx, qy = _as(layout, np.asarray(px)), _as(layout, np.asarray(py))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = surf(qx, qy)
        got_gx, got_gy = surf.gradient(qx, qy)
    assert got.shape == np.shape(px)
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(got_gx, gx)
    np.testing.assert_array_equal(got_gy, gy)
    assert not isinstance(got, np.ma.MaskedArray)


@pytest.mark.parametrize("layout", LAYOUTS[:-1])
def test_every_array_like_grid_axis_gives_the_float64_grid(surf, layout):
    xs, ys = np.linspace(-0.25, 1.25, 25), np.linspace(1.25, -0.25, 13)  # multiples of 1/16
    expected = surf.grid(xs, ys)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = surf.grid(_as(layout, xs), _as(layout, ys))
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(np.isnan(got), np.isnan(surf(*np.meshgrid(xs, ys))))


def test_masked_queries_give_masked_values_not_the_values_under_the_mask(surf):
    """Regression: ``surf(masked_array([0.5, 0.6], mask=[0, 1]), 0.5)`` returned the value at
    x = 0.6 for the masked point, as if the mask were not there."""
    x = np.ma.masked_array([0.5, 0.6, 0.7], mask=[0, 1, 0])
    y = np.ma.masked_array([0.5, 0.5, np.nan], mask=[0, 0, 1])  # a NaN under a mask is never read
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        values = surf(x, y)
        gx, gy = surf.gradient(x, y)
    for a in (values, gx, gy):
        assert isinstance(a, np.ma.MaskedArray)
        np.testing.assert_array_equal(np.ma.getmaskarray(a), [False, True, True])
    assert values[0] == surf(0.5, 0.5)
    assert gx[0] == surf.gradient(0.5, 0.5)[0]
    # the (..., 2) form: a point is masked when either coordinate is
    points = np.ma.masked_array([[0.5, 0.5], [0.6, 0.6]], mask=[[0, 0], [0, 1]])
    np.testing.assert_array_equal(np.ma.getmaskarray(surf(points)), [False, True])
    # a masked array that masks nothing gives plain values, still as a masked array
    unmasked = surf(np.ma.masked_array([0.5, 0.6]), 0.5)
    np.testing.assert_array_equal(np.ma.getdata(unmasked), surf([0.5, 0.6], 0.5))


def test_masked_queries_of_complex_data_keep_their_mask():
    x, y = engine.datasets.halton(30)
    surf = engine.reconstruct(x, y, x * y + 1j * x, estimator="cubic")
    values = surf(np.ma.masked_array([0.5, 0.6], mask=[0, 1]), 0.5)
    np.testing.assert_array_equal(np.ma.getmaskarray(values), [False, True])
    assert abs(values[0] - (0.25 + 0.5j)) < 1e-12


def test_a_grid_axis_or_barycentric_coordinates_that_mask_a_value_are_refused(surf):
    axis = np.ma.masked_array([0.2, 0.5, 0.8], mask=[0, 1, 0])
    with pytest.raises(ValueError, match="grid axis xs is a masked array"):
        surf.grid(axis, [0.5])
    with pytest.raises(ValueError, match="grid axis ys is a masked array"):
        surf.grid_gradient([0.5], axis)
    with pytest.raises(ValueError, match="barycentric is a masked array"):
        surf.at_barycentric([0], np.ma.masked_array([[0.2, 0.3, 0.5]], mask=[[1, 0, 0]]))


def test_dates_and_time_spans_are_refused_not_counted_in_their_own_unit(surf):
    """Regression: datetime64 sites or queries were cast to floats in their own unit (days for
    [D], seconds for [s]), so sites in days and queries in seconds were silently apart."""
    days = np.array(["2020-01-01", "2020-01-02", "2020-01-05"], dtype="datetime64[D]")
    with pytest.raises(ValueError, match=r"x holds dates \(datetime64\[D\]\)"):
        engine.reconstruct(days, [0.0, 1.0, 0.0], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="query x holds dates"):
        surf(days.astype("datetime64[s]"), 0.5)
    with pytest.raises(ValueError, match="query y holds time spans"):
        surf.gradient(0.5, np.array([1], dtype="timedelta64[s]"))
    with pytest.raises(ValueError, match="grid axis xs holds"):
        surf.grid(days, [0.5])


@settings(deadline=None, max_examples=40)
@given(placement=st.sampled_from([(1e-9, 0.0), (1.0, 0.0), (1e6, 0.0), (1e3, 5.2e6), (1e-3, 1e9)]), given_mesh=st.booleans(), exponent=st.floats(19, 308.2), sign=st.sampled_from([-1.0, 1.0]),
       axis=st.sampled_from(["x", "y"]))
@example(placement=(1.0, 0.0), given_mesh=False, exponent=20.0, sign=1.0, axis="x")  # "invalid value in cast"
@example(placement=(1e-9, 0.0), given_mesh=True, exponent=300.0, sign=-1.0, axis="y")  # "overflow in divide"
def test_far_away_finite_queries_are_outside_without_a_warning(placement, given_mesh, exponent, sign, axis):
    """Regression: a query at 1e20 (a netCDF fill value is 9.97e36, float32's -3.4e38) gave numpy's
    "invalid value encountered in cast" from the locator's bucket index, and 1e300 on data 1e-9
    across "overflow encountered in divide" from the unit map, in calls, gradients and grids.
    Such points are outside: fill_value, NaN gradients, and no RuntimeWarning."""
    extent, offset = placement
    x, y = engine.datasets.halton(40)
    z = x - 2 * y
    triangles = engine.reconstruct(x, y, z).triangulation.triangles if given_mesh else None
    surf = engine.reconstruct(offset + extent * x, offset + extent * y, z, triangles=triangles, fill_value=-7.0)
    far = sign * min(10.0**exponent, np.finfo(float).max)
    inside = (offset + extent * x[0], offset + extent * y[0])
    query = (far, inside[1]) if axis == "x" else (inside[0], far)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert surf(*query) == -7.0
        assert np.isnan(surf.gradient(*query)).all()
        axes = ([inside[0], far] if far > 0 else [far, inside[0]]), [inside[1]]
        if axis == "y":
            axes = [inside[0]], ([inside[1], far] if far > 0 else [far, inside[1]])
        values = surf.grid(*axes)
        np.testing.assert_array_equal(np.isnan(values), False)
        assert np.sum(values == -7.0) == 1
        z_grid, gx, gy = surf.grid_gradient(*axes)
        assert np.isnan(gx).sum() == 1
