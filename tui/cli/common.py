"""Helpers shared by the sub-commands: plugin set-up, data specs, error output."""

from __future__ import annotations

import argparse
import sys
from typing import Sequence


def fail(message: str, code: int = 2) -> int:
    """Print ``bezsurf: error: message`` on stderr and return the exit code."""
    print(f"bezsurf: error: {message}", file=sys.stderr)
    return code


def configure_plugins(paths: Sequence[str]) -> None:
    """Load the plugins the user named on the command line (and in the environment)."""
    from engine import registry

    registry.configure(paths, on_problem=lambda text: print(f"bezsurf: warning: {text}", file=sys.stderr))


def split_names(text: str | None, available: Sequence[str], kind: str) -> list[str]:
    """Parse a comma-separated list of names (``all`` or empty means every available one)."""
    if not text or text == "all":
        return list(available)
    names = [part.strip() for part in text.split(",") if part.strip()]
    unknown = [name for name in names if name not in available]
    if unknown:
        raise ValueError(f"unknown {kind} {', '.join(map(repr, unknown))}; available: {', '.join(available)}")
    return names


def add_file_options(parser: argparse.ArgumentParser) -> None:
    """``--columns`` and ``--drop-nan``: how to read a data file (for any command with --data)."""
    parser.add_argument(
        "--columns",
        metavar="X,Y,Z",
        help="columns holding x, y, z: header names or 0-based indices (default: x,y,z or the first three)",
    )
    parser.add_argument(
        "--drop-nan", action="store_true", help="leave out rows with NaN or missing values instead of failing"
    )
