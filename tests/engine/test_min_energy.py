"""The global minimum-energy estimator (engine.energy): the energy it assembles is the patches'
true bending energy, it is exact where the design claims, and the surface it feeds stays C1."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import engine
from stray_copies import sin_3x_plus_y2, with_stray_copy
from engine import bezier, energy
from engine.triangulation import triangulate

SCHEMES = ("bezier-c1", "clough-tocher")
BUILD = {"bezier-c1": bezier.build_bezier_c1, "clough-tocher": bezier.build_clough_tocher}
EVALUATE = {"bezier-c1": bezier.evaluate_bezier_c1, "clough-tocher": bezier.evaluate_clough_tocher}


def random_triangulation(n=40, seed=0):
    x, y = engine.datasets.uniform(n, seed=seed)
    return triangulate(x, y)


def quadratic(p, c):
    x, y = p[:, 0], p[:, 1]
    value = c[0] + c[1] * x + c[2] * y + c[3] * x * x + c[4] * x * y + c[5] * y * y
    gradient = np.column_stack([c[1] + 2 * c[3] * x + c[4] * y, c[2] + c[4] * x + 2 * c[5] * y])
    return value, gradient


def damped_area(tri):
    """Σ δ_t A_t: the area each triangle's energy is counted over (δ_t, sliver_damping, is 1
    but on needles and flat slivers)."""
    v = tri.unit_points[tri.triangles]
    return float((np.abs(bezier._doubled_area(v)) / 2 * energy.sliver_damping(tri)).sum())


@pytest.mark.parametrize("scheme", SCHEMES)
def test_patch_hessians_match_finite_differences_of_the_schemes_own_gradients(scheme):
    """The Hessians the energy integrates are those of the surface the scheme evaluates."""
    tri = random_triangulation(30, seed=1)
    rng = np.random.default_rng(2)
    z, g = rng.normal(size=tri.npoints), rng.normal(size=(tri.npoints, 2))
    net = BUILD[scheme](tri, z, g)
    local = np.array([[0.2, 0.3, 0.5], [0.6, 0.3, 0.1]])
    if scheme == "clough-tocher":
        hessian_at, _ = energy.clough_tocher_hessians(tri, local)
    else:
        hessian_at, _ = energy.bezier_c1_hessians(tri, points=local)
    hessians = hessian_at(net.ordinates)
    step = 1e-6
    for t in (0, 7, 19):
        vertices = tri.unit_points[tri.triangles[t]]
        for q in range(hessians.shape[1]):
            if scheme == "clough-tocher":  # point q lies in micro-triangle k = q // 2
                k, mu = q // len(local), local[q % len(local)]
                a, b = (k + 1) % 3, (k + 2) % 3
                lam = np.zeros(3)
                lam[a], lam[b], lam[k] = mu[0] + mu[2] / 3, mu[1] + mu[2] / 3, mu[2] / 3
            else:
                lam = local[q]
            point = lam @ vertices

            def gradient(p):
                bary = bezier.barycentric(p[None], vertices[None])
                return EVALUATE[scheme](net, tri, np.array([t]), bary)[1][0]

            dx = (gradient(point + [step, 0]) - gradient(point - [step, 0])) / (2 * step)
            dy = (gradient(point + [0, step]) - gradient(point - [0, step])) / (2 * step)
            np.testing.assert_allclose(hessians[t, q], [dx[0], dx[1], dy[1]], rtol=1e-5, atol=1e-5 * np.abs(dx).max())


@pytest.mark.parametrize("scheme", SCHEMES)
def test_energy_of_a_quadratic_is_its_constant_hessian_norm_times_the_area(scheme):
    tri = random_triangulation(35, seed=3)
    c = (0.3, -1.0, 2.0, 0.7, -1.1, 0.4)
    z, g = quadratic(tri.unit_points, c)
    assert energy.sliver_damping(tri).min() < 1  # a hull sliver: the damping is in play
    expected = damped_area(tri) * ((2 * c[3]) ** 2 + 2 * c[4] ** 2 + (2 * c[5]) ** 2)
    # rel 1e-7: g^T K g + 2 b^T g + c cancels a few digits on thin triangles
    assert energy.energy_system(tri, z, scheme)(g) == pytest.approx(expected, rel=1e-7)


def test_clough_tocher_energy_is_exact_and_goodman_said_quadrature_has_converged():
    """CT: the midpoint rule is exact for its piecewise-linear Hessians, so a finer rule gives the
    same energy; GS: the composite rule converges (from below) to the energy, the default one
    within 30 % of an 8x finer one (module docstring: 15-25 % measured)."""
    tri = random_triangulation(30, seed=4)
    rng = np.random.default_rng(5)
    z, g = rng.normal(size=tri.npoints), rng.normal(size=(tri.npoints, 2))
    net = bezier.build_clough_tocher(tri, z, g)
    w3 = np.array([1.0, 2.0, 1.0])

    def integral(hessian_at, weights, ordinates):
        h = hessian_at(ordinates)
        return float(np.einsum("tq,tqh,h->", weights, h * h, w3))

    exact = integral(*energy.clough_tocher_hessians(tri), net.ordinates)
    fine_points, _ = energy._composite_rule(6)
    assert integral(*energy.clough_tocher_hessians(tri, fine_points), net.ordinates) == pytest.approx(exact, rel=1e-10)
    rule, weights = energy.clough_tocher_hessians(tri)  # the assembled energy is the damped one
    damped = integral(rule, weights * energy.sliver_damping(tri)[:, None], net.ordinates)
    assert energy.energy_system(tri, z, "clough-tocher")(g) == pytest.approx(damped, rel=1e-10)
    gs = bezier.build_bezier_c1(tri, z, g).ordinates
    coarse = integral(*energy.bezier_c1_hessians(tri), gs)
    middle = integral(*energy.bezier_c1_hessians(tri, subdivisions=2 * energy.GS_SUBDIVISIONS), gs)
    fine = integral(*energy.bezier_c1_hessians(tri, subdivisions=8 * energy.GS_SUBDIVISIONS), gs)
    assert 0.7 * fine < coarse < middle < fine


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), n=st.integers(8, 60), plane=st.tuples(*[st.floats(-5, 5)] * 3),
       scheme=st.sampled_from(SCHEMES),
       blend_reference=st.sampled_from([(0.0, None), (0.05, "cubic"), (1.0, "multiquadric"), (0.0, "cubic")]))
def test_exact_on_linear_data(seed, n, plane, scheme, blend_reference):
    blend, reference = blend_reference
    tri = random_triangulation(n, seed)
    p = tri.unit_points
    z = plane[0] + plane[1] * p[:, 0] + plane[2] * p[:, 1]
    g, _ = energy.estimate_min_energy(tri, z, scheme=scheme, blend=blend, reference=reference)
    scale = 1 + max(abs(v) for v in plane)
    np.testing.assert_allclose(g, np.broadcast_to(plane[1:], g.shape), atol=1e-9 * scale)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), n=st.integers(12, 60), c=st.tuples(*[st.floats(-3, 3)] * 6),
       scheme=st.sampled_from(SCHEMES), blend=st.sampled_from([0.01, 0.3, 3.0]),
       reference=st.sampled_from(["cubic", "multiquadric"]))
# slivers on the hull: the unscaled sparse LU lost five digits here (3.8e-6), engine.energy.solve_spd
@example(seed=382, n=55, c=(0, 0, 0, 0, 1.5, 0), scheme="bezier-c1", blend=0.01, reference="cubic")
def test_blended_estimate_is_exact_on_quadratics(seed, n, c, scheme, blend, reference):
    """The claim of the module docstring: a quadratic-exact reference gives a quadratic-exact
    minimiser, for every λ > 0."""
    tri = random_triangulation(n, seed)
    z, exact = quadratic(tri.unit_points, c)
    g, _ = energy.estimate_min_energy(tri, z, scheme=scheme, blend=blend, reference=reference)
    np.testing.assert_allclose(g, exact, atol=1e-6 * (1 + max(map(abs, c))))


def test_pure_energy_is_not_exact_on_quadratics():
    """Why the blend subtracts the reference curvature: without it, the boundary terms pull the
    minimiser away from a quadratic's gradients."""
    tri = random_triangulation(40, seed=6)
    z, exact = quadratic(tri.unit_points, (0, 0, 0, 1.0, 0.5, -0.7))
    g, _ = energy.estimate_min_energy(tri, z, blend=0.0, reference=None)
    assert np.abs(g - exact).max() > 1e-2


@pytest.mark.parametrize("scheme", SCHEMES)
def test_pure_minimum_has_lower_energy_than_the_local_fits(scheme):
    tri = random_triangulation(50, seed=7)
    z = np.random.default_rng(8).normal(size=tri.npoints)
    system = energy.energy_system(tri, z, scheme)
    g, _ = energy.estimate_min_energy(tri, z, scheme=scheme, blend=0.0, reference=None)
    for name in ("cubic", "multiquadric", "renka"):
        local, _ = engine.estimators()[name].estimate(tri, z)
        assert system(g) < 0.99 * system(local)
    rng = np.random.default_rng(9)  # and it is the minimum: any perturbation raises the energy
    for _ in range(5):
        assert system(g + 1e-3 * rng.normal(size=g.shape)) > system(g)


def test_reconstruction_interpolates_and_stays_c1_across_edges():
    x, y = engine.datasets.halton(60, seed=3)
    f = engine.functions()["franke"]
    surf = engine.reconstruct(x, y, f(x, y), estimator="min-energy")
    np.testing.assert_allclose(surf(x, y), f(x, y), atol=1e-12)
    tri = surf.triangulation
    net = bezier.build_bezier_c1(tri, surf.z, energy.estimate_min_energy(tri, surf.z)[0])
    t, i = np.nonzero(tri.neighbors >= 0)  # interior edges: triangle t, opposite vertex i
    other = tri.neighbors[t, i]
    a, b = tri.triangles[t, (i + 1) % 3], tri.triangles[t, (i + 2) % 3]
    p = tri.unit_points
    gradients = []
    for s in (0.25, 0.5, 0.8):
        point = (1 - s) * p[a] + s * p[b]
        for simplex in (t, other):
            bary = bezier.barycentric(point, p[tri.triangles[simplex]])
            gradients.append(bezier.evaluate_bezier_c1(net, tri, simplex, bary)[1])
    gradients = np.array(gradients).reshape(3, 2, -1, 2)
    scale = np.abs(gradients).max()
    assert np.abs(gradients[:, 0] - gradients[:, 1]).max() < 1e-9 * scale


def test_invariant_under_scaling_of_coordinates_and_values():
    x, y = engine.datasets.uniform(45, seed=11)
    f = engine.functions()["cliff"]
    base = engine.reconstruct(x, y, f(x, y), estimator="min-energy")
    scaled = engine.reconstruct(1000 * x + 5e5, 1000 * y - 3e4, 7 * f(x, y), estimator="min-energy")
    qx, qy = engine.datasets.halton(200, seed=1)
    inside = np.isfinite(base(qx, qy))
    np.testing.assert_allclose(scaled(1000 * qx + 5e5, 1000 * qy - 3e4)[inside], 7 * base(qx, qy)[inside],
                               rtol=1e-7, atol=1e-7)


def test_bad_parameters_are_named():
    tri = random_triangulation(10)
    with pytest.raises(ValueError, match="scheme"):
        energy.estimate_min_energy(tri, np.zeros(10), scheme="bezier")
    with pytest.raises(ValueError, match="reference"):
        energy.estimate_min_energy(tri, np.zeros(10), reference="lsq")
    with pytest.raises(ValueError, match="blend"):
        energy.estimate_min_energy(tri, np.zeros(10), blend=-1.0)
    with pytest.raises(ValueError, match="needs a reference"):
        energy.estimate_min_energy(tri, np.zeros(10), blend=0.5, reference=None)


def test_colouring_separates_the_vertices_of_every_triangle():
    tri = random_triangulation(300, seed=12)
    colour = energy.colour_sites(tri)[tri.triangles]
    assert np.all((colour[:, 0] != colour[:, 1]) & (colour[:, 1] != colour[:, 2]) & (colour[:, 0] != colour[:, 2]))
    assert colour.max() < 8


@pytest.mark.parametrize("scheme", SCHEMES)
def test_reference_curvature_can_be_applied_after_assembly(scheme):
    """EnergySystem.linear_for(h) is the linear term an assembly with hessians=h gives."""
    tri = random_triangulation(30, seed=13)
    rng = np.random.default_rng(14)
    z, h = rng.normal(size=tri.npoints), rng.normal(size=(tri.npoints, 3))
    plain = energy.energy_system(tri, z, scheme)
    direct = energy.energy_system(tri, z, scheme, hessians=h)
    np.testing.assert_allclose(plain.linear_for(h), direct.linear, rtol=1e-10, atol=1e-10 * np.abs(direct.linear).max())


def _grid_error(x, y, f, estimator="min-energy"):
    g = np.linspace(0, 1, 41)
    gx, gy = (a.ravel() for a in np.meshgrid(g, g))
    values = engine.reconstruct(x, y, f(x, y), estimator=estimator)(gx, gy)
    inside = np.isfinite(values)
    return float(np.abs(values[inside] - f(gx, gy)[inside]).max())


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), n=st.integers(20, 70), k=st.integers(0, 69),
       exponent=st.floats(-8.5, -4), angle=st.floats(0, 2 * np.pi))
@example(seed=0, n=40, k=7, exponent=-8, angle=1.0)  # 1.3e3 × the error without the extra site, before
def test_a_near_duplicate_site_does_not_spoil_the_surface(seed, n, k, exponent, angle):
    """A site 3e-9 … 1e-4 from another leaves the surface about as accurate as
    without it. Before the needles beside such a pair were damped (energy.sliver_damping), their
    energy, 1e19 × a fat triangle's, was bought with the gradients at their far vertices: errors
    of 100–1000 on sin 3x + y² where the surface without the pair is within 0.03."""
    x, y, near_x, near_y = with_stray_copy(seed, n, k, exponent, angle)
    f = sin_3x_plus_y2
    assert _grid_error(near_x, near_y, f) <= 10 * _grid_error(x, y, f)
