"""The default (``auto`` × ``bezier-c1``) on whole classes of coarse site sets, where it is the
multiquadric handed to the split full element, or its calmed blend with the minimum-energy
surface: it interpolates every site, is exact on quadratics, is C1 across every edge (measured;
not at a stray copy's own edge, see test_c1_across_every_interior_edge), is finite everywhere in
the closed hull, and lets no RuntimeWarning out.

The node sets are the kinds the accuracy benchmark draws (random, Halton, clustered, a grid with
holes, a jittered grid) and random sites with stray copies (multiquadric.fit_spread_out), at any
size up to the multiquadric's limit, moved to any offset and scale: the promises are about the
method, not about one data set."""

from __future__ import annotations

import warnings

import numpy as np
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

import engine

KINDS = ("uniform", "halton", "clustered", "holes", "jittered-grid", "stray-copies")


def node_set(kind: str, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """About n sites in [0, 1]² of one kind (exactly n except for the grids)."""
    rng = np.random.default_rng(seed)
    if kind == "uniform":
        return engine.datasets.uniform(n, seed=seed)
    if kind == "halton":
        return engine.datasets.halton(n, seed=seed)
    if kind == "stray-copies":  # random sites and copies of one or two moved by 1e-6 … 1e-4
        x, y = engine.datasets.uniform(n, seed=seed)
        k = rng.choice(n, rng.integers(1, 3), replace=False)
        d, angle = 10.0 ** rng.uniform(-6, -4, len(k)), rng.uniform(0, 2 * np.pi, len(k))
        return np.append(x, x[k] + d * np.cos(angle)), np.append(y, y[k] + d * np.sin(angle))
    if kind == "clustered":
        centres = rng.uniform(0.15, 0.85, (3, 2))
        p = centres[rng.integers(0, 3, n)] + rng.normal(0, 0.08, (n, 2))
        return np.clip(p[:, 0], 0, 1), np.clip(p[:, 1], 0, 1)
    side = max(3, int(round(np.sqrt(n))))
    gx, gy = (a.ravel() for a in np.meshgrid(np.linspace(0, 1, side), np.linspace(0, 1, side)))
    if kind == "holes":  # one or two round holes through a regular grid
        keep = np.ones(gx.size, bool)
        for centre in rng.uniform(0.25, 0.75, (rng.integers(1, 3), 2)):
            keep &= np.hypot(gx - centre[0], gy - centre[1]) > rng.uniform(0.1, 0.2)
        return gx[keep], gy[keep]
    # a grid jittered by a fifth of its spacing: no co-circular ties, no thin triangles
    h = 1.0 / (side - 1)
    return gx + rng.uniform(-0.2, 0.2, gx.size) * h, gy + rng.uniform(-0.2, 0.2, gy.size) * h


def inside_points(surf: engine.Surface, rng: np.random.Generator, m: int = 600) -> tuple[np.ndarray, np.ndarray]:
    """Points of the closed hull: inside random triangles, on random edges, and the vertices."""
    tri = surf.triangulation
    t = rng.integers(0, tri.ntriangles, m)
    w = rng.dirichlet([1, 1, 1], m)
    w[: m // 4, 0] = 0.0  # on an edge: one barycentric coordinate exactly 0
    w[: m // 4] /= w[: m // 4].sum(axis=1, keepdims=True)
    corners = np.stack([tri.x[tri.triangles[t]], tri.y[tri.triangles[t]]], axis=-1)
    p = np.einsum("mk,mkd->md", w, corners)
    return np.concatenate([p[:, 0], tri.x]), np.concatenate([p[:, 1], tri.y])


def gradient_jumps(surf: engine.Surface) -> tuple[np.ndarray, np.ndarray]:
    """|∇S⁺ − ∇S⁻| at the quarter points of every interior edge, between points on either side
    along its normal at two distances, δ and δ / 100: δ = 1e-4 × the lower of the edge's two
    triangles' heights and its length (so the points stay in their triangles, slivers along the
    hull and the wedges beside a stray copy's edge included),
    or more where the coordinates' own rounding (an ulp at the data's offset) needs it, and
    edges where that leaves the points no room are left out."""
    tri = surf.triangulation
    t, i, u, j = tri.interior_edges.T
    a = tri.triangles[t, (i + 1) % 3]
    b = tri.triangles[t, (i + 2) % 3]
    pa = np.stack([tri.x[a], tri.y[a]], axis=1)
    pb = np.stack([tri.x[b], tri.y[b]], axis=1)
    edge = pb - pa
    length = np.hypot(edge[:, 0], edge[:, 1])
    apexes = [tri.triangles[t, i], tri.triangles[u, j]]
    height = np.minimum(*[np.abs(edge[:, 0] * (tri.y[c] - pa[:, 1]) - edge[:, 1] * (tri.x[c] - pa[:, 0])) / length
                          for c in apexes])
    ulp = np.spacing(max(np.abs(tri.x).max(), np.abs(tri.y).max()))
    size = np.minimum(height, length)  # near a short edge its triangles are wedges of its width
    delta = np.maximum(1e-4 * size, 1e4 * ulp)
    room = delta <= 1e-2 * size
    normal = np.stack([-edge[:, 1], edge[:, 0]], axis=1) / length[:, None]
    jumps = []
    for step in (delta, delta / 100):
        offset = normal * step[:, None]
        largest = np.zeros(len(edge))
        for s in (0.25, 0.5, 0.75):
            p = pa + s * edge
            plus, minus = p + offset, p - offset
            g1 = np.stack(surf.gradient(plus[:, 0], plus[:, 1]), axis=1)
            g2 = np.stack(surf.gradient(minus[:, 0], minus[:, 1]), axis=1)
            largest = np.maximum(largest, np.linalg.norm(g1 - g2, axis=1))
        jumps.append(largest[room])
    return jumps[0], jumps[1]


def needle_width(surf: engine.Surface) -> float:
    """The smallest height of a triangle, in unit lengths (over the sites' extent)."""
    tri = surf.triangulation
    p = tri.unit_points[tri.triangles]
    edges = p - np.roll(p, 1, axis=1)
    doubled = np.abs(edges[:, 0, 0] * edges[:, 1, 1] - edges[:, 0, 1] * edges[:, 1, 0])
    return float((doubled / np.linalg.norm(edges, axis=2).max(axis=1)).min())


site_sets = st.tuples(st.sampled_from(KINDS), st.integers(8, 160), st.integers(0, 2**16))
placements = st.tuples(st.sampled_from([0.0, 1.0, -250.0, 5e5]), st.sampled_from([1e-3, 1.0, 40.0, 1e4]))
quadratics = st.tuples(*[st.floats(-3, 3, allow_subnormal=False)] * 6)


def unit(x: np.ndarray, y: np.ndarray, offset: float, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """The placement undone (the subtraction is exact near the offset, by Sterbenz's lemma)."""
    return (x - offset) / scale, (y + 0.5 * offset) / scale


def build(kind: str, n: int, seed: int, offset: float, scale: float, z_of) -> tuple:
    u, v = node_set(kind, n, seed)
    x, y = offset + scale * u, -0.5 * offset + scale * v
    z = z_of(*unit(x, y, offset, scale))  # of the sites as stored, rounded at the offset
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        surf = engine.reconstruct(x, y, z)
    return surf, x, y, z


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(sites=site_sets, placement=placements, function=st.sampled_from(sorted(engine.functions())))
def test_interpolates_every_site_and_is_finite_in_the_closed_hull(sites, placement, function):
    (kind, n, seed), (offset, scale) = sites, placement
    f = engine.functions()[function]
    surf, x, y, z = build(kind, n, seed, offset, scale, f)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        at_sites = surf(x, y)
        qx, qy = inside_points(surf, np.random.default_rng(seed))
        values = surf(qx, qy)
        gx, gy = surf.gradient(qx, qy)
    np.testing.assert_allclose(at_sites, z, rtol=0, atol=1e-11 * np.abs(z).max())
    assert np.isfinite(values).all() and np.isfinite(gx).all() and np.isfinite(gy).all()
    # a smooth function's surface stays in a band of the data's own range (no blow-up)
    spread = np.ptp(z)
    assert values.min() >= z.min() - 2 * spread and values.max() <= z.max() + 2 * spread


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(sites=site_sets, placement=placements, c=quadratics)
def test_exact_on_quadratics_in_the_closed_hull(sites, placement, c):
    (kind, n, seed), (offset, scale) = sites, placement

    def q(u, v):
        return c[0] + c[1] * u + c[2] * v + c[3] * u * u + c[4] * u * v + c[5] * v * v

    surf, x, y, z = build(kind, n, seed, offset, scale, q)
    qx, qy = inside_points(surf, np.random.default_rng(seed))
    u, v = unit(qx, qy, offset, scale)
    size = 1 + max(map(abs, c))
    # A point computed on a hull edge at a large offset is known to an ulp of the offset, and may
    # round to just outside; the surface takes it at the nearest hull point (engine.locate), so
    # exactness holds there to |∇q| (≤ 6 size) times that distance, in unit lengths.
    position = 4 * np.spacing(max(abs(offset), scale)) / scale
    np.testing.assert_allclose(surf(qx, qy), q(u, v), rtol=0, atol=(1e-9 + 6 * position) * size)
    gx, gy = surf.gradient(qx, qy)  # d/dx = (d/du) / scale
    slack = (1e-7 + 6 * position) * size
    if kind == "stray-copies":
        # a value's rounding (≤ 1e-10 here) over a needle's width: 5e-5 beside a copy 1e-6 away,
        # as much as before the copies were left out of the fit (multiquadric.fit_spread_out)
        slack += 1e-10 * size / needle_width(surf)
    np.testing.assert_allclose(gx * scale, c[1] + 2 * c[3] * u + c[4] * v, rtol=0, atol=slack)
    np.testing.assert_allclose(gy * scale, c[2] + c[4] * u + 2 * c[5] * v, rtol=0, atol=slack)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(sites=site_sets, placement=placements, function=st.sampled_from(sorted(engine.functions())))
# the fuzz profile: at 5e5 with an extent of 1e-3, δ = 1e-6 of a height was below an ulp
@example(sites=("uniform", 26, 222), placement=(5e5, 1e-3), function="franke")
def test_c1_across_every_interior_edge(sites, placement, function):
    """C1: the jump between points 2δ apart across an edge is O(δ |∇²S|), so it falls 100-fold
    from δ to δ / 100 (:func:`gradient_jumps`), down to rounding; a kink would stay."""
    (kind, n, seed), (offset, scale) = sites, placement
    # Not at a stray copy: across its own edge (1e-5 long, 1e5 times thinner than its triangles)
    # the jump falls linearly with δ only below ~1e-10 of the triangles' height, where the two
    # points are located in their own sub-triangles (measured: 3.5e-10, 6.1e-6, 6.1e-7, 6.1e-8
    # at 1e-9 … 1e-12 of it), so this two-distance measure cannot tell C1 there
    assume(kind != "stray-copies")
    surf, *_ = build(kind, n, seed, offset, scale, engine.functions()[function])
    near, nearer = gradient_jumps(surf)
    assume(len(near) > 0)  # at 5e5 with an extent of 1e-3 a clustered set's edges may all be too short
    slope = np.abs(surf.gradients).max() + np.ptp(surf.z) / scale
    rounding = 1e-7 * slope
    assert np.all(nearer <= near / 30 + rounding), (np.max(nearer / (near + rounding)), slope)


def test_the_c1_measure_finds_the_kink_of_the_c0_scheme():
    """Guards the C1 property: the single Bézier patch (C0) fails the same measure."""
    u, v = node_set("halton", 60, 5)
    surf = engine.reconstruct(u, v, engine.functions()["franke"](u, v), scheme="bezier")
    near, nearer = gradient_jumps(surf)
    assert np.max(nearer) > 0.5 * np.max(near) > 0.1
