"""Progress on long work, drawn with rich on stderr: only on a terminal, never with ``--quiet``.

The engine stays headless: its long functions take an optional ``progress(done, total)``
callback (:func:`engine.load`, :func:`engine.io.export.surface_mesh`), or the command works in
chunks itself (``grid`` by rows, ``report`` by combination); this module turns those calls
into a transient rich bar. Work with no measure of its own (building the surface, a
writer) shows a spinner with the elapsed time. When stderr is not a terminal (a pipe, a
log file, a test) or ``--quiet`` is given, nothing is drawn, and the work and its output are
the same either way: chunking does not depend on whether a bar is shown.
"""

from __future__ import annotations

import sys
from contextlib import contextmanager
from typing import Callable, Iterator, TextIO

#: a step that is expected to take under a second gets no bar (sites below this build fast)
LARGE_SITES = 100_000


class Reporter:
    """Progress bars and notes for one command.

    Parameters
    ----------
    quiet : bool
        ``--quiet``: no bars and no notes (errors and warnings are printed elsewhere).
    stream : file, optional
        Where to draw (default ``sys.stderr``); bars need it to be a terminal.
    """

    def __init__(self, quiet: bool = False, stream: TextIO | None = None):
        self.stream = stream if stream is not None else sys.stderr
        self.quiet = quiet
        isatty = getattr(self.stream, "isatty", None)
        self.show = not quiet and bool(isatty and isatty())

    def note(self, message: str) -> None:
        """``bezsurf: message`` on the stream, unless quiet; control and bidi-override characters
        (of a file's name, say) escaped, as :func:`tui.cli.common.fail` does."""
        if not self.quiet:
            from engine.guard import printable

            print(f"bezsurf: {printable(str(message))}", file=self.stream)

    @contextmanager
    def task(self, description: str, total: float | None = None,
             measured: bool = True) -> Iterator[Callable[[float, float | None], None]]:
        """Yield ``update(done, total=None)``; a bar while the block runs, removed when it ends
        (``measured=False``: a spinner and the elapsed time, for work without a measure)."""
        if not self.show:
            yield lambda done, total=None: None
            return
        from rich.console import Console
        from rich.progress import (BarColumn, MofNCompleteColumn, Progress, SpinnerColumn, TextColumn,
                                   TimeElapsedColumn, TimeRemainingColumn)

        from engine.guard import printable

        # a file's name, as written: not rich markup ("[blink]x.csv"), no escape sequence
        description = printable(description)
        columns = [SpinnerColumn(), TextColumn("{task.description}", markup=False), TimeElapsedColumn()]
        if measured:
            columns[2:2] = [BarColumn(), MofNCompleteColumn()]
            columns.append(TimeRemainingColumn())
        console = Console(file=self.stream, stderr=self.stream is sys.stderr)
        with Progress(*columns, console=console, transient=True) as bar:
            task_id = bar.add_task(description, total=total)

            def update(done: float, new_total: float | None = None) -> None:
                bar.update(task_id, completed=done, **({"total": new_total} if new_total is not None else {}))

            yield update

    def stage(self, description: str) -> Iterator[Callable[[float, float | None], None]]:
        """A spinner for work without a measure of its own (same as ``task`` without a total)."""
        return self.task(description, None, measured=False)


def for_args(args) -> Reporter:
    """The reporter a command's parsed arguments ask for (``--quiet``, if the command has it)."""
    return Reporter(quiet=bool(getattr(args, "quiet", False)))
