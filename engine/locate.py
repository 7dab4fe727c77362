"""Point location: which triangle holds each query point, and its barycentric coordinates.

Barycentric coordinates follow the paper's Eq. 9–11 (Cramer's rule, :func:`engine.bezier.barycentric`).

Two locators, both vectorised over all queries:

* :meth:`Locator.locate` for arbitrary points: a *visibility walk* (step across the edge whose
  barycentric coordinate is most negative until all are ≥ 0), run for every query at once, each
  starting from a triangle found in a uniform bucket grid over the sites. From a nearby start a
  walk takes a few steps, so the cost is O(m) whatever the order of the queries — unlike scipy's
  ``find_simplex``, which walks from the previous answer and pays O(√n) per random query.
  On a Delaunay triangulation the most-negative rule never cycles. A point beyond a hull edge
  is outside the convex hull (simplex −1, NaN values) unless it lies within the hull
  *tolerance* (below) of the hull: then it belongs to the nearest boundary triangle, at the
  nearest point of its hull edge. A mesh whose flat hull triangles were dropped
  (:mod:`engine.triangulation`) is not quite convex, and a walk may meet its boundary at such a
  notch while the point is inside: points inside every hull line are therefore first searched
  for among the triangles at their nearest sites, and only those no triangle holds are snapped.
* :meth:`Locator.scan_grid` for the nodes of a rectilinear grid (what every view and report
  evaluates): scan conversion, each grid row crossing a triangle contributes the run of nodes
  between the triangle's edges, with no walk at all, and barycentric coordinates that are
  affine along the run. It yields bounded chunks in triangle order, so the caller evaluates
  each chunk while it is in cache; :meth:`Locator.locate_grid` collects them for the whole grid.
"""

from __future__ import annotations

from functools import cached_property
from typing import Iterator

import numpy as np

from engine import bezier
from engine.triangulation import HULL_ULPS, Triangulation, hull_tolerance  # noqa: F401 (the closed hull's tolerance, re-exported)

#: barycentric tolerance: points this far outside an edge (relative) still count as inside
EPS = 1e-10
#: (triangle, grid row) pairs handled per vectorised pass of the grid scan (a few dozen
#: arrays of this length: small enough to stay in cache, measured best at 1e4-1e5 sites)
SCAN_CHUNK = 1 << 14
#: grid nodes per chunk of :meth:`Locator.scan_grid`: about 16 arrays of this length are live
#: while a scheme evaluates a chunk, 2 MiB at 16384, which stays in a core's L2 cache
NODE_CHUNK = 1 << 14
#: how far (unit coordinates, in which the sites span about 1) outside a triangle's rows and row
#: intervals the grid scan still takes a node as the triangle's: the rounding of the interval
#: arithmetic itself, so that a node on a shared edge is never lost between two triangles. Not
#: the hull's tolerance, which grows with the coordinates' magnitude (16 ulps of 1e13 over an
#: extent of 4: 0.009, a fifth of a triangle): nodes that far outside a small triangle took its
#: patch extrapolated, 81 off data of range 5 where ``surf(x, y)`` was right; the nodes in the
#: hull's band are found and snapped to the hull afterwards, as :meth:`Locator.locate` does
SCAN_SLACK = 64 * np.finfo(float).eps
#: candidate points × hull edges compared per pass when snapping points to the hull
SNAP_CHUNK = 1 << 20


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
        self.tolerance = hull_tolerance(triangulation)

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

    @cached_property
    def _box(self) -> tuple[np.ndarray, np.ndarray]:
        """The sites' bounding box widened by twice the hull tolerance: no point outside it is
        within the tolerance of the hull."""
        reach = 2 * self.tolerance
        return self.points.min(axis=0) - reach, self.points.max(axis=0) + reach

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
        # NaN queries, and points farther than the hull tolerance beyond the sites' bounding box
        # (so beyond the hull), stay outside: no walk, and no cast to a bucket index of 1e300
        low, high = self._box
        active = np.flatnonzero((px >= low[0]) & (px <= high[0]) & (py >= low[1]) & (py <= high[1]))
        current = table.ravel()[self._cells(px[active], py[active], lo, size, side)]
        near_hull: list[np.ndarray] = []
        for _ in range(4 * side + 64):
            if not len(active):
                break
            corners = self.points[self.triangles[current]]
            b = barycentric(px[active], py[active], corners)
            worst = np.argmin(b, axis=1)
            # Beyond a hull edge, a point is outside the triangulation, or on it within the
            # tolerance: decided after the walk (_closed_hull). Inside a thin boundary triangle by
            # the barycentric tolerance but farther than the hull tolerance beyond its hull edge
            # counts as beyond too, so the two tolerances never disagree.
            beyond = (b < 0) & (self.neighbors[current] < 0)
            flagged = np.flatnonzero(beyond.any(axis=1))
            too_far = np.zeros(len(active), dtype=bool)
            if len(flagged):
                gap = np.where(beyond[flagged], -b[flagged], 0.0) * _heights(corners[flagged])
                too_far[flagged] = gap.max(axis=1) > self.tolerance
            inside = (b[np.arange(len(active)), worst] >= -EPS) & ~too_far
            simplex[active[inside]] = current[inside]
            bary[active[inside]] = b[inside]
            across = self.neighbors[current, worst]
            beyond_hull = ((beyond & (b < -EPS)).any(axis=1) & ~inside) | too_far
            near_hull.append(active[beyond_hull])
            walking = ~inside & ~beyond_hull
            active, current = active[walking], across[walking]
        if len(active):  # pathological rounding: let Qhull's robust search settle the rest
            found = self.triangulation.delaunay.find_simplex(np.column_stack([px[active], py[active]]))
            ok = found >= 0
            simplex[active[ok]] = found[ok]
            bary[active[ok]] = barycentric(px[active[ok]], py[active[ok]], self.points[self.triangles[found[ok]]])
            near_hull.append(active[~ok])
        if near_hull:
            candidates = np.concatenate(near_hull)
            candidates = candidates[self._within_hull_lines(px[candidates], py[candidates])]
            if len(candidates):
                # inside every hull line: on the closed hull, or inside the mesh after a walk that
                # met its boundary at a notch of rounding depth (a flat hull triangle dropped,
                # engine.triangulation), which a straight walk cannot cross back. The robust search
                # settles those first: snapped to the nearby notch's edge instead, a site on a thin
                # triangle missed its own value by 2e-3 of the data's range
                found = self.triangulation.delaunay.find_simplex(np.column_stack([px[candidates], py[candidates]]),
                                                                 tol=EPS)
                ok = found >= 0
                inner = candidates[ok]
                simplex[inner] = found[ok]
                bary[inner] = barycentric(px[inner], py[inner], self.points[self.triangles[found[ok]]])
                rest = candidates[~ok]
                simplex[rest], bary[rest] = self.snap_to_hull(px[rest], py[rest])
        _exact_at_corners(simplex, bary, px, py, self.points[self.triangles[np.maximum(simplex, 0)]])
        return simplex, bary

    @cached_property
    def _hull_lines(self) -> np.ndarray:
        """(h, 3) outward unit normals and offsets of the convex hull's edges (Qhull's
        ``ConvexHull``, which merges collinear sites: its edges are convex, unlike the chain of
        tiny triangulation edges along sites on a line, whose lines rounding tilts)."""
        from scipy.spatial import ConvexHull

        return ConvexHull(self.points).equations

    def _within_hull_lines(self, px: np.ndarray, py: np.ndarray) -> np.ndarray:
        """Which points are within :attr:`tolerance` of the inner side of every hull line: a
        cheap bound (the distance to a convex polygon is at least the largest of these) that
        leaves :meth:`snap_to_hull` only the points that may be on the closed hull."""
        lines = self._hull_lines
        keep = np.empty(len(px), dtype=bool)
        step = max(1, SNAP_CHUNK // len(lines))
        for start in range(0, len(px), step):
            rows = slice(start, start + step)
            signed = np.outer(px[rows], lines[:, 0]) + np.outer(py[rows], lines[:, 1]) + lines[:, 2]
            keep[rows] = signed.max(axis=1) <= self.tolerance
        return keep

    @cached_property
    def _hull_edges(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(triangle, local edge k, first end, second end) of every hull edge: the edge of
        triangle t opposite its vertex k runs from vertex (k+1)%3 to (k+2)%3."""
        t, k = np.nonzero(self.neighbors < 0)
        first = self.points[self.triangles[t, (k + 1) % 3]]
        second = self.points[self.triangles[t, (k + 2) % 3]]
        return t, k, first, second

    def snap_to_hull(self, px: np.ndarray, py: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Points within :attr:`tolerance` of the hull (unit coordinates): the boundary triangle
        of the nearest hull edge and the barycentric coordinates of the nearest point on that
        edge; farther points get triangle −1 (and NaN coordinates).

        Compares every point with every hull edge (in bounded passes): it is called only for the
        few points the walk found just beyond a hull edge's line.
        """
        t, k, first, second = self._hull_edges
        m = len(px)
        simplex = np.full(m, -1, dtype=np.intp)
        bary = np.full((m, 3), np.nan)
        direction = second - first
        step = max(1, SNAP_CHUNK // max(len(t), 1))
        for start in range(0, m, step):
            rows = slice(start, start + step)
            rel = np.stack([px[rows], py[rows]], axis=-1)[:, None, :] - first[None]  # (c, h, 2)
            s, distance2 = nearest_on_segments(rel, direction)
            nearest = np.argmin(distance2, axis=1)
            c = np.arange(len(nearest))
            ok = distance2[c, nearest] <= self.tolerance**2
            edge = nearest[ok]
            index = np.arange(m)[rows][ok]
            simplex[index] = t[edge]
            bary[index] = edge_coordinates(k[edge], s[c, nearest][ok])
        return simplex, bary

    @cached_property
    def _scan_table(self) -> dict[str, np.ndarray]:
        r"""The grid-independent part of the scan, kept for the next grid (views redraw the same
        surface many times): 14 float64 per triangle, ~112 bytes (about 220 bytes per site).

        * For the row intervals: the corners sorted by y (``x0, x1, y0, y1, y2``, with
          :math:`y_0 \le y_1 \le y_2`) and the inverse slopes dx/dy of the edges
          (``s01, s02, s12``); horizontal edges get slope 0 (never used).
        * For the barycentric coordinates: the first corner :math:`V_1` of the triangle in the
          triangulation's own vertex order (``px, py``) and the constant gradients
          :math:`\nabla v, \nabla w` (``vx, vy, wx, wy``, :func:`engine.bezier.barycentric_gradients`),
          so that :math:`v(P) = \nabla v\cdot(P - V_1)`, :math:`w(P) = \nabla w\cdot(P - V_1)`,
          :math:`u = 1 - v - w`. Taken relative to a corner, the products are at most about
          the triangle's aspect ratio and lose no digits to large coordinates.
        """
        order = np.argsort(self.points[:, 1][self.triangles], axis=1, kind="stable")
        corner = np.take_along_axis(self.triangles, order, axis=1)
        x = [np.ascontiguousarray(self.points[corner[:, k], 0]) for k in range(3)]
        y = [np.ascontiguousarray(self.points[corner[:, k], 1]) for k in range(3)]

        def slope(a: int, b: int) -> np.ndarray:
            rise = y[b] - y[a]
            return np.where(rise > 0, (x[b] - x[a]) / np.where(rise > 0, rise, 1.0), 0.0)

        table = {"x0": x[0], "x1": x[1], "y0": y[0], "y1": y[1], "y2": y[2],
                 "s01": slope(0, 1), "s02": slope(0, 2), "s12": slope(1, 2)}
        first = self.points[self.triangles[:, 0]]
        table["px"], table["py"] = np.ascontiguousarray(first[:, 0]), np.ascontiguousarray(first[:, 1])
        slopes = (("vx", 1, 0), ("vy", 1, 1), ("wx", 2, 0), ("wy", 2, 1))
        for name, _, _ in slopes:
            table[name] = np.empty(len(self.triangles))
        for start in range(0, len(self.triangles), bezier.BUILD_CHUNK):  # bounded temporaries
            rows = slice(start, start + bezier.BUILD_CHUNK)
            grad = bezier.barycentric_gradients(self.points[self.triangles[rows]])
            for name, a, d in slopes:
                table[name][rows] = grad[:, a, d]
        return table

    def scan_grid(self, xs: np.ndarray, ys: np.ndarray) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        r"""The grid nodes inside the closed hull, in chunks: ``(nodes, simplex, bary)``.

        The nodes in the triangles (:meth:`_scan_triangles`), then those a scan conversion of
        a thin band around each hull edge finds within :attr:`tolerance` of the hull and not
        yet reported, snapped to it (:meth:`snap_to_hull`): the same closed hull as
        :meth:`locate`'s, so ``surf.grid`` and ``surf(x, y)`` agree on which nodes are outside.
        """
        # nodes far beyond the sites (or ±inf: 1e300 on data 1e-9 across) are clamped to a unit
        # past the bounding box, where they stay outside, and the scan's arithmetic stays finite
        low, high = self._box
        xs = np.clip(np.asarray(xs, dtype=float), low[0] - 1.0, high[0] + 1.0)
        ys = np.clip(np.asarray(ys, dtype=float), low[1] - 1.0, high[1] + 1.0)
        covered = np.zeros(len(xs) * len(ys), dtype=bool)
        for nodes, triangles, coordinates in self._scan_triangles(xs, ys):
            covered[nodes] = True
            yield nodes, triangles, coordinates
        near = self._near_hull_nodes(xs, ys)
        near = near[~covered[near]]
        if len(near):
            triangles, coordinates = self.snap_to_hull(xs[near % len(xs)], ys[near // len(xs)])
            ok = triangles >= 0
            if ok.any():
                yield near[ok], triangles[ok], coordinates[ok]

    def _near_hull_nodes(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """Grid nodes (row-major indices) within :attr:`tolerance` of a hull edge's segment, or a
        little more: in each grid row, the interval where the band of half-width ``tolerance``
        around the edge's line crosses the row, clipped to the edge's padded bounding box."""
        _, _, first, second = self._hull_edges
        tol = self.tolerance
        x_axis, y_axis = _Axis(xs), _Axis(ys)
        j0 = y_axis.first_not_below(np.minimum(first[:, 1], second[:, 1]) - tol)
        rows = np.maximum(y_axis.count_not_above(np.maximum(first[:, 1], second[:, 1]) + tol) - j0, 0)
        edge = np.repeat(np.arange(len(first)), rows)
        j = j0[edge] + np.arange(len(edge)) - np.repeat(np.cumsum(rows) - rows, rows)
        row = ys[j]
        dx, dy = (second - first)[edge].T
        steep = dy != 0
        safe_dy = np.where(steep, dy, 1.0)
        crossing = first[edge, 0] + (row - first[edge, 1]) * dx / safe_dy
        half_width = np.where(steep, tol * np.hypot(dx, dy) / np.abs(safe_dy), np.inf)
        lo = np.maximum(np.minimum(first[edge, 0], second[edge, 0]) - tol, crossing - half_width)
        hi = np.minimum(np.maximum(first[edge, 0], second[edge, 0]) + tol, crossing + half_width)
        i0 = x_axis.first_not_below(lo)
        count = np.maximum(x_axis.count_not_above(hi) - i0, 0)
        nodes = np.repeat(j * len(xs) + i0 - (np.cumsum(count) - count), count) + np.arange(int(count.sum()))
        return np.unique(nodes)

    def _scan_triangles(self, xs: np.ndarray, ys: np.ndarray) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        r"""The grid nodes inside the triangles, in chunks: ``(nodes, simplex, bary)``.

        ``xs`` and ``ys`` are the grid axes in unit coordinates, each sorted ascending; node
        ``j·len(xs) + i`` is :math:`(x_i, y_j)`. Each chunk holds at most :data:`NODE_CHUNK`
        nodes with their triangles and barycentric coordinates (``bary`` (m, 3), a transposed
        view of a contiguous (3, m) array, so each coordinate is one contiguous row). The
        chunks follow the triangles in index order, and a triangle's nodes are consecutive:
        what a scheme gathers per node comes from a small, contiguous range of its tables.
        A node on an edge shared by two triangles is reported by both (rare off a lattice;
        both give the same value up to rounding, since every scheme is at least C0).

        Scan conversion: every grid row :math:`y_j` crossing a triangle meets it in the interval
        between the crossings of two of its edges,
        :math:`x = x_a + (y_j - y_a)(x_b - x_a)/(y_b - y_a)`; the nodes in that interval are
        the triangle's, found by index arithmetic on evenly spaced axes (binary search
        otherwise), so there is no walk and no point-in-triangle test. Along such a *segment*
        the barycentric coordinates are affine in :math:`x`: with :math:`x_f` the segment's
        first node,

        .. math::

            v(x_i, y_j) = v(x_f, y_j) + \partial_x v\,(x_i - x_f), \qquad
            v(x_f, y_j) = \nabla v\cdot\bigl((x_f, y_j) - V_1\bigr),

        and the same for :math:`w`, with :math:`u = 1 - v - w` (:attr:`_scan_table`). The
        per-segment numbers are computed once per segment and spread to its nodes, instead of
        gathering three corners per node for Cramer's rule; they agree with
        :func:`barycentric` to a few units of rounding times the triangle's aspect ratio.
        Segments holding no node (most of them once triangles are smaller than the grid
        spacing) are dropped before anything per node is done.
        """
        xs = np.asarray(xs, dtype=float)
        ys = np.asarray(ys, dtype=float)
        nx = len(xs)
        table = self._scan_table
        slack = min(self.tolerance, SCAN_SLACK)
        x_axis, y_axis = _Axis(xs), _Axis(ys)
        j0 = y_axis.first_not_below(table["y0"] - slack)
        rows = np.maximum(y_axis.count_not_above(table["y2"] + slack) - j0, 0)
        crossing = np.flatnonzero(rows)
        bounds = np.cumsum(rows[crossing])
        start = 0
        while start < len(crossing):  # batches of at most SCAN_CHUNK (triangle, row) pairs
            done = bounds[start - 1] if start else 0
            stop = max(int(np.searchsorted(bounds, done + SCAN_CHUNK, side="right")), start + 1)
            tris = crossing[start:stop]
            start = stop
            r = rows[tris]
            t = np.repeat(tris, r)
            j = j0[t] + np.arange(len(t)) - np.repeat(np.cumsum(r) - r, r)
            row = ys[j]
            left, right = _row_interval(table, t, row)
            i0 = x_axis.first_not_below(left - slack)
            count = x_axis.count_not_above(right + slack) - i0
            keep = np.flatnonzero(count > 0)
            if not len(keep):
                continue
            t, j, row, i0, count = t[keep], j[keep], row[keep], i0[keep], count[keep]
            # per segment: v and w at its first node, and their slopes along the row
            x_first = xs[i0]
            dx, dy = x_first - table["px"][t], row - table["py"][t]
            v_slope, w_slope = table["vx"][t], table["wx"][t]
            v_first = v_slope * dx + table["vy"][t] * dy
            w_first = w_slope * dx + table["wy"][t] * dy
            ends = np.cumsum(count)
            # node p (numbered across the batch) of segment s is i0[s] + p - (ends[s] - count[s])
            offset = ends - count
            node_offset = j * nx + i0 - offset
            i_offset = i0 - offset
            first_segment = 0
            while first_segment < len(t):  # chunks of at most NODE_CHUNK nodes
                before = int(ends[first_segment - 1]) if first_segment else 0
                last = max(int(np.searchsorted(ends, before + NODE_CHUNK, side="right")), first_segment + 1)
                p = np.arange(before, int(ends[last - 1]))
                seg = np.repeat(np.arange(first_segment, last), count[first_segment:last])
                nodes = np.take(node_offset, seg) + p
                step = np.take(xs, np.take(i_offset, seg) + p) - np.take(x_first, seg)
                lam = np.empty((3, len(p)))
                np.multiply(np.take(v_slope, seg), step, out=lam[1])
                lam[1] += np.take(v_first, seg)
                np.multiply(np.take(w_slope, seg), step, out=lam[2])
                lam[2] += np.take(w_first, seg)
                np.subtract(1.0, lam[1], out=lam[0])
                lam[0] -= lam[2]
                yield nodes, np.take(t, seg), lam.T
                first_segment = last

    def locate_grid(self, xs: np.ndarray, ys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Triangle (ny·nx,) (−1 outside the hull) and barycentric coordinates (ny·nx, 3) of
        the nodes of the grid ``xs × ys`` (unit coordinates, each sorted ascending), in
        row-major (y, x) order: :meth:`scan_grid` gathered into whole-grid arrays (a node on a
        shared edge keeps the last triangle reporting it). :meth:`Surface.grid` uses the
        chunks directly and never holds these (ny·nx, 3) arrays.
        """
        size = len(xs) * len(ys)
        simplex = np.full(size, -1, dtype=np.intp)
        bary = np.full((size, 3), np.nan)
        for nodes, triangles, coordinates in self.scan_grid(xs, ys):
            simplex[nodes] = triangles
            bary[nodes] = coordinates
        return simplex, bary


def nearest_on_segments(rel: np.ndarray, direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(along, distance²)`` of points from segments ``first + s·direction``, 0 ≤ s ≤ 1, given
    ``rel = point − first`` (broadcasting over leading axes): the nearest point's ``s`` and
    the squared distance to it."""
    length2 = np.maximum(np.einsum("...d,...d->...", direction, direction), np.finfo(float).tiny)
    along = np.clip(np.einsum("...d,...d->...", rel, direction) / length2, 0.0, 1.0)
    gap = rel - along[..., None] * direction
    return along, np.einsum("...d,...d->...", gap, gap)


def edge_coordinates(k: np.ndarray, along: np.ndarray) -> np.ndarray:
    """(m, 3) barycentric coordinates of the points at ``along`` on edge ``k`` of their
    triangles (the edge from corner k + 1 to corner k + 2)."""
    coordinates = np.zeros((len(k), 3))
    rows = np.arange(len(k))
    coordinates[rows, (k + 1) % 3] = 1.0 - along
    coordinates[rows, (k + 2) % 3] = along
    return coordinates


def _exact_at_corners(simplex: np.ndarray, bary: np.ndarray, px: np.ndarray, py: np.ndarray,
                      corners: np.ndarray) -> None:
    """A query at a corner of its triangle gets exactly that corner's barycentric coordinates
    (Cramer's rule in a needle triangle is off by rounding × its aspect ratio, so a site would
    miss its own value by 1e-8 relative)."""
    at = (corners[..., 0] == px[:, None]) & (corners[..., 1] == py[:, None]) & (simplex >= 0)[:, None]
    rows = np.flatnonzero(at.any(axis=1))
    if len(rows):
        bary[rows] = at[rows].astype(float)


def _heights(corners: np.ndarray) -> np.ndarray:
    """(m, 3) heights of triangles (m, 3, 2): height k is the distance from corner k to the
    opposite edge, 2·area / |edge k|, so that −b_k·height_k is the distance beyond edge k."""
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    area2 = np.abs((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
    lengths = np.stack([np.hypot(*(c - b).T), np.hypot(*(a - c).T), np.hypot(*(b - a).T)], axis=1)
    return area2[:, None] / np.maximum(lengths, np.finfo(float).tiny)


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
