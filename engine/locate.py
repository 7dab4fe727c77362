"""Point location: which triangle holds each query point, and its barycentric coordinates.

Barycentric coordinates follow the paper's Eq. 9–11 (Cramer's rule, :func:`engine.bezier.barycentric`).

Two locators, both vectorised over all queries:

* :meth:`Locator.locate` for arbitrary points: a *visibility walk* (step across the edge whose
  barycentric coordinate is most negative until all are ≥ 0), run for every query at once, each
  starting from a triangle found in a uniform bucket grid over the sites. From a nearby start a
  walk takes a few steps, so the cost is O(m) whatever the order of the queries — unlike scipy's
  ``find_simplex``, which walks from the previous answer and pays O(√n) per random query.
  On a Delaunay triangulation the most-negative rule never cycles; a point beyond a hull edge is
  outside the convex hull (simplex −1, NaN values).
* :meth:`Locator.locate_grid` for the nodes of a rectilinear grid (what every view and report
  evaluates): each triangle's bounding box is scanned for the grid nodes inside it (scan
  conversion), with no walk at all.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from engine import bezier
from engine.triangulation import Triangulation

#: barycentric tolerance: points this far outside an edge (relative) still count as inside
EPS = 1e-10
#: queries handled per vectorised pass of the grid scan
SCAN_CHUNK = 1 << 21


def barycentric(px: np.ndarray, py: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Barycentric coordinates (m, 3) of points (m,) in triangles ``corners`` (m, 3, 2).

    Cramer's rule of Eq. 11 via :func:`engine.bezier.barycentric`, whose numerators are signed
    sub-areas computed from coordinates relative to the point: the same arithmetic for the two
    triangles sharing an edge, so the sign test on that edge is exactly antisymmetric between
    them and a walk cannot bounce across it.
    """
    return bezier.barycentric(np.stack([px, py], axis=-1), corners)


class Locator:
    """Finds triangles for query points in a :class:`Triangulation` (unit coordinates)."""

    def __init__(self, triangulation: Triangulation):
        self.triangulation = triangulation
        self.points = triangulation.unit_points
        self.triangles = triangulation.triangles
        self.neighbors = triangulation.neighbors

    # -------------------------------------------------------------- bucket grid of starts
    @cached_property
    def _buckets(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(lower corner, cell size, start triangle per cell) of a grid with about one
        triangle per cell; empty cells take the triangle of the nearest centroid."""
        from scipy.spatial import cKDTree

        lo = self.points.min(axis=0)
        hi = self.points.max(axis=0)
        ntri = len(self.triangles)
        side = max(1, int(np.sqrt(ntri)))
        size = np.maximum((hi - lo) / side, np.finfo(float).tiny)
        centroids = self.points[self.triangles].mean(axis=1)
        cells = self._cells(centroids[:, 0], centroids[:, 1], lo, size, side)
        table = np.full(side * side, -1, dtype=np.intp)
        table[cells] = np.arange(ntri)
        empty = np.flatnonzero(table < 0)
        if len(empty):
            cx = lo[0] + (empty % side + 0.5) * size[0]
            cy = lo[1] + (empty // side + 0.5) * size[1]
            _, nearest = cKDTree(centroids).query(np.column_stack([cx, cy]))
            table[empty] = nearest
        return lo, size, table.reshape(side, side)

    @staticmethod
    def _cells(px, py, lo, size, side):
        i = np.clip(((px - lo[0]) / size[0]).astype(np.intp), 0, side - 1)
        j = np.clip(((py - lo[1]) / size[1]).astype(np.intp), 0, side - 1)
        return j * side + i

    def locate(self, px: np.ndarray, py: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Triangle index (m,) (−1 outside the hull) and barycentric coordinates (m, 3) of
        points given in unit coordinates."""
        px = np.asarray(px, dtype=float).ravel()
        py = np.asarray(py, dtype=float).ravel()
        m = len(px)
        simplex = np.full(m, -1, dtype=np.intp)
        bary = np.full((m, 3), np.nan)
        if m == 0:
            return simplex, bary
        lo, size, table = self._buckets
        side = table.shape[0]
        current = table.ravel()[self._cells(px, py, lo, size, side)]
        active = np.flatnonzero(np.isfinite(px) & np.isfinite(py))
        current = current[active]
        for _ in range(4 * side + 64):
            if not len(active):
                break
            b = barycentric(px[active], py[active], self.points[self.triangles[current]])
            worst = np.argmin(b, axis=1)
            inside = b[np.arange(len(active)), worst] >= -EPS
            simplex[active[inside]] = current[inside]
            bary[active[inside]] = b[inside]
            across = self.neighbors[current, worst]
            # A point beyond any hull edge of its triangle is outside the convex hull.
            beyond_hull = ((b < -EPS) & (self.neighbors[current] < 0)).any(axis=1)
            walking = ~inside & ~beyond_hull
            active, current = active[walking], across[walking]
        if len(active):  # pathological rounding: let Qhull's robust search settle the rest
            found = self.triangulation.delaunay.find_simplex(np.column_stack([px[active], py[active]]))
            ok = found >= 0
            simplex[active[ok]] = found[ok]
            bary[active[ok]] = barycentric(px[active[ok]], py[active[ok]], self.points[self.triangles[found[ok]]])
        return simplex, bary

    def locate_grid(self, xs: np.ndarray, ys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Triangle (ny·nx,) and barycentric coordinates (ny·nx, 3) of the nodes of the grid
        ``xs × ys`` (unit coordinates, each sorted ascending), in row-major (y, x) order."""
        xs = np.asarray(xs, dtype=float)
        ys = np.asarray(ys, dtype=float)
        nx, ny = len(xs), len(ys)
        simplex = np.full(nx * ny, -1, dtype=np.intp)
        corners = self.points[self.triangles]  # (ntri, 3, 2)
        lo = corners.min(axis=1)
        hi = corners.max(axis=1)
        pad = EPS * np.maximum(np.abs(lo), 1.0)
        i0 = np.searchsorted(xs, lo[:, 0] - pad[:, 0], side="left")
        i1 = np.searchsorted(xs, hi[:, 0] + pad[:, 0], side="right")
        j0 = np.searchsorted(ys, lo[:, 1] - pad[:, 1], side="left")
        j1 = np.searchsorted(ys, hi[:, 1] + pad[:, 1], side="right")
        wide = i1 - i0
        counts = np.maximum(wide, 0) * np.maximum(j1 - j0, 0)
        candidates = np.flatnonzero(counts)
        # Process triangles in batches whose candidate nodes fit a bounded scratch space.
        bounds = np.cumsum(counts[candidates])
        start = 0
        while start < len(candidates):
            stop = int(np.searchsorted(bounds, (bounds[start - 1] if start else 0) + SCAN_CHUNK, side="right"))
            stop = max(stop, start + 1)
            tris = candidates[start:stop]
            c = counts[tris]
            t = np.repeat(tris, c)
            offset = np.arange(c.sum()) - np.repeat(np.cumsum(c) - c, c)
            w = wide[t]
            i = i0[t] + offset % w
            j = j0[t] + offset // w
            b = barycentric(xs[i], ys[j], corners[t])
            hit = b.min(axis=1) >= -EPS
            simplex[j[hit] * nx + i[hit]] = t[hit]
            start = stop
        bary = np.full((nx * ny, 3), np.nan)
        found = np.flatnonzero(simplex >= 0)
        if len(found):
            gx = xs[found % nx]
            gy = ys[found // nx]
            bary[found] = barycentric(gx, gy, corners[simplex[found]])
        return simplex, bary
