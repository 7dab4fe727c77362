"""The built-in patch schemes, registered through the same hook as any plugin's.

The mathematics lives in :mod:`engine.bezier`, three functions a scheme (``build_<kernel>``,
``evaluate_<kernel>``, ``values_<kernel>``) and, where there is one, ``build_<kernel>_split``
(with the estimator's fitted function: the full element on the 4-split); this module only names
and describes them.
"""

from __future__ import annotations

from engine import bezier
from engine.hooks import hookimpl
from engine.types import PatchScheme


def _scheme(name: str, kernel: str, continuity: int, label: str, description: str) -> PatchScheme:
    """The scheme of :mod:`engine.bezier`'s ``build_``, ``evaluate_`` and ``values_<kernel>``
    (and ``build_<kernel>_split``, if there is one, as its ``build_full``)."""
    build, evaluate, values = (getattr(bezier, f"{step}_{kernel}") for step in ("build", "evaluate", "values"))
    return PatchScheme(name=name, build=build, evaluate=evaluate, values=values, continuity=continuity,
                       build_full=getattr(bezier, f"build_{kernel}_split", None), label=label, description=description)


SCHEMES = (
    _scheme("bezier", "bezier", 0, "Cubic Bézier (C0)",
            "The paper's scheme: one cubic Bézier triangle per Delaunay triangle. The boundary control points "
            "come from the site values and gradients, the interior point from the quadratic-precision rule "
            "b111 = (sum of edge points)/4 - (sum of corners)/6. It interpolates values and gradients at the "
            "sites and reproduces quadratics, but it is only continuous (C0) across edges: creases can show "
            "in shading and contours."),
    _scheme("bezier-c1", "bezier_c1", 1, "Cubic Bézier, C1 (Goodman-Said)",
            "Goodman & Said (1991): on each triangle a rational blend of three cubic Bézier triangles with "
            "the same boundary control points, each with its interior point chosen so that its derivative "
            "across one edge (along scipy's affine-invariant centroid-to-centroid direction) is linear along "
            "that edge. The blend is smooth (C1) across edges, affine invariant, interpolates values and "
            "gradients at the sites, needs only gradients and reproduces quadratics. The default scheme."),
    _scheme("clough-tocher", "clough_tocher", 1, "Clough-Tocher (C1)",
            "The Clough-Tocher split: each triangle is divided at its centroid into three cubic Bézier "
            "micro-triangles joined C1, with scipy's affine-invariant cross-boundary directions (the line "
            "joining the centroids of the two triangles at an edge). Given the same triangulation and "
            "gradients it agrees with scipy's CloughTocher2DInterpolator to rounding; C1, interpolates "
            "values and gradients, reproduces quadratics."),
)


@hookimpl
def bezsurf_patch_schemes(register):
    """Register ``bezier``, ``bezier-c1`` and ``clough-tocher``."""
    for scheme in SCHEMES:
        register(scheme)
