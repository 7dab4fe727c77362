"""Data so sparse that one polynomial through all the sites decides every slope."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import example, given, settings, strategies as st
from scipy.interpolate import CloughTocher2DInterpolator

import engine
from engine.validation import FewSitesWarning


def six_sites():
    """The corners of the unit square and its centre on the plane 1 + x + y, and (0.2, 0.7)
    0.3 above it."""
    x = np.array([0, 1, 0, 1, 0.5, 0.2])
    y = np.array([0, 0, 1, 1, 0.5, 0.7])
    z = 1 + x + y
    z[5] += 0.3
    return x, y, z


@pytest.mark.parametrize("estimator", ["auto", "lsq", "renka", "cubic", "rbf", "multiquadric", "min-energy"])
def test_six_sites_warn_that_one_quadratic_decides_the_surface(estimator):
    """Regression: six sites determine a quadratic, and every estimator (exact on quadratics)
    gives its slopes; on these, 0 at (0.5, 0) where the plane and scipy's CT give about 1.5,
    without a word. The surface stays the quadratic (the only answer exact on quadratics), with
    a FewSitesWarning, a UserWarning the command line shows as one line."""
    x, y, z = six_sites()
    with pytest.warns(FewSitesWarning, match=r"^only 6 sites: every slope comes from the one quadratic through all of them"):
        surf = engine.reconstruct(x, y, z, estimator=estimator)
    assert abs(float(surf(0.5, 0.0))) < 1e-9  # the quadratic 1 + x + y + 6 (x - y)(x + y - 1)
    assert abs(float(CloughTocher2DInterpolator(np.column_stack([x, y]), z)([[0.5, 0.0]])[0]) - 1.45) < 0.05
    assert issubclass(FewSitesWarning, UserWarning)


@pytest.mark.parametrize("n", [3, 4, 5, 7, 12])
def test_other_counts_do_not_warn(n):
    """Fewer sites get least-squares planes (which do not swing), more get fits with residuals."""
    rng = np.random.default_rng(n)
    x, y = np.r_[0, 1, 0, rng.random(n - 3)], np.r_[0, 0, 1, rng.random(n - 3)]
    with warnings.catch_warnings():
        warnings.simplefilter("error", FewSitesWarning)
        engine.reconstruct(x, y, x + y)


def test_six_sites_with_their_gradients_do_not_warn():
    x, y, z = six_sites()
    with warnings.catch_warnings():
        warnings.simplefilter("error", FewSitesWarning)
        engine.reconstruct(x, y, z, gradients=(np.ones(6), np.ones(6)))


def test_the_command_line_shows_it_as_one_line(tmp_path, capsys):
    from tui.cli.main import main

    x, y, z = six_sites()
    data = tmp_path / "six.csv"
    data.write_text("x,y,z\n" + "".join(f"{a},{b},{c}\n" for a, b, c in zip(x, y, z)))
    assert main(["grid", "--data", str(data), "--size", "3", "--out", "-", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert err.startswith("bezsurf: warning: only 6 sites: every slope comes from the one quadratic") and err.count("\n") == 1


@settings(deadline=None, max_examples=20)
@given(seed=st.integers(0, 2**32 - 1))
@example(seed=32)  # 18.9 off before (bound 0.99)
@example(seed=4)  # 2.9 off before (bound 1.83)
@example(seed=12011)  # 1.15: above the old bound of 1.0, within this one (2.27); scipy's CT 0.56
@example(seed=389)  # 1.36, sites 0.016 apart: scipy's CT 3.0
def test_ten_sites_near_a_plane_do_not_make_the_cubic_swing(seed):
    """Regression: with 10 sites the cubic fit over a site's 9 neighbours has as many unknowns as
    rows, so it was the interpolating cubic through all 10: on sites 0.3 off a plane, errors up
    to 80 (median 1.65; 24 of 40 draws above 1) where scipy's CT has at most 0.84. A cubic now
    needs a residual: with 10 sites the cubic estimator fits quadratics (still exact on them).

    The bound. The error is linear in the one value that is off (δ = 0.3), so no bound can be
    a constant: a site at distance d from the perturbed one makes δ / d the data's own slope
    between them, which a fit exact on quadratics and weighted to the nearest sites follows, and
    the patches carry that slope up to R from the nearest site (R: the farthest a query is from
    every site). So error ≤ δ · (1 + K · R / d). Over 1501 draws K was at most 0.75 (the bound
    takes K = 1); a constant 1.0 failed 3 of them (seed 12011: 1.15 with the site's neighbour
    0.069 away; 389: 1.36 at 0.016, where scipy's CT is off by 3.0; scipy's worst was 8.0)."""
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(seed)
    x, y = np.r_[0, 1, 0, 1, rng.random(6)], np.r_[0, 0, 1, 1, rng.random(6)]
    plane = lambda x, y: 1 + x + y  # noqa: E731
    z = plane(x, y)
    delta = 0.3
    z[4] += delta
    q = rng.random((2, 400))
    surf = engine.reconstruct(x, y, z, estimator="cubic")
    nearest = np.sort(np.hypot(x - x[4], y - y[4]))[1]
    reach = cKDTree(np.column_stack([x, y])).query(q.T)[0].max()
    bound = delta * (1 + reach / nearest)
    assert np.nanmax(np.abs(surf(q[0], q[1]) - plane(q[0], q[1]))) <= bound
    quadratic = lambda x, y: 1 + x - 2 * y + x * x - 3 * x * y + 0.5 * y * y  # noqa: E731
    exact = engine.reconstruct(x, y, quadratic(x, y), estimator="cubic")
    np.testing.assert_allclose(exact(q[0], q[1]), quadratic(q[0], q[1]), atol=1e-9)
