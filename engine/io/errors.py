"""The one exception data readers raise: a :class:`ValueError` that names the file and the line.

It subclasses ``ValueError`` so the CLI's error handling (one line on stderr, exit code 2) and
the TUI's (a message, not a traceback) catch it with everything else the user can fix.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence


class DataFileError(ValueError):
    """A data file that cannot be read as points: ``str(exc)`` is the whole message.

    ``path`` is the file, ``lines`` the 1-based line numbers (or 0-based row indices for
    binary formats) the problem was found on, possibly empty.
    """

    def __init__(self, path: str | Path, problem: str, lines: Sequence[int] = ()):
        self.path = Path(path)
        problem = quote_limit(problem, MESSAGE_LIMIT)
        self.problem = problem
        self.lines = tuple(int(line) for line in lines)
        super().__init__(f"{self.path}: {problem}")


class NoPointsError(DataFileError):
    """A data file that holds no data rows at all (a header alone, an empty LAS tile): a survey
    of many files may leave it out (:mod:`engine.tiled`), where one file alone cannot."""


#: characters of a problem a message may hold: a header of a million column names must not
#: become a message of megabytes
MESSAGE_LIMIT = 400


def quote_limit(text: str, limit: int) -> str:
    """``text`` cut to ``limit`` characters, saying how much was left out."""
    text = str(text)
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text) - limit} more characters)"


def list_some(numbers: Sequence[int], total: int | None = None, limit: int = 5) -> str:
    """``"3, 8, 11"`` or ``"3, 8, 11, 12, 20 and 41 more"``: the first few of ``total`` numbers."""
    total = len(numbers) if total is None else total
    shown = ", ".join(str(int(n)) for n in numbers[:limit])
    rest = total - min(limit, len(numbers))
    return f"{shown} and {rest} more" if rest > 0 else shown
