"""A plot axis of the app ("Axis 1", "Axis 2"): shows one scene, drawn off the UI thread.

The pane owns its scene and draws it with :func:`tui.render.draw.render_scene` (the renderer
``bezsurf plot`` uses) in a thread worker whenever the scene, its size, the camera or the
theme changes; a newer request cancels an older one, and only the newest result is shown.
Building the scene itself (evaluating the surface on a grid, tracing contours) happens in the
same worker, so a slow build never blocks the interface.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

from rich.text import Text
from textual import work
from textual.content import Content
from textual.message import Message
from textual.widgets import Static
from textual.worker import get_current_worker

from tui.render.camera import Camera
from tui.render.scene import Scene, empty_scene, grid_title, title_forms


#: a drawing that takes longer than this (seconds) says so in the border; a quicker one
#: changes the picture without flashing "drawing…" (and without an extra repaint)
BUSY_AFTER = 0.25

#: the border's corners and the blanks around a title take this many of a pane's columns
#: (Textual's ``render_border_label``)
TITLE_MARGIN = 6

def fit_title(label: str, title: str, width: int) -> str:
    """The longest form of "``label`` · ``title``" that fits a border ``width`` columns wide.

    The title loses its parenthesis, then its wording, then all but its first clause, and at
    last the axis label, so at 80 columns a pane still says what it shows ("Axis 2 · surf:
    franke 41x41") instead of a cut sentence; the pane's tooltip keeps the whole title. What
    does not fit even then is cut by Textual, with an ellipsis.

    >>> fit_title("Axis 2", "surf: franke on a 41x41 grid (fits the pane)", 54)
    'Axis 2 · surf: franke on a 41x41 grid'
    >>> fit_title("Axis 2", "surf: franke on a 41x41 grid (fits the pane)", 34)
    'Axis 2 · surf: franke 41x41'
    >>> fit_title("Axis 2", "contour: franke, 12 levels on a 105x105 grid (fits the pane)", 50)
    'Axis 2 · contour: franke, 12 levels, 105x105'
    >>> fit_title("Axis 2", "contour: flat, 1 level on a 33x33 grid", 46)  # one level too
    'Axis 2 · contour: flat, 1 level, 33x33'
    >>> fit_title("Axis 1", "triplot: table1, 36 sites, 54 triangles", 22)
    'triplot: table1'
    """
    if not title:
        return label
    room = width - TITLE_MARGIN
    forms = title_forms(title)
    candidates = [f"{label} · {form}" for form in forms] + [forms[-1]]
    return next((c for c in candidates if len(c) <= room), candidates[-1])


def shortest(value: float) -> str:
    """``value`` in the fewest digits that read back as it (``:g``'s six, more only if needed):
    the border's numbers are to be typed into ``bezsurf plot``.

    >>> shortest(1.0625), shortest(1 + 2**-30), shortest(-37.5)
    ('1.0625', '1.0000000009313226', '-37.5')
    """
    short = f"{value:g}"
    return short if float(short) == value else repr(float(value))


def camera_label(camera: Camera) -> str:
    """Where a 3-D view is seen from, when that is not MATLAB's default view (``""`` then):
    the angles ``bezsurf plot --azimuth --elevation --zoom`` takes, and the toggles that are off
    their default (``--light off``, ``--aspect keep``).

    >>> camera_label(Camera()), camera_label(Camera().rotated(-15, 7.5).zoomed(1.25))
    ('', 'az -52.5° el 37.5° zoom 1.25')
    >>> camera_label(Camera().with_lighting().with_aspect_kept())
    'unlit · aspect kept'
    """
    default = Camera()
    parts = []
    if (camera.azimuth, camera.elevation, camera.zoom) != (default.azimuth, default.elevation, default.zoom):
        zoom = f" zoom {shortest(camera.zoom)}" if camera.zoom != default.zoom else ""
        parts.append(f"az {shortest(camera.azimuth)}° el {shortest(camera.elevation)}°{zoom}")
    if not camera.lighting:
        parts.append("unlit")
    if camera.keep_aspect:
        parts.append("aspect kept")
    return " · ".join(parts)


@dataclass(frozen=True)
class ViewRequest:
    """What a pane should show: a view name, a cache key, and how to build its scene."""

    view: str
    key: Any
    make: Callable[[], Scene]
    meta: Any = None  # what the app asked for, given back as ``PlotPane.shown_meta``




@dataclass(frozen=True)
class Drawn:
    """What the pane drew last (for the status line, and tests asserting on the picture)."""

    scene: Scene
    width: int
    height: int
    camera: Camera
    dark: bool
    ansi: str
    #: the grid drawn, ``(nx, ny)``, for a grid view (a pane-following one: the size's grid)
    grid: tuple[int, int] | None = None
    #: what the renderer thinned to fit the pane's resolution ("" if nothing)
    note: str = ""

    @property
    def title(self) -> str:
        """The scene's title with the grid actually drawn ("surf: franke on a 97x97 grid
        (fits the pane)" when the grid follows the pane)."""
        title = self.scene.title or self.scene.view
        if self.scene.refine is None or self.grid is None:
            return title
        return grid_title(title, self.grid, " (fits the pane)")  # contour's title names no grid: added

    @property
    def view(self) -> str:
        return self.scene.view

    @property
    def plain(self) -> str:
        from tui.render.draw import to_plain

        return to_plain(self.ansi)


class PlotPane(Static, can_focus=True):
    """One of the two plot axes."""

    class Failed(Message):
        """Building a view failed; the pane keeps showing what it showed before."""

        def __init__(self, pane: "PlotPane", view: str, error: BaseException) -> None:
            super().__init__()
            self.pane = pane
            self.view = view
            self.error = error

        @property
        def control(self) -> "PlotPane":
            return self.pane

    class Drew(Message):
        """The pane finished drawing (tests and the app use it to know a picture is up)."""

        def __init__(self, pane: "PlotPane", drawn: Drawn) -> None:
            super().__init__()
            self.pane = pane
            self.drawn = drawn

        @property
        def control(self) -> "PlotPane":
            return self.pane

    def __init__(self, label: str, *, id: str | None = None, classes: str | None = None) -> None:
        super().__init__("", id=id, classes=classes)
        self.label = label
        #: what the pane shows, in full ("surf: franke on a 61x61 grid (fits the pane)"; "" when
        #: empty); the border shows as much of it as fits (:func:`fit_title`), the tooltip all
        self.full_title = ""
        self.border_title = label
        self.camera = Camera()
        self.scene: Scene = empty_scene()
        self.drawn: Drawn | None = None
        self._request: ViewRequest | None = None
        self.shown_meta: Any = None
        self._scene_key: Any = None
        self._generation = 0
        self._busy_timer: Any = None  # says "drawing…" once BUSY_AFTER has passed
        self._busy = False  # a requested view is not drawn yet
        self._note = ""  # "drawing…", or what the renderer thinned (the bottom border, before the camera)

    # -- public API (UI thread) --------------------------------------------------------------
    @property
    def view(self) -> str:
        """The view currently shown ("empty" when cleared)."""
        return self.scene.view

    def show(self, request: ViewRequest) -> None:
        """Build (if not cached) and draw the view of ``request``."""
        self._request = request
        self.redraw()
        self._stop_busy()
        self._busy = True
        self._busy_timer = self.set_timer(BUSY_AFTER, self._say_busy)

    def clear(self, message: str = "") -> None:
        """Empty the axis (MATLAB's ``cla``)."""
        self._stop_busy()
        self._request = None
        self._scene_key = None
        self.shown_meta = None
        self.scene = empty_scene(message)
        self._set_title("")
        self._set_note("")
        self.redraw()

    def set_camera(self, camera: Camera) -> None:
        """Change the viewpoint; only 3-D scenes are drawn again."""
        self.camera = camera
        if self.scene.is_3d:
            self.redraw()

    def redraw(self) -> None:
        """Draw again at the current size, camera and theme (in a worker)."""
        if not self.is_mounted:
            return
        self._generation += 1
        width, height = self.content_size
        dark = bool(getattr(self.app.current_theme, "dark", True))
        request = self._request if self._request is not None and self._request.key != self._scene_key else None
        self._draw(self._generation, request, self.scene, width, height, self.camera, dark)

    # -- events -------------------------------------------------------------------------------
    def on_resize(self) -> None:
        self._set_title(self.full_title)
        self.redraw()

    def on_mount(self) -> None:
        self.app.theme_changed_signal.subscribe(self, lambda _theme: self.redraw())
        self.redraw()

    # -- worker -------------------------------------------------------------------------------
    # A fixed description: without one Textual names each worker by the repr of its arguments,
    # on the UI thread, and the scene's arrays are among them: every redraw (each arrow key in
    # a 3-D view) printed them for nobody, 20 ms for table1's surf, 85 ms for its trimesh
    # (19 000 characters) at a load of 7 on 2 cores.
    @work(thread=True, exclusive=True, group="draw", description="drawing a plot pane")
    def _draw(self, generation: int, request: ViewRequest | None, scene: Scene, width: int, height: int,
              camera: Camera, dark: bool) -> None:
        from tui.render.draw import draw_scene

        worker = get_current_worker()
        try:
            if request is not None:
                scene = request.make()
            if worker.is_cancelled:
                return
            if width < 1 or height < 1:  # not laid out yet: keep the scene, draw on resize
                self.app.call_from_thread(self._adopt, generation, request, scene, None)
                return
            picture = draw_scene(scene, width, height, camera=camera, dark=dark, title=False)
            ansi = picture.ansi()
        except Exception as exc:  # a plugin raising, bad data, a bug: report, keep the old picture
            if not worker.is_cancelled:
                self.app.call_from_thread(self._failed, generation, request, exc)
            return
        if worker.is_cancelled:
            return
        shown = picture.scene if picture.scene is not None else scene  # a pane-following grid: this size's
        drawn = Drawn(scene, width, height, camera, dark, ansi, shown.info.get("grid"), picture.note)
        self.app.call_from_thread(self._adopt, generation, request, scene, drawn)

    def _adopt(self, generation: int, request: ViewRequest | None, scene: Scene, drawn: Drawn | None) -> None:
        if request is not None and request is self._request:
            self.scene = scene
            self._scene_key = request.key
            self.shown_meta = request.meta
            self._set_title(scene.title or scene.view if scene.view != "empty" else "")
        if generation != self._generation or drawn is None:
            return
        if drawn.scene.view != "empty":
            self._set_title(drawn.title)
        self._stop_busy()
        self.drawn = drawn
        self._set_note(drawn.note)
        # the pane's size comes from the layout (1fr), never from its picture: no relayout
        self.update(Text.from_ansi(drawn.ansi, no_wrap=True, overflow="crop"), layout=False)
        self.post_message(self.Drew(self, drawn))

    def _say_busy(self) -> None:
        # the timer's callback waits in the pane's queue: the picture may have come first
        self._busy_timer = None
        if self._busy:
            self._set_note("drawing…")

    def _stop_busy(self) -> None:
        self._busy = False
        if self._busy_timer is not None:
            self._busy_timer.stop()
            self._busy_timer = None

    def _set_title(self, title: str) -> None:
        """Show ``title`` in the border as far as it fits the pane's width, all of it in the tooltip."""
        self.full_title = title
        # plain text, never markup: a title names a data file, and "[@click=app.quit]x.csv" is a file name
        self.border_title = Content(fit_title(self.label, title, self.outer_size.width or 10**6))
        self._update_tooltip()

    def _set_note(self, note: str) -> None:
        """The bottom border: ``note`` and, for a 3-D picture seen from anywhere but MATLAB's
        default view, where from (:func:`camera_label`: the angles to give ``bezsurf plot``)."""
        self._note = note
        camera = camera_label(self.drawn.camera) if self.drawn is not None and self.scene.is_3d else ""
        self.border_subtitle = Content(" · ".join(part for part in (note, camera) if part))
        self._update_tooltip()

    def _update_tooltip(self) -> None:
        lines = [f"{self.label} · {self.full_title}" if self.full_title else "", str(self.border_subtitle or "")]
        text = "\n".join(line for line in lines if line)
        self.tooltip = Content(text) if text else None

    def _failed(self, generation: int, request: ViewRequest | None, error: BaseException) -> None:
        if request is not None and request is self._request:
            self._request = None
        self._stop_busy()
        self._set_note("")
        self.post_message(self.Failed(self, request.view if request is not None else self.scene.view, error))
