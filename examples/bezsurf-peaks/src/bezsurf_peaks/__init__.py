"""bezsurf-peaks: an example bezsurf plugin.

This module is the plugin: bezsurf finds it through the entry point ``peaks = "bezsurf_peaks"``
in the ``bezsurf`` group (see ``pyproject.toml``) and calls the two hook implementations
below, each of which registers one object.
"""

from __future__ import annotations

import engine

from bezsurf_peaks.linear_lsq import plane_fit_gradients
from bezsurf_peaks.peaks import peaks, peaks_gradient, peaks_hessian

__version__ = "0.1.0"


@engine.hookimpl
def bezsurf_test_functions(register):
    register(engine.TestFunction(name="peaks", f=peaks, gradient=peaks_gradient, hessian=peaks_hessian,
                                 label="MATLAB peaks on [0, 1]²"))


@engine.hookimpl
def bezsurf_derivative_estimators(register):
    register(engine.DerivativeEstimator(
        name="linear-lsq", estimate=plane_fit_gradients, label="plane fit (least squares)",
        description="Least-squares plane through each site and its Delaunay neighbours; gradients only, exact for planes.",
    ))
