"""Many small weighted least-squares problems solved at once by Householder QR.

Every derivative estimator fits a low-degree polynomial to each site's neighbourhood: one
problem ``min_c ‖W^½ (A c − b)‖₂`` per site, with ``A`` of shape (m, k), m ≈ 6–25 rows and
k ≤ 9 unknowns. ``numpy.linalg.qr`` handles a stack of them but pays a LAPACK call per matrix
(≈ 14 µs each, 14 s for a million sites); the normal equations ``AᵀWA c = AᵀWb`` are fast but
square the condition number. Here the Householder reflections are applied to *all* problems of
a chunk at once, with the problem index as the last (contiguous) axis, so each step is a handful
of vectorised numpy operations and the solution is as stable as LAPACK's ``gels``.

For column j the reflection ``H = I − 2vvᵀ/(vᵀv)``, ``v = x − α e₁``, ``α = −sign(x₁)‖x‖``
zeroes ``x = A[j:, j]`` below the diagonal; it is applied to the remaining columns and to ``b``.
Back substitution on ``R`` then gives ``c``. Rows of weight 0 (padding for neighbourhoods of
different sizes) are zero rows and change nothing.

The reciprocal condition estimate ``min|R_jj| / max|R_jj|`` is returned so callers can detect
rank-deficient neighbourhoods (e.g. collinear neighbours) and enlarge them; on request, the
standard errors of the leading coefficients (the gradient of a local fit), from ``R`` and the
residual ``Qᵀb`` below row k, which the factorisation has already.
"""

from __future__ import annotations

import numpy as np

#: problems solved per vectorised pass; small enough to stay in cache (measured fastest: 1024)
CHUNK = 1024


def solve_stacked(design: np.ndarray, rhs: np.ndarray, weights: np.ndarray | None = None,
                  spread: int = 0, covariance: bool = False) -> tuple[np.ndarray, ...]:
    """Solve ``min ‖√w (A c − b)‖`` for every problem of a stack.

    Parameters
    ----------
    design: (n, m, k) matrices ``A``.
    rhs: (n, m) right-hand sides ``b``.
    weights: (n, m) non-negative row weights ``w`` (``None``: all ones).
    spread: how many leading coefficients to give standard errors for (0: none, and only two
        arrays are returned).
    covariance: return the covariance (n, spread, spread) of those coefficients instead of their
        standard errors (its diagonal's square roots): for the error of a combination of them,
        such as the gradient of a fit made in other coordinates.

    Returns
    -------
    coef: (n, k) least-squares solutions (0 where a problem is singular).
    rcond: (n,) reciprocal condition estimates of ``√w A`` (0 when singular).
    errors: (n, spread), only if ``spread``: the standard errors ``σ̂ ‖row i of R⁻¹‖`` =
        ``σ̂ √((AᵀWA)⁻¹)_ii`` of the first ``spread`` coefficients, with ``σ̂²`` the weighted
        residual over its degrees of freedom (rows that carry data, ``LIVE_WEIGHT``, minus k,
        at least 1): how far
        the problem's own misfit, amplified by its conditioning, leaves each coefficient
        uncertain (0 for a fit that reproduces its data).

    >>> A = np.array([[[1., 0], [0, 1], [1, 1]]]); b = np.array([[1., 2, 3]])
    >>> np.round(solve_stacked(A, b)[0], 12).tolist()
    [[1.0, 2.0]]
    """
    design = np.asarray(design, dtype=float)
    rhs = np.asarray(rhs, dtype=float)
    n, m, k = design.shape
    if m < k:
        raise ValueError(f"each least-squares problem needs at least {k} rows, got {m}")
    coef = np.empty((n, k))
    rcond = np.empty(n)
    errors = np.empty((n, spread, spread) if covariance else (n, spread))
    for start in range(0, n, CHUNK):
        stop = min(start + CHUNK, n)
        # copies, always: the solve works in place, and for a chunk of one problem the moved
        # axes are already contiguous, so ascontiguousarray would hand back the caller's
        # arrays (lsq then read its invariant condition from a design overwritten by R)
        a = np.array(np.moveaxis(design[start:stop], 0, -1), order="C")  # (m, k, c)
        b = np.array(rhs[start:stop].T, order="C")  # (m, c)
        if weights is not None:
            root = np.sqrt(np.asarray(weights[start:stop], dtype=float).T)
            a *= root[:, None, :]
            b *= root
        live = _live_rows(design[start:stop], None if weights is None else weights[start:stop]) if spread else None
        coef[start:stop], rcond[start:stop], errors[start:stop] = _householder_solve(a, b, spread, live, covariance)
    if spread:
        return coef, rcond, errors
    return coef, rcond


#: rows weighing less than this fraction of their problem's heaviest count as padding in the
#: residual's degrees of freedom: a neighbour tied with the weight radius has a weight of rounding
#: size (1e-30), present or not as rounding falls, and a rotation of co-circular sites then moved
#: the degrees of freedom by one (and a fit's standard error by 7 %, matplotlib's rotation case)
LIVE_WEIGHT = 1e-10


def _live_rows(design: np.ndarray, weights: np.ndarray | None) -> np.ndarray:
    """Rows (c,) of each problem that carry data: weight above ``LIVE_WEIGHT`` of the heaviest
    and a design row that is not all zero."""
    live = np.any(design != 0, axis=2)
    if weights is not None:
        weights = np.asarray(weights, dtype=float)
        live &= weights > LIVE_WEIGHT * weights.max(axis=1, keepdims=True)
    return np.count_nonzero(live, axis=1)


def _householder_solve(a: np.ndarray, b: np.ndarray, spread: int = 0, live: np.ndarray | None = None,
                       covariance: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """QR-solve the stack ``a`` (m, k, c), ``b`` (m, c) in place; return (c, k), (c,) and the
    standard errors (c, spread) of the first ``spread`` coefficients (their covariance
    (c, spread, spread) with ``covariance``)."""
    m, k, c = a.shape
    diag = np.empty((k, c))
    tiny = np.finfo(float).tiny
    for j in range(k):
        x = a[j:, j, :]  # (m - j, c) view
        norm = np.sqrt(np.einsum("ic,ic->c", x, x))
        alpha = np.where(x[0] >= 0, -norm, norm)
        v = x.copy()
        v[0] -= alpha
        vnorm2 = np.einsum("ic,ic->c", v, v)
        scale = np.where(vnorm2 > tiny, 2.0 / np.maximum(vnorm2, tiny), 0.0)
        if j + 1 < k:
            rest = a[j:, j + 1 :, :]
            proj = np.einsum("ic,ijc->jc", v, rest) * scale
            rest -= v[:, None, :] * proj[None, :, :]
        proj_b = np.einsum("ic,ic->c", v, b[j:]) * scale
        b[j:] -= v * proj_b
        diag[j] = alpha
    absdiag = np.abs(diag)
    biggest = absdiag.max(axis=0)
    rcond = np.where(biggest > 0, absdiag.min(axis=0) / np.where(biggest > 0, biggest, 1.0), 0.0)
    # Back substitution R c = Qᵀ b, guarding singular problems (their rcond is ~0 anyway).
    safe = np.where(absdiag > biggest * 1e-14, diag, np.inf)
    coef = np.empty((k, c))
    for j in range(k - 1, -1, -1):
        acc = b[j].copy()
        if j + 1 < k:
            acc -= np.einsum("jc,jc->c", a[j, j + 1 :, :], coef[j + 1 :])
        coef[j] = acc / safe[j]
    errors = np.zeros((c, spread, spread) if covariance else (c, spread))
    if spread:
        # row i of R⁻¹ is yᵀ with Rᵀ y = e_i (forward substitution); the coefficient's standard
        # error is ‖row‖ · ‖residual‖ / √(rows − k), the residual being Qᵀb below row k
        sigma = np.sqrt(np.einsum("ic,ic->c", b[k:], b[k:]) / np.maximum(live - k, 1))
        rows = np.zeros((spread, k, c))
        for i in range(spread):
            y = rows[i]
            for j in range(k):
                acc = (1.0 if i == j else 0.0) - (np.einsum("lc,lc->c", a[:j, j, :], y[:j]) if j else 0.0)
                y[j] = acc / safe[j]
            if not covariance:
                errors[:, i] = np.sqrt(np.einsum("jc,jc->c", y, y)) * sigma
        if covariance:  # σ̂² (R⁻¹ R⁻ᵀ) restricted to the leading coefficients
            errors[:] = np.einsum("ijc,ljc->cil", rows, rows) * (sigma * sigma)[:, None, None]
    return coef.T, rcond, errors
