"""The built-in patch schemes, registered through the same hook as any plugin's.

The mathematics lives in :mod:`engine.bezier`; this module only names and describes it.
"""

from __future__ import annotations

from engine import bezier
from engine.hooks import hookimpl
from engine.types import PatchScheme

BEZIER = PatchScheme(
    name="bezier",
    build=bezier.build_bezier,
    evaluate=bezier.evaluate_bezier,
    values=bezier.values_bezier,
    continuity=0,
    label="Cubic Bézier (C0)",
    description=(
        "The paper's scheme: one cubic Bézier triangle per Delaunay triangle. The boundary "
        "control points come from the site values and gradients, the interior point from the "
        "quadratic-precision rule b111 = (sum of edge points)/4 - (sum of corners)/6. It "
        "interpolates values and gradients at the sites and reproduces quadratics, but it is only "
        "continuous (C0) across edges: creases can show in shading and contours."
    ),
)

BEZIER_C1 = PatchScheme(
    name="bezier-c1",
    build=bezier.build_bezier_c1,
    evaluate=bezier.evaluate_bezier_c1,
    values=bezier.values_bezier_c1,
    build_full=bezier.build_bezier_c1_split,  # with the estimator's fitted function: the 4-split, full element
    continuity=1,
    label="Cubic Bézier, C1 (Goodman-Said)",
    description=(
        "Goodman & Said (1991): on each triangle a rational blend of three cubic Bézier "
        "triangles with the same boundary control points, each with its interior point chosen so "
        "that its derivative across one edge (along scipy's affine-invariant centroid-to-centroid "
        "direction) is linear along that edge. The blend is smooth "
        "(C1) across edges, affine invariant, interpolates values and gradients at the sites, needs only gradients "
        "and reproduces quadratics. The default scheme."
    ),
)

CLOUGH_TOCHER = PatchScheme(
    name="clough-tocher",
    build=bezier.build_clough_tocher,
    evaluate=bezier.evaluate_clough_tocher,
    values=bezier.values_clough_tocher,
    build_full=bezier.build_clough_tocher_split,  # with the estimator's fitted function: the 4-split, full element
    continuity=1,
    label="Clough-Tocher (C1)",
    description=(
        "The Clough-Tocher split: each triangle is divided at its centroid into three cubic "
        "Bézier micro-triangles joined C1, with scipy's affine-invariant cross-boundary "
        "directions (the line joining the centroids of the two triangles at an edge). Given the "
        "same triangulation and gradients it agrees with scipy's CloughTocher2DInterpolator to "
        "rounding; C1, interpolates values and gradients, reproduces quadratics."
    ),
)


@hookimpl
def bezsurf_patch_schemes(register):
    """Register ``bezier``, ``bezier-c1`` and ``clough-tocher``."""
    for scheme in (BEZIER, BEZIER_C1, CLOUGH_TOCHER):
        register(scheme)
