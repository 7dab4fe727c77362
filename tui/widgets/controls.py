"""The control column: the paper's pop-up menu and push buttons, plus the method settings.

Attributes down, messages up (Textual's data-flow guide): the app sets :attr:`ControlPanel.settings`,
:attr:`~ControlPanel.grid`, :attr:`~ControlPanel.choices` and :attr:`~ControlPanel.file_data`,
and the panel shows them; what the user does comes back as the panel's own messages,
:class:`ControlPanel.SettingChanged`, :class:`ControlPanel.ViewRequested` and
:class:`ControlPanel.OpenRequested`, whose ``control`` is the widget that was used, so the app
handles them with ``@on(ControlPanel.SettingChanged, "#grid")`` and the like.

Ids (for key bindings, ``@on`` selectors and tests): ``#function`` (the pop-up menu),
``#triplot``, ``#trimesh-<function>`` (one per registered function, like the paper's
``trimesh_za`` ... ``trimesh_zf``; for a data file ``#trimesh-data`` instead, of its own z),
``#mesh``, ``#surf``, ``#contour``, ``#clear``, the selects
``#data``, ``#estimator``, ``#scheme``, ``#grid`` and the button ``#open`` for a data file.
Buttons for Axis 1 carry the class ``axis1``, those for Axis 2 ``axis2``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

from textual import on
from textual.app import ComposeResult
from textual.containers import Grid, VerticalScroll
from textual.content import Content
from textual.message import Message
from textual.reactive import reactive
from textual.widgets import Button, Label, Select

#: data sets offered in the menu (any other spec or a file path: the "open" dialog)
DATA_CHOICES = ("table1", "halton:100", "halton:1000", "halton:10000", "uniform:100", "uniform:1000")
#: grid resolutions (nodes per axis) for mesh, surf and contour
GRID_CHOICES = (17, 25, 33, 49, 65, 97)
#: the grid menu's first entry: the grid follows the pane (the app's ``grid_size`` is None);
#: a string because the menu skips None values (and Select has its own blank)
GRID_FIT = "fit"
#: the one option of a menu until the engine has loaded
LOADING_VALUE = "__loading__"
LOADING = [("loading…", LOADING_VALUE)]
#: why a data file's trimesh has one button, not one per test function
FILE_TRIMESH_NOTE = "Test functions apply to generated sites; a file has its own z."
#: the settings a surface is built from, in the order of the menus
BUILD_SETTINGS = ("function", "data", "estimator", "scheme")


@dataclass(frozen=True)
class Settings:
    """What the surface is built from (``None``: the engine's default, filled in once loaded)."""

    data: str = "table1"
    function: str = "franke"
    estimator: str | None = None
    scheme: str | None = None


@dataclass(frozen=True)
class Choices:
    """What the engine offers: ``(name, label)`` pairs of functions, estimators and schemes."""

    functions: Sequence[tuple[str, str]] = ()
    estimators: Sequence[tuple[str, str]] = ()
    schemes: Sequence[tuple[str, str]] = ()


def trimesh_id(function: str) -> str:
    """The button id for a function's trimesh (``trimesh-franke``); CSS-safe characters only."""
    safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in function)
    return f"trimesh-{safe}"


class ViewButton(Button):
    """A push button that asks for one view (``view=None``: clear both axes)."""

    def __init__(self, label: str | Content, view: str | None, function: str | None = None, **kwargs: Any) -> None:
        super().__init__(label, compact=True, **kwargs)
        self.view = view
        self.function = function


class ControlPanel(VerticalScroll):
    """Labelled selects and buttons showing the app's settings and posting what the user picks."""

    #: the settings shown in the menus (set by the app)
    settings: reactive[Settings] = reactive(Settings, init=False)
    #: the grid resolution shown in the grid menu (set by the app; None: it follows the pane)
    grid: reactive[int | None] = reactive(None, init=False)
    #: the engine's functions, estimators and schemes (set by the app once the engine loaded)
    choices: reactive[Choices | None] = reactive(None, init=False)
    #: the surface comes from a file's z: the function menu does not apply
    file_data: reactive[bool] = reactive(False, init=False)

    @dataclass
    class SettingChanged(Message):
        """The user picked ``value`` for ``setting`` (one of :data:`BUILD_SETTINGS` or ``grid``,
        whose value is None for "fit the pane")."""

        select: Select
        setting: str
        value: Any

        @property
        def control(self) -> Select:
            return self.select

    @dataclass
    class ViewRequested(Message):
        """A push button asked for ``view`` (of ``function`` for trimesh; ``None``: clear)."""

        button: ViewButton
        view: str | None
        function: str | None = None

        @property
        def control(self) -> ViewButton:
            return self.button

    @dataclass
    class OpenRequested(Message):
        """The user asked to open a data file or type a data spec."""

        button: Button

        @property
        def control(self) -> Button:
            return self.button

    def __init__(self, settings: Settings = Settings(), grid: int | None = None, *, id: str | None = None) -> None:
        super().__init__(id=id)
        grid = None if grid is None else int(grid)
        self.set_reactive(ControlPanel.settings, settings)
        self.set_reactive(ControlPanel.grid, grid)
        self._data_choices = list(DATA_CHOICES)
        if settings.data not in self._data_choices:
            self._data_choices.append(settings.data)
        self._grid_choices: list[Any] = [GRID_FIT, *sorted(set(GRID_CHOICES) | ({grid} if grid else set()))]
        # The values this panel last put into each menu itself: a Select.Changed carrying one of
        # them is the echo of the app's state, not the user's choice, so it posts nothing.
        self._shown: dict[str, Any] = {"data": settings.data, "grid": _grid_value(grid)}
        self._values: dict[str, list[Any]] = {"data": list(self._data_choices), "grid": list(self._grid_choices)}

    def compose(self) -> ComposeResult:
        yield Label("Function  \\[f]", classes="control-label")
        yield Select(LOADING, id="function", allow_blank=False, compact=True, classes="setting",
                     tooltip="Test function sampled at the sites and reconstructed (the pop-up menu)")
        yield Label("Axis 1", classes="section")
        yield ViewButton("triplot  \\[t]", "triplot", id="triplot", classes="axis1",
                         tooltip="2-D Delaunay triangulation with its sites")
        yield Label("trimesh  \\[1-9]", classes="control-label", id="trimesh-label")
        yield Grid(id="trimesh-buttons")
        # a data file brings its own z: the test functions (defined on [0, 1]^2 and sampled at
        # generated sites) mean nothing at its coordinates, so its trimesh is of z alone
        yield ViewButton("z from file  \\[1]", "trimesh", None, id="trimesh-data", classes="axis1",
                         tooltip="trimesh: the triangulation lifted to the file's z")
        yield Label(FILE_TRIMESH_NOTE, id="trimesh-note")
        yield Label("Axis 2", classes="section")
        yield ViewButton("mesh  \\[m]", "mesh", id="mesh", classes="axis2",
                         tooltip="Wireframe of the reconstructed surface on the grid")
        yield ViewButton("surf  \\[s]", "surf", id="surf", classes="axis2",
                         tooltip="Surface coloured by height and lit (l), hidden parts removed")
        yield ViewButton("contour  \\[c]", "contour", id="contour", classes="axis2",
                         tooltip="Contour lines at labelled levels")
        yield ViewButton("clear axes  \\[x]", None, id="clear", variant="warning", tooltip="Erase both axes")
        yield Label("Data set  \\[d]", classes="control-label")
        yield Select([(Content(_short(c)), c) for c in self._data_choices], id="data", value=self.settings.data,
                     allow_blank=False, compact=True, classes="setting",
                     tooltip="Sites: the paper's Table 1, Halton or uniform points, or a file")
        yield Button("open file…  \\[o]", id="open", compact=True,
                     tooltip="Read scattered (x, y, z) points from a file, or type a data spec")
        yield Label("Estimator  \\[e]", classes="control-label")
        yield Select(LOADING, id="estimator", allow_blank=False, compact=True, classes="setting",
                     tooltip="How gradients at the sites are estimated")
        yield Label("Scheme  \\[p]", classes="control-label")
        yield Select(LOADING, id="scheme", allow_blank=False, compact=True, classes="setting",
                     tooltip="Which triangular patches fill the triangles")
        yield Label("Grid  \\[g]", classes="control-label")
        yield Select([(_grid_label(n), n) for n in self._grid_choices], id="grid", value=_grid_value(self.grid),
                     allow_blank=False, compact=True, tooltip="Grid nodes per axis for mesh, surf and contour")

    # -- attributes down ----------------------------------------------------------------------
    def watch_choices(self, choices: Choices | None) -> None:
        if choices is None:
            return
        for setting, pairs in (("function", choices.functions), ("estimator", choices.estimators),
                               ("scheme", choices.schemes)):
            self._set_options(setting, [(Content(label), name) for name, label in pairs])
        buttons = [
            ViewButton(Content(f"{k} {name}" if k <= 9 else name), "trimesh", name, id=trimesh_id(name),
                       classes="axis1 trimesh", tooltip=f"trimesh: the triangulation lifted to z = {name}(x, y)")
            for k, (name, _label) in enumerate(choices.functions, start=1)
        ]
        grid = self.query_one("#trimesh-buttons", Grid)
        grid.remove_children()
        grid.mount_all(buttons)
        self.watch_settings(self.settings)

    def watch_settings(self, settings: Settings) -> None:
        if settings.data not in self._data_choices:
            self._data_choices.append(settings.data)
            self._set_options("data", [(Content(_short(c)), c) for c in self._data_choices])
        for setting in BUILD_SETTINGS:
            self._show(setting, getattr(settings, setting))

    def watch_grid(self, grid: int | None) -> None:
        self._show("grid", _grid_value(grid))

    def watch_file_data(self, file_data: bool) -> None:
        self.query_one("#function", Select).disabled = file_data
        self.query_one("#trimesh-buttons", Grid).display = not file_data
        self.query_one("#trimesh-data", ViewButton).display = file_data
        self.query_one("#trimesh-note", Label).display = file_data
        self.query_one("#trimesh-label", Label).update("trimesh  \\[1]" if file_data else "trimesh  \\[1-9]")

    def forget_data(self, spec: str) -> None:
        """Take ``spec`` out of the data menu (it could not be read), unless it is one of the
        menu's own data sets or the one shown."""
        if spec in self._data_choices and spec not in DATA_CHOICES and spec != self.settings.data:
            self._data_choices.remove(spec)
            self._set_options("data", [(Content(_short(c)), c) for c in self._data_choices])

    def values(self, setting: str) -> list[Any]:
        """The values the ``setting`` menu offers (its options' values, in order)."""
        return list(self._values.get(setting, []))

    def open_menu(self, setting: str) -> bool:
        """Open the ``setting`` menu from the keyboard; False when it is disabled."""
        select = self.query_one(f"#{setting}", Select)
        if select.disabled:
            return False
        select.focus()
        select.action_show_overlay()
        return True

    def _set_options(self, setting: str, options: list[tuple[Content, Any]]) -> None:
        select = self.query_one(f"#{setting}", Select)
        self._values[setting] = [value for _label, value in options]
        keep = select.value
        select.set_options(options)  # selects the first option, posting Select.Changed
        self._shown[setting] = select.value
        self._show(setting, keep)

    def _show(self, setting: str, value: Any) -> None:
        if value is None or value not in self._values.get(setting, ()):
            return
        self._shown[setting] = value
        self.query_one(f"#{setting}", Select).value = value

    # -- messages up --------------------------------------------------------------------------
    @on(Select.Changed, ".setting, #grid")
    def _picked(self, event: Select.Changed) -> None:
        event.stop()
        select, value = event.select, event.value
        if select.id is None or value is Select.NULL or value == LOADING_VALUE:
            return
        if value != select.value or value == self._shown.get(select.id):
            return  # stale (the menu has moved on since), or the echo of a value set above
        self._shown[select.id] = value
        if select.id == "grid" and value == GRID_FIT:
            value = None
        self.post_message(self.SettingChanged(select, select.id, value))

    @on(Button.Pressed, "ViewButton")
    def _view_pressed(self, event: Button.Pressed) -> None:
        event.stop()
        button = event.button
        assert isinstance(button, ViewButton)
        self.post_message(self.ViewRequested(button, button.view, button.function))

    @on(Button.Pressed, "#open")
    def _open_pressed(self, event: Button.Pressed) -> None:
        event.stop()
        self.post_message(self.OpenRequested(event.button))


def _grid_value(grid: int | None) -> Any:
    """The grid menu's value for the app's grid size (None: follow the pane)."""
    return GRID_FIT if grid is None else int(grid)


def _grid_label(value: Any) -> str:
    return "fit the pane" if value == GRID_FIT else f"{value} x {value}"


def _short(spec: str, width: int = 22) -> str:
    if not spec.isprintable():  # a file name's control characters, escaped (no engine import otherwise)
        from engine.guard import printable

        spec = printable(spec)
    return spec if len(spec) <= width else "…" + spec[-(width - 1):]
