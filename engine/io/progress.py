"""A rich progress bar on stderr for reading big files, and a no-op stand-in for small ones."""

from __future__ import annotations

import sys
from contextlib import contextmanager
from typing import Callable, Iterator

#: files larger than this get a progress bar when ``progress=None`` (auto)
LARGE_FILE_BYTES = 20 * 1024 * 1024


def wanted(progress: bool | None, size: int) -> bool:
    """Whether to show a bar: ``progress`` if given, else only for large files."""
    return size > LARGE_FILE_BYTES if progress is None else bool(progress)


@contextmanager
def byte_progress(description: str, total: int, show: bool) -> Iterator[Callable[[int], None]]:
    """Yield ``advance(nbytes)``; draws a transient rich bar on stderr when ``show``."""
    if not show:
        yield lambda nbytes: None
        return
    from rich.console import Console
    from rich.progress import BarColumn, DownloadColumn, Progress, TextColumn, TimeRemainingColumn

    columns = (TextColumn("{task.description}"), BarColumn(), DownloadColumn(), TimeRemainingColumn())
    with Progress(*columns, console=Console(file=sys.stderr), transient=True) as bar:
        task = bar.add_task(description, total=total)
        yield lambda nbytes: bar.advance(task, nbytes)
