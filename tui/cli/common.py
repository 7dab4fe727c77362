"""Helpers shared by the sub-commands: plugin set-up and error output (options: ``options``)."""

from __future__ import annotations

import sys
from typing import Sequence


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
