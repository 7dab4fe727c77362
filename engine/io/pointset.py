"""The value every reader returns: scattered points ``(x, y, z)`` as float arrays.

Readers hand :func:`finish` the raw columns together with a way to name a row to the user
(its line number in a text file, its index in an array file); ``finish`` applies the one
policy every format shares: rows with NaN or infinite values are an error that lists them,
unless the caller asked for them to be dropped.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from engine.io.errors import DataFileError, NoPointsError, list_some


@dataclass(frozen=True)
class PointSet:
    """Scattered points read from a file.

    ``x``, ``y``, ``z`` are 1-D float64 arrays of equal length ``n`` (read-only);
    ``source`` is the file they came from and ``dropped`` how many rows ``drop_nan`` removed.

    >>> import numpy as np
    >>> p = PointSet(np.array([0., 1, 0]), np.array([0., 0, 1]), np.array([1., 2, 3]), "demo")
    >>> p.n
    3
    """

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    source: str = ""
    dropped: int = 0
    n: int = field(init=False)

    def __post_init__(self) -> None:
        arrays = []
        for name in ("x", "y", "z"):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.ndim != 1:
                raise ValueError(f"PointSet.{name} must be 1-D, got shape {a.shape}")
            if a.flags.writeable:
                a = a.view()
                a.flags.writeable = False
            object.__setattr__(self, name, a)
            arrays.append(a)
        if not len(arrays[0]) == len(arrays[1]) == len(arrays[2]):
            raise ValueError(f"PointSet x, y, z lengths differ: {[len(a) for a in arrays]}")
        object.__setattr__(self, "n", len(arrays[0]))

    @property
    def points(self) -> np.ndarray:
        """(n, 2) array of the sites ``(x, y)`` (a new array)."""
        return np.column_stack([self.x, self.y])

    def __repr__(self) -> str:
        return f"PointSet(n={self.n}, source={self.source!r})"


def nonfinite_message(count: int, names: list, row_word: str = "row") -> str:
    """The message for ``count`` rows (or lines) with NaN, missing or infinite values, the first
    of them ``names``."""
    many = "s" if count > 1 else ""
    return (f"{count} {row_word}{many} with NaN, missing or infinite values ({row_word}{many} "
            f"{list_some(list(names), total=count)}); fix them, or pass --drop-nan (drop_nan=True) to leave those rows out")


def finish(
    path: str | Path,
    x: np.ndarray,
    y: np.ndarray,
    z: np.ndarray,
    *,
    drop_nan: bool,
    row_names: Callable[[np.ndarray], np.ndarray] | None = None,
    row_word: str = "row",
) -> PointSet:
    """Check the columns for NaN/inf rows and build the :class:`PointSet`.

    ``row_names(indices)`` turns 0-based row indices into what the user should look for
    (text readers map them to 1-based line numbers); by default rows are named by index.
    """
    bad = ~(np.isfinite(x) & np.isfinite(y) & np.isfinite(z))
    dropped = 0
    if bad.any():
        rows = np.flatnonzero(bad)
        if not drop_nan:
            names = row_names(rows[:5]) if row_names is not None else rows[:5]
            raise DataFileError(path, nonfinite_message(len(rows), list(names), row_word), lines=names)
        keep = ~bad
        x, y, z = x[keep], y[keep], z[keep]
        dropped = len(rows)
    if len(x) == 0:
        if not dropped:
            raise NoPointsError(path, "no points to read: no data rows")
        raise DataFileError(path, "no points to read: every row has NaN or missing values")
    return PointSet(x, y, z, source=str(path), dropped=dropped)
