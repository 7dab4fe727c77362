"""The certificate's bounds near the hull (engine.tiled.certify): sound (they hold every point
that can hold a site), and tight enough that lsq corner tiles no longer read every point."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.spatial import ConvexHull

import engine
import engine.tiled as tiled
from engine.tiled import certify
from engine.tiled.plan import Bins
from engine.tiled.tile import tile_values


def convex_polygon(rng, k: int) -> np.ndarray:
    points = rng.normal(size=(k, 2)) * rng.uniform(0.05, 1.0, 2)
    hull = ConvexHull(points)
    return points[hull.vertices]  # counter-clockwise


def inside_polygon(hull: np.ndarray, p: np.ndarray) -> np.ndarray:
    a, b = hull, np.roll(hull, -1, axis=0)
    cross = (b[None, :, 0] - a[None, :, 0]) * (p[:, None, 1] - a[None, :, 1]) - \
        (b[None, :, 1] - a[None, :, 1]) * (p[:, None, 0] - a[None, :, 0])
    return (cross >= 0).all(axis=1)


def boundary_points(hull: np.ndarray, per_edge: int) -> np.ndarray:
    t = np.linspace(0, 1, per_edge)[:, None, None]
    return (hull[None] + t * (np.roll(hull, -1, axis=0) - hull)[None]).reshape(-1, 2)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31), k=st.integers(3, 30), scale=st.sampled_from([0.01, 0.3, 1.0, 30.0, 1e4]))
def test_property_disk_hull_boxes_hold_every_point_of_disk_and_hull(seed, k, scale):
    """Disks of every size (up to 10⁴ the hull's: the circumdisks of slivers), centred inside,
    near and far beyond the hull: every point of disk ∩ hull (inside, and on the hull's edges,
    where sites lie) is in the box; a disk called empty meets no point of the hull."""
    rng = np.random.default_rng(seed)
    hull = convex_polygon(rng, k)
    centre = hull.mean(axis=0) + rng.normal(size=(20, 2)) * scale
    radius = np.linalg.norm(centre - hull[rng.integers(0, len(hull), 20)], axis=1) * rng.uniform(0.3, 1.2, 20)
    lo, hi, empty = certify.disk_hull_boxes(hull, centre, radius)
    samples = np.concatenate([rng.uniform(hull.min(axis=0), hull.max(axis=0), (4000, 2)), boundary_points(hull, 200), hull])
    samples = samples[inside_polygon(hull, samples) | (np.arange(len(samples)) >= 4000)]
    for c, r, l, h, e in zip(centre, radius, lo, hi, empty):
        held = samples[np.linalg.norm(samples - c, axis=1) <= r]
        assert not (e and len(held))
        assert (held >= l).all() and (held <= h).all()


def test_a_huge_disk_beyond_a_hull_edge_leaves_a_thin_band_along_it():
    """A sliver's circumdisk along the top of the unit square, centre far above it: the chord
    on the top line is longer than the square, but the band of the disk inside the square is
    thin: the box is the square's width by the band's depth, not the chord's disk."""
    hull = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    centre, radius = np.array([[0.5, 1.0 + 1e3]]), np.array([1e3 + 0.01])  # 0.01 below the top at x = 0.5
    lo, hi, empty = certify.disk_hull_boxes(hull, centre, radius)
    assert not empty[0]
    np.testing.assert_allclose(lo[0], [0.0, 0.99], atol=1e-5)
    np.testing.assert_allclose(hi[0], [1.0, 1.0], atol=1e-5)
    _, clipped, _ = certify.clip_to_hull(hull, centre, radius)
    assert clipped[0] > 4  # what the Thales cut alone leaves: a disk on a chord of length ~9


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31), k=st.integers(3, 30))
def test_property_beyond_edge_boxes_hold_the_hull_beyond_the_line(seed, k):
    rng = np.random.default_rng(seed)
    hull = convex_polygon(rng, k)
    a = rng.uniform(hull.min(axis=0), hull.max(axis=0), (15, 2))
    b = a + rng.normal(size=(15, 2))
    lo, hi = certify.beyond_edge_boxes(hull, a, b)
    samples = np.concatenate([rng.uniform(hull.min(axis=0), hull.max(axis=0), (4000, 2)), boundary_points(hull, 200), hull])
    samples = samples[inside_polygon(hull, samples) | (np.arange(len(samples)) >= 4000)]
    for aa, bb, l, h in zip(a, b, lo, hi):
        d = bb - aa
        right = samples[d[0] * (samples[:, 1] - aa[1]) - d[1] * (samples[:, 0] - aa[0]) < 0]
        assert (right >= l).all() and (right <= h).all()


def test_beyond_a_chord_just_inside_a_hull_edge_is_a_thin_band():
    hull = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    lo, hi = certify.beyond_edge_boxes(hull, np.array([[0.4, 0.999]]), np.array([[0.6, 0.999]]))  # right of → is below
    lo2, hi2 = certify.beyond_edge_boxes(hull, np.array([[0.6, 0.999]]), np.array([[0.4, 0.999]]))  # right of ← is above
    np.testing.assert_allclose([lo2[0], hi2[0]], [[0.0, 0.999], [1.0, 1.0]], atol=1e-6)
    np.testing.assert_allclose([lo[0], hi[0]], [[0.0, 0.0], [1.0, 0.999]], atol=1e-6)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31), count=st.integers(1, 6))
def test_property_a_region_of_rectangles_knows_exactly_the_bins_it_read(seed, count):
    rng = np.random.default_rng(seed)
    points = rng.random((600, 2)) - 0.5
    points = points[(np.abs(points) > 0.15).any(axis=1)]  # a hole: empty bins
    plan = Bins.plan(np.array([-0.5, -0.5]), np.array([0.5, 0.5]), len(points))
    bins = plan.with_counts(plan.count(points[:, 0], points[:, 1]))
    nby, nbx = bins.shape
    rectangles = []
    for _ in range(count):
        x0, y0 = rng.integers(0, nbx), rng.integers(0, nby)
        rectangles.append((x0, rng.integers(x0 + 1, nbx + 1), y0, rng.integers(y0 + 1, nby + 1)))
    region = certify.Region(bins, rectangles[:1]).adding(np.array(rectangles[1:]).reshape(-1, 4))
    mask = np.zeros(bins.shape, dtype=bool)
    for bx0, bx1, by0, by1 in rectangles:
        mask[by0:by1, bx0:bx1] = True
    pieces = np.zeros(bins.shape, dtype=int)
    for bx0, bx1, by0, by1 in region.rectangles:
        pieces[by0:by1, bx0:bx1] += 1
    np.testing.assert_array_equal(pieces, mask)  # disjoint, and exactly the union
    assert region.covers_all() == mask.all()
    box = np.sort(rng.integers(0, nbx + 1, (50, 2)), axis=1), np.sort(rng.integers(0, nby + 1, (50, 2)), axis=1)
    unknown = region.unknown_in(box[0][:, 0], box[0][:, 1], box[1][:, 0], box[1][:, 1])
    unread = bins.occupied & ~mask
    expected = [unread[y0:y1, x0:x1].sum() for (x0, x1), (y0, y1) in zip(box[0], box[1])]
    np.testing.assert_array_equal(unknown, expected)
    x0, x1, y0, y1 = region.bounds
    np.testing.assert_array_equal(region.unread(y0, y1, x0, x1), unread[y0:y1, x0:x1])


def corner_case(seed: int):
    rng = np.random.default_rng(seed)
    x, y = rng.random((2, 40_000))
    z = np.sin(3 * x) + y
    prepared = tiled.prepare((x, y, z), cell=0.0051, tile=50, estimator="lsq", triangulator="triangle")
    return x, y, z, prepared


@pytest.fixture(scope="module")
def corner_global():
    """The global lsq surface of ``corner_case(5)``'s sites, built once for both corners: it was
    3 of the 4.5 s of CPU each corner took, and evaluating a surface leaves it as it was (each
    corner still prepares and tiles its own)."""
    pytest.importorskip("triangle")
    x, y, z, _ = corner_case(5)
    return engine.reconstruct(x, y, z, estimator="lsq", triangulator="triangle")


@pytest.mark.parametrize("corner", [(0, 0), (-1, -1)])
def test_an_lsq_corner_tile_reads_far_fewer_than_all_points_and_is_exact(corner, corner_global):
    """4·10⁴ uniform points, 50-node tiles (9 bins), lsq (Delaunay rings, whose slivers along
    the hull reach far along it): the corner tile used to read all 40 000 sites (its circumdisks'
    chords along one hull edge, and the rectangle spanning the strips it needs along both). It
    now reads the strips along the two hull edges (measured 7 000–10 000 sites in 2 tries), and
    its block is the global raster's."""
    pytest.importorskip("triangle")
    x, y, z, prepared = corner_case(5)
    rows, cols = prepared.layout.chunks()
    row, col = corner[0] % len(rows), corner[1] % len(cols)
    stats: dict = {}
    block = tile_values(prepared.facts, prepared.layout, prepared.source, row, col, stats)
    assert stats["sites"] < 0.4 * len(x), stats
    j0, i0 = sum(rows[:row]), sum(cols[:col])
    xs = prepared.layout.xs(i0, i0 + cols[col])
    ys = prepared.layout.ys(j0, j0 + rows[row])
    reference = corner_global.grid(xs, ys)
    np.testing.assert_array_equal(np.isnan(block), np.isnan(reference))
    inside = ~np.isnan(reference)
    np.testing.assert_allclose(block[inside], reference[inside], rtol=1e-9, atol=1e-9 * np.abs(reference[inside]).max())


def test_a_region_of_too_many_rectangles_reads_the_rectangle_spanning_them():
    """Each rectangle is a read of the source (a file source reads its files once a rectangle):
    a widening that would scatter the region over more than MAX_RECTANGLES reads their span."""
    from engine.tiled import tile as tile_module

    rng = np.random.default_rng(2)
    points = rng.random((3000, 2)) - 0.5
    plan = Bins.plan(np.array([-0.5, -0.5]), np.array([0.5, 0.5]), len(points))
    bins = plan.with_counts(plan.count(points[:, 0], points[:, 1]))
    region = certify.Region(bins, [(4, 6, 4, 6)])
    assert bins.shape == (10, 10)
    # single bins 4 apart: 3 x 3 rectangles once each is grown by its bin more
    scattered = np.array([(x, x + 1, y, y + 1) for x in (0, 4, 8) for y in (0, 4, 8)])
    assert len(region.adding(scattered + np.array([-1, 1, -1, 1])).rectangles) > tile_module.MAX_RECTANGLES
    grown, _ = tile_module._widen(region, scattered, 2, (4, 6, 4, 6))
    assert len(grown.rectangles) == 1
    assert grown.bounds == region.adding(scattered + np.array([-1, 1, -1, 1])).bounds
    few, _ = tile_module._widen(region, scattered[:2], 2, (4, 6, 4, 6))
    assert 1 < len(few.rectangles) <= tile_module.MAX_RECTANGLES
