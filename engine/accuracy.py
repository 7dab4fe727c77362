"""Error of a reconstruction against the function it was sampled from.

``errors(surf, f, grid=33)`` evaluates both on the ``grid × grid`` nodes of the sites'
bounding box (the protocol of Franke 1979 and Renka & Cline 1984, who used 33 × 33) and
reports the maximum and root-mean-square absolute error over the nodes inside the convex hull
(the modulus |S − f| where the surface or the function is complex).
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np

from engine.surface import Surface
from engine.types import TestFunction


class ErrorSummary(NamedTuple):
    """Maximum and RMS absolute error (modulus, for complex values) over the ``points`` grid
    nodes inside the hull."""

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

    Raises
    ------
    ValueError
        ``grid`` below 2, no node inside the hull, or ``f`` not finite (or of another shape) at
        a node inside it.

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
    inside = np.isfinite(approx)  # the surface is finite exactly inside the hull
    if not inside.any():
        raise ValueError(f"no node of the {int(grid)} x {int(grid)} grid over the sites' bounding box lies inside "
                         "their convex hull: use a larger grid")
    gx, gy = np.meshgrid(xs, ys)
    with np.errstate(all="ignore"):  # an undefined truth is reported below
        values = np.asarray(f(gx, gy))
    # complex values stay complex (a float cast would drop the imaginary part, with a warning)
    truth = values.astype(complex if np.iscomplexobj(values) else float)
    if truth.shape != approx.shape:
        raise ValueError(f"f returned values of shape {truth.shape} on a grid of shape {approx.shape}")
    undefined = inside & ~np.isfinite(truth)
    if undefined.any():  # left out, the errors would silently be measured on fewer nodes
        who = f.described if isinstance(f, TestFunction) else "f"
        raise ValueError(f"{who} is NaN or infinite at {int(undefined.sum())} of the {int(inside.sum())} grid nodes "
                         "inside the hull: the error cannot be measured there")
    d = np.abs(approx[inside] - truth[inside])
    largest = float(d.max())
    # the RMS of d / max: squares of errors beyond 1e154 would overflow to inf
    rms = largest * float(np.sqrt(np.mean((d / largest) ** 2))) if largest > 0 else 0.0
    return ErrorSummary(largest, rms, int(grid), int(inside.sum()))
