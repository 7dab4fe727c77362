"""The "open data" dialog: a file picker, or any data spec typed in (``halton:2000:7``), and
whether rows with NaN or missing values are left out (the command line's ``--drop-nan``)."""

from __future__ import annotations

import os
import shlex
from pathlib import Path

from textual import on
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import ModalScreen
from textual.widgets import Button, Checkbox, DirectoryTree, Input, Label

from tui.main_screen import COPY_OR_QUIT, copy_or_quit


#: the dialog's words for ``--drop-nan`` (the app's advice for a file with NaN rows quotes them)
DROP_NAN_LABEL = "leave out rows with NaN or missing values"


class DropNanBox(Checkbox, inherit_bindings=False):
    """The dialog's box: space ticks it, Enter opens (a Checkbox's Enter ticked it too: typing a
    path, ticking the box and pressing Enter opened the file with the box unticked again)."""

    BINDINGS = [Binding("space", "toggle_button", "Toggle", show=False)]


class DataDialog(ModalScreen[str | None]):
    """Returns the chosen file path or data spec, or ``None`` when cancelled; :attr:`drop_nan`
    says whether the box "leave out rows with NaN …" was ticked."""

    BINDINGS = [Binding("escape", "cancel", "Cancel", id="cancel", tooltip="Close without opening anything"),
                Binding("enter", "open", "Open", show=False, id="open-data", tooltip="Open what the path field says"),
                COPY_OR_QUIT]

    def __init__(self, start: str | Path = ".", drop_nan: bool = False) -> None:
        super().__init__()
        self.start = Path(start)
        #: leave out rows with NaN or missing values (the box; ticked at first as ``--drop-nan`` says)
        self.drop_nan = drop_nan

    def compose(self) -> ComposeResult:
        with Vertical(id="data-dialog"):
            yield Label("Open data: a file of x, y, z points (CSV, TSV, NPY, PLY, OBJ, XYZ …), or a data spec: "
                        "table1, halton:N, uniform:N")
            yield Input(placeholder="path or data spec, then Enter", id="data-path")
            yield DirectoryTree(self.start, id="data-tree")
            yield DropNanBox(DROP_NAN_LABEL, self.drop_nan, id="data-drop-nan", compact=True,
                           tooltip="As bezsurf tui --drop-nan: a file's rows with NaN, missing or infinite values "
                                   "are left out instead of refused")
            with Horizontal(id="data-buttons"):
                yield Button("Open", id="data-open", variant="primary", compact=True)
                yield Button("Cancel", id="data-cancel", compact=True)

    def on_mount(self) -> None:
        self.query_one("#data-path", Input).focus()

    @on(Checkbox.Changed, "#data-drop-nan")
    def _drop_nan_ticked(self, event: Checkbox.Changed) -> None:
        self.drop_nan = event.value

    @on(DirectoryTree.FileSelected, "#data-tree")
    def _file_picked(self, event: DirectoryTree.FileSelected) -> None:
        self.query_one("#data-path", Input).value = str(event.path)
        self.dismiss(str(event.path))

    @on(Input.Submitted, "#data-path")
    def _typed(self, event: Input.Submitted) -> None:
        self._submit(event.value)

    @on(Button.Pressed, "#data-open")
    def _open_pressed(self) -> None:
        self._submit(self.query_one("#data-path", Input).value)

    def action_open(self) -> None:
        self._submit(self.query_one("#data-path", Input).value)

    @on(Button.Pressed, "#data-cancel")
    def _cancel_pressed(self) -> None:
        self.dismiss(None)

    def action_cancel(self) -> None:
        self.dismiss(None)

    def action_copy_or_quit(self) -> None:
        copy_or_quit(self)  # the path field, when focused, copies its own selection first

    def _submit(self, value: str) -> None:
        value = value.strip()
        if not value:
            self.notify("Type a file path or a data spec such as halton:500", severity="warning")
            return
        self.dismiss(_as_path(value))


def _as_path(value: str) -> str:
    """What was typed or pasted, read as a shell would read one path: ``~`` is the home
    directory, and a path a terminal pasted quoted or with backslashes (dropping a file on it:
    ``'/data/my scan.csv'``, ``/data/my\\ scan.csv``) is unquoted, when that names a file and
    the text as it is does not. No shell reads what is typed here."""
    if not os.path.exists(value) and any(c in value for c in "'\"\\"):
        try:
            words = shlex.split(value)
        except ValueError:  # an unmatched quote: take it as it is
            words = []
        if len(words) == 1 and os.path.exists(os.path.expanduser(words[0])):
            value = words[0]
    return os.path.expanduser(value) if value.startswith("~") else value
