"""bezsurf's numerical core: smooth surfaces z = S(x, y) through scattered points.

The method (Awang & Rahma, after Renka & Cline 1984 and Goodman & Said 1991):

1. Delaunay-triangulate the sites (:mod:`engine.triangulation`);
2. estimate gradients (and Hessians) at every site from its neighbours (:mod:`engine.derivatives`);
3. fill each triangle with cubic Bézier patches (:mod:`engine.bezier`, :mod:`engine.schemes`).

Quick start::

    import engine
    x, y = engine.datasets.table1()
    f = engine.functions()["franke"]
    surf = engine.reconstruct(x, y, f(x, y))
    surf(0.5, 0.5)                      # value inside the convex hull, NaN outside
    engine.errors(surf, f, grid=33)     # max and RMS error on a 33 x 33 grid

This package never imports the terminal UI (textual, plotext).
"""

from __future__ import annotations

from importlib import metadata as _metadata
from typing import Mapping

from engine import datasets
from engine.accuracy import ErrorSummary, errors
from engine.hooks import hookimpl, hookspec
from engine.io import PointSet, load
from engine.registry import PluginError, default_registry
from engine.surface import Surface, reconstruct
from engine.triangulation import Triangulation
from engine.types import DerivativeEstimator, PatchScheme, TestFunction
from engine.validation import DuplicateSitesWarning, FewSitesWarning

try:  # the version lives in pyproject.toml only
    __version__ = _metadata.version("bezsurf")
except _metadata.PackageNotFoundError:  # pragma: no cover - run from a bare source tree
    __version__ = "0+unknown"

DEFAULT_ESTIMATOR = "auto"
DEFAULT_SCHEME = "bezier-c1"


def functions() -> Mapping[str, TestFunction]:
    """Registered test functions, name -> :class:`TestFunction` (built-ins and plugins)."""
    return default_registry().kind("functions")


def estimators() -> Mapping[str, DerivativeEstimator]:
    """Registered derivative estimators, name -> :class:`DerivativeEstimator`."""
    return default_registry().kind("estimators")


def schemes() -> Mapping[str, PatchScheme]:
    """Registered patch schemes, name -> :class:`PatchScheme`."""
    return default_registry().kind("schemes")


__all__ = [
    "DEFAULT_ESTIMATOR",
    "DEFAULT_SCHEME",
    "DerivativeEstimator",
    "DuplicateSitesWarning",
    "ErrorSummary",
    "FewSitesWarning",
    "PatchScheme",
    "PluginError",
    "PointSet",
    "Surface",
    "TestFunction",
    "Triangulation",
    "datasets",
    "errors",
    "estimators",
    "functions",
    "hookimpl",
    "hookspec",
    "load",
    "reconstruct",
    "schemes",
]
