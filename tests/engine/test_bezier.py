"""The patch mathematics of engine.bezier: barycentrics, Bernstein cubics and the three schemes.

Every scheme is checked for: interpolation of the vertex data, exact reproduction of quadratics
(and *not* of cubics, so that check can fail), its continuity across edges, gradients against
finite differences of its own values, and (Clough–Tocher) agreement with scipy.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.interpolate

from engine import bezier
from engine.triangulation import triangulate

SCHEMES = {
    "bezier": (bezier.build_bezier, bezier.evaluate_bezier),
    "bezier-c1": (bezier.build_bezier_c1, bezier.evaluate_bezier_c1),
    "clough-tocher": (bezier.build_clough_tocher, bezier.evaluate_clough_tocher),
}
C1_SCHEMES = ["bezier-c1", "clough-tocher"]


# ---- data ----------------------------------------------------------------------------------


def bumps(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A Franke-like sum of Gaussian bumps (in unit coordinates) and its exact gradient."""
    centres = np.array([[-0.2, -0.25], [0.25, -0.05], [-0.05, 0.25]])
    widths = np.array([0.08, 0.05, 0.03])
    heights = np.array([0.75, 0.5, -0.3])
    d = p[:, None, :] - centres[None]  # (n, 3, 2)
    e = heights * np.exp(-(d**2).sum(axis=2) / widths)  # (n, 3)
    value = e.sum(axis=1)
    gradient = np.einsum("nk,nkd->nd", e * (-2 / widths), d)
    return value, gradient


def random_polynomial(rng: np.random.Generator, degree: int):
    """A random bivariate polynomial of the given total degree and its exact gradient."""
    powers = [(i, d - i) for d in range(degree + 1) for i in range(d + 1)]
    coefficients = rng.normal(size=len(powers))

    def f(p):
        x, y = p[:, 0], p[:, 1]
        value = sum(c * x**i * y**j for c, (i, j) in zip(coefficients, powers))
        gx = sum(c * i * x ** max(i - 1, 0) * y**j for c, (i, j) in zip(coefficients, powers))
        gy = sum(c * j * x**i * y ** max(j - 1, 0) for c, (i, j) in zip(coefficients, powers))
        return value, np.stack([gx, gy], axis=1)

    return f


@pytest.fixture(scope="module")
def tri():
    rng = np.random.default_rng(20240611)
    x, y = rng.random(60), rng.random(60)
    return triangulate(x, y)


def random_queries(tri, rng, m=500, margin=0.0):
    """Random (simplex, bary, unit points) inside triangles; with ``margin`` every barycentric
    coordinate is ≥ margin and the smallest is ≥ margin below the others (so the point is
    inside one Clough–Tocher micro-triangle, away from its split edges)."""
    bary = rng.dirichlet([1.0, 1.0, 1.0], size=8 * m)
    ordered = np.sort(bary, axis=1)
    keep = (ordered[:, 0] >= margin) & (ordered[:, 1] - ordered[:, 0] >= margin)
    bary = bary[keep][:m]
    simplex = rng.integers(0, tri.ntriangles, size=len(bary))
    vertices = tri.unit_points[tri.triangles[simplex]]
    return simplex, bary, np.einsum("ma,mad->md", bary, vertices)


def evaluate(name, tri, f, simplex, bary):
    build, evaluate_net = SCHEMES[name]
    z, g = f(tri.unit_points)
    return evaluate_net(build(tri, z, g), tri, simplex, bary)


# ---- barycentric coordinates and Bernstein cubics -------------------------------------------


def test_barycentric_solves_the_papers_linear_system():
    rng = np.random.default_rng(0)
    vertices = rng.normal(size=(200, 3, 2))
    points = rng.normal(size=(200, 2))
    lam = bezier.barycentric(points, vertices)
    matrix = np.concatenate([np.ones((200, 1, 3)), vertices.transpose(0, 2, 1)], axis=1)  # Eq. 11
    rhs = np.concatenate([np.ones((200, 1)), points], axis=1)
    np.testing.assert_allclose(lam, np.linalg.solve(matrix, rhs[..., None])[..., 0], atol=1e-9)
    np.testing.assert_allclose(np.einsum("ma,mad->md", lam, vertices), points, atol=1e-12)


def test_barycentric_gradients_are_the_slopes_of_the_coordinates():
    rng = np.random.default_rng(1)
    vertices = rng.normal(size=(50, 3, 2))
    points = rng.normal(size=(50, 2))
    grad = bezier.barycentric_gradients(vertices)
    for axis in range(2):
        step = np.zeros(2)
        step[axis] = 1.0  # coordinates are affine: a unit difference is the derivative
        slope = bezier.barycentric(points + step, vertices) - bezier.barycentric(points, vertices)
        np.testing.assert_allclose(grad[:, :, axis], slope, atol=1e-8)
    np.testing.assert_allclose(grad.sum(axis=1), 0.0, atol=1e-12)


def test_de_casteljau_matches_the_bernstein_basis_and_its_derivatives():
    rng = np.random.default_rng(2)
    ordinates = rng.normal(size=(100, 10))
    lam = rng.dirichlet([1, 1, 1], size=100)
    values, partials = bezier.evaluate_cubic(ordinates, lam)
    basis = bezier.cubic_bernstein_basis(lam)
    np.testing.assert_allclose(basis.sum(axis=1), 1.0, rtol=1e-14)
    np.testing.assert_allclose(values, (basis * ordinates).sum(axis=1), rtol=1e-12, atol=1e-13)
    h = 1e-6
    for a in range(3):  # partials of the homogeneous form, by central differences
        step = np.zeros(3)
        step[a] = h
        plus = (bezier.cubic_bernstein_basis(lam + step) * ordinates).sum(axis=1)
        minus = (bezier.cubic_bernstein_basis(lam - step) * ordinates).sum(axis=1)
        np.testing.assert_allclose(partials[:, a], (plus - minus) / (2 * h), atol=1e-7)


def test_quadratic_precision_interior_is_the_degree_raised_quadratic():
    rng = np.random.default_rng(3)
    quadratic = rng.normal(size=(20, 6))  # ordinates a_beta, |beta| = 2
    raised = np.zeros((20, 10))
    for column, index in enumerate(bezier.CUBIC_INDICES):  # b_alpha = sum_a alpha_a/3 a_{alpha-e_a}
        for a in range(3):
            if index[a]:
                lower = tuple(i - (b == a) for b, i in enumerate(index))
                raised[:, column] += index[a] / 3 * quadratic[:, bezier.QUADRATIC_INDICES.index(lower)]
    lam = rng.dirichlet([1, 1, 1], size=20)
    quadratic_basis = np.stack(
        [(1 if max(i) == 2 else 2) * np.prod(lam**i, axis=1) for i in map(np.array, bezier.QUADRATIC_INDICES)],
        axis=1,
    )  # 2!/(i!j!k!) lambda^beta
    values, _ = bezier.evaluate_cubic(raised, lam)
    np.testing.assert_allclose(values, (quadratic_basis * quadratic).sum(axis=1), atol=1e-13)
    np.testing.assert_allclose(bezier.quadratic_precision_interior(raised), raised[:, 9], atol=1e-14)


# ---- every scheme ---------------------------------------------------------------------------


@pytest.mark.parametrize("name", SCHEMES)
def test_interpolates_values_and_gradients_at_the_vertices(name, tri):
    rng = np.random.default_rng(4)
    z = bumps(tri.unit_points)[0]
    g = rng.normal(size=(tri.npoints, 2))  # any gradients: interpolation must not depend on them
    build, evaluate_net = SCHEMES[name]
    simplex = np.repeat(np.arange(tri.ntriangles), 3)
    bary = np.tile(np.eye(3), (tri.ntriangles, 1))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no 0/0 at the vertices (the Goodman-Said weights vanish there)
        net = build(tri, z, g)  # nor on the hull (Clough-Tocher has no neighbour there)
        values, gradients = evaluate_net(net, tri, simplex, bary)
    sites = tri.triangles.reshape(-1)
    np.testing.assert_allclose(values, z[sites], rtol=0, atol=1e-13)
    np.testing.assert_allclose(gradients, g[sites], rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", SCHEMES)
def test_reproduces_quadratics_exactly(name, tri):
    rng = np.random.default_rng(5)
    q = random_polynomial(rng, 2)
    simplex, bary, points = random_queries(tri, rng)
    values, gradients = evaluate(name, tri, q, simplex, bary)
    expected, expected_gradient = q(points)
    np.testing.assert_allclose(values, expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(gradients, expected_gradient, rtol=0, atol=1e-10)


@pytest.mark.parametrize("name", SCHEMES)
def test_does_not_reproduce_cubics(name, tri):
    rng = np.random.default_rng(6)
    cubic = random_polynomial(rng, 3)
    simplex, bary, points = random_queries(tri, rng)
    values, _ = evaluate(name, tri, cubic, simplex, bary)
    assert np.abs(values - cubic(points)[0]).max() > 1e-6


@pytest.mark.parametrize("name", SCHEMES)
def test_gradient_matches_finite_differences_of_values(name, tri):
    rng = np.random.default_rng(7)
    build, evaluate_net = SCHEMES[name]
    net = build(tri, *bumps(tri.unit_points))
    gradients, finite = gradients_and_central_differences(net, evaluate_net, tri, rng)
    np.testing.assert_allclose(gradients, finite, rtol=0, atol=1e-6 * np.abs(gradients).max())


def gradients_and_central_differences(net, evaluate_net, tri, rng, h=1e-6):
    """A net's exact gradients at 300 random inner points and central differences of its values
    there (step ``h``, staying in the same triangle)."""
    simplex, bary, points = random_queries(tri, rng, m=300, margin=0.01)
    _, gradients = evaluate_net(net, tri, simplex, bary)
    vertices = tri.unit_points[tri.triangles[simplex]]
    finite = np.empty_like(gradients)
    for axis in range(2):
        step = np.zeros(2)
        step[axis] = h
        plus = evaluate_net(net, tri, simplex, bezier.barycentric(points + step, vertices))[0]
        minus = evaluate_net(net, tri, simplex, bezier.barycentric(points - step, vertices))[0]
        finite[:, axis] = (plus - minus) / (2 * h)
    return gradients, finite


def edge_samples(tri, s=(0.1, 0.3, 0.5, 0.77, 0.9)):
    """Points along every interior edge, as (simplex, bary) in each of its two triangles."""
    t, i, u, j = tri.interior_edges.T
    s = np.asarray(s)
    nt, ns = len(t), len(s)
    bary_t = np.zeros((nt, ns, 3))
    rows = np.arange(nt)[:, None]
    bary_t[rows, :, ((i + 1) % 3)[:, None]] = s
    bary_t[rows, :, ((i + 2) % 3)[:, None]] = 1 - s
    # The same points in triangle u: each vertex of u takes t's coordinate of that vertex (0 at j).
    same = tri.triangles[u][:, :, None] == tri.triangles[t][:, None, :]  # (nt, 3 of u, 3 of t)
    bary_u = np.einsum("eur,esr->esu", same.astype(float), bary_t)
    assert np.all(bary_u[np.arange(nt), :, j] == 0)
    return np.repeat(t, ns), bary_t.reshape(-1, 3), np.repeat(u, ns), bary_u.reshape(-1, 3)


@pytest.mark.parametrize("name", SCHEMES)
def test_continuity_across_interior_edges(name, tri):
    build, evaluate_net = SCHEMES[name]
    net = build(tri, *bumps(tri.unit_points))
    t, bary_t, u, bary_u = edge_samples(tri)
    value_t, grad_t = evaluate_net(net, tri, t, bary_t)
    value_u, grad_u = evaluate_net(net, tri, u, bary_u)
    np.testing.assert_allclose(value_t, value_u, rtol=0, atol=1e-13)  # every scheme is C0
    jump = np.abs(grad_t - grad_u).max() / np.abs(grad_t).max()
    if name in C1_SCHEMES:
        assert jump < 1e-9
    else:
        assert jump > 1e-3  # the paper's single cubic is only C0


@pytest.mark.parametrize("name", C1_SCHEMES)
def test_points_located_just_outside_continue_the_patch_smoothly(name, tri):
    """A locator's tolerance can hand over a point just across an edge: a C1 scheme's patch
    continued there must match the neighbour's value to second order in the distance."""
    build, evaluate_net = SCHEMES[name]
    net = build(tri, *bumps(tri.unit_points))
    t, bary_t, u, _ = edge_samples(tri)
    i = np.repeat(tri.interior_edges[:, 1], len(bary_t) // len(tri.interior_edges))
    delta = 1e-6
    rows = np.arange(len(t))
    bary_t[rows, i] -= delta  # step out of t across the edge opposite vertex i
    bary_t[rows, (i + 1) % 3] += delta / 2
    bary_t[rows, (i + 2) % 3] += delta / 2
    points = np.einsum("ma,mad->md", bary_t, tri.unit_points[tri.triangles[t]])
    bary_u = bezier.barycentric(points, tri.unit_points[tri.triangles[u]])
    assert bary_u.min() >= 0  # the point really is inside the neighbour
    outside, _ = evaluate_net(net, tri, t, bary_t)
    inside, _ = evaluate_net(net, tri, u, bary_u)
    assert np.abs(outside - inside).max() < 1e-9


def test_clough_tocher_is_c1_across_its_split_edges(tri):
    net = bezier.build_clough_tocher(tri, *bumps(tri.unit_points))
    s = np.array([0.05, 0.3, 0.6, 0.95])  # position from the centroid to vertex a
    rows = []
    for a in range(3):  # the split edge V_a -> centroid, between micro-triangles a+1 and a+2
        bary = np.empty((len(s), 3))
        bary[:, a] = 1 / 3 + s * 2 / 3
        bary[:, (a + 1) % 3] = bary[:, (a + 2) % 3] = (1 - bary[:, a]) / 2
        rows.append((bary, (a + 1) % 3, (a + 2) % 3))
    for bary, one, other in rows:
        simplex = np.repeat(np.arange(tri.ntriangles), len(s))
        bary = np.tile(bary, (tri.ntriangles, 1))
        v1, g1 = bezier.evaluate_clough_tocher(net, tri, simplex, bary, micro=np.full(len(simplex), one))
        v2, g2 = bezier.evaluate_clough_tocher(net, tri, simplex, bary, micro=np.full(len(simplex), other))
        np.testing.assert_allclose(v1, v2, rtol=0, atol=1e-13)
        assert np.abs(g1 - g2).max() < 1e-9 * np.abs(g1).max()
    # and the two micro-triangles are genuinely different polynomials
    simplex, bary, _ = random_queries(tri, np.random.default_rng(8), m=200, margin=0.05)
    k = np.argmin(bary, axis=1)
    inside = bezier.evaluate_clough_tocher(net, tri, simplex, bary)[0]
    other = bezier.evaluate_clough_tocher(net, tri, simplex, bary, micro=(k + 1) % 3)[0]
    assert np.abs(inside - other).max() > 1e-6


def test_clough_tocher_agrees_with_scipy():
    rng = np.random.default_rng(9)
    points = rng.random((80, 2)) * [3.0, 2.0] + [10.0, -5.0]  # user coordinates, not the unit box
    z = np.sin(points[:, 0]) * np.cos(2 * points[:, 1])
    ct = scipy.interpolate.CloughTocher2DInterpolator(points, z)
    tri = triangulate(points[:, 0], points[:, 1])
    assert {tuple(s) for s in np.sort(tri.triangles, axis=1)} == {
        tuple(s) for s in np.sort(ct.tri.simplices, axis=1)
    }
    gradients = tri.normalization.gradient_to_unit(ct.grad[:, 0, :])
    net = bezier.build_clough_tocher(tri, z, gradients)
    simplex, bary, unit = random_queries(tri, rng, m=2000)
    user = unit * tri.normalization.scale + tri.normalization.offset
    values, _ = bezier.evaluate_clough_tocher(net, tri, simplex, bary)
    expected = ct(user)
    assert np.all(np.isfinite(expected))
    np.testing.assert_allclose(values, expected, rtol=0, atol=1e-10 * np.abs(z).max())


def test_bezier_c1_tends_to_the_vertex_gradient_and_tolerates_rounding_outside():
    tri = triangulate(np.array([0.0, 1, 0, 1, 0.4]), np.array([0.0, 0, 1, 1, 0.6]))
    rng = np.random.default_rng(10)
    z, g = rng.normal(size=tri.npoints), rng.normal(size=(tri.npoints, 2))
    net = bezier.build_bezier_c1(tri, z, g)
    eps = np.array([1e-6, 1e-9, 1e-12, 1e-17, 0.0])
    bary = np.stack([1 - 2 * eps, eps, eps], axis=1)
    outside = [  # outside by rounding; in the last, the weight sum vw + wu + uv is 1e-28 > 0
        [1.0, 1e-17, -1e-17],
        [1 + 1e-16, -1e-16, 0.0],
        [1.0, -1e-14, 1e-14 + 2e-28],
    ]
    bary = np.concatenate([bary, outside])
    simplex = np.zeros(len(bary), dtype=int)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        values, gradients = bezier.evaluate_bezier_c1(net, tri, simplex, bary)
    site = tri.triangles[0, 0]
    np.testing.assert_allclose(values, z[site], atol=1e-5)
    np.testing.assert_allclose(gradients, np.broadcast_to(g[site], gradients.shape), atol=1e-4)
    np.testing.assert_allclose(gradients[1:], np.broadcast_to(g[site], gradients[1:].shape), atol=1e-7)


@pytest.mark.parametrize("name", SCHEMES)
def test_builds_without_warnings_when_every_triangle_touches_the_hull(name):
    # A square and its centre: each triangle's own centroid is exactly (1/3, 1/3, 1/3), which
    # makes the centroid-direction formula 0/0 on hull edges if it is ever evaluated there.
    tri = triangulate(np.array([0.0, 1, 0, 1, 0.5]), np.array([0.0, 0, 1, 1, 0.5]))
    z, g = bumps(tri.unit_points)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        net = SCHEMES[name][0](tri, z, g)
    assert np.all(np.isfinite(net.ordinates))


@pytest.mark.parametrize("name", SCHEMES)
def test_evaluate_rejects_mismatched_inputs(name, tri):
    build, evaluate_net = SCHEMES[name]
    net = build(tri, *bumps(tri.unit_points))
    with pytest.raises(ValueError, match="bary"):
        evaluate_net(net, tri, np.array([0, 1]), np.ones((3, 3)) / 3)
    other_build = SCHEMES["bezier-c1" if name == "bezier" else "bezier"][0]
    with pytest.raises(ValueError, match="control net"):
        evaluate_net(other_build(tri, *bumps(tri.unit_points)), tri, np.array([0]), np.ones((1, 3)) / 3)
    with pytest.raises(ValueError, match="simplex indices"):
        evaluate_net(net, tri, np.array([-1]), np.ones((1, 3)) / 3)
    small = triangulate(np.array([0.0, 1, 0]), np.array([0.0, 0, 1]))
    with pytest.raises(ValueError, match="another triangulation"):
        evaluate_net(net, small, np.array([0]), np.ones((1, 3)) / 3)
    with pytest.raises(ValueError, match="gradients"):
        build(tri, np.zeros(tri.npoints), np.zeros((tri.npoints, 3)))


def test_empty_queries_give_empty_results(tri):
    for name, (build, evaluate_net) in SCHEMES.items():
        values, gradients = evaluate_net(
            build(tri, *bumps(tri.unit_points)), tri, np.zeros(0, dtype=int), np.zeros((0, 3))
        )
        assert values.shape == (0,) and gradients.shape == (0, 2), name


def test_plugin_registers_the_three_schemes_with_their_continuity():
    from engine.types import PatchScheme
    from plugins import schemes

    registered: list[PatchScheme] = []
    schemes.bezsurf_patch_schemes(register=registered.append)
    by_name = {s.name: s for s in registered}
    assert set(by_name) == set(SCHEMES)
    assert by_name["bezier"].continuity == 0
    assert by_name["bezier-c1"].continuity == 1 and by_name["clough-tocher"].continuity == 1
    for name, (build, evaluate_net) in SCHEMES.items():
        assert by_name[name].build is build and by_name[name].evaluate is evaluate_net
        assert by_name[name].label and by_name[name].description
