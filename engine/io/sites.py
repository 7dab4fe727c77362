"""``load_sites(spec)``: the sites a data spec names, generated or read from a file.

A *data spec* is the string the command line and the app accept for ``--data``: ``table1``,
``halton:N[:SEED]``, ``uniform:N[:SEED]`` (:mod:`engine.datasets`), or the path of a data file
(:func:`engine.io.load`).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from engine import datasets
from engine.io.columns import ColumnSpec


def load_sites(
    spec: str,
    columns: ColumnSpec = None,
    drop_nan: bool = False,
    report: Callable[[str], None] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Sites of a data spec.

    Parameters
    ----------
    spec : str
        ``table1``, ``halton:N[:SEED]``, ``uniform:N[:SEED]`` or a data file's path.
    columns : str or sequence, optional
        Which columns of a file hold x, y, z (see :func:`engine.io.load`).
    drop_nan : bool, optional
        Leave out a file's rows with NaN or missing values instead of failing.
    report : callable, optional
        Told, in one sentence, how many rows ``drop_nan`` left out.
    progress : callable, optional
        Called as ``progress(bytes_read, file_size)`` while a text file is read.

    Returns
    -------
    x, y : ndarray
        The sites' coordinates.
    z : ndarray or None
        The file's values, or ``None`` for a generated set (sample a test function there).

    Raises
    ------
    ValueError
        An unknown spec, or a :class:`~engine.io.DataFileError` naming the file and line.

    Examples
    --------
    >>> x, y, z = load_sites("halton:10")
    >>> x.shape, z is None
    ((10,), True)
    """
    spec = spec.strip()
    if not spec:
        raise ValueError("no data set given: use table1, halton:N, uniform:N or a file path")
    if datasets.is_generated(spec):
        x, y = datasets.sites(spec)
        return x, y, None
    from engine.io.reader import load

    data = load(spec, columns=columns, drop_nan=drop_nan, progress=progress)
    if report is not None and data.dropped:
        report(f"{spec}: left out {data.dropped} row(s) with NaN or missing values (--drop-nan)")
    return data.x, data.y, data.z
