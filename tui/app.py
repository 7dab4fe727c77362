"""bezsurf's terminal app: the paper's MATLAB GUI (its Fig. 7) reimagined in Textual.

A control column (the pop-up menu of test functions and the push buttons triplot,
trimesh_za ... trimesh_zf, mesh, surf, contour, clear axes, plus method settings) beside two
plot axes: Axis 1 shows the triangulation (``triplot``) or the triangles lifted to a function
(``trimesh``), Axis 2 the reconstructed surface as a ``mesh``, a ``surf`` or a ``contour``.

Everything slow happens in worker threads: loading the engine (scipy) and the plugins,
reconstructing the surface, evaluating it on the grid and drawing. A newer request cancels
an older one; results only reach the widgets through ``call_from_thread``. When something
fails (bad data, a plugin raising) the app says so in a notification and keeps the last
good state on screen.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, replace
from typing import Any

from textual import on, work
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.containers import Container, Horizontal
from textual.widgets import Button, Footer, Select
from textual.worker import get_current_worker

from tui.render.camera import Camera
from tui.widgets.controls import GRID_CHOICES, LOADING_VALUE, ControlPanel, trimesh_id
from tui.widgets.data_dialog import DataDialog
from tui.widgets.plot_pane import PlotPane, ViewRequest
from tui.widgets.status_line import StatusLine

ROTATE_STEP = 7.5  # degrees per arrow key press
ZOOM_STEP = 1.25


@dataclass(frozen=True)
class Settings:
    """What the surface is built from; the app keeps the last one that built successfully."""

    data: str = "table1"
    function: str = "franke"
    estimator: str | None = None
    scheme: str | None = None


def _describe(error: BaseException) -> str:
    text = str(error) or type(error).__name__
    return text if isinstance(error, (ValueError, OSError)) else f"{type(error).__name__}: {text}"


class BezsurfApp(App):
    """The bezsurf terminal app. ``BezsurfApp(data=..., function=...).run()``."""

    CSS_PATH = "app.tcss"
    TITLE = "bezsurf"
    HORIZONTAL_BREAKPOINTS = [(0, "-narrow"), (110, "-wide")]

    BINDINGS = [
        Binding("t", "triplot", "triplot", id="triplot", tooltip="Axis 1: the Delaunay triangulation"),
        Binding("1", "trimesh(1)", "trimesh", key_display="1-9", id="trimesh",
                tooltip="Axis 1: triangles lifted to function 1-9 of the list"),
        *[Binding(str(k), f"trimesh({k})", f"trimesh {k}", show=False, id=f"trimesh-{k}") for k in range(2, 10)],
        Binding("m", "axis2('mesh')", "mesh", id="mesh", tooltip="Axis 2: wireframe of the surface"),
        Binding("s", "axis2('surf')", "surf", id="surf", tooltip="Axis 2: surface coloured by height"),
        Binding("c", "axis2('contour')", "contour", id="contour", tooltip="Axis 2: contour lines"),
        Binding("x", "clear", "clear", id="clear", tooltip="Erase both axes"),
        Binding("f", "open_menu('function')", "function", id="function", tooltip="Choose the test function"),
        Binding("d", "open_menu('data')", "data", id="data", tooltip="Choose the data set"),
        Binding("o", "open_data", "open", id="open", tooltip="Open a data file or type a data spec"),
        Binding("e", "open_menu('estimator')", "estimator", id="estimator", tooltip="Choose the derivative estimator"),
        Binding("p", "open_menu('scheme')", "scheme", id="scheme", tooltip="Choose the patch scheme"),
        Binding("g", "open_menu('grid')", "grid", id="grid", tooltip="Choose the grid resolution"),
        Binding("left", "rotate(-1, 0)", "rotate", key_display="←↑↓→", id="rotate-left",
                tooltip="Rotate the 3-D views"),
        Binding("right", "rotate(1, 0)", "rotate", show=False, id="rotate-right"),
        Binding("up", "rotate(0, 1)", "rotate", show=False, id="rotate-up"),
        Binding("down", "rotate(0, -1)", "rotate", show=False, id="rotate-down"),
        Binding("plus,equals_sign", "zoom(1)", "zoom", key_display="+/-", id="zoom-in", tooltip="Zoom the 3-D views"),
        Binding("minus", "zoom(-1)", "zoom out", show=False, id="zoom-out"),
        Binding("r", "reset_view", "reset", id="reset-view", tooltip="Back to MATLAB's view: az -37.5°, el 30°"),
        Binding("q", "quit", "quit", id="quit", tooltip="Leave bezsurf"),
    ]

    def __init__(
        self,
        data: str = "table1",
        function: str = "franke",
        estimator: str | None = None,
        scheme: str | None = None,
        grid: int = 33,
        *,
        columns: str | None = None,
        drop_nan: bool = False,
        show_timings: bool = True,
        axis1: str | None = "triplot",
        axis2: str | None = "surf",
    ) -> None:
        """``show_timings=False`` shows no build time (deterministic snapshots); ``axis1`` /
        ``axis2`` are the views drawn once the first surface is built (None: empty);
        ``columns`` and ``drop_nan`` say how to read data files (``--columns``, ``--drop-nan``)."""
        super().__init__()
        self.read_options = {"columns": columns, "drop_nan": drop_nan}
        self.settings = Settings(data, function, estimator, scheme)
        self.good: Settings | None = None  # the settings of self.built
        self.built: Any = None  # tui.render.pipeline.Build
        self.grid_size = int(grid)
        self.camera = Camera()
        self.show_timings = show_timings
        self.axis1_view: tuple[str, str | None] | None = (axis1, None) if axis1 else None
        self.axis2_view: str | None = axis2
        self.engine_ready = False
        self.functions: list[str] = []
        self._trimesh_ids: dict[str, str] = {}
        self._build_generation = 0
        self._data_cache: dict[str, Any] = {}
        self._data_lock = threading.Lock()

    # -- layout ------------------------------------------------------------------------------
    def compose(self) -> ComposeResult:
        with Horizontal(id="main"):
            yield ControlPanel(id="controls")
            with Container(id="axes"):
                yield PlotPane("Axis 1", id="axis1")
                yield PlotPane("Axis 2", id="axis2")
        yield StatusLine(id="status")
        yield Footer()

    @property
    def axis1(self) -> PlotPane:
        return self.query_one("#axis1", PlotPane)

    @property
    def axis2(self) -> PlotPane:
        return self.query_one("#axis2", PlotPane)

    @property
    def status(self) -> StatusLine:
        return self.query_one("#status", StatusLine)

    def on_mount(self) -> None:
        self.status.set_busy("loading the engine and plugins…")
        panel = self.query_one(ControlPanel)
        if self.grid_size not in GRID_CHOICES:
            panel.add_grid_choice(self.grid_size)
        self.query_one("#grid", Select).value = self.grid_size
        self.axis2.focus()
        self._load_engine()

    # -- loading the engine (worker) ---------------------------------------------------------
    @work(thread=True, exclusive=True, group="engine")
    def _load_engine(self) -> None:
        try:
            import engine
            from engine.registry import default_registry

            import tui.render.draw  # noqa: F401  (warm the renderer, plotext and contourpy, off the UI thread)
            import tui.render.pipeline  # noqa: F401

            functions = [(name, f.title) for name, f in engine.functions().items()]
            estimators = [(name, e.title) for name, e in engine.estimators().items()]
            schemes = [(name, s.title) for name, s in engine.schemes().items()]
            defaults = (engine.DEFAULT_ESTIMATOR, engine.DEFAULT_SCHEME)
            problems = list(default_registry().problems)
        except Exception as exc:
            self.call_from_thread(self._engine_failed, exc)
            return
        self.call_from_thread(self._engine_loaded, functions, estimators, schemes, defaults, problems)

    def _engine_failed(self, error: BaseException) -> None:
        self.status.set_busy("")
        self.status.set_message(f"the engine failed to load: {_describe(error)}")
        self.notify(f"The engine failed to load: {_describe(error)}", severity="error", timeout=30)

    def _engine_loaded(self, functions, estimators, schemes, defaults, problems) -> None:
        self.engine_ready = True
        self.functions = [name for name, _ in functions]
        self._trimesh_ids = {trimesh_id(name): name for name in self.functions}
        panel = self.query_one(ControlPanel)
        panel.populate(functions, estimators, schemes)
        estimator = self.settings.estimator or defaults[0]
        scheme = self.settings.scheme or defaults[1]
        self.settings = replace(self.settings, estimator=estimator, scheme=scheme)
        self._show_settings(self.settings)
        for problem in problems:
            self.notify(problem, title="plugin problem", severity="warning", timeout=12)
        self.request_build()

    # -- building the surface (worker) -------------------------------------------------------
    def request_build(self) -> None:
        """Rebuild the surface for ``self.settings``; any build still running is cancelled."""
        if not self.engine_ready:
            return
        self._build_generation += 1
        s = self.settings
        self.status.set_busy(f"building {s.data} / {s.function} / {s.estimator} + {s.scheme}…")
        self._build(self._build_generation, s)

    def _load_data(self, spec: str):
        from tui.render.pipeline import load_data

        with self._data_lock:
            cached = self._data_cache.get(spec)
        if cached is None:
            cached = load_data(spec, **self.read_options)
            with self._data_lock:
                self._data_cache[spec] = cached
        return cached

    @work(thread=True, exclusive=True, group="build")
    def _build(self, generation: int, settings: Settings) -> None:
        from tui.render.pipeline import build

        worker = get_current_worker()
        try:
            data = self._load_data(settings.data)
            built = build(data, settings.function, settings.estimator, settings.scheme)
        except Exception as exc:  # bad data, a plugin raising: reported, never fatal
            if not worker.is_cancelled:
                self.call_from_thread(self._build_failed, generation, settings, exc)
            return
        if not worker.is_cancelled:
            self.call_from_thread(self._build_done, generation, settings, built)

    def _build_done(self, generation: int, settings: Settings, built: Any) -> None:
        if generation != self._build_generation:
            return  # superseded by a newer request
        self.built = built
        self.good = settings
        self.status.set_busy("")
        self.status.show_build(built, self.show_timings)
        self.query_one("#function", Select).disabled = built.data.is_file
        self._refresh_axis1()
        self._refresh_axis2()

    def _build_failed(self, generation: int, settings: Settings, error: BaseException) -> None:
        if generation != self._build_generation:
            return
        self.status.set_busy("")
        message = _describe(error)
        if self.good is None:
            fallback = Settings(estimator=self.settings.estimator, scheme=self.settings.scheme)
            if settings != fallback and self.engine_ready and (settings.data, settings.function) != ("table1", "franke"):
                self.notify(f"Could not build {settings.data} / {settings.function}: {message}. "
                            "Showing table1 / franke instead.", severity="error", timeout=15)
                self.settings = replace(settings, data="table1", function="franke")
                self._show_settings(self.settings)
                self.request_build()
                return
            self.notify(f"Could not build the surface: {message}", severity="error", timeout=15)
            return
        self.notify(f"Could not build {settings.data} / {settings.function} / {settings.estimator} + "
                    f"{settings.scheme}: {message}. Kept the previous surface.", severity="error", timeout=15)
        self.settings = self.good
        self._show_settings(self.good)

    def _show_settings(self, settings: Settings) -> None:
        """Make the selects show ``settings``. The Select.Changed messages this posts change
        nothing: :meth:`_select` acts only on a value that differs from ``self.settings``.
        (Not ``prevent(Select.Changed)``: Textual keeps prevented types on the messages posted
        meanwhile, which could swallow the user's next menu choice.)"""
        panel = self.query_one(ControlPanel)
        if settings.data not in [value for _label, value in self.query_one("#data", Select)._options]:
            panel.add_data_choice(settings.data)
        for select_id, value in (("function", settings.function), ("estimator", settings.estimator),
                                 ("scheme", settings.scheme), ("data", settings.data)):
            select = self.query_one(f"#{select_id}", Select)
            if value is not None and value in [v for _label, v in select._options]:
                select.value = value

    # -- views -------------------------------------------------------------------------------
    def _refresh_axis1(self) -> None:
        if self.built is None:
            return
        if self.axis1_view is None:
            if self.axis1.view != "empty":
                self.axis1.clear()
            return
        from tui.render.pipeline import axis1_scene

        view, function = self.axis1_view
        built = self.built
        self.axis1.show(ViewRequest(view, (id(built), view, function), lambda: axis1_scene(view, built, function),
                                    meta=self.axis1_view))

    def _refresh_axis2(self) -> None:
        if self.built is None:
            return
        if self.axis2_view is None:
            if self.axis2.view != "empty":
                self.axis2.clear()
            return
        from tui.render.pipeline import axis2_scene

        view, grid, built = self.axis2_view, self.grid_size, self.built
        self.axis2.show(ViewRequest(view, (id(built), view, grid), lambda: axis2_scene(view, built, grid),
                                    meta=view))

    def show_axis1(self, view: str, function: str | None = None) -> None:
        """Draw ``triplot`` or ``trimesh`` (of ``function``) in Axis 1."""
        self.axis1_view = (view, function)
        self._refresh_axis1()

    def show_axis2(self, view: str) -> None:
        """Draw ``mesh``, ``surf`` or ``contour`` in Axis 2."""
        self.axis2_view = view
        self._refresh_axis2()

    @on(PlotPane.Failed)
    def _view_failed(self, event: PlotPane.Failed) -> None:
        self.notify(f"Could not draw {event.view} in {event.pane.label}: {_describe(event.error)}",
                    severity="error", timeout=15)
        # the pane still shows its previous picture; remember that as the axis' view
        meta = event.pane.shown_meta
        if event.pane.id == "axis1":
            self.axis1_view = meta
        else:
            self.axis2_view = meta

    # -- controls ----------------------------------------------------------------------------
    @on(Button.Pressed)
    def _button(self, event: Button.Pressed) -> None:
        button_id = event.button.id or ""
        if button_id == "triplot":
            self.action_triplot()
        elif button_id in self._trimesh_ids:
            self.show_axis1("trimesh", self._trimesh_ids[button_id])
        elif button_id in ("mesh", "surf", "contour"):
            self.show_axis2(button_id)
        elif button_id == "clear":
            self.action_clear()
        elif button_id == "open":
            self.action_open_data()

    @on(Select.Changed)
    def _select(self, event: Select.Changed) -> None:
        value = event.value
        if value is Select.NULL or value == LOADING_VALUE or event.select.id is None:
            return
        if value != event.select.value:
            return  # stale: the menu has moved on since (only its current value counts)
        field = event.select.id
        if field == "grid":
            if int(value) != self.grid_size:
                self.grid_size = int(value)
                self._refresh_axis2()
        elif field in ("function", "estimator", "scheme", "data"):
            if not self.engine_ready:
                return  # the menus' initial values (the data menu starts on table1), not a choice
            if getattr(self.settings, field) != value:
                self.settings = replace(self.settings, **{field: value})
                self.request_build()

    # -- actions (key bindings) --------------------------------------------------------------
    def action_triplot(self) -> None:
        self.show_axis1("triplot")

    def action_trimesh(self, index: int) -> None:
        if 1 <= index <= len(self.functions):
            self.show_axis1("trimesh", self.functions[index - 1])
        else:
            self.notify(f"there is no function {index}: {len(self.functions)} are registered", severity="warning")

    def action_axis2(self, view: str) -> None:
        self.show_axis2(view)

    def action_clear(self) -> None:
        self.axis1_view = None
        self.axis2_view = None
        self.axis1.clear()
        self.axis2.clear()

    def action_open_menu(self, select_id: str) -> None:
        select = self.query_one(f"#{select_id}", Select)
        if select.disabled:
            self.notify(f"The {select_id} menu is not available for a data file", severity="warning")
            return
        select.focus()
        select.action_show_overlay()

    def action_open_data(self) -> None:
        def chosen(spec: str | None) -> None:
            if spec:
                self.open_data(spec)

        self.push_screen(DataDialog(), chosen)

    def open_data(self, spec: str) -> None:
        """Switch to the data set or file ``spec``."""
        self.query_one(ControlPanel).add_data_choice(spec)
        self.settings = replace(self.settings, data=spec)
        self._show_settings(self.settings)
        self.request_build()

    def action_rotate(self, d_azimuth: float, d_elevation: float) -> None:
        self._set_camera(self.camera.rotated(d_azimuth * ROTATE_STEP, d_elevation * ROTATE_STEP))

    def action_zoom(self, direction: int) -> None:
        self._set_camera(self.camera.zoomed(ZOOM_STEP if direction > 0 else 1 / ZOOM_STEP))

    def action_reset_view(self) -> None:
        self._set_camera(Camera())

    def _set_camera(self, camera: Camera) -> None:
        self.camera = camera
        for pane in (self.axis1, self.axis2):
            pane.set_camera(camera)
        self.sub_title = f"az {camera.azimuth:g}°  el {camera.elevation:g}°  zoom {camera.zoom:.2g}"
