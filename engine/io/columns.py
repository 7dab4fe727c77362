"""Which columns of a table are x, y and z: the ``columns="x,y,z"`` option of every reader.

A column is chosen by header name (case-insensitive when unambiguous) or by 0-based index.
Without a choice, columns named x, y, z are used if the header has them; otherwise a table
of exactly three columns, or the first three of a table without a header (the ``x y z ...``
convention of point-cloud text files).
"""

from __future__ import annotations

import numbers
from pathlib import Path
from typing import Sequence

from engine.io.errors import DataFileError

ColumnSpec = str | Sequence[str | int] | None


def parse_spec(columns: ColumnSpec, count: int) -> tuple[str | int, ...] | None:
    """``"x,y,z"`` / ``"0,2,1"`` / ``["x", 1, "z"]`` -> a tuple of names and indices.

    >>> parse_spec("lon, lat, 2", 3)
    ('lon', 'lat', 2)
    """
    if columns is None:
        return None
    items = columns.split(",") if isinstance(columns, str) else list(columns)
    parsed: list[str | int] = []
    flag = _flag(count)
    for item in items:
        if isinstance(item, str):
            item = item.strip()
            if item.lstrip("-").isdigit():
                item = int(item)
        elif isinstance(item, numbers.Integral) and not isinstance(item, bool):  # numpy's integers too
            item = int(item)
        else:  # True would be column 1, 2.0 no column at all
            raise ValueError(f"{flag} (columns=) takes header names (str) or 0-based indices (int), "
                             f"got {item!r} of type {type(item).__name__}")
        parsed.append(item)
    if len(parsed) != count:
        names, indices = ("x,y,z", "0,1,2") if count == 3 else ("x,y", "0,1")
        raise ValueError(f"{flag} (columns=) needs {count} columns separated by commas (as in {names} or {indices}), "
                         f"got {columns!r}")
    if any(isinstance(item, int) and item < 0 for item in parsed):
        raise ValueError(f"{flag} (columns=) indices are 0-based and cannot be negative: {columns!r}")
    return tuple(parsed)


def _flag(count: int) -> str:
    """The command line's option that chooses these columns: x, y, z of data, or x, y of queries."""
    return "--columns" if count == 3 else "--at-columns"


def resolve(
    path: str | Path,
    columns: ColumnSpec,
    header: Sequence[str] | None,
    ncols: int,
    want: Sequence[str] = ("x", "y", "z"),
    line: int | None = None,
) -> tuple[int, ...]:
    """Indices of the wanted columns in a table with ``ncols`` columns and an optional header.

    Raises :class:`DataFileError` naming the missing column and listing the available ones
    (and ``line``, the text line the columns were read from, when given).
    """

    def error(problem: str) -> DataFileError:
        return DataFileError(path, f"{problem} (line {line})" if line else problem, [line] if line else [])

    spec = parse_spec(columns, len(want))
    names = [str(h) for h in header] if header is not None else None
    available = _some(names) if names else f"{ncols} unnamed columns"
    flag = _flag(len(want))

    def find(wanted: str) -> int | None:
        matches = _matches(names, wanted)
        if len(matches) > 1:  # two sensors' "z": taking the first would be a guess
            raise error(f"{len(matches)} columns are named {wanted!r} ({', '.join(map(str, matches))}); "
                        f"choose one by 0-based index with {flag} (columns=)")
        return matches[0] if matches else None

    if spec is None:
        if names is not None:
            found = [find(w) for w in want]
            if all(i is not None for i in found):
                return tuple(found)  # type: ignore[arg-type]
            if ncols == len(want):
                return tuple(range(ncols))
            if ncols < len(want):
                raise error(f"{ncols} column(s) ({available}), need {len(want)}: {', '.join(want)}")
            raise error(f"cannot tell which columns are {', '.join(want)} among ({available}); "
                        f"choose them with {flag} (columns=), e.g. {flag} {','.join(names[: len(want)])}")
        if ncols < len(want):
            raise error(f"{ncols} column(s), need {len(want)} ({', '.join(want)})")
        return tuple(range(len(want)))
    indices = []
    for item in spec:
        if isinstance(item, int):
            if item >= ncols:
                raise error(f"no column {item} (columns are 0-based; the file has {ncols}: {available})")
            indices.append(item)
            continue
        if names is None:
            raise error(f"no column named {item!r}: the file has no header, choose columns by 0-based index")
        index = find(item)
        if index is None:
            raise error(f"no column named {item!r} (columns: {available})")
        indices.append(index)
    for a, b in ((a, b) for a in range(len(want)) for b in range(a + 1, len(want))):
        if indices[a] == indices[b]:  # x against itself: "collinear sites", or queries on a diagonal
            shown = f"{names[indices[a]]!r} ({indices[a]})" if names is not None else str(indices[a])
            raise error(f"{flag} (columns=) chooses column {shown} for both {want[a]} and {want[b]}")
    return tuple(indices)


def _matches(names: Sequence[str] | None, wanted: str) -> list[int]:
    """Indices of ``wanted`` in ``names``: the exact matches, else the case-insensitive ones."""
    if names is None:
        return []
    exact = [i for i, name in enumerate(names) if name == wanted]
    return exact or [i for i, name in enumerate(names) if name.strip().lower() == wanted.strip().lower()]


#: column names a message lists at most (a header can have a million)
NAMES_SHOWN = 10


def _some(names: Sequence[str]) -> str:
    """``"a, b, c"``, or the first :data:`NAMES_SHOWN` names and how many more there are;
    each name cut to 40 characters."""
    shown = ", ".join(name if len(name) <= 40 else f"{name[:40]}..." for name in names[:NAMES_SHOWN])
    rest = len(names) - NAMES_SHOWN
    return f"{shown} and {rest} more" if rest > 0 else shown
