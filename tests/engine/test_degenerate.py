"""Accepted data give a correct surface, or a ValueError saying what is degenerate (issue 10, §2).

Nine kinds of point sets, at offsets to 1e9, extents 1e-12 to 1e150 and z scales 0 and 1e-300
to 1e300, through every built-in estimator and scheme: either the surface interpolates its data
(relative 1e-8) with finite gradients, or ``reconstruct`` raises a ``ValueError`` about the data;
never another exception, never a RuntimeWarning. z ≈ 1e±300 works because z is scaled by a
power of two inside (:func:`engine.surface.scaled_values`); ``check_scales`` refuses slopes
that cannot be represented (z 1e300 over an extent of 1e-12).

The suite runs hypothesis's default number of examples; ``--hypothesis-profile=fuzz``
(tests/conftest.py) runs 2000, the counts in benchmarks/RESULTS.md.
"""

from __future__ import annotations

import time
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, event, example, given, note, settings
from hypothesis import strategies as st

import engine

# the six-site draws warn that one quadratic decides them (engine.validation.FewSitesWarning):
# these properties check what is built, not what is said
pytestmark = pytest.mark.filterwarnings("ignore::engine.validation.FewSitesWarning")

KINDS = ("uniform", "near-collinear", "clustered", "duplicates", "near-duplicates", "lattice",
         "three", "line-plus-one", "circle")


def point_set(kind: str, rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit-square sites of one kind (the test maps them to an offset and an extent)."""
    if kind == "near-collinear":
        u = rng.random(n)
        return u, 0.3 * u + 1e-7 * rng.standard_normal(n)
    if kind == "clustered":  # two tight clusters far apart
        c = rng.integers(0, 2, n)
        return c + 1e-4 * rng.random(n), 0.5 * c + 1e-4 * rng.random(n)
    if kind in ("duplicates", "near-duplicates"):
        u, v = rng.random(n), rng.random(n)
        k = n // 3
        u[:k], v[:k] = u[n - k:] + (1e-12 if kind == "near-duplicates" else 0.0), v[n - k:]
        return u, v
    if kind == "lattice":  # cocircular quadruples everywhere
        m = max(2, int(np.sqrt(n)))
        g = np.arange(m) / (m - 1)
        gx, gy = np.meshgrid(g, g)
        return gx.ravel(), gy.ravel()
    if kind == "three":  # a needle triangle
        return np.array([0.0, 1.0, 0.5]), np.array([0.0, 0.0, 1e-7 * (1 + rng.random())])
    if kind == "line-plus-one":  # a fan of thin triangles over sites on a line
        u = np.append(rng.random(n - 1), 0.5)
        return u, np.append(0.2 * u[:-1], 0.3)
    if kind == "circle":
        t = 2 * np.pi * rng.random(n)
        return 0.5 + 0.5 * np.cos(t), 0.5 + 0.5 * np.sin(t)
    return rng.random(n), rng.random(n)


DATA_WORDS = ("collinear", "coincide", "duplicate", "apart", "same point", "at least", "span", "overflow",
              "condition", "singular", "rows", "flat")


ESTIMATORS = ("lsq", "renka", "cubic", "rbf", "multiquadric", "min-energy", "cv-select", "mq-projected", "auto")
SLOW_ESTIMATORS = ("cv-select",)


#: CPU seconds one example may take: most take milliseconds. Measured in CPU time, not on the
#: wall as hypothesis's deadline is, so a loaded machine (the suite beside other work on two
#: cores) does not fail it while a real slowdown of the engine still does
CPU_LIMIT = 15.0

GIVEN = dict(
    kind=st.sampled_from(KINDS),
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(3, 50),
    offset=st.sampled_from([0.0, 4.5e5, 5.2e6, 1e9]),
    log_extent=st.floats(-12, 150),
    z_scale=st.sampled_from([0.0, 1e-300, 1e-150, 1e-12, 1.0, 1e12, 1e150, 1e300]),
    estimator=st.sampled_from(ESTIMATORS),
    scheme=st.sampled_from(["bezier", "bezier-c1", "clough-tocher"]),
)


@settings(deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(**GIVEN)
# the fuzz profile found it: a plane over three sites 1e-7 off a line took its slope across the
# line from that offset (1e6 times the data's slopes, -inf at z = 1e300)
@example(kind="near-collinear", seed=0, n=3, offset=0.0, log_extent=-2.0, z_scale=1e300, estimator="lsq",
         scheme="bezier")
# two clusters a few dozen doubles across at 1e9: 81 of 82 triangles taken for flat ones (the
# hull tolerance, 6e-5 of the extent, as wide as a cluster), dropped or flipped: site 16 missed
# its value by 6e-5
@example(kind="clustered", seed=7, n=48, offset=1e9, log_extent=-1.1541792985456367, z_scale=1.0, estimator="lsq",
         scheme="bezier")
@example(kind="near-collinear", seed=0, n=3, offset=0.0, log_extent=-2.0, z_scale=1e300, estimator="rbf",
         scheme="bezier")
@example(kind="near-collinear", seed=0, n=3, offset=0.0, log_extent=-2.0, z_scale=1e300, estimator="multiquadric",
         scheme="bezier")
def test_every_estimator_and_scheme_builds_a_correct_surface_or_says_why_not(
        kind, seed, n, offset, log_extent, z_scale, estimator, scheme):
    check_correct_or_refused(kind, seed, n, offset, log_extent, z_scale, estimator, scheme, "qhull")


@settings(deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(**GIVEN)
# Triangle's flat triangles over sites on a line were kept (only Qhull's were repaired): every
# scheme divided by their zero area, a RuntimeWarning reported as a plugin error
@example(kind="line-plus-one", seed=581148776, n=46, offset=0.0, log_extent=72.60384113146834, z_scale=0.0,
         estimator="cubic", scheme="bezier")
@example(kind="line-plus-one", seed=476843097, n=31, offset=0.0, log_extent=73.51306808304444, z_scale=1e300,
         estimator="renka", scheme="bezier-c1")
@example(kind="clustered", seed=59, n=40, offset=1e9, log_extent=-1.260900747701747, z_scale=1.0, estimator="lsq",
         scheme="bezier")  # the clusters' triangles taken for flat ones, as with Qhull: 5.8e-5 off
def test_the_triangle_backend_builds_a_correct_surface_or_says_why_not(
        kind, seed, n, offset, log_extent, z_scale, estimator, scheme):
    pytest.importorskip("triangle")
    check_correct_or_refused(kind, seed, n, offset, log_extent, z_scale, estimator, scheme, "triangle")


def check_correct_or_refused(kind, seed, n, offset, log_extent, z_scale, estimator, scheme, triangulator):
    """The surface interpolates its data with finite gradients, or a ValueError about the data."""
    if estimator not in engine.estimators() or scheme not in engine.schemes():
        pytest.skip(f"{estimator}/{scheme} not registered here")
    if estimator in SLOW_ESTIMATORS:
        n = min(n, 25)  # cross-validation of whole surfaces: keep the example within CPU_LIMIT
    start = time.process_time()
    rng = np.random.default_rng(seed)
    u, v = point_set(kind, rng, n)
    extent = 10.0**log_extent
    x, y = offset + extent * u, offset + extent * v
    z = z_scale * (np.sin(3 * u) + v)
    note(f"{kind}: n={len(u)} offset={offset:g} extent={extent:g} z_scale={z_scale:g} {estimator}/{scheme}")
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        warnings.simplefilter("ignore", engine.validation.DuplicateSitesWarning)
        try:
            surf = engine.reconstruct(x, y, z, estimator=estimator, scheme=scheme, triangulator=triangulator)
        except ValueError as exc:
            assert any(word in str(exc) for word in DATA_WORDS), f"not about the data: {exc}"
            assert "plugin 'plugins" not in str(exc), f"a built-in blamed as a plugin: {exc}"
            event(f"ValueError: {next(word for word in DATA_WORDS if word in str(exc))}")  # the counts in RESULTS.md
            assert_within_cpu_limit(start, len(u))
            return
        values = surf(surf.x, surf.y)
        gx, gy = surf.gradient(surf.x, surf.y)
    assert_within_cpu_limit(start, len(u))
    data = np.asarray(surf.z)
    assert np.isfinite(values).all(), f"{int(np.sum(~np.isfinite(values)))} sites evaluate to NaN"
    assert np.isfinite(gx).all() and np.isfinite(gy).all(), "non-finite gradients at the sites"
    scale = max(float(np.abs(data).max()), np.finfo(float).tiny)
    assert np.abs(values - data).max() <= 1e-8 * scale, "the surface misses its data"
    event("correct surface")


def assert_within_cpu_limit(start: float, n: int) -> None:
    cpu = time.process_time() - start
    assert cpu < CPU_LIMIT, f"{cpu:.1f} s of CPU for {n} sites (limit {CPU_LIMIT:g} s)"


def test_subnormal_coordinates_are_refused_with_the_reason():
    """Regression: x = [0, 0, 4.94e-318] gave multiquadric gradients of ±inf."""
    with pytest.raises(ValueError, match="below the smallest normal double"):
        engine.reconstruct([0.0, 0.0, 4.94e-318], [0.0, 4.94e-318, 0.0], [1.0, 2.0, 3.0], estimator="multiquadric")


def test_slopes_beyond_the_float_range_are_refused():
    with pytest.raises(ValueError, match="overflow floating point"):
        engine.reconstruct([0.0, 1e-10, 0.0], [0.0, 0.0, 1e-10], [0.0, 1e300, -1e300])


def test_sites_on_a_line_at_the_hull_evaluate_at_their_own_values():
    """Regression: sites on a line (one apex) at a 1e9 offset, extent 1e132: hull sites were
    lost by the walk (the lines of the tiny hull edges are tilted by rounding)."""
    rng = np.random.default_rng(12)
    n = int(rng.integers(3, 60))
    u = np.append(rng.random(n - 1), 0.5)
    v = np.append(0.2 * u[:-1], 0.3)
    extent = 10 ** rng.uniform(0, 140)
    x, y, z = 1e9 + extent * u, 1e9 + extent * v, np.sin(3 * u) + v
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        surf = engine.reconstruct(x, y, z, estimator="cubic", scheme="bezier-c1")
        np.testing.assert_allclose(surf(surf.x, surf.y), surf.z, rtol=1e-8, atol=1e-8)


@pytest.mark.parametrize("estimator", ESTIMATORS)
def test_three_sites_give_their_plane_with_every_estimator(estimator):
    """Regression (found by the property above once it ran every estimator): ``mq-projected`` on
    three sites divided by zero in its leave-one-out errors (no site of a plane through three
    can be left out), a RuntimeWarning reported as a plugin error."""
    x, y = np.array([0.1, 0.9, 0.4]), np.array([0.2, 0.3, 0.8])
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        surf = engine.reconstruct(x, y, 2 * x - 3 * y + 1, estimator=estimator)
        q = np.array([[0.4, 0.4], [0.3, 0.3], [0.5, 0.5]])
        np.testing.assert_allclose(surf(q), 2 * q[:, 0] - 3 * q[:, 1] + 1, rtol=0, atol=1e-12)


@pytest.mark.parametrize("estimator", ["lsq", "renka", "cubic"])
def test_sites_on_a_line_get_slopes_the_data_support(estimator):
    """Regression (found by the property above with z ≈ 1e300): sites on a line whose nearest
    neighbours are all on that line got a plane fit whose slope across the line was
    dz / rounding, ~1e8 times the data's slopes, inf for z ≈ 1e300. Now the undetermined part
    is 0 and every gradient is of the data's size."""
    rng = np.random.default_rng(0)
    u, v = point_set("line-plus-one", rng, 11)
    for z_scale in (1.0, 1e300):
        z = z_scale * (np.sin(3 * u) + v)
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            surf = engine.reconstruct(4.5e5 + u, 4.5e5 + v, z, estimator=estimator)
        assert np.abs(surf.gradients).max() < 10 * z_scale  # the data's slopes are about 3
        np.testing.assert_allclose(surf(surf.x, surf.y), z, rtol=1e-12, atol=0)


def test_near_collinear_sites_at_1e9_are_interpolated():
    """Regression (found by .ci/lowest at random; it passed on a4fd68d): 23 sites 1e-7 (relative)
    off a line at an offset of 1e9, about 8 doubles across. The flat-triangle repair drops hull
    triangles of rounding height, so the mesh is no longer convex; the walk to site 10 met the
    boundary at such a notch and snapped the site to the notch's edge 1e-8 away, where the thin
    triangles' patches are 2e-3 of the data's range off (sites 10 and 12, every estimator and
    scheme). Points inside the hull lines are now searched for among the triangles at their
    nearest sites before any is snapped."""
    rng = np.random.default_rng(0)
    u, v = point_set("near-collinear", rng, 23)
    x, y, z = 1e9 + 10 * u, 1e9 + 10 * v, np.sin(3 * u) + v
    surf = engine.reconstruct(x, y, z, estimator="lsq", scheme="bezier")
    assert np.abs(surf(surf.x, surf.y) - surf.z).max() <= 1e-8 * np.abs(surf.z).max()


@settings(deadline=None, max_examples=40, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31), n=st.integers(8, 90), offset=st.sampled_from([0.0, 4.5e5, 5.2e6]),
       log_extent=st.floats(-3, 2), angle=st.floats(0, np.pi),
       estimator=st.sampled_from(["lsq", "renka", "cubic", "rbf", "min-energy", "auto"]))
# found by a tiled = global fuzz: site 87's plane through six neighbours on the line took its slope
# across from their rounding (-1.3e6, -2.0e6 in unit coordinates): 196 on a grid node, data in [-0.86, -0.01]
@example(seed=112208, n=90, offset=4.5e5, log_extent=-2.5179723704269703, angle=2.373408115072896, estimator="renka")
@example(seed=112208, n=90, offset=0.0, log_extent=0.0, angle=2.373408115072896, estimator="lsq")  # 1.3e12
@example(seed=2, n=90, offset=4.5e5, log_extent=-1.0, angle=2.373408115072896, estimator="lsq")  # 1.0e5
def test_sites_on_a_line_and_one_apex_give_a_surface_of_the_data_size(seed, n, offset, log_extent, angle,
                                                                      estimator):
    """Sites on a line (a transect) plus one off it, turned by any angle: the line's sites are on
    it only to the rounding of their coordinates, and a fit over neighbours all on the line must
    not read a slope across it from that rounding. The surface between the line and the apex is
    then of the data's size (a cubic over the fan of triangles; the bound is generous)."""
    rng = np.random.default_rng(seed)
    u, v = point_set("line-plus-one", rng, n)
    c, s = np.cos(angle), np.sin(angle)
    u, v = c * u - s * v, s * u + c * v
    extent = 10.0**log_extent
    x, y, z = offset + extent * u, offset + extent * v, np.sin(3 * u) + v
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", engine.validation.FewSitesWarning)
        try:
            surf = engine.reconstruct(x, y, z, estimator=estimator)
        except ValueError as exc:
            assert any(word in str(exc) for word in DATA_WORDS), exc
            return
    xs, ys = np.linspace(x.min(), x.max(), 120), np.linspace(y.min(), y.max(), 120)
    grid = surf.grid(xs, ys)
    spread = float(np.ptp(z))
    assert np.nanmax(np.abs(grid - z.mean())) <= 5 * spread, f"the surface reaches {np.nanmax(np.abs(grid)):.3g}"
    assert np.abs(surf.gradients).max() * extent <= 1e3 * spread  # the data's slopes: a few × spread / extent


@pytest.mark.parametrize("estimator", ["auto", "min-energy", "mq-projected"])
def test_sites_on_a_line_1e_3_long_at_a_utm_offset_and_one_apex_give_a_surface_of_the_data_size(estimator):
    """Regression (the property above drew it at random in session 15, on main alike): 41 sites
    on a line 1e-3 long at an offset of 4.5e5, whose rounding is 1e-7 of the extent, plus one
    off it. They are on a conic (the line and a line through the apex) to rounding, and the
    multiquadric's quadratic tail, its singular-value ratio 7.7e-8 above _tail_columns' 1e-8,
    took a conic coefficient set by the rounding: slopes of 2.9e3 at the line's end and 1e3 at
    the apex where the data's are 3, the surface 144 off with the data in a range of 1.3 (auto
    and min-energy alike; the local estimators keep the plane along the line there). The tail
    is now linear below FLAT_ULPS x the coordinates' rounding as well: slopes 3.0 (min-energy
    3.2), the surface 0.69 off."""
    test_sites_on_a_line_and_one_apex_give_a_surface_of_the_data_size.hypothesis.inner_test(
        seed=454, n=42, offset=450000.0, log_extent=-3.0, angle=0.0, estimator=estimator)
