"""Error of a reconstruction against the function it was sampled from.

``errors(surf, f, grid=33)`` evaluates both on the ``grid × grid`` nodes of the sites'
bounding box (the protocol of Franke 1979 and Renka & Cline 1984, who used 33 × 33) and
reports the maximum and root-mean-square absolute error over the nodes inside the convex hull.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np

from engine.surface import Surface


class ErrorSummary(NamedTuple):
    """Maximum and RMS absolute error over the ``points`` grid nodes inside the hull."""

    max_error: float
    rms_error: float
    grid: int
    points: int


def errors(surf: Surface, f: Callable[[np.ndarray, np.ndarray], np.ndarray], grid: int = 33) -> ErrorSummary:
    """Max and RMS error of a surface against the function its data were sampled from.

    Parameters
    ----------
    surf : Surface
        What :func:`engine.reconstruct` returned.
    f : callable
        ``f(x, y)``, vectorised: the exact function (a registered test function, or any).
    grid : int, optional
        Nodes per axis of the grid over the sites' bounding box (33, as Franke's study).

    Returns
    -------
    ErrorSummary
        ``max_error`` and ``rms_error`` over the nodes inside the convex hull (the others have
        no surface to compare).

    Examples
    --------
    >>> import engine
    >>> x, y = engine.datasets.table1()
    >>> f = engine.functions()["gentle"]
    >>> e = engine.errors(engine.reconstruct(x, y, f(x, y)), f)
    >>> e.max_error < 0.01
    True
    """
    if int(grid) != grid or grid < 2:
        raise ValueError(f"grid must be an integer ≥ 2, got {grid!r}")
    xmin, xmax, ymin, ymax = surf.bounds
    xs = np.linspace(xmin, xmax, int(grid))
    ys = np.linspace(ymin, ymax, int(grid))
    approx = surf.grid(xs, ys)
    gx, gy = np.meshgrid(xs, ys)
    truth = np.asarray(f(gx, gy), dtype=float)
    diff = np.abs(approx - truth)
    inside = np.isfinite(diff)
    if not inside.any():
        return ErrorSummary(float("nan"), float("nan"), int(grid), 0)
    d = diff[inside]
    return ErrorSummary(float(d.max()), float(np.sqrt(np.mean(d * d))), int(grid), int(inside.sum()))
