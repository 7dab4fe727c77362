"""The "open data" dialog: a file picker, or any data spec typed in (``halton:2000:7``)."""

from __future__ import annotations

import os
import shlex
from pathlib import Path

from textual import on
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import ModalScreen
from textual.widgets import Button, DirectoryTree, Input, Label

from tui.main_screen import COPY_OR_QUIT, copy_or_quit


class DataDialog(ModalScreen[str | None]):
    """Returns the chosen file path or data spec, or ``None`` when cancelled."""

    BINDINGS = [Binding("escape", "cancel", "Cancel", id="cancel", tooltip="Close without opening anything"),
                COPY_OR_QUIT]

    def __init__(self, start: str | Path = ".") -> None:
        super().__init__()
        self.start = Path(start)

    def compose(self) -> ComposeResult:
        with Vertical(id="data-dialog"):
            yield Label("Open data: a file of x, y, z points (CSV, TSV, NPY, PLY, OBJ, XYZ …), or a data spec: "
                        "table1, halton:N, uniform:N")
            yield Input(placeholder="path or data spec, then Enter", id="data-path")
            yield DirectoryTree(self.start, id="data-tree")
            with Horizontal(id="data-buttons"):
                yield Button("Open", id="data-open", variant="primary", compact=True)
                yield Button("Cancel", id="data-cancel", compact=True)

    def on_mount(self) -> None:
        self.query_one("#data-path", Input).focus()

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
