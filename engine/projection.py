r"""Gradients whose patches follow the global multiquadric: a least-squares projection.

On coarse data the global multiquadric *interpolant* is far more accurate than the patch
surface built from its gradients at the sites: on the 65 coarse cases of benchmarks/RESULTS.md
("Coarse families") its own values beat both scipy's Clough–Tocher and matplotlib's min_E on
the grid in 52 of 65 cases (max error, median ratio 0.55), the Goodman–Said surface built from
its site gradients in 44 (median 0.86). The cubic patches lose what lies between the sites. This
estimator chooses the gradients instead so that the patches stay close to the multiquadric
*between* the sites.

The problem
    With :math:`s` the multiquadric (:mod:`engine.multiquadric`, shape by Rippa's
    leave-one-out), :math:`S(g)` the ``bezier-c1`` surface with the data's values and the
    gradients :math:`g`, and :math:`\hat g` the multiquadric's gradients at the sites,

    .. math::

        F(g) = \sum_t \omega_t \sum_q w_{tq} \bigl(S(g)(q) - s(q)\bigr)^2
               + \sum_i \beta_i a_i \lVert g_i - \hat g_i\rVert^2 .

    ``q`` are the points of the degree-2 composite rule (``SUBDIVISIONS``² sub-triangles of
    every triangle, :func:`engine.energy._composite_rule`), ``w_{tq}`` its weights times the
    area. :math:`S(g)(q)` is linear in ``g`` and on each triangle depends only on its three
    vertices' gradients; its coefficients are read off the project's own ``build_bezier_c1``
    by the colouring trick of :mod:`engine.energy` (``2C + 1`` builds, ``C`` ≈ 6 colours). The
    normal equations are sparse, symmetric, positive definite (``β_i > 0``), solved by sparse LU.

    ``ω_t = BOUNDARY_WEIGHT`` on triangles with an edge on the convex hull, 1 elsewhere. Hull
    triangles are often slivers, where the multiquadric is least reliable (it extrapolates
    across the hull's gaps) and where a fit to it pulled the interior sites' gradients off the
    multiquadric's to the detriment of everything else (measured: with ω_t = 1 the halton:100
    saddle got 2.2 × worse than the plain multiquadric, with 0.05 1.2 ×).

    ``a_i`` is the mean diagonal of the fit's normal matrix at site ``i`` (so ``β`` is
    dimensionless) and

    .. math::

        \beta_i = \mathrm{BLEND}\,\bigl(1 + (e_i / (\mathrm{LOO\_SCALE}\ \mathrm{std}\,z))^2\bigr),

    with :math:`e_i` the multiquadric's own leave-one-out error at site ``i`` (Rippa's
    identity): where the multiquadric cannot predict its own data (under-resolved oscillation,
    a front), the surface is not asked to follow it and keeps its gradients.

Exact on quadratics
    For quadratic data ``q`` the multiquadric is ``q`` itself (its quadratic tail takes all of
    it, :mod:`engine.multiquadric`), so :math:`\hat g = \nabla q`, and every scheme here
    reproduces ``q`` from its exact gradients: :math:`g = \nabla q` makes both terms of
    :math:`F` vanish, and :math:`F` is strictly convex, so it is the minimiser.

Cost
    The multiquadric fit, one more dense inverse for the leave-one-out errors, the
    multiquadric at ``27 × ntri`` points (``O(n · ntri)``), ``2C + 1`` patch builds and
    evaluations and one sparse solve with ``2n`` unknowns; dense like the multiquadric, so up
    to :data:`engine.multiquadric.MAX_SITES` sites.

Measured (benchmarks/RESULTS.md, "Coarse families", follow-up): on the 65 coarse cases it beats
both references in 49 (max) and 55 (RMS), median ratios 0.73 and 0.64, against 44 / 51 and
0.86 / 0.75 for the default, and no case is more than 1.21 × worse than the default. It is the
registered estimator ``mq-projected``, *not* the default: on the paper's table1 it is 3–9 %
worse than the default on three of Franke's six (franke, cliff, sphere), which the committed
regression guard (tests/engine/test_accuracy.py) forbids. The three constants were chosen on the
coarse families themselves (benchmarks/coarse_variants.py replays them), so the numbers above
are in-sample.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.linalg import inv

from engine import bezier
from engine.blas_threads import one_blas_thread
from engine.energy import _composite_rule, colour_sites, solve_spd
from engine.multiquadric import MultiquadricFit, fit_spread_out, tail_basis
from engine.triangulation import Triangulation, site_rounding

#: β's base value: the pull towards the multiquadric's own gradients
BLEND = 0.01
#: ω_t on triangles with a hull edge
BOUNDARY_WEIGHT = 0.05
#: leave-one-out errors are compared with this fraction of the data's standard deviation
LOO_SCALE = 0.03
#: sub-triangles per side of the composite rule where the surface is fitted
SUBDIVISIONS = 3


def estimate_projected(triangulation: Triangulation, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gradients (n, 2) minimising ``F`` of the module docstring, and the multiquadric's
    Hessians (n, 3) at the sites (unit coordinates).

    Raises
    ------
    engine.multiquadric.IllConditionedError
        when no multiquadric shape gives a trustworthy system (``auto`` then uses the cubic fit).
    """
    with one_blas_thread():  # dense products and an inverse over all sites (engine.blas_threads)
        return _estimate_projected(triangulation, np.asarray(z, dtype=float))


def _estimate_projected(triangulation: Triangulation, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # stray copies left out, and the tail judged against the coordinates' rounding, like the estimate's
    fit = fit_spread_out(triangulation.unit_points, z, float(site_rounding(triangulation).max()))
    g_mq, h_mq = fit.derivatives()
    spread = float(np.std(z))
    if spread == 0.0:  # constant data: the multiquadric's gradients are exact
        return g_mq, h_mq
    design, target, weights = _fit_system(triangulation, z, fit)
    n = triangulation.npoints
    weighted = design.T.multiply(weights[None, :]).tocsr()
    normal = (weighted @ design).tocsr()
    diagonal = normal.diagonal().reshape(n, 2).mean(axis=1)
    positive = diagonal > 0
    if not positive.any():
        return g_mq, h_mq
    diagonal = np.where(positive, diagonal, diagonal[positive].mean())
    loo = leave_one_out_errors(fit, z)
    pull = np.repeat(BLEND * (1.0 + (loo / (LOO_SCALE * spread)) ** 2) * diagonal, 2)
    g = solve_spd(normal + sp.diags(pull), weighted @ target + pull * g_mq.ravel())  # non-finite if singular
    if not np.all(np.isfinite(g)):
        return g_mq, h_mq
    return g.reshape(n, 2), h_mq


def _fit_system(triangulation: Triangulation, z: np.ndarray, fit: MultiquadricFit):
    """``(A, r, w)``: the sparse map from gradients to the surface at the rule's points, the
    multiquadric minus the surface with zero gradients there, and the points' weights ``ω w``."""
    n = triangulation.npoints
    triangles = triangulation.triangles
    ntri = len(triangles)
    lam, rule = _composite_rule(SUBDIVISIONS)
    nq = len(lam)
    simplex = np.repeat(np.arange(ntri), nq)
    bary = np.tile(lam, (ntri, 1))
    corners = triangulation.unit_points[triangles]
    at = np.einsum("qk,tkd->tqd", lam, corners).reshape(-1, 2)
    area = np.abs(bezier._doubled_area(corners)) / 2
    omega = np.where((triangulation.neighbors < 0).any(axis=1), BOUNDARY_WEIGHT, 1.0)
    weights = np.repeat(omega * area, nq) * np.tile(rule, ntri)
    base = bezier.values_bezier_c1(bezier.build_bezier_c1(triangulation, z, np.zeros((n, 2))), triangulation, simplex, bary)
    target = fit(at) - base
    colour = colour_sites(triangulation)
    rows, cols, values = [], [], []
    for c in range(colour.max() + 1):
        hit, slot = np.nonzero(colour[triangles] == c)  # at most one vertex of colour c per triangle
        for component in range(2):
            g = np.zeros((n, 2))
            g[colour == c, component] = 1.0
            net = bezier.build_bezier_c1(triangulation, np.zeros(n), g)
            v = bezier.values_bezier_c1(net, triangulation, simplex, bary).reshape(ntri, nq)
            rows.append((hit[:, None] * nq + np.arange(nq)).ravel())
            cols.append(np.repeat(2 * triangles[hit, slot] + component, nq))
            values.append(v[hit].ravel())
    design = sp.coo_matrix((np.concatenate(values), (np.concatenate(rows), np.concatenate(cols))),
                           shape=(ntri * nq, 2 * n)).tocsr()
    return design, target, weights


def leave_one_out_errors(fit: MultiquadricFit, z: np.ndarray) -> np.ndarray:
    """|e_k| (n,) at every site: Rippa's leave-one-out errors of the fitted multiquadric,
    ``e_k = c_k / (M⁻¹)_kk`` (:mod:`engine.multiquadric`), at the sites it was fitted to; its
    shape passed the fit's conditioning test, so the inverse is trustworthy. ``z`` holds every
    site's value. A site the fit left out (a stray copy, :func:`engine.multiquadric.fit_spread_out`)
    is already left out: its error is that of the fit itself, ``|s(p_k) − z_k|``."""
    z = np.asarray(z, dtype=float)
    if fit.kept is None:
        return _rippa_errors(fit, z)
    errors = np.abs(fit(fit.sites) - z)
    errors[fit.kept] = _rippa_errors(fit, z[fit.kept])
    return errors


def _rippa_errors(fit: MultiquadricFit, z: np.ndarray) -> np.ndarray:
    """Rippa's leave-one-out errors at the fit's centres, ``z`` their values."""
    points = fit.centres  # the kernel's own coordinates (the sites, or the stretched sites)
    n = len(points)
    tail = tail_basis(points, fit.tail_frame)[:, : len(fit.tail)]
    m = tail.shape[1]
    system = np.zeros((n + m, n + m))
    squared = ((points[:, None, :] - points[None, :, :]) ** 2).sum(axis=2)
    system[:n, :n] = np.sqrt(1.0 + fit.shape**2 * squared)
    system[:n, n:] = tail
    system[n:, :n] = tail.T
    with one_blas_thread():  # a dense (n + 6)² inverse, like the fit's (engine.blas_threads)
        inverse = inv(system)
    c = inverse[:, :n] @ z
    # as few sites as tail terms (3): no site can be left out (inf/NaN); the caller then keeps
    # the multiquadric's gradients
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.abs(c[:n] / np.diag(inverse)[:n])
