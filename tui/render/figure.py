"""Publication figures of the five views with matplotlib: ``bezsurf plot --out fig.png|.svg``.

The terminal renderer draws for the screen; this module draws the same five views
(``triplot``, ``trimesh``, ``mesh``, ``surf``, ``contour``; see :mod:`tui.render.views`) as
vector (SVG, PDF) or high-resolution raster (PNG) files for papers and reports, in the look of
the paper's MATLAB figures: MATLAB's default camera (azimuth -37.5°, elevation 30°) and a
parula colour map.

Angles are MATLAB's, as in the terminal (:mod:`tui.render.camera`): azimuth counter-clockwise
from the negative y axis, so that at -37.5° the corner (x_min, y_min) is nearest. matplotlib
measures its ``azim`` from the positive x axis: the same view is ``azim = azimuth - 90``
(:func:`matplotlib_azimuth`).

matplotlib is an optional extra (``pip install 'bezsurf[figures]'``), imported only when a
figure is drawn, always with the non-interactive Agg canvas (no display needed, safe over
SSH and in threads: no pyplot global state). The file is written atomically.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np

VIEWS = ("triplot", "trimesh", "mesh", "surf", "contour")
#: suffix -> matplotlib format
FORMATS = {".png": "png", ".svg": "svg", ".pdf": "pdf"}
PNG_DPI = 200
FIGSIZE = (6.4, 4.8)  # inches; 1280 x 960 pixels as PNG
LINE_COLOR = (0.0, 0.27, 0.67)
SITE_COLOR = (0.8, 0.0, 0.0)


def render_figure(
    view: str,
    surface: Any,
    function: Any,
    path: str | Path,
    *,
    azimuth: float = -37.5,
    elevation: float = 30.0,
    grid: int = 60,
    title: str | None = None,
) -> Path:
    """Draw ``view`` of ``surface`` into ``path`` (PNG, SVG or PDF, by suffix) and return it.

    ``function`` is the test function the data came from, or ``None`` for a data file: it
    only names the figure, and ``trimesh`` lifts the triangles to its values at the sites
    (to the data values ``surface.z`` without it). ``grid`` is the number of nodes per axis
    of the grid that ``mesh``, ``surf`` and ``contour`` evaluate the surface on.
    Raises ``ValueError`` for an unknown view or suffix, or if matplotlib is missing.

    Example::

        x, y = engine.datasets.table1()
        f = engine.functions()["franke"]
        render_figure("surf", engine.reconstruct(x, y, f(x, y)), f, "fig5.svg")
    """
    path = Path(path)
    if view not in VIEWS:
        raise ValueError(f"unknown view {view!r}; views: {', '.join(VIEWS)}")
    file_format = FORMATS.get(path.suffix.lower())
    if file_format is None:
        raise ValueError(f"{path}: figure files must end in {', '.join(FORMATS)}")
    if int(grid) != grid or grid < 2:
        raise ValueError(f"grid must be an integer of at least 2, got {grid!r}")
    fig = draw_figure(view, surface, function, azimuth=azimuth, elevation=elevation, grid=grid, title=title)
    from engine.io.atomic import atomic_path
    import matplotlib

    # drawn into memory, then written: a PNG writer seeks, which a FIFO (``--out pipe.png``) cannot
    picture = io.BytesIO()
    with matplotlib.rc_context({"svg.fonttype": "none", "svg.hashsalt": "bezsurf"}):
        fig.savefig(picture, format=file_format, dpi=PNG_DPI, metadata=_metadata(file_format))
    with atomic_path(path) as temporary, open(temporary, "wb") as handle:
        handle.write(picture.getbuffer())
    return path


def draw_figure(
    view: str,
    surface: Any,
    function: Any,
    *,
    azimuth: float = -37.5,
    elevation: float = 30.0,
    grid: int = 60,
    title: str | None = None,
) -> Any:
    """The matplotlib ``Figure`` :func:`render_figure` writes (same arguments, no file): for
    looking at what is drawn where (tests) or drawing more on it before saving.

    Example::

        fig = draw_figure("contour", surface, None, grid=40)
        fig.savefig("contour.pdf")
    """
    if view not in VIEWS:
        raise ValueError(f"unknown view {view!r}; views: {', '.join(VIEWS)}")
    if int(grid) != grid or grid < 2:
        raise ValueError(f"grid must be an integer of at least 2, got {grid!r}")
    figure_class, canvas_class = _matplotlib()
    import matplotlib

    # ticks with few digits at real coordinates, as in the terminal (tui.render.ticks): an
    # offset once saving two digits ("+4.5e5", then 0 200 400), where matplotlib's default of
    # four wrote 450000 450200 … into the y axis' 5.2000 ×1e6 at the 3-D box's corner; the
    # axes' formatters take the setting when they are made
    with matplotlib.rc_context({"axes.formatter.useoffset": True, "axes.formatter.offset_threshold": 2}):
        fig = figure_class(figsize=FIGSIZE, layout="constrained")
        canvas_class(fig)
        name = _name(function, surface)
        draw = {"triplot": _triplot, "trimesh": _trimesh, "mesh": _mesh, "surf": _surf, "contour": _contour}[view]
        ax = draw(fig, surface, function, int(grid))
    if ax.name == "3d":
        ax.view_init(elev=elevation, azim=matplotlib_azimuth(azimuth))
    _set_title(fig, ax, title if title is not None else f"{view}: {name}")
    return fig


def matplotlib_azimuth(azimuth: float) -> float:
    """matplotlib's ``azim`` for MATLAB's (and the terminal's) ``azimuth``: matplotlib counts
    from the positive x axis, MATLAB from the negative y axis, both counter-clockwise.

    >>> matplotlib_azimuth(-37.5)  # MATLAB's default view: the corner (x_min, y_min) in front
    -127.5
    """
    return float(azimuth) - 90.0


#: a title takes at most this share of the figure's width, and this many lines
TITLE_WIDTH, TITLE_LINES = 0.94, 3


def _set_title(fig, ax, text: str) -> None:
    """``text`` as the axes' title, wrapped to the figure's width (a plugin's label of 200
    characters ran off both sides of the figure), at most :data:`TITLE_LINES` lines, the last
    cut with an ellipsis. The title is centred on the axes, which constrained layout places
    off the figure's centre when a colour bar is beside them: it is measured against the room
    on the nearer side."""
    import textwrap

    # parse_math=False: a label's "$" is a dollar, not mathtext ("costs $5 and $6", "a$^$b")
    title = ax.set_title(text, parse_math=False)
    renderer = fig.canvas.get_renderer()
    width = title.get_window_extent(renderer).width
    if width <= 0.6 * fig.bbox.width:  # fits whatever the layout: no drawing to find out
        return
    fig.canvas.draw()  # places the axes (constrained layout): where its title is centred
    centre = ax.get_position().x0 + ax.get_position().width / 2
    room = 2 * min(centre, 1.0 - centre) * TITLE_WIDTH * fig.bbox.width
    if width <= room:
        return
    chars = max(10, int(len(text) * room / width))
    for _ in range(8):  # proportional fonts: narrow until the widest line fits
        lines = textwrap.wrap(text, chars, break_long_words=True) or [text]
        if len(lines) > TITLE_LINES:
            lines = lines[:TITLE_LINES]
            lines[-1] = lines[-1][: max(chars - 1, 1)].rstrip() + "…"
        title.set_text("\n".join(lines))
        if title.get_window_extent(renderer).width <= room or chars <= 10:
            return
        chars = max(10, int(chars * 0.92))


def _matplotlib():
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        raise ValueError(
            "figures need matplotlib, an optional extra: pip install 'bezsurf[figures]' (or pip install matplotlib)"
        ) from None
    return Figure, FigureCanvasAgg


def _metadata(file_format: str) -> dict[str, Any]:
    # no creation date, so the same figure gives the same file (reproducible builds of papers)
    if file_format == "svg":
        return {"Date": None, "Creator": "bezsurf"}
    if file_format == "pdf":
        return {"CreationDate": None, "Creator": "bezsurf"}
    return {"Software": "bezsurf"}


def _colormap():
    from matplotlib.colors import ListedColormap

    try:
        from tui.render.colormap import parula
    except ImportError:  # pragma: no cover - the TUI renderer ships with this module
        return "viridis"
    return ListedColormap(parula(np.linspace(0.0, 1.0, 256)), name="parula")


def _name(function: Any, surface: Any) -> str:
    if function is not None:
        return str(getattr(function, "label", None) or getattr(function, "name", None) or "function")
    return f"{len(surface.x)} data sites"


def _triangulation(surface: Any):
    from matplotlib.tri import Triangulation

    return Triangulation(surface.x, surface.y, np.asarray(surface.triangulation.triangles))


def _site_heights(surface: Any, function: Any) -> np.ndarray:
    if function is None:
        return np.asarray(surface.z, dtype=float)
    return np.asarray(function(surface.x, surface.y), dtype=float)


def _grid(surface: Any, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    xmin, xmax, ymin, ymax = surface.bounds
    xs, ys = np.linspace(xmin, xmax, n), np.linspace(ymin, ymax, n)
    X, Y = np.meshgrid(xs, ys)
    from tui.render.views import snap_flat

    # constant data: one height, not its rounding noise drawn as relief (tui.render.views.FLAT)
    return X, Y, snap_flat(surface.grid(xs, ys))


def _axes3d(fig):
    ax = fig.add_subplot(projection="3d")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("z")
    ax.set_box_aspect((1.0, 1.0, 0.75))
    return ax


def _triplot(fig, surface, function, n):
    ax = fig.add_subplot()
    ax.triplot(_triangulation(surface), color=LINE_COLOR, linewidth=0.7)
    ax.plot(surface.x, surface.y, "o", color=SITE_COLOR, markersize=3)
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    return ax


def _trimesh(fig, surface, function, n):
    ax = _axes3d(fig)
    z = _site_heights(surface, function)
    ax.plot_trisurf(_triangulation(surface), z, color="white", edgecolor=LINE_COLOR, linewidth=0.5, shade=False)
    return ax


def _mesh(fig, surface, function, n):
    ax = _axes3d(fig)
    X, Y, Z = _grid(surface, n)
    ax.plot_surface(X, Y, Z, rstride=1, cstride=1, color="white", edgecolor=LINE_COLOR, linewidth=0.4, shade=False)
    return ax


def _surf(fig, surface, function, n):
    ax = _axes3d(fig)
    X, Y, Z = _grid(surface, n)
    cmap = _colormap()
    drawn = ax.plot_surface(
        X, Y, Z, rstride=1, cstride=1, cmap=cmap, edgecolor=(0, 0, 0, 0.35), linewidth=0.2,
        vmin=np.nanmin(Z), vmax=np.nanmax(Z),
    )
    fig.colorbar(drawn, ax=ax, shrink=0.6, pad=0.08, label="z")
    return ax


def _contour(fig, surface, function, n):
    ax = fig.add_subplot()
    X, Y, Z = _grid(surface, n)
    hull = _hull(surface)
    ax.plot(hull[:, 0], hull[:, 1], color=(0.45, 0.45, 0.45), linewidth=0.6)
    if np.nanmin(Z) == np.nanmax(Z):  # flat: no level curves (matplotlib warns "no contour levels")
        ax.text(0.5, 0.5, f"flat at z = {np.nanmin(Z):.6g}", transform=ax.transAxes, ha="center", va="center")
    else:
        from tui.render.views import contour_levels

        # the levels of the terminal's contour (bezsurf plot contour without --out): a figure
        # and a text picture of one surface label the same curves
        levels = contour_levels(float(np.nanmin(Z)), float(np.nanmax(Z)))
        lines = ax.contour(X, Y, np.ma.masked_invalid(Z), levels=levels, cmap=_colormap(), linewidths=1.0)
        ax.clabel(lines, inline=True, fontsize=7, fmt="%.3g")
        fig.colorbar(lines, ax=ax, shrink=0.8, label="z")
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    return ax


def _hull(surface) -> np.ndarray:
    """The convex hull of the sites as a closed (k+1, 2) polyline: where the surface ends."""
    from scipy.spatial import ConvexHull

    points = np.column_stack([surface.x, surface.y])
    ring = ConvexHull(points).vertices
    return points[np.append(ring, ring[0])]
