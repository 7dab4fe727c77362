"""From a data spec and method names to the scenes of axis 1 and axis 2, through the engine.

Both front ends go through here, so the app and ``bezsurf plot`` draw the very same thing:

    load_data("table1") -> DataSet -> build(data, "franke", estimator, scheme) -> Build
    axis1_scene("trimesh", build, function)         -> Scene
    axis2_scene("surf", build)                      -> Scene (its grid follows the pane)

Everything here may take a while (reconstructing 10 000 sites, evaluating a fine grid), so
the app calls it from worker threads; none of it touches the user interface.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import Any

import numpy as np

from tui.render.scene import AXIS1_VIEWS, AXIS2_VIEWS, FITTED, Scene
from tui.render.views import GRID_VIEWS, count, surf_view, surface_grid, triplot_view, trimesh_view


@dataclass(frozen=True)
class DataSet:
    """Sites to reconstruct from: a generated set (``z`` None: sampled from a test function)
    or a data file (``z`` its measured values)."""

    spec: str
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray | None = None
    duplicates: str = "raise"  # what a build does with repeated sites of different z (reconstruct's)
    #: what the user called the file, when ``spec`` is a copy of it: ``<stdin>`` for
    #: ``--data -``, the pipe's path for ``<(...)`` (the command line spools both to a
    #: temporary ``stdin.npy``, ``63``, whose name means nothing to the user)
    name: str | None = None

    @property
    def is_file(self) -> bool:
        return self.z is not None

    @property
    def label(self) -> str:
        """The name titles and the status line show: the file's name (its control characters
        escaped: a name such as ``"\\x1b[2J.csv"`` must not reach the terminal as a code)."""
        import os

        from engine.guard import printable

        spec = self.name or self.spec
        return printable(os.path.basename(spec) or spec if self.is_file else spec)


@dataclass(frozen=True)
class Build:
    """A reconstructed surface with what the status line reports about it."""

    data: DataSet
    function: Any | None  # the TestFunction sampled, None for a data file
    surface: Any  # engine.Surface
    max_error: float | None  # against the true function; None for a data file
    rms_error: float | None
    residual: float | None  # max |S(x_i) - z_i| at the sites, for a data file
    seconds: float  # reconstruction time (the engine's own measurement)

    @property
    def function_name(self) -> str:
        return self.function.name if self.function is not None else "data"


def load_data(spec: str, columns: str | None = None, drop_nan: bool = False, duplicates: str = "raise",
              name: str | None = None) -> DataSet:
    """Sites of a data spec (``table1``, ``halton:N[:SEED]``, ``uniform:N[:SEED]``, a file);
    ``columns`` and ``drop_nan`` say how to read a file (``--columns``, ``--drop-nan``),
    ``duplicates`` what its builds do with repeated sites of different z (``--duplicates``);
    ``name`` what titles call the file (:attr:`DataSet.name`; ``None``: its own name)."""
    from engine.io import load_sites

    x, y, z = load_sites(spec, columns=columns, drop_nan=drop_nan)
    return DataSet(spec, np.asarray(x, dtype=float), np.asarray(y, dtype=float),
                   None if z is None else np.asarray(z, dtype=float), duplicates, name)


def lookup_function(name: str | None) -> Any:
    """The registered test function ``name`` (a clear ``ValueError`` listing them otherwise)."""
    import engine

    table = engine.functions()
    if name not in table:
        raise ValueError(f"unknown test function {name!r}; available: {', '.join(table)}")
    return table[name]


def build(data: DataSet, function: str | None, estimator: str | None = None, scheme: str | None = None,
          error_grid: int = 33) -> Build:
    """Reconstruct the surface: from the file's z, or from ``function`` sampled at the sites;
    measure max/RMS error against the function (or the residual at the sites for a file)."""
    import engine

    started = time.perf_counter()
    f = None
    if data.is_file:
        z = data.z
    else:
        f = lookup_function(function)
        z = f.sample(data.x, data.y)  # registered functions are guarded: a plugin's failure names it
    surface = engine.reconstruct(data.x, data.y, z, estimator=estimator, scheme=scheme, duplicates=data.duplicates)
    if f is not None:
        try:
            summary = engine.errors(surface, f, grid=error_grid)
            max_error, rms_error, residual = summary.max_error, summary.rms_error, None
        except ValueError:  # f undefined somewhere inside the hull: the surface stands, shown by its residual
            max_error = rms_error = None
            residual = float(surface.residual())
    else:
        max_error = rms_error = None
        residual = float(surface.residual())
    seconds = getattr(surface, "build_seconds", None)
    return Build(data, f, surface, max_error, rms_error, residual,
                 float(seconds) if seconds is not None else time.perf_counter() - started)


def axis1_scene(view: str, built: Build, function: str | None = None) -> Scene:
    """Axis 1: ``triplot`` of the triangulation, or ``trimesh`` of the sites lifted to
    ``function`` (default: the heights the surface was built from)."""
    if view not in AXIS1_VIEWS:
        raise ValueError(f"axis 1 shows {' or '.join(AXIS1_VIEWS)}, not {view!r}")
    surface = built.surface
    x, y = np.asarray(surface.x), np.asarray(surface.y)
    triangles = np.asarray(surface.triangulation.triangles)
    if view == "triplot":
        return triplot_view(x, y, triangles, title=f"triplot: {built.data.label}, {len(x)} sites, {count(len(triangles), 'triangle')}")
    if function is None or (built.function is not None and function == built.function.name):
        z = np.asarray(surface.z, dtype=float)
        name = built.function_name if built.function is not None else built.data.label
    else:
        f = lookup_function(function)
        z = f(x, y)
        name = f.name
    return trimesh_view(x, y, z, triangles, name=name, title=f"trimesh: {name} at {len(x)} sites")


#: the grid a pane-following view is first built on (before the renderer knows the size)
FIRST_GRID = 33


def axis2_scene(view: str, built: Build, grid: int | None = None) -> Scene:
    """Axis 2: ``mesh``, ``surf`` or ``contour`` of the reconstructed surface on a grid of
    ``grid`` x ``grid`` nodes, or (``None``) on one that follows the size it is drawn at
    (:func:`tui.render.views.auto_grid`; the scene's ``refine`` builds it, once per size).
    ``surf`` carries the surface's exact gradients, for lighting."""
    if view not in AXIS2_VIEWS:
        raise ValueError(f"axis 2 shows {', '.join(AXIS2_VIEWS)}, not {view!r}")
    name = built.function_name if built.function is not None else built.data.label

    def make(n: int, auto: bool) -> Scene:
        if view == "surf":
            xs, ys, Z, gradients = surface_grid(built.surface, n, gradient=True)
            scene = surf_view(xs, ys, Z, name=name, gradients=gradients)
        else:
            xs, ys, Z = surface_grid(built.surface, n)
            scene = GRID_VIEWS[view](xs, ys, Z, name=name)
        if auto and scene.view == view:
            scene = replace(scene, title=scene.title.replace(f"on a {n}x{n} grid", FITTED),
                            refine=refine)
        return scene

    @lru_cache(maxsize=4)
    def refine(n: int) -> Scene:
        return make(int(n), True)

    if grid is None:
        return refine(FIRST_GRID)
    return make(int(grid), False)


def scene_for(view: str, built: Build, function: str | None = None, grid: int | None = None) -> Scene:
    """The scene of any of the five views (``grid=None``: axis 2's grid follows the pane)."""
    if view in AXIS1_VIEWS:
        return axis1_scene(view, built, function)
    return axis2_scene(view, built, grid)
