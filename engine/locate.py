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
  evaluates): scan conversion, each grid row crossing a triangle contributes the run of nodes
  between the triangle's edges, with no walk at all.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from engine import bezier
from engine.triangulation import Triangulation

#: barycentric tolerance: points this far outside an edge (relative) still count as inside
EPS = 1e-10
#: (triangle, grid row) pairs handled per vectorised pass of the grid scan
SCAN_CHUNK = 1 << 20
#: grid nodes whose barycentric coordinates are computed per pass
BARY_CHUNK = 1 << 15
#: absolute slack (unit coordinates, extent ~1) so grid nodes on an edge are not missed
GRID_PAD = 1e-12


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

    @cached_property
    def _scan_table(self) -> dict[str, np.ndarray]:
        """Per triangle, its corners sorted by y (y0 ≤ y1 ≤ y2) and the inverse slopes dx/dy
        of its edges: the grid-independent part of the scan, kept for the next grid (views
        redraw the same surface many times). Horizontal edges get slope 0 (never used)."""
        order = np.argsort(self.points[:, 1][self.triangles], axis=1, kind="stable")
        corner = np.take_along_axis(self.triangles, order, axis=1)
        x = [np.ascontiguousarray(self.points[corner[:, k], 0]) for k in range(3)]
        y = [np.ascontiguousarray(self.points[corner[:, k], 1]) for k in range(3)]

        def slope(a: int, b: int) -> np.ndarray:
            rise = y[b] - y[a]
            return np.where(rise > 0, (x[b] - x[a]) / np.where(rise > 0, rise, 1.0), 0.0)

        return {"x0": x[0], "x1": x[1], "y0": y[0], "y1": y[1], "y2": y[2],
                "s01": slope(0, 1), "s02": slope(0, 2), "s12": slope(1, 2)}

    def locate_grid(self, xs: np.ndarray, ys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Triangle (ny·nx,) and barycentric coordinates (ny·nx, 3) of the nodes of the grid
        ``xs × ys`` (unit coordinates, each sorted ascending), in row-major (y, x) order.

        Scan conversion: for every triangle and every grid row y_j crossing it, the row meets
        the triangle in the interval between the crossings of two of its edges,
        ``x = x_a + (y_j − y_a)(x_b − x_a)/(y_b − y_a)``; the grid nodes in that interval are
        the triangle's, found by binary search in ``xs`` (by arithmetic when the axis is evenly
        spaced, as ``numpy.linspace`` makes it). Each inside node is visited about
        once (twice on shared edges), with no walk and no point-in-triangle tests.
        """
        xs = np.asarray(xs, dtype=float)
        ys = np.asarray(ys, dtype=float)
        nx, ny = len(xs), len(ys)
        simplex = np.full(nx * ny, -1, dtype=np.intp)
        table = self._scan_table
        x_axis, y_axis = _Axis(xs), _Axis(ys)
        j0 = y_axis.first_not_below(table["y0"] - GRID_PAD)
        rows = np.maximum(y_axis.count_not_above(table["y2"] + GRID_PAD) - j0, 0)
        crossing = np.flatnonzero(rows)
        bounds = np.cumsum(rows[crossing])
        start = 0
        while start < len(crossing):  # batches of at most SCAN_CHUNK (triangle, row) pairs
            done = bounds[start - 1] if start else 0
            stop = max(int(np.searchsorted(bounds, done + SCAN_CHUNK, side="right")), start + 1)
            tris = crossing[start:stop]
            r = rows[tris]
            t = np.repeat(tris, r)
            j = j0[t] + np.arange(len(t)) - np.repeat(np.cumsum(r) - r, r)
            left, right = _row_interval(table, t, ys[j])
            i0 = x_axis.first_not_below(left - GRID_PAD)
            count = np.maximum(x_axis.count_not_above(right + GRID_PAD) - i0, 0)
            first = j * nx + i0
            node = np.repeat(first, count) + np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
            simplex[node] = np.repeat(t, count)
            start = stop
        bary = np.full((nx * ny, 3), np.nan)
        found = np.flatnonzero(simplex >= 0)
        for start in range(0, len(found), BARY_CHUNK):  # cache-sized passes
            nodes = found[start : start + BARY_CHUNK]
            corners = self.points[self.triangles[simplex[nodes]]]
            bary[nodes] = barycentric(xs[nodes % nx], ys[nodes // nx], corners)
        return simplex, bary


class _Axis:
    """Index arithmetic on a sorted grid axis: ``numpy.searchsorted`` in general, a division
    when the nodes are evenly spaced (the grids of views, reports and ``bezsurf grid``)."""

    def __init__(self, nodes: np.ndarray):
        self.nodes = nodes
        n = len(nodes)
        self.step = (nodes[-1] - nodes[0]) / (n - 1) if n > 1 else 0.0
        even = np.arange(n) * self.step + nodes[0]
        span = abs(nodes[-1] - nodes[0]) if n > 1 else 0.0
        self.even = n > 1 and self.step > 0 and bool(np.all(np.abs(even - nodes) <= 1e-14 * max(span, 1.0)))

    def first_not_below(self, values: np.ndarray) -> np.ndarray:
        """Index of the first node ≥ value (``searchsorted(side="left")``)."""
        if not self.even:
            return np.searchsorted(self.nodes, values, side="left")
        k = np.ceil((values - self.nodes[0]) / self.step)
        return np.clip(k, 0, len(self.nodes)).astype(np.intp)

    def count_not_above(self, values: np.ndarray) -> np.ndarray:
        """Number of nodes ≤ value (``searchsorted(side="right")``)."""
        if not self.even:
            return np.searchsorted(self.nodes, values, side="right")
        k = np.floor((values - self.nodes[0]) / self.step) + 1
        return np.clip(k, 0, len(self.nodes)).astype(np.intp)


def _row_interval(table: dict[str, np.ndarray], t: np.ndarray, row: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where the line y = row crosses triangle t: between its long edge (y0 → y2), which every
    row of the triangle crosses, and the short edge on the row's side of y1."""
    y0, y1 = table["y0"][t], table["y1"][t]
    x0, x1 = table["x0"][t], table["x1"][t]
    long_edge = x0 + (row - y0) * table["s02"][t]
    below = row < y1
    short_edge = np.where(below, x0 + (row - y0) * table["s01"][t], x1 + (row - y1) * table["s12"][t])
    return np.minimum(long_edge, short_edge), np.maximum(long_edge, short_edge)
