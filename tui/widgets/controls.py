"""The control column: the paper's pop-up menu and push buttons, plus the method settings.

Ids (used by key bindings and tests): ``#function`` (the pop-up menu), ``#triplot``,
``#trimesh-<function>`` (one per registered function, like the paper's ``trimesh_za`` ...
``trimesh_zf``), ``#mesh``, ``#surf``, ``#contour``, ``#clear``, and the selects ``#data``,
``#estimator``, ``#scheme``, ``#grid`` with the button ``#open`` for a data file.
"""

from __future__ import annotations

from typing import Iterable, Sequence

from textual.app import ComposeResult
from textual.containers import Grid, VerticalScroll
from textual.content import Content
from textual.widgets import Button, Label, Select

#: data sets offered in the menu (any other spec or a file path: the "open" dialog)
DATA_CHOICES = ("table1", "halton:100", "halton:1000", "halton:10000", "uniform:100", "uniform:1000")
#: grid resolutions (nodes per axis) for mesh, surf and contour
GRID_CHOICES = (17, 25, 33, 49, 65, 97)
#: the one option of a menu until the engine has loaded
LOADING_VALUE = "__loading__"
LOADING = [("loading…", LOADING_VALUE)]


def trimesh_id(function: str) -> str:
    """The button id for a function's trimesh (``trimesh-franke``); CSS-safe characters only."""
    safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in function)
    return f"trimesh-{safe}"


class ControlPanel(VerticalScroll):
    """Labelled selects and buttons; :meth:`populate` fills in the engine's names once loaded."""

    def __init__(self, *, id: str | None = None) -> None:
        super().__init__(id=id)
        self.functions: list[str] = []

    def compose(self) -> ComposeResult:
        yield Label("Function  \\[f]", classes="control-label")
        yield Select(LOADING, id="function", allow_blank=False, compact=True,
                     tooltip="Test function sampled at the sites and reconstructed (the pop-up menu)")
        yield Label("Axis 1", classes="section")
        yield Button("triplot  \\[t]", id="triplot", compact=True, classes="view",
                     tooltip="2-D Delaunay triangulation with its sites")
        yield Label("trimesh  \\[1-9]", classes="control-label")
        yield Grid(id="trimesh-buttons")
        yield Label("Axis 2", classes="section")
        yield Button("mesh  \\[m]", id="mesh", compact=True, classes="view",
                     tooltip="Wireframe of the reconstructed surface on the grid")
        yield Button("surf  \\[s]", id="surf", compact=True, classes="view",
                     tooltip="Surface coloured by height, hidden parts removed")
        yield Button("contour  \\[c]", id="contour", compact=True, classes="view",
                     tooltip="Contour lines at labelled levels")
        yield Button("clear axes  \\[x]", id="clear", compact=True, variant="warning",
                     tooltip="Erase both axes")
        yield Label("Data set  \\[d]", classes="control-label")
        yield Select([(c, c) for c in DATA_CHOICES], id="data", value="table1", allow_blank=False, compact=True,
                     tooltip="Sites: the paper's Table 1, Halton or uniform points, or a file")
        yield Button("open file…  \\[o]", id="open", compact=True,
                     tooltip="Read scattered (x, y, z) points from a file, or type a data spec")
        yield Label("Estimator  \\[e]", classes="control-label")
        yield Select(LOADING, id="estimator", allow_blank=False, compact=True,
                     tooltip="How gradients at the sites are estimated")
        yield Label("Scheme  \\[p]", classes="control-label")
        yield Select(LOADING, id="scheme", allow_blank=False, compact=True,
                     tooltip="Which triangular patches fill the triangles")
        yield Label("Grid  \\[g]", classes="control-label")
        yield Select([(f"{n} x {n}", n) for n in GRID_CHOICES], id="grid", value=33, allow_blank=False, compact=True,
                     tooltip="Grid nodes per axis for mesh, surf and contour")

    def populate(self, functions: Sequence[tuple[str, str]], estimators: Iterable[tuple[str, str]],
                 schemes: Iterable[tuple[str, str]]) -> None:
        """Fill the menus with ``(name, label)`` pairs and add one trimesh button per function."""
        self.functions = [name for name, _ in functions]
        self.query_one("#function", Select).set_options([(Content(label), name) for name, label in functions])
        self.query_one("#estimator", Select).set_options([(Content(label), name) for name, label in estimators])
        self.query_one("#scheme", Select).set_options([(Content(label), name) for name, label in schemes])
        grid = self.query_one("#trimesh-buttons", Grid)
        grid.remove_children()
        buttons = []
        for k, (name, _label) in enumerate(functions, start=1):
            key = f"{k} " if k <= 9 else ""
            buttons.append(Button(Content(f"{key}{name}"), id=trimesh_id(name), compact=True, classes="trimesh",
                                  tooltip=f"trimesh: the triangulation lifted to z = {name}(x, y)"))
        grid.mount_all(buttons)

    def add_data_choice(self, spec: str) -> None:
        """Offer ``spec`` (a file or a custom data spec) in the data menu."""
        select = self.query_one("#data", Select)
        options = [(label, value) for label, value in select._options if value is not Select.NULL]
        if spec not in [value for _, value in options]:
            options.append((Content(_short(spec)), spec))
            current = select.value
            select.set_options(options)
            select.value = current


    def add_grid_choice(self, n: int) -> None:
        """Offer an n x n grid (from ``bezsurf tui --grid N``) in the grid menu."""
        choices = sorted(set(GRID_CHOICES) | {int(n)})
        self.query_one("#grid", Select).set_options([(f"{k} x {k}", k) for k in choices])


def _short(spec: str, width: int = 22) -> str:
    return spec if len(spec) <= width else "…" + spec[-(width - 1):]
