"""Built-in derivative estimators, registered through the same hook as any plugin's.

The mathematics and the choice of parameters are documented in :mod:`engine.derivatives`.
"""

from __future__ import annotations

from functools import partial

from engine.derivatives import (
    AUTO_GLOBAL_LIMIT,
    CUBIC_NEIGHBOURS,
    LSQ_MIN_RCOND,
    LSQ_MIN_SITES,
    RENKA_NEIGHBOURS,
    SPLINE_NEIGHBOURS,
    estimate_lsq,
    estimate_polyharmonic,
    estimate_weighted,
)
from engine.hooks import hookimpl
from engine.multiquadric import MAX_SITES as MQ_MAX_SITES, SHAPE_RANGE, estimate_multiquadric, fitted_function as mq_fitted
from engine.types import DerivativeEstimator
from engine.energy import BLEND as ENERGY_BLEND, estimate_min_energy
from engine.selection import CANDIDATES, CV_LIMIT, CV_SITES, auto_fitted, estimate_auto, estimate_selected
from engine.projection import BLEND as PROJ_BLEND, BOUNDARY_WEIGHT, LOO_SCALE, estimate_projected


def _nearest(name: str, estimate, label: str, description: str, **parameters) -> DerivativeEstimator:
    """An estimator over each site's nearest sites (no triangles needed): ``estimate`` with
    ``parameters`` bound, which are also the parameters it reports."""
    return DerivativeEstimator(name=name, estimate=partial(estimate, **parameters), label=label,
                               description=description, parameters=parameters, needs_triangulation=False)


ESTIMATORS = (
    DerivativeEstimator(
        name="lsq",
        estimate=estimate_lsq,
        label="Least squares (paper)",
        description="The paper's Eq. 1-5: unweighted quadratic fit over the nearest sites (of its "
        "Delaunay rings) that make it well posed.",
        parameters={"min_sites": LSQ_MIN_SITES, "min_rcond": LSQ_MIN_RCOND},
    ),
    _nearest("renka", estimate_weighted, "Renka weighted quadratic",
             "Inverse-distance-weighted quadratic through the site over its nearest sites (Renka 1988, QSHEP2D).",
             k=RENKA_NEIGHBOURS, degree=2),
    _nearest("cubic", estimate_weighted, "Renka weighted cubic",
             "Inverse-distance-weighted cubic through the site over its nearest sites (Renka 1999, CSHEP2D). "
             "The default above a few hundred sites.", k=CUBIC_NEIGHBOURS, degree=3),
    _nearest("rbf", estimate_polyharmonic, "Local polyharmonic spline",
             "Cubic polyharmonic spline (r^3 + quadratic) through the site and its nearest sites, "
             "differentiated at the site; about 0.1 ms a site.", k=SPLINE_NEIGHBOURS, power=3, degree=2),
    DerivativeEstimator(
        name="multiquadric",
        estimate=estimate_multiquadric,
        label="Global multiquadric",
        description="Hardy's multiquadric (+ quadratic) interpolant through all sites, its shape chosen "
        f"by leave-one-out cross-validation (Rippa 1999), its kernel stretched along a straight front "
        f"where the data have one and that predicts better, differentiated at the sites. Most accurate "
        f"on sparse data; dense O(n^3), up to {MQ_MAX_SITES} sites.",
        parameters={"shape_range": SHAPE_RANGE, "max_sites": MQ_MAX_SITES, "tail": "quadratic"},
        needs_triangulation=False,
        fitted=mq_fitted,
    ),
    DerivativeEstimator(
        name="min-energy",
        estimate=estimate_min_energy,
        label="Global minimum energy",
        description="All gradients at once: the minimum of the bending energy of the Goodman-Said "
        "patches relative to a local fit's curvature, plus a pull towards that fit's gradients "
        "(multiquadric up to a few hundred sites, cubic above); one sparse SPD solve, exact on quadratics.",
        parameters={"scheme": "bezier-c1", "blend": ENERGY_BLEND, "reference": "local"},
    ),
    DerivativeEstimator(
        name="cv-select",
        estimate=estimate_selected,
        label="Cross-validated choice",
        description="Chooses among multiquadric, min-energy, the pure energy and cubic by the "
        f"leave-one-out error of the surface at {CV_SITES} isolated interior sites; up to {CV_LIMIT} "
        "sites, about 0.5 s at 50.",
        parameters={"candidates": CANDIDATES, "left_out": CV_SITES, "max_sites": CV_LIMIT},
    ),
    DerivativeEstimator(
        name="mq-projected",
        estimate=estimate_projected,
        label="Multiquadric, projected",
        description="Gradients whose Goodman-Said patches are the least-squares fit of the global "
        "multiquadric between the sites (pulled towards its gradients where its leave-one-out error "
        f"is large); one sparse solve after the multiquadric, exact on quadratics; up to {MQ_MAX_SITES} sites.",
        parameters={"blend": PROJ_BLEND, "boundary_weight": BOUNDARY_WEIGHT, "loo_scale": LOO_SCALE,
                    "max_sites": MQ_MAX_SITES},
    ),
    DerivativeEstimator(
        name="auto",
        estimate=estimate_auto,
        label="Auto (multiquadric, cubic when large)",
        description=f"The default: multiquadric up to {AUTO_GLOBAL_LIMIT} sites (sparse data, where it is "
        "the most accurate; the schemes then split each triangle at its edge midpoints and follow the "
        "interpolant there), blended with the minimum-energy surface by min(1, var z / its mean squared "
        "leave-one-out error) where it predicts left-out sites worse than the mean; cubic above "
        "(nearly as accurate there, and far cheaper).",
        parameters={"multiquadric_up_to": AUTO_GLOBAL_LIMIT, "calmed_above_loo_rms": "std z"},
        needs_triangulation=False,  # a bare set of sites reaches it only from 5000 sites on: the cubic fit
        fitted=auto_fitted,  # up to the limit: the 4-split full element on the (calmed) multiquadric
    ),
)


@hookimpl
def bezsurf_derivative_estimators(register):
    """Register the estimators of :data:`ESTIMATORS`."""
    for estimator in ESTIMATORS:
        register(estimator)
