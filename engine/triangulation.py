"""Delaunay triangulation of the sites, in unit coordinates, with the adjacency the method needs.

Coordinates are normalised before anything else: the sites are centred on the centroid of
their convex hull and divided by √2 times their largest distance from it, so they lie in about [-0.5, 0.5]²
(:meth:`Normalization.fit`). A similarity transform leaves the Delaunay triangulation unchanged
(and the normalisation moves with the data, so the surface is invariant under rotation), keeps far-from-origin data (UTM metres) from losing digits to
cancellation, and makes every tolerance in the engine independent of units. With
``rescale=True`` each axis is scaled on its own instead (as scipy's ``griddata(rescale=True)``),
which suits data whose x and y are in different units; the triangulation is then Delaunay in the
rescaled plane.

Conventions (those of :class:`scipy.spatial.Delaunay`): ``triangles`` (ntri, 3) are vertex indices
in counter-clockwise order; ``neighbors[t, i]`` is the triangle across the edge opposite vertex
``i`` of triangle ``t``, or -1 on the convex hull.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.spatial import ConvexHull, Delaunay, QhullError

from engine.cocircular import settle_ties


class CoincidentSitesError(ValueError):
    """Qhull could not use some sites because they coincide with others (up to rounding)."""


@dataclass(frozen=True)
class Normalization:
    """The affine map ``unit = (user - offset) / scale`` (per axis)."""

    offset: np.ndarray  # (2,)
    scale: np.ndarray  # (2,)

    @classmethod
    def fit(cls, x: np.ndarray, y: np.ndarray, rescale: bool = False) -> "Normalization":
        """The map for sites ``(x, y)``: a similarity by default, per-axis with ``rescale``.

        The default centres the sites on the centroid of their convex hull (the polygon's area
        centroid) and divides by ``√2`` times the largest distance of a site from it. Both
        move with the sites under translation, rotation and uniform scaling, so the unit
        coordinates of rotated data are the rotated unit coordinates, to rounding (a bounding
        box does not rotate with the data: it moved the multiquadric default's surface by
        6e-7 under an 18° rotation). The factor √2 keeps sites spread over a square in about
        [-0.5, 0.5]², as the bounding box did. Both depend on the hull's vertices alone, so
        any superset of them gives the same map (the tiled engine fits it from per-chunk
        hulls). ``rescale=True`` maps the bounding box to the unit square, as scipy's
        ``rescale=True`` does: anisotropic by design, so it is not rotation invariant.
        """
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        if rescale:
            lo = np.array([x.min(), y.min()])
            hi = np.array([x.max(), y.max()])
            extent = hi - lo
            return cls(offset=(lo + hi) / 2, scale=np.where(extent > 0, extent, 1.0))
        centre, radius = hull_centre_and_radius(x, y)
        scale = np.sqrt(2.0) * radius
        return cls(offset=centre, scale=np.full(2, scale if scale > 0 and np.isfinite(scale) else 1.0))

    def to_unit(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unit coordinates of user points; a point too far away for them (1e300 queried on data
        1e-9 across) is ±inf there, which every locator takes as outside, without a warning."""
        with np.errstate(over="ignore"):
            return (x - self.offset[0]) / self.scale[0], (y - self.offset[1]) / self.scale[1]

    def gradient_to_user(self, gradients: np.ndarray) -> np.ndarray:
        """d/dx_user = d/dx_unit / scale_x: convert (…, 2) gradients from unit coordinates."""
        return gradients / self.scale

    def gradient_to_unit(self, gradients: np.ndarray) -> np.ndarray:
        return gradients * self.scale

    def hessian_to_user(self, hessians: np.ndarray) -> np.ndarray:
        """Convert (…, 3) second derivatives (fxx, fxy, fyy) from unit coordinates."""
        sx, sy = self.scale
        return hessians / np.array([sx * sx, sx * sy, sy * sy])


def hull_centre_and_radius(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, float]:
    """Area centroid (2,) of the convex hull of the sites and the largest distance of a site
    from it (attained at a hull vertex: distance to a point is convex).

    Only points outside the octagon of the extremes in x, y, x + y and x − y can be hull
    vertices (Akl & Toussaint 1978), so Qhull sees a few per cent of uniform data; points
    within rounding of the octagon's edges are kept. Collinear sites (no area) fall back to
    their mean.
    """
    origin, unit, px, py = centred(x, y)
    centre, radius = _unit_hull_centre_and_radius(px, py)
    return origin + centre * unit, radius * unit


def centred(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
    """``(origin, unit, px, py)``: the points relative to their bounding box's centre (subtracted
    first: no digits lost to offsets like UTM's, the differences exact by Sterbenz's lemma) and
    divided by its half-extent, so they lie in [-1, 1]² and no square of them overflows or
    underflows (extents 1e-300..1e300). Qhull judges flatness against the coordinates' magnitude,
    so hulls are taken here."""
    lo = np.array([x.min(), y.min()])
    hi = np.array([x.max(), y.max()])
    origin = lo / 2 + hi / 2
    unit = float(np.max(hi / 2 - lo / 2))
    unit = unit if unit > 0 and np.isfinite(unit) else 1.0
    return origin, unit, (x - origin[0]) / unit, (y - origin[1]) / unit


def _unit_hull_centre_and_radius(px: np.ndarray, py: np.ndarray) -> tuple[np.ndarray, float]:
    """:func:`hull_centre_and_radius` of sites already centred and scaled into [-1, 1]²."""
    candidates = np.column_stack([px, py])
    if len(px) > 64:
        s, d = px + py, px - py
        corners = candidates[[np.argmin(px), np.argmin(s), np.argmin(py), np.argmax(d),
                              np.argmax(px), np.argmax(s), np.argmax(py), np.argmin(d)]]
        # the octagon, counter-clockwise from the leftmost point; repeated corners are harmless
        a, b = corners, np.roll(corners, -1, axis=0)
        edge = b - a
        slack = 1e-9
        inside = np.ones(len(px), dtype=bool)
        for k in range(len(a)):
            if not np.any(edge[k]):
                continue
            cross = edge[k, 0] * (py - a[k, 1]) - edge[k, 1] * (px - a[k, 0])
            inside &= cross > slack
        candidates = candidates[~inside]
    try:
        polygon = candidates[ConvexHull(candidates).vertices]  # counter-clockwise in 2-D
    except (QhullError, ValueError):
        mean = candidates.mean(axis=0)
        return mean, float(np.hypot(*(candidates - mean).T).max())
    rel = polygon - polygon[0]
    cross = rel[1:-1, 0] * rel[2:, 1] - rel[2:, 0] * rel[1:-1, 1]  # fan from the first vertex
    area = cross.sum()
    centre_rel = ((rel[1:-1] + rel[2:]) * cross[:, None]).sum(axis=0) / (3 * area)
    centre = polygon[0] + centre_rel
    radius = float(np.hypot(polygon[:, 0] - centre[0], polygon[:, 1] - centre[1]).max())
    return centre, radius


class Sites:
    """The sites in the user's and in unit coordinates, before (or without) their triangulation.

    This is what a derivative estimator that declares ``needs_triangulation=False`` receives:
    the engine can then run it while Qhull triangulates (Qhull releases the GIL), so on two
    cores the build costs about max(triangulation, estimation) instead of their sum.
    :class:`Triangulation` extends it, so such an estimator also works on a triangulation.
    Build it with :func:`unit_sites`.
    """

    def __init__(self, x: np.ndarray, y: np.ndarray, unit_points: np.ndarray, normalization: Normalization):
        self._x = readonly(x)
        self._y = readonly(y)
        self._unit = readonly(unit_points)
        self.normalization = normalization

    @property
    def x(self) -> np.ndarray:
        """Site x in the user's coordinates."""
        return self._x

    @property
    def y(self) -> np.ndarray:
        """Site y in the user's coordinates."""
        return self._y

    @property
    def unit_points(self) -> np.ndarray:
        """(n, 2) sites in unit coordinates (what estimators and schemes work in)."""
        return self._unit

    @property
    def npoints(self) -> int:
        return len(self._x)

    def __repr__(self) -> str:
        return f"Sites(npoints={self.npoints})"


class Triangulation(Sites):
    """The Delaunay triangulation of the sites, plus the neighbourhoods estimators use.

    Build it with :func:`triangulate`. Attributes are read-only numpy views.

    >>> import numpy as np
    >>> tri = triangulate(np.array([0., 1, 0, 1]), np.array([0., 0, 1, 1]))
    >>> tri.triangles.shape, tri.npoints
    ((2, 3), 4)
    """

    def __init__(self, x: np.ndarray, y: np.ndarray, delaunay: Delaunay, normalization: Normalization):
        super().__init__(x, y, delaunay.points, normalization)
        self.delaunay = delaunay
        self._triangles = readonly(delaunay.simplices)
        self._neighbors = readonly(delaunay.neighbors)

    @property
    def triangles(self) -> np.ndarray:
        """(ntri, 3) vertex indices, counter-clockwise."""
        return self._triangles

    @property
    def neighbors(self) -> np.ndarray:
        """(ntri, 3) triangle across the edge opposite each vertex, -1 on the hull."""
        return self._neighbors

    @property
    def ntriangles(self) -> int:
        return len(self._triangles)

    @cached_property
    def vertex_neighbors(self) -> tuple[np.ndarray, np.ndarray]:
        """CSR adjacency ``(indptr, indices)``: the sites joined to site i by an edge are
        ``indices[indptr[i]:indptr[i+1]]`` (scipy's ``vertex_neighbor_vertices``)."""
        indptr, indices = self.delaunay.vertex_neighbor_vertices
        return readonly(indptr), readonly(indices)

    @cached_property
    def edges(self) -> np.ndarray:
        """(nedges, 2) unique edges, each as (i, j) with i < j."""
        tris = self._triangles
        e = np.concatenate([tris[:, [1, 2]], tris[:, [2, 0]], tris[:, [0, 1]]])
        e.sort(axis=1)
        return readonly(np.unique(e, axis=0))

    @cached_property
    def interior_edges(self) -> np.ndarray:
        """(m, 4) rows ``(t, i, u, j)``: triangle t's edge opposite its vertex i is shared with
        triangle u, where it is opposite u's vertex j; each interior edge listed once (t < u)."""
        t, i = np.nonzero(self._neighbors >= 0)
        u = self._neighbors[t, i]
        keep = t < u
        t, i, u = t[keep], i[keep], u[keep]
        j = np.argmax(self._neighbors[u] == t[:, None], axis=1)
        return readonly(np.stack([t, i, u, j], axis=1))

    def __repr__(self) -> str:
        return f"Triangulation(npoints={self.npoints}, ntriangles={self.ntriangles})"


def unit_sites(x: np.ndarray, y: np.ndarray, rescale: bool = False) -> Sites:
    """The sites (already validated: finite, distinct, ≥ 3) with their unit coordinates."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    normalization = Normalization.fit(x, y, rescale=rescale)
    points = np.empty((len(x), 2))  # filled in place: no extra copies held while Qhull runs
    points[:, 0], points[:, 1] = normalization.to_unit(x, y)
    sites = Sites(x, y, points, normalization)
    check_resolution(sites)
    return sites


#: Delaunay backends: Qhull (scipy, the default) and Shewchuk's Triangle (the optional
#: ``triangle`` package, several times faster on large sets; its licence forbids commercial
#: redistribution without the author's permission, so it is never required)
TRIANGULATORS = ("qhull", "triangle")


def triangulate(x: np.ndarray, y: np.ndarray, rescale: bool = False, triangulator: str = "qhull") -> Triangulation:
    """Delaunay-triangulate sites ``(x, y)`` (already validated: finite, distinct, ≥ 3).

    Raises ``ValueError`` naming the problem if the sites are collinear, or if Qhull could not
    use some sites (coincident up to rounding), instead of letting a ``QhullError`` escape.
    ``triangulator`` picks the backend (:data:`TRIANGULATORS`); both give the same triangles
    up to the choice among co-circular ties.
    """
    return triangulate_sites(unit_sites(x, y, rescale=rescale), triangulator)


def triangulate_sites(sites: Sites, triangulator: str = "qhull") -> Triangulation:
    """:func:`triangulate` for sites whose unit coordinates are already computed (Qhull works on
    the very same array, so an estimator given ``sites`` sees the triangulation's points)."""
    x, points = sites.x, sites.unit_points
    if triangulator == "triangle":
        delaunay = _TriangleDelaunay(points)
        settle_ties(points, sites.x, sites.y, delaunay.simplices, delaunay.neighbors)
        _check_separation(delaunay)
        # Triangle joins sites on a straight stretch of the hull into flat triangles as Qhull does
        return Triangulation(sites.x, sites.y, _without_flat_triangles(delaunay, flat_tolerance(sites)), sites.normalization)
    if triangulator != "qhull":
        raise ValueError(f"unknown triangulator {triangulator!r}; available: {', '.join(TRIANGULATORS)}")
    try:
        delaunay = Delaunay(points)
    except QhullError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else "Qhull failed"
        raise ValueError(
            f"cannot triangulate the {len(x)} sites: they are collinear or nearly so "
            f"(all sites on one line span no area); ({first})"
        ) from None
    if len(delaunay.coplanar):
        unused = np.unique(delaunay.coplanar[:, 0])
        nearest = delaunay.coplanar[:, 2]
        pairs = ", ".join(f"{a} ~ {b}" for a, b in list(zip(delaunay.coplanar[:, 0], nearest))[:5])
        raise CoincidentSitesError(
            f"{len(unused)} site(s) coincide with others up to rounding and cannot be triangulated "
            f"(index ~ nearest site: {pairs}); merge or remove them"
        )
    # co-circular ties (lattices) settled by the sites alone, not by Qhull's insertion order
    changed = settle_ties(points, sites.x, sites.y, delaunay.simplices, delaunay.neighbors)
    if len(changed):  # find_simplex's walk reads the lifted planes
        delaunay.equations[changed] = _lifted_planes(delaunay, changed)
    _check_separation(delaunay)
    return Triangulation(sites.x, sites.y, _without_flat_triangles(delaunay, flat_tolerance(sites)), sites.normalization)


def _lifted_planes(delaunay: Delaunay, rows: np.ndarray) -> np.ndarray:
    """scipy's ``equations`` (unit normal pointing down, offset) of triangles ``rows``: the
    plane through their corners lifted to ``|p|² · paraboloid_scale + paraboloid_shift``."""
    points = delaunay.points
    lift = (points ** 2).sum(axis=1) * delaunay.paraboloid_scale + delaunay.paraboloid_shift
    a, b, c = (np.column_stack([points[v], lift[v]]) for v in delaunay.simplices[rows].T)
    normal = np.cross(b - a, c - a)
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    normal[normal[:, 2] > 0] *= -1
    return np.column_stack([normal, -(normal * a).sum(axis=1)])


class _MeshDelaunay:
    """The part of :class:`scipy.spatial.Delaunay` the engine uses, for triangles not straight
    from Qhull: ``points``, ``simplices`` (counter-clockwise), ``neighbors`` (-1 on the hull),
    ``coplanar``, the vertex adjacency and point location."""

    def __init__(self, points: np.ndarray, simplices: np.ndarray, neighbors: np.ndarray,
                 coplanar: np.ndarray | None = None) -> None:
        self.points = points
        self.simplices = np.ascontiguousarray(simplices, dtype=np.int32)
        self.neighbors = np.ascontiguousarray(neighbors, dtype=np.int32)
        self.coplanar = np.zeros((0, 3), dtype=np.int32) if coplanar is None else coplanar

    @cached_property
    def convex_hull(self) -> np.ndarray:
        """(h, 2) the boundary edges (scipy's name: for a Delaunay triangulation, the hull)."""
        t, i = np.nonzero(self.neighbors < 0)
        return np.stack([self.simplices[t, (i + 1) % 3], self.simplices[t, (i + 2) % 3]], axis=1)

    @cached_property
    def vertex_neighbor_vertices(self) -> tuple[np.ndarray, np.ndarray]:
        """CSR ``(indptr, indices)`` of the sites joined to each site (scipy's layout)."""
        t = self.simplices
        a = np.concatenate([t[:, 0], t[:, 1], t[:, 2], t[:, 1], t[:, 2], t[:, 0]])
        b = np.concatenate([t[:, 1], t[:, 2], t[:, 0], t[:, 0], t[:, 1], t[:, 2]])
        pairs = np.unique(a.astype(np.int64) * len(self.points) + b)
        a, b = pairs // len(self.points), pairs % len(self.points)
        indptr = np.zeros(len(self.points) + 1, dtype=np.int32)
        np.cumsum(np.bincount(a, minlength=len(self.points)), out=indptr[1:])
        return indptr, b.astype(np.int32)

    #: how many nearest sites' triangles :meth:`find_simplex` tries: the triangle holding a point
    #: need not be incident to the nearest site (obtuse and thin triangles), but is to one of the
    #: few nearest
    SEARCH_SITES = 8

    @cached_property
    def _site_tree(self):
        from scipy.spatial import cKDTree

        return cKDTree(self.points)

    @cached_property
    def _incident(self) -> tuple[np.ndarray, np.ndarray]:
        """CSR ``(starts, triangles)``: the triangles at site i are ``triangles[starts[i]:starts[i+1]]``."""
        flat = self.simplices.ravel()
        order = np.argsort(flat, kind="stable")
        return np.searchsorted(flat[order], np.arange(len(self.points) + 1)), order // 3

    def find_simplex(self, xi: np.ndarray, tol: float = 1e-10) -> np.ndarray:
        """Triangle holding each point (-1 outside; barycentric coordinates down to ``-tol``
        count as inside), among the triangles at its :attr:`SEARCH_SITES` nearest sites: what
        :meth:`engine.locate.Locator.locate` asks for the few points its walk could not settle
        (a walk that met the boundary of a mesh whose flat hull triangles were dropped, which is
        no longer convex). Of several candidates, the one the point is deepest inside."""
        from engine.bezier import barycentric

        xi = np.asarray(xi, dtype=float).reshape(-1, 2)
        found = np.full(len(xi), -1, dtype=np.intp)
        if not len(xi):
            return found
        k = min(self.SEARCH_SITES, len(self.points))
        _, nearest = self._site_tree.query(xi, k=k)
        nearest = nearest.reshape(len(xi), k)
        starts, incident = self._incident
        counts = (starts[1:] - starts[:-1])[nearest].ravel()
        point = np.repeat(np.repeat(np.arange(len(xi)), k), counts)
        first = np.repeat(starts[:-1][nearest].ravel(), counts)
        offset = np.arange(len(point)) - np.repeat(np.cumsum(counts) - counts, counts)
        triangle = incident[first + offset]
        with np.errstate(divide="ignore", invalid="ignore"):
            depth = barycentric(xi[point], self.points[self.simplices[triangle]]).min(axis=1)
        depth = np.where(np.isfinite(depth), depth, -np.inf)
        order = np.lexsort((depth, point))  # by point, deepest last
        last = np.flatnonzero(np.append(point[order][1:] != point[order][:-1], True))
        best = order[last]
        inside = depth[best] >= -tol
        found[point[best][inside]] = triangle[best][inside]
        return found


class _TriangleDelaunay(_MeshDelaunay):
    """The part of :class:`scipy.spatial.Delaunay` the engine uses, computed by Triangle.

    Triangle (Shewchuk 1996) returns counter-clockwise triangles and, with switch ``n``, the
    neighbour opposite each corner (-1 on the hull): scipy's conventions. A site Triangle did
    not use is a duplicate (Triangle drops repeats silently): reported as Qhull's are.
    """

    def __init__(self, points: np.ndarray):
        try:
            import triangle
        except ImportError:
            raise ValueError("triangulator 'triangle' needs the triangle package: pip install triangle") from None
        # Q: quiet; n: neighbours. Triangle wants a writable buffer; the sites are read-only
        out = triangle.triangulate({"vertices": np.array(points, dtype=float)}, "Qn")
        if "triangles" not in out or not len(out["triangles"]):
            raise ValueError(
                f"cannot triangulate the {len(points)} sites: they are collinear or nearly so "
                "(all sites on one line span no area)"
            )
        super().__init__(points, out["triangles"], out["neighbors"])
        used = np.zeros(len(points), dtype=bool)
        used[self.simplices.ravel()] = True
        unused = np.flatnonzero(~used)
        if len(unused):
            from scipy.spatial import cKDTree

            _, nearest = cKDTree(points[used]).query(points[unused])
            nearest = np.flatnonzero(used)[nearest]
            pairs = ", ".join(f"{a} ~ {b}" for a, b in list(zip(unused, nearest))[:5])
            raise CoincidentSitesError(
                f"{len(unused)} site(s) coincide with others up to rounding and cannot be triangulated "
                f"(index ~ nearest site: {pairs}); merge or remove them"
            )


#: The closed hull, in floating point. A point computed on the hull in the user's coordinates,
#: ``(1 - t)·P[a] + t·P[b]``, is off the hull edge by a few rounding errors of the coordinates
#: (``ε·|P|``), which at UTM offsets (5e6) is 1e-9 m: far more than a barycentric tolerance on
#: a thin boundary triangle allows. Points within ``HULL_ULPS·ε·(1 + max|P|/scale)`` (in unit
#: coordinates, where the data's extent is 1) of the hull therefore count as on it: this many
#: rounding errors of the largest coordinate, relative to the data's extent, plus as many of
#: the extent itself. Beyond that a point is outside (``fill_value``).
HULL_ULPS = 16


def hull_tolerance(sites: Sites) -> float:
    """How far (unit coordinates) from the hull a point still counts as on it (:data:`HULL_ULPS`)."""
    return HULL_ULPS * _rounding_unit(sites)


#: Sites within this many rounding errors of the coordinates (the unit of :data:`HULL_ULPS`)
#: of the line through two others are collinear up to the rounding of their coordinates: the
#: middle sites of rotated lattices' edges are at most 0.67 of them off it (9461 flat triangles
#: in 400 random lattices at offsets to 5.2e6). The hull's band is wider, 16, for points a user
#: computes on the hull; as a test of flatness it took genuine triangles for flat ones (the
#: bridges between two clusters a few dozen doubles across, at an offset of 1e9: dropped round
#: after round, they left NaN inside the hull)
FLAT_ULPS = 4


def flat_tolerance(sites: Sites) -> float:
    """How close (unit coordinates) to a line a site may be and count as on it (:data:`FLAT_ULPS`)."""
    return FLAT_ULPS * _rounding_unit(sites)


def site_rounding(sites: Sites, which: np.ndarray | None = None) -> np.ndarray:
    """ε · (1 + |P_i| / scale) for the sites ``which`` (default all): the rounding error of each
    site's own coordinates, in unit coordinates. Offsets between neighbours no larger than a few
    of these are rounding, not geometry (sites a user put on a line are off it by about one).
    Per site, so a tile's sites (the global normalization, fewer sites) get the values the
    global surface's get."""
    scale = sites.normalization.scale
    x, y = (sites.x, sites.y) if which is None else (sites.x[which], sites.y[which])
    return np.finfo(float).eps * (1.0 + np.maximum(np.abs(x) / scale[0], np.abs(y) / scale[1]))


def _rounding_unit(sites: Sites) -> float:
    """ε · (1 + max|P| / scale): a rounding error of the largest coordinate, and of the extent,
    in unit coordinates (:func:`site_rounding`'s largest)."""
    return float(site_rounding(sites).max())


#: the widest the hull's rounding band (:func:`hull_tolerance`, unit coordinates, in which the
#: data's extent is about 1) may be: a point that far outside the hull takes the value at the
#: nearest point of it, which within 1 % of the extent is rounding of where the user meant it.
#: Sites fewer than about 3000 doubles across at their magnitude have a wider band (x = 1e15 +
#: a shape of extent 1, where doubles are 0.125 apart, 8 across: 3.5 times the data) and are
#: refused (:func:`check_resolution`); 1e9 + a shape 1e-3 across (8400 doubles) is built
HULL_BAND_LIMIT = 1e-2


def check_resolution(sites: Sites) -> None:
    """Refuse sites too few doubles across for their geometry to be resolved.

    Coordinates of magnitude ``|P|`` are multiples of ``ulp(|P|)``; a point a user computes on
    the hull is off it by about that, which is why the hull is widened by
    :data:`HULL_ULPS` · ε · ``|P|`` (:func:`hull_tolerance`). When that band is not small
    beside the data (a shape of extent 1 at an offset of 1e15 spans 8 doubles; the band was 3.5
    times the data), points well outside the hull would take the boundary patches' values and
    grid nodes on the hull the wrong triangle's (16.2 at a site of value 1): the coordinates
    cannot say where the data is. Centring does not help (the differences are exact; the
    queries are not), so this is a ``ValueError`` telling the user to subtract an origin, after
    which the same sites are exact small numbers.
    """
    band = hull_tolerance(sites)
    if band <= HULL_BAND_LIMIT:
        return
    x, y = sites.x, sites.y
    magnitude = max(float(np.abs(x).max()), float(np.abs(y).max()))
    step = float(np.spacing(magnitude))
    span = max(float(np.ptp(x)), float(np.ptp(y)))
    origin_x, origin_y = float(x.min()), float(y.min())
    raise ValueError(
        f"the sites span only {span:.3g} at coordinates of magnitude {magnitude:.3g}, where doubles are "
        f"{step:.3g} apart ({span / step:.0f} steps across the data): too coarse to resolve their triangles or "
        f"tell the hull from outside it; subtract an origin near the data first (e.g. x - {origin_x!r}, "
        f"y - {origin_y!r}, and the same from every query)"
    )


#: sites closer than this (relative to the extent of the data) are near-duplicates
MIN_SEPARATION = 1e-9


#: a triangle whose doubled area is below this × its longest edge² is flat (collinear corners
#: to within rounding): Qhull emits such triangles for sites on a line at the hull
FLAT_AREA = 64 * np.finfo(float).eps

#: a triangle whose height over its longest edge is above this is never flat, however small it
#: is: its height may be within the rounding of the user's coordinates (a cluster a few dozen
#: ulps across at an offset of 1e9), but a triangle that is not thin is no flattened run of
#: sites on a line, and dropping or flipping it loses sites (a cluster at 1e9 missed its data by
#: 6e-5) or, when the whole set is a few ulps across, most of the triangulation
SLIVER = 1e-3


def _without_flat_triangles(delaunay: Delaunay, tolerance: float) -> Delaunay | _MeshDelaunay:
    """The triangulation without flat triangles (:func:`_flat_triangles`), or a ``ValueError``
    naming the corners of one it cannot remove: no patch can be built over zero area (its
    barycentric gradients are infinite), and one of rounding height is built from rounding (its
    patch, and through the C1 schemes' cross-boundary directions its neighbours', off by up to
    1e-3 of the data on exact quadratics).

    Sites on one straight stretch of the hull (a rotated grid's edge, a survey clipped along a
    line) are collinear only to within rounding in unit coordinates, and Qhull (like Triangle,
    whose exact predicates see the rounded coordinates' tiny areas) may join three of
    them, ``a``, ``m``, ``b``, into a flat triangle (``m`` the middle one, opposite the long edge
    ``ab``). Where ``ab`` is the hull, the triangle is dropped: ``m`` keeps its other triangles,
    and they cover the hull up to a sliver of rounding width, which the locator's hull
    tolerance gives them. Otherwise it is flipped with the triangle ``(a, p, b)`` across ``ab``
    into ``(a, p, m)`` and ``(m, p, b)``, which have area since ``m`` lies between ``a`` and
    ``b``. Chains and fans of such sites take several rounds; a triangle of zero area left after
    them is refused, one merely of rounding height (sites near one circle at a UTM offset, a
    few ulps off their chord) is kept. scipy's ``CloughTocher2DInterpolator`` and matplotlib's ``CubicTriInterpolator``
    take these sites too (they keep the flat triangle and never locate a point in it)."""
    points, simplices, neighbors = delaunay.points, np.array(delaunay.simplices), None
    flat, middle = _flat_triangles(points, simplices, tolerance)
    if not len(flat):
        return delaunay
    neighbors = np.array(delaunay.neighbors)
    for _ in range(len(flat) + 8):  # each round removes one or more, unless flat ones face each other
        if not len(flat):
            break
        keep = np.ones(len(simplices), dtype=bool)
        uses = np.bincount(simplices.ravel(), minlength=len(points))  # triangles at each site
        touched: set[int] = set()
        for t, k in zip(flat.tolist(), middle.tolist()):
            if t in touched:  # flipped this round as the triangle across another
                continue
            across = int(neighbors[t, k])
            if across < 0:  # the long edge is the hull
                if uses[simplices[t]].min() > 1:  # never a site's last triangle (all sites on a line)
                    keep[t] = False
                    uses[simplices[t]] -= 1
                    touched.add(t)
            elif across not in touched:
                m, a, b = simplices[t, k], simplices[t, (k + 1) % 3], simplices[t, (k + 2) % 3]
                apex = np.setdiff1d(simplices[across], (a, b, m))
                if len(apex) != 1:  # not a triangle across ab (sites on a line: no flip helps)
                    continue
                p = int(apex[0])
                flipped = np.array([(a, p, m), (m, p, b)])  # counter-clockwise, as (a, p, b)
                c = points[flipped]
                area = (c[:, 1, 0] - c[:, 0, 0]) * (c[:, 2, 1] - c[:, 0, 1]) - (c[:, 1, 1] - c[:, 0, 1]) * (c[:, 2, 0] - c[:, 0, 0])
                if area.min() <= 0:
                    continue
                simplices[t], simplices[across] = flipped
                touched.update((t, across))
        if not touched:
            break
        simplices = simplices[keep]
        neighbors = mesh_neighbors(simplices)
        flat, middle = _flat_triangles(points, simplices, tolerance)
    flat, _ = _flat_triangles(points, simplices, 0.0)  # what is left of rounding height stays: refuse zero area only
    if len(flat):
        a, b, c = (int(i) for i in simplices[flat[0]])
        raise ValueError(
            f"sites {a}, {b} and {c} are collinear to within rounding, and the triangulation joins them "
            f"into a flat triangle ({len(flat)} such triangle(s)): remove the middle one or perturb them"
        )
    return _MeshDelaunay(points, simplices, neighbors, delaunay.coplanar)


def _flat_triangles(points: np.ndarray, simplices: np.ndarray, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """The flat triangles and, for each, its corner opposite the longest edge (the middle one of
    three collinear sites). Flat: that corner lies within ``tolerance`` (:func:`flat_tolerance`,
    :data:`FLAT_ULPS` rounding errors of the coordinates) of the long edge and the triangle is
    thin (height below ``SLIVER`` × the long edge), or the doubled area is below ``FLAT_AREA``
    × the longest edge²; either way the three sites are collinear up to the rounding of their
    coordinates. The thinness test is relative to the triangle alone: the unit coordinates are
    differences from a centre among the sites (exact when the offset is large beside the extent,
    by Sterbenz's lemma), then scaled, so they carry rounding of their own size only."""
    corners = points[simplices]
    e1, e2, e3 = (corners[:, (k + 1) % 3] - corners[:, k] for k in range(3))
    doubled = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    squared = np.stack([np.einsum("ij,ij->i", e, e) for e in (e2, e3, e1)], axis=1)  # edge opposite corner k
    longest = squared.max(axis=1)
    # height = doubled / √longest: within the tolerance, and thin (SLIVER), or flat to rounding
    rounding_height = (doubled * doubled <= tolerance * tolerance * longest) & (doubled <= SLIVER * longest)
    flat = np.flatnonzero((doubled <= FLAT_AREA * longest) | rounding_height)
    return flat, np.argmax(squared[flat], axis=1)


def mesh_neighbors(triangles: np.ndarray) -> np.ndarray:
    """``neighbors[t, i]``: the triangle across the edge opposite vertex i, -1 on the boundary
    (a conforming mesh: each interior edge is shared by exactly two triangles)."""
    n = int(triangles.max()) + 1
    a = np.stack([triangles[:, (i + 1) % 3] for i in range(3)], axis=1).astype(np.int64)
    b = np.stack([triangles[:, (i + 2) % 3] for i in range(3)], axis=1).astype(np.int64)
    key = (np.minimum(a, b) * n + np.maximum(a, b)).ravel()
    order = np.argsort(key, kind="stable")
    pair = key[order][1:] == key[order][:-1]
    first, second = order[:-1][pair], order[1:][pair]
    neighbors = np.full(key.shape, -1, dtype=np.intp)
    neighbors[first], neighbors[second] = second // 3, first // 3
    return neighbors.reshape(triangles.shape)


def _check_separation(delaunay: Delaunay) -> None:
    """Reject near-duplicate sites: an edge shorter than ``MIN_SEPARATION`` × the extent.

    Two sites that close make the estimated slopes (Δz / distance) meaningless and the
    triangles beside them degenerate, so the surface would not pass through its data.
    Every nearest pair of sites is joined by a Delaunay edge, so checking edges suffices.
    """
    points, simplices = delaunay.points, delaunay.simplices
    shortest, where = np.inf, (0, 0)
    for k in range(3):  # one edge column at a time keeps the temporaries to (ntri, 2)
        d = points[simplices[:, k]] - points[simplices[:, (k + 1) % 3]]
        squared = np.einsum("ij,ij->i", d, d)
        t = int(np.argmin(squared))
        if squared[t] < shortest:
            shortest, where = float(squared[t]), (t, k)
    shortest = np.sqrt(shortest)
    if shortest < MIN_SEPARATION:
        t, k = where
        i, j = simplices[t, k], simplices[t, (k + 1) % 3]
        raise ValueError(
            f"sites {min(i, j)} and {max(i, j)} are {shortest:.1e} apart relative to the extent of the "
            "data: near-duplicates like these make the surface ill-conditioned; merge or remove them"
        )


def readonly(a: np.ndarray) -> np.ndarray:
    """A read-only view of ``a``: what the engine hands out never aliases writable state."""
    view = np.asarray(a).view()
    view.flags.writeable = False
    return view
