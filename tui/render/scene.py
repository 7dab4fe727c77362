"""What a view draws, in data coordinates: the plain-data hand-off between building a view and
drawing it.

A :class:`Scene` is built once per view and data (the expensive part: triangulating, evaluating
the surface on a grid, tracing contours) and then drawn at any size and camera angle by
:func:`tui.render.draw.render_scene`. Tests inspect scenes to check *what* is drawn (which edges,
which heights, which contour levels) without parsing terminal output.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, fields
from typing import Callable

import numpy as np

#: the five views of the paper's GUI: axis 1 shows the first two, axis 2 the last three
VIEWS = ("triplot", "trimesh", "mesh", "surf", "contour")
AXIS1_VIEWS = ("triplot", "trimesh")
AXIS2_VIEWS = ("mesh", "surf", "contour")

Bounds = tuple[float, float, float, float, float, float]

#: how a view whose grid follows the size it is drawn at (``Scene.refine``) names its grid;
#: the drawn title names the grid of that size instead (:func:`grid_title`)
FITTED = "on a grid fitted to the pane"


def grid_title(title: str, grid: tuple[int, int], suffix: str = "") -> str:
    """``title`` naming the grid a pane-following view was drawn on.

    >>> grid_title("surf: franke on a grid fitted to the pane", (41, 41))
    'surf: franke on a 41x41 grid'
    >>> grid_title("contour: franke, 12 levels", (97, 97), " (fits the pane)")
    'contour: franke, 12 levels on a 97x97 grid (fits the pane)'
    """
    drawn = f"on a {grid[0]}x{grid[1]} grid{suffix}"
    return title.replace(FITTED, drawn) if FITTED in title else f"{title} {drawn}"


#: shorter and shorter forms of a view's title, each applied to the one before
_SHORTER = (
    (re.compile(r"\s*\([^()]*\)$"), ""),  # "… grid (fits the pane)": the parenthesis
    # "contour: franke, 12 levels on a 105x105 grid": "…, 12 levels, 105x105" (not "12 levels 105x105")
    (re.compile(r"(\d+ levels?) on an? (\d+x\d+) grid"), r"\1, \2"),
    (re.compile(r" on an? (\d+x\d+) grid"), r" \1"),  # "surf: franke on a 41x41 grid": "surf: franke 41x41"
    (re.compile(r",.*$"), ""),  # "triplot: table1, 36 sites, 54 triangles": "triplot: table1"
)


def title_forms(title: str) -> list[str]:
    """``title``, then shorter and shorter forms of it that say the same first: without its
    parenthesis, its wording, all but its first clause (for a border or a line too narrow).

    >>> title_forms("triplot: table1, 36 sites, 54 triangles")
    ['triplot: table1, 36 sites, 54 triangles', 'triplot: table1']
    """
    forms = [title]
    for pattern, replacement in _SHORTER:
        shorter = pattern.sub(replacement, forms[-1])
        if shorter != forms[-1] and shorter:
            forms.append(shorter)
    return forms


#: how a picture's title goes on when the renderer thinned what the picture cannot show
THINNED = " · thinned to the pane: "


class _Counted:
    """A batch of drawing elements whose count is the length of its first field."""

    def __len__(self) -> int:
        return len(getattr(self, fields(self)[0].name))


@dataclass(frozen=True)
class Lines(_Counted):
    """Straight segments ``start[k] -> end[k]``, each (m, dims), in data coordinates.

    ``values`` (m, 2) are the heights at both ends, for colouring by the colour map; ``None``
    draws every segment in the palette's line colour.
    """

    start: np.ndarray
    end: np.ndarray
    values: np.ndarray | None = None


@dataclass(frozen=True)
class Faces(_Counted):
    """Triangles (m, 3, 3) in data coordinates: filled and coloured by height when the scene
    is filled (surf), otherwise only used to hide the lines behind them (mesh, trimesh).

    ``gradients`` (m, 3, 2), if known, are the surface's exact ``(dz/dx, dz/dy)`` at the
    corners: ``surf`` is lit with the normals they give, interpolated across each triangle
    (Phong shading); without them each triangle is lit by its own plane (flat shading).
    """

    triangles: np.ndarray
    gradients: np.ndarray | None = None


@dataclass(frozen=True)
class ContourLevel:
    """The curves of one contour level: a list of (n, 2) polylines in data coordinates."""

    level: float
    paths: tuple[np.ndarray, ...]


@dataclass(frozen=True)
class Scene:
    """Everything one view draws.

    ``view`` is one of :data:`VIEWS` (or ``"empty"``); ``dims`` is 2 (drawn in the x-y plane
    with plotext's frame and ticks) or 3 (projected through a :class:`~tui.render.camera.Camera`
    with a drawn x, y, z box). ``bounds`` are (xmin, xmax, ymin, ymax, zmin, zmax) of the data;
    ``color_range`` the (low, high) heights the colour map spans, if the view colours by height.
    """

    view: str
    title: str
    dims: int
    bounds: Bounds
    lines: Lines | None = None
    faces: Faces | None = None
    filled: bool = False
    sites: np.ndarray | None = None
    contours: tuple[ContourLevel, ...] = ()
    color_range: tuple[float, float] | None = None
    legend: str | None = None  # "colorbar" | "levels" | None
    message: str | None = None
    info: dict = field(default_factory=dict)
    #: for a grid view whose resolution follows the pane: ``refine(n)`` is the same view on an
    #: n x n grid (cached); the renderer asks for the n that suits the size it draws at
    refine: Callable[[int], "Scene"] | None = field(default=None, compare=False, repr=False)

    @property
    def is_3d(self) -> bool:
        return self.dims == 3


def empty_scene(message: str = "", title: str = "") -> Scene:
    """A scene that draws nothing but an optional centred message (a cleared axis)."""
    return Scene(view="empty", title=title, dims=2, bounds=(0.0, 1.0, 0.0, 1.0, 0.0, 1.0), message=message)
