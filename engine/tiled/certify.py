r"""Certificates that a tile's triangles and neighbourhoods are the global ones.

A tile knows every site in its *covered region* :math:`K`: the rectangle of bins it read, plus
every bin that holds no site at all, plus everything outside the bins' grid (the sites'
bounding box).

* **Delaunay is local.** A triangle of the tile's Delaunay triangulation has no tile site
  inside its circumcircle. If its closed circumdisk lies inside :math:`K`, no *global* site is
  inside either, so it is a triangle of the global Delaunay triangulation (the same one, up to
  co-circular ties, which make the Delaunay triangulation itself ambiguous).
* **k nearest sites are local.** If the ball around a site whose radius is the distance to its
  m-th nearest tile site lies inside :math:`K`, those m tile sites are its m nearest global
  sites.
* **Hull edges.** An edge with no triangle beyond it in the tile is a global hull edge when no
  vertex of the global hull lies strictly beyond its line.
* **Outside.** A node no tile triangle holds is NaN in the global surface when it lies outside
  the global hull by a clear margin.

Every test is conservative: a disk is checked against the bins it may touch, with a relative
margin, so rounding can only refuse a certificate, never grant a wrong one.
"""

from __future__ import annotations

import numpy as np

from engine.tiled.plan import Bins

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


def disks_known(bins: Bins, covered: tuple[int, int, int, int], centre: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Which closed disks lie inside the covered region (bool (m,)).

    ``covered`` is the half-open bin rectangle ``(bx0, bx1, by0, by1)`` the tile read. A disk
    passes when every bin it may touch is either inside that rectangle or empty.
    """
    nby, nbx = bins.shape
    bx0, bx1, by0, by1 = covered
    r = radius * (1 + RADIUS_MARGIN) + ABSOLUTE_MARGIN
    ok = np.zeros(len(r), dtype=bool)
    finite = np.isfinite(r) & np.isfinite(centre).all(axis=1)
    if not finite.any():
        return ok
    cx, cy, r = centre[:, 0], centre[:, 1], np.where(finite, r, 0.0)
    with np.errstate(invalid="ignore"):
        lo_x = np.floor((cx - r - bins.origin[0]) / bins.width)
        hi_x = np.floor((cx + r - bins.origin[0]) / bins.width)
        lo_y = np.floor((cy - r - bins.origin[1]) / bins.width)
        hi_y = np.floor((cy + r - bins.origin[1]) / bins.width)
    # the bins the disk's bounding box touches, clipped to the grid (beyond it: no sites)
    ix0 = np.clip(np.nan_to_num(lo_x, nan=0), 0, nbx).astype(np.int64)
    ix1 = np.clip(np.nan_to_num(hi_x, nan=-1) + 1, 0, nbx).astype(np.int64)
    iy0 = np.clip(np.nan_to_num(lo_y, nan=0), 0, nby).astype(np.int64)
    iy1 = np.clip(np.nan_to_num(hi_y, nan=-1) + 1, 0, nby).astype(np.int64)
    inside = (ix0 >= bx0) & (ix1 <= bx1) & (iy0 >= by0) & (iy1 <= by1)
    outside_grid = (ix1 <= ix0) | (iy1 <= iy0)
    # occupied bins in the box that the tile did not read
    unknown = bins.occupied_in(ix0, ix1, iy0, iy1) - bins.occupied_in(
        np.maximum(ix0, bx0), np.minimum(ix1, bx1), np.maximum(iy0, by0), np.minimum(iy1, by1)
    )
    ok = finite & (inside | outside_grid | (unknown == 0))
    rest = np.flatnonzero(finite & ~ok)
    if len(rest) > EXACT_TESTS:
        return ok
    for k in rest:  # the box is too coarse: test the disk itself against each unread bin
        sub = bins.occupied[iy0[k] : iy1[k], ix0[k] : ix1[k]].copy()
        a0, a1 = max(by0 - iy0[k], 0), max(min(by1 - iy0[k], sub.shape[0]), 0)
        b0, b1 = max(bx0 - ix0[k], 0), max(min(bx1 - ix0[k], sub.shape[1]), 0)
        if a1 > a0 and b1 > b0:
            sub[a0:a1, b0:b1] = False
        jy, jx = np.nonzero(sub)
        left = bins.origin[0] + (ix0[k] + jx) * bins.width
        bottom = bins.origin[1] + (iy0[k] + jy) * bins.width
        # distance from the centre to each bin rectangle (0 inside); bins stretched by the
        # margin too, since a site's bin comes from a rounded division
        pad = ABSOLUTE_MARGIN + RADIUS_MARGIN * bins.width
        dx = np.maximum(np.maximum(left - pad - cx[k], cx[k] - (left + bins.width + pad)), 0.0)
        dy = np.maximum(np.maximum(bottom - pad - cy[k], cy[k] - (bottom + bins.width + pad)), 0.0)
        ok[k] = bool(np.all(dx * dx + dy * dy > r[k] * r[k]))
    return ok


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


def bins_touched(bins: Bins, centre: np.ndarray, radius: np.ndarray) -> tuple[int, int, int, int]:
    """The half-open rectangle of bins ``(bx0, bx1, by0, by1)`` the disks' bounding boxes
    touch (grown by the same margin as :func:`disks_known`, clipped to the grid)."""
    nby, nbx = bins.shape
    r = radius * (1 + RADIUS_MARGIN) + ABSOLUTE_MARGIN
    lo = np.floor((centre - r[:, None] - bins.origin) / bins.width).min(axis=0)
    hi = np.floor((centre + r[:, None] - bins.origin) / bins.width).max(axis=0) + 1
    return (int(np.clip(lo[0], 0, nbx)), int(np.clip(hi[0], 0, nbx)), int(np.clip(lo[1], 0, nby)), int(np.clip(hi[1], 0, nby)))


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
