"""A triangulation the user gives (``reconstruct(..., triangles=...)`` or a scipy ``Delaunay``).

matplotlib's ``Triangulation`` takes any triangles, flat ones included, and terrain data come
with their own (breaklines, constrained triangulations from ``triangle``). Such a mesh need not
be Delaunay nor convex, so neither the visibility walk nor Qhull's ``find_simplex`` may be
relied on to locate points in it; :class:`BucketLocator` tests candidate triangles from a
uniform grid of cells instead, which is correct for any non-overlapping mesh.

Validation (:func:`check_triangles`), each failure a ``ValueError`` that says what to fix:

* shape (ntri, 3), integer indices in ``[0, n)``, three distinct vertices per triangle, no
  triangle listed twice;
* orientation: clockwise triangles are reordered counter-clockwise (matplotlib does the same);
  triangles of zero area (*flat*, up to rounding of the extent) are kept, so indices stay the
  user's, but never hold a point: a point on a flat triangle lies on the edges of its non-flat
  neighbours;
* overlaps: every edge is shared by at most two triangles, on opposite sides, and no two
  non-flat triangles overlap (their edges cross, or one holds the other's centroid), tested
  on the pairs that share a cell of the grid;
* every site is a vertex of a triangle, or an exact repeat of one with its value (merged):
  the surface on the mesh passes through its vertices only (:func:`vertices_only`).
"""

from __future__ import annotations

from functools import cached_property
from typing import Iterator

import numpy as np

from engine import validation
from engine.bezier import barycentric
from engine.locate import edge_coordinates, hull_tolerance, nearest_on_segments
from engine.triangulation import Sites, Triangulation, readonly

#: a triangle whose doubled area is below this times the squared extent is flat
FLAT = 1e-13
#: barycentric tolerance of :class:`BucketLocator` (as :data:`engine.locate.EPS`)
EPS = 1e-10


def check_triangles(triangles, n: int) -> np.ndarray:
    """Shape, indices, distinct vertices, no duplicates: the (ntri, 3) int array."""
    t = np.asarray(triangles)
    if t.ndim != 2 or t.shape[1] != 3 or len(t) == 0:
        raise ValueError(f"triangles must be an (ntri, 3) array of site indices, got shape {t.shape}")
    if not validation.holds_indices(t):
        raise ValueError("triangles must hold integer site indices")
    # the range in the given type, before the cast: a cast would wrap huge values (and warn)
    bad = np.flatnonzero(((t < 0) | (t >= n)).any(axis=1))
    if len(bad):
        raise ValueError(f"triangle {bad[0]} has a vertex index outside [0, {n}) ({t[bad[0]].tolist()}): "
                         "indices refer to the sites, counted from 0")
    t = t.astype(np.intp)
    repeated = np.flatnonzero((t[:, 0] == t[:, 1]) | (t[:, 1] == t[:, 2]) | (t[:, 0] == t[:, 2]))
    if len(repeated):
        raise ValueError(f"triangle {repeated[0]} repeats a vertex ({t[repeated[0]].tolist()})")
    key = np.sort(t, axis=1)
    _, first, counts = np.unique(key, axis=0, return_index=True, return_counts=True)
    if np.any(counts > 1):
        dup = first[np.argmax(counts > 1)]
        raise ValueError(f"triangle {dup} ({t[dup].tolist()}) is listed more than once")
    return t


def vertices_only(x: np.ndarray, y: np.ndarray, z: np.ndarray, triangles) -> np.ndarray | None:
    """Which sites a surface on ``triangles`` can keep: ``None`` when every site is a vertex of
    one, else the mask of the vertices, after checking that each other site repeats a vertex
    with its value (scipy's ``Delaunay`` leaves such repeats out of its simplices, as
    ``coplanar``), which the surface then passes through anyway.

    A surface on the given triangles is defined by their vertices alone: any other site lies in
    a triangle without being interpolated there (a site with z = 9 inside a mesh evaluated to 4.0
    at its own position, in silence), so it is a ``ValueError`` naming the site.
    """
    t = check_triangles(triangles, len(x))
    used = np.zeros(len(x), dtype=bool)
    used[t.ravel()] = True
    if used.all():
        return None
    lonely = np.flatnonzero(~used)
    vertices = np.flatnonzero(used)
    keys = x[vertices] + 1j * y[vertices]  # complex keys sort by x, then y: exact matching of points
    order = np.argsort(keys, kind="stable")
    wanted = x[lonely] + 1j * y[lonely]
    position = np.minimum(np.searchsorted(keys[order], wanted), len(order) - 1)
    twin = vertices[order[position]]
    repeat = keys[order][position] == wanted
    unsupported = np.flatnonzero(~(repeat & (z[lonely] == z[twin])))
    if len(unsupported):
        k = unsupported[0]
        site = int(lonely[k])
        if repeat[k]:
            raise ValueError(f"sites {int(twin[k])} and {site} share (x, y) but not z, and site {site} is a vertex "
                             "of no given triangle: remove it, or average the two values first")
        raise ValueError(f"{len(unsupported)} site(s) are a vertex of no given triangle (first: site {site} at "
                         f"(x, y) = ({x[site]:.6g}, {y[site]:.6g})): the surface on these triangles would not pass "
                         "through them; add them to the mesh or remove them")
    return used


def given_triangulation(sites: Sites, triangles) -> "GivenTriangulation":
    """Validate ``triangles`` on ``sites`` (see the module docstring) and build the mesh."""
    t = check_triangles(triangles, sites.npoints).copy()
    p = sites.unit_points
    v = p[t]
    area = (v[:, 1, 0] - v[:, 0, 0]) * (v[:, 2, 1] - v[:, 0, 1]) - (v[:, 1, 1] - v[:, 0, 1]) * (v[:, 2, 0] - v[:, 0, 0])
    extent = float(np.max(p.max(axis=0) - p.min(axis=0)))
    flat = np.abs(area) <= FLAT * extent * extent
    if flat.all():
        raise ValueError("every given triangle is flat (zero area): there is no surface to build")
    clockwise = (area < 0) & ~flat
    t[clockwise] = t[clockwise][:, [0, 2, 1]]
    neighbors = _neighbors(t, flat)
    _check_overlaps(p, t, flat)
    return GivenTriangulation(sites, t, neighbors, flat)


def _neighbors(t: np.ndarray, flat: np.ndarray) -> np.ndarray:
    """``neighbors[t, i]``: the triangle across the edge opposite vertex i, or -1; raises if an
    edge has more than two triangles, or two on the same side (overlapping)."""
    ntri = len(t)
    a = np.concatenate([t[:, 1], t[:, 2], t[:, 0]])  # edge opposite vertex 0, 1, 2: (a -> b)
    b = np.concatenate([t[:, 2], t[:, 0], t[:, 1]])
    tri = np.tile(np.arange(ntri), 3)
    opposite = np.repeat(np.arange(3), ntri)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    order = np.lexsort((hi, lo))
    lo, hi, a, tri, opposite = lo[order], hi[order], a[order], tri[order], opposite[order]
    same = (lo[1:] == lo[:-1]) & (hi[1:] == hi[:-1])
    triple = same[1:] & same[:-1]
    if triple.any():
        k = np.flatnonzero(triple)[0] + 1
        raise ValueError(f"the edge ({lo[k]}, {hi[k]}) belongs to three or more triangles: they overlap")
    neighbors = np.full((ntri, 3), -1, dtype=np.intp)
    k = np.flatnonzero(same)
    t1, t2 = tri[k], tri[k + 1]
    # counter-clockwise triangles on opposite sides traverse their shared edge in opposite
    # directions; the same direction means one folds over the other
    folded = (a[k] == a[k + 1]) & ~flat[t1] & ~flat[t2]
    if folded.any():
        j = np.flatnonzero(folded)[0]
        raise ValueError(f"triangles {t1[j]} and {t2[j]} lie on the same side of their shared edge "
                         f"({lo[k[j]]}, {hi[k[j]]}): they overlap")
    neighbors[t1, opposite[k]] = t2
    neighbors[t2, opposite[k + 1]] = t1
    return neighbors


def _cells(points: np.ndarray, t: np.ndarray, keep: np.ndarray):
    """A uniform grid of about one triangle a cell: (lo, size, side, indptr, members) with the
    triangles ``keep`` whose bounding boxes meet each cell."""
    lo = points.min(axis=0)
    hi = points.max(axis=0)
    idx = np.flatnonzero(keep)
    side = max(1, int(np.sqrt(len(idx))))
    size = np.maximum((hi - lo) / side, np.finfo(float).tiny)
    v = points[t[idx]]
    indptr, members = _boxes_in_cells(lo, size, side, v.min(axis=1), v.max(axis=1))
    return lo, size, side, indptr, idx[members]


def _boxes_in_cells(lo: np.ndarray, size: np.ndarray, side: int, low: np.ndarray, high: np.ndarray):
    """CSR ``(indptr, members)`` of the boxes ``low``–``high`` (k, 2) in the cells of the grid
    ``lo``, ``size``, ``side``: box i is a member of every cell it meets (clipped to the grid)."""
    first = np.clip(np.floor((low - lo) / size), 0, side - 1).astype(np.intp)  # (k, 2)
    last = np.clip(np.floor((high - lo) / size), 0, side - 1).astype(np.intp)
    nx, ny = last[:, 0] - first[:, 0] + 1, last[:, 1] - first[:, 1] + 1
    count = nx * ny
    owner = np.repeat(np.arange(len(low)), count)
    local = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    cx = first[owner, 0] + local % nx[owner]
    cy = first[owner, 1] + local // nx[owner]
    cell = cy * side + cx
    order = np.argsort(cell, kind="stable")
    indptr = np.zeros(side * side + 1, dtype=np.intp)
    np.add.at(indptr, cell + 1, 1)
    return np.cumsum(indptr), owner[order]


def _check_overlaps(points: np.ndarray, t: np.ndarray, flat: np.ndarray) -> None:
    """No two non-flat triangles overlap: tested on the pairs that share a cell."""
    lo, size, side, indptr, members = _cells(points, t, ~flat)
    counts = np.diff(indptr)
    # all pairs within each cell
    rows = []
    for c in np.flatnonzero(counts > 1):
        m = members[indptr[c]:indptr[c + 1]]
        i, j = np.triu_indices(len(m), 1)
        rows.append(np.column_stack([m[i], m[j]]))
    if not rows:
        return
    pairs = np.unique(np.sort(np.concatenate(rows), axis=1), axis=0)
    for start in range(0, len(pairs), 1 << 15):
        p1, p2 = pairs[start:start + (1 << 15)].T
        a, b = points[t[p1]], points[t[p2]]  # (m, 3, 2)
        extent = np.maximum(np.ptp(a.reshape(-1, 6)[:, ::2], axis=1), np.ptp(a.reshape(-1, 6)[:, 1::2], axis=1))
        # centroid of one strictly inside the other
        inside = np.zeros(len(p1), dtype=bool)
        for u, w in ((a, b), (b, a)):
            lam = barycentric(w.mean(axis=1), u)
            inside |= lam.min(axis=1) > 1e-9
        # proper crossings of an edge of one with an edge of the other
        for i in range(3):
            for j in range(3):
                p, q = a[:, i], a[:, (i + 1) % 3]
                r, s = b[:, j], b[:, (j + 1) % 3]
                d1 = _cross(q - p, r - p)
                d2 = _cross(q - p, s - p)
                d3 = _cross(s - r, p - r)
                d4 = _cross(s - r, q - r)
                tol = 1e-12 * extent * extent
                inside |= (d1 * d2 < -tol * tol) & (d3 * d4 < -tol * tol) & (np.abs(d1) > tol) & (np.abs(d2) > tol) \
                    & (np.abs(d3) > tol) & (np.abs(d4) > tol)
        if inside.any():
            k = np.flatnonzero(inside)[0]
            raise ValueError(f"triangles {p1[k]} and {p2[k]} overlap: a triangulation's triangles may share "
                             "edges and vertices but not area")


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]


class GivenTriangulation(Triangulation):
    """A :class:`Triangulation` from the user's triangles: the same attributes, no Qhull
    object (``delaunay`` is None), ``flat`` marks zero-area triangles."""

    def __init__(self, sites: Sites, triangles: np.ndarray, neighbors: np.ndarray, flat: np.ndarray):
        Sites.__init__(self, sites.x, sites.y, sites.unit_points, sites.normalization)
        self.delaunay = None
        self._triangles = readonly(triangles)
        self._neighbors = readonly(neighbors)
        self.flat = readonly(flat)

    @cached_property
    def vertex_neighbors(self) -> tuple[np.ndarray, np.ndarray]:
        e = self.edges
        both = np.concatenate([e, e[:, ::-1]])
        both = both[np.lexsort((both[:, 1], both[:, 0]))]
        indptr = np.searchsorted(both[:, 0], np.arange(self.npoints + 1))
        return readonly(indptr), readonly(both[:, 1].copy())

    def __repr__(self) -> str:
        return f"GivenTriangulation(npoints={self.npoints}, ntriangles={self.ntriangles}, flat={int(self.flat.sum())})"


class BucketLocator:
    """Point location in any non-overlapping mesh: each point tests the non-flat triangles whose
    bounding boxes meet its cell and takes the one where its smallest barycentric coordinate
    is largest (≥ −``EPS``).

    The mesh is closed, as :class:`engine.locate.Locator`'s hull is: a point no triangle holds
    but within the hull tolerance (:func:`engine.locate.hull_tolerance`, a few rounding errors
    of the coordinates) of a boundary edge belongs to that edge's triangle, at the nearest
    point of the edge; so points computed on a boundary edge in the user's coordinates,
    ``(1 - t)·P[a] + t·P[b]``, evaluate at UTM offsets too. A boundary edge is one with no
    triangle across it, or only a flat one (which holds no point); holes have boundary edges
    as the outside does. Farther points are outside (simplex −1).
    """

    def __init__(self, triangulation: GivenTriangulation):
        self.triangulation = triangulation
        self.points = triangulation.unit_points
        self.triangles = triangulation.triangles
        self.tolerance = hull_tolerance(triangulation)
        self._grid = _cells(self.points, self.triangles, ~np.asarray(triangulation.flat))

    @cached_property
    def _boundary(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(triangle, local edge k, first end, second end, indptr, members) of the boundary
        edges, binned in the locator's cells by their bounding boxes widened by the tolerance."""
        flat = np.asarray(self.triangulation.flat)
        neighbors = np.asarray(self.triangulation.neighbors)
        open_side = (neighbors < 0) | flat[np.maximum(neighbors, 0)]
        t, k = np.nonzero(open_side & ~flat[:, None])
        first = self.points[self.triangles[t, (k + 1) % 3]]
        second = self.points[self.triangles[t, (k + 2) % 3]]
        lo, size, side, _, _ = self._grid
        indptr, members = _boxes_in_cells(lo, size, side, np.minimum(first, second) - self.tolerance,
                                          np.maximum(first, second) + self.tolerance)
        return t, k, first, second, indptr, members

    def _cell_of(self, px: np.ndarray, py: np.ndarray) -> np.ndarray:
        """The grid cell (clipped to the grid) of finite points."""
        lo, size, side, _, _ = self._grid
        ix = np.clip(np.floor((px - lo[0]) / size[0]), 0, side - 1).astype(np.intp)
        iy = np.clip(np.floor((py - lo[1]) / size[1]), 0, side - 1).astype(np.intp)
        return iy * side + ix

    def locate(self, px: np.ndarray, py: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        px = np.asarray(px, dtype=float).ravel()
        py = np.asarray(py, dtype=float).ravel()
        m = len(px)
        simplex = np.full(m, -1, dtype=np.intp)
        bary = np.full((m, 3), np.nan)
        lo, size, side, indptr, members = self._grid
        finite = np.isfinite(px) & np.isfinite(py)
        with np.errstate(over="ignore", invalid="ignore"):  # far-away points are not near: no cast of inf
            ix = np.floor((np.where(finite, px, lo[0]) - lo[0]) / size[0])
            iy = np.floor((np.where(finite, py, lo[1]) - lo[1]) / size[1])
        # a point just outside the grid (rounding) still tests the border cells
        near = finite & (ix >= -1) & (ix <= side) & (iy >= -1) & (iy <= side)
        q = np.flatnonzero(near)
        cell = self._cell_of(px[q], py[q])
        count = indptr[cell + 1] - indptr[cell]
        owner = np.repeat(np.arange(len(q)), count)
        local = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
        cand = members[indptr[cell][owner] + local]
        lam = barycentric(np.column_stack([px[q][owner], py[q][owner]]), self.points[self.triangles[cand]])
        score = lam.min(axis=1)
        best = np.full(len(q), -np.inf)
        np.maximum.at(best, owner, score)
        win = (score == best[owner]) & (score >= -EPS)
        rows = np.flatnonzero(win)
        points = q[owner[rows]]
        simplex[points] = cand[rows]  # ties (a shared edge): any one of them, the values agree
        bary[points] = lam[rows]
        missed = q[simplex[q] < 0]
        if len(missed):
            self._snap_to_boundary(missed, px, py, simplex, bary)
        return simplex, bary

    def _snap_to_boundary(self, which: np.ndarray, px: np.ndarray, py: np.ndarray, simplex: np.ndarray,
                          bary: np.ndarray) -> None:
        """Give the points ``which`` that lie within :attr:`tolerance` of a boundary edge that
        edge's triangle and the coordinates of the nearest point on it (in place)."""
        t, k, first, second, indptr, members = self._boundary
        cell = self._cell_of(px[which], py[which])
        count = indptr[cell + 1] - indptr[cell]
        owner = np.repeat(np.arange(len(which)), count)
        local = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
        edge = members[indptr[cell][owner] + local]
        if not len(edge):
            return
        rel = np.column_stack([px[which][owner], py[which][owner]]) - first[edge]
        along, distance2 = nearest_on_segments(rel, second[edge] - first[edge])
        best = np.full(len(which), np.inf)
        np.minimum.at(best, owner, distance2)
        rows = np.flatnonzero((distance2 == best[owner]) & (distance2 <= self.tolerance**2))
        rows = rows[np.unique(owner[rows], return_index=True)[1]]  # one edge per point
        points = which[owner[rows]]
        e = edge[rows]
        simplex[points] = t[e]
        bary[points] = edge_coordinates(k[e], along[rows])

    def scan_grid(self, xs: np.ndarray, ys: np.ndarray) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """The nodes of the grid ``xs × ys`` (row-major, as :meth:`engine.locate.Locator.scan_grid`
        numbers them), located row block by row block, grouped by triangle."""
        rows_per_block = max(1, (1 << 14) // max(1, len(xs)))
        for start in range(0, len(ys), rows_per_block):
            block = ys[start:start + rows_per_block]
            gx, gy = np.meshgrid(xs, block)
            simplex, bary = self.locate(gx.ravel(), gy.ravel())
            nodes = np.arange(start * len(xs), start * len(xs) + gx.size)
            found = np.flatnonzero(simplex >= 0)
            order = found[np.argsort(simplex[found], kind="stable")]
            if len(order):
                yield nodes[order], simplex[order], bary[order]
