"""bezsurf's terminal app: the paper's MATLAB GUI (its Fig. 7) reimagined in Textual.

A control column (the pop-up menu of test functions and the push buttons triplot,
trimesh_za ... trimesh_zf, mesh, surf, contour, clear axes, plus method settings) beside two
plot axes: Axis 1 shows the triangulation (``triplot``) or the triangles lifted to a function
(``trimesh``), Axis 2 the reconstructed surface as a ``mesh``, a ``surf`` or a ``contour``.

Everything slow happens in worker threads: loading the engine (scipy) and the plugins,
reconstructing the surface, evaluating it on the grid and drawing. A newer request cancels
an older one; results only reach the widgets through ``call_from_thread``. When something
fails (bad data, a plugin raising) the app says so in a notification and keeps the last
good state on screen. Workers run on daemon threads (:mod:`tui.daemon_executor`), so ``q``
quits even while a build or a drawing never returns.

Data flow (Textual's guide: attributes down, messages up): the app's state is a handful of
reactive attributes (``settings``, ``grid_size``, ``axis1_view``, ``axis2_view``, ``camera``);
their watchers start the builds and drawings and set the widgets' own attributes (the control
panel's ``settings``, the status line's ``build``). Widgets report what the user did with their
own messages (``ControlPanel.SettingChanged``, ``ControlPanel.ViewRequested``,
``PlotPane.Failed``), handled here with ``@on(Message, "#id")``.
"""

from __future__ import annotations

import asyncio
import functools
import os
import re
import threading
from dataclasses import replace
from typing import Any

from textual import events, on, work
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.containers import Container, Horizontal
from textual.driver import Driver
from textual.reactive import reactive
from textual.screen import Screen
from textual.widgets import Footer
from textual.worker import get_current_worker

from tui.daemon_executor import DaemonThreadExecutor
from tui.main_screen import MainScreen
from tui.render.camera import Camera
from tui.widgets.controls import FILE_TRIMESH_NOTE, Choices, ControlPanel, Settings
from tui.widgets.data_dialog import DROP_NAN_LABEL, DataDialog
from tui.widgets.plot_pane import PlotPane, ViewRequest
from tui.widgets.status_line import StatusLine

ROTATE_STEP = 7.5  # degrees per arrow key press
#: narrower than this, the control column starts hidden (``h`` shows it): at 40 columns it
#: took 26, leaving the two axes 14 (every control has its key, and the keys panel ``?``
#: lists them)
CONTROLS_MIN_WIDTH = 60

#: Axis 1's view: ``(view, function)``, the function only for trimesh; ``None``: empty
Axis1View = tuple[str, str | None] | None


def _file_version(spec: str) -> tuple[int, int, int] | None:
    """What changes when the data file ``spec`` is rewritten; None when it is no file."""
    try:
        st = os.stat(spec)
    except (OSError, ValueError):
        return None
    return st.st_ino, st.st_size, st.st_mtime_ns


def _printable(text: str) -> str:
    """``text`` with control and bidi characters escaped (:func:`engine.guard.printable`)."""
    if text.isprintable():
        return text
    try:
        from engine.guard import printable
    except Exception:  # the engine failed to load (that is what the message says): escape alike
        return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)
    return printable(text)


def _describe(error: BaseException) -> str:
    """One line about ``error``: its own words for the errors that are sentences for the user
    (bad data, a file, a plugin named with what it did), with its type for anything else."""
    try:
        from engine.guard import PluginError
    except Exception:  # the engine failed to load: that is the error described
        PluginError = ()  # type: ignore[assignment,misc]
    text = str(error) or type(error).__name__
    if isinstance(error, (ValueError, OSError, PluginError)):
        return text
    return f"{type(error).__name__}: {text}"


#: the data readers' advice for rows with NaN, for the command line ("pass --drop-nan
#: (drop_nan=True)"): in the app there is nothing to pass, the open dialog has a box for it
_DROP_NAN_ADVICE = re.compile(r"pass --drop-nan(?: \(drop_nan=True\))?")


def _in_app_words(message: str) -> str:
    """A message written for the command line, with its advice said the app's way.

    >>> _in_app_words("a.csv: 1 line with NaN (line 4); fix them, or pass --drop-nan (drop_nan=True) to leave those rows out")
    'a.csv: 1 line with NaN (line 4); fix them, or open the file again (o) with “leave out rows with NaN or missing values” ticked to leave those rows out'
    """
    return _DROP_NAN_ADVICE.sub(f"open the file again (o) with “{DROP_NAN_LABEL}” ticked", message)


def _build_name(settings: Settings, method: bool = True) -> str:
    """What a build is of, for its messages: ``halton:500 / franke / auto + bezier-c1``; a
    data file is built from its own z, so no test function is named (the menu's stays
    selected, for the next generated set: naming it said the file was sampled from it)."""
    try:
        from engine.datasets import is_generated

        generated = is_generated(settings.data)
    except Exception:  # the engine failed to load: name everything
        generated = True
    parts = [settings.data] + ([settings.function] if generated else [])
    if method:
        parts.append(f"{settings.estimator} + {settings.scheme}")
    return " / ".join(parts)


def _while_open(callback):
    """A worker's result, run on the UI thread (``call_from_thread``) only while the app's widgets
    are there: one that arrives as the app closes (``q``, or a browser page closed while the app
    starts) finds them being removed and has nowhere to go (it raised ``NoMatches`` and the app
    ended with status 1)."""

    @functools.wraps(callback)
    def deliver(self: "BezsurfApp", *args: Any) -> None:
        if self.query_one_optional("#status", StatusLine) is None:
            return
        callback(self, *args)

    return deliver


class BezsurfApp(App):
    """The bezsurf terminal app. ``BezsurfApp(data=..., function=...).run()``.

    State lives in reactive attributes; their watchers start the work that follows from a
    change: :attr:`settings` (what the surface is built from) rebuilds it, :attr:`grid_size`
    and the two axes' views redraw a pane, :attr:`camera` turns the 3-D views.
    """

    CSS_PATH = "app.tcss"
    TITLE = "bezsurf"
    HORIZONTAL_BREAKPOINTS = [(0, "-narrow"), (110, "-wide")]
    #: the arrow keys turn the 3-D views from the start (focused as the screen is composed,
    #: not moved there later: each focus change rebuilds the footer)
    AUTO_FOCUS = "#axis2"

    #: The footer shows the keys no control shows (turning the 3-D views, quitting), so it
    #: fits at 80 columns; every control names its own key in its label ("mesh  [m]"), and
    #: Textual's keys panel (``?``) lists them all.
    BINDINGS = [
        Binding("t", "triplot", "triplot", show=False, id="triplot", tooltip="Axis 1: the Delaunay triangulation"),
        Binding("1", "trimesh(1)", "trimesh", key_display="1-9", show=False, id="trimesh",
                tooltip="Axis 1: triangles lifted to function 1-9 of the list (a data file: to its z)"),
        *[Binding(str(k), f"trimesh({k})", f"trimesh {k}", show=False, id=f"trimesh-{k}",
                  tooltip=f"Axis 1: triangles lifted to function {k} of the list") for k in range(2, 10)],
        Binding("m", "axis2('mesh')", "mesh", show=False, id="mesh", tooltip="Axis 2: wireframe of the surface"),
        Binding("s", "axis2('surf')", "surf", show=False, id="surf", tooltip="Axis 2: surface coloured by height and lit"),
        Binding("c", "axis2('contour')", "contour", show=False, id="contour", tooltip="Axis 2: contour lines"),
        Binding("x", "clear", "clear", show=False, id="clear", tooltip="Erase both axes"),
        Binding("f", "open_menu('function')", "function", show=False, id="function", tooltip="Choose the test function"),
        Binding("d", "open_menu('data')", "data", show=False, id="data", tooltip="Choose the data set"),
        Binding("o", "open_data", "open", show=False, id="open", tooltip="Open a data file or type a data spec"),
        Binding("e", "open_menu('estimator')", "estimator", show=False, id="estimator",
                tooltip="Choose the derivative estimator"),
        Binding("p", "open_menu('scheme')", "scheme", show=False, id="scheme", tooltip="Choose the patch scheme"),
        Binding("g", "open_menu('grid')", "grid", show=False, id="grid", tooltip="Choose the grid resolution"),
        Binding("left", "rotate(-1, 0)", "rotate", key_display="←↑↓→", id="rotate-left",
                tooltip="Rotate the 3-D views"),
        Binding("right", "rotate(1, 0)", "rotate", show=False, id="rotate-right", tooltip="Rotate the 3-D views"),
        Binding("up", "rotate(0, 1)", "rotate", show=False, id="rotate-up", tooltip="Rotate the 3-D views"),
        Binding("down", "rotate(0, -1)", "rotate", show=False, id="rotate-down", tooltip="Rotate the 3-D views"),
        Binding("plus,equals_sign", "zoom(1)", "zoom", key_display="+/-", id="zoom-in", tooltip="Zoom the 3-D views"),
        Binding("minus", "zoom(-1)", "zoom out", show=False, id="zoom-out", tooltip="Zoom the 3-D views out"),
        Binding("l", "lighting", "light", id="lighting", tooltip="Light surf with a headlight, or not"),
        Binding("a", "aspect", "aspect", id="aspect", tooltip="Keep the 3-D box's proportions, or fill the pane"),
        Binding("r", "reset_view", "reset", id="reset-view", tooltip="Back to MATLAB's view: az -37.5°, el 30°"),
        Binding("h", "toggle_controls", "controls", show=False, id="toggle-controls",
                tooltip="Hide the control column, giving its width to the axes (every control has a key), or show it"),
        Binding("question_mark", "keys", "keys", key_display="?", id="keys",
                tooltip="Show or hide every key (Textual's keys panel)"),
        Binding("q", "quit", "quit", id="quit", tooltip="Leave bezsurf (even while a build runs)"),
        # Ctrl+C quits too (Textual only hints at Ctrl+Q); with text selected it copies: the
        # screens' binding, which says so in the keys panel (tui.main_screen.COPY_OR_QUIT)
        Binding("ctrl+c", "quit", "quit", show=False, id="quit-ctrl-c", tooltip="Leave bezsurf"),
    ]

    #: what the surface is built from; a change rebuilds it (unless it is the built one)
    settings: reactive[Settings] = reactive(Settings, init=False)
    #: the engine and plugins have loaded (the first build starts then)
    engine_ready: reactive[bool] = reactive(False, init=False)
    #: grid nodes per axis for mesh, surf and contour (None: as many as the pane shows)
    grid_size: reactive[int | None] = reactive(None, init=False)
    #: what Axis 1 and Axis 2 show
    axis1_view: reactive[Axis1View] = reactive(("triplot", None), init=False)
    axis2_view: reactive[str | None] = reactive("surf", init=False)
    #: the viewpoint of the 3-D views (both axes)
    camera: reactive[Camera] = reactive(Camera, init=False)
    #: the control column is shown (``h`` toggles it); None: as the width says
    #: (:data:`CONTROLS_MIN_WIDTH`)
    controls_shown: reactive[bool | None] = reactive(None, init=False)

    def __init__(
        self,
        data: str = "table1",
        function: str = "franke",
        estimator: str | None = None,
        scheme: str | None = None,
        grid: int | None = None,
        *,
        columns: str | None = None,
        drop_nan: bool = False,
        duplicates: str = "raise",
        show_timings: bool = True,
        axis1: str | None = "triplot",
        axis2: str | None = "surf",
        data_set: Any = None,
    ) -> None:
        """``show_timings=False`` shows no build time (deterministic snapshots); ``axis1`` /
        ``axis2`` are the views drawn once the first surface is built (None: empty);
        ``columns`` and ``drop_nan`` say how to read data files (``--columns``, ``--drop-nan``),
        ``duplicates`` what a build does with their repeated sites of different z (``--duplicates``);
        ``grid=None`` fits axis 2's grid to the pane (:func:`tui.render.views.auto_grid`);
        ``data_set`` is ``data`` already read (a :class:`tui.render.pipeline.DataSet`, as
        ``bezsurf tui --data FILE`` reads it before the app opens)."""
        super().__init__()
        self.read_options = {"columns": columns, "drop_nan": drop_nan, "duplicates": duplicates}
        self.set_reactive(BezsurfApp.settings, Settings(data, function, estimator, scheme))
        self.set_reactive(BezsurfApp.grid_size, None if grid is None else int(grid))
        self.set_reactive(BezsurfApp.axis1_view, (axis1, None) if axis1 else None)
        self.set_reactive(BezsurfApp.axis2_view, axis2)
        self.good: Settings | None = None  # the settings of self.built
        self.built: Any = None  # tui.render.pipeline.Build
        self.show_timings = show_timings
        self.functions: list[str] = []
        self._build_generation = 0
        self._pending_trimesh: int | None = None  # a trimesh key pressed before the functions were known
        self._data_cache: dict[str, Any] = {}
        self._data_lock = threading.Lock()
        if data_set is not None:
            self._data_cache[data] = (self._data_version(data), data_set)

    # -- Textual's machinery ------------------------------------------------------------------
    def notify(self, message: str, *, title: str = "", severity: Any = "information", timeout: float | None = None,
               markup: bool = False) -> None:
        """Textual's notification, as plain text with control characters escaped: messages
        quote file names, data specs and plugins' words, which are neither markup nor codes."""
        super().notify(_printable(message), title=_printable(title), severity=severity, timeout=timeout,
                       markup=markup)

    def get_default_screen(self) -> Screen:
        return MainScreen(id="_default")  # no resize loop on exiting while starting (its docstring)

    def get_driver_class(self) -> type[Driver]:
        driver = super().get_driver_class()
        if driver.__module__ == "textual.drivers.web_driver" and driver.__name__ == "WebDriver":
            # textual-serve's driver (``bezsurf serve``): the app takes the page's latest size and
            # quits when the server is gone (:mod:`tui.web_driver`)
            from tui.web_driver import AppWebDriver

            return AppWebDriver
        return driver

    # -- layout ------------------------------------------------------------------------------
    def compose(self) -> ComposeResult:
        with Horizontal(id="main"):
            yield ControlPanel(self.settings, self.grid_size, id="controls")
            with Container(id="axes"):
                yield PlotPane("Axis 1", id="axis1")
                yield PlotPane("Axis 2", id="axis2")
        yield StatusLine(show_timings=self.show_timings, id="status")
        yield Footer()

    @property
    def controls(self) -> ControlPanel:
        return self.query_one("#controls", ControlPanel)

    @property
    def axis1(self) -> PlotPane:
        return self.query_one("#axis1", PlotPane)

    @property
    def axis2(self) -> PlotPane:
        return self.query_one("#axis2", PlotPane)

    @property
    def status(self) -> StatusLine:
        return self.query_one("#status", StatusLine)

    def on_load(self) -> None:
        # Workers run on daemon threads that quitting does not wait for: a build stuck in a
        # plugin or a reader must not keep bezsurf running after ``q``.
        asyncio.get_running_loop().set_default_executor(DaemonThreadExecutor())

    def on_mount(self) -> None:
        self.status.busy = "loading the engine and plugins…"
        self._show_controls()
        self._load_engine()

    def on_resize(self, event: events.Resize) -> None:
        self._show_controls(event.size.width)  # (the app's own size may still be the old one)

    def watch_controls_shown(self) -> None:
        self._show_controls()

    def _show_controls(self, width: int | None = None) -> None:
        """Show or hide the control column (:attr:`controls_shown`, else by ``width``, the
        app's); a hidden column's focus goes to Axis 2, so the keys keep doing what the footer
        says."""
        controls = self.query_one_optional("#controls", ControlPanel)
        if controls is None:
            return
        width = self.size.width if width is None else width
        shown = self.controls_shown if self.controls_shown is not None else width >= CONTROLS_MIN_WIDTH
        if controls.display == shown:
            return
        controls.display = shown
        focused = self.focused
        if not shown and focused is not None and controls in focused.ancestors_with_self:
            self.axis2.focus()

    # -- loading the engine (worker) ---------------------------------------------------------
    @work(thread=True, exclusive=True, group="engine")
    def _load_engine(self) -> None:
        try:
            import engine
            from engine.registry import default_registry

            import tui.render.draw  # noqa: F401  (warm the renderer, plotext and contourpy, off the UI thread)
            import tui.render.pipeline  # noqa: F401

            choices = Choices(
                functions=[(name, f.title) for name, f in engine.functions().items()],
                estimators=[(name, e.title) for name, e in engine.estimators().items()],
                schemes=[(name, s.title) for name, s in engine.schemes().items()],
            )
            defaults = (engine.DEFAULT_ESTIMATOR, engine.DEFAULT_SCHEME)
            problems = list(default_registry().problems)
        except Exception as exc:
            self.call_from_thread(self._engine_failed, exc)
            return
        self.call_from_thread(self._engine_loaded, choices, defaults, problems)

    @_while_open
    def _engine_failed(self, error: BaseException) -> None:
        self.status.busy = ""
        self.status.message = f"the engine failed to load: {_describe(error)}"
        self.notify(f"The engine failed to load: {_describe(error)}", severity="error", timeout=30)

    @_while_open
    def _engine_loaded(self, choices: Choices, defaults: tuple[str, str], problems: list[str]) -> None:
        self.functions = [name for name, _ in choices.functions]
        self.controls.choices = choices
        estimator, scheme = self.settings.estimator or defaults[0], self.settings.scheme or defaults[1]
        self.settings = replace(self.settings, estimator=estimator, scheme=scheme)
        for problem in problems:
            self.notify(problem, title="plugin problem", severity="warning", timeout=12)
        if self._pending_trimesh is not None:  # a trimesh key pressed while loading
            index, self._pending_trimesh = self._pending_trimesh, None
            self.action_trimesh(index)
        self.engine_ready = True

    # -- building the surface (worker) -------------------------------------------------------
    def watch_engine_ready(self, ready: bool) -> None:
        if ready:
            self.request_build()

    def watch_settings(self, settings: Settings) -> None:
        self.controls.settings = settings
        if settings == self.good:  # back to what is built (a failed build reverted): nothing to do
            self._build_generation += 1  # drop any build still running for other settings
            self.status.busy = ""
        else:
            self.request_build()

    def request_build(self) -> None:
        """Rebuild the surface for ``self.settings``; any build still running is cancelled."""
        if not self.engine_ready:
            return
        self._build_generation += 1
        s = self.settings
        self.status.busy = _printable(f"building {_build_name(s)}…")
        self._build(self._build_generation, s)

    def _data_version(self, spec: str) -> tuple:
        """What a cached reading of ``spec`` must match: a file rewritten since it was read is
        read again (never its old contents under its name), and so is one read with other
        options (its NaN rows left out, or not)."""
        return _file_version(spec), tuple(sorted(self.read_options.items()))

    def _load_data(self, spec: str):
        from tui.render.pipeline import load_data

        version = self._data_version(spec)
        with self._data_lock:
            cached = self._data_cache.get(spec)
        if cached is None or cached[0] != version:
            # read again (other options): still under the name it was given (a pipe's, not its copy's)
            name = cached[1].name if cached is not None else None
            cached = (version, load_data(spec, **self.read_options, name=name))
            with self._data_lock:
                self._data_cache[spec] = cached
        return cached[1]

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

    @_while_open
    def _build_done(self, generation: int, settings: Settings, built: Any) -> None:
        if generation != self._build_generation:
            return  # superseded by a newer request
        self.built = built
        self.good = settings
        self.status.busy = ""
        self.status.build = built
        self.controls.file_data = built.data.is_file
        if built.data.is_file and self.axis1_view is not None and self.axis1_view[1] is not None:
            # a test function's trimesh becomes the file's own z (see action_trimesh)
            self.set_reactive(BezsurfApp.axis1_view, ("trimesh", None))
        self._refresh_axis1()
        self._refresh_axis2()

    @_while_open
    def _build_failed(self, generation: int, settings: Settings, error: BaseException) -> None:
        if generation != self._build_generation:
            return
        self.status.busy = ""
        self.call_after_refresh(self.controls.forget_data, settings.data)  # once the menus show the kept settings
        message = _in_app_words(_describe(error))
        if self.good is None:
            if (settings.data, settings.function) != ("table1", "franke"):
                self.notify(f"Could not build {_build_name(settings, method=False)}: {message}. "
                            "Showing table1 / franke instead.", severity="error", timeout=15)
                self.settings = replace(settings, data="table1", function="franke")
                return
            self.notify(f"Could not build the surface: {message}", severity="error", timeout=15)
            return
        self.notify(f"Could not build {_build_name(settings)}: {message}. Kept the previous surface.",
                    severity="error", timeout=15)
        self.settings = self.good

    # -- views -------------------------------------------------------------------------------
    def watch_axis1_view(self) -> None:
        self._refresh_axis1()

    def watch_axis2_view(self) -> None:
        self._refresh_axis2()

    def watch_grid_size(self, grid: int | None) -> None:
        self.controls.grid = grid
        self._refresh_axis2()

    def watch_camera(self, camera: Camera) -> None:
        # each 3-D pane says where it is seen from in its bottom border (the app has no header
        # to show a sub_title in): tui.widgets.plot_pane.camera_label
        for pane in (self.axis1, self.axis2):
            pane.set_camera(camera)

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

    @on(PlotPane.Failed)
    def _view_failed(self, event: PlotPane.Failed) -> None:
        self.notify(f"Could not draw {event.view} in {event.pane.label}: {_describe(event.error)}",
                    severity="error", timeout=15)

    # The pane still shows its previous picture: that is the axis' view again (set without
    # the watcher, which would ask the pane for what it already shows).
    @on(PlotPane.Failed, "#axis1")
    def _axis1_failed(self, event: PlotPane.Failed) -> None:
        self.set_reactive(BezsurfApp.axis1_view, event.pane.shown_meta)

    @on(PlotPane.Failed, "#axis2")
    def _axis2_failed(self, event: PlotPane.Failed) -> None:
        self.set_reactive(BezsurfApp.axis2_view, event.pane.shown_meta)

    # -- messages from the control panel -----------------------------------------------------
    @on(ControlPanel.ViewRequested, ".axis1")
    def _axis1_requested(self, event: ControlPanel.ViewRequested) -> None:
        self.axis1_view = (event.view, event.function)

    @on(ControlPanel.ViewRequested, ".axis2")
    def _axis2_requested(self, event: ControlPanel.ViewRequested) -> None:
        self.axis2_view = event.view

    @on(ControlPanel.ViewRequested, "#clear")
    def _clear_requested(self) -> None:
        self.action_clear()

    @on(ControlPanel.OpenRequested)
    def _open_requested(self) -> None:
        self.action_open_data()

    @on(ControlPanel.SettingChanged, "#grid")
    def _grid_chosen(self, event: ControlPanel.SettingChanged) -> None:
        self.grid_size = None if event.value is None else int(event.value)

    @on(ControlPanel.SettingChanged, ".setting")
    def _setting_chosen(self, event: ControlPanel.SettingChanged) -> None:
        self.settings = replace(self.settings, **{event.setting: event.value})

    # -- actions (key bindings) --------------------------------------------------------------
    def action_triplot(self) -> None:
        self.axis1_view = ("triplot", None)

    def action_trimesh(self, index: int) -> None:
        if self.built is not None and self.built.data.is_file:
            # the test functions live on [0, 1]^2 and are sampled at generated sites: at a
            # file's coordinates they mean nothing, so a file's trimesh is of its own z
            if index == 1:
                self.axis1_view = ("trimesh", None)
            else:
                self.notify(f"{FILE_TRIMESH_NOTE} Press 1 for the trimesh of {self.built.data.label}'s z.",
                            severity="warning")
            return
        if not self.engine_ready and not self.functions:
            # the menu's functions are not known yet: the key is kept, not refused as "there is
            # no function 2: 0 are registered" (pressed during the first second)
            self._pending_trimesh = index
            return
        if 1 <= index <= len(self.functions):
            self.axis1_view = ("trimesh", self.functions[index - 1])
        else:
            self.notify(f"there is no function {index}: {len(self.functions)} are registered", severity="warning")

    def action_axis2(self, view: str) -> None:
        self.axis2_view = view

    def action_clear(self) -> None:
        self.axis1_view = None
        self.axis2_view = None

    def action_open_menu(self, setting: str) -> None:
        if not self.controls.display:
            # the menus live in the column: shown, then opened once it is laid out
            self.controls_shown = True
            self.call_after_refresh(self.action_open_menu, setting)
            return
        if not self.controls.open_menu(setting):
            self.notify(f"The {setting} menu is not available for a data file", severity="warning")

    def action_toggle_controls(self) -> None:
        self.controls_shown = not self.controls.display

    def action_open_data(self) -> None:
        dialog = DataDialog(drop_nan=self.read_options["drop_nan"])

        def chosen(spec: str | None) -> None:
            if spec:
                self.open_data(spec, drop_nan=dialog.drop_nan)

        self.push_screen(dialog, chosen)

    def open_data(self, spec: str, drop_nan: bool | None = None) -> None:
        """Switch to the data set or file ``spec`` (the one shown: read it again, it may have
        changed); ``drop_nan`` (the open dialog's box, ``--drop-nan``) leaves out a file's rows
        with NaN or missing values, from now on (None: as before)."""
        if drop_nan is not None:
            self.read_options["drop_nan"] = bool(drop_nan)
        if spec == self.settings.data:
            self.request_build()
        else:
            self.settings = replace(self.settings, data=spec)

    def action_rotate(self, d_azimuth: float, d_elevation: float) -> None:
        self.camera = self.camera.rotated(d_azimuth * ROTATE_STEP, d_elevation * ROTATE_STEP)

    def action_zoom(self, direction: int) -> None:
        self.camera = self.camera.zoom_stepped(direction)

    def action_lighting(self) -> None:
        self.camera = self.camera.with_lighting()

    def action_aspect(self) -> None:
        self.camera = self.camera.with_aspect_kept()

    def action_keys(self) -> None:
        if self.screen.query("HelpPanel"):
            self.action_hide_help_panel()
        else:
            self.action_show_help_panel()

    def action_reset_view(self) -> None:
        self.camera = Camera(keep_aspect=self.camera.keep_aspect, lighting=self.camera.lighting)
