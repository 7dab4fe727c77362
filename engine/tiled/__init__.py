"""Rasters (DEMs) of the surface, tile by tile on Dask, equal to the global surface at the seams.

:func:`grid` returns an :class:`xarray.DataArray` backed by a lazy :mod:`dask.array`: one chunk
per tile, each computed by a task that reads only the tile's points plus a halo
(:mod:`engine.tiled.sources`), builds the surface in the global unit coordinates with the global
choices (:mod:`engine.tiled.plan`), certifies that every triangle and estimator neighbourhood its
nodes use is the global one, widening the halo until they are (:mod:`engine.tiled.certify`,
:mod:`engine.tiled.tile`), and evaluates its nodes. The raster therefore equals
``engine.reconstruct(all points).grid(xs, ys)`` at every node, up to rounding, on lattices too
(co-circular ties are broken by the sites alone, :mod:`engine.cocircular`).

Dask and xarray are imported only here, when a raster is asked for: ``engine.reconstruct`` and
``Surface.grid`` never need them (``pip install "bezsurf[scale]"``).
"""

from __future__ import annotations

import math
import os
import warnings
from typing import Any, Sequence

import numpy as np

from engine import validation
from engine.tiled.plan import Bins, GlobalFacts, Layout, combine, distinct_count, hull_of, normalization_of
from engine.tiled.partition import BlockSource, TableSource, is_table
from engine.tiled.sources import ArraySource, FileSource, expand_paths, file_source
from engine.tiled.tile import (INITIAL_HALO, NEAREST, SCHEME_READS_NEIGHBOURS, around, grid_block, node_bins, tile_bounds,
                               tile_values, whole_surface)

#: nodes along a side of a tile by default: 256² nodes, about as many sites plus a 20 % halo,
#: ~1.1 CPU s and ~55 MiB a tile; measured at 10⁶ points on 2 cores (benchmarks/RESULTS.md,
#: Triangle both sides): 0.76 × the global wall time and 0.54 × its peak memory, where 512²
#: tiles (4 tasks) took 1.59 × and 1.01 × (two tiles at a time, and the last two alone)
DEFAULT_TILE = 256

__all__ = ["DEFAULT_TILE", "ArraySource", "BlockSource", "FileSource", "TableSource", "Prepared", "as_dask_array", "as_dataarray", "grid", "prepare"]


class Prepared:
    """A source with its global facts and raster layout, ready for tiles (see :func:`prepare`)."""

    def __init__(self, source, facts: GlobalFacts, layout: Layout, crs: str | None):
        self.source, self.facts, self.layout, self.crs = source, facts, layout, crs

    @property
    def shape(self) -> tuple[int, int]:
        return self.layout.ny, self.layout.nx

    @property
    def tiles(self) -> int:
        rows, cols = self.layout.chunks()
        return len(rows) * len(cols)

    def misses_the_points(self) -> bool:
        """Whether every node lies outside the bounding box of the points' convex hull, so every
        value is NaN (bounds or a cell mistyped; a raster that merely overlaps it is not)."""
        xs, ys = self.layout.xs(), self.layout.ys()  # the corner nodes (a row and a column, not the raster)
        ux, uy = self.facts.normalization.to_unit(xs[[0, -1]], ys[[0, -1]])
        hull = self.facts.hull
        return bool(ux.max() < hull[:, 0].min() or ux.min() > hull[:, 0].max()
                    or uy.max() < hull[:, 1].min() or uy.min() > hull[:, 1].max())


def resolve_choices(estimator: str | None, scheme: str | None, count: int) -> tuple[str, str, bool]:
    """``(estimator, scheme, whole)`` as every tile must use them.

    ``auto`` picks by the *global* number of distinct sites (``count``: repeats merged, as
    ``engine.reconstruct`` merges them before it chooses), so it is resolved here: the multiquadric
    (all tiles then read every site: it is a global fit) up to its limit, the cubic above.
    ``multiquadric`` itself fits all sites at once and cannot be tiled. Plugin estimators and
    schemes are refused: their neighbourhoods are unknown, so their seams could not be certified.
    """
    from engine import DEFAULT_ESTIMATOR, DEFAULT_SCHEME
    from engine.derivatives import AUTO_GLOBAL_LIMIT

    registry_names = _names()
    estimator = estimator or DEFAULT_ESTIMATOR
    scheme = scheme or DEFAULT_SCHEME
    for kind, name in (("estimators", estimator), ("schemes", scheme)):
        if name not in registry_names[kind]:
            from engine.registry import default_registry

            default_registry().get(kind, name)  # raises, listing what is available
    whole = False
    if estimator == "auto":
        if count <= AUTO_GLOBAL_LIMIT:
            whole = True
        else:
            estimator = "cubic"
    elif estimator == "multiquadric":
        raise ValueError(
            "the multiquadric estimator fits all sites at once, so it cannot be tiled; "
            f"use one of {', '.join(sorted([*NEAREST, 'lsq']))} (or engine.reconstruct for a small data set)"
        )
    elif estimator not in NEAREST and estimator != "lsq":
        raise ValueError(
            f"estimator {estimator!r} is not a built-in local estimator, so its neighbourhoods cannot be "
            f"certified at tile seams; use one of {', '.join(sorted([*NEAREST, 'lsq', 'auto']))}"
        )
    if scheme not in SCHEME_READS_NEIGHBOURS:
        raise ValueError(
            f"scheme {scheme!r} is not a built-in scheme, so what its patches read cannot be certified at "
            f"tile seams; use one of {', '.join(sorted(SCHEME_READS_NEIGHBOURS))}"
        )
    return estimator, scheme, whole


def _names() -> dict[str, set[str]]:
    from engine.registry import default_registry

    registry = default_registry()
    return {kind: set(registry.kind(kind)) for kind in ("estimators", "schemes")}


def _block_bins(norm, bins: Bins, layout: Layout) -> int:
    """Bins along a side of a partition block: a tile's extent, so a tile with its halo reads
    about four blocks (a block per tile would leave most reads spanning nine)."""
    ux0, uy0 = norm.to_unit(0.0, 0.0)
    ux1, uy1 = norm.to_unit(layout.tile * layout.cell, layout.tile * layout.cell)
    extent = max(abs(float(ux1 - ux0)), abs(float(uy1 - uy0)))
    return max(1, min(max(bins.shape), math.ceil(extent / bins.width)))


def _as_source(source: Any, scratch: str | None = None, columns=None, drop_nan: bool = False, crs: str | None = None):
    from engine.io import PointSet

    if isinstance(source, (ArraySource, FileSource, TableSource)):
        return source
    if isinstance(source, PointSet):
        return ArraySource(source.x, source.y, source.z)
    if isinstance(source, (str, os.PathLike)) or (
        isinstance(source, (list, tuple)) and source and all(isinstance(s, (str, os.PathLike)) for s in source)
    ):
        paths = expand_paths(source)
        if is_table(paths):
            return TableSource(paths, columns, drop_nan, scratch=scratch)
        return file_source(paths, crs=crs)
    if isinstance(source, (list, tuple)) and len(source) == 3:
        return ArraySource(*source)
    raise ValueError(
        "source must be (x, y, z) arrays, an engine.PointSet, or a path, directory or glob of data files"
    )


class EmptyFilesWarning(UserWarning):
    """Some of the files given hold no points; they are left out (the others make the raster)."""


def prepare(source: Any, cell: float, bounds: Sequence[float] | None = None, tile: int = DEFAULT_TILE,
            estimator: str | None = None, scheme: str | None = None, rescale: bool = False,
            crs: str | None = None, compute=None, triangulator: str = "qhull",
            scratch: str | None = None, duplicates: str = "raise") -> Prepared:
    """Read the source's global facts (two passes: extremes and hulls, then bin counts).

    ``compute`` runs a list of dask delayed objects (default ``dask.compute``, e.g. a
    distributed client's ``lambda objs: client.gather(client.compute(objs))``). Tables (CSV,
    Parquet) are shuffled by block into a temporary directory under ``scratch`` (default the
    system's temporary directory; on a cluster, storage every worker reads), removed when the
    prepared source is garbage-collected (:mod:`engine.tiled.partition`); so are LAS/LAZ, ``.npy`` or ``.npz``
    files of which one holds more than :data:`engine.tiled.ranges.CHUNK_POINTS` rows, read in ranges of
    rows (:mod:`engine.tiled.ranges`; with ``compute`` only if ``scratch``, or the source's, says
    where every worker reads the blocks: else each task reads the files whole, as for smaller ones).
    """
    from engine.triangulation import TRIANGULATORS

    if triangulator not in TRIANGULATORS:
        raise ValueError(f"unknown triangulator {triangulator!r}; available: {', '.join(TRIANGULATORS)}")
    validation.check_duplicates_option(duplicates)
    source = _as_source(source, scratch, crs=crs)
    if isinstance(source, FileSource):  # a file too large to read whole is cut into ranges of rows
        from engine.tiled.ranges import chunked

        source = chunked(source, scratch, cluster=compute is not None)
    import dask

    run = compute or (lambda objs: dask.compute(*objs))
    if isinstance(source, FileSource):
        summaries, stamps = zip(*run([dask.delayed(source.summarize_file)(p) for p in source.paths]))
        empty = [p for p, s in zip(source.paths, summaries) if s.count == 0]
        if len(empty) == len(source.paths):
            raise ValueError(f"{empty[0]}: holds no points" if len(empty) == 1 else
                             f"none of the {len(empty)} files holds a point ({empty[0]}, ...)")
        if empty:  # a survey's tile over water, or filtered empty: the others still make the raster
            shown = ", ".join(empty[:3]) + (f" and {len(empty) - 3} more" if len(empty) > 3 else "")
            warnings.warn(f"left out {len(empty)} of the {len(source.paths)} files, which hold no points: {shown}",
                          EmptyFilesWarning, stacklevel=2)
            kept = [k for k, s in enumerate(summaries) if s.count]
            source.paths = [source.paths[k] for k in kept]
            summaries, stamps = [summaries[k] for k in kept], [stamps[k] for k in kept]
        source.stamps = dict(zip(source.paths, stamps))
        source.bounds = [(s.xmin, s.xmax, s.ymin, s.ymax) for s in summaries]
    elif isinstance(source, TableSource):
        summaries = [s for s in source.summaries(run) if s.count]
        if not summaries:
            raise ValueError(f"{source.paths[0]}: holds no points")
    else:
        summaries = source.summaries()
    total = combine(summaries)
    if total.count < 3:
        raise ValueError(f"need at least 3 sites to triangulate, got {total.count}")
    norm = normalization_of(total, rescale)
    _check_resolution(total, norm)
    hx, hy = norm.to_unit(total.hull_x, total.hull_y)
    hull = hull_of(np.column_stack([hx, hy]), total.count)
    lo = np.array(norm.to_unit(total.xmin, total.ymin), dtype=float)
    hi = np.array(norm.to_unit(total.xmax, total.ymax), dtype=float)
    bins = Bins.plan(lo, hi, total.count)
    # auto chooses by the distinct sites, as reconstruct counts them once repeats are merged
    name, scheme_name, whole = resolve_choices(estimator, scheme, distinct_count(total))
    if bounds is None:
        bounds = (total.xmin, total.ymin, total.xmax, total.ymax)
    layout = Layout.make(bounds, cell, tile)
    if isinstance(source, FileSource):
        # joined by a tree of tasks: what comes back is one grid of booleans, whatever the files
        # (and each task gets the bins' layout alone, not their empty 9 MiB tables at 2²⁰ bins)
        from engine.tiled.partition import _grid_only, merge_occupancy, tree_reduce

        grid = dask.delayed(_grid_only(bins), pure=True)
        counts, = run([tree_reduce([dask.delayed(source.occupancy_file)(p, norm, grid) for p in source.paths],
                                   merge_occupancy, shape=bins.shape)])
    elif isinstance(source, TableSource):
        source = source.partition(norm, bins, _block_bins(norm, bins, layout), run)
        counts = source.counts
    else:
        counts = source.bin_counts(norm, bins)
    bins = bins.with_counts(counts)
    facts = GlobalFacts(total.count, norm, hull, bins, name, scheme_name, whole, triangulator, duplicates)
    if isinstance(source, ArraySource):
        source.prepare(facts)
    return Prepared(source, facts, layout, crs if crs is not None else getattr(source, "crs", None))


def _check_resolution(total, norm) -> None:
    """Refuse sites too few doubles across at their magnitude, as ``reconstruct`` does
    (:func:`engine.triangulation.check_resolution`). Its test reads only the extremes of the
    coordinates, so the summary of all the points decides it for every tile at once; the tiles
    build their sites in the global frame without it, and 400 sites 4 across at 1e14 (255
    doubles) gave a raster 2164 off data of range 5 where ``bezsurf grid`` refused them."""
    from engine.triangulation import Sites, check_resolution

    xs, ys = np.array([total.xmin, total.xmax], dtype=float), np.array([total.ymin, total.ymax], dtype=float)
    ux, uy = norm.to_unit(xs, ys)
    check_resolution(Sites(xs, ys, np.column_stack([ux, uy]), norm))


def grid(source: Any, cell: float, bounds: Sequence[float] | None = None, tile: int = DEFAULT_TILE,
         client=None, estimator: str | None = None, scheme: str | None = None, rescale: bool = False,
         crs: str | None = None, triangulator: str = "qhull", scratch: str | None = None,
         duplicates: str = "raise"):
    """The surface through all the points of ``source`` as a lazy raster, tile by tile.

    Parameters
    ----------
    source:
        ``(x, y, z)`` arrays, an :class:`engine.PointSet`, or a path, directory or glob of data
        files (LAS/LAZ tiles of a survey: each task reads only the files touching its tile;
        a LAS/LAZ, ``.npy`` or ``.npz`` file of more than :data:`engine.tiled.ranges.CHUNK_POINTS` rows is
        cut into ranges of rows and partitioned into blocks first, :mod:`engine.tiled.ranges`).
    cell:
        Node spacing. Node ``(i, j)`` is the cell centre ``(xmin + (i + ½)·cell, ymax − (j + ½)·cell)``.
    bounds:
        ``(xmin, ymin, xmax, ymax)`` of the raster; default the points' bounding box.
    tile:
        Nodes along a side of a tile (one dask chunk, one task).
    client:
        A :class:`distributed.Client` to read the global facts with (the raster then computes
        on it too, as the default scheduler); ``None`` uses dask's default scheduler.
    estimator, scheme, rescale, triangulator, duplicates:
        As for :func:`engine.reconstruct`. Only the built-in local estimators (``cubic``,
        ``renka``, ``rbf``, ``lsq``, ``auto``) and built-in schemes can be tiled.
    crs:
        Recorded in ``attrs["crs"]`` (default: the CRS of LAS/LAZ files, if any; no such
        attribute when there is none).
    scratch:
        Directory for the blocks a CSV or Parquet source, or a LAS/LAZ, ``.npy`` or ``.npz`` file too large
        to read whole (:mod:`engine.tiled.ranges`), is shuffled into (on a cluster, one every worker
        reads; without it a client's tasks read LAS files whole); default the system's
        temporary directory.

    Returns
    -------
    xarray.DataArray
        (y, x) heights, rows north up, NaN outside the convex hull of all points, with ``x`` and
        ``y`` coordinates and ``attrs`` (``cell``, ``estimator``, ``scheme``, ``tile``, and ``crs``
        if known).
        Files (LAS/LAZ, or CSV/Parquet tables, partitioned with :mod:`dask.dataframe`) are
        read by the tasks: no process holds all the points.

    Raises
    ------
    ValueError
        Bad cell or bounds, fewer than three or only collinear points, an estimator that cannot
        be tiled (``multiquadric``, plugins), LAS/LAZ files with different CRS.
    FileNotFoundError
        A path or pattern that names no file.

    >>> import numpy as np, engine.tiled
    >>> rng = np.random.default_rng(1)
    >>> x, y = rng.random((2, 500))
    >>> dem = engine.tiled.grid((x, y, x + y), cell=0.1, bounds=(0, 0, 1, 1), tile=4)
    >>> dem.shape, dem.chunks
    ((10, 10), ((4, 4, 2), (4, 4, 2)))
    >>> bool(abs(float(dem.sel(x=0.55, y=0.45, method="nearest")) - 1.0) < 1e-9)
    True
    """
    compute = None
    if client is not None:
        compute = lambda objs: client.gather(client.compute(list(objs)))  # noqa: E731
        # a cluster's workers run in directories of their own: the paths they open are absolute
        source, scratch = _absolute(source), (os.path.abspath(scratch) if scratch else scratch)
    prepared = prepare(source, cell, bounds, tile, estimator, scheme, rescale, crs, compute, triangulator, scratch,
                       duplicates)
    return as_dataarray(prepared, client)


def _absolute(source: Any) -> Any:
    """``source`` with its paths (a path, glob or list of them) made absolute; anything else as it is."""
    if isinstance(source, (str, os.PathLike)):
        return os.path.abspath(source)
    if isinstance(source, (list, tuple)) and source and all(isinstance(s, (str, os.PathLike)) for s in source):
        return [os.path.abspath(s) for s in source]
    return source


def first_cover(facts: GlobalFacts, layout: Layout, row: int, col: int) -> tuple[int, int, int, int]:
    """The rectangle of bins tile (row, col) reads at its first attempt (its nodes' bins and
    :data:`engine.tiled.tile.INITIAL_HALO` around them), as :func:`tile_values` computes it."""
    j0, j1, i0, i1 = tile_bounds(layout, row, col)
    ux, uy = facts.normalization.to_unit(layout.xs(i0, i1), layout.ys(j0, j1))
    return around(node_bins(facts.bins, ux, uy), INITIAL_HALO, facts.bins.shape)


def as_dataarray(prepared: Prepared, client=None, data=None):
    """The lazy :class:`xarray.DataArray` of a :class:`Prepared` source (``data``: the raster's
    values as they are to be labelled, default :func:`as_dask_array`'s)."""
    import xarray as xr

    layout, facts = prepared.layout, prepared.facts
    attrs = {"cell": layout.cell, "estimator": facts.estimator, "scheme": facts.scheme, "tile": layout.tile}
    if prepared.crs:  # only a known one: rioxarray reads any attrs["crs"] as a CRS, and "" is none
        attrs["crs"] = prepared.crs
    return xr.DataArray(as_dask_array(prepared, client) if data is None else data, dims=("y", "x"),
                        coords={"y": layout.ys(), "x": layout.xs()}, name="z", attrs=attrs)


def as_dask_array(prepared: Prepared, client=None):
    """The raster of a :class:`Prepared` source as a lazy :class:`dask.array.Array` (rows north
    up, one chunk per tile), without xarray: its coordinates are ``prepared.layout.xs()`` and
    ``ys()``. What :func:`as_dataarray` wraps (xarray and pandas cost a process 75 MiB)."""
    import dask
    import dask.array as da

    task = tile_tasks(prepared, client)
    rows, cols = prepared.layout.chunks()
    blocks = [
        [da.from_delayed(dask.delayed(function, pure=True)(*arguments), shape=(h, w), dtype=float)
         for c, w in enumerate(cols) for function, arguments in [task(r, c)]]
        for r, h in enumerate(rows)
    ]
    return da.block(blocks) if blocks else da.zeros((0, 0))


def tile_tasks(prepared: Prepared, client=None):
    """``task(row, col) -> (function, arguments)``: what computes tile (row, col)'s block of the
    raster, ``function(*arguments)``, the arguments holding dask objects (shared inputs) that
    dask replaces by their values. For :func:`as_dask_array`, and for
    :func:`engine.tiled.spool.write_tasks`, whose tasks write the block where it belongs."""
    import dask

    layout, facts, source = prepared.layout, prepared.facts, prepared.source
    views = isinstance(source, BlockSource) and not facts.whole  # each tile gets its own (small) view
    shared = [facts] if views else [facts, source]
    if client is not None:  # ship the shared inputs to every worker once, not with each task
        shared = client.scatter(shared, broadcast=True)
    else:
        shared = [dask.delayed(item, pure=True) for item in shared]
    facts_in, source_in = shared[0], (None if views else shared[1])
    if facts.whole:  # a global estimator choice: one global surface, evaluated tile by tile
        surface = dask.delayed(whole_surface, pure=True)(facts_in, source_in)

        def task(r, c):
            return grid_block, (surface, layout, r, c)
    else:
        def task(r, c):
            # a block index travels with each task as the rows of the blocks its tile reads first
            # (at 10⁹ points in random order the whole index would be 58·10⁶ rows a task)
            tile_source = source.for_tile(source.blocks_under(facts, first_cover(facts, layout, r, c))) if views else source_in
            return tile_values, (facts_in, layout, tile_source, r, c)
    return task
