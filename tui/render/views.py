"""Builders for the five views of the paper's GUI, from plain arrays or from an engine Surface.

* ``triplot``: the Delaunay triangulation in the plane, with its sites (axis 1, 2-D);
* ``trimesh``: the same triangles lifted to the data heights, a 3-D wireframe (axis 1);
* ``mesh``: the reconstructed surface on a regular grid, as a wireframe (axis 2);
* ``surf``: that grid filled and coloured by height (axis 2);
* ``contour``: level curves of the grid, traced by contourpy (axis 2, 2-D).

Grid points outside the convex hull of the sites are NaN (the surface is not defined there);
segments and faces touching them are left out, so the picture ends at the hull like MATLAB's.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from tui.render.scene import ContourLevel, Faces, Lines, Scene, empty_scene
from tui.render.ticks import format_ticks, nice_ticks

#: at most this many contour levels, strictly between the lowest and highest height (as
#: matplotlib's ``MaxNLocator(nbins=10)``, whose levels are never more than its bins; MATLAB's
#: contour also picks about ten)
MAX_LEVELS = 10


def count(n: int, noun: str) -> str:
    """``"1 triangle"``, ``"54 triangles"``.

    >>> count(1, "triangle"), count(54, "triangle")
    ('1 triangle', '54 triangles')
    """
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def triangle_edges(triangles: np.ndarray) -> np.ndarray:
    """Unique undirected edges (k, 2), each as (i, j) with i < j, of (m, 3) triangles.

    >>> triangle_edges(np.array([[0, 1, 2], [2, 1, 3]])).tolist()
    [[0, 1], [0, 2], [1, 2], [1, 3], [2, 3]]
    """
    t = np.asarray(triangles, dtype=np.intp).reshape(-1, 3)
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    e.sort(axis=1)
    return np.unique(e, axis=0)


#: heights that differ by no more than this share of their size are one height: what is left
#: of rounding (a surface of constant data evaluates to 3.7 ± 4e-16); drawn as they come,
#: that noise was stretched over the whole z axis, a landscape of bumps with ticks like
#: ``7.549517 ×1e-15 +3.69999999999999`` (the tolerance of :func:`~tui.render.ticks.nice_ticks`)
FLAT = 1e-12


def flat_height(Z: np.ndarray) -> float | None:
    """The one height of ``Z`` if its finite values agree to :data:`FLAT` of their size
    (the shortest decimal among them: ``3.7``, not ``3.6999999999999997``), else ``None``.

    >>> flat_height(np.array([3.7 - 4e-16, 3.7, 3.7 + 4e-16, np.nan]))
    3.7
    >>> flat_height(np.array([0.0, 0.0])), flat_height(np.array([1.0, 1.001]))
    (0.0, None)
    """
    finite = np.asarray(Z, dtype=float)
    finite = finite[np.isfinite(finite)]
    if len(finite) == 0:
        return None
    lo, hi = float(finite.min()), float(finite.max())
    if hi - lo > FLAT * max(abs(lo), abs(hi)):
        return None
    for digits in range(1, 18):
        value = float(f"{(lo + hi) / 2:.{digits}g}")
        if lo <= value <= hi:
            return value
    return lo


def snap_flat(Z: np.ndarray) -> np.ndarray:
    """``Z`` with its finite values made exactly one height when they are one up to rounding
    (:func:`flat_height`); otherwise ``Z`` itself."""
    Z = np.asarray(Z, dtype=float)
    value = flat_height(Z)
    if value is None:
        return Z
    return np.where(np.isfinite(Z), value, Z)


def _bounds(x: np.ndarray, y: np.ndarray, z: np.ndarray | None = None) -> tuple[float, ...]:
    zb = (0.0, 1.0) if z is None else (float(np.nanmin(z)), float(np.nanmax(z)))
    return (float(np.min(x)), float(np.max(x)), float(np.min(y)), float(np.max(y)), *zb)


def triplot_view(x: np.ndarray, y: np.ndarray, triangles: np.ndarray, title: str | None = None) -> Scene:
    """The triangulation in the plane: every edge once, and the sites.

    >>> s = triplot_view(np.array([0., 1, 0]), np.array([0., 0, 1]), np.array([[0, 1, 2]]))
    >>> s.view, len(s.lines), s.sites.shape
    ('triplot', 3, (3, 2))
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    edges = triangle_edges(triangles)
    points = np.column_stack([x, y])
    ntri = len(np.asarray(triangles).reshape(-1, 3))
    return Scene(
        view="triplot",
        title=title or f"triplot: {len(x)} sites, {count(ntri, 'triangle')}",
        dims=2,
        bounds=_bounds(x, y),
        lines=Lines(points[edges[:, 0]], points[edges[:, 1]]),
        sites=points,
        info={"sites": len(x), "triangles": ntri, "edges": len(edges)},
    )


def trimesh_view(
    x: np.ndarray, y: np.ndarray, z: np.ndarray, triangles: np.ndarray, name: str = "", title: str | None = None
) -> Scene:
    """The triangles lifted to heights ``z`` at the sites: a 3-D wireframe coloured by height,
    with the triangles hiding the edges behind them (MATLAB's ``trimesh``)."""
    x, y, z = (np.asarray(a, dtype=float) for a in (x, y, z))
    if not np.isfinite(z).any():
        return empty_scene(f"no finite heights for {name or 'the data'}", title="trimesh")
    tris = np.asarray(triangles, dtype=np.intp).reshape(-1, 3)
    edges = triangle_edges(tris)
    points = np.column_stack([x, y, z])
    finite = np.isfinite(z)
    edges = edges[finite[edges].all(axis=1)]
    tris = tris[finite[tris].all(axis=1)]
    return Scene(
        view="trimesh",
        title=title or f"trimesh: {name} at {len(x)} sites".replace(":  at", ": at"),
        dims=3,
        bounds=_bounds(x, y, z[finite]),
        lines=Lines(points[edges[:, 0]], points[edges[:, 1]], values=z[edges]),
        faces=Faces(points[tris]),
        color_range=(float(np.nanmin(z)), float(np.nanmax(z))),
        info={"function": name, "sites": len(x), "triangles": len(tris), "edges": len(edges)},
    )


def grid_lines(xs: np.ndarray, ys: np.ndarray, Z: np.ndarray) -> Lines:
    """The wireframe of a grid surface: segments between neighbouring finite grid points,
    along x and along y, each coloured by the heights at its ends."""
    X, Y = np.meshgrid(xs, ys)
    P = np.stack([X, Y, Z], axis=-1)
    starts, ends, values = [], [], []
    for a, b in (((slice(None), slice(None, -1)), (slice(None), slice(1, None))),
                 ((slice(None, -1), slice(None)), (slice(1, None), slice(None)))):
        keep = np.isfinite(Z[a]) & np.isfinite(Z[b])
        starts.append(P[a][keep])
        ends.append(P[b][keep])
        values.append(np.column_stack([Z[a][keep], Z[b][keep]]))
    return Lines(np.concatenate(starts), np.concatenate(ends), np.concatenate(values))


def grid_faces(xs: np.ndarray, ys: np.ndarray, Z: np.ndarray,
               gradients: tuple[np.ndarray, np.ndarray] | None = None) -> Faces:
    """Each grid cell split into two triangles; triangles with a NaN corner are left out.
    ``gradients`` ``(GX, GY)`` laid out like ``Z`` go with the corners."""
    X, Y = np.meshgrid(xs, ys)
    P = np.stack([X, Y, Z], axis=-1) if gradients is None else np.stack([X, Y, Z, *gradients], axis=-1)
    p00, p10, p01, p11 = P[:-1, :-1], P[:-1, 1:], P[1:, :-1], P[1:, 1:]
    k = P.shape[-1]
    tris = np.concatenate(
        [np.stack([p00, p10, p11], axis=-2).reshape(-1, 3, k), np.stack([p00, p11, p01], axis=-2).reshape(-1, 3, k)]
    )
    keep = np.isfinite(tris[..., 2]).all(axis=1)
    if gradients is not None:
        keep &= np.isfinite(tris[..., 3:]).all(axis=(1, 2))
    tris = tris[keep]
    return Faces(np.ascontiguousarray(tris[..., :3]), None if gradients is None else np.ascontiguousarray(tris[..., 3:]))


def _grid_check(xs: np.ndarray, ys: np.ndarray, Z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    xs = np.asarray(xs, dtype=float)
    ys = np.asarray(ys, dtype=float)
    Z = np.asarray(Z, dtype=float)
    if Z.shape != (len(ys), len(xs)):
        raise ValueError(f"grid values have shape {Z.shape}, expected (len(ys), len(xs)) = {(len(ys), len(xs))}")
    return xs, ys, Z


def _grid_scene(view: str, xs: np.ndarray, ys: np.ndarray, Z: np.ndarray, name: str, title: str | None,
                wireframe: bool, gradients: tuple[np.ndarray, np.ndarray] | None = None) -> Scene:
    """The surface on the grid ``Z[j, i] = S(xs[i], ys[j])`` as a 3-D scene: a wireframe with
    hidden lines removed (``mesh``) or filled faces coloured by height with a colour bar (``surf``)."""
    xs, ys, Z = _grid_check(xs, ys, Z)
    if not np.isfinite(Z).any():
        return empty_scene("the surface is undefined on this grid", title=view)
    Z = snap_flat(Z)
    style = {"lines": grid_lines(xs, ys, Z)} if wireframe else {"filled": True, "legend": "colorbar"}
    return Scene(
        view=view,
        title=title or f"{view}: {name} on a {len(xs)}x{len(ys)} grid",
        dims=3,
        bounds=_bounds(xs, ys, Z),
        faces=grid_faces(xs, ys, Z, gradients),
        color_range=(float(np.nanmin(Z)), float(np.nanmax(Z))),
        info={"function": name, "grid": (len(xs), len(ys)), "Z": Z, "xs": xs, "ys": ys},
        **style,
    )


def mesh_view(xs: np.ndarray, ys: np.ndarray, Z: np.ndarray, name: str = "", title: str | None = None) -> Scene:
    """Wireframe of the surface on the grid ``Z[j, i] = S(xs[i], ys[j])``, hidden lines removed."""
    return _grid_scene("mesh", xs, ys, Z, name, title, wireframe=True)


def surf_view(xs: np.ndarray, ys: np.ndarray, Z: np.ndarray, name: str = "", title: str | None = None,
              gradients: tuple[np.ndarray, np.ndarray] | None = None) -> Scene:
    """The grid surface filled, coloured by height (colour bar legend), hidden parts removed;
    lit with the normals of ``gradients`` ``(GX, GY)`` (the surface's exact derivatives on the
    grid, laid out like ``Z``) when given, else with each triangle's own plane."""
    return _grid_scene("surf", xs, ys, Z, name, title, wireframe=False, gradients=gradients)


def contour_levels(zmin: float, zmax: float, max_levels: int = MAX_LEVELS) -> np.ndarray:
    """Round-number levels strictly between the lowest and highest height: the densest
    round spacing (1, 2, 2.5 or 5 x 10^k, :func:`~tui.render.ticks.nice_ticks`) that gives at
    most ``max_levels`` of them; the middle height when no round number lies in between.

    >>> contour_levels(0.0, 1.0).tolist()
    [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]
    >>> contour_levels(0.0145, 1.218).tolist()  # 0.1 apart would be 12 levels
    [0.2, 0.4, 0.6, 0.8, 1.0, 1.2]
    """
    span = zmax - zmin
    inner = np.zeros(0)
    # nice_ticks(n) gives at most n round numbers in [zmin, zmax], so at most n strictly inside;
    # the two ends are seldom round, so ask for more and take the first spacing that fits
    for ticks in range(max_levels + 2, 1, -1):
        levels = nice_ticks(zmin, zmax, ticks)
        inner = levels[(levels > zmin + 1e-9 * span) & (levels < zmax - 1e-9 * span)]
        if len(inner) <= max_levels:
            break
    if len(inner) == 0 and span > 0:
        inner = np.array([(zmin + zmax) / 2])
    return inner


def contour_view(
    xs: np.ndarray,
    ys: np.ndarray,
    Z: np.ndarray,
    name: str = "",
    levels: np.ndarray | None = None,
    title: str | None = None,
) -> Scene:
    """Contour lines of the grid surface at labelled levels, traced by contourpy."""
    import contourpy

    xs, ys, Z = _grid_check(xs, ys, Z)
    if not np.isfinite(Z).any():
        return empty_scene("the surface is undefined on this grid", title="contour")
    Z = snap_flat(Z)
    zmin, zmax = float(np.nanmin(Z)), float(np.nanmax(Z))
    flat = zmax == zmin
    levels = contour_levels(zmin, zmax) if levels is None else np.asarray(levels, dtype=float)
    generator = contourpy.contour_generator(
        xs, ys, np.ma.masked_invalid(Z), line_type=contourpy.LineType.Separate
    )
    contours = tuple(
        ContourLevel(float(level), tuple(np.asarray(p, dtype=float) for p in generator.lines(level)))
        for level in levels
    )
    return Scene(
        view="contour",
        # a flat surface has no level curves: the title says why the frame is empty
        title=title or (f"contour: {name}, flat at z = {format_ticks(np.array([zmin]))[0]}" if flat and not len(levels)
                        else f"contour: {name}, {count(len(levels), 'level')}"),
        dims=2,
        bounds=(float(xs[0]), float(xs[-1]), float(ys[0]), float(ys[-1]), zmin, zmax),
        contours=contours,
        color_range=(zmin, zmax),
        legend="levels",
        info={"function": name, "grid": (len(xs), len(ys)), "Z": Z, "xs": xs, "ys": ys,
              "levels": levels},
    )


# ---------------------------------------------------------------------------------------------
# adapters from the engine's objects (duck-typed: the renderer does not import the engine)


def surface_grid(surface: Any, n: int, gradient: bool = False):
    """``(xs, ys, Z)``: the surface on an n x n grid over its bounding box (NaN outside the
    hull); with ``gradient``, ``(xs, ys, Z, (GX, GY))``, the exact derivatives too."""
    n = int(n)
    if n < 2:
        raise ValueError(f"grid resolution must be at least 2, got {n}")
    xmin, xmax, ymin, ymax = surface.bounds
    xs = np.linspace(xmin, xmax, n)
    ys = np.linspace(ymin, ymax, n)
    if not gradient:
        return xs, ys, np.asarray(surface.grid(xs, ys), dtype=float)
    Z, GX, GY = surface.grid_gradient(xs, ys)
    return xs, ys, np.asarray(Z, dtype=float), (np.asarray(GX, dtype=float), np.asarray(GY, dtype=float))


#: the finest grid a view is drawn on, nodes per axis: a view holds ~1.4 kB a node (surf's
#: faces, gradients, normals, their projections), so ``--grid 1000`` took 1.4 GB for a 100 x 40
#: picture and ``--grid 2000`` (the command line's limit, for ``bezsurf report``) would take
#: 5 GB; 500 is ~400 MB, and finer than any terminal or figure shows
VIEW_GRID_MAX = 500


def check_view_grid(grid: int | None) -> None:
    """Refuse a grid finer than :data:`VIEW_GRID_MAX` (``None``, the pane's, is fine).

    >>> check_view_grid(2000)
    Traceback (most recent call last):
    ...
    ValueError: --grid 2000: the views draw at most 500 x 500 nodes (a finer grid takes gigabytes of memory and shows nothing more); give --grid 500 or less
    """
    if grid is not None and grid > VIEW_GRID_MAX:
        raise ValueError(f"--grid {grid}: the views draw at most {VIEW_GRID_MAX} x {VIEW_GRID_MAX} nodes (a finer "
                         f"grid takes gigabytes of memory and shows nothing more); give --grid {VIEW_GRID_MAX} or less")


#: the grid that follows the pane stays within these many nodes per axis (speed), per view
AUTO_GRID_LIMITS = {"surf": (17, 121), "mesh": (9, 61), "contour": (33, 129)}


def auto_grid(view: str, cols: int, rows: int) -> int:
    """Grid nodes per axis for ``view`` drawn in ``cols x rows`` characters: about one node
    per half-block for ``surf`` (a cell is two square half-blocks tall), a wire every four
    braille dots for ``mesh`` (denser reads as a texture, not wires), one node per braille dot
    column for ``contour``; rounded to a multiple of 4 plus 1 (so that redraws at nearby
    sizes share it), within :data:`AUTO_GRID_LIMITS`.

    >>> auto_grid("surf", 126, 42), auto_grid("mesh", 126, 42), auto_grid("contour", 40, 12)
    (97, 49, 81)
    """
    low, high = AUTO_GRID_LIMITS[view]
    if view == "surf":
        # the surface's floor diagonal spans the width: a grid line every 1.3 columns
        wanted = max(cols, 2 * rows) / 1.3
    elif view == "mesh":
        wanted = max(2 * cols, 4 * rows) / 4 / 1.3
    else:
        wanted = max(2 * cols, 4 * rows)
    n = 4 * int(round(wanted / 4)) + 1
    return int(np.clip(n, low, high))


GRID_VIEWS: dict[str, Callable[..., Scene]] = {"mesh": mesh_view, "surf": surf_view, "contour": contour_view}
