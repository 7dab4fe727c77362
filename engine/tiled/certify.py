r"""Certificates that a tile's triangles and neighbourhoods are the global ones.

A tile knows every site in its *covered region* :math:`K`: the rectangle of bins it read, plus
every bin that holds no site at all, plus everything outside the bins' grid (the sites'
bounding box).

* **Delaunay is local.** A triangle of the tile's Delaunay triangulation has no tile site
  inside its circumcircle. If its closed circumdisk lies inside :math:`K`, no *global* site is
  inside either, so it is a triangle of the global Delaunay triangulation. Co-circular ties
  (a lattice's cells) are settled by the sites on the circle alone (:mod:`engine.cocircular`),
  all of which the tile holds when the disk is inside :math:`K`: the same choice both ways.
* **k nearest sites are local.** If the ball around a site whose radius is the distance to its
  m-th nearest tile site lies inside :math:`K`, those m tile sites are its m nearest global
  sites.
* **Hull edges.** An edge with no triangle beyond it in the tile is a global hull edge when no
  vertex of the global hull lies strictly beyond its line.
* **Outside.** A node no tile triangle holds is NaN in the global surface when it lies outside
  the global hull by a clear margin.
* **Only the hull holds sites.** A disk's part outside the global hull holds none: the disks of
  slivers along the hull are cut by its edge lines (:func:`clip_to_hull`) and bounded by the
  box of their part inside it (:func:`disk_hull_boxes`), a thin band along the hull.

What a tile read is a :class:`Region`, a union of disjoint rectangles of bins: one around the
tile at first, then the rectangles of what the failed tests touch (a corner tile reads a strip
along each of its hull edges, not the whole grid between them).

Every test is conservative: a disk is checked against the bins it may touch, with a relative
margin, so rounding can only refuse a certificate, never grant a wrong one.
"""

from __future__ import annotations

import numpy as np

from engine.tiled.plan import Bins, range_sums, summed_area_table

#: disks and balls are grown by this (relative, then absolute, unit coordinates) before testing
RADIUS_MARGIN = 1e-9
ABSOLUTE_MARGIN = 1e-12
#: an unlocated node is certified outside the hull when at least this far beyond it (unit)
OUTSIDE_MARGIN = 1e-9
#: disks left for the exact bin-by-bin test, at most; more and the tile simply widens its halo
EXACT_TESTS = 2000
#: times a disk is cut down by the hull's edge lines (clip_to_hull)
CLIP_ROUNDS = 4


def circumdisks(points: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Circumcentres (m, 2) and radii (m,) of triangles (m, 3) of ``points`` (n, 2).

    Relative to the first corner, so the products lose no digits to the coordinates' size.
    """
    a = points[triangles[:, 0]]
    b = points[triangles[:, 1]] - a
    c = points[triangles[:, 2]] - a
    d = 2.0 * (b[:, 0] * c[:, 1] - b[:, 1] * c[:, 0])
    bb = (b * b).sum(axis=1)
    cc = (c * c).sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ux = (c[:, 1] * bb - b[:, 1] * cc) / d
        uy = (b[:, 0] * cc - c[:, 0] * bb) / d
    centre = np.column_stack([ux, uy])
    radius = np.sqrt(ux * ux + uy * uy)
    return centre + a, radius


class Region:
    """The bins a tile read: a union of disjoint half-open rectangles ``(bx0, bx1, by0, by1)``.

    One rectangle is the common case (a tile and its halo), answered from the bins' own
    summed-area table; a union (a corner tile that also reads strips along the hull) keeps a
    table of its unread occupied bins.
    """

    def __init__(self, bins: Bins, rectangles):
        self.bins = bins
        self.rectangles = tuple(tuple(int(v) for v in r) for r in rectangles if r[1] > r[0] and r[3] > r[2])
        self._unread = None
        if len(self.rectangles) > 1:
            unread = bins.occupied.copy()
            for bx0, bx1, by0, by1 in self.rectangles:
                unread[by0:by1, bx0:bx1] = False
            self._unread, self._table = unread, summed_area_table(unread)

    @classmethod
    def of(cls, bins: Bins, covered) -> "Region":
        """``covered`` itself if a Region, else the Region of that one rectangle."""
        return covered if isinstance(covered, Region) else cls(bins, [covered])

    @property
    def bounds(self) -> tuple[int, int, int, int]:
        """The smallest rectangle holding the region."""
        r = np.array(self.rectangles or [(0, 0, 0, 0)])
        return int(r[:, 0].min()), int(r[:, 1].max()), int(r[:, 2].min()), int(r[:, 3].max())

    @property
    def size(self) -> int:
        """The bins the region holds (its rectangles are disjoint)."""
        return sum((r[1] - r[0]) * (r[3] - r[2]) for r in self.rectangles)

    def covers_all(self) -> bool:
        nby, nbx = self.bins.shape
        return self.size == nbx * nby

    def unknown_in(self, ix0, ix1, iy0, iy1) -> np.ndarray:
        """Occupied bins the region does not hold in the ranges ``[ix0, ix1) × [iy0, iy1)``."""
        bins = self.bins
        if self._unread is None:
            bx0, bx1, by0, by1 = self.rectangles[0] if self.rectangles else (0, 0, 0, 0)
            return bins.occupied_in(ix0, ix1, iy0, iy1) - bins.occupied_in(
                np.maximum(ix0, bx0), np.minimum(ix1, bx1), np.maximum(iy0, by0), np.minimum(iy1, by1))
        return range_sums(self._table, ix0, ix1, iy0, iy1)

    def unread(self, iy0: int, iy1: int, ix0: int, ix1: int) -> np.ndarray:
        """The occupied bins of the box ``[iy0, iy1) × [ix0, ix1)`` the region does not hold."""
        if self._unread is not None:
            return self._unread[iy0:iy1, ix0:ix1]
        sub = self.bins.occupied[iy0:iy1, ix0:ix1].copy()
        for bx0, bx1, by0, by1 in self.rectangles:
            a0, a1 = max(by0 - iy0, 0), max(min(by1 - iy0, sub.shape[0]), 0)
            b0, b1 = max(bx0 - ix0, 0), max(min(bx1 - ix0, sub.shape[1]), 0)
            if a1 > a0 and b1 > b0:
                sub[a0:a1, b0:b1] = False
        return sub

    def adding(self, rectangles) -> "Region":
        """The region with ``rectangles`` ((m, 4) half-open bin ranges, clipped to the grid) too,
        as disjoint rectangles: the rows of bins in runs, rows with the same runs merged."""
        nby, nbx = self.bins.shape
        mask = np.zeros((nby, nbx), dtype=bool)
        for bx0, bx1, by0, by1 in list(self.rectangles) + [tuple(r) for r in np.asarray(rectangles).tolist()]:
            mask[max(by0, 0) : min(by1, nby), max(bx0, 0) : min(bx1, nbx)] = True
        rectangles, open_runs = [], {}  # run (x0, x1) -> first row of the rectangle it grows
        for row in range(nby + 1):
            runs = set()
            if row < nby:
                line = np.concatenate(([False], mask[row], [False])).astype(np.int8)
                edges = np.flatnonzero(np.diff(line))
                runs = set(zip(edges[::2].tolist(), edges[1::2].tolist()))
            for run in list(open_runs):
                if run not in runs:
                    rectangles.append((run[0], run[1], open_runs.pop(run), row))
            for run in runs:
                open_runs.setdefault(run, row)
        return Region(self.bins, rectangles)


def disks_known(bins: Bins, covered, centre: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Which closed disks lie inside the covered region (bool (m,)).

    ``covered`` is the half-open bin rectangle ``(bx0, bx1, by0, by1)`` the tile read, or a
    :class:`Region`. A disk passes when every bin it may touch is either read or empty.
    """
    region = Region.of(bins, covered)
    r = radius * (1 + RADIUS_MARGIN) + ABSOLUTE_MARGIN
    ok = np.zeros(len(r), dtype=bool)
    finite = np.isfinite(r) & np.isfinite(centre).all(axis=1)
    if not finite.any():
        return ok
    cx, cy, r = centre[:, 0], centre[:, 1], np.where(finite, r, 0.0)
    # the bins the disk's bounding box touches, clipped to the grid (beyond it: no sites)
    ix0, ix1, iy0, iy1 = _box_bins(bins, np.column_stack([cx - r, cy - r]), np.column_stack([cx + r, cy + r]))
    ok = finite & _bins_known(region, ix0, ix1, iy0, iy1)
    rest = np.flatnonzero(finite & ~ok)
    if len(rest) > EXACT_TESTS:
        return ok
    for k in rest:  # the box is too coarse: test the disk itself against each unread bin
        jy, jx = np.nonzero(region.unread(iy0[k], iy1[k], ix0[k], ix1[k]))
        left = bins.origin[0] + (ix0[k] + jx) * bins.width
        bottom = bins.origin[1] + (iy0[k] + jy) * bins.width
        # distance from the centre to each bin rectangle (0 inside); bins stretched by the
        # margin too, since a site's bin comes from a rounded division
        pad = ABSOLUTE_MARGIN + RADIUS_MARGIN * bins.width
        dx = np.maximum(np.maximum(left - pad - cx[k], cx[k] - (left + bins.width + pad)), 0.0)
        dy = np.maximum(np.maximum(bottom - pad - cy[k], cy[k] - (bottom + bins.width + pad)), 0.0)
        ok[k] = bool(np.all(dx * dx + dy * dy > r[k] * r[k]))
    return ok


def _box_bins(bins: Bins, lo: np.ndarray, hi: np.ndarray):
    """Half-open bin ranges ``(ix0, ix1, iy0, iy1)`` (int arrays) that the closed boxes
    ``[lo, hi]`` (m, 2 each) touch, clipped to the grid (NaN: an empty range)."""
    nby, nbx = bins.shape
    with np.errstate(invalid="ignore"):
        lo_x = np.floor((lo[:, 0] - bins.origin[0]) / bins.width)
        hi_x = np.floor((hi[:, 0] - bins.origin[0]) / bins.width)
        lo_y = np.floor((lo[:, 1] - bins.origin[1]) / bins.width)
        hi_y = np.floor((hi[:, 1] - bins.origin[1]) / bins.width)
        ix0 = np.clip(np.nan_to_num(lo_x, nan=0), 0, nbx).astype(np.int64)
        ix1 = np.clip(np.nan_to_num(hi_x, nan=-1) + 1, 0, nbx).astype(np.int64)
        iy0 = np.clip(np.nan_to_num(lo_y, nan=0), 0, nby).astype(np.int64)
        iy1 = np.clip(np.nan_to_num(hi_y, nan=-1) + 1, 0, nby).astype(np.int64)
    return ix0, ix1, iy0, iy1


def _bins_known(region: Region, ix0, ix1, iy0, iy1) -> np.ndarray:
    """Whether every occupied bin of the ranges lies in the region (bool (m,))."""
    outside_grid = (ix1 <= ix0) | (iy1 <= iy0)
    return outside_grid | (region.unknown_in(ix0, ix1, iy0, iy1) == 0)  # no occupied bin left unread


def boxes_known(bins: Bins, covered, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Which closed boxes ``[lo, hi]`` (m, 2 each, unit) lie inside the covered region (bool
    (m,)): every bin they touch (a site's bin comes from a rounded division, so the boxes are
    grown by the margins first) is read (``covered``: a rectangle or a :class:`Region`) or empty."""
    if not len(lo):
        return np.zeros(0, dtype=bool)
    pad = ABSOLUTE_MARGIN + RADIUS_MARGIN * bins.width
    finite = np.isfinite(lo).all(axis=1) & np.isfinite(hi).all(axis=1)
    lo, hi = np.where(finite[:, None], lo - pad, 0.0), np.where(finite[:, None], hi + pad, 0.0)
    return finite & _bins_known(Region.of(bins, covered), *_box_bins(bins, lo, hi))


def box_bins(bins: Bins, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The half-open rectangles of bins ``(bx0, bx1, by0, by1)`` (m, 4) that each box
    ``[lo, hi]`` touches (grown as in :func:`boxes_known`, clipped to the grid)."""
    pad = ABSOLUTE_MARGIN + RADIUS_MARGIN * bins.width
    return np.column_stack(_box_bins(bins, lo - pad, hi + pad))


def disk_bins(bins: Bins, centre: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """The half-open rectangles of bins (m, 4) that each disk's box touches (grown as in
    :func:`disks_known`, clipped to the grid)."""
    r = (radius * (1 + RADIUS_MARGIN) + ABSOLUTE_MARGIN)[:, None]
    return np.column_stack(_box_bins(bins, centre - r, centre + r))


def hull_edges_global(hull: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Which directed edges ``a → b`` (m, 2 each; the triangle on the left) are edges of the
    global convex hull: no global hull vertex strictly to their right."""
    if not len(a):
        return np.zeros(0, dtype=bool)
    d = b - a  # (m, 2)
    length = np.sqrt((d * d).sum(axis=1))
    # cross(d, p - a) < 0 means p is to the right
    cross = d[:, None, 0] * (hull[None, :, 1] - a[:, None, 1]) - d[:, None, 1] * (hull[None, :, 0] - a[:, None, 0])
    return cross.min(axis=1) >= -1e-12 * length


def outside_hull(hull: np.ndarray, px: np.ndarray, py: np.ndarray, margin: float = OUTSIDE_MARGIN) -> np.ndarray:
    """Which points lie beyond the counter-clockwise hull by more than ``margin`` (unit)."""
    out = np.zeros(len(px), dtype=bool)
    a = hull
    b = np.roll(hull, -1, axis=0)
    d = b - a
    normal = np.column_stack([d[:, 1], -d[:, 0]]) / np.sqrt((d * d).sum(axis=1))[:, None]  # outward
    for start in range(0, len(px), 1 << 14):
        rows = slice(start, start + (1 << 14))
        dist = (px[rows, None] - a[None, :, 0]) * normal[None, :, 0] + (py[rows, None] - a[None, :, 1]) * normal[None, :, 1]
        out[rows] = dist.max(axis=1) > margin
    return out


def rectangle_misses_hull(hull: np.ndarray, x0: float, x1: float, y0: float, y1: float) -> bool:
    """True when the rectangle ``[x0, x1] × [y0, y1]`` (unit) is clearly disjoint from the
    hull (a separating axis: the rectangle's sides or a hull edge), so its nodes are all NaN."""
    lo, hi = hull.min(axis=0), hull.max(axis=0)
    if x1 < lo[0] - OUTSIDE_MARGIN or x0 > hi[0] + OUTSIDE_MARGIN or y1 < lo[1] - OUTSIDE_MARGIN or y0 > hi[1] + OUTSIDE_MARGIN:
        return True
    corners_x = np.array([x0, x1, x1, x0])
    corners_y = np.array([y0, y0, y1, y1])
    a = hull
    d = np.roll(hull, -1, axis=0) - a
    normal = np.column_stack([d[:, 1], -d[:, 0]]) / np.sqrt((d * d).sum(axis=1))[:, None]
    dist = (corners_x[None, :] - a[:, None, 0]) * normal[:, None, 0] + (corners_y[None, :] - a[:, None, 1]) * normal[:, None, 1]
    return bool((dist.min(axis=1) > OUTSIDE_MARGIN).any())


def clip_to_hull(hull: np.ndarray, centre: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Smaller disks holding each disk's part inside the (convex, counter-clockwise) hull.

    The hull lies on the inner side of each of its edges' lines. A disk whose centre lies a
    distance d beyond such a line meets the hull only in the minor segment the line cuts
    off, which lies in the disk on that chord as diameter (Thales): centre the foot of the
    perpendicular, radius ``sqrt(r² - d²)``. The line farthest from the centre gives the
    smallest chord. A disk entirely beyond a line (``d >= r``) holds no site at all.

    Returns the new centres, radii, and which disks miss the hull (the radius is grown by the
    margins first, the distance shrunk, so rounding can only enlarge a disk).
    """
    a = hull
    d = np.roll(hull, -1, axis=0) - a
    normal = np.column_stack([d[:, 1], -d[:, 0]]) / np.sqrt((d * d).sum(axis=1))[:, None]  # outward
    r = radius * (1 + RADIUS_MARGIN) + ABSOLUTE_MARGIN
    new_centre, new_radius = centre.copy(), r.copy()
    missed = np.zeros(len(r), dtype=bool)
    # the new disk holds disk ∩ hull too, so it can be cut again, by another line (near a
    # corner of the hull one line leaves a huge chord; the next one cuts it down)
    for _ in range(CLIP_ROUNDS):
        for start in range(0, len(r), 1 << 12):
            rows = slice(start, start + (1 << 12))
            c, rr = new_centre[rows], new_radius[rows]
            beyond = (c[:, None, 0] - a[None, :, 0]) * normal[None, :, 0] + (c[:, None, 1] - a[None, :, 1]) * normal[None, :, 1]
            j = beyond.argmax(axis=1)
            far = beyond[np.arange(len(j)), j] - ABSOLUTE_MARGIN
            out = far > 0
            missed[rows] |= out & (far >= rr)
            cut = out & ~missed[rows]
            foot = c - far[:, None] * normal[j]
            chord = np.sqrt(np.maximum(rr ** 2 - far ** 2, 0.0)) * (1 + RADIUS_MARGIN) + ABSOLUTE_MARGIN
            new_centre[rows] = np.where(cut[:, None], foot, c)
            new_radius[rows] = np.where(cut, chord, rr)
    return new_centre, new_radius, missed


def _grown_hull(hull: np.ndarray) -> np.ndarray:
    """The hull scaled about its vertex centroid by just enough to hold every point within
    :data:`ABSOLUTE_MARGIN` of it (a site on the hull's edge may round that far outside)."""
    centroid = hull.mean(axis=0)
    a = hull
    d = np.roll(hull, -1, axis=0) - a
    normal = np.column_stack([d[:, 1], -d[:, 0]]) / np.sqrt((d * d).sum(axis=1))[:, None]  # outward
    depth = ((a - centroid) * normal).sum(axis=1).min()  # the centroid's distance to the nearest edge line
    if not depth > 0:  # a degenerate hull: no bound from it
        return np.full_like(hull, np.nan)
    return centroid + (hull - centroid) * (1 + 4 * ABSOLUTE_MARGIN / depth + 4 * np.finfo(float).eps)


def disk_hull_boxes(hull: np.ndarray, centre: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bounding boxes of the part of each closed disk inside the (convex, counter-clockwise)
    hull, the only part that can hold sites: ``(lo (m, 2), hi (m, 2), empty (m,))``.

    A disk far beyond a hull edge's line, cut by :func:`clip_to_hull`, still leaves a disk on a
    long chord of that line; the part of it inside the hull is a thin band along the hull, whose
    box is far smaller (the chord cut by the hull's extent along the line, and the band's depth).
    The box of a convex set's extreme points: the extremes of disk ∩ hull along each axis lie
    at the ends of a hull edge's part inside the disk (a hull vertex in the disk, or where an
    edge crosses the circle), or at the disk's own extreme point when that lies in the hull.
    Every candidate is taken with the disk grown by the margins and the hull grown to hold the
    points rounding may leave just outside it (:func:`_grown_hull`), and the boxes are padded:
    rounding can only enlarge them. ``empty``: the disk misses the hull (no candidate at all).
    """
    m = len(radius)
    lo, hi = np.full((m, 2), np.inf), np.full((m, 2), -np.inf)
    grown = _grown_hull(hull)
    if not len(radius) or not np.isfinite(grown).all():
        return np.full((m, 2), -np.inf), np.full((m, 2), np.inf), np.zeros(m, dtype=bool)
    a = grown
    e = np.roll(grown, -1, axis=0) - a
    length2 = (e * e).sum(axis=1)
    normal = np.column_stack([e[:, 1], -e[:, 0]]) / np.sqrt(length2)[:, None]  # outward
    r = radius * (1 + RADIUS_MARGIN) + ABSOLUTE_MARGIN
    step = max(1, (1 << 16) // len(hull))
    for start in range(0, m, step):
        rows = slice(start, start + step)
        c, rr = centre[rows], r[rows]
        f = a[None, :, :] - c[:, None, :]  # (k, h, 2): edge starts relative to the centre
        half_b = (f * e[None]).sum(axis=2)
        cc = (f * f).sum(axis=2) - (rr * rr)[:, None]
        disc = half_b * half_b - length2[None] * cc
        with np.errstate(invalid="ignore"):
            root = np.sqrt(np.maximum(disc, 0.0))
            t0 = np.maximum((-half_b - root) / length2[None], 0.0)
            t1 = np.minimum((-half_b + root) / length2[None], 1.0)
        hit = (disc >= 0) & (t0 <= t1)  # the edge's part [t0, t1] lies in the disk
        for t in (t0, t1):
            p = a[None] + t[..., None] * e[None]  # (k, h, 2)
            for axis in (0, 1):
                coordinate = p[..., axis]
                lo[rows, axis] = np.minimum(lo[rows, axis], np.where(hit, coordinate, np.inf).min(axis=1))
                hi[rows, axis] = np.maximum(hi[rows, axis], np.where(hit, coordinate, -np.inf).max(axis=1))
        for axis in (0, 1):  # the disk's own extremes, where inside the (grown) hull
            for sign in (-1.0, 1.0):
                extreme = c.copy()
                extreme[:, axis] += sign * rr
                beyond = ((extreme[:, None, :] - a[None]) * normal[None]).sum(axis=2).max(axis=1)
                inside = beyond <= ABSOLUTE_MARGIN
                lo[rows, axis] = np.where(inside, np.minimum(lo[rows, axis], extreme[:, axis]), lo[rows, axis])
                hi[rows, axis] = np.where(inside, np.maximum(hi[rows, axis], extreme[:, axis]), hi[rows, axis])
    empty = ~(lo <= hi).all(axis=1)
    scale = np.maximum(np.abs(centre).max(axis=1) + r, 1.0)
    pad = (ABSOLUTE_MARGIN + RADIUS_MARGIN * scale)[:, None]
    bad = ~(np.isfinite(centre).all(axis=1) & np.isfinite(r))
    lo, hi = lo - pad, hi + pad
    lo[bad], hi[bad], empty[bad] = -np.inf, np.inf, False
    return lo, hi, empty & ~bad


def beyond_edge_boxes(hull: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounding boxes ``(lo, hi)`` (m, 2 each) of the part of the hull strictly right of each
    directed line ``a → b``: where the sites are that a tile misses when its hull edge ``a → b``
    (its triangle on the left) is not an edge of the global hull.

    The part is a convex polygon: the hull's vertices right of the line and the points where its
    edges cross the line. Vertices within a relative margin of the line count as right of it, and
    the crossings are taken where the edge comes within that margin, so rounding can only
    enlarge the boxes (the hull grown as in :func:`disk_hull_boxes`).
    """
    m = len(a)
    lo, hi = np.full((m, 2), np.inf), np.full((m, 2), -np.inf)
    grown = _grown_hull(hull)
    if not m or not np.isfinite(grown).all():
        return np.full((m, 2), -np.inf), np.full((m, 2), np.inf)
    d = b - a
    length = np.sqrt((d * d).sum(axis=1))
    step = max(1, (1 << 16) // len(hull))
    nxt = np.roll(grown, -1, axis=0)
    for start in range(0, m, step):
        rows = slice(start, start + step)
        aa, dd = a[rows], d[rows]
        tol = (RADIUS_MARGIN * length[rows] * (1.0 + np.abs(aa).max(axis=1)))[:, None]
        # signed area: < 0 right of a → b; shifted by the tolerance so "near" counts as right
        side = lambda p: dd[:, None, 0] * (p[None, :, 1] - aa[:, None, 1]) - dd[:, None, 1] * (p[None, :, 0] - aa[:, None, 0]) - tol  # noqa: E731
        s0, s1 = side(grown), side(nxt)  # (k, h) at each hull edge's ends
        right = s0 <= 0
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.clip(s0 / (s0 - s1), 0.0, 1.0)  # where the edge crosses (the shifted) line
        crosses = (s0 > 0) != (s1 > 0)
        cross_point = grown[None] + t[..., None] * (nxt - grown)[None]
        for axis in (0, 1):
            vertex = np.broadcast_to(grown[None, :, axis], right.shape)
            candidates = (np.where(right, vertex, np.inf), np.where(crosses, cross_point[..., axis], np.inf))
            lo[rows, axis] = np.minimum.reduce([c.min(axis=1) for c in candidates])
            candidates = (np.where(right, vertex, -np.inf), np.where(crosses, cross_point[..., axis], -np.inf))
            hi[rows, axis] = np.maximum.reduce([c.max(axis=1) for c in candidates])
    pad = (ABSOLUTE_MARGIN + RADIUS_MARGIN * np.maximum(np.abs(a).max(axis=1), 1.0))[:, None]
    return lo - pad, hi + pad
