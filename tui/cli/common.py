"""Helpers shared by the sub-commands: plugin set-up and error output (options: ``options``)."""

from __future__ import annotations

import contextlib
import sys
from typing import Any, Iterator, Sequence


#: how a failed write to standard output is told (engine.io.atomic says it so too)
STDOUT_FAILED = "standard output: cannot write"

#: paths messages name otherwise: a spooled standard input (tui.cli.options.spool_standard_input)
_SHOWN: dict[str, str] = {}


def show_as(path: str, name: str) -> None:
    """Messages (:func:`shown`) name ``path`` as ``name`` (``<stdin>``) from now on."""
    _SHOWN[path] = name


def shown(text: str) -> str:
    """``text`` with each path given to :func:`show_as` replaced by its name."""
    for path, name in _SHOWN.items():
        text = text.replace(path, name)
    return text


def fail(message: str, code: int = 2) -> int:
    """Print ``bezsurf: error: message`` on stderr and return the exit code; control and
    bidi-override characters (from a file's name, say) escaped, never sent to the terminal."""
    from engine.guard import printable

    print(f"bezsurf: error: {printable(shown(str(message)))}", file=sys.stderr)
    return code


def configure_plugins(paths: Sequence[str]) -> None:
    """Load the plugins the user named on the command line (and in the environment)."""
    from engine import registry

    registry.configure(paths, on_problem=lambda text: print(f"bezsurf: warning: {text}", file=sys.stderr))


def console(**kwargs: Any) -> Any:
    """A ``rich.console.Console`` for standard output whose broken pipe ends the command as
    every other one does (``tui.cli.main``: exit 141, no message): rich's own
    ``on_broken_pipe`` raised ``SystemExit(1)``, so ``bezsurf report | true`` exited 1."""
    import errno

    from rich.console import Console

    class _Console(Console):
        def on_broken_pipe(self) -> None:
            self.quiet = True  # nothing more is written on the way out
            raise BrokenPipeError(errno.EPIPE, "Broken pipe")

    return _Console(**kwargs)


@contextlib.contextmanager
def writing_standard_output() -> Iterator[None]:
    """Writes to standard output in the block that fail are told as failing there: ``standard
    output: cannot write: No space left on device``. An ``OSError`` of a write names no file,
    so ``bezsurf report > /dev/full`` said only "No space left on device". A broken pipe is left
    as it is (the command line ends quietly, 141), and so is an error naming a file."""
    try:
        yield
    except BrokenPipeError:
        raise
    except OSError as exc:
        text = str(exc.strerror or exc)
        if exc.filename is not None or text.startswith(STDOUT_FAILED):
            raise
        raise OSError(exc.errno, f"{STDOUT_FAILED}: {text}") from None
