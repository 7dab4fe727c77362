"""Draw a :class:`~tui.render.scene.Scene` into a string of text with ANSI colours.

This is the one renderer both front ends use: the Textual app shows the string (as Rich
``Text``) in its plot panes, and ``bezsurf plot`` prints it or saves it as text or HTML. It
never imports Textual.

How a picture is made (:func:`draw_scene` gives the :class:`Picture` of steps 1-3):

1. the size in characters fixes the canvas (for 2-D views plotext's frame, tick labels, axis
   names and title take the rest; :func:`canvas_size` mirrors plotext's own arithmetic, and a
   test pins it);
2. the scene is mapped to *pixels* of that canvas, braille resolution (2 x 4 per character);
   2-D views fill the canvas; 3-D views go through the orthographic
   :class:`~tui.render.camera.Camera`, stretched to fill it (:func:`fit_projection`);
3. lines, sites and axes are rasterised with numpy (:mod:`tui.render.raster`), hidden lines
   removed with a depth buffer of the surface, ``surf`` filled in half-block cells and lit
   (:func:`phong`); each character cell gets one colour (the nearest thing in it), so the
   output does not depend on any drawing order; labels are placed so that none overlap;
4. 2-D views go to plotext (one braille scatter, labels as text), which lays out the frame,
   ticks and title and builds the string, through its public module API under a lock
   (plotext 5 has one module-level figure); 3-D views have no frame to lay out and are
   written out directly (:mod:`tui.render.ansi`), several times faster.
"""

from __future__ import annotations

import re
import threading
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import Any

import numpy as np

from tui.render.ansi import CellGrid, cell_width, fit_cells
from tui.render.camera import BOX_ASPECT, Camera, to_box, turning_bound
from tui.render.colormap import Palette, palette, parula
from tui.render.raster import DepthBuffer, rasterize_triangles, segment_pixels
from tui.render.scene import FITTED, THINNED, Scene, grid_title, title_forms
from tui.render.ticks import nice_ticks, tick_labels
from tui.render.views import auto_grid

MIN_WIDTH, MIN_HEIGHT = 12, 5
#: pixels per character cell with braille markers
PX, PY = 2, 4
#: the headlight of surf, in camera coordinates (right, up, towards the viewer): from just
#: above and to the right of the eye, as MATLAB's ``camlight`` (headlight, 'right')
LIGHT = np.array([0.3, 0.35, 0.89]) / np.linalg.norm([0.3, 0.35, 0.89])
#: Phong reflection: ambient, diffuse (Lambert), specular strengths and the specular exponent
#: (MATLAB's defaults are 0.3, 0.6, 0.9, 10; a softer highlight reads better in coarse cells)
AMBIENT, DIFFUSE, SPECULAR, SHININESS = 0.35, 0.65, 0.25, 10.0

# drawing priorities: when several things share a character cell, the highest one colours it
_GRID, _AXIS, _LINE, _SITE = -1.0, 0.0, 1.0, 3.0


@dataclass(frozen=True)
class Layout:
    """Where the data go inside the figure: canvas size in characters and the data area."""

    width: int
    height: int
    canvas_cols: int
    canvas_rows: int
    data_cols: int  # the leftmost data_cols columns of the canvas; a legend may take the rest
    ytick_width: int = 0

    @property
    def pixels(self) -> tuple[int, int]:
        return self.canvas_cols * PX, self.canvas_rows * PY

    @property
    def data_pixels(self) -> tuple[int, int]:
        return self.data_cols * PX, self.canvas_rows * PY


def canvas_size(width: int, height: int, *, frame: bool, title: bool, xticks: bool, ytick_width: int,
                labels: bool = False) -> tuple[int, int]:
    """The size in characters of plotext's data canvas inside a ``width x height`` figure.

    Mirrors plotext 5's ``build_plot`` (in its ``_build`` module): the frame takes a row or
    column on each side, the lower x tick labels one row, the left y tick labels their width,
    the title one row, the axis labels (``xlabel``, ``ylabel``) one row under everything.
    """
    cols = width - (2 if frame else 0) - ytick_width
    rows = height - (2 if frame else 0) - (1 if xticks else 0) - (1 if title else 0) - (1 if labels else 0)
    return cols, rows


#: plotext 5's public API draws on one module-level figure: one picture at a time (the app's
#: two panes draw in worker threads)
_PLOTEXT = threading.Lock()


# bit of each dot in a braille cell, indexed [column 0-1, row 0-3 from the top] (Unicode order)
_BRAILLE_BITS = np.array([[0x01, 0x02, 0x04, 0x40], [0x08, 0x10, 0x20, 0x80]], dtype=np.int64)
#: the 256 braille characters, indexed by their dot bits
_BRAILLE = np.array([chr(0x2800 + bits) for bits in range(256)], dtype="<U1")


class PixelCanvas:
    """Lit braille pixels with a colour and a priority each, resolved to one colour per cell."""

    def __init__(self, cols: int, rows: int):
        self.cols, self.rows = cols, rows
        self.width, self.height = cols * PX, rows * PY
        self._ix: list[np.ndarray] = []
        self._iy: list[np.ndarray] = []
        self._rgb: list[np.ndarray] = []
        self._priority: list[np.ndarray] = []

    def add(self, ix: np.ndarray, iy: np.ndarray, rgb: np.ndarray | tuple[int, int, int], priority) -> None:
        """Light pixels; ``rgb`` is one colour or (k, 3) integers, ``priority`` scalar or (k,)."""
        ix = np.asarray(ix, dtype=np.intp).ravel()
        iy = np.asarray(iy, dtype=np.intp).ravel()
        keep = (ix >= 0) & (ix < self.width) & (iy >= 0) & (iy < self.height)
        if not keep.any():
            return
        rgb = np.broadcast_to(np.asarray(rgb, dtype=np.int64), (len(ix), 3))
        prio = np.broadcast_to(np.asarray(priority, dtype=float), (len(ix),))
        self._ix.append(ix[keep])
        self._iy.append(iy[keep])
        self._rgb.append(rgb[keep])
        self._priority.append(prio[keep])

    def _merged(self):
        if not self._ix:
            z = np.zeros(0, np.intp)
            return z, z, np.zeros((0, 3), np.int64), np.zeros(0)
        return (np.concatenate(self._ix), np.concatenate(self._iy),
                np.concatenate(self._rgb), np.concatenate(self._priority))

    def cells(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Lit character cells ``(col, row, glyph, rgb)``, rows counted from the bottom: the
        pixels of each cell encoded as one Unicode braille character (U+2800 + dot bits), in
        the colour of the cell's highest-priority pixel (ties: the first added)."""
        ix, iy, rgb, prio = self._merged()
        if len(ix) == 0:
            return ix, iy, [], rgb
        cell = (iy // PY) * self.cols + ix // PX
        order = np.lexsort((np.arange(len(ix)), -prio, cell))
        cell_sorted = cell[order]
        head = np.ones(len(order), dtype=bool)
        head[1:] = cell_sorted[1:] != cell_sorted[:-1]
        winners = order[head]  # one per lit cell, in increasing cell order
        lit = cell[winners]
        bits = np.zeros(self.cols * self.rows, dtype=np.int64)
        np.bitwise_or.at(bits, cell, _BRAILLE_BITS[ix % PX, PY - 1 - iy % PY])
        return lit % self.cols, lit // self.cols, _BRAILLE[bits[lit]], rgb[winners]

    def lit(self) -> np.ndarray:
        """Boolean (height, width) image of the lit pixels, row 0 at the bottom."""
        ix, iy, _, _ = self._merged()
        image = np.zeros((self.height, self.width), dtype=bool)
        image[iy, ix] = True
        return image


class Cells:
    """Text placed at character cells of the canvas: (column, row from the bottom, text,
    foreground, background, alignment); drawn after the pixels, so it covers them.

    :meth:`label` refuses text that would touch an earlier label, so tick labels and axis
    names never run into each other."""

    def __init__(self) -> None:
        self.items: list[tuple[int, int, str, object, object, str]] = []
        self.kinds: list[str] = []
        #: which axis (or other set of labels) each item belongs to ("" for none)
        self.groups: list[str] = []
        self._taken: dict[int, list[tuple[int, int, str]]] = {}
        #: filled cells of surf, as arrays (cols, rows, glyphs, fg (k, 3), bg (k, 3) with -1 =
        #: none): under the labels, over the pixels
        self.fill: tuple[np.ndarray, ...] | None = None

    def put(self, col: int, row: int, text: str, fg=None, bg=None, align: str = "left", kind: str = "drawing",
            group: str = "") -> None:
        """Place text; ``kind`` says what it is: "drawing" (part of the picture, e.g. the
        filled cells of surf), "label" (tick labels, axis names, contour labels) or "legend"."""
        self.items.append((int(col), int(row), text, fg, bg, align))
        self.kinds.append(kind)
        self.groups.append(group)

    def boxes(self, kind: str) -> list[tuple[int, int, int]]:
        """``(row, first column, last column)`` of every item of ``kind``."""
        out = []
        for (col, row, text, _, _, align), k in zip(self.items, self.kinds):
            if k == kind:
                start = col if align == "left" else col - len(text) // 2 if align == "center" else col - len(text) + 1
                out.append((row, start, start + len(text) - 1))
        return out

    def label(self, col: int, row: int, text: str, fg=None, align: str = "left", cols: int | None = None,
              rows: int | None = None, gap: int = 1, rows_apart: int = 0, group: str = "",
              apart: tuple[int, int] = (0, 0)) -> bool:
        """Place a label unless it comes within ``gap`` blank cells of another label (it
        overlaps or abuts it, with the default 1) on its row or the ``rows_apart`` rows above
        and below, or leaves the area ``cols x rows`` (when given).

        Labels of another ``group`` (another axis' ticks) must keep further off, ``apart`` =
        (blank cells, rows): a y tick label in the column of the z tick labels, a few rows under
        them, reads as one more z tick, and ``0  0`` at the corner where x and y meet as one
        axis' label twice."""
        start = col if align == "left" else col - len(text) // 2 if align == "center" else col - len(text) + 1
        end = start + len(text)
        if start < 0 or (cols is not None and end > cols) or row < 0 or (rows is not None and row >= rows):
            return False
        other_gap, other_rows = max(apart[0], gap), max(apart[1], rows_apart)
        for near in range(int(row) - other_rows, int(row) + other_rows + 1):
            for a, b, g in self._taken.get(near, ()):
                same = g == group
                if same and abs(near - row) > rows_apart:
                    continue
                room = gap if same else other_gap
                if start < b + room and a < end + room:
                    return False
        spans = self._taken.setdefault(int(row), [])
        spans.append((start, end, group))
        self.put(start, row, text, fg=fg, align="left", kind="label", group=group)
        return True


def _rgb_list(rgb: np.ndarray) -> list[tuple[int, int, int]]:
    return [tuple(c) for c in np.asarray(rgb, dtype=int).tolist()]


def _colors255(rgb01: np.ndarray) -> np.ndarray:
    return np.clip(np.rint(np.asarray(rgb01) * 255), 0, 255).astype(np.int64)


# ---------------------------------------------------------------------------------------------
# public entry point


def render_scene(scene: Scene, width: int, height: int, **options: Any) -> str:
    """Draw ``scene`` in ``width x height`` characters; return the ANSI-coloured text.

    ``options`` are :func:`draw_scene`'s (``camera``, ``dark``, ``title``).

    >>> from tui.render.views import triplot_view
    >>> s = triplot_view(np.array([0., 1, 0]), np.array([0., 0, 1]), np.array([[0, 1, 2]]))
    >>> lines = to_plain(render_scene(s, 40, 12)).splitlines()
    >>> len(lines), max(len(line) for line in lines)
    (12, 40)
    """
    return draw_scene(scene, width, height, **options).ansi()


def draw_scene(
    scene: Scene,
    width: int,
    height: int,
    camera: Camera | None = None,
    dark: bool = True,
    title: bool = True,
) -> Picture:
    """Draw ``scene`` in ``width x height`` characters: the :class:`Picture` before it becomes
    text (its layout, pixels, labels), for measuring what is drawn where.

    ``camera`` orients 3-D scenes (default: MATLAB's az -37.5°, el 30°) and says whether they
    keep their proportions and are lit; ``dark`` picks colours for a dark or light
    background; ``title=False`` leaves out the title row (the app shows the title in the pane
    border instead).
    """
    width = max(int(width), MIN_WIDTH)
    height = max(int(height), MIN_HEIGHT)
    camera = camera or Camera()
    pal = palette(dark)
    show_title = bool(title and scene.title) and height >= 8
    if scene.refine is not None and "grid" in scene.info:
        n = auto_grid(scene.view, width, height)
        if scene.info["grid"] != (n, n):
            scene = scene.refine(n)
        if FITTED in scene.title:  # name the grid drawn, not the app's "pane" (bezsurf plot has none)
            scene = replace(scene, title=grid_title(scene.title, scene.info["grid"]))
    if scene.view == "empty" or scene.message:
        picture = _render_message(scene, width, height, show_title)
    elif scene.dims == 2:
        picture = _render_2d(scene, width, height, pal, show_title)
    else:
        picture = _render_3d(scene, width, height, camera, pal, show_title)
    picture.scene = scene
    return picture


def to_plain(ansi: str) -> str:
    """Strip ANSI escape sequences (for ``.txt`` output and tests)."""
    return _ANSI.sub("", ansi)


def to_html(ansi: str, title: str = "bezsurf", dark: bool = True) -> str:
    """A stand-alone HTML page showing the coloured text (through Rich's exporter), on a dark
    or light page to match the colours the picture was drawn with."""
    import html

    from rich.console import Console
    from rich.terminal_theme import DEFAULT_TERMINAL_THEME, MONOKAI
    from rich.text import Text

    text = Text.from_ansi(ansi)
    width = max((len(line) for line in to_plain(ansi).splitlines()), default=80)
    console = Console(record=True, width=width, file=_NullFile(), color_system="truecolor", force_terminal=True)
    console.print(text, end="", overflow="crop", no_wrap=True)
    # Rich fills the page with str.format: a title's braces ("{x}.csv") are text, not fields
    page = _HTML_FORMAT.replace("{title}", html.escape(title).replace("{", "{{").replace("}", "}}"))
    page = console.export_html(theme=MONOKAI if dark else DEFAULT_TERMINAL_THEME, inline_styles=True, code_format=page)
    head, _, rest = page.partition("<pre><code>")
    code, _, tail = rest.partition("</code></pre>")
    return f"{head}<pre><code>{_fixed_cells(code)}</code></pre>{tail}"


def _fixed_cells(code: str) -> str:
    """The exported picture with each braille character in a box one column (``1ch``) wide,
    and each wide character (CJK) in one two columns wide.

    Few monospace fonts have braille (DejaVu Sans Mono, Menlo and Consolas do not): a browser
    takes its dots from a proportional font, wider than a column, and every row with braille
    came out longer than its neighbours (the colour bar a staircase, the frame's right side
    beyond its corners). A box of fixed width keeps the columns whatever the font."""
    out = []
    for ch in code:
        if "\u2800" <= ch <= "\u28ff":
            out.append(f"<i>{ch}</i>")
        elif ord(ch) > 0x10ff and cell_width(ch) == 2:
            out.append(f'<i class="w">{ch}</i>')
        else:
            out.append(ch)
    return "".join(out)


_ANSI = re.compile(r"\x1b\[[0-9;]*m")

_HTML_FORMAT = """<!DOCTYPE html>
<html>
<head>
<meta charset="UTF-8">
<title>{title}</title>
<style>
body {{ color: {foreground}; background-color: {background}; }}
pre {{ font-family: 'DejaVu Sans Mono', Menlo, Consolas, monospace; line-height: 1; }}
pre i {{ font-style: normal; display: inline-block; width: 1ch; }}
pre i.w {{ width: 2ch; }}
</style>
</head>
<body>
<pre><code>{code}</code></pre>
</body>
</html>
"""


class _NullFile:
    def write(self, text: str) -> int:
        return len(text)

    def flush(self) -> None:
        pass


# ---------------------------------------------------------------------------------------------
# helpers shared by 2-D and 3-D



@dataclass
class Picture:
    """A drawn scene before it becomes text: the layout, the lit pixels, the text cells, and
    what plotext adds around them (frame, ticks, title). :func:`draw_scene` makes one;
    :meth:`ansi` turns it into the coloured string. Tests read the geometry from here."""

    layout: Layout
    canvas: PixelCanvas
    cells: Cells
    title: str | None = None
    frame: bool = False
    xticks: tuple[list[float], list[str]] | None = None
    yticks: tuple[list[float], list[str]] | None = None
    xlabel: str | None = None  # x's name (and offset), centred in the row under the x tick labels
    ylabel: str | None = None  # y's name beside the y axis, its offset (after a blank) above it
    note: str = ""  # what was thinned or aggregated to fit the pane's resolution (also in the title)
    projection: "Projection | None" = None  # 3-D views: data -> pixels of the data area
    scene: Scene | None = None  # what was drawn (a pane-following grid view: at this size's grid)

    def ansi(self) -> str:
        """The picture as ANSI-coloured text (without a final newline): laid out by plotext
        when it has a frame and ticks (2-D), else written directly (:mod:`tui.render.ansi`)."""
        text = _plotext_build(self) if self.frame else self._compose()
        return text[:-1] if text.endswith("\n") else text

    def _compose(self) -> str:
        layout = self.layout
        grid = CellGrid(layout.canvas_cols, layout.canvas_rows)
        _write_canvas(grid, self)
        return grid.to_ansi(None if self.title is None else _fit_title(self, layout.width), layout.width)

    def drawn_box(self) -> tuple[int, int, int, int] | None:
        """``(first column, first row, last column, last row)`` of the data area's cells that
        show the picture (lines, dots, filled cells; not labels nor legend), rows from the
        bottom; ``None`` if nothing is drawn."""
        cols, rows, _, _ = self.canvas.cells()
        keep = cols < self.layout.data_cols
        c, r = list(cols[keep]), list(rows[keep])
        for row, first, last in self.cells.boxes("drawing"):
            c += [first, last]
            r += [row, row]
        if self.cells.fill is not None and len(self.cells.fill[0]):
            c += [int(self.cells.fill[0].min()), int(self.cells.fill[0].max())]
            r += [int(self.cells.fill[1].min()), int(self.cells.fill[1].max())]
        if not c:
            return None
        return int(min(c)), int(min(r)), int(max(c)), int(max(r))


#: what plotext lays out in place of a title (no tick label nor name holds it)
_TITLE_STAND_IN = "\u2592"


def _fit(text: str, width: int) -> str:
    """``text`` cut to ``width`` terminal cells, with an ellipsis when cut."""
    return fit_cells(text, width)


def _fit_title(picture: Picture, width: int) -> str:
    """``picture``'s title in ``width`` cells: a title saying what was thinned keeps saying it,
    and loses the view's wording first (:func:`~tui.render.scene.title_forms`; cut, it read
    'triplot: uniform:2000, 2000 sites, 3977 triangles · thinned to the pane: 5644 short
    edges a…' at 100 columns, '…, 3977 triangles ·…' at 60: the one line saying that the
    picture leaves something out lost it)."""
    title, note = picture.title, picture.note
    if not note or not title.endswith(THINNED + note):
        return _fit(title, width)
    forms = title_forms(title[: -len(THINNED + note)])
    candidates = [f"{form}{THINNED}{note}" for form in forms] + [f"{forms[-1]} · thinned: {note}",
                                                                  f"{forms[-1]} · thinned"]
    return next((c for c in candidates if cell_width(c) <= width), _fit(candidates[-1], width))


def _plotext_build(picture: Picture) -> str:
    """Lay out frame, ticks, x's name and title with plotext, then write the picture's own
    cells into its canvas (and y's name beside its axis).

    plotext draws only what it is good at, the frame and its labels, through its public
    module API (:func:`_plotext_frame`). The canvas cells go in afterwards
    (:class:`~tui.render.ansi.CellGrid`): handing them to plotext as thousands of markers
    made its build most of a redraw (0.8 of 1.2 s for a 10 000-site triplot at 200x60).
    :func:`canvas_size` says where the canvas is; a test pins it to plotext's layout.
    """
    layout = picture.layout

    def ticks(t):
        return None if t is None else (tuple(t[0]), tuple(t[1]))

    title = None if picture.title is None else _fit_title(picture, layout.canvas_cols - 2)
    # plotext centres a title by its length in characters: it places a stand-in as wide in
    # cells as the title, which is written over it (a wide character takes two cells)
    stand_in = None if title is None else _TITLE_STAND_IN * cell_width(title)
    frame = _plotext_frame(layout.width, layout.height, layout.pixels, picture.frame, stand_in,
                           ticks(picture.xticks), ticks(picture.yticks), picture.xlabel)
    grid = CellGrid(layout.width, len(frame))
    for k, line in enumerate(frame):
        if stand_in and stand_in in line:
            start = line.index(stand_in)
            line = line[:start] + title + line[start + len(stand_in):]
        grid.put(0, len(frame) - 1 - k, line)
    # the canvas sits inside the frame, right of the y tick labels, above the x tick labels
    # and the axis names' row
    left = layout.ytick_width + (1 if picture.frame else 0)
    bottom = (1 if picture.frame else 0) + (1 if picture.xticks else 0) + (1 if picture.xlabel else 0)
    _write_canvas(grid, picture, left, bottom)
    if picture.ylabel:
        _write_y_name(grid, picture.ylabel, layout, bottom)
    return grid.to_ansi()


@lru_cache(maxsize=32)
def _plotext_frame(width: int, height: int, pixels: tuple[int, int], frame: bool, title: str | None,
                   xticks: tuple | None, yticks: tuple | None, xlabel: str | None) -> tuple[str, ...]:
    """The lines of plotext's empty figure: frame, ticks, x's name and title, as plain text.

    It depends only on the size and the labels, not on what is drawn: a redraw at the same
    size (a theme change, a new function on the same grid of ticks) takes it from the cache,
    where plotext's build was a third of a redraw. One picture at a time: plotext 5's module
    API has one figure."""
    import plotext

    with _PLOTEXT:
        plotext.clear_figure()
        plotext.limit_size(False, False)  # do not shrink to the terminal running us
        plotext.plot_size(width, height)
        plotext.theme("clear")  # no colours of its own: the terminal's show through
        plotext.frame(frame)
        if title is not None:  # plotext leaves out a title wider than the figure
            plotext.title(title)
        plotext.xticks(*(xticks or ([],)))
        plotext.yticks(*(yticks or ([],)))
        if xlabel is not None:
            plotext.xlabel(xlabel)
        wpx, hpx = pixels
        plotext.scatter([0], [0], marker=" ")  # plotext leaves out the ticks of a plot without data
        plotext.xlim(0, wpx - 1)
        plotext.ylim(0, hpx - 1)
        lines = to_plain(plotext.build()).split("\n")
    lines = [line for line in lines if line or len(lines) == 1][:height]
    return tuple(line[:width] for line in lines)


def _write_y_name(grid: CellGrid, label: str, layout: Layout, bottom: int) -> None:
    """y's name in the tick-label column, right against the axis, in the free row nearest the
    middle of the axis (half a row nearer if it has blank rows above and below, where it
    reads best as the axis' name); its offset (``+5.2e6``), if any, at the top of the column, level
    with the frame's top edge, where matplotlib writes it. The column is wide enough for
    both (:func:`_render_2d`)."""
    name, _, offset = label.partition(" ")
    end = layout.ytick_width - 1  # the column's last cell is the blank before the axis
    rows = range(bottom, bottom + layout.canvas_rows)
    free = {r for r in rows if not "".join(grid.chars[r, :end].tolist()).strip()}
    if free:
        middle = bottom + (layout.canvas_rows - 1) / 2
        row = min(free, key=lambda r: (abs(r - middle) - 0.5 * (r - 1 in free and r + 1 in free), r))
        grid.put(end - len(name), row, name)
    if offset:
        grid.put(end - len(offset), bottom + layout.canvas_rows, offset)


def _write_canvas(grid: CellGrid, picture: Picture, left: int = 0, bottom: int = 0) -> None:
    """The picture's pixels, filled cells and text, in that order, into ``grid`` with the
    canvas' lower left corner at cell (left, bottom)."""
    cols, rows, glyphs, rgb = picture.canvas.cells()
    if len(cols):
        grid.put_many(cols + left, rows + bottom, glyphs, rgb)
    if picture.cells.fill is not None:
        c, r, g, fg, bg = picture.cells.fill
        grid.put_many(c + left, r + bottom, g, fg, bg)
    for col, row, text, fg, bg, align in picture.cells.items:
        start = col if align == "left" else col - len(text) // 2 if align == "center" else col - len(text) + 1
        grid.put(start + left, row + bottom, text, fg=fg, bg=bg)


def _render_message(scene: Scene, width: int, height: int, show_title: bool) -> Picture:
    cols, rows = canvas_size(width, height, frame=False, title=show_title, xticks=False, ytick_width=0)
    layout = Layout(width, height, cols, rows, cols)
    cells = Cells()
    if scene.message:
        cells.put(cols // 2, rows // 2, scene.message[: max(cols - 2, 1)], align="center", kind="label")
    return Picture(layout, PixelCanvas(cols, rows), cells, title=scene.title if show_title else None)


def _level_colors(values: np.ndarray, color_range: tuple[float, float], pal: Palette) -> np.ndarray:
    lo, hi = color_range
    t = (np.asarray(values, dtype=float) - lo) / (hi - lo) if hi > lo else np.full(np.shape(values), 0.5)
    return _colors255(pal.level_colors(t))


def _legend_ticks(scene: Scene, rows: int) -> tuple[np.ndarray, list[str], str]:
    """Values, labels and offset text (see :func:`~tui.render.ticks.tick_labels`) of the
    legend: the contour levels, or a few round heights along the colour bar."""
    if scene.legend == "levels":
        values = np.array([c.level for c in scene.contours], dtype=float)
    else:
        values = nice_ticks(*scene.color_range, int(np.clip(rows // 4, 2, 5)))
    labels, offset = tick_labels(values, scene.color_range)
    return values, labels, offset


def _legend_width(scene: Scene, rows: int) -> int:
    """Columns the legend takes: a gap, two columns of colour (a line or the bar), a gap and
    the labels (the offset text, if any, above them)."""
    if scene.legend not in ("levels", "colorbar") or scene.color_range is None:
        return 0
    _, labels, offset = _legend_ticks(scene, rows)
    return max(4 + max((len(s) for s in labels), default=1), 1 + len(offset)) + 1


def _draw_legend(scene: Scene, layout: Layout, cells: Cells, pal: Palette) -> None:
    """Levels list (contour) or a thin colour bar (surf) in the columns right of the data area."""
    col0 = layout.data_cols + 1
    rows = layout.canvas_rows
    if layout.canvas_cols - layout.data_cols < 4 or scene.color_range is None:
        return
    values, labels, offset = _legend_ticks(scene, rows)
    top = rows - 1
    if offset:
        cells.put(col0, top, offset, kind="legend")
        top -= 1
    if scene.legend == "levels":
        order = np.argsort(-values)
        if len(order) > top + 1:
            order = order[:: int(np.ceil(len(order) / (top + 1)))]
        first = top - max(0, (top + 1 - len(order)) // 2)
        colors = _rgb_list(_level_colors(values[order], scene.color_range, pal))
        for k, (i, rgb) in enumerate(zip(order.tolist(), colors)):
            cells.put(col0, first - k, "──", fg=rgb, kind="legend")
            cells.put(col0 + 3, first - k, labels[i], kind="legend")
    elif scene.legend == "colorbar":
        lo, hi = scene.color_range
        n = top + 1
        heights = hi - (np.arange(n) / max(n - 1, 1)) * (hi - lo)
        colors = _rgb_list(_level_colors(heights, scene.color_range, palette(True)))
        for k, rgb in enumerate(colors):
            cells.put(col0, top - k, "██", fg=rgb, kind="legend")
        taken: set[int] = set()
        for value, label in zip(values, labels):
            k = int(round((hi - value) / (hi - lo) * (n - 1))) if hi > lo else n // 2
            if not taken & {k - 1, k, k + 1}:  # a free row between labels
                taken.add(k)
                cells.put(col0 + 3, top - k, label, kind="legend")


# ---------------------------------------------------------------------------------------------
# 2-D views: triplot, contour


def _render_2d(scene: Scene, width: int, height: int, pal: Palette, show_title: bool) -> Picture:
    xmin, xmax, ymin, ymax = scene.bounds[:4]
    names = height >= 10  # a row for the axis names (and offsets) when there is room
    rows_guess = height - 4 - names
    yt = nice_ticks(ymin, ymax, max(2, min(6, rows_guess // 3))) if ymax > ymin else np.array([ymin])
    ylabels, yoffset = tick_labels(yt, (ymin, ymax))
    ylabels = [s + " " for s in ylabels]
    # the y name and offset go in the tick labels' column (:func:`_write_y_name`)
    ytick_width = max([len(s) for s in ylabels] + ([len(yoffset) + 1, 2] if names else []))
    ylabels = [s.rjust(ytick_width) for s in ylabels]  # plotext's column is its widest label
    cols, rows = canvas_size(width, height, frame=True, title=show_title, xticks=True, ytick_width=ytick_width,
                             labels=names)
    if cols < 4 or rows < 2:
        return _render_message(Scene("empty", scene.title, 2, scene.bounds, message="too small"), width, height, False)
    legend = _legend_width(scene, rows)
    data_cols = cols - legend if cols - legend >= max(12, cols // 2) else cols
    layout = Layout(width, height, cols, rows, data_cols, ytick_width)
    wpx, hpx = layout.data_pixels

    sx = (wpx - 1) / (xmax - xmin) if xmax > xmin else 0.0
    sy = (hpx - 1) / (ymax - ymin) if ymax > ymin else 0.0

    def to_px(p: np.ndarray) -> np.ndarray:
        p = np.asarray(p, dtype=float)
        out = np.empty(p.shape[:-1] + (2,))
        out[..., 0] = (p[..., 0] - xmin) * sx if sx else (wpx - 1) / 2
        out[..., 1] = (p[..., 1] - ymin) * sy if sy else (hpx - 1) / 2
        return out

    canvas = PixelCanvas(cols, rows)
    cells = Cells()
    notes = []
    dense = False
    if scene.lines is not None and len(scene.lines):
        start, end = to_px(scene.lines.start), to_px(scene.lines.end)
        index, dots, dense = _thin(start, end)
        if dense:
            # finer than the pane: a cell's worth of short edges is a solid block that reads
            # as nothing, so only the edges long enough to be seen as lines are drawn (the
            # big and long triangles, where the data leave gaps) and the short ones are left
            # to their sites, which show where the data are
            length = np.hypot(*(end[index] - start[index]).T)
            seen = length >= SEEN_EDGE
            notes.append(f"{len(start) - int(seen.sum())} short edges as sites")
            index = index[seen]
        elif dots > 0.1 * len(start):
            notes.append(f"{dots} edges under a dot as dots")
        ix, iy, seg, _ = segment_pixels(start[index], end[index], wpx, hpx)
        seg = index[seg]
        if scene.lines.values is not None and scene.color_range is not None:
            rgb = _level_colors(scene.lines.values.mean(axis=1)[seg], scene.color_range, pal)
        else:
            rgb = pal.line
        canvas.add(ix, iy, rgb, _LINE)
    if scene.contours:
        _, level_labels, _ = _legend_ticks(scene, rows)
        candidates = []
        for level, text in zip(scene.contours, level_labels):
            rgb = tuple(_level_colors(np.array([level.level]), scene.color_range, pal)[0])
            for path in level.paths:
                if len(path) < 2:
                    continue
                p = to_px(path)
                ix, iy, _, _ = segment_pixels(p[:-1], p[1:], wpx, hpx)
                canvas.add(ix, iy, rgb, _LINE)
                candidates.append((p, text, rgb))
        _label_contours(candidates, cells, data_cols, rows)
    if scene.sites is not None and len(scene.sites):
        if dense:  # one dot each, under the long edges
            p = np.rint(to_px(scene.sites)).astype(np.intp)
            canvas.add(p[:, 0], p[:, 1], pal.site, _GRID)
        else:
            _draw_sites(canvas, to_px(scene.sites), (wpx, hpx), pal, rows * data_cols)
    if legend and data_cols < cols:
        _draw_legend(scene, layout, cells, pal)

    xt, xlabels, xoffset = _x_ticks(xmin, xmax, data_cols)
    xticks = (((xt - xmin) * sx).tolist() if sx else [(wpx - 1) / 2], xlabels)
    yticks = (((yt - ymin) * sy).tolist() if sy else [(hpx - 1) / 2], ylabels)
    title = scene.title + (f"{THINNED}{', '.join(notes)}" if notes else "")
    return Picture(layout, canvas, cells, title=title if show_title else None, frame=True, note=", ".join(notes),
                   xticks=xticks, yticks=yticks,
                   xlabel=f"x {xoffset}".rstrip() if names else None, ylabel=f"y {yoffset}".rstrip() if names else None)


def _x_ticks(lo: float, hi: float, cols: int) -> tuple[np.ndarray, list[str], str]:
    """As many x ticks as fit in ``cols`` columns with at least two blanks between labels."""
    if not hi > lo:
        labels, offset = tick_labels(np.array([lo]))
        return np.array([lo]), labels, offset
    for count in range(max(2, min(6, cols // 9)), 1, -1):
        ticks = nice_ticks(lo, hi, count)
        labels, offset = tick_labels(ticks, (lo, hi))
        gap = np.min(np.diff(ticks)) / (hi - lo) * (cols - 1) if len(ticks) > 1 else cols
        if gap >= max(len(s) for s in labels) + 2:
            break
    return ticks, labels, offset


def _label_contours(candidates, cells: Cells, cols: int, rows: int) -> None:
    """Write each level's value on its curves, as MATLAB's ``clabel`` does: on every curve
    long enough to carry the label with room to spare, at the middle of its length (or a bit
    before or after, if another label is there), over the line. Longest curves first, so
    when labels compete the big curves keep theirs."""
    scored = []
    for p, text, rgb in candidates:
        cell = np.column_stack([p[:, 0] / PX, p[:, 1] / PY])  # in character cells
        step = np.hypot(*np.diff(cell, axis=0).T)
        length = float(step.sum())
        if length >= 3 * (len(text) + 2):
            scored.append((length, cell, np.concatenate([[0.0], np.cumsum(step)]), text, rgb))
    scored.sort(key=lambda item: -item[0])
    # in a small pane the labels would cover the curves they name: one per CELLS_PER_LABEL
    # cells of the area at most (the legend still lists every level)
    room = max(3, cols * rows // CELLS_PER_LABEL)
    placed = 0
    for length, cell, along, text, rgb in scored:
        if placed >= room:
            break
        for where in (0.5, 0.3, 0.7, 0.15, 0.85):
            k = int(np.searchsorted(along, where * length))
            col, row = int(np.floor(cell[min(k, len(cell) - 1), 0])), int(np.floor(cell[min(k, len(cell) - 1), 1]))
            # two cells apart at least: with one, the line between reads as part of them; and
            # not in the rows just above and below another (a column of labels hides the curves)
            if cells.label(col, row, text, fg=rgb, align="center", cols=cols, rows=rows, gap=2, rows_apart=1):
                placed += 1
                break


#: the most contour labels a picture gets: one per this many character cells of the data area
CELLS_PER_LABEL = 48

#: below this median edge length in braille dots a triangulation is denser than the pane shows
#: (a character cell is 2 x 4 dots): its sites are not marked
DENSE_EDGE = 6.0
#: in a dense triangulation, edges shorter than this (in braille dots: two cells' height) are
#: not drawn as lines, their sites show where they are
SEEN_EDGE = 8.0


def _thin(start: np.ndarray, end: np.ndarray) -> tuple[np.ndarray, int, bool]:
    """Which segments (pixel coordinates, (m, 2+)) to draw at the pane's resolution.

    A segment shorter than a dot lights only the dot it starts in: such segments are drawn
    as that dot, once per dot (so 10^6 sub-dot edges cost one pixel each, not a line each).
    Returns the indices to draw (with the sub-dot ones shortened in place to a dot), how many
    were drawn as dots, and whether the segments are denser than the pane can show
    (median length under :data:`DENSE_EDGE` dots)."""
    d = end[:, :2] - start[:, :2]
    length = np.hypot(d[:, 0], d[:, 1])
    finite = np.isfinite(length)
    short = finite & (length < 1.0)
    dense = bool(finite.any() and np.median(length[finite]) < DENSE_EDGE)
    if not short.any():
        return np.flatnonzero(finite), 0, dense
    end[short] = start[short]
    short_index = np.flatnonzero(short)
    dot = np.floor(start[short_index, :2] + 0.5).astype(np.int64)
    _, first = np.unique(dot[:, 0] * (1 << 32) + dot[:, 1], return_index=True)
    index = np.sort(np.concatenate([np.flatnonzero(finite & ~short), short_index[first]]))
    return index, int(short.sum()), dense


def _draw_sites(canvas: PixelCanvas, p: np.ndarray, size: tuple[int, int], pal: Palette, cells: int) -> None:
    """Sites as small plus-shaped dots when there are few, single pixels when many."""
    ix = np.rint(p[:, 0]).astype(np.intp)
    iy = np.rint(p[:, 1]).astype(np.intp)
    if len(p) * 12 <= cells:
        offsets = np.array([(0, 0), (1, 0), (-1, 0), (0, 1), (0, -1)])
        ix = (ix[:, None] + offsets[:, 0]).ravel()
        iy = (iy[:, None] + offsets[:, 1]).ravel()
    canvas.add(ix, iy, pal.site, _SITE)


# ---------------------------------------------------------------------------------------------
# 3-D views: trimesh, mesh, surf


@dataclass(frozen=True)
class Projection:
    """Data -> pixel mapping of a 3-D view: box coordinates, camera, scales and centre."""

    bounds: tuple[float, ...]
    camera: Camera
    scale: float  # pixels per box unit, horizontally (and for depth)
    centre: tuple[float, float]  # pixel position of the projected origin (the box centre)
    vscale: float | None = None  # pixels per box unit vertically; None: the same as ``scale``

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """(..., 3) data points -> (..., 3) = (px, py, depth in pixel units)."""
        return self.from_box(to_box(points, self.bounds))

    def from_box(self, box: np.ndarray) -> np.ndarray:
        """The same from plot-box coordinates (:func:`~tui.render.camera.to_box`), which do
        not change while the view turns (the renderer keeps them per scene): one product
        with the camera's rotation, scaled, plus the centre."""
        vscale = self.scale if self.vscale is None else self.vscale
        matrix = self.camera.matrix() * np.array([[self.scale], [vscale], [self.scale]])
        out = np.asarray(box, dtype=float) @ matrix.T
        out[..., 0] += self.centre[0]
        out[..., 1] += self.centre[1]
        return out


def fit_projection(
    bounds, camera: Camera, wpx: int, hpx: int, margin: tuple[int, int, int, int] | tuple[int, int],
) -> Projection:
    """Fit the 3-D scene into ``wpx x hpx`` pixels less ``margin`` (left, right, bottom, top;
    or (horizontal, vertical) on both sides) for the tick labels.

    What is fitted is :func:`~tui.render.camera.turning_bound`: what the plot box, and so
    everything drawn in it, covers on screen at this elevation for *any* azimuth, so turning
    the view never changes the size of the picture. By default it is stretched to the area in
    both directions independently (MATLAB's stretch-to-fill axes, ``daspect`` auto);
    ``camera.keep_aspect`` scales both directions alike instead (the box keeps its
    proportions, ``axis vis3d``). ``camera.zoom`` scales on top of that.
    """
    if len(margin) == 2:
        margin = (margin[0], margin[0], margin[1], margin[1])
    left, right, bottom, top = (max(int(m), 0) for m in margin)
    half_u, v_low, v_high = turning_bound(camera)
    width = max(wpx - left - right, 2)
    height = max(hpx - bottom - top, 2)
    su = (width - 1) / (2 * half_u)
    sv = (height - 1) / (v_high - v_low) if v_high > v_low else su
    if camera.keep_aspect:
        su = sv = min(su, sv)
    su *= camera.zoom
    sv *= camera.zoom
    centre = (left + (width - 1) / 2, bottom + (height - 1) / 2 - sv * (v_low + v_high) / 2)
    return Projection(tuple(bounds), camera, su, centre, sv)


def _cached(scene: Scene, key: str, make):
    """``make()`` computed once per scene (kept in ``scene.info``): what does not depend on
    the camera or the size is not redone when the view turns."""
    cache = scene.info.setdefault("_render_cache", {})
    if key not in cache:
        cache[key] = make()
    return cache[key]


def _in_box(scene: Scene, part: str) -> np.ndarray:
    """The scene's face triangles (``"triangles"``) or line ends (``"start"``, ``"end"``) in
    plot-box coordinates, computed once per scene."""
    owner = scene.faces if part == "triangles" else scene.lines
    return _cached(scene, f"box:{part}", lambda: to_box(getattr(owner, part), scene.bounds))


def _render_3d(scene: Scene, width: int, height: int, camera: Camera, pal: Palette, show_title: bool) -> Picture:
    cols, rows = canvas_size(width, height, frame=False, title=show_title, xticks=False, ytick_width=0)
    if cols < 4 or rows < 2:
        return _render_message(Scene("empty", scene.title, 2, scene.bounds, message="too small"), width, height, False)
    legend = _legend_width(scene, rows)
    data_cols = cols - legend if cols - legend >= max(12, cols // 2) else cols
    layout = Layout(width, height, cols, rows, data_cols)
    wpx, hpx = layout.data_pixels
    axes = _box_ticks(scene, data_cols, rows)
    margin = _label_margin(axes, wpx, hpx)
    project = fit_projection(scene.bounds, camera, wpx, hpx, margin)
    canvas = PixelCanvas(cols, rows)
    cells = Cells()

    hiding: np.ndarray | None = None
    if scene.faces is not None and len(scene.faces) and not scene.filled:
        tri = project.from_box(_in_box(scene, "triangles"))
        hiding = _hiding_depth(rasterize_triangles(tri[..., :2], tri[..., 2], wpx, hpx))
    _draw_back_walls(scene, project, axes[2][0], layout, canvas, pal, hiding)
    _draw_box_axes(scene, project, axes, layout, canvas, cells, pal)

    notes = []
    if scene.lines is not None and len(scene.lines):
        a = project.from_box(_in_box(scene, "start"))
        b = project.from_box(_in_box(scene, "end"))
        values = scene.lines.values if scene.lines.values is not None else np.zeros((len(a), 2))
        index, dots, _ = _thin(a, b)
        if dots > 0.1 * len(a):
            notes.append(f"{dots} edges under a dot as dots")
        ix, iy, seg, d = segment_pixels(a[index, :2], b[index, :2], wpx, hpx, depth=(a[index, 2], b[index, 2]))
        seg = index[seg]
        if hiding is not None:
            keep = d >= hiding[iy, ix]
            ix, iy, seg, d = ix[keep], iy[keep], seg[keep], d[keep]
        if scene.lines.values is not None and scene.color_range is not None:
            rgb = _level_colors(values.mean(axis=1)[seg], scene.color_range, pal)
        else:
            rgb = pal.line
        span = max(project.scale, 1e-9)
        canvas.add(ix, iy, rgb, _LINE + 0.5 + 0.25 * np.clip(d / span, -1, 1))
    if scene.filled and scene.faces is not None and len(scene.faces):
        _fill_faces(scene, project, layout, cells, pal)
    if legend and data_cols < cols:
        _draw_legend(scene, layout, cells, pal)

    title = scene.title + (f"{THINNED}{', '.join(notes)}" if notes else "")
    return Picture(layout, canvas, cells, title=title if show_title else None, projection=project,
                   note=", ".join(notes))


def _hiding_depth(zbuffer: DepthBuffer) -> np.ndarray:
    """Per pixel, the depth a line must reach to be seen: a line pixel is hidden only if it is
    behind the surface at its pixel and at all eight neighbours (by more than half a pixel),
    so lines on the surface, whose depth equals the surface's up to rounding, stay visible,
    and silhouettes are not nibbled. Computed once per picture, for the lines and the walls."""
    from scipy.ndimage import minimum_filter

    return minimum_filter(zbuffer.depth, size=3, mode="constant", cval=-np.inf) - 0.5


def _fill_faces(scene: Scene, project: Projection, layout: Layout, cells: Cells, pal: Palette) -> None:
    """surf: depth-buffer the faces at half-block resolution (each character cell is two
    square pixels, top and bottom), colour by height and, when the camera's light is on,
    light each pixel with the surface normal interpolated there (Phong shading)."""
    tri = project.from_box(_in_box(scene, "triangles"))  # braille pixel units
    # half-block pixel (c, r): column c, half-row r; centre in braille pixels (2c + 0.5, 2r + 0.5)
    hx = (tri[..., 0] - 0.5) / 2
    hy = (tri[..., 1] - 0.5) / 2
    cols, rows = layout.data_cols, layout.canvas_rows * 2
    heights = scene.faces.triangles[..., 2]
    lit = project.camera.lighting
    normals = _vertex_normals(scene, project.camera) if lit else None
    values = heights[..., None] if normals is None else np.concatenate([heights[..., None], normals], axis=-1)
    buffer = rasterize_triangles(np.stack([hx, hy], axis=-1), tri[..., 2], cols, rows, values=values)
    covered = buffer.covered
    if not covered.any():
        return
    lo, hi = scene.color_range
    # coloured and lit only where the surface is (the whole half-block grid took five
    # (rows, cols, 3) float arrays: 500 MB of surf's 880 MB at 2000 x 1000 characters)
    value = buffer.value[covered]
    height = value[:, 0]
    t = (height - lo) / (hi - lo) if hi > lo else np.full(height.shape, 0.5)
    shade = parula(t)
    if lit:
        shade = phong(shade, value[:, 1:])
    rgb = np.zeros(covered.shape + (3,), dtype=np.int16)
    rgb[covered] = _colors255(shade)
    # a cell shows its upper half-block in the foreground colour over the lower one as
    # background ("▀"), or only its lower half ("▄") when the upper one is empty
    top, bottom = covered[1::2], covered[0::2]
    row, col = np.nonzero(top | bottom)
    upper = top[row, col]
    rgb_top, rgb_bottom = rgb[1::2][row, col], rgb[0::2][row, col]
    glyph = np.where(upper, "▀", "▄")
    fg = np.where(upper[:, None], rgb_top, rgb_bottom)
    bg = np.where((upper & bottom[row, col])[:, None], rgb_bottom, -1)
    cells.fill = (col, row, glyph, fg, bg)


def _vertex_normals(scene: Scene, camera: Camera) -> np.ndarray:
    """Unit normals (m, 3, 3) at the face corners, in camera coordinates, of the surface as
    drawn (in the plot box, whose axes are scaled differently from the data's).

    From exact gradients: the graph :math:`z = f(x, y)` has normal :math:`(-f_x, -f_y, 1)`;
    scaling the axes by :math:`(s_x, s_y, s_z)` turns it into
    :math:`(-f_x s_z/s_x, -f_y s_z/s_y, 1)`. Without gradients, each face's own plane."""
    return _cached(scene, "normals", lambda: _box_normals(scene)) @ camera.matrix().T


def _box_normals(scene: Scene) -> np.ndarray:
    lo = np.array(scene.bounds[0::2], dtype=float)
    hi = np.array(scene.bounds[1::2], dtype=float)
    extent = np.where(hi > lo, hi - lo, 1.0)
    scale = np.asarray(BOX_ASPECT, dtype=float) / extent  # box units per data unit
    faces = scene.faces
    if faces.gradients is not None:
        g = faces.gradients
        n = np.stack([-g[..., 0] * scale[2] / scale[0], -g[..., 1] * scale[2] / scale[1], np.ones(g.shape[:-1])],
                     axis=-1)
    else:
        box = to_box(faces.triangles, scene.bounds)
        flat = np.cross(box[:, 1] - box[:, 0], box[:, 2] - box[:, 0])
        n = np.repeat(flat[:, None, :], 3, axis=1)
    return n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-300)


def phong(rgb: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Light colours ``rgb`` (..., 3) in [0, 1] at surface points with ``normals`` (..., 3)
    (camera coordinates, not necessarily unit after interpolation) by :data:`LIGHT`:

    .. math:: c \\cdot (k_a + k_d\\,|n \\cdot l|) + k_s\\,\\max(r \\cdot v, 0)^p,
              \\quad r = 2 (n \\cdot l) n - l,\\; v = (0, 0, 1)

    Two-sided (:math:`|n \\cdot l|`): the underside of a surface seen from below is lit too.

    >>> phong(np.array([[1.0, 0.5, 0.0]]), np.array([LIGHT])).round(3).tolist()  # lit head-on: full + highlight
    [[1.0, 0.576, 0.076]]
    """
    n = np.asarray(normals, dtype=float)
    n = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-300)
    n = np.where(np.isfinite(n), n, 0.0)
    ndotl = n @ LIGHT
    n = n * np.where(ndotl < 0, -1.0, 1.0)[..., None]  # face the light
    ndotl = np.abs(ndotl)
    reflected = 2 * ndotl[..., None] * n - LIGHT
    specular = np.clip(reflected[..., 2], 0.0, 1.0) ** SHININESS
    out = np.asarray(rgb, dtype=float) * (AMBIENT + DIFFUSE * ndotl)[..., None] + SPECULAR * specular[..., None]
    return np.clip(out, 0.0, 1.0)


def _box_ticks(scene: Scene, data_cols: int, rows: int) -> list[tuple[np.ndarray, list[str]]]:
    """Ticks, labels and offset text of the x, y and z axes: a few round numbers each, as many
    as the area has room for (fixed per scene and size, so they do not change while the view
    turns)."""
    out = []
    for axis in range(3):
        lo, hi = scene.bounds[2 * axis], scene.bounds[2 * axis + 1]
        room = data_cols / 18 if axis < 2 else rows / 4
        ticks = nice_ticks(lo, hi, int(np.clip(room, 2, 5))) if hi > lo else np.array([lo])
        labels, offset = tick_labels(ticks, (lo, hi))
        out.append((ticks, labels, offset))
    return out


def _label_margin(axes, wpx: int, hpx: int) -> tuple[int, int, int, int]:
    """Pixels kept free around the plot box for its labels (left, right, bottom, top): on the
    left the z tick labels, a blank and the tick mark; on both sides the x and y tick labels,
    which hang off the floor's corners the way the edges face (that depends on the azimuth:
    the same room on both sides keeps the picture still while it turns); two rows under the
    floor (tick labels, then the axis names); half a row over the top. Never more than a fifth
    of the area."""
    widest_xy = max((len(label) for _, labels, _ in axes[:2] for label in labels), default=1)
    widest_z = max([len(label) for label in axes[2][1]] + [len(axes[2][2]) + 2], default=1)
    left = min(max(widest_z + 3, widest_xy + 2) * PX, wpx // 5)
    right = min((widest_xy + 1) * PX, wpx // 5)
    under = min(2 * PY + 1, hpx // 5)
    over = min(PY // 2, hpx // 10)
    return left, right, under, over


def _draw_back_walls(scene: Scene, project: Projection, zticks: np.ndarray, layout: Layout, canvas: PixelCanvas,
                     pal: Palette, hiding: np.ndarray | None) -> None:
    """The vertical walls of the plot box that face away from the viewer, outlined, with a
    grid line at every z tick: MATLAB's 3-D axes with ``grid on`` (``surf`` and ``mesh`` turn
    it on), heights read against them. Dimmer than the axes, behind everything: ``surf``'s
    cells cover them, and for ``mesh`` and ``trimesh`` the surface's depth buffer hides them."""
    x0, x1, y0, y1, z0, z1 = scene.bounds
    if not z1 > z0:
        return
    towards_viewer = project.camera.matrix()[2]  # depth component of a direction
    starts, ends = [], []
    # each wall: (outward normal, its two bottom corners)
    for normal, a, b in (((-1, 0, 0), (x0, y0), (x0, y1)), ((1, 0, 0), (x1, y0), (x1, y1)),
                         ((0, -1, 0), (x0, y0), (x1, y0)), ((0, 1, 0), (x0, y1), (x1, y1))):
        if np.dot(normal, towards_viewer) > -1e-9:  # faces the viewer, or edge-on
            continue
        for z in np.concatenate([zticks[(zticks > z0) & (zticks < z1)], [z1]]):
            starts.append((*a, z))
            ends.append((*b, z))
        for corner in (a, b):
            starts.append((*corner, z0))
            ends.append((*corner, z1))
    if not starts:
        return
    wpx, hpx = layout.data_pixels
    pa, pb = project(np.array(starts, dtype=float)), project(np.array(ends, dtype=float))
    ix, iy, _, d = segment_pixels(pa[:, :2], pb[:, :2], wpx, hpx, depth=(pa[:, 2], pb[:, 2]))
    if hiding is not None:  # :func:`_hiding_depth`
        keep = d >= hiding[iy, ix]
        ix, iy = ix[keep], iy[keep]
    canvas.add(ix, iy, pal.grid, _GRID)


def _draw_box_axes(scene: Scene, project: Projection, axes, layout: Layout, canvas: PixelCanvas, cells: Cells,
                   pal: Palette) -> None:
    """The floor of the plot box and a vertical z edge, with x, y, z ticks and labels on the
    edges nearest the viewer (x, y) and on the left (z), like MATLAB's 3-D axes."""
    x0, x1, y0, y1, z0, z1 = scene.bounds
    wpx, hpx = layout.data_pixels
    floor = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0]])
    fp = project(floor)
    centre = project(np.array([[(x0 + x1) / 2, (y0 + y1) / 2, z0]]))[0]
    ix, iy, _, _ = segment_pixels(fp[:, :2], np.roll(fp, -1, axis=0)[:, :2], wpx, hpx)
    canvas.add(ix, iy, pal.axis, _AXIS)

    # x axis along the lower on screen of the floor edges y = y0, y = y1 (seen from above: the
    # nearer one); y axis likewise
    def lower(edge_a: np.ndarray, edge_b: np.ndarray) -> np.ndarray:
        va = project(edge_a)[:, 1].mean()
        vb = project(edge_b)[:, 1].mean()
        return edge_a if va <= vb else edge_b

    x_edge = lower(np.array([[x0, y0, z0], [x1, y0, z0]]), np.array([[x0, y1, z0], [x1, y1, z0]]))
    y_edge = lower(np.array([[x0, y0, z0], [x0, y1, z0]]), np.array([[x1, y0, z0], [x1, y1, z0]]))
    # z axis on the vertical edge furthest to the left of the screen
    corners = np.array([[x, y, z0] for x in (x0, x1) for y in (y0, y1)])
    left = corners[np.argmin(project(corners)[:, 0])]
    z_edge = np.array([left, [left[0], left[1], z1]])
    zp = project(z_edge)
    ix, iy, _, _ = segment_pixels(zp[:1, :2], zp[1:, :2], wpx, hpx)
    canvas.add(ix, iy, pal.axis, _AXIS)

    below = -1.0  # labels hang under the floor edges
    # z first: its column of tick labels is the one a reader scans, and x's and y's labels keep
    # off it (and off each other) by twice the z ticks' spacing (Cells.label's ``apart``): at
    # one spacing and a little more, y's tick under the column still read as z's next one
    apart = (3, 2)
    for axis, edge, name in ((2, z_edge, "z"), (0, x_edge, "x"), (1, y_edge, "y")):
        ticks, labels, offset = axes[axis]
        if offset:
            name = f"{name} {offset}"
        ep = project(edge)
        if axis == 2:
            outward = np.array([-1.0, 0.0])
        else:
            mid = ep[:, :2].mean(axis=0)
            outward = mid - centre[:2]
            norm = np.hypot(*outward)
            outward = outward / norm if norm > 1e-9 else np.array([0.0, below])
        points = np.repeat(edge[:1], len(ticks), axis=0)
        points[:, axis] = ticks
        tp = project(points)[:, :2]
        tick_end = tp + outward * 2.0
        ix, iy, _, _ = segment_pixels(tp, tick_end, wpx, hpx)
        canvas.add(ix, iy, pal.axis, _AXIS)
        if axis == 2:
            label_at = tp + np.array([-PX * 2.5, 0.0])  # a blank between label and tick mark
            for (px, py), label in zip(label_at, labels):
                col, row = _px_to_cell(px, py)
                cells.label(col, row, label, fg=pal.text, align="right", cols=layout.data_cols,
                            rows=layout.canvas_rows, group="z")
            rows = sorted({item[1] for item, group in zip(cells.items, cells.groups) if group == "z"})
            # with one z tick, as far as the nearest tick spacing could be (a y tick three rows
            # under z's only one, in its column, read as z's second)
            apart = (3, max(2 * int(np.diff(rows).min()), 4) if len(rows) > 1 else 4)
            _place_z_name(cells, name, tp, ep, label_at, layout, pal)
            continue
        else:
            # one row under (or over) the edge, shifted sideways the way the edge faces
            side = np.sign(outward[0]) if abs(outward[0]) > 0.35 else 0.0
            label_at = tp + np.array([side * PX * 1.5, below * PY])
            align = "left" if side > 0 else "right" if side < 0 else "center"
            name_at = ep[:, :2].mean(axis=0) + np.array([side * PX * 3.0, below * PY * 2.0])
            name_align = "center"
        col, row = _px_to_cell(*name_at)
        cells.label(col, row, name, fg=pal.text, align=name_align, cols=layout.data_cols, rows=layout.canvas_rows,
                    group=name[0], apart=apart)
        placed = [_label_at(cells, px, py, label, pal, align, layout, name[0], apart)
                  for (px, py), label in zip(label_at, labels)]
        if any(placed) or not scene.bounds[2 * axis + 1] > scene.bounds[2 * axis]:
            continue
        # a small pane has two ticks an axis, both at corners the other axes' labels crowd: a
        # round number between them, with its tick mark, rather than an axis without a number
        lo, hi = scene.bounds[2 * axis], scene.bounds[2 * axis + 1]
        def new(t: float) -> bool:  # not one of the ticks already tried (relative to the span: at UTM
            return not np.isclose(ticks, t, rtol=0.0, atol=1e-9 * (hi - lo)).any()  # 1e-5 of 5.2e6 is 52 m)

        finer = nice_ticks(lo, hi, 3)
        if not [t for t in finer if new(t)]:  # the same two: one step finer
            finer = nice_ticks(lo, hi, 5)
        between = sorted((t for t in finer if lo < t < hi and new(t)),
                         key=lambda t: abs(t - (lo + hi) / 2))  # the middle first, clear of the corners
        if not between:
            continue
        more, more_offset = tick_labels(np.array(between), (lo, hi))
        if more_offset != offset:
            continue
        points = np.repeat(edge[:1], len(between), axis=0)
        points[:, axis] = between
        tp = project(points)[:, :2]
        for (px, py), (tx, ty), label in zip(tp + np.array([side * PX * 1.5, below * PY]), tp, more):
            if _label_at(cells, px, py, label, pal, align, layout, name[0], apart):
                ix, iy, _, _ = segment_pixels(np.array([[tx, ty]]), np.array([[tx, ty]]) + outward * 2.0, wpx, hpx)
                canvas.add(ix, iy, pal.axis, _AXIS)
                break


def _label_at(cells: Cells, px: float, py: float, label: str, pal: Palette, align: str, layout: Layout, group: str,
              apart: tuple[int, int]) -> bool:
    """A tick label at pixel ``(px, py)`` of the data area, if it has room there (:meth:`Cells.label`)."""
    col, row = _px_to_cell(px, py)
    return cells.label(col, row, label, fg=pal.text, align=align, cols=layout.data_cols, rows=layout.canvas_rows,
                       group=group, apart=apart)


def _place_z_name(cells: Cells, name: str, tp: np.ndarray, ep: np.ndarray, label_at: np.ndarray, layout: Layout,
                  pal: Palette) -> None:
    """z's name: in the column of the tick labels half way between the two middle ones when
    it has a blank row above and below there (``0.75 / z / 0.5`` on three rows reads as one
    more tick); else over the top of the z axis, where it names the axis it ends; else in any
    free row of the tick column nearest the middle."""
    col = _px_to_cell(ep[0, 0] - PX * 2.5, 0.0)[0]
    tick_rows = {_px_to_cell(px, py)[1] for px, py in label_at}
    middle = len(tp) // 2
    name_v = (tp[middle - 1, 1] + tp[middle, 1]) / 2 if len(tp) >= 2 else ep[:, 1].mean()
    row = _px_to_cell(0.0, name_v)[1]
    top_col, top_row = _px_to_cell(ep[1, 0], ep[1, 1] + PY)
    candidates = []
    if not tick_rows & {row - 1, row, row + 1}:
        candidates.append((col, row, "right"))
    candidates.append((top_col, top_row, "center"))
    bottom, top = sorted(_px_to_cell(0.0, v)[1] for v in ep[:, 1])
    candidates += [(col, r, "right") for r in sorted(range(bottom, top + 1), key=lambda r: abs(r - row))
                   if r not in tick_rows]
    for c, r, align in candidates:
        if cells.label(c, r, name, fg=pal.text, align=align, cols=layout.data_cols, rows=layout.canvas_rows,
                       group="z"):
            return


def _px_to_cell(px: float, py: float) -> tuple[int, int]:
    return int(np.floor(px / PX)), int(np.floor(py / PY))
