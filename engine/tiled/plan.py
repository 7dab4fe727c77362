"""What every tile must share with the global surface: the raster layout and the global facts.

A tile's surface equals the global one only if it is built exactly as ``engine.reconstruct``
would build the global one. Two things there depend on *all* the points, so they are computed
once, before any tile, and handed to every tile:

* the :class:`engine.triangulation.Normalization` (centre and side of the bounding box of all
  sites): a tile works in the very same unit coordinates, so its Qhull input, its k-d tree
  distances and its patch ordinates are the global ones to the last bit;
* the convex hull of all sites (nodes outside it are NaN, and a tile edge with no neighbour is
  certified as a hull edge against it), and an occupancy grid of *bins*: which bins hold any
  site at all. The bins are also the unit in which a tile asks for points, so "the region a
  tile has points for" is a rectangle of bins, known exactly, plus every empty bin.

The raster's nodes are cell centres, as GDAL lays them out: column ``i`` at
``xmin + (i + ½)·cell``, row ``j`` at ``ymax − (j + ½)·cell`` (north up).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from engine.derivatives import AUTO_GLOBAL_LIMIT
from engine.triangulation import Normalization, centred

#: sites per bin on average: small enough that a halo of a few bins is a few site spacings,
#: large enough that the occupancy tables stay small
SITES_PER_BIN = 32
#: at most this many bins (their summed-area table is 8 bytes a bin, shipped to every task)
MAX_BINS = 1 << 20
#: at most this many tiles, one task each: a Dask graph of millions of tasks takes its
#: scheduler hours and gigabytes before the first tile runs (10⁹ points at cell 1 in 256²
#: tiles are 15 300); a cell mistaken by orders of magnitude (degrees for metres) is refused
#: at once instead of hanging
MAX_TILES = 1 << 20


@dataclass(frozen=True)
class Layout:
    """The raster: bounds, cell size and the tiling of its nodes.

    ``bounds`` is ``(xmin, ymin, xmax, ymax)``; there are ``nx = ceil((xmax - xmin)/cell)``
    columns and ``ny`` rows, cut into tiles of ``tile × tile`` nodes (the last ones smaller).
    """

    xmin: float
    ymin: float
    xmax: float
    ymax: float
    cell: float
    tile: int

    @classmethod
    def make(cls, bounds, cell: float, tile: int) -> "Layout":
        xmin, ymin, xmax, ymax = (float(b) for b in bounds)
        cell = float(cell)
        if not (math.isfinite(cell) and cell > 0):
            raise ValueError(f"cell size must be a positive number, got {cell}")
        if not all(math.isfinite(b) for b in (xmin, ymin, xmax, ymax)) or xmax <= xmin or ymax <= ymin:
            # strictly: (0, 1, 0, 1), Surface.bounds' order (xmin, xmax, ymin, ymax), was a raster of one node
            raise ValueError(f"bounds must be finite (XMIN, YMIN, XMAX, YMAX) with XMIN < XMAX and YMIN < YMAX, got "
                             f"{tuple(bounds)} (Surface.bounds is (xmin, xmax, ymin, ymax): reorder it)")
        if int(tile) < 1:
            raise ValueError(f"tile must be at least 1 node, got {tile}")
        layout = cls(xmin, ymin, xmax, ymax, cell, int(tile))
        # estimated in floats first: a cell of 1e-300 makes node counts that no float holds (or inf);
        # the exact count lies within a tile per row and column of this, so twice the limit surely exceeds it
        across = max((xmax - xmin) / cell, 1.0) / layout.tile  # tiles along x and y, at least one node each
        down = max((ymax - ymin) / cell, 1.0) / layout.tile
        if not math.isfinite(across * down):
            size = "more nodes than a float can count"
        elif across * down > 2.0 * MAX_TILES:
            size = f"{across * layout.tile:.3g} × {down * layout.tile:.3g} nodes: {across * down:.3g} tiles"
        else:
            count = math.ceil(layout.nx / layout.tile) * math.ceil(layout.ny / layout.tile)
            size = f"{layout.nx:,} × {layout.ny:,} nodes: {count:,} tiles" if count > MAX_TILES else ""
        if size:
            raise ValueError(
                f"a raster at cell {cell:g} has {size}, more than {MAX_TILES:,} tiles of {layout.tile}² nodes; "
                f"give a larger cell (the bounds span {xmax - xmin:g} × {ymax - ymin:g}) or larger tiles")
        return layout

    @property
    def nx(self) -> int:
        return max(1, math.ceil((self.xmax - self.xmin) / self.cell - 1e-9))

    @property
    def ny(self) -> int:
        return max(1, math.ceil((self.ymax - self.ymin) / self.cell - 1e-9))

    def xs(self, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Node x of columns ``start:stop`` (the same floats whatever the tile)."""
        return self.xmin + (np.arange(start, self.nx if stop is None else stop) + 0.5) * self.cell

    def ys(self, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Node y of rows ``start:stop``, descending (north up)."""
        return self.ymax - (np.arange(start, self.ny if stop is None else stop) + 0.5) * self.cell

    def chunks(self) -> tuple[tuple[int, ...], tuple[int, ...]]:
        """Dask chunks (rows, columns): one chunk per tile."""

        def split(n: int) -> tuple[int, ...]:
            return tuple(min(self.tile, n - s) for s in range(0, n, self.tile))

        return split(self.ny), split(self.nx)


def summed_area_table(grid: np.ndarray) -> np.ndarray:
    """``grid``'s summed-area table: one row and one column of zeros first, then the running sums
    down and across (int64), so that :func:`range_sums` reads any rectangle's sum in four reads."""
    table = np.zeros((grid.shape[0] + 1, grid.shape[1] + 1), np.int64)
    table[1:, 1:] = grid.cumsum(0).cumsum(1)
    return table


def range_sums(table: np.ndarray, bx0, bx1, by0, by1) -> np.ndarray:
    """Sums of a grid over the half-open ranges ``[bx0, bx1) × [by0, by1)`` of its columns and
    rows, from its summed-area ``table`` (one row and column more than the grid, zeros first):
    four reads per range. Arrays broadcast; ranges are clipped to the grid, empty ones sum 0."""
    nby, nbx = table.shape[0] - 1, table.shape[1] - 1
    bx0, bx1 = np.clip(bx0, 0, nbx), np.clip(bx1, 0, nbx)
    by0, by1 = np.clip(by0, 0, nby), np.clip(by1, 0, nby)
    bx1, by1 = np.maximum(bx1, bx0), np.maximum(by1, by0)
    return table[by1, bx1] - table[by0, bx1] - table[by1, bx0] + table[by0, bx0]


@dataclass(frozen=True)
class Bins:
    """A grid of square bins over the sites' bounding box, in unit coordinates.

    Bin ``(bx, by)`` holds the sites with ``floor((u - origin)/width) == (bx, by)`` (clipped to
    the grid); ``occupied`` (by, bx) says which hold any, ``table`` is its summed-area table
    (by + 1, bx + 1), so the occupied bins of any rectangle of bins are counted in O(1).
    """

    origin: np.ndarray  # (2,) unit coordinates of the grid's lower-left corner
    width: float
    shape: tuple[int, int]  # (nby, nbx)
    occupied: np.ndarray
    table: np.ndarray

    @classmethod
    def plan(cls, unit_lo: np.ndarray, unit_hi: np.ndarray, n: int) -> "Bins":
        """An empty grid sized for ``n`` sites in the unit box ``[unit_lo, unit_hi]``."""
        extent = np.maximum(unit_hi - unit_lo, 0.0)
        count = min(MAX_BINS, max(1, n // SITES_PER_BIN))
        area = float(extent[0] * extent[1])
        width = math.sqrt(area / count) if area > 0 else float(extent.max()) / count
        width = max(width, float(extent.max()) / 4096, 1e-12)  # at most 4096 bins along an axis
        nbx = max(1, min(4096, math.ceil(extent[0] / width)))
        nby = max(1, min(4096, math.ceil(extent[1] / width)))
        shape = (nby, nbx)
        return cls(np.asarray(unit_lo, float), width, shape, np.zeros(shape, bool), np.zeros((nby + 1, nbx + 1), np.int64))

    def index(self, ux: np.ndarray, uy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bin (bx, by) of each unit point, clipped to the grid."""
        nby, nbx = self.shape
        bx = np.clip(np.floor((ux - self.origin[0]) / self.width), 0, nbx - 1).astype(np.int64)
        by = np.clip(np.floor((uy - self.origin[1]) / self.width), 0, nby - 1).astype(np.int64)
        return bx, by

    def count(self, ux: np.ndarray, uy: np.ndarray) -> np.ndarray:
        """(nby, nbx) number of the given points in each bin (summed over chunks by the caller)."""
        bx, by = self.index(ux, uy)
        nby, nbx = self.shape
        return np.bincount(by * nbx + bx, minlength=nby * nbx).reshape(self.shape)

    def with_counts(self, counts: np.ndarray) -> "Bins":
        occupied = counts > 0
        return Bins(self.origin, self.width, self.shape, occupied, summed_area_table(occupied))

    def occupied_in(self, bx0, bx1, by0, by1) -> np.ndarray:
        """Occupied bins in the half-open ranges ``[bx0, bx1) × [by0, by1)`` (arrays broadcast;
        empty ranges count 0)."""
        return range_sums(self.table, bx0, bx1, by0, by1)

    def bin_range(self, lo: float, hi: float, axis: int) -> tuple[int, int]:
        """Half-open range of bins along ``axis`` that meet ``[lo, hi]`` (unit coordinates)."""
        size = self.shape[1 - axis]
        first = math.floor((lo - self.origin[axis]) / self.width)
        last = math.floor((hi - self.origin[axis]) / self.width)
        return max(0, min(size, first)), max(0, min(size, last + 1))


@dataclass(frozen=True)
class GlobalFacts:
    """What all the sites determine and every tile needs (see the module docstring)."""

    count: int
    normalization: Normalization
    hull: np.ndarray  # (h, 2) unit coordinates of the convex hull, counter-clockwise
    bins: Bins
    estimator: str  # resolved: "auto" only when ``whole``
    scheme: str
    whole: bool = False  # every tile reads every site (an estimator choice that is global)
    triangulator: str = "qhull"
    duplicates: str = "raise"  # as reconstruct's: repeated sites of different values refused, or averaged


def normalization_of(total: "Summary", rescale: bool) -> Normalization:
    """Exactly ``Normalization.fit(all x, all y)``: it uses only the extremes (``rescale``) or
    the hull's vertices, which the chunks' hull vertices include."""
    if rescale:
        return Normalization.fit(np.array([total.xmin, total.xmax]), np.array([total.ymin, total.ymax]), rescale=True)
    return Normalization.fit(total.hull_x, total.hull_y)


def hull_of(unit_points: np.ndarray, count: int) -> np.ndarray:
    """Counter-clockwise convex hull vertices (h, 2) of unit points (the hull candidates of
    ``count`` sites); ValueError if they span no area (no global surface either)."""
    collinear = ValueError(
        f"all {count} sites are collinear (or coincide): they span no area, so there is no surface to build"
    )
    if len(unit_points) < 3:
        raise collinear
    try:
        hull = ConvexHull(unit_points)
    except QhullError:
        raise collinear from None
    return np.ascontiguousarray(unit_points[hull.vertices])  # 2-D hulls come counter-clockwise


@dataclass(frozen=True)
class Summary:
    """Per chunk of sites (a file, a partition): count, extremes and convex-hull vertices, in
    the user's coordinates; :func:`combine` merges them into the global ones.

    ``sites`` are the chunk's distinct (x, y), (m, 2) sorted, when there are at most
    :data:`DISTINCT_UP_TO` of them, else ``None`` (many): ``auto`` chooses by the number of
    distinct sites, as ``engine.reconstruct`` counts them after merging repeats, and only that
    number near the limit matters (:func:`distinct_sites`).
    """

    count: int
    xmin: float
    xmax: float
    ymin: float
    ymax: float
    hull_x: np.ndarray
    hull_y: np.ndarray
    sites: np.ndarray | None = None


#: a chunk keeps its distinct sites when there are at most this many (one more than ``auto``'s
#: limit: enough to tell "at most the limit" from "above it")
DISTINCT_UP_TO = AUTO_GLOBAL_LIMIT + 1


def _few_distinct(x: np.ndarray, y: np.ndarray, up_to: int = DISTINCT_UP_TO) -> np.ndarray | None:
    """The distinct (x, y) of a chunk, sorted, if there are at most ``up_to``, else None.

    Exact equality, as :func:`engine.validation.merge_duplicates` merges (so -0.0 is 0.0). A
    prefix of ``4 · up_to`` points with more than ``up_to`` distinct ones settles it without a
    sort of the whole chunk (the common case: a survey's points are distinct).
    """
    for stop in (min(len(x), 4 * up_to), len(x)):
        pairs = np.unique(np.column_stack([x[:stop], y[:stop]]) + 0.0, axis=0)  # + 0.0: -0.0 → 0.0
        if len(pairs) > up_to:
            return None
        if stop == len(x):
            return pairs
    return None  # pragma: no cover (the loop returns)


def _union(parts) -> np.ndarray | None:
    """The distinct sites of all the chunks, if at most :data:`DISTINCT_UP_TO`, else None."""
    sites = [p.sites for p in parts]
    if any(s is None for s in sites):
        return None
    union = np.unique(np.concatenate([np.zeros((0, 2)), *sites]), axis=0)
    return union if len(union) <= DISTINCT_UP_TO else None


def distinct_count(total: "Summary") -> int:
    """The number of distinct (x, y) that :func:`combine`'s ``total`` holds: exact up to
    :data:`DISTINCT_UP_TO`, and more than that when it is that (``auto`` compares it with its
    limit, one less)."""
    return DISTINCT_UP_TO + 1 if total.sites is None else len(total.sites)


def summarize(x: np.ndarray, y: np.ndarray) -> Summary:
    """The :class:`Summary` of one chunk (hull vertices only; all points when under 3)."""
    if len(x) == 0:
        return Summary(0, np.inf, -np.inf, np.inf, -np.inf, np.zeros(0), np.zeros(0), np.zeros((0, 2)))
    keep = np.arange(len(x))
    if len(x) >= 3:
        candidates = hull_candidates(x, y)
        # centred as reconstruct's hull is: in user coordinates Qhull took 90 sites 3e-10 off a
        # line 3e-3 long at 4.5e5 for collinear, which reconstruct triangulates
        _, _, px, py = centred(x[candidates], y[candidates])
        try:
            keep = candidates[ConvexHull(np.column_stack([px, py])).vertices]
        except QhullError:  # collinear chunk: its two ends are its hull
            order = np.lexsort((y, x))
            keep = np.array([order[0], order[-1]])
    x, y = np.asarray(x, float), np.asarray(y, float)
    return Summary(len(x), float(x.min()), float(x.max()), float(y.min()), float(y.max()),
                   x[keep], y[keep], _few_distinct(x, y))


def hull_candidates(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Indices of the points that may be convex-hull vertices: all but those clearly inside the
    octagon of the extreme points along x, y, x + y and x − y (Akl and Toussaint 1978, "A fast
    convex hull algorithm", Inf. Process. Lett. 7). The octagon lies inside the hull, so a
    point strictly inside it is no hull vertex; "clearly" is a margin of 1e-9 of the extent
    squared on the cross products, so rounding can only keep a point, never drop a vertex.
    For 10⁶ uniform points Qhull then sees a few thousand.
    """
    s, d = x + y, x - y
    # extreme points in counter-clockwise order of their outward directions (180°, 225°, … 135°)
    corners = [np.argmin(x), np.argmin(s), np.argmin(y), np.argmax(d), np.argmax(x), np.argmax(s), np.argmax(y), np.argmin(d)]
    px, py = x[corners], y[corners]
    extent = max(float(x.max() - x.min()), float(y.max() - y.min()))
    margin = 1e-9 * extent * extent
    if not (np.isfinite(margin) and margin > 0):
        return np.arange(len(x))
    inside = np.ones(len(x), dtype=bool)
    for k in range(8):
        ax, ay, bx, by = px[k], py[k], px[(k + 1) % 8], py[(k + 1) % 8]
        if ax == bx and ay == by:
            continue  # two directions share an extreme point: no edge
        inside &= (bx - ax) * (y - ay) - (by - ay) * (x - ax) > margin
    return np.flatnonzero(~inside)


def combine(parts) -> Summary:
    parts = list(parts)
    return Summary(
        sum(p.count for p in parts),
        min(p.xmin for p in parts), max(p.xmax for p in parts),
        min(p.ymin for p in parts), max(p.ymax for p in parts),
        np.concatenate([p.hull_x for p in parts]), np.concatenate([p.hull_y for p in parts]),
        _union(parts),
    )
