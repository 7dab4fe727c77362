"""One tile task: read the tile's points plus a halo, build the surface, certify, evaluate.

The tile's surface is built exactly as :func:`engine.reconstruct` builds the global one, but in
the *global* unit coordinates and with the *global* choice of estimator
(:class:`engine.tiled.plan.GlobalFacts`). Its nodes are then evaluated only once everything they
depend on is certified global (:mod:`engine.tiled.certify`):

* the triangle holding each node (and, for a scheme that looks across edges, such as
  Clough–Tocher, the triangles beyond its edges, or that the edge is a global hull edge);
* each vertex's estimator neighbourhood: the ball of its m nearest sites for the k-nearest
  estimators; for ``lsq`` (Delaunay rings, up to four) the whole star of every site within
  three rings, and the ball of its fall-back plane fit;
* NaN for the nodes no tile triangle holds (they must lie outside the global hull).

When a certificate fails, the tile reads the rectangles of bins the failed disks and boxes
touch too (a :class:`engine.tiled.certify.Region`; or, when a failure names no region, doubles
its halo) and is rebuilt; the region grows strictly, and one that reaches the whole bin grid
reads every site, which is the global computation itself, so every tile ends, exact, without
any global tolerance. Only what the nodes use is computed: the weighted fits at the vertices of
the triangles that hold nodes, the control net on those triangles, the nodes located once.
"""

from __future__ import annotations

import warnings
from typing import Protocol

import numpy as np
from scipy.spatial import cKDTree

from engine.background import run_beside
from engine.derivatives import CUBIC_NEIGHBOURS, RENKA_NEIGHBOURS, SPLINE_NEIGHBOURS
from engine.derivatives import _weighted_fit as weighted_fit  # one chunk of estimate_weighted's fits
from engine.locate import Locator
from engine.registry import default_registry
from engine.surface import OVERLAP_MIN_SITES, Surface, scaled_values
from engine.tiled import certify
from engine.tiled.plan import GlobalFacts, Layout, range_sums, summed_area_table
from engine.triangulation import CoincidentSitesError, Sites, site_rounding, triangulate_sites
from engine import bezier, validation

#: the m in "the ball of its m nearest other sites" for each local estimator: Renka's fits use
#: k neighbours weighted up to the (k+1)-th (engine.derivatives.nearest_neighbourhoods); the
#: spline takes k sites counting the site itself
NEAREST = {"renka": RENKA_NEIGHBOURS + 1, "cubic": CUBIC_NEIGHBOURS + 1, "rbf": SPLINE_NEIGHBOURS - 1}
#: the weighted fits: a tile estimates them at the vertices its nodes use only (:func:`surface_at`)
WEIGHTED = frozenset({"renka", "cubic"})
#: sites per chunk of fits, as estimate_weighted's (design matrices stay in cache)
FIT_CHUNK = 4096
#: ``lsq``: Delaunay rings up to this depth, then a plane over 6 nearest (weighted to the 7th)
LSQ_RINGS = 4
LSQ_FALLBACK_NEAREST = 7
#: schemes whose patch on a triangle reads only that triangle, or also the triangles across
#: its edges (Clough–Tocher's cross-boundary directions join the two centroids)
SCHEME_READS_NEIGHBOURS = {"bezier": False, "bezier-c1": True, "clough-tocher": True}  # bezier-c1: centroid directions (issue 13)
#: halo in bins (about √32 site spacings each) a tile starts with
INITIAL_HALO = 2
#: bins beyond what it read that a tile reads towards a failed circumdisk whose part inside the
#: hull is wide, per attempt (see certified)
ARTEFACT_REACH = 2
#: a failed disk whose part inside the hull is at most this many bins thin is read whole
THIN_BAND = 2
#: rectangles a tile's region may hold (each is a read of the source: a file source reads its
#: files once a rectangle); beyond, the region is the rectangle spanning them (at most 5 seen on
#: the test data sets, every estimator)
MAX_RECTANGLES = 8


class PointSource(Protocol):
    """Where a tile gets its points: every site whose bin lies in a rectangle of bins."""

    def read(self, facts: GlobalFacts, covered: tuple[int, int, int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(x, y, z)`` of the sites in bins ``[bx0, bx1) × [by0, by1)`` (user coordinates)."""


def tile_bounds(layout: Layout, row: int, col: int) -> tuple[int, int, int, int]:
    """Node ranges ``(j0, j1, i0, i1)`` of tile (row, col)."""
    j0, i0 = row * layout.tile, col * layout.tile
    return j0, min(j0 + layout.tile, layout.ny), i0, min(i0 + layout.tile, layout.nx)


def tile_values(facts: GlobalFacts, layout: Layout, source: PointSource, row: int, col: int,
                stats: dict | None = None) -> np.ndarray:
    """The raster block of tile (row, col): (rows, columns), north up, NaN outside the hull.

    ``stats``, if given, receives ``halo`` (bins), ``attempts``, ``sites`` (the last read),
    ``covered`` (the rectangle spanning the bins read) and ``rectangles`` (how many it read).
    """
    j0, j1, i0, i1 = tile_bounds(layout, row, col)
    xs, ys = layout.xs(i0, i1), layout.ys(j0, j1)
    norm = facts.normalization
    ux, uy = norm.to_unit(xs, ys)
    block = np.full((len(ys), len(xs)), np.nan)
    if stats is not None:
        stats.update(halo=0, attempts=0, sites=0)
    if certify.rectangle_misses_hull(facts.hull, ux.min(), ux.max(), uy.min(), uy.max()):
        return block
    bins = facts.bins
    nby, nbx = bins.shape
    core = node_bins(bins, ux, uy)
    halo = INITIAL_HALO
    attempts = 0
    region = certify.Region(bins, [around(core, halo, bins.shape)])
    while True:
        attempts += 1
        whole = facts.whole or region.covers_all()
        if whole:
            region = certify.Region(bins, [(0, nbx, 0, nby)])
        x, y, z = _read(source, facts, region)
        if stats is not None:
            stats.update(halo=halo, attempts=attempts, sites=len(x), covered=region.bounds,
                         rectangles=len(region.rectangles))
        needed = None
        if whole or len(x) >= 3:
            located: dict = {}  # this attempt's scan of the nodes, kept by the certificate for the grid
            verdict = _attempt(x, y, z, facts, region, ux, uy, whole, located)
            if isinstance(verdict, Surface):
                if "scan" in located:
                    return verdict.grid_located(located["scan"], xs, ys)
                return verdict.grid(xs, ys)
            needed = verdict
        region, halo = _widen(region, needed, halo, core)


def node_bins(bins, ux: np.ndarray, uy: np.ndarray) -> tuple[int, int, int, int]:
    """The half-open rectangle of bins ``(bx0, bx1, by0, by1)`` that the grid ``ux × uy`` (unit) meets."""
    bx0, bx1 = bins.bin_range(ux.min(), ux.max(), 0)
    by0, by1 = bins.bin_range(uy.min(), uy.max(), 1)
    return bx0, bx1, by0, by1


def around(core, halo: int, shape) -> tuple[int, int, int, int]:
    """The rectangle of bins ``core`` grown by ``halo`` bins on every side, clipped to a grid of ``shape`` (nby, nbx)."""
    nby, nbx = shape
    bx0, bx1, by0, by1 = core
    return max(bx0 - halo, 0), min(bx1 + halo, nbx), max(by0 - halo, 0), min(by1 + halo, nby)


def _read(source: PointSource, facts: GlobalFacts, region: certify.Region):
    """The sites of the region's bins: its rectangles are disjoint, and a site lies in one bin."""
    parts = [source.read(facts, rectangle) for rectangle in region.rectangles]
    if len(parts) == 1:
        return parts[0]
    return tuple(np.concatenate([part[k] for part in parts]) for k in range(3))


def _attempt(x, y, z, facts: GlobalFacts, covered, ux, uy, whole: bool, located: dict | None = None):
    """One try at the tile's surface from the sites read: the surface, once every node is
    certified, else what the tile lacks (see :func:`certified`). ``located`` receives the
    certificate's scan of the nodes (:func:`certified`), unless ``whole``.

    For the weighted fits (``renka``, ``cubic``) the estimate waits for the certificate and is
    computed only at the vertices the nodes use, from the k-d tree query that certified their
    neighbourhoods (:func:`surface_at`): the halo's other sites get no fit, and a tile that
    must widen has spent no estimate. The others estimate every site, as ``reconstruct`` does.
    """
    try:
        if whole or facts.estimator not in WEIGHTED:
            surf = build_surface(x, y, z, facts)
        else:
            triangulation, zs, exponent = triangulated(x, y, z, facts)
    except ValueError:
        if whole:
            raise
        return None  # collinear so far: read more
    if whole:
        return surf
    if facts.estimator not in WEIGHTED:
        verdict = certified(surf.triangulation, surf._locator, facts, covered, ux, uy, located=located)
        return surf if verdict is True else verdict
    locator = Locator(triangulation)
    fits: dict = {}
    verdict = certified(triangulation, locator, facts, covered, ux, uy, fits, located)
    if verdict is not True:
        return verdict
    return surface_at(triangulation, zs, exponent, facts, locator, fits)


def _widen(region: certify.Region, needed, halo: int, core) -> tuple[certify.Region, int]:
    """The next region of bins to read, and its nominal halo.

    When the certificates name what failed (``needed``: the rectangles of bins that the failed
    disks and boxes touch), the region grows by those rectangles, plus one bin each: only
    towards where the unknown sites may be (a sliver along the hull reaches far along it, not
    across; a corner tile reads a strip along each hull edge, not the rectangle spanning both).
    When they cannot say (None), or they would not grow the region, the halo doubles on every
    side. Either way the region strictly grows (or the halo does, until it holds every bin), so
    the loop ends, at the latest with every bin.
    """
    nby, nbx = region.bins.shape
    if needed is not None:
        grown = region.adding(needed + np.array([-1, 1, -1, 1]))
        if len(grown.rectangles) > MAX_RECTANGLES:  # each is one read of the source: the box instead
            grown = certify.Region(region.bins, [grown.bounds])
        if grown.size > region.size:
            return grown, halo
    while True:
        doubled = around(core, 2 * halo, region.bins.shape)
        halo *= 2
        grown = region.adding([doubled])
        if grown.size > region.size or doubled == (0, nbx, 0, nby):
            return grown, halo


def whole_surface(facts: GlobalFacts, source: PointSource) -> Surface:
    """The global surface itself, for an estimator choice that reads every site (``whole``):
    built once, and every tile evaluates its nodes on it (:func:`grid_block`)."""
    nby, nbx = facts.bins.shape
    return build_surface(*source.read(facts, (0, nbx, 0, nby)), facts)


def grid_block(surf: Surface, layout: Layout, row: int, col: int) -> np.ndarray:
    """Tile (row, col) of the raster of ``surf``."""
    j0, j1, i0, i1 = tile_bounds(layout, row, col)
    return surf.grid(layout.xs(i0, i1), layout.ys(j0, j1))


def build_surface(x: np.ndarray, y: np.ndarray, z: np.ndarray, facts: GlobalFacts) -> Surface:
    """``engine.reconstruct(x, y, z)`` in the global unit coordinates with the global choices.

    The steps are reconstruct's (validate, triangulate, merge exact duplicates only when Qhull
    reports coincident sites, estimate, build), but the normalisation is the global one.
    """
    registry = default_registry()
    estimator = registry.get("estimators", facts.estimator)  # guarded, as in reconstruct
    xs, ys, zs = validation.validate_sites(x, y, z)
    zs, exponent = scaled_values(zs)  # as reconstruct: exact, so tiles stay bit-equal to it
    estimate = None
    try:
        if estimator.needs_triangulation or len(xs) < OVERLAP_MIN_SITES:
            triangulation = _triangulate(_sites(xs, ys, facts), facts)
        else:  # as reconstruct does: the estimate in a thread while Qhull (no GIL) runs here
            sites = _sites(xs, ys, facts)
            pending = run_beside(estimator.estimate, sites, zs, name="bezsurf-tile-estimate")
            try:
                triangulation = _triangulate(sites, facts)
            except BaseException:
                pending.exception()  # the estimate finishes before the data's problem is raised
                raise
            estimate = pending.result()
    except CoincidentSitesError as reported:
        xs, ys, zs, kept = _merged(xs, ys, zs, facts)
        if kept is None:
            raise reported from None
        triangulation, estimate = _triangulate(_sites(xs, ys, facts), facts), None
    gradients, hessians = estimate if estimate is not None else estimator.estimate(triangulation, zs)
    scheme = registry.get("schemes", facts.scheme)
    net = scheme.build_with(estimator, triangulation, zs, gradients)  # as reconstruct does
    return Surface(triangulation, zs, gradients, hessians, facts.estimator, scheme, net, 0.0, z_exponent=exponent)


def _merged(xs, ys, zs, facts: GlobalFacts):
    """:func:`engine.validation.merge_duplicates` for a tile's sites, without its warning: a tile
    sees the repeats of its window only (one site may be in several tiles' halos), and its
    warning would come from a worker, once a tile; a refusal still names the sites."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", validation.DuplicateSitesWarning)
        return validation.merge_duplicates(xs, ys, zs, by_position=True, duplicates=facts.duplicates)


def triangulated(x: np.ndarray, y: np.ndarray, z: np.ndarray, facts: GlobalFacts):
    """``(triangulation, z, exponent)`` as :func:`build_surface` makes them (validated, values
    scaled, exact duplicates merged only when the triangulator reports coincident sites)."""
    xs, ys, zs = validation.validate_sites(x, y, z)
    zs, exponent = scaled_values(zs)
    try:
        triangulation = _triangulate(_sites(xs, ys, facts), facts)
    except CoincidentSitesError as reported:
        xs, ys, zs, kept = _merged(xs, ys, zs, facts)
        if kept is None:
            raise reported from None
        triangulation = _triangulate(_sites(xs, ys, facts), facts)
    return triangulation, zs, exponent


def surface_at(triangulation, zs: np.ndarray, exponent: int, facts: GlobalFacts, locator: Locator, fits: dict) -> Surface:
    """The tile's surface with the weighted fit (``renka``, ``cubic``) estimated only at the
    sites ``fits`` names, from their k-d tree query (:func:`certified`).

    Each site's fit reads only its own k nearest sites (Renka's weights reach to the (k+1)-th),
    so it is the fit ``estimate_weighted`` computes there over all the sites; the gradients of
    the other sites are left 0: no node's patch reads them (a patch reads the gradients of its
    own triangle's corners only, and those are the sites named). Likewise the control net is
    built only on the triangles that hold nodes (``fits["triangles"]``,
    :func:`engine.bezier.build_on`): a third of the tile's, the halo's being the rest. Such a
    surface evaluates its nodes through :meth:`Surface.grid_located` (the certificate's scan).
    """
    registry = default_registry()
    estimator = registry.get("estimators", facts.estimator)
    k, degree = estimator.parameters["k"], estimator.parameters["degree"]
    points = triangulation.unit_points
    gradients = np.zeros((len(points), 2))
    hessians = np.zeros((len(points), 3))
    only = fits.get("triangles")  # the triangles holding nodes (certified), if measured
    if "sites" not in fits:
        # nothing was measured: no node lies in a triangle, so no node reads a gradient and none is
        # fitted (fitting every site raised an IndexError when the tile held fewer than k + 1 sites,
        # a few far points under the tile; the k-d tree names a missing neighbour n)
        m = NEAREST[facts.estimator]
        fits = {"sites": np.zeros(0, np.intp), "distance": np.zeros((0, m + 1)), "index": np.zeros((0, m + 1), np.intp)}
    sites, distance, index = fits["sites"], fits["distance"], fits["index"]
    for start in range(0, len(sites), FIT_CHUNK):
        rows = slice(start, start + FIT_CHUNK)
        # columns as nearest_neighbourhoods hands them out: the site itself first, then its k
        # nearest, and the (k+1)-th's distance as the weights' radius
        g, h = weighted_fit(points, zs, sites[rows], index[rows, 1 : k + 1], distance[rows, 1 : k + 1],
                            distance[rows, k + 1], degree,
                            rounding=site_rounding(triangulation, sites[rows]))  # per site: the global values
        gradients[sites[rows]], hessians[sites[rows]] = g, h
    scheme = registry.get("schemes", facts.scheme)
    if only is not None and facts.scheme in bezier.SUBSET_SCHEMES and estimator.fitted is None:
        # the rows of the triangles that hold nodes only, each the very row the full net has
        # (and the one reconstruct's net has there), read by Surface.grid_located
        net = bezier.build_on(facts.scheme, triangulation, zs, gradients, only)
    else:
        net = scheme.build_with(estimator, triangulation, zs, gradients)  # as reconstruct does
    surf = Surface(triangulation, zs, gradients, hessians, facts.estimator, scheme, net, 0.0, z_exponent=exponent)
    surf._locator = locator  # its scan table, built for the certificate, serves the grid too
    return surf


def neighbours(points: np.ndarray, sites: np.ndarray, m: int) -> dict:
    """``sites`` (distinct; in the k-d tree's leaf order, so the fits that follow touch memory
    in cache) with the distances and indices of their ``m + 1`` nearest sites, the site itself
    first."""
    tree = cKDTree(points)
    member = np.zeros(len(points), dtype=bool)
    member[sites] = True
    sites = tree.indices[member[tree.indices]]  # the leaf order, kept to the sites asked
    distance, index = tree.query(points[sites], k=m + 1, workers=1)  # one process per core
    return {"sites": sites, "distance": distance.reshape(len(sites), m + 1), "index": index.reshape(len(sites), m + 1)}


def _sites(xs: np.ndarray, ys: np.ndarray, facts: GlobalFacts) -> Sites:
    """The sites in the global unit coordinates (the same arithmetic as ``unit_sites``)."""
    norm = facts.normalization
    points = np.empty((len(xs), 2))
    points[:, 0], points[:, 1] = norm.to_unit(xs, ys)
    return Sites(xs, ys, points, norm)


def _triangulate(sites: Sites, facts: GlobalFacts):
    return triangulate_sites(sites, facts.triangulator)


def certified(tri, locator: Locator, facts: GlobalFacts, covered: tuple[int, int, int, int], ux: np.ndarray,
              uy: np.ndarray, fits: dict | None = None,
              located: dict | None = None) -> bool | tuple[int, int, int, int] | None:
    """Whether every node of the grid ``ux × uy`` (unit) depends only on global triangles and
    neighbourhoods (see the module docstring), on the triangulation ``tri`` located by
    ``locator`` (the one the surface will grid with, so its scan table is built only once).

    With ``fits`` (a dict), every vertex the nodes use is measured with one k-d tree query,
    whose results go into ``fits`` (``sites``, ``distance``, ``index``: the fits' own
    neighbourhoods, :func:`surface_at`); without, a vertex deep in the rectangle is certified
    by counting instead (:func:`_crowded_deep`). ``located`` (a dict), if given, receives the
    chunks ``(nodes, simplex, bary)`` of the grid's scan as ``scan`` (:meth:`Surface.grid_located`).

    ``covered``: the bins read, a rectangle or a :class:`engine.tiled.certify.Region`.

    Returns True, or what the tile lacks, as half-open rectangles of bins (an (m, 4) array of
    ``(bx0, bx1, by0, by1)``): those each failed disk, box and ball touches, two bins around a
    node no tile triangle holds though it is inside the global hull, and, for an edge of the
    tile's hull that is not the global hull's (the sites beyond are missing), the thin band of
    the hull beyond its line or two bins around it; None when the tile holds too few sites to
    say.
    """
    width = facts.bins.width
    wanted: list[tuple[np.ndarray, np.ndarray]] = []  # (centres (m, 2), radii (m,)) to read around
    boxes: list[tuple[np.ndarray, np.ndarray]] = []  # (lo (m, 2), hi (m, 2)): boxes to read too
    points, triangles, neighbors = tri.unit_points, tri.triangles, tri.neighbors
    found = np.zeros(len(ux) * len(uy), dtype=bool)
    used = np.zeros(len(triangles), dtype=bool)
    scan = located.setdefault("scan", []) if located is not None else None
    for chunk in locator.scan_grid(np.sort(ux), np.sort(uy)):
        nodes, simplex, _ = chunk
        found[nodes] = True
        used[simplex] = True
        if scan is not None:
            scan.append(chunk)
    if fits is not None:  # the triangles the grid will read: the only ones its net needs
        fits["triangles"] = np.flatnonzero(used)
    lost = np.flatnonzero(~found)
    if len(lost):
        gx, gy = np.meshgrid(np.sort(ux), np.sort(uy))
        px, py = gx.ravel()[lost], gy.ravel()[lost]
        inside = ~certify.outside_hull(facts.hull, px, py)
        if inside.any():
            wanted.append((np.column_stack([px[inside], py[inside]]), np.full(int(inside.sum()), 2 * width)))
    used = np.flatnonzero(used)
    if not len(used):
        return _verdict(facts, wanted, boxes)
    check = np.zeros(len(triangles), dtype=bool)
    check[used] = True
    edges_to_hull = []
    if SCHEME_READS_NEIGHBOURS.get(facts.scheme, True):
        across = neighbors[used]
        check[across[across >= 0]] = True
        t, i = np.nonzero(across < 0)
        edges_to_hull.append((used[t], i))
    corner = np.zeros(tri.npoints, dtype=bool)
    corner[triangles[used]] = True
    vertices = np.flatnonzero(corner)  # np.unique's, without its sort
    if facts.estimator == "lsq":
        rings = _within_rings(tri, vertices, LSQ_RINGS - 1)
        in_rings = np.zeros(tri.npoints, dtype=bool)
        in_rings[rings] = True
        check |= in_rings[triangles].any(axis=1)
        t, i = np.nonzero(neighbors < 0)
        ends = np.stack([triangles[t, (i + 1) % 3], triangles[t, (i + 2) % 3]], axis=1)
        touching = in_rings[ends].any(axis=1)
        edges_to_hull.append((t[touching], i[touching]))
        nearest = LSQ_FALLBACK_NEAREST
    else:
        nearest = NEAREST[facts.estimator]
    for t, i in edges_to_hull:
        a = points[triangles[t, (i + 1) % 3]]
        b = points[triangles[t, (i + 2) % 3]]
        local = ~certify.hull_edges_global(facts.hull, a, b)
        if local.any():
            # the global sites beyond the edge are missing: near a global hull edge, in the thin
            # band between the two lines, read it whole (they may be far along it); elsewhere
            # (the edge of what the tile read) they are just beyond: read around the edge
            a, b = a[local], b[local]
            lo, hi = certify.beyond_edge_boxes(facts.hull, a, b)
            band = (hi - lo).min(axis=1) <= THIN_BAND * width
            boxes.append((lo[band], hi[band]))
            a, b = a[~band], b[~band]
            wanted.append(((a + b) / 2, np.sqrt(((b - a) ** 2).sum(axis=1)) / 2 + 2 * width))
    check = np.flatnonzero(check)
    circumcentre, circumradius = certify.circumdisks(points, triangles[check])
    centre, radius = circumcentre.copy(), circumradius.copy()
    _clip_to_hull(tri, facts, check, centre, radius)
    known = certify.disks_known(facts.bins, covered, centre, radius)
    if not known.all():  # huge circumdisks near the hull: only their part inside it can hold sites
        bad = np.flatnonzero(~known)
        centre, radius = centre[bad], radius[bad]
        centre, radius, missed = certify.clip_to_hull(facts.hull, centre, radius)
        known = missed | certify.disks_known(facts.bins, covered, centre, radius)
        if not known.all():
            # the cut disks still reach far along the hull (a long chord of its edge's line):
            # bound disk ∩ hull by its box instead, the box of either disk (the circumdisk,
            # or the cut one, which holds the circumdisk's part inside the hull): a thin band
            rest = np.flatnonzero(~known)
            lo, hi, empty = certify.disk_hull_boxes(facts.hull, centre[rest], radius[rest])
            lo0, hi0, empty0 = certify.disk_hull_boxes(facts.hull, circumcentre[bad[rest]], circumradius[bad[rest]])
            lo, hi, empty = np.maximum(lo, lo0), np.minimum(hi, hi0), empty | empty0
            inside = empty | certify.boxes_known(facts.bins, covered, lo, hi)
            known[rest] = True  # wanted as boxes, if at all, not as disks
            lo, hi = lo[~inside], hi[~inside]
            # a thin band along the hull is what a sliver on the hull needs: read it whole. A
            # wide box is the tile's own artefact, a sliver along the edge of what it read,
            # whose disk spans the hull (no such empty disk exists in the data); the sites it
            # lacks are just beyond that edge: read towards it, a few bins at a time (the aim of
            # the widening only, never the certificate's test)
            artefact = (hi - lo).min(axis=1) > THIN_BAND * facts.bins.width
            if artefact.any():
                bx0, bx1, by0, by1 = certify.Region.of(facts.bins, covered).bounds
                reach = ARTEFACT_REACH * facts.bins.width
                near_lo = facts.bins.origin + np.array([bx0, by0]) * facts.bins.width - reach
                near_hi = facts.bins.origin + np.array([bx1, by1]) * facts.bins.width + reach
                lo[artefact] = np.clip(lo[artefact], near_lo, near_hi)
                hi[artefact] = np.clip(hi[artefact], near_lo, near_hi)
            boxes.append((lo, hi))
    if tri.npoints < nearest + 1:
        return None
    if fits is not None:  # the fits need every vertex's neighbours: one query measures all
        fits.update(neighbours(points, vertices, nearest))
        ask, ball = fits["sites"], fits["distance"][:, nearest]
    else:
        # a vertex with enough sites close by, deep inside the rectangle, needs no k-d tree
        # query (see _crowded_deep); the others are measured
        ask = vertices[~_crowded_deep(facts.bins, covered, points, vertices, nearest)]
        ball = np.zeros(0)
        if len(ask):
            distance, _ = cKDTree(points).query(points[ask], k=nearest + 1)
            ball = distance[:, nearest]
    known_balls = certify.disks_known(facts.bins, covered, points[ask], ball)
    wanted += [(centre[~known], radius[~known]), (points[ask][~known_balls], ball[~known_balls])]
    return _verdict(facts, wanted, boxes)


def _verdict(facts: GlobalFacts, wanted, boxes=()) -> bool | list[tuple[int, int, int, int]] | None:
    """True when nothing is wanted, else the rectangles of bins the wanted disks and boxes
    touch, one a group (None if unbounded)."""
    wanted = [(c, r) for c, r in wanted if len(r)]
    boxes = [(lo, hi) for lo, hi in boxes if len(lo)]
    if not wanted and not boxes:
        return True
    rectangles = []
    for centre, radius in wanted:
        if not (np.isfinite(radius).all() and np.isfinite(centre).all()):
            return None
        rectangles.append(certify.disk_bins(facts.bins, centre, radius))
    for lo, hi in boxes:
        if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
            return None
        rectangles.append(certify.box_bins(facts.bins, lo, hi))
    return np.concatenate(rectangles)


#: a vertex whose 3 × 3 bins hold this many more tile sites than it needs neighbours, with
#: three bins of the rectangle read on every side, has its ball of neighbours inside (below)
DEEP_BINS = 3


def _crowded_deep(bins, covered, points: np.ndarray, vertices: np.ndarray, nearest: int) -> np.ndarray:
    """Which vertices have their ball of ``nearest`` neighbours inside the region read, by counting.

    A vertex in bin b has every site of the 3 × 3 bins around b within 2√2 bin widths (plus
    rounding); if those bins hold at least ``nearest + 1`` tile sites (itself and ``nearest``
    others), its ``nearest``-th neighbour is no farther, and the ball of that radius lies
    within bins b - 3 … b + 3. When those are all read, the ball is certified without a
    query: the interior of a tile, which is most of it. ``covered``: a rectangle of bins or a
    :class:`engine.tiled.certify.Region`.
    """
    region = certify.Region.of(bins, covered)
    bx0, bx1, by0, by1 = region.bounds
    w, h = bx1 - bx0, by1 - by0
    if w < 2 * DEEP_BINS + 1 or h < 2 * DEEP_BINS + 1:
        return np.zeros(len(vertices), dtype=bool)
    bx, by = bins.index(points[:, 0], points[:, 1])
    counts = np.bincount(np.clip(by - by0, 0, h - 1) * w + np.clip(bx - bx0, 0, w - 1), minlength=w * h).reshape(h, w)
    vx, vy = bx[vertices] - bx0, by[vertices] - by0
    deep = (vx >= DEEP_BINS) & (vx < w - DEEP_BINS) & (vy >= DEEP_BINS) & (vy < h - DEEP_BINS)
    if len(region.rectangles) > 1:  # and every bin of the window read
        read = np.zeros((h, w), dtype=bool)
        for r0, r1, s0, s1 in region.rectangles:
            read[s0 - by0 : s1 - by0, r0 - bx0 : r1 - bx0] = True
        window = range_sums(summed_area_table(read), vx - DEEP_BINS, vx + DEEP_BINS + 1, vy - DEEP_BINS, vy + DEEP_BINS + 1)
        deep &= window == (2 * DEEP_BINS + 1) ** 2
    near = range_sums(summed_area_table(counts), vx - 1, vx + 2, vy - 1, vy + 2)
    return deep & (near >= nearest + 1)


def _clip_to_hull(tri, facts: GlobalFacts, check: np.ndarray, centre: np.ndarray, radius: np.ndarray) -> None:
    """Shrink, in place, the circumdisks of triangles on the global hull to what can hold sites.

    A triangle with an edge AB on the global hull, whose circumcentre lies beyond AB, has most
    of its (often huge) circumdisk outside the hull, where there are no sites. The part on the
    hull's side is the minor segment cut off by AB, and every point of it sees AB at an obtuse
    angle, so it lies in the disk with diameter AB (Thales): that disk is tested instead.
    """
    points, triangles, neighbors = tri.unit_points, tri.triangles, tri.neighbors
    rows, edge = np.nonzero(neighbors[check] < 0)
    if not len(rows):
        return
    t = check[rows]
    a = points[triangles[t, (edge + 1) % 3]]
    b = points[triangles[t, (edge + 2) % 3]]
    on_hull = certify.hull_edges_global(facts.hull, a, b)
    d = b - a
    beyond = d[:, 0] * (centre[rows, 1] - a[:, 1]) - d[:, 1] * (centre[rows, 0] - a[:, 0]) < 0  # right of a → b
    shrink = on_hull & beyond
    rows, a, b = rows[shrink], a[shrink], b[shrink]
    centre[rows] = (a + b) / 2
    radius[rows] = np.sqrt(((b - a) ** 2).sum(axis=1)) / 2


def _within_rings(tri, vertices: np.ndarray, depth: int) -> np.ndarray:
    """The sites within ``depth`` Delaunay edges of any of ``vertices``."""
    indptr, indices = tri.vertex_neighbors
    seen = np.zeros(tri.npoints, dtype=bool)
    seen[vertices] = True
    frontier = vertices
    for _ in range(depth):
        counts = indptr[frontier + 1] - indptr[frontier]
        starts = np.repeat(indptr[frontier], counts)
        offsets = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        new = np.unique(indices[starts + offsets])
        new = new[~seen[new]]
        seen[new] = True
        frontier = new
    return np.flatnonzero(seen)
