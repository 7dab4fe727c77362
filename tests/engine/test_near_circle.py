"""Sites near one circle (a circular track, a radar sweep, a ring of boreholes): a conic through
them is almost a null vector of every local quadratic or cubic fit, so a fit that trusts it
amplifies the data's higher-order part (or the rounding of UTM coordinates) into slopes far
beyond the data's. Such fits drop a degree: when their conditioning is poor
(``engine.derivatives.WEAK_RCOND``), and, for radial jitter of 1e-4 to 1e-2 of the radius whose
fits pass that bound, when the fit's own misfit amplified by its conditioning leaves the slope
uncertain by more than ``SPREAD_LIMIT`` of the neighbourhood's slope scale; the local spline keeps
its quadratic tail only above ``SPLINE_TAIL_RCOND``."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import example, given, note, settings
from hypothesis import strategies as st

import engine


def ring(seed: int, n: int, jitter: float):
    rng = np.random.default_rng(seed)
    t = np.sort(rng.random(n)) * 2 * np.pi
    r = 0.5 * (1 + jitter * rng.standard_normal(n))
    u, v = 0.5 + r * np.cos(t), 0.5 + r * np.sin(t)
    return u, v, np.sin(3 * u) + v * v  # slopes at most about 3.6


@settings(deadline=None, max_examples=40)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(20, 70),
       log_jitter=st.one_of(st.just(-np.inf), st.floats(-10, -2)),
       offset=st.sampled_from([0.0, 5.2e6]),
       estimator=st.sampled_from(["lsq", "renka", "cubic", "rbf"]),
       scheme=st.sampled_from(["bezier", "bezier-c1", "clough-tocher"]))
# sites off their chord by a few ulps at 5.2e6 were refused as a flat triangle (fixed in 2026-12-16 session 10)
@example(seed=1603, n=53, log_jitter=-np.inf, offset=5.2e6, estimator="lsq", scheme="bezier")
@example(seed=157, n=57, log_jitter=-np.inf, offset=5.2e6, estimator="cubic", scheme="bezier-c1")
# a dropped flat hull triangle left a notch the locator's walk left the mesh through: a centroid NaN
@example(seed=275, n=51, log_jitter=-np.inf, offset=5.2e6, estimator="lsq", scheme="bezier")
@example(seed=9, n=30, log_jitter=-3.0, offset=0.0, estimator="cubic", scheme="bezier-c1")  # slopes 49
@example(seed=0, n=30, log_jitter=-3.0, offset=0.0, estimator="renka", scheme="bezier-c1")  # 25
@example(seed=0, n=50, log_jitter=-6.0, offset=0.0, estimator="rbf", scheme="bezier-c1")  # 30
def test_sites_near_a_circle_get_slopes_and_values_of_the_data_size(seed, n, log_jitter, offset, estimator, scheme):
    """Regression: 50 sites with radial jitter 1e-8 (or none, 9.5 mm across at a 5.2e6 offset)
    gave ``cubic`` slopes of 8e4 and values 440 times the data's range at triangle centroids;
    with jitter 1e-3 of the radius, ``cubic`` and ``renka`` slopes of 49 and 25, and ``rbf``'s
    of 30 with jitter 1e-6 (the data's slopes are at most 3.6)."""
    u, v, z = ring(seed, n, 10.0**log_jitter)
    extent = 9.5e-3 if offset else 1.0
    note(f"jitter={10.0**log_jitter:g} offset={offset} {estimator}/{scheme}")
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        surf = engine.reconstruct(offset + extent * u, offset + extent * v, z, estimator=estimator, scheme=scheme)
    assert np.abs(surf.gradients).max() * extent < 10  # the data's slopes are at most about 3.6
    triangles = np.asarray(surf.triangulation.triangles)
    centroids = surf(np.asarray(surf.x)[triangles].mean(axis=1), np.asarray(surf.y)[triangles].mean(axis=1))
    assert np.abs(centroids).max() <= 2 * np.abs(z).max()
    np.testing.assert_allclose(surf(surf.x, surf.y), z, rtol=1e-8, atol=1e-12)


@pytest.mark.parametrize("estimator", ["lsq", "renka", "cubic"])
def test_well_spread_sites_keep_their_quadratic_precision(estimator):
    """The threshold leaves ordinary sites alone: still exact on a quadratic (Halton, an annulus
    5 % thick, tight clusters)."""
    rng = np.random.default_rng(3)
    th = rng.random(300) * 2 * np.pi
    rr = 0.45 * (1 + 0.05 * rng.random(300))
    c = rng.integers(0, 10, 600)
    centres = rng.random((2, 10))
    sets = [engine.datasets.halton(200), (0.5 + rr * np.cos(th), 0.5 + rr * np.sin(th)),
            tuple(centres[:, c] + 0.01 * rng.standard_normal((2, 600)))]
    for x, y in sets:
        quadratic = lambda x, y: 1 + x - 2 * y + 3 * x * x - x * y + 2 * y * y  # noqa: E731
        surf = engine.reconstruct(x, y, quadratic(x, y), estimator=estimator)
        q = np.column_stack([x[:-1] * 0.5 + x[1:] * 0.5, y[:-1] * 0.5 + y[1:] * 0.5])
        values = surf(q)
        inside = np.isfinite(values)
        np.testing.assert_allclose(values[inside], quadratic(q[inside, 0], q[inside, 1]), atol=1e-9)


@pytest.mark.parametrize("ring_sites", [44, 60, 200])
def test_the_centre_of_a_ring_takes_the_whole_ring_with_the_local_spline(ring_sites):
    """Regression: a site at the centre of more than 56 sites on a circle ties with all of them
    at the 40th distance; ``rbf`` left every tied site out, fitted the centre alone, divided 0
    by 0 ("invalid value encountered in divide") and raised numpy's LinAlgError, "SVD did not
    converge". Now it takes the ring (up to TIE_WIDE × 40 sites), whatever the input order."""
    t = np.arange(ring_sites) * 2 * np.pi / ring_sites
    u, v = np.append(0.5 + 0.5 * np.cos(t), 0.5), np.append(0.5 + 0.5 * np.sin(t), 0.5)
    quadratic = 1 + u - 2 * v + 3 * u * u - u * v + 2 * v * v
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        surf = engine.reconstruct(u, v, quadratic, estimator="rbf")
        order = np.random.default_rng(0).permutation(len(u))
        shuffled = engine.reconstruct(u[order], v[order], quadratic[order], estimator="rbf")
    centre = len(u) - 1
    np.testing.assert_allclose(surf.gradients[centre], [1 + 3 - 0.5, -2 - 0.5 + 2], atol=1e-8)
    np.testing.assert_allclose(shuffled.gradients[np.argsort(order)], surf.gradients, atol=1e-9)
    np.testing.assert_allclose(surf(0.5, 0.5), quadratic[centre], atol=1e-12)


@pytest.mark.parametrize("estimator", ["lsq", "renka", "cubic"])
@pytest.mark.parametrize("aspect", [1e-1, 1e-2, 1e-3])
def test_a_strip_of_sites_keeps_its_quadratic_precision(estimator, aspect):
    """A strip 100 or 1000 times longer than wide makes every local fit's rcond small without
    any near-dependency: the fits are judged in whitened coordinates, so they stay exact (a
    plain threshold on rcond dropped them to planes, errors of 0.1)."""
    x, y = engine.datasets.halton(40)
    quadratic = lambda u, v: u * u + 3 * u * v + v * v  # noqa: E731
    surf = engine.reconstruct(x, aspect * y, quadratic(x, y), estimator=estimator)
    px, py = np.random.default_rng(0).random((2, 100)) * 0.8 + 0.1
    values = surf(px, aspect * py)
    inside = np.isfinite(values)
    assert inside.sum() > 50
    np.testing.assert_allclose(values[inside], quadratic(px, py)[inside], atol=1e-9)


@pytest.mark.parametrize("estimator", ["lsq", "renka", "cubic", "rbf"])
@pytest.mark.parametrize("jitter", [1e-3, 1e-2])
def test_sites_near_a_circle_stay_exact_on_a_quadratic(estimator, jitter):
    """The slope-uncertainty bound (``SPREAD_LIMIT``) measures the fit's misfit: on a quadratic
    that is rounding, so sites 1e-3 or 1e-2 off one circle, whose quadratic fits pass
    ``WEAK_RCOND``, keep them, and their gradients are exact."""
    u, v, _ = ring(7, 50, jitter)
    surf = engine.reconstruct(u, v, 1 + u - 2 * v + 3 * u * u - u * v + 2 * v * v, estimator=estimator)
    np.testing.assert_allclose(surf.gradients, np.column_stack([1 + 6 * u - v, -2 - u + 4 * v]), atol=1e-9)


def track(kind: str, seed: int, n: int, jitter: float):
    """Sites along a parabola-shaped or a thin elliptical track (a road's curve, a survey line
    round a field), offset across the track by ``jitter``; z as :func:`ring`'s."""
    rng = np.random.default_rng(seed)
    t = np.sort(rng.random(n))
    if kind == "parabola":
        u, v = t, (2 * t - 1) ** 2
    else:
        u, v = 0.5 + 0.5 * np.cos(2 * np.pi * t), 0.5 + 0.1 * np.sin(2 * np.pi * t)
    off = jitter * rng.standard_normal(n)
    u, v = u + 0.3 * off, v + off
    return u, v, np.sin(3 * u) + v * v


@pytest.mark.parametrize("estimator", ["renka", "cubic"])
@pytest.mark.parametrize(("kind", "jitter"), [("parabola", 0.0), ("parabola", 1e-3), ("ellipse", 0.0)])
def test_sites_along_a_curved_track_get_slopes_of_the_data_size(estimator, kind, jitter):
    """Regression: along a curved track the quadratic fits are refused (the conic through the
    sites), and the plane through a site's curved neighbourhood took its slope across the track
    from the along-track curvature over the track's sag: errors of 8-10 in the slopes (the data's
    are at most 3.6). The plane now keeps only the directions its own misfit leaves determined
    (``engine.derivatives._supported_plane``)."""
    worst = 0.0
    for seed in range(6):
        u, v, z = track(kind, seed, 50, jitter)
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            surf = engine.reconstruct(u, v, z, estimator=estimator)
        exact = np.column_stack([3 * np.cos(3 * u), 2 * v])
        worst = max(worst, float(np.abs(surf.gradients - exact).max()))
        np.testing.assert_allclose(surf(u, v), z, atol=1e-12)
    assert worst < 4.5


def hyperbola_arm(start: float, length: float, n: int, spacing: str):
    """Sites on y = 1/x for x in [start, start + length], evenly spaced or random."""
    if spacing == "even":
        x = np.linspace(start, start + length, n)
    else:
        x = start + length * np.sort(np.random.default_rng(n).random(n))
    return x, 1 / x


@settings(deadline=None, max_examples=40)
@given(start=st.floats(0.1, 5.0), length=st.floats(0.3, 10.0), n=st.integers(20, 80),
       spacing=st.sampled_from(["even", "random"]), estimator=st.sampled_from(["lsq", "renka", "cubic", "rbf"]))
# a nearly straight arm: slopes 86 where the data's are at most 2.5 (the arm's sag read as a slope)
@example(start=2.4247586250488715, length=0.508666704673785, n=58, spacing="even", estimator="cubic")
@example(start=2.4247586250488715, length=0.508666704673785, n=58, spacing="even", estimator="renka")
@example(start=2.4247586250488715, length=0.508666704673785, n=58, spacing="even", estimator="lsq")
@example(start=0.1, length=9.9, n=45, spacing="random", estimator="lsq")  # slopes 61, values 21 off
@example(start=0.05, length=19.95, n=60, spacing="even", estimator="rbf")  # slopes 101, values 300 off
def test_sites_on_a_hyperbola_get_slopes_of_the_data_size(start, length, n, spacing, estimator):
    """Regression: sites on y = 1/x (no jitter) lie on a conic, so the quadratic fits are
    refused, and the plane through a site's neighbours on a gently curved arm took the
    along-track curvature of z for a slope across the arm: slopes 34-86 where the data's are at
    most 2.5 or 3 (``engine.derivatives.STEEP_PLANE``); the local spline's linear tail the same
    (101 where they are at most 1.4)."""
    x, y = hyperbola_arm(start, length, n, spacing)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        surf = engine.reconstruct(x, y, np.sin(x) + np.cos(y), estimator=estimator)
    # |∇(sin x + cos y)| ≤ √2; a plane may take 8 × its neighbourhood's slope scale
    assert np.hypot(*surf.gradients.T).max() < 8 * np.sqrt(2)
    np.testing.assert_allclose(surf(x, y), np.sin(x) + np.cos(y), rtol=0, atol=1e-12)


@pytest.mark.parametrize("estimator", ["lsq", "renka", "cubic"])
def test_a_nearly_straight_hyperbola_arm_is_closer_than_scipy(estimator):
    """Between the sites (inside their hull, a thin crescent) the surface of the arm above was
    0.15-0.22 off (scipy's CloughTocher2DInterpolator 0.26, matplotlib's CubicTriInterpolator
    0.25): the steep cross-track slopes of the test above. Now 0.02-0.04."""
    from scipy.interpolate import CloughTocher2DInterpolator

    x, y = hyperbola_arm(2.4247586250488715, 0.508666704673785, 58, "even")
    f = lambda x, y: np.sin(3 * x) + y * y  # noqa: E731
    surf = engine.reconstruct(x, y, f(x, y), estimator=estimator)
    tri = np.asarray(surf.triangulation.triangles)
    w = np.random.default_rng(0).dirichlet([1, 1, 1], size=2000)
    k = np.random.default_rng(1).integers(0, len(tri), 2000)
    qx, qy = (w * x[tri[k]]).sum(axis=1), (w * y[tri[k]]).sum(axis=1)
    ours = np.abs(surf(qx, qy) - f(qx, qy)).max()
    scipy_error = np.abs(CloughTocher2DInterpolator(np.column_stack([x, y]), f(x, y))(qx, qy) - f(qx, qy)).max()
    assert ours < 0.25 * scipy_error


def test_a_plane_on_a_hyperbola_stays_exact():
    """The steep-plane rule leaves planes the data show alone: z = x + y on y = 1/x (0.1 to 10)."""
    x = np.geomspace(0.1, 10, 40)
    for estimator in ("lsq", "renka", "cubic"):
        surf = engine.reconstruct(x, 1 / x, x + 1 / x, estimator=estimator)
        np.testing.assert_allclose(surf.gradients, 1.0, atol=1e-9)


@settings(deadline=None, max_examples=10)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(200, 400), log_aspect=st.floats(3.0, 4.5),
       estimator=st.sampled_from(["auto", "renka", "cubic"]), transpose=st.booleans())
# x in 0..1e5 and y in 0..1 without rescale=True: 2.3 off (the range), scipy 9e-4
@example(seed=3, n=200, log_aspect=4.5, estimator="cubic", transpose=False)
@example(seed=3, n=200, log_aspect=4.5, estimator="renka", transpose=True)
def test_anisotropic_sites_keep_the_slope_across(seed, n, log_aspect, estimator, transpose):
    """Regression: sites with x in 0..3e4 and y in 0..1 (different units, no ``rescale=True``)
    have local neighbourhoods thousands of times longer than wide; their quadratic and cubic
    designs, small in rcond yet exact whitened, were taken as rank deficient (before the weighted
    fits' own ``WEIGHTED_RANK_RCOND``, 1e-7), and the planes left lost the slope across: 0.3-2.3 off on data of range 2.3, where
    scipy's CloughTocher2DInterpolator is 9e-4 off."""
    from scipy.interpolate import CloughTocher2DInterpolator

    rng = np.random.default_rng(seed)
    u, v = rng.random(n), rng.random(n)
    f = lambda u, v: np.sin(3 * u) + v  # noqa: E731
    aspect = 10.0**log_aspect
    x, y = (v, aspect * u) if transpose else (aspect * u, v)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        surf = engine.reconstruct(x, y, f(u, v), estimator=estimator)
    q = rng.random((2, 1000)) * 0.9 + 0.05
    qx, qy = (q[1], aspect * q[0]) if transpose else (aspect * q[0], q[1])
    ours = np.abs(surf(qx, qy) - f(q[0], q[1]))
    scipy_error = np.abs(CloughTocher2DInterpolator(np.column_stack([x, y]), f(u, v))(qx, qy) - f(q[0], q[1]))
    inside = np.isfinite(scipy_error)
    assert np.isfinite(ours[inside]).all()
    assert ours[inside].max() < 5 * scipy_error[inside].max() + 1e-9  # before: 100-2000 x


@pytest.mark.parametrize("length, n", [(0.5, 58), (0.3125, 20)])
def test_a_short_hyperbola_arm_keeps_the_local_splines_slopes_of_the_data_size(length, n):
    """The property above's draws that found a regression (.ci/lowest and CI, at random): the
    local spline's thin-neighbourhood path (SPLINE_THIN 1e-4) gave slopes of 37.5 and 40 at an
    end site (7.6 and 1.3 before it, and with SPLINE_THIN 1e-6)."""
    x, y = hyperbola_arm(0.125, length, n, "even")
    surf = engine.reconstruct(x, y, np.sin(x) + np.cos(y), estimator="rbf")
    assert np.hypot(*surf.gradients.T).max() < 8 * np.sqrt(2)
