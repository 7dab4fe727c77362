"""Derivatives from a global Hardy multiquadric interpolant, its shape chosen by cross-validation.

On sparse data (tens to a few hundred sites) every local fit is starved: a quadratic or cubic
over the nearest 13–40 sites reaches across much of the domain anyway. A global radial-basis
interpolant uses every site, and Franke's (1982) comparison of scattered-data methods found
Hardy's multiquadric the most accurate of all. This module builds it and differentiates it at the
sites.

The interpolant (unit coordinates, ``φ_ε(r) = sqrt(1 + ε² r²)``):

.. math::

    s(p) = \\sum_j \\lambda_j\\, \\varphi_\\varepsilon(|p - p_j|) + \\pi(p), \\qquad
    s(p_i) = z_i, \\qquad \\sum_j \\lambda_j\\, q(p_j) = 0 \\ \\text{for } q \\in \\Pi_2,

with ``π`` a quadratic: the bordered symmetric system ``M = [[Φ, P], [Pᵀ, 0]]``, ``Φ_ij =
φ_ε(|p_i − p_j|)``, ``P`` the six monomials ``1, x, y, x², xy, y²`` at the sites. The multiquadric
is conditionally positive definite of order 1, so ``M`` is non-singular whenever the sites are
unisolvent for ``Π_2`` (Micchelli 1986; Wendland 2005, Thm. 8.21). The quadratic tail makes the
estimator reproduce quadratics exactly (quadratic data gives ``λ = 0``), which is the precision
the patch schemes build on. With fewer than six sites, or sites on one conic, the tail drops to
a plane.

Elongated sites
    The tail's space of quadratics does not depend on its basis, but the monomials of the unit
    coordinates are nearly dependent on a long thin set: sites 10⁴ times longer than wide
    (halton:100 with x × 10⁴) gave them a singular-value ratio of 1.5e-9, so the unisolvency
    test dropped the tail to a plane and the interpolant missed a y² term it could not
    represent otherwise (max error 0.83 where 0.0008 at an aspect of 10³). Where the sites'
    principal spreads differ by more than ``TAIL_FRAME_ASPECT``, the tail is built in the sites'
    own principal axes scaled to unit spread (:func:`_tail_frame`), an affine map, so the same
    quadratics, and it is evaluated there (its monomials in the unit coordinates would have
    coefficients of 1/width² and cancel: 0.45 of error on a quadratic at 10⁸ : 1, rotated);
    the kernel's distances stay those of the plane.

The shape ``ε`` decides the accuracy (large ε: sharp cones, small ε: flat, accurate but
ill-conditioned). It is chosen from the data alone by leave-one-out cross-validation with
Rippa's (1999) identity: the error at site ``k`` of the interpolant built without site ``k`` is

.. math::

    e_k = c_k / (M^{-1})_{kk}, \\qquad c = M^{-1} (z, 0),

so one factorisation per ε gives all ``n`` leave-one-out errors. ``ε`` minimises ``‖e‖₂`` over a
geometric scan of ``SHAPE_SCAN`` values, refined by golden-section search in ``log ε`` around
the best; shapes whose system has reciprocal condition below ``MIN_RCOND`` are skipped (their
errors would be rounding). Nothing about the true function is used.

Derivatives at site ``i``, with ``d_j = p_i − p_j`` and ``φ_j = φ_ε(|d_j|)``:

.. math::

    \\nabla s(p_i) = \\nabla\\pi(p_i) + \\varepsilon^2 \\sum_j \\lambda_j d_j / \\varphi_j, \\qquad
    \\nabla^2 s(p_i) = \\nabla^2\\pi + \\sum_j \\lambda_j
        \\left(\\varepsilon^2 I / \\varphi_j - \\varepsilon^4 d_j d_j^T / \\varphi_j^3\\right).

Straight fronts: a stretched metric
    An isotropic kernel does not know that a front is straight: across a gap in the sites it
    rings, where the data say the function is nearly constant along the front (measured over 20
    draws of clustered sites, benchmarks/RESULTS.md "Coarse families", follow-ups 7–8: 19 of the
    24 cases where the multiquadric lost by more than 1.25 × were Franke's cliff and a steeper
    tanh front). Where the site gradients of the isotropic fit are one-directional (anisotropy
    of their structure tensor :math:`\\sum_i \\nabla s_i \\nabla s_i^T` at least
    :data:`ANISOTROPY`; :func:`front_direction`), the interpolant is also built in stretched
    coordinates :math:`q = pA`, :math:`A = V \\operatorname{diag}(a, 1)` with :math:`V` the
    tensor's eigenvectors (the along-front one first), for each stretch :math:`a` of
    :data:`STRETCHES`: the kernel :math:`\\varphi_\\varepsilon(|(p - p_j)A|)` reaches
    :math:`1/a` times further along the front than across. The shape stays the isotropic
    one's (the across-front scale the data chose); Rippa's leave-one-out error picks the
    stretch, and the isotropic fit stays unless a stretch predicts better. This is the
    anisotropic radial basis function of Casciola et al. (2006) with one global metric taken
    from the data. A linear map keeps every property above: the quadratic tail in :math:`q` is a
    quadratic in :math:`p` (quadratics stay exact), the sites are interpolated, and the
    derivatives follow by the chain rule (:class:`MultiquadricFit`).

Cost: one ``O(n³)`` symmetric factorisation per shape tried (about 25, fewer where the flat
shapes are ill-conditioned: 15 at 904 sites) and one inverse per shape accepted, so this is an
estimator for up to ``MAX_SITES`` sites (0.04 s of CPU at 300 sites, 0.6 s at 904, on one BLAS
thread); ``auto`` uses it up to its measured crossover
with the local cubic fit (:data:`engine.derivatives.AUTO_GLOBAL_LIMIT`).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from typing import Callable

import numpy as np
from scipy.linalg import lapack
from scipy.spatial import cKDTree

from engine.blas_threads import one_blas_thread
from engine.triangulation import FLAT_ULPS, Triangulation, site_rounding

#: the dense system has (n + 6)² entries and costs O(n³) per shape: above this, a clear error
MAX_SITES = 2000
#: the coarse scan of shapes, in unit coordinates (the sites span about [-0.5, 0.5]²): from
#: nearly flat (ε r ≈ 0.05 across the data) to sharp cones (ε r ≈ 60)
SHAPE_RANGE = (0.04, 40.0)
SHAPE_SCAN = 16
#: golden-section steps after the scan (each narrows the bracket by 0.618)
SHAPE_REFINE = 10
#: bisection steps for the flat end of the well-conditioned shapes (each halves the bracket):
#: 6 take the scan's step (a factor 1.585 in ε) to 0.7 %, the golden-section search's resolution
SHAPE_EDGE = 6
#: systems worse conditioned than this are not trusted. The flattest shapes are often the most
#: accurate, but their solution amplifies rounding in the coordinates. Measured (benchmarks/
#: RESULTS.md, "Coarse families", follow-up 4) at 1e-11 / 1e-12 / 1e-13 / 1e-14: the same data
#: shifted by (5e5, 4e6), whose unit coordinates carry 1e-10 rounding, change the surface by at
#: most 3.3e-7 / 3.6e-7 / 9.5e-7 / 8.7e-6 of std z over the 65 coarse cases (tests/conformance/
#: test_invariance.py: a rotation 1.3e-11 / 3.8e-11 / 5e-10 at 80 sites), far below the surfaces'
#: own errors there (RMS 8e-5 of std z and up). 1e-13 is the smallest bound that keeps the shift's
#: effect under 1e-6 of std z; clustered sites, whose close pairs make flat shapes ill-conditioned
#: sooner, gain most (clustered sphere max error 0.0077 -> 0.0055, gentle 0.0091 -> 0.0021)
MIN_RCOND = 1e-13
#: principal spreads of the sites further apart than this get the tail in their own axes
#: (module docstring, "Elongated sites"); none of the benchmark's node sets comes near (≤ 2)
TAIL_FRAME_ASPECT = 10.0
#: the gradients' anisotropy (:func:`front_direction`) from which stretched metrics are tried:
#: 0.8 is an eigenvalue ratio of 1/9, the data varying three times faster across than along.
#: Measured (benchmarks/RESULTS.md, "Coarse families", follow-up 8) over 338 cases: every case
#: the stretch made worse had anisotropy ≤ 0.67, every case from 0.75 up gained or kept
ANISOTROPY = 0.8
#: the stretches tried along a front, factors √2 apart down to 1/8 (a kernel 8 × longer along
#: the front than across); down to 1/32 one more case gained and a front in a wide gap lost 2 ×
STRETCHES = tuple(2.0 ** (-k / 2) for k in range(1, 7))
#: sites closer than this to another (unit coordinates: the data span about 1) are left out of
#: the fit (:func:`fit_spread_out`), if they are at most this share of the sites (or two)
NEAR_DUPLICATE = 1e-3
NEAR_DUPLICATE_SHARE = 0.05


class IllConditionedError(ValueError):
    """No shape parameter gives a trustworthy system (e.g. sites a rounding error apart)."""


def estimate_multiquadric(triangulation: Triangulation, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gradients (n, 2) and Hessians (n, 3) of the global multiquadric interpolant at the sites
    (unit coordinates), its shape chosen by leave-one-out cross-validation; a site within
    :data:`NEAR_DUPLICATE` of another is left out of the fit (:func:`fit_spread_out`)."""
    return _fit_and_keep(triangulation.unit_points, z, float(site_rounding(triangulation).max())).derivatives()


def fit_spread_out(points: np.ndarray, z: np.ndarray, rounding: float = 0.0) -> MultiquadricFit:
    """:func:`fit_multiquadric` over the sites without their near-duplicates: of every group of
    sites closer than :data:`NEAR_DUPLICATE` (unit coordinates) the first in (x, y) order is
    kept (so the fit is still a function of the set of sites). The fit's derivatives are still
    taken at every site (``sites``), the surface still passes through every value.

    Why: a pair of sites closer than that makes every flat shape ill-conditioned, and the
    flat shapes are the accurate ones. Measured on sin 3x + y² at 40 random sites (6 seeds),
    with a copy of one site moved by 1e-6 the default's max error grew 5–25 × (0.0024 →
    0.0225); at 1e-7 no shape was left at all. Without the copy the surface is the same as
    before to the last bit: no node set of the benchmark (benchmarks/RESULTS.md, "Coarse
    families", 29 sets) has a pair closer than 0.0025.

    Only stray copies are left out: where more than :data:`NEAR_DUPLICATE_SHARE` of the sites
    (and more than two) would go, the data are dense clusters, whose sites carry the local shape
    the global fit cannot resolve (three clusters of 25 sites 1e-4 across: the cubic fit's
    gradients are exact to 1e-10, a multiquadric through one site of each wrong by 3), and all
    are fitted, as before (no shape is then well conditioned, and ``auto`` takes the cubic fit)."""
    points, z = np.asarray(points, dtype=float), np.asarray(z, dtype=float)
    _refuse_too_many(len(points))  # the user's sites, before any are left out
    close = cKDTree(points).query_pairs(NEAR_DUPLICATE, output_type="ndarray")
    if len(close) == 0:
        return fit_multiquadric(points, z, rounding)
    partners: dict[int, list[int]] = {}
    for i, j in close.tolist():
        partners.setdefault(i, []).append(j)
        partners.setdefault(j, []).append(i)
    kept = np.zeros(len(points), dtype=bool)
    for i in np.lexsort((points[:, 1], points[:, 0])).tolist():  # kept unless close to a kept one
        kept[i] = not any(kept[j] for j in partners.get(i, ()))
    if np.count_nonzero(~kept) > max(2, NEAR_DUPLICATE_SHARE * len(points)):
        return fit_multiquadric(points, z, rounding)  # dense clusters, not stray copies: leave them be
    fit = fit_multiquadric(points[kept], z[kept], rounding)
    fit.sites, fit.kept = points, np.flatnonzero(kept)
    return fit


def fitted_function(triangulation: Triangulation, z: np.ndarray, max_sites: int = MAX_SITES) -> "MultiquadricFit | None":
    """The interpolant itself, values ``s(points)`` and ``s.gradient(points)`` at any unit points
    (the estimator's ``fitted``, for the full patch elements); ``None`` above ``max_sites``
    sites or where no shape is well conditioned (``auto`` then takes the cubic fit).

    It takes the fit :func:`estimate_multiquadric` just made for the same sites and values
    (one shape search per surface, not two), or fits them itself."""
    if triangulation.npoints > max_sites:
        return None
    points, z = np.ascontiguousarray(triangulation.unit_points, dtype=float), np.ascontiguousarray(z, dtype=float)
    with _KEPT_LOCK:
        fit = _KEPT.pop(_key(points, z), None)
    if isinstance(fit, IllConditionedError):  # the estimate found no shape either
        return None
    if fit is None:
        try:
            fit = fit_spread_out(points, z, float(site_rounding(triangulation).max()))
        except IllConditionedError:
            return None
    return fit


#: fits made by estimate_multiquadric, each taken (once) by fitted_function for the same inputs.
#: Taken, not looked up: a second estimate of the same data fits again (honest timings, and a
#: cache keyed by bytes would hide nothing else); a few are kept for estimates nobody follows up
_KEPT: "OrderedDict[bytes, MultiquadricFit | IllConditionedError]" = OrderedDict()
_KEPT_LOCK = threading.Lock()
_KEPT_MAX = 4


def _key(points: np.ndarray, z: np.ndarray) -> bytes:
    return b"%d|" % len(points) + points.tobytes() + z.tobytes()


def _fit_and_keep(points: np.ndarray, z: np.ndarray, rounding: float = 0.0) -> "MultiquadricFit":
    """:func:`fit_multiquadric`, kept for :func:`fitted_function` (its failure too, so ``auto``
    falling back to the cubic fit does not search the shapes a second time)."""
    points, z = np.ascontiguousarray(points, dtype=float), np.ascontiguousarray(z, dtype=float)
    try:
        fit = kept = fit_spread_out(points, z, rounding)
    except IllConditionedError as exc:
        fit, kept = None, exc
    with _KEPT_LOCK:
        _KEPT[_key(points, z)] = kept
        while len(_KEPT) > _KEPT_MAX:
            _KEPT.popitem(last=False)
    if fit is None:
        raise kept
    return fit


class MultiquadricFit:
    r"""A solved multiquadric interpolant: sites, shape ε, weights λ, polynomial tail and metric.

    ``metric`` (2, 2) is the linear map :math:`A` of the stretched interpolant (module
    docstring, "Straight fronts"): the kernel and the tail are evaluated at :math:`q = pA`, so
    :math:`\nabla_p s = A \nabla_q s` and :math:`\nabla_p^2 s = A \nabla_q^2 s A^T`.
    ``None`` is the identity, the plain isotropic interpolant (and no transform at all)."""

    def __init__(self, points: np.ndarray, shape: float, weights: np.ndarray, tail: np.ndarray, loo_rms: float,
                 metric: np.ndarray | None = None, tail_frame: TailFrame | None = None) -> None:
        self.points = points
        self.shape = shape
        self.weights = weights
        self.tail = tail  # coefficients of 1, r₁, r₂[, r₁², r₁r₂, r₂²] (tail_basis)
        self.loo_rms = loo_rms
        self.metric = metric
        #: the tail's coordinates ``r = (q − c) W`` of the metric's ``q`` (:func:`_tail_frame`);
        #: ``None``: ``r = q``
        self.tail_frame = tail_frame
        #: the sites in the metric's coordinates (the kernel's centres)
        self.centres = points if metric is None else points @ metric
        #: where :meth:`derivatives` is taken by default: the centres' sites, or every site when
        #: near-duplicates were left out of the fit (:func:`fit_spread_out`)
        self.sites: np.ndarray | None = None
        #: which of ``sites`` are the centres (indices, in the centres' order); ``None``: all
        self.kept: np.ndarray | None = None

    def _mapped(self, at: np.ndarray) -> np.ndarray:
        return at if self.metric is None else at @ self.metric

    def __call__(self, at: np.ndarray) -> np.ndarray:
        """Values of the interpolant at the points ``at`` (m, 2)."""
        rows = _rows_per_pass(len(self.points))
        if len(at) > rows:  # in passes: the temporaries are (rows, n, 2)
            return np.concatenate([self(at[i:i + rows]) for i in range(0, len(at), rows)])
        q = self._mapped(at)
        d = q[:, None, :] - self.centres[None, :, :]
        phi = np.sqrt(1.0 + self.shape**2 * (d * d).sum(axis=2))
        return phi @ self.weights + tail_basis(q, self.tail_frame)[:, : len(self.tail)] @ self.tail

    def gradient(self, at: np.ndarray) -> np.ndarray:
        """∇s (m, 2) at the points ``at`` (m, 2): :meth:`derivatives` without the Hessians."""
        at = np.asarray(at, dtype=float)
        rows = _rows_per_pass(len(self.points))
        if len(at) > rows:
            return np.concatenate([self.gradient(at[i:i + rows]) for i in range(0, len(at), rows)])
        q = self._mapped(at)
        px, py = self.centres[:, 0], self.centres[:, 1]
        eps2 = self.shape * self.shape
        # Σ_j λ_j (q − q_j) / φ_j = q Σ_j w_j − Σ_j w_j q_j with w_j = λ_j / φ_j: two products
        # (m, n) @ (n, ·) instead of an (m, n, 2) temporary
        w = 1.0 + eps2 * ((q[:, 0, None] - px) ** 2 + (q[:, 1, None] - py) ** 2)
        np.sqrt(w, out=w)
        np.divide(self.weights, w, out=w)
        gradients = eps2 * (q * w.sum(axis=1)[:, None] - w @ self.centres)
        self._add_tail_gradient(gradients, q)
        return gradients if self.metric is None else gradients @ self.metric.T

    def _add_tail_gradient(self, gradients: np.ndarray, q: np.ndarray) -> None:
        """``gradients += ∇_q`` of the tail at ``q`` (m, 2): ``∇_r`` itself, or ``W ∇_r`` in a frame."""
        t, frame = self.tail, self.tail_frame
        if frame is None:
            along, r = gradients, q  # added in place, the same sums as without frames
        else:
            along, r = np.zeros_like(q), (q - frame[0]) @ frame[1]
        along[:, 0] += t[1]
        along[:, 1] += t[2]
        if len(t) == 6:
            along[:, 0] += 2 * t[3] * r[:, 0] + t[4] * r[:, 1]
            along[:, 1] += t[4] * r[:, 0] + 2 * t[5] * r[:, 1]
        if frame is not None:
            gradients += along @ frame[1].T

    def _tail_hessian(self) -> np.ndarray:
        """``(T_xx, T_xy, T_yy)`` of the (quadratic) tail in ``q``: ``W H_r Wᵀ`` in a frame."""
        t = self.tail
        if self.tail_frame is None:
            return np.array([2 * t[3], t[4], 2 * t[5]])
        w = self.tail_frame[1]
        h = w @ np.array([[2 * t[3], t[4]], [t[4], 2 * t[5]]]) @ w.T
        return np.array([h[0, 0], h[0, 1], h[1, 1]])

    def derivatives(self, at: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """∇s (m, 2) and (s_xx, s_xy, s_yy) (m, 3) at the points ``at`` (m, 2), by default the
        sites (formulas in the module docstring)."""
        if at is None and self.sites is not None:
            at = self.sites
        q = self.centres if at is None else self._mapped(at)
        eps2 = self.shape * self.shape
        d = q[:, None, :] - self.centres[None, :, :]  # d_ij = q_i − q_j
        phi = np.sqrt(1.0 + eps2 * (d * d).sum(axis=2))
        lam_phi = self.weights[None, :] / phi  # λ_j / φ_ij
        gradients = eps2 * np.einsum("ij,ijd->id", lam_phi, d)
        lam_phi3 = lam_phi / (phi * phi)
        isotropic = eps2 * lam_phi.sum(axis=1)
        hessians = np.stack(
            [
                isotropic - eps2 * eps2 * np.einsum("ij,ij->i", lam_phi3, d[..., 0] ** 2),
                -eps2 * eps2 * np.einsum("ij,ij->i", lam_phi3, d[..., 0] * d[..., 1]),
                isotropic - eps2 * eps2 * np.einsum("ij,ij->i", lam_phi3, d[..., 1] ** 2),
            ],
            axis=1,
        )
        self._add_tail_gradient(gradients, q)
        if len(self.tail) == 6:
            hessians += self._tail_hessian()
        if self.metric is None:
            return gradients, hessians
        a = self.metric
        full = np.stack([hessians[:, [0, 1]], hessians[:, [1, 2]]], axis=1)  # (m, 2, 2)
        full = a @ full @ a.T
        return gradients @ a.T, np.column_stack([full[:, 0, 0], full[:, 0, 1], full[:, 1, 1]])


def _rows_per_pass(n: int) -> int:
    """Query points per pass of :meth:`MultiquadricFit.__call__` and ``gradient``: about 2²⁰
    (point, centre) pairs, so a 4-split's midpoints at 2000 sites stay at tens of MiB."""
    return max(1, (1 << 20) // max(n, 1))


def search_log_shape(score: Callable[[float], float]) -> None:
    """Minimise ``score(log ε)``: a geometric scan of ``SHAPE_SCAN`` shapes over ``SHAPE_RANGE``,
    then ``SHAPE_REFINE`` golden-section steps around the best, and ``SHAPE_EDGE`` bisection
    steps for the flat end of the shapes with a finite score. ``score`` keeps what it computed
    (the caller picks its best from there); it returns inf for an untrustworthy shape.

    Why the flat end: the well-conditioned shapes are one interval (see
    :func:`fit_multiquadric`), and the leave-one-out error can fall steeply as the shape flattens
    towards its end (the flat limit, where the interpolant tends to a polynomial one, Fornberg
    et al. 2004), so the scan, a factor 1.585 apart, can step from a shape well inside to one
    beyond it and miss a minimum that lies between. Measured (benchmarks/RESULTS.md, "Coarse
    families", follow-up 5): on uniform:50 ``rb-oscillating`` the scan's flattest accepted shape
    (1.59) has leave-one-out RMS 0.99, the end of the interval (1.15) 0.36, the sharp local
    minimum the scan found (7.3) 0.45; the end's surface has 0.43 × the grid RMS error.

    Raises
    ------
    IllConditionedError
        No shape of the scan gives a finite score.
    """
    scan = np.linspace(np.log(SHAPE_RANGE[0]), np.log(SHAPE_RANGE[1]), SHAPE_SCAN)
    # from the sharpest shape down: a score that knows a flatter shape is only worse conditioned
    # (see fit_multiquadric) can then reject the rest of the scan without solving
    errors = np.array([score(s) for s in scan[::-1]])[::-1]
    if not np.isfinite(errors).any():
        raise IllConditionedError(
            f"multiquadric: no shape parameter gives a system with reciprocal condition ≥ {MIN_RCOND:g} "
            "for these sites (are some of them nearly coincident, or all nearly on one line? For axes "
            "in different units, rescale=True); use 'cubic' or 'auto'"
        )
    best = int(np.argmin(errors))
    lo, hi = scan[max(best - 1, 0)], scan[min(best + 1, SHAPE_SCAN - 1)]
    golden = (np.sqrt(5.0) - 1.0) / 2.0
    a, b = hi - golden * (hi - lo), lo + golden * (hi - lo)
    for _ in range(SHAPE_REFINE):  # golden-section search for the minimum in [lo, hi]
        if score(a) <= score(b):
            hi, b = b, a
            a = hi - golden * (hi - lo)
        else:
            lo, a = a, b
            b = lo + golden * (hi - lo)
    flattest = int(np.argmax(np.isfinite(errors)))  # the flattest scanned shape with a finite score
    if flattest > 0:  # the interval ends between it and the (refused) next flatter one
        lo, hi = scan[flattest - 1], scan[flattest]
        for _ in range(SHAPE_EDGE):
            middle = 0.5 * (lo + hi)
            if np.isfinite(score(middle)):
                hi = middle
            else:
                lo = middle


def fit_multiquadric(points: np.ndarray, z: np.ndarray, rounding: float = 0.0) -> MultiquadricFit:
    """Solve for the interpolant with the cross-validated shape (see the module docstring).

    The system is set up with the sites in (x, y) order, whatever order they come in, so the
    fit is a function of the set of sites: the dense factorisation's rounding (up to 5e-8 of
    the data on a 20 × 14 lattice) no longer depends on the input order, and a tile that holds
    the same sites in another order gets the same interpolant. Its dense solves run on one BLAS
    thread (:mod:`engine.blas_threads`). ``rounding``: the rounding of the sites' coordinates in
    the units of ``points`` (:func:`engine.triangulation.site_rounding`), below which sites off
    a conic are on it (:func:`_tail_columns`)."""
    points, z = np.asarray(points, dtype=float), np.asarray(z, dtype=float)
    order = np.lexsort((points[:, 1], points[:, 0]))
    if np.all(order[1:] > order[:-1]):
        with one_blas_thread():
            return _fit_in_order(points, z, rounding)
    with one_blas_thread():
        fit = _fit_in_order(points[order], z[order], rounding)
    back = np.empty_like(order)
    back[order] = np.arange(len(order))
    return MultiquadricFit(points, fit.shape, fit.weights[back], fit.tail, fit.loo_rms, fit.metric, fit.tail_frame)


def _refuse_too_many(n: int) -> None:
    if n > MAX_SITES:
        raise ValueError(
            f"the multiquadric estimator solves one dense system over all sites and is meant for "
            f"up to {MAX_SITES} sites; got {n}. Use 'cubic' (or 'auto', which switches to it)"
        )


def _fit_in_order(points: np.ndarray, z: np.ndarray, rounding: float = 0.0) -> MultiquadricFit:
    """:func:`fit_multiquadric` for sites in the order given."""
    n = len(points)
    _refuse_too_many(n)
    squared = ((points[:, None, :] - points[None, :, :]) ** 2).sum(axis=2)
    frame = _tail_frame(points)
    tail = _tail_columns(points, frame, rounding)
    rhs = np.concatenate([z, np.zeros(tail.shape[1])])
    tried: dict[float, tuple[float, np.ndarray] | None] = {}
    # The well-conditioned shapes are one interval: flattening the shape (ε → 0) only worsens
    # the conditioning (the smallest eigenvalue of Φ on Pᵀ's null space falls like a power of
    # ε, Schaback 1995), and where the tail is nearly degenerate (sites nearly on a line) a
    # sharp shape's large Φ swamps it, so conditioning rises, then falls, as ε decreases. A
    # shape flatter than an ill-conditioned one that is itself flatter than a well-conditioned
    # one is therefore ill-conditioned, and is rejected without a factorisation. Measured:
    # 120-200 shapes over SHAPE_RANGE on table1, halton:64/100/250, uniform:50/300,
    # clustered:60, scipy's 904 dense sites and 192 degenerate sets (tests/engine/
    # test_degenerate.py's kinds, 4-30 sites): the accepted shapes are one interval on every
    # set. At 904 sites 13 of the 16 scanned shapes lie below it.
    sharpest_accepted, ruled_out = [-np.inf], [-np.inf]  # log shapes

    def loo(log_shape: float) -> float:
        """Rippa's leave-one-out RMS error for ε = exp(log_shape); inf if untrustworthy."""
        if log_shape not in tried:
            factored = None if log_shape <= ruled_out[0] else _factor(squared, tail, float(np.exp(log_shape)))
            if factored is None:  # ill-conditioned (not: no site can be left out, below)
                if log_shape < sharpest_accepted[0]:
                    ruled_out[0] = max(ruled_out[0], log_shape)
                tried[log_shape] = None
            else:
                sharpest_accepted[0] = max(sharpest_accepted[0], log_shape)
                tried[log_shape] = _rms(_loo_from_factor(*factored, rhs, n))
        result = tried[log_shape]
        return np.inf if result is None else result[0]

    search_log_shape(loo)
    log_shape = min((s for s in tried if tried[s] is not None), key=lambda s: tried[s][0])
    loo_rms, solution = tried[log_shape]
    fit = MultiquadricFit(points, float(np.exp(log_shape)), solution[:n], solution[n:], loo_rms, tail_frame=frame)
    return _stretched(fit, z)


def front_direction(gradients: np.ndarray) -> tuple[float, np.ndarray]:
    r"""The anisotropy :math:`(\lambda_1 - \lambda_2) / (\lambda_1 + \lambda_2)` of the
    gradients' structure tensor :math:`\sum_i \nabla s_i \nabla s_i^T` (1: the data vary in
    one direction only; 0: alike in all), and its eigenvectors as columns, the direction
    *along* the front (the smaller eigenvalue) first."""
    scale = np.abs(gradients).max(initial=0.0)
    if not (np.isfinite(scale) and scale > 0):  # flat (or unusable) data: no direction at all
        return 0.0, np.eye(2)
    unit = gradients / scale  # the tensor of unscaled gradients of 1e200 would overflow
    values, vectors = np.linalg.eigh(unit.T @ unit)
    return float((values[1] - values[0]) / values.sum()), vectors


def _stretched(fit: MultiquadricFit, z: np.ndarray) -> MultiquadricFit:
    """The isotropic ``fit``, or the interpolant stretched along a straight front where the data
    have one and Rippa's leave-one-out error says the stretch predicts better (module
    docstring, "Straight fronts")."""
    anisotropy, vectors = front_direction(fit.gradient(fit.points))
    if anisotropy < ANISOTROPY:
        return fit
    n, best = len(fit.points), fit
    rhs = np.concatenate([z, np.zeros(len(fit.tail))])
    along, across = (fit.points @ vectors).T
    along_squared = (along[:, None] - along[None, :]) ** 2
    across_squared = (across[:, None] - across[None, :]) ** 2
    for stretch in STRETCHES:
        metric = vectors * np.array([stretch, 1.0])  # = V diag(stretch, 1): shorten the along-front axis
        squared = stretch * stretch * along_squared + across_squared  # |(p_i − p_j) A|²
        frame = _tail_frame(fit.points @ metric)
        tail = tail_basis(fit.points @ metric, frame)[:, : len(fit.tail)]
        solved = _rms(loo_errors(squared, tail, rhs, fit.shape))
        if solved is not None and solved[0] < best.loo_rms:
            best = MultiquadricFit(fit.points, fit.shape, solved[1][:n], solved[1][n:], solved[0], metric, frame)
    return best


def _quadratic_basis(points: np.ndarray) -> np.ndarray:
    """(m, 6) columns ``1, x, y, x², xy, y²`` at the points (m, 2); the linear tail is the first 3."""
    x, y = points[:, 0], points[:, 1]
    return np.column_stack([np.ones_like(x), x, y, x * x, x * y, y * y])


def _tail_columns(points: np.ndarray, frame: TailFrame | None = None, rounding: float = 0.0) -> np.ndarray:
    """The polynomial tail at the sites, in the coordinates of ``frame`` (:func:`tail_basis`):
    quadratic if the sites are unisolvent for it, else linear.

    Unisolvent: the quadratic columns' singular-value ratio above ``TAIL_RCOND`` and above
    ``FLAT_ULPS`` × the coordinates' ``rounding``, within which sites off a conic are on it. 41
    sites on a line 1e-3 long at an offset of 4.5e5 (rounding 1e-7 of the extent) and one off
    it are on a conic (the line and one through the apex) to rounding; their ratio, 7.7e-8,
    passed 1e-8, the conic's coefficient was set by the rounding, and the slopes were 2.9e3 where
    the data's are 3, the surface 144 off with the data in a range of 1.3 (now 3.0 and 0.69)."""
    quadratic = tail_basis(points, frame)
    if len(points) >= 6:
        singular = np.linalg.svd(quadratic, compute_uv=False)
        if singular[-1] > max(TAIL_RCOND, FLAT_ULPS * rounding) * singular[0]:
            return quadratic
    return quadratic[:, :3]


#: the smallest singular-value ratio of the quadratic tail's columns at the sites that keeps it
#: (:func:`_tail_columns`; else a linear tail)
TAIL_RCOND = 1e-8


#: ``(c, W)``: the tail's coordinates are ``r = (q − c) W``
TailFrame = tuple[np.ndarray, np.ndarray]


def _tail_frame(points: np.ndarray) -> TailFrame | None:
    """The sites' principal axes scaled to unit spread, ``(c, W)``, where their spreads differ by
    more than :data:`TAIL_FRAME_ASPECT` (module docstring, "Elongated sites"); else ``None``,
    the unit coordinates themselves."""
    centre = points.mean(axis=0)
    _, spread, axes = np.linalg.svd(points - centre, full_matrices=False)
    if len(spread) < 2 or not spread[1] * TAIL_FRAME_ASPECT < spread[0]:
        return None
    if not spread[1] > 0:  # collinear: nothing to balance (the tail drops to a plane anyway)
        return None
    return centre, axes.T / (spread / np.sqrt(len(points)))


def tail_basis(points: np.ndarray, frame: TailFrame | None = None) -> np.ndarray:
    """(m, 6) columns ``1, r₁, r₂, r₁², r₁r₂, r₂²`` of the frame's coordinates ``r`` of the
    points (the unit coordinates where ``frame`` is ``None``); a linear tail is the first 3."""
    return _quadratic_basis(points if frame is None else (points - frame[0]) @ frame[1])


def _solve(squared: np.ndarray, tail: np.ndarray, rhs: np.ndarray, shape: float) -> tuple[float, np.ndarray] | None:
    """``(loo_rms, c)`` for one shape; ``None`` when it is not well conditioned."""
    return _rms(loo_errors(squared, tail, rhs, shape))


def _rms(solved: tuple[np.ndarray, np.ndarray] | None) -> tuple[float, np.ndarray] | None:
    """``(loo_rms, c)`` from ``(errors, c)``; ``None`` stays ``None``."""
    if solved is None:
        return None
    errors, solution = solved
    return float(np.sqrt(np.mean(errors * errors))), solution


def loo_errors(squared: np.ndarray, tail: np.ndarray, rhs: np.ndarray,
               shape: float) -> tuple[np.ndarray, np.ndarray] | None:
    """Rippa's leave-one-out errors ``eₖ = cₖ / (M⁻¹)ₖₖ`` and the coefficients ``c`` for one shape,
    via a symmetric indefinite (Bunch–Kaufman) factorisation and inverse; ``None`` when its
    reciprocal condition is below ``MIN_RCOND`` (or no site can be left out)."""
    factored = _factor(squared, tail, shape)
    return None if factored is None else _loo_from_factor(*factored, rhs, len(squared))


def _factor(squared: np.ndarray, tail: np.ndarray, shape: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The Bunch–Kaufman factor and pivots of the bordered system for one shape; ``None`` when its
    reciprocal condition is below ``MIN_RCOND``."""
    n, m = len(squared), tail.shape[1]
    # Built in Fortran order (the system is symmetric, so it is its own transpose) and in place,
    # so LAPACK factors it where it lies instead of copying 7 MB at 904 sites
    system = np.zeros((n + m, n + m), order="F")
    block = system[:n, :n]
    np.multiply(squared, shape * shape, out=block)
    block += 1.0
    np.sqrt(block, out=block)
    system[:n, n:] = tail
    system[n:, :n] = tail.T
    norm = np.abs(system).sum(axis=0).max()
    lwork = int(lapack.dsytrf_lwork(n + m)[0])
    factor, pivots, info = lapack.dsytrf(system, lower=1, lwork=max(lwork, 1), overwrite_a=1)
    if info != 0:
        return None
    rcond, info = lapack.dsycon(factor, pivots, norm, lower=1)
    if info != 0 or not rcond >= MIN_RCOND:
        return None
    return factor, pivots


def _loo_from_factor(factor: np.ndarray, pivots: np.ndarray, rhs: np.ndarray,
                     n: int) -> tuple[np.ndarray, np.ndarray] | None:
    """:func:`loo_errors` from the factor: ``None`` when a diagonal entry of ``M⁻¹`` is 0 (no site
    can be left out, e.g. three sites and a plane tail) or the solution is not finite."""
    # c = M⁻¹ (z, 0) by a solve with the factor (backward stable, not a product with the
    # inverse); the diagonal of M⁻¹ from the same factor by dsytri. Solving M X = I for it
    # instead (dsytrs with n + m right-hand sides, a rank-1 update per column, memory bound)
    # took 1.1 s of each shape's 1.2 s at 904 sites; dsytri takes 34 ms, and the two diagonals
    # agree to rounding (relative 4e-9 at reciprocal condition 1e-10)
    solution, info = lapack.dsytrs(factor, pivots, rhs, lower=1)
    if info != 0:
        return None
    inverse, info = lapack.dsytri(factor, pivots, lower=1, overwrite_a=1)
    if info != 0:
        return None
    diagonal = np.diag(inverse)[:n]
    if np.any(diagonal == 0) or not np.all(np.isfinite(solution)):
        return None
    return solution[:n] / diagonal, solution
