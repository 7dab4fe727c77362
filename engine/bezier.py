r"""Cubic Bézier triangles: barycentric coordinates, Bernstein polynomials and three patch schemes.

Everything here works in the triangulation's *unit* coordinates and is vectorised over all
triangles (arrays of shape (ntri, 3, ...)) or all query points (shape (m, ...)) at once.

Barycentric coordinates
    A point :math:`P` of the triangle :math:`V_1V_2V_3` is :math:`P = uV_1 + vV_2 + wV_3` with
    :math:`u + v + w = 1` (Awang & Rahma, Eq. 9–11): a 3×3 linear system solved by Cramer's rule.

Cubic Bézier triangle (Farin 1986, "Triangular Bernstein–Bézier patches", CAGD 3, 83)
    .. math::

        P(u, v, w) = \sum_{i+j+k=3} b_{ijk}\, B^3_{ijk}(u, v, w), \qquad
        B^3_{ijk} = \frac{3!}{i!\,j!\,k!}\, u^i v^j w^k .

    The ten ordinates are stored in the order of :data:`CUBIC_INDICES`
    (``b300 b030 b003 b210 b201 b120 b021 b102 b012 b111``). With vertex values :math:`f_a` and
    gradients :math:`g_a`, the nine *boundary* ordinates of every scheme are

    .. math::

        b_{300} = f_1, \quad b_{210} = f_1 + g_1\cdot(V_2 - V_1)/3, \quad
        b_{201} = f_1 + g_1\cdot(V_3 - V_1)/3, \quad \dots

    (the edge ordinates next to a vertex lie in its tangent plane), so two triangles sharing an
    edge share its cubic: every scheme is at least C0. The schemes differ in the interior:

    ``bezier``
        one cubic per triangle with :math:`b_{111}` from the quadratic-precision rule
        (:func:`quadratic_precision_interior`); C0 only.
    ``bezier-c1``
        Goodman & Said (1991): a rational blend of three cubics, each with its own
        :math:`b_{111}` making one cross-boundary derivative linear (along scipy's
        affine-invariant centroid directions); C1.
    ``clough-tocher``
        the Clough–Tocher split into three cubic micro-triangles, with scipy's affine-invariant
        cross-boundary directions; C1.

Derivatives
    The gradient of a function :math:`F(\lambda_1, \lambda_2, \lambda_3)` of the barycentric
    coordinates is :math:`\nabla P = \sum_a \partial_a F\, \nabla\lambda_a`, where the
    :math:`\nabla\lambda_a` are constant on a triangle and sum to zero. For a cubic, two steps
    of de Casteljau's algorithm give the three linear ordinates :math:`b^{(2)}_a` with
    :math:`\partial_a P = 3 b^{(2)}_a` and :math:`P = \sum_a \lambda_a b^{(2)}_a`
    (:func:`evaluate_cubic`), so values and gradients come from the same few passes.

Values only
    Views and reports need no gradients. ``values_bezier`` & co. skip them and, for runs of
    points in one triangle (grid nodes come grouped by triangle), convert each triangle's cubic
    once to its power form in :math:`(v, w)` and evaluate it by Horner's rule
    (:func:`cubic_power_form`): 18 operations a point instead of de Casteljau's 50.

Storage
    :func:`build_bezier` & co. return a :class:`ControlNet`: the ordinates (ntri, 10 | 12 | 19)
    and the two barycentric gradients :math:`\nabla v, \nabla w` (ntri, 4) per triangle, all
    float64 in column-major order. Evaluation gathers one column at a time for the queried
    triangles, which leaves every array pass contiguous (an (m, 10) row gather followed by
    strided column arithmetic or a transpose costs several times more at m ~ 1e6).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from math import factorial
from typing import TYPE_CHECKING, Callable, Sequence

import numpy as np

from engine.triangulation import mesh_neighbors, readonly

if TYPE_CHECKING:  # pragma: no cover - typing only
    from engine.triangulation import Triangulation
    from engine.types import FittedFunction

#: Multi-indices (i, j, k) of the cubic ordinates b_ijk, in storage order.
CUBIC_INDICES: tuple[tuple[int, int, int], ...] = (
    (3, 0, 0), (0, 3, 0), (0, 0, 3),
    (2, 1, 0), (2, 0, 1), (1, 2, 0), (0, 2, 1), (1, 0, 2), (0, 1, 2),
    (1, 1, 1),
)
QUADRATIC_INDICES: tuple[tuple[int, int, int], ...] = (
    (2, 0, 0), (0, 2, 0), (0, 0, 2), (1, 1, 0), (1, 0, 1), (0, 1, 1),
)
LINEAR_INDICES: tuple[tuple[int, int, int], ...] = ((1, 0, 0), (0, 1, 0), (0, 0, 1))

_CUBIC = {index: column for column, index in enumerate(CUBIC_INDICES)}
_B111 = _CUBIC[(1, 1, 1)]

#: Below this weight sum the Goodman–Said blend is replaced by its limit (the vertex data).
_BLEND_TINY = float(np.sqrt(np.finfo(float).tiny))


def _index(*parts: tuple[int, int], size: int = 3) -> tuple[int, ...]:
    """Multi-index with weight w at slot s for each (s, w) in ``parts``: _index((0, 2), (1, 1)) = (2, 1, 0)."""
    index = [0] * size
    for slot, weight in parts:
        index[slot] += weight
    return tuple(index)


def _raise_table(lower, upper) -> np.ndarray:
    """``table[beta, a]`` = position in ``upper`` of the multi-index ``beta + e_a``."""
    position = {index: column for column, index in enumerate(upper)}
    return np.array(
        [[position[tuple(p + (b == a) for b, p in enumerate(beta))] for a in range(3)] for beta in lower]
    )


_STEP_3_TO_2 = _raise_table(QUADRATIC_INDICES, CUBIC_INDICES)  # (6, 3)
_STEP_2_TO_1 = _raise_table(LINEAR_INDICES, QUADRATIC_INDICES)  # (3, 3)


# --------------------------------------------------------------------------------------------
# Barycentric coordinates
# --------------------------------------------------------------------------------------------


def barycentric(points_xy: np.ndarray, triangle_vertices: np.ndarray) -> np.ndarray:
    r"""Barycentric coordinates of points in triangles, by Cramer's rule (Awang & Rahma, Eq. 9–11).

    Solving

    .. math::

        \begin{pmatrix} 1 & 1 & 1 \\ x_1 & x_2 & x_3 \\ y_1 & y_2 & y_3 \end{pmatrix}
        \begin{pmatrix} u \\ v \\ w \end{pmatrix} =
        \begin{pmatrix} 1 \\ x \\ y \end{pmatrix}

    by Cramer's rule gives :math:`u = \Delta_u / \Delta` etc., where :math:`\Delta` is the
    determinant of the matrix and :math:`\Delta_u` that with its first column replaced by the
    right-hand side. Expanded, :math:`\Delta = x_1y_2 + x_2y_3 + x_3y_1 - x_2y_1 - x_3y_2 - x_1y_3`
    and :math:`\Delta_u = (x_2y_3 - y_2x_3) - x(y_3 - y_2) + y(x_3 - x_2)`, as in the paper.
    (The paper's printed numerator for :math:`v` has the opposite sign; the correct one is
    :math:`\Delta_v = -(x_1y_3 - y_1x_3) + x(y_3 - y_1) - y(x_3 - x_1)`.)

    The determinants are evaluated with the query point subtracted first,
    :math:`\Delta_u = (x_2 - x)(y_3 - y) - (x_3 - x)(y_2 - y)`, which is the same polynomial but
    does not lose digits to the cancellation of the products :math:`x_iy_j` on small triangles.

    Parameters
    ----------
    points_xy : (..., 2) array
    triangle_vertices : (..., 3, 2) array, broadcast against ``points_xy``.

    Returns
    -------
    (..., 3) array ``(u, v, w)``; they sum to 1 up to rounding.

    >>> barycentric(np.array([[0.25, 0.25]]), np.array([[[0., 0.], [1., 0.], [0., 1.]]]))
    array([[0.5 , 0.25, 0.25]])
    """
    p = np.asarray(points_xy, dtype=float)
    v = np.asarray(triangle_vertices, dtype=float)
    dx = v[..., 0] - p[..., None, 0]  # (..., 3) vertex minus point
    dy = v[..., 1] - p[..., None, 1]
    # Delta_a: the doubled signed area of the triangle with vertex a replaced by the point.
    du = dx[..., 1] * dy[..., 2] - dx[..., 2] * dy[..., 1]
    dv = dx[..., 2] * dy[..., 0] - dx[..., 0] * dy[..., 2]
    dw = dx[..., 0] * dy[..., 1] - dx[..., 1] * dy[..., 0]
    delta = _doubled_area(v)
    # Normalise by the sum of the numerators where it agrees with Δ: both are Δ in exact
    # arithmetic, but the sum makes the coordinates add up to 1 to rounding, so a site of a
    # thin triangle gets exactly (0, 1, 0) (two numerators are exactly 0 there) instead of
    # (0, 1 - 5e-10, 0) when Δ of a triangle 1e-8 wide carries its own rounding. Far from the
    # triangle the sum cancels, so Δ stays there.
    total = du + dv + dw
    close = np.abs(total - delta) <= 1e-6 * np.abs(delta)
    delta = np.where(close, total, delta)
    return np.stack([du, dv, dw], axis=-1) / delta[..., None]


def _doubled_area(vertices: np.ndarray) -> np.ndarray:
    """Determinant Δ of Eq. 11: twice the signed area, positive for counter-clockwise vertices."""
    e1 = vertices[..., 1, :] - vertices[..., 0, :]
    e2 = vertices[..., 2, :] - vertices[..., 0, :]
    return e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0]


def barycentric_gradients(triangle_vertices: np.ndarray) -> np.ndarray:
    r"""The constant gradients :math:`\nabla\lambda_a = \partial(u, v, w)/\partial(x, y)`.

    Differentiating Cramer's formulas of :func:`barycentric`:

    .. math::

        \nabla u = (y_2 - y_3,\; x_3 - x_2)/\Delta, \quad
        \nabla v = (y_3 - y_1,\; x_1 - x_3)/\Delta, \quad
        \nabla w = (y_1 - y_2,\; x_2 - x_1)/\Delta .

    :math:`\nabla\lambda_a` is the inward normal of the edge opposite vertex :math:`a` divided
    by the triangle's height over that edge; the three sum to zero. Returns (..., 3, 2).
    """
    v = np.asarray(triangle_vertices, dtype=float)
    x1, x2, x3 = v[..., 0, 0], v[..., 1, 0], v[..., 2, 0]
    y1, y2, y3 = v[..., 0, 1], v[..., 1, 1], v[..., 2, 1]
    inverse = 1.0 / ((x2 - x1) * (y3 - y1) - (y2 - y1) * (x3 - x1))  # 1 / Δ
    out = np.empty(v.shape)
    # one column at a time: (ntri, 3, 2) fancy indexing would copy every operand
    out[..., 0, 0] = (y2 - y3) * inverse
    out[..., 1, 0] = (y3 - y1) * inverse
    out[..., 2, 0] = (y1 - y2) * inverse
    out[..., 0, 1] = (x3 - x2) * inverse
    out[..., 1, 1] = (x1 - x3) * inverse
    out[..., 2, 1] = (x2 - x1) * inverse
    return out


# --------------------------------------------------------------------------------------------
# Cubic Bernstein polynomials
# --------------------------------------------------------------------------------------------


def cubic_bernstein_basis(bary: np.ndarray) -> np.ndarray:
    r"""The ten cubic Bernstein polynomials :math:`B^3_{ijk} = \frac{3!}{i!j!k!}u^iv^jw^k`.

    Returns (m, 10) in the order of :data:`CUBIC_INDICES`; the rows sum to
    :math:`(u + v + w)^3 = 1`. (Evaluation uses :func:`evaluate_cubic`, which needs no basis.)
    """
    bary = np.asarray(bary, dtype=float)
    columns = [
        factorial(3) // (factorial(i) * factorial(j) * factorial(k))
        * bary[:, 0] ** i * bary[:, 1] ** j * bary[:, 2] ** k
        for i, j, k in CUBIC_INDICES
    ]
    return np.stack(columns, axis=1)


def evaluate_cubic(ordinates: np.ndarray, bary: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r"""Value and barycentric partial derivatives of cubic Bézier triangles, by de Casteljau.

    One de Casteljau step replaces the ordinates of degree :math:`n` by those of degree
    :math:`n - 1`, :math:`b^{(1)}_\beta = u\,b_{\beta+e_1} + v\,b_{\beta+e_2} + w\,b_{\beta+e_3}`.
    After two steps the three linear ordinates satisfy

    .. math::

        \frac{\partial P}{\partial \lambda_a} = 3\, b^{(2)}_{e_a}, \qquad
        P = \sum_a \lambda_a\, b^{(2)}_{e_a}

    (the partials are those of the homogeneous form, Farin 1986, §2), so no (m, 10) basis
    array is needed.

    Parameters
    ----------
    ordinates : (m, 10) array in :data:`CUBIC_INDICES` order.
    bary : (m, 3) barycentric coordinates.

    Returns
    -------
    values (m,), partials (m, 3).

    >>> b = np.zeros((1, 10)); b[0, 0] = 1.0          # P = u**3
    >>> evaluate_cubic(b, np.array([[0.5, 0.25, 0.25]]))
    (array([0.125]), array([[0.75, 0.  , 0.  ]]))
    """
    ordinates = np.asarray(ordinates, dtype=float)
    bary = np.asarray(bary, dtype=float)
    values, partials = _cubic_rows(np.ascontiguousarray(ordinates.T), np.ascontiguousarray(bary.T))
    return values, partials.T


def _cubic_rows(ordinates: np.ndarray, lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`evaluate_cubic` on row-major data: ordinates (10, m), lam (3, m) -> (m,), (3, m)."""
    values, linear = _cubic_value_rows(ordinates, lam)
    linear *= 3.0
    return values, linear


def _cubic_value_rows(ordinates: np.ndarray, lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two de Casteljau steps: values (m,) and the linear ordinates :math:`b^{(2)}` (3, m)."""
    quadratic = _de_casteljau_step(ordinates, lam, _STEP_3_TO_2)
    linear = _de_casteljau_step(quadratic, lam, _STEP_2_TO_1)
    del quadratic
    values = linear[0] * lam[0]
    values += linear[1] * lam[1]
    values += linear[2] * lam[2]
    return values, linear


def _de_casteljau_step(ordinates: np.ndarray, lam: np.ndarray, table: np.ndarray) -> np.ndarray:
    out = np.empty((len(table), lam.shape[1]))
    scratch = np.empty(lam.shape[1])
    for row, (a, b, c) in enumerate(table):  # 6 or 3 fixed rows, each one vector operation
        np.multiply(ordinates[a], lam[0], out=out[row])
        out[row] += np.multiply(ordinates[b], lam[1], out=scratch)
        out[row] += np.multiply(ordinates[c], lam[2], out=scratch)
    return out


# --------------------------------------------------------------------------------------------
# Values only: the power form of a cubic, for runs of points in one triangle
# --------------------------------------------------------------------------------------------

#: Exponents (p, q) of the monomials :math:`v^p w^q` of :func:`cubic_power_form`, in storage order.
POWER_INDICES: tuple[tuple[int, int], ...] = (
    (0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2), (3, 0), (2, 1), (1, 2), (0, 3),
)

#: Below this many points per triangle on average, values are computed point by point.
POWER_FORM_MIN_RUN = 8


def cubic_power_form(ordinates: dict[tuple[int, int, int], np.ndarray], out: np.ndarray | None = None) -> np.ndarray:
    r"""The cubic Bézier triangle as a polynomial in :math:`(v, w)`, with :math:`u = 1 - v - w`.

    .. math::

        P(1 - v - w, v, w) = \sum_{p + q \le 3} c_{pq}\, v^p w^q, \qquad
        c_{pq} = \frac{3!}{(3 - p - q)!\,p!\,q!}\, \bigl(\Delta_v^p \Delta_w^q b\bigr)_{300},

    where :math:`(\Delta_v b)_\alpha = b_{\alpha - e_1 + e_2} - b_\alpha` and
    :math:`(\Delta_w b)_\alpha = b_{\alpha - e_1 + e_3} - b_\alpha` are the forward differences
    of the net: this is the Taylor expansion at :math:`V_1`, whose partial derivatives are
    :math:`\partial_v^p \partial_w^q P(V_1) = \frac{3!}{(3 - p - q)!} \Delta_v^p \Delta_w^q b_{300}`
    (Farin 1986, §2). The differences take 20 subtractions.

    Why: evaluating the power form by Horner's rule (:func:`_horner_cubic`) takes 18
    operations a point, de Casteljau's algorithm 50; done once per triangle, the conversion pays
    when many points share a triangle (the nodes of a grid). All coefficients are
    integer combinations of ordinates, so on the triangle the two forms agree to a few units
    of rounding of :math:`\max |b|`.

    Parameters
    ----------
    ordinates : ``{(i, j, k): array (r,)}``; a missing multi-index stands for a zero ordinate
        (``bezier-c1``'s common cubic has no :math:`b_{111}`).
    out : optional (10, r) array for the coefficients, in :data:`POWER_INDICES` order.

    >>> b = {index: np.zeros(1) for index in CUBIC_INDICES}; b[(0, 3, 0)][0] = 1.0  # P = v**3
    >>> cubic_power_form(b)[:, 0].tolist()
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    """
    size = len(next(iter(ordinates.values())))
    out = np.empty((len(POWER_INDICES), size)) if out is None else out
    memo: dict[tuple[int, int, tuple[int, int, int]], np.ndarray | None] = {}

    def difference(p: int, q: int, alpha: tuple[int, int, int]) -> np.ndarray | None:
        key = (p, q, alpha)
        if key not in memo:
            if p:
                high = difference(p - 1, q, (alpha[0] - 1, alpha[1] + 1, alpha[2]))
                memo[key] = _subtract(high, difference(p - 1, q, alpha))
            elif q:
                high = difference(p, q - 1, (alpha[0] - 1, alpha[1], alpha[2] + 1))
                memo[key] = _subtract(high, difference(p, q - 1, alpha))
            else:
                memo[key] = ordinates.get(alpha)
        return memo[key]

    for row, (p, q) in enumerate(POWER_INDICES):
        d = difference(p, q, (3, 0, 0))
        weight = factorial(3) // (factorial(3 - p - q) * factorial(p) * factorial(q))
        if d is None:
            out[row] = 0.0
        else:
            np.multiply(d, float(weight), out=out[row])
    return out


def _subtract(a: np.ndarray | None, b: np.ndarray | None) -> np.ndarray | None:
    """a − b, with None for an identically zero operand."""
    if b is None:
        return a
    return -b if a is None else a - b


def _horner_cubic(c: np.ndarray, v: np.ndarray, w: np.ndarray) -> np.ndarray:
    r""":math:`\sum c_{pq} v^p w^q` (:data:`POWER_INDICES` order) by Horner's rule in two variables:
    :math:`c_{00} + v(c_{10} + v(c_{20} + v c_{30})) + w\bigl(c_{01} + v(c_{11} + v c_{21})
    + w(c_{02} + v c_{12} + w c_{03})\bigr)`, in place on three temporaries."""
    out = c[6] * v
    out += c[3]
    out *= v
    out += c[1]
    out *= v
    out += c[0]
    ww = c[9] * w
    tmp = c[8] * v
    ww += tmp
    ww += c[5]
    ww *= w
    np.multiply(c[7], v, out=tmp)
    tmp += c[4]
    tmp *= v
    tmp += c[2]
    tmp += ww
    tmp *= w
    out += tmp
    return out


def _runs(simplex: np.ndarray, min_length: int = POWER_FORM_MIN_RUN) -> tuple[np.ndarray, np.ndarray] | None:
    """``(starts, lengths)`` of the runs of equal consecutive triangle indices, or None when
    they average fewer than ``min_length`` points (then a per-triangle step does not pay)."""
    m = len(simplex)
    changes = simplex[1:] != simplex[:-1]
    if m == 0 or min_length * (np.count_nonzero(changes) + 1) > m:
        return None
    starts = np.concatenate(([0], np.flatnonzero(changes) + 1))
    return starts, np.diff(starts, append=m)


# --------------------------------------------------------------------------------------------
# Control nets
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ControlNet:
    """What a scheme's ``build`` returns and its ``evaluate`` reads.

    ``ordinates`` (ntri, k) are the Bézier ordinates of each triangle (k = 10, 12 or 19 by
    scheme); ``slopes`` (ntri, 4) hold :math:`(\\partial_x v, \\partial_y v, \\partial_x w,
    \\partial_y w)`, the constant barycentric gradients that turn barycentric derivatives into
    Cartesian ones (:math:`\\nabla u = -\\nabla v - \\nabla w`). Both are read-only float64
    arrays in column-major order, so each column gathers contiguously.
    """

    scheme: str
    ordinates: np.ndarray
    slopes: np.ndarray

    @property
    def ntriangles(self) -> int:
        return len(self.ordinates)

    @property
    def nbytes(self) -> int:
        return self.ordinates.nbytes + self.slopes.nbytes

    def __repr__(self) -> str:
        return f"ControlNet({self.scheme!r}, ntriangles={self.ntriangles}, width={self.ordinates.shape[1]})"


def _check_data(triangulation: "Triangulation", z: np.ndarray, gradients: np.ndarray):
    z = np.asarray(z, dtype=float)
    gradients = np.asarray(gradients, dtype=float)
    n = triangulation.npoints
    if z.shape != (n,):
        raise ValueError(f"z must have shape ({n},), one value per site; got {z.shape}")
    if gradients.shape != (n, 2):
        raise ValueError(f"gradients must have shape ({n}, 2), one (fx, fy) per site; got {gradients.shape}")
    return z, gradients


#: triangles per pass of a build, so the (chunk, 3, 2) temporaries stay in cache
BUILD_CHUNK = 16384


def _build_chunked(scheme: str, triangulation: "Triangulation", z: np.ndarray, gradients: np.ndarray,
                   width: int, fill, only: np.ndarray | None = None) -> ControlNet:
    """Run ``fill(vertices, f, g, grad_lambda, rows) -> (c, width)`` over chunks of triangles
    and assemble the :class:`ControlNet`; the maths lives in ``fill``, this only keeps the
    working set small (a million-site build is memory-bound otherwise).

    ``only`` (triangle indices): the net of those triangles alone, row k for the k-th of them in
    increasing order, ``rows`` then being index arrays instead of slices (:func:`build_on`)."""
    z, gradients = _check_data(triangulation, z, gradients)
    triangles = triangulation.triangles
    points = triangulation.unit_points
    ntri = len(triangles)
    if only is None:
        chunks = [(slice(start, min(start + BUILD_CHUNK, ntri)),) * 2 for start in range(0, ntri, BUILD_CHUNK)]
    else:
        only = _triangle_subset(only, ntri)
        ntri = len(only)
        chunks = [(slice(start, start + BUILD_CHUNK), only[start : start + BUILD_CHUNK]) for start in range(0, ntri, BUILD_CHUNK)]
    ordinates = np.empty((ntri, width), order="F")
    slopes = np.empty((ntri, 4), order="F")
    for out, rows in chunks:
        t = triangles[rows]
        vertices = points[t]
        grad = barycentric_gradients(vertices)
        ordinates[out] = fill(vertices, z[t], gradients[t], grad, rows)
        slopes[out, 0:2] = grad[:, 1]
        slopes[out, 2:4] = grad[:, 2]
    ordinates.flags.writeable = False
    slopes.flags.writeable = False
    return ControlNet(scheme, ordinates, slopes)


def _triangle_subset(triangles, ntri: int) -> np.ndarray:
    """``triangles`` as sorted unique indices into ``ntri`` triangles, checked."""
    triangles = np.asarray(triangles)
    if triangles.ndim != 1 or not (np.issubdtype(triangles.dtype, np.integer) or triangles.size == 0):
        raise ValueError(f"the triangles to build must be a 1-D array of indices, got {triangles.dtype} {triangles.shape}")
    triangles = triangles.astype(np.intp, copy=False)
    if len(triangles) > 1 and not (triangles[1:] > triangles[:-1]).all():  # else already np.unique's
        triangles = np.unique(triangles)
    if len(triangles) and (triangles[0] < 0 or triangles[-1] >= ntri):
        raise ValueError(f"triangle indices to build must lie in [0, {ntri}); got {triangles[0]}..{triangles[-1]}")
    return triangles


@dataclass(frozen=True, eq=False)
class SubsetNet:
    """A control net built on some triangles of a triangulation only (:func:`build_on`):
    ``net`` holds their rows, in the increasing order of ``triangles``; ``ntriangles`` is the
    triangulation's count. Evaluate it with :func:`values_on` and :func:`evaluate_on`."""

    net: ControlNet
    triangles: np.ndarray
    ntriangles: int

    @cached_property
    def _row_of(self) -> np.ndarray:
        row = np.full(self.ntriangles, -1, dtype=np.intp)
        row[self.triangles] = np.arange(len(self.triangles))
        return row

    def rows(self, simplex) -> np.ndarray:
        """The net's rows for triangles ``simplex`` (m,); a ValueError names a triangle the net
        was not built on (or one that is not a triangle)."""
        simplex = np.asarray(simplex)
        if simplex.ndim != 1 or not (np.issubdtype(simplex.dtype, np.integer) or simplex.size == 0):
            raise ValueError(f"simplex must be (m,) triangle indices, got {simplex.dtype} {simplex.shape}")
        if not len(simplex):
            return np.zeros(0, dtype=np.intp)
        if simplex.min() < 0 or simplex.max() >= self.ntriangles:
            raise ValueError(f"simplex indices must lie in [0, {self.ntriangles}); got {simplex.min()}..{simplex.max()}")
        rows = self._row_of[simplex]
        if rows.min() < 0:
            missing = simplex[rows < 0]
            raise ValueError(f"{len(missing)} point(s) in triangles the net was not built on (triangle {missing[0]}); "
                             "build it on every triangle the points lie in")
        return rows

    def __repr__(self) -> str:
        return f"SubsetNet({self.net.scheme!r}, {len(self.triangles)} of {self.ntriangles} triangles)"


@dataclass(frozen=True)
class _Built:
    """What a scheme's evaluation reads of the triangulation: its triangle count (here, the
    rows of a :class:`SubsetNet`'s own net)."""

    ntriangles: int


def build_on(scheme: str, triangulation: "Triangulation", z: np.ndarray, gradients: np.ndarray,
             triangles: np.ndarray) -> SubsetNet:
    """The control net of the built-in ``scheme`` on the given triangles only.

    The rows of ``triangles`` are computed by the very operations :func:`build_bezier`,
    :func:`build_bezier_c1` or :func:`build_clough_tocher` apply to every triangle (each row
    reads its own triangle, its corners' values and gradients and, for the C1 schemes, its
    neighbours' centroids: nothing of the other rows), so they equal the full net's bit for
    bit, and so do :func:`values_on` and :func:`evaluate_on` at any point located in them (the
    scheme's own ``values`` and ``evaluate``, on the rows of the triangles asked). A point in
    another triangle is a ValueError, never a value. Only the gradients at the corners of
    ``triangles`` are read (others may be anything finite). This is the net for callers that
    evaluate a known part of a large triangulation: a raster tile builds the triangles that
    hold its nodes, about a third of those it triangulates (:mod:`engine.tiled.tile`), and
    holds only their rows.

    Parameters
    ----------
    scheme : str
        ``"bezier"``, ``"bezier-c1"`` or ``"clough-tocher"`` (:data:`SUBSET_SCHEMES`); the
        nets without a fitted function (``PatchScheme.build``, not ``build_full``).
    triangulation, z, gradients
        As for the scheme's build.
    triangles : array_like of int
        Indices of the triangles to build (any order, repeats allowed).

    Returns
    -------
    SubsetNet
        The rows of ``triangles``, for :func:`values_on` and :func:`evaluate_on`.

    Raises
    ------
    ValueError
        An unknown scheme, or indices that are not triangles of ``triangulation``.

    Examples
    --------
    >>> from engine.triangulation import triangulate
    >>> tri = triangulate(np.array([0., 1, 0, 1]), np.array([0., 0, 1, 1]))
    >>> part = build_on("bezier-c1", tri, np.zeros(4), np.zeros((4, 2)), [1])
    >>> part
    SubsetNet('bezier-c1', 1 of 2 triangles)
    >>> float(values_on("bezier-c1", part, np.array([1]), np.array([[0.2, 0.3, 0.5]]))[0])
    0.0
    """
    builds = {"bezier": build_bezier, "bezier-c1": build_bezier_c1, "clough-tocher": build_clough_tocher}
    if scheme not in builds:
        raise ValueError(f"no subset build for scheme {scheme!r}; available: {', '.join(SUBSET_SCHEMES)}")
    only = _triangle_subset(triangles, triangulation.ntriangles)
    return SubsetNet(builds[scheme](triangulation, z, gradients, only=only), readonly(only), triangulation.ntriangles)


def values_on(scheme: str, part: SubsetNet, simplex: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """Values (m,) of a :func:`build_on` net at points located in its triangles: the scheme's
    ``values`` (:func:`values_bezier` and co.) on the rows of those triangles, so the full net's
    values bit for bit. A point in a triangle the net was not built on is a ValueError."""
    values = {"bezier": values_bezier, "bezier-c1": values_bezier_c1, "clough-tocher": values_clough_tocher}
    if scheme != part.net.scheme:
        raise ValueError(f"not a {scheme} control net: got {part!r}")
    return values[scheme](part.net, _Built(len(part.triangles)), part.rows(simplex), bary)


def evaluate_on(scheme: str, part: SubsetNet, simplex: np.ndarray, bary: np.ndarray):
    """Values (m,) and unit-coordinate gradients (m, 2) of a :func:`build_on` net: the scheme's
    ``evaluate`` on the rows of the points' triangles (see :func:`values_on`)."""
    evaluate = {"bezier": evaluate_bezier, "bezier-c1": evaluate_bezier_c1, "clough-tocher": evaluate_clough_tocher}
    if scheme != part.net.scheme:
        raise ValueError(f"not a {scheme} control net: got {part!r}")
    return evaluate[scheme](part.net, _Built(len(part.triangles)), part.rows(simplex), bary)


#: the schemes :func:`build_on` builds
SUBSET_SCHEMES = ("bezier", "bezier-c1", "clough-tocher")


def boundary_ordinates(vertices: np.ndarray, f: np.ndarray, g: np.ndarray) -> np.ndarray:
    r"""The nine boundary ordinates of each triangle from vertex values and gradients.

    .. math::

        b_{3e_a} = f_a, \qquad b_{2e_a + e_b} = f_a + g_a \cdot (V_b - V_a) / 3 \quad (b \ne a),

    i.e. the cubic along each edge is the Hermite cubic of the end values and the end
    gradients' components along the edge, the same for both triangles at the edge.

    Parameters
    ----------
    vertices : (ntri, 3, 2); f : (ntri, 3); g : (ntri, 3, 2).

    Returns
    -------
    (ntri, 10) column-major, in :data:`CUBIC_INDICES` order, with ``b111`` set to zero.
    """
    net = np.zeros((len(f), 10), order="F")
    net[:, :3] = f
    x, y = vertices[..., 0], vertices[..., 1]
    gx, gy = g[..., 0], g[..., 1]
    for a in range(3):  # column by column: small trailing axes make einsum and fancy indexing slow
        for b in ((a + 1) % 3, (a + 2) % 3):
            step = (gx[:, a] * (x[:, b] - x[:, a]) + gy[:, a] * (y[:, b] - y[:, a])) / 3
            net[:, _CUBIC[_index((a, 2), (b, 1))]] = f[:, a] + step
    return net


class _Query:
    """A validated query: the net, triangle indices (m,) and barycentric rows ``lam`` (3, m)."""

    def __init__(self, net: ControlNet, triangulation: "Triangulation", scheme: str, width: int, simplex, bary):
        if not isinstance(net, ControlNet) or net.scheme != scheme or net.ordinates.shape[1] != width:
            raise ValueError(f"not a {scheme} control net: got {net!r}; build it with the {scheme} scheme")
        if net.ntriangles != triangulation.ntriangles:
            raise ValueError(
                f"control net has {net.ntriangles} triangles but the triangulation has "
                f"{triangulation.ntriangles}: it was built for another triangulation"
            )
        simplex = np.asarray(simplex)
        bary = np.asarray(bary, dtype=float)
        if simplex.ndim != 1 or bary.shape != (len(simplex), 3):
            raise ValueError(
                f"simplex must be (m,) triangle indices and bary (m, 3); got {simplex.shape} and {bary.shape}"
            )
        if not np.issubdtype(simplex.dtype, np.integer):
            raise ValueError(f"simplex must hold integer triangle indices, got dtype {simplex.dtype}")
        if len(simplex) and (simplex.min() < 0 or simplex.max() >= net.ntriangles):
            raise ValueError(
                f"simplex indices must lie in [0, {net.ntriangles}); got {simplex.min()}..{simplex.max()} "
                "(points outside the triangulation must be dropped before evaluation)"
            )
        self.net = net
        self.simplex = simplex.astype(np.intp, copy=False)
        self.m = len(simplex)
        self.lam = np.ascontiguousarray(bary.T)

    @cached_property
    def runs(self) -> tuple[np.ndarray, np.ndarray] | None:
        """``(starts, lengths)`` of the runs of points in one triangle, if long (:func:`_runs`)."""
        return _runs(self.simplex)

    def take(self, array: np.ndarray, columns: Sequence[int], out: np.ndarray | None = None,
             rows: np.ndarray | None = None) -> np.ndarray:
        """Rows ``array[simplex, c]`` for each column c: (len(columns), m), one contiguous gather
        each; ``rows`` (a subset of ``simplex``) gathers for those triangles instead."""
        index = self.simplex if rows is None else rows
        out = np.empty((len(columns), len(index))) if out is None else out
        for row, column in enumerate(columns):
            np.take(array[:, column], index, out=out[row], mode="clip")  # indices checked above
        return out

    def cubic_values(self, columns: Sequence[int | None]) -> np.ndarray:
        r"""Values (m,) of the cubic whose ten ordinates (:data:`CUBIC_INDICES` order) are the
        net's ``columns`` (None for a zero ordinate).

        When the points come in runs of one triangle (the chunks of a grid,
        :func:`_runs`), each triangle's cubic is converted once to its power form
        (:func:`cubic_power_form`) and evaluated by Horner's rule; otherwise by de Casteljau's
        algorithm point by point.
        """
        runs = self.runs
        if runs is None:
            cubic = np.empty((10, self.m))
            for row, column in enumerate(columns):
                if column is None:
                    cubic[row] = 0.0
                else:
                    self.take(self.net.ordinates, (column,), out=cubic[row : row + 1])
            return _cubic_value_rows(cubic, self.lam)[0]
        starts, lengths = runs
        present = [(index, column) for index, column in zip(CUBIC_INDICES, columns) if column is not None]
        ordinates = self.take(self.net.ordinates, [column for _, column in present], rows=self.simplex[starts])
        power = cubic_power_form({index: ordinates[row] for row, (index, _) in enumerate(present)})
        return _horner_cubic(np.repeat(power, lengths, axis=1), self.lam[1], self.lam[2])

    def run_take(self, array: np.ndarray, columns: Sequence[int]) -> np.ndarray:
        """:meth:`take`, gathering once per run of equal triangles when the runs are long."""
        runs = self.runs
        if runs is None:
            return self.take(array, columns)
        starts, lengths = runs
        return np.repeat(self.take(array, columns, rows=self.simplex[starts]), lengths, axis=1)

    def gradient(self, partials: np.ndarray) -> np.ndarray:
        r"""Chain rule :math:`\nabla P = \sum_a \partial_a P\,\nabla\lambda_a` from partials (3, m).

        Written as :math:`(\partial_v P - \partial_u P)\nabla v + (\partial_w P - \partial_u P)\nabla w`
        (since :math:`\nabla u = -\nabla v - \nabla w`), so a constant part of the partials (e.g.
        :math:`3f`, which carries no slope) cancels exactly instead of leaving rounding
        amplified by :math:`|\nabla\lambda| \sim 1/h`.
        """
        slopes = self.take(self.net.slopes, range(4))
        a = partials[1] - partials[0]
        b = partials[2] - partials[0]
        out = np.empty((self.m, 2))
        out[:, 0] = a * slopes[0] + b * slopes[2]
        out[:, 1] = a * slopes[1] + b * slopes[3]
        return out


# --------------------------------------------------------------------------------------------
# Scheme 1: the paper's single cubic patch ("bezier", C0)
# --------------------------------------------------------------------------------------------


def quadratic_precision_interior(net: np.ndarray) -> np.ndarray:
    r"""The interior ordinate that makes a cubic patch reproduce quadratics.

    .. math::

        b_{111} = \tfrac14 (b_{210} + b_{120} + b_{201} + b_{102} + b_{021} + b_{012})
                 - \tfrac16 (b_{300} + b_{030} + b_{003}) .

    Why: a quadratic with ordinates :math:`a_{\alpha}` (:math:`|\alpha| = 2`) raised to degree 3
    has :math:`b_{300} = a_{200}`, :math:`b_{210} = (a_{200} + 2a_{110})/3`, … and
    :math:`b_{111} = (a_{110} + a_{101} + a_{011})/3`. The six edge ordinates sum to
    :math:`\tfrac43\sum a_{110} + \tfrac23\sum a_{200}`, so the rule above returns exactly
    :math:`\tfrac13\sum a_{110} = b_{111}` (Farin 1986, §3). With exact gradients of a quadratic
    the boundary ordinates are those of the quadratic, hence the patch is the quadratic.
    """
    edges = net[:, 3:9].sum(axis=1)
    corners = net[:, :3].sum(axis=1)
    return edges / 4 - corners / 6


def build_bezier(triangulation: "Triangulation", z: np.ndarray, gradients: np.ndarray, *,
                 only: np.ndarray | None = None) -> ControlNet:
    r"""Control nets of the paper's cubic Bézier triangles: (ntri, 10) ordinates.

    The boundary ordinates come from the vertex values and gradients
    (:func:`boundary_ordinates`), the interior one from
    :func:`quadratic_precision_interior`. The surface interpolates the values and gradients at
    the sites and reproduces quadratics, but it is only **C0** across edges: the derivative
    across an edge is a quadratic along it whose middle coefficient involves each side's own
    :math:`b_{111}`, so the two sides' cross-boundary slopes agree only at the vertices.

    ``only`` builds those triangles alone, their rows only (:func:`build_on`).

    >>> from engine.triangulation import triangulate
    >>> tri = triangulate(np.array([0., 1, 0, 1]), np.array([0., 0, 1, 1]))
    >>> build_bezier(tri, np.zeros(4), np.zeros((4, 2)))
    ControlNet('bezier', ntriangles=2, width=10)
    """
    def fill(vertices, f, g, grad_lambda, _):
        ordinates = boundary_ordinates(vertices, f, g)
        ordinates[:, _B111] = quadratic_precision_interior(ordinates)
        return ordinates

    return _build_chunked("bezier", triangulation, z, gradients, 10, fill, only)


def evaluate_bezier(net: ControlNet, triangulation: "Triangulation", simplex: np.ndarray, bary: np.ndarray):
    """Values (m,) and unit-coordinate gradients (m, 2) of :func:`build_bezier` nets."""
    query = _Query(net, triangulation, "bezier", 10, simplex, bary)
    values, partials = _cubic_rows(query.take(net.ordinates, range(10)), query.lam)
    return values, query.gradient(partials)


def values_bezier(net: ControlNet, triangulation: "Triangulation", simplex: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """Values (m,) of :func:`build_bezier` nets: those of :func:`evaluate_bezier`, without
    the gradients (see :meth:`_Query.cubic_values` for how)."""
    query = _Query(net, triangulation, "bezier", 10, simplex, bary)
    return query.cubic_values(range(10))


# --------------------------------------------------------------------------------------------
# Scheme 2: Goodman & Said (1991), C1 rational blend of three cubics ("bezier-c1")
# --------------------------------------------------------------------------------------------


def linear_cross_derivative_interior(net: np.ndarray, direction: np.ndarray, edge: int) -> np.ndarray:
    r"""The :math:`b_{111}` that makes the derivative across one edge linear along it.

    Let the edge be :math:`\lambda_i = 0` (opposite vertex :math:`i`, the other two being
    :math:`j = i+1, k = i+2`) and let the direction have barycentric components
    :math:`(d_1, d_2, d_3)`, :math:`\sum d_a = 0`. The directional derivative
    :math:`D_dP = \sum_a d_a\,\partial_a P` on the edge is 3 times the quadratic with
    Bernstein coefficients

    .. math::

        q_0 = d_i b_{e_i+2e_j} + d_j b_{3e_j} + d_k b_{2e_j+e_k}, \quad
        q_1 = d_i b_{111} + d_j b_{2e_j+e_k} + d_k b_{e_j+2e_k}, \quad
        q_2 = d_i b_{e_i+2e_k} + d_j b_{e_j+2e_k} + d_k b_{3e_k} .

    It is linear iff :math:`q_1 = (q_0 + q_2)/2`, so

    .. math::

        b_{111} = \bigl((q_0 + q_2)/2 - d_j b_{2e_j+e_k} - d_k b_{e_j+2e_k}\bigr) / d_i .

    For the edge opposite :math:`V_1` this is Goodman & Said's
    :math:`b^{(1)}_{111} = ((q_0+q_2)/2 - d_v b_{021} - d_w b_{012})/d_u`.

    Parameters
    ----------
    net : (ntri, 10) ordinates (``b111`` is ignored); direction : (ntri, 3); edge : i in 0..2.
    """
    return _cross_derivative_interior(net, direction, edge, None)


def edge_midpoint_slopes(vertices: np.ndarray, directions: np.ndarray,
                         gradient_at: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    r"""Derivatives (ntri, 3) of the estimator's function at each edge's midpoint, along each
    edge's cross-boundary direction.

    The edge opposite :math:`V_i` has midpoint :math:`M_i = (V_j + V_k)/2`; a direction with
    barycentric components :math:`d` (:math:`\sum_a d_a = 0`) is the vector
    :math:`\sum_a d_a V_a`, so the slope is :math:`\nabla s(M_i)\cdot\sum_a d_a V_a`. Both
    triangles at an interior edge evaluate :math:`\nabla s` at the same point (the sum of the
    same two vertices) along the same line, which keeps the full elements C1.

    Parameters
    ----------
    vertices : (ntri, 3, 2) unit coordinates; directions : (ntri, 3 edges, 3) barycentric
        components; gradient_at : unit points (m, 2) -> gradients (m, 2), the ``gradient`` of
        an estimator's fitted function (:class:`engine.types.FittedFunction`).

    Raises
    ------
    ValueError
        ``gradient_at`` returned something other than finite gradients, one row per midpoint.
    """
    ntri = len(vertices)
    midpoints = np.empty((ntri, 3, 2))
    for i in range(3):
        midpoints[:, i] = (vertices[:, (i + 1) % 3] + vertices[:, (i + 2) % 3]) / 2
    # each interior edge's midpoint once: both of its triangles get the very same gradient
    unique, index = np.unique(midpoints.reshape(-1, 2), axis=0, return_inverse=True)
    gradients = np.asarray(gradient_at(unique), dtype=float)
    if gradients.shape != (len(unique), 2) or not np.isfinite(gradients).all():
        raise ValueError(
            f"the estimator's fitted function gave gradients {gradients.shape} (or non-finite) for "
            f"{len(unique)} edge midpoints; expected finite gradients of shape ({len(unique)}, 2)"
        )
    vectors = np.einsum("tea,tax->tex", directions, vertices)  # (ntri, 3 edges, 2)
    return np.einsum("tex,tex->te", gradients[index.reshape(-1)].reshape(ntri, 3, 2), vectors)


def quadratic_cross_derivative_interior(net: np.ndarray, direction: np.ndarray, edge: int,
                                        midpoint_slope: np.ndarray) -> np.ndarray:
    r"""The :math:`b_{111}` that gives the derivative across one edge a prescribed value at the
    edge's midpoint (the *full* element's rule; :func:`linear_cross_derivative_interior` is the
    reduced one).

    With :math:`q_0, q_1, q_2` as in :func:`linear_cross_derivative_interior`, the derivative
    in direction :math:`d` at the midpoint (:math:`\lambda_j = \lambda_k = \tfrac12`) is
    :math:`3(q_0 + 2q_1 + q_2)/4`; setting it to the slope :math:`t` gives
    :math:`q_1 = 2t/3 - (q_0 + q_2)/2`, and

    .. math::

        b_{111} = \bigl(2t/3 - (q_0 + q_2)/2 - d_j b_{2e_j+e_k} - d_k b_{e_j+2e_k}\bigr) / d_i .

    The cross-boundary derivative is then the quadratic through the two vertex slopes and
    :math:`t`. Given a cubic's exact gradients and slope, :math:`b_{111}` is the cubic's own, so
    the patch reproduces cubics; when :math:`t` is the mean of the vertex slopes this is the
    linear rule.

    Parameters
    ----------
    net : (ntri, 10) ordinates (``b111`` ignored); direction : (ntri, 3); edge : i in 0..2;
    midpoint_slope : (ntri,) the derivative :math:`t` along ``direction`` at the midpoint.
    """
    return _cross_derivative_interior(net, direction, edge, midpoint_slope)


def _cross_derivative_interior(net: np.ndarray, direction: np.ndarray, edge: int,
                               midpoint_slope: np.ndarray | None) -> np.ndarray:
    """Both rules: :math:`q_1 = (q_0 + q_2)/2` (linear) or :math:`2t/3 - (q_0 + q_2)/2` (full)."""
    i, j, k = edge, (edge + 1) % 3, (edge + 2) % 3

    def b(*parts):
        return net[:, _CUBIC[_index(*parts)]]

    di, dj, dk = direction[:, i], direction[:, j], direction[:, k]
    q0 = di * b((i, 1), (j, 2)) + dj * b((j, 3)) + dk * b((j, 2), (k, 1))
    q2 = di * b((i, 1), (k, 2)) + dj * b((j, 1), (k, 2)) + dk * b((k, 3))
    q1 = (q0 + q2) / 2 if midpoint_slope is None else 2 * midpoint_slope / 3 - (q0 + q2) / 2
    return (q1 - dj * b((j, 2), (k, 1)) - dk * b((j, 1), (k, 2))) / di


def build_bezier_c1(triangulation: "Triangulation", z: np.ndarray, gradients: np.ndarray,
                    fitted: "FittedFunction | None" = None, *, only: np.ndarray | None = None) -> ControlNet:
    r"""Control nets of the Goodman–Said C1 interpolant: (ntri, 12) ordinates.

    Goodman & Said (1991), "A C1 triangular interpolant suitable for scattered data
    interpolation", Comm. Appl. Numer. Methods 7, 479–485. On each triangle

    .. math::

        P = \frac{vw\,P_1 + wu\,P_2 + uv\,P_3}{vw + wu + uv},

    where :math:`P_i` is the cubic with the common boundary ordinates
    (:func:`boundary_ordinates`) and its own interior ordinate :math:`b^{(i)}_{111}`, chosen so
    that the derivative of :math:`P_i` across the edge opposite :math:`V_i` is *linear* along
    that edge (:func:`linear_cross_derivative_interior`). The direction used is scipy's
    affine-invariant one (:func:`goodman_said_directions`): the line joining the centroids of
    the two triangles at the edge (on the hull, the median to the opposite vertex). Both
    triangles at an edge use the same line, so they have the same linear cross-boundary
    derivative: the one interpolating :math:`g\cdot d` at the edge's two end vertices. (Goodman
    and Said take the edge normal, which is not affine invariant: under a shear the
    surface changed by 2 % of the data range on scipy's boundary-triangle test.) On that edge :math:`P = P_i` and
    :math:`\nabla P = \nabla P_i` (the other weights vanish there, and so do
    :math:`P_j - P_i = 6uvw(\dots)`), so the blend is **C1**. Since all boundary ordinates
    come from vertex values and gradients, only gradients (no Hessians) are needed. With exact
    gradients of a quadratic every :math:`P_i` is that quadratic (its derivative in any
    direction is linear already), so quadratics are reproduced. Every quantity is barycentric,
    so given gradients that transform as gradients, the surface commutes with affine maps of
    the plane.

    Storage: columns 0–8 the boundary ordinates (:data:`CUBIC_INDICES` order), 9–11 the
    interior ordinates :math:`b^{(1)}_{111}, b^{(2)}_{111}, b^{(3)}_{111}`. ``only`` builds
    those triangles alone, their rows only (:func:`build_on`).
    """
    def fill(vertices, f, g, grad_lambda, rows):
        cubic = boundary_ordinates(vertices, f, g)
        ordinates = np.empty((len(cubic), 12))
        ordinates[:, :9] = cubic[:, :9]
        directions = goodman_said_directions(triangulation, rows)
        if fitted is None:
            for i in range(3):
                ordinates[:, 9 + i] = linear_cross_derivative_interior(cubic, directions[:, i], i)
        else:
            slopes = edge_midpoint_slopes(vertices, directions, fitted.gradient)
            for i in range(3):
                ordinates[:, 9 + i] = quadratic_cross_derivative_interior(cubic, directions[:, i], i, slopes[:, i])
        return ordinates

    return _build_chunked("bezier-c1", triangulation, z, gradients, 12, fill, only)


def evaluate_bezier_c1(net: ControlNet, triangulation: "Triangulation", simplex: np.ndarray, bary: np.ndarray):
    r"""Values and exact gradients of the Goodman–Said blend.

    Write :math:`P_i = Q + 6uvw\,b^{(i)}_{111}` with :math:`Q` the cubic whose
    :math:`b_{111} = 0`. Then

    .. math::

        P = Q + 6T B, \qquad T = uvw, \qquad B = N / s, \qquad
        N = vw\,b^{(1)} + wu\,b^{(2)} + uv\,b^{(3)}, \qquad s = vw + wu + uv,

    and by the quotient rule, for each barycentric partial :math:`\partial_a`,

    .. math::

        \partial_a P = \partial_a Q + 6\,(\partial_a T)\,B
                       + 6\,T\,(\partial_a N - B\,\partial_a s)/s .

    At a vertex :math:`s = 0`; near it :math:`T B = O(s^2)` and the blend terms of the
    gradient are :math:`O(s)`, so the limit is :math:`P = Q`, :math:`\nabla P = \nabla Q`
    (the vertex value and gradient). Points with :math:`s` below ``sqrt(tiny)`` take that
    limit.

    Points a locator puts slightly outside the triangle (negative coordinates of rounding
    size, or its tolerance) keep their coordinates in :math:`Q`, :math:`T` and
    :math:`\partial T`, but the blend :math:`B` and its derivatives are taken at the
    coordinates clipped to the triangle (and renormalised): outside, the weights change sign
    and :math:`B` is singular near the vertices. So just outside the edge opposite
    :math:`V_i`, :math:`P` is the polynomial :math:`P_i` continued — the same smooth extension
    a cubic patch has — and inside nothing changes.
    """
    if isinstance(net, RefinedNet):  # built with a fitted function: on the 4-split
        return evaluate_bezier_c1(*net.query(triangulation, simplex, bary))
    query = _Query(net, triangulation, "bezier-c1", 12, simplex, bary)
    lam = query.lam
    cubic = np.empty((10, query.m))
    query.take(net.ordinates, range(9), out=cubic[:9])
    cubic[_B111] = 0.0  # Q: the common cubic with b111 = 0
    values, partials = _cubic_rows(cubic, lam)
    del cubic
    b1, b2, b3 = query.take(net.ordinates, (9, 10, 11))

    u, v, w = lam
    t6 = 6.0 * u * v * w  # 6T
    dt6 = (6.0 * v * w, 6.0 * w * u, 6.0 * u * v)  # 6 ∂T / ∂(u, v, w)
    if lam.min(initial=0.0) < 0.0:
        u, v, w = lam = np.clip(lam, 0.0, None)
        lam /= lam.sum(axis=0)
    vw, wu, uv = v * w, w * u, u * v
    s = vw + wu + uv
    limit = s <= _BLEND_TINY  # at a vertex: P = Q, grad P = grad Q
    s[limit] = 1.0
    blend = (vw * b1 + wu * b2 + uv * b3) / s  # B = N / s
    blend[limit] = 0.0
    t6[limit] = 0.0
    values += t6 * blend
    # ∂_a P += 6 (∂_a T) B + 6T (∂_a N - B ∂_a s) / s, for a = u, v, w
    partials[0] += dt6[0] * blend + t6 * (w * b2 + v * b3 - blend * (v + w)) / s
    partials[1] += dt6[1] * blend + t6 * (w * b1 + u * b3 - blend * (w + u)) / s
    partials[2] += dt6[2] * blend + t6 * (v * b1 + u * b2 - blend * (u + v)) / s
    return values, query.gradient(partials)


def values_bezier_c1(net: ControlNet, triangulation: "Triangulation", simplex: np.ndarray, bary: np.ndarray) -> np.ndarray:
    r"""Values (m,) of the Goodman–Said blend: those of :func:`evaluate_bezier_c1` without the
    gradients, for views and reports, which need only values.

    :math:`P = Q + 6uvw\,B` with the common cubic :math:`Q` (:math:`b_{111} = 0`), evaluated
    as :meth:`_Query.cubic_values` does (power form and Horner's rule for runs of points in one
    triangle), and :math:`B = N/s` as in :func:`evaluate_bezier_c1`: :math:`T = uvw` at the
    given coordinates, :math:`N` and :math:`s` at the coordinates clipped to the triangle.
    :math:`B` is homogeneous of degree 0 in :math:`(u, v, w)`, so the clipped coordinates need
    no renormalisation. At a vertex :math:`N = s = 0` and the denominator is raised to
    ``sqrt(tiny)``, which gives :math:`B = 0`, :math:`P = Q` (the vertex value); below that
    :math:`|N| \le s \max|b|` keeps :math:`6TB` under :math:`10^{-230}\max|b|`, so the
    result is :func:`evaluate_bezier_c1`'s limit rule to rounding.
    """
    if isinstance(net, RefinedNet):  # built with a fitted function: on the 4-split
        return values_bezier_c1(*net.query(triangulation, simplex, bary))
    query = _Query(net, triangulation, "bezier-c1", 12, simplex, bary)
    values = query.cubic_values((0, 1, 2, 3, 4, 5, 6, 7, 8, None))
    b1, b2, b3 = query.run_take(net.ordinates, (9, 10, 11))
    lam = query.lam
    t6 = lam[0] * lam[1]
    t6 *= lam[2]
    t6 *= 6.0  # 6T = 6uvw
    uc, vc, wc = np.maximum(lam, 0.0)
    vw = vc * wc
    s = vc + wc
    s *= uc
    s += vw  # s = vw + wu + uv
    blend = wc * b2
    tmp = vc * b3
    blend += tmp
    blend *= uc
    np.multiply(vw, b1, out=tmp)
    blend += tmp  # N = vw b1 + wu b2 + uv b3
    np.maximum(s, _BLEND_TINY, out=s)
    blend /= s
    blend *= t6
    values += blend
    return values


# --------------------------------------------------------------------------------------------
# Scheme 3: Clough–Tocher split, as scipy's CloughTocher2DInterpolator ("clough-tocher")
# --------------------------------------------------------------------------------------------

#: Ordinates of the Clough–Tocher element, as 4-indices over (V1, V2, V3, centroid V4),
#: in storage order. The first nine are the boundary ordinates in :data:`CUBIC_INDICES` order.
CLOUGH_TOCHER_INDICES: tuple[tuple[int, int, int, int], ...] = (
    (3, 0, 0, 0), (0, 3, 0, 0), (0, 0, 3, 0),
    (2, 1, 0, 0), (2, 0, 1, 0), (1, 2, 0, 0), (0, 2, 1, 0), (1, 0, 2, 0), (0, 1, 2, 0),
    (2, 0, 0, 1), (0, 2, 0, 1), (0, 0, 2, 1),  # tangent-plane points next to V1, V2, V3
    (0, 1, 1, 1), (1, 0, 1, 1), (1, 1, 0, 1),  # cross-boundary points of edges opposite V1, V2, V3
    (1, 0, 0, 2), (0, 1, 0, 2), (0, 0, 1, 2),  # next to the centroid
    (0, 0, 0, 3),                              # the centroid
)
_CT = {index: column for column, index in enumerate(CLOUGH_TOCHER_INDICES)}
_CENTROID = 3


def _micro_table() -> np.ndarray:
    """``table[k]``: the ten ordinates of micro-triangle k = (V_{k+1}, V_{k+2}, V4) as a cubic
    over its own vertices, in :data:`CUBIC_INDICES` order (positions in the 19)."""
    table = np.empty((3, 10), dtype=np.intp)
    for k in range(3):
        a, b = (k + 1) % 3, (k + 2) % 3
        for column, (i, j, l) in enumerate(CUBIC_INDICES):
            table[k, column] = _CT[_index((a, i), (b, j), (_CENTROID, l), size=4)]
    return table


_MICRO = _micro_table()


def neighbour_centroids(triangulation: "Triangulation", rows: slice = slice(None)) -> tuple[np.ndarray, np.ndarray]:
    r"""Barycentric coordinates, in each triangle of ``rows``, of the centroid of the triangle
    across each of its edges: ``(c, hull)`` with ``c`` (ntri, 3 edges, 3 coordinates) and
    ``hull`` (ntri, 3) true where the edge has no neighbour (``c`` is then meaningless).

    Both the Clough–Tocher and the Goodman–Said scheme take their cross-boundary direction
    along the line joining the centroids of the two triangles at an edge (scipy,
    ``_interpnd.pyx``): both triangles agree on it, and it moves with any affine map of the
    plane, so the schemes are affine invariant.
    """
    points, triangles = triangulation.unit_points, triangulation.triangles
    vertices = points[triangles[rows]]
    neighbors = triangulation.neighbors[rows]
    across = triangles[np.where(neighbors >= 0, neighbors, 0)]  # (c, 3 edges, 3 corners)
    # per coordinate and corner, not points[across].sum(axis=2): the same sums in the same
    # order (so the same bits), without numpy's slow reduction over a length-3 axis
    other = np.empty(across.shape[:2] + (2,))
    for d in range(2):
        coordinate = points[:, d]
        other[..., d] = (coordinate[across[..., 0]] + coordinate[across[..., 1]] + coordinate[across[..., 2]]) / 3
    with np.errstate(divide="ignore", invalid="ignore"):  # a flat (zero-area) triangle gives inf/NaN
        c = barycentric(other, vertices[:, None, :, :])
    return c, neighbors < 0


def clough_tocher_directions(triangulation: "Triangulation", rows: slice = slice(None)) -> np.ndarray:
    r"""scipy's affine-invariant cross-boundary directions, as parameters :math:`g_k` (ntri, 3)
    (for the triangles ``rows``).

    For the edge opposite vertex :math:`k`, with :math:`A = V_{k+1}`, :math:`B = V_{k+2}` and
    centroid :math:`V_4`, the direction is :math:`w_k = (V_4 - A) + g_k (B - A)`. scipy
    (``_interpnd.pyx``, ``_clough_tocher_2d_single``) takes :math:`w_k \parallel V_4' - V_4`, the
    vector joining the centroids of the two triangles at the edge: both triangles then agree
    on the direction (so the interpolant is C1) and, since the centroids move with any affine
    map, the interpolant is affine invariant (the edge normal, suggested in the literature,
    is not, and gives huge oscillations on thin triangles). With :math:`c` the barycentric
    coordinates of :math:`V_4'` in this triangle (:func:`neighbour_centroids`),
    :math:`V_4' - V_4 = (3c_k - 1)\,w_k`, so

    .. math::

        g_k = \frac{c_{k+2} - c_k}{3c_k - 1} = \frac{2c_{k+2} + c_{k+1} - 1}{2 - 3c_{k+2} - 3c_{k+1}},

    the second form being the one scipy evaluates. On the convex hull (no neighbour)
    :math:`g_k = -1/2`: the direction from the edge's midpoint to the centroid.
    """
    c, hull = neighbour_centroids(triangulation, rows)
    g = np.empty(hull.shape)
    with np.errstate(divide="ignore", invalid="ignore"):  # hull rows hold a stand-in neighbour
        for k in range(3):
            ca, cb = c[:, k, (k + 2) % 3], c[:, k, (k + 1) % 3]
            g[:, k] = (2 * ca + cb - 1) / (2 - 3 * ca - 3 * cb)
    # A zero denominator needs the two centroids on a line parallel to the edge, i.e. a
    # degenerate (zero-area) neighbour; fall back to the hull's median direction there too.
    g[hull | ~np.isfinite(g)] = -0.5
    return g


def goodman_said_directions(triangulation: "Triangulation", rows: slice = slice(None)) -> np.ndarray:
    r"""Cross-boundary directions of the Goodman–Said blend, in barycentric components
    (ntri, 3 edges, 3), for the triangles ``rows``.

    The direction across the edge opposite :math:`V_i` is :math:`V_4' - V_4`, from this
    triangle's centroid to its neighbour's (as in :func:`clough_tocher_directions`), whose
    barycentric components are :math:`d = c - (\tfrac13, \tfrac13, \tfrac13)` with :math:`c`
    the neighbour centroid's coordinates; they sum to zero and :math:`d_i < -\tfrac13` (the
    neighbour's centroid is beyond the edge), so the direction is never parallel to the edge.
    On the hull (and beside a zero-area neighbour, whose centroid may lie on the edge) it is
    the median from the edge's midpoint to :math:`V_i`, :math:`d = e_i - (e_j + e_k)/2`.
    Either is defined by barycentric (affine) quantities alone, so the blend is affine
    invariant; both triangles at an interior edge use the same line, so it stays C1.
    """
    c, hull = neighbour_centroids(triangulation, rows)
    d = c - 1.0 / 3.0
    for i in range(3):
        di = d[:, i, i]
        bad = hull[:, i] | ~np.isfinite(d[:, i]).all(axis=1) | ~(di < -1e-3)
        median = np.full(3, -0.5)
        median[i] = 1.0
        d[bad, i] = median
    return d


def build_clough_tocher(triangulation: "Triangulation", z: np.ndarray, gradients: np.ndarray,
                        fitted: "FittedFunction | None" = None, *, only: np.ndarray | None = None) -> ControlNet:
    r"""Control nets of the Clough–Tocher element: (ntri, 19) ordinates.

    Each triangle is split at its centroid :math:`V_4` into three cubic micro-triangles
    :math:`(V_{k+1}, V_{k+2}, V_4)`, with ordinates :math:`c_{abcd}` over
    :math:`(V_1, V_2, V_3, V_4)` (:data:`CLOUGH_TOCHER_INDICES`). This follows scipy's
    ``_clough_tocher_2d_single`` (after Farin 1986 and Alfeld 1984) term for term:

    1. Boundary: :math:`c_{3000} = f_1`, :math:`c_{2100} = f_1 + g_1\cdot(V_2 - V_1)/3`, …
       (:func:`boundary_ordinates`).
    2. C1 at the vertices: :math:`c_{2001} = (c_{3000} + c_{2100} + c_{2010})/3`, the tangent
       plane at :math:`V_1` evaluated at :math:`(2V_1 + V_4)/3`; likewise at :math:`V_2, V_3`.
    3. Across the outer edges: in micro-triangle :math:`(A, B, V_4)` the derivative in the
       direction :math:`(V_4 - A) + g(B - A)` (barycentric components :math:`(-1-g, g, 1)`,
       :math:`g` from :func:`clough_tocher_directions`) must be linear along :math:`AB`, which
       by the argument of :func:`linear_cross_derivative_interior` gives
       :math:`c_{AB4} = \bigl(g(-c_{A^3} + 3c_{A^2B} - 3c_{AB^2} + c_{B^3})
       + (-c_{A^3} + 2c_{A^2B} - c_{AB^2} + c_{A^24} + c_{B^24})\bigr)/2`.
    4. C1 across the split edges :math:`V_aV_4`:
       :math:`c_{1002} = (c_{1101} + c_{1011} + c_{2001})/3` (likewise for :math:`V_2, V_3`)
       and :math:`c_{0003} = (c_{1002} + c_{0102} + c_{0012})/3`.

    The result is C1 on each triangle and across edges, interpolates the vertex values and
    gradients, and reproduces quadratics given their exact gradients. ``only`` builds those
    triangles alone, their rows only (:func:`build_on`).
    """
    def fill(vertices, f, g, grad_lambda, rows):
        directions = clough_tocher_directions(triangulation, rows)
        net = np.empty((len(f), 19), order="F")
        net[:, :9] = boundary_ordinates(vertices, f, g)[:, :9]

        def c(*parts: tuple[int, int]) -> np.ndarray:
            return net[:, _CT[_index(*parts, size=4)]]

        def set_c(value: np.ndarray, *parts: tuple[int, int]) -> None:
            net[:, _CT[_index(*parts, size=4)]] = value

        four = _CENTROID
        for a in range(3):  # 2. tangent-plane points next to each vertex
            b, d = (a + 1) % 3, (a + 2) % 3
            set_c((c((a, 3)) + c((a, 2), (b, 1)) + c((a, 2), (d, 1))) / 3, (a, 2), (four, 1))

        if fitted is not None:  # the full element: slopes at the midpoints along w_k
            barycentric_w = np.full((len(f), 3, 3), 1.0 / 3.0)  # w_k = (V4 - A) + g_k (B - A)
            for k in range(3):
                A, B = (k + 1) % 3, (k + 2) % 3
                barycentric_w[:, k, A] -= 1.0 + directions[:, k]
                barycentric_w[:, k, B] += directions[:, k]
            midpoint = edge_midpoint_slopes(vertices, barycentric_w, fitted.gradient)
        for k in range(3):  # 3. cross-boundary points of the edge opposite V_k
            A, B = (k + 1) % 3, (k + 2) % 3
            aaa, aab, abb, bbb = c((A, 3)), c((A, 2), (B, 1)), c((A, 1), (B, 2)), c((B, 3))
            aa4, bb4 = c((A, 2), (four, 1)), c((B, 2), (four, 1))
            if fitted is None:
                value = (directions[:, k] * (-aaa + 3 * aab - 3 * abb + bbb) + (-aaa + 2 * aab - abb + aa4 + bb4)) / 2
            else:  # q1 = 2t/3 - (q0 + q2)/2 solved for c_AB4, the w-derivative's Bernstein q's
                gk = directions[:, k]
                q0 = -(1 + gk) * aaa + gk * aab + aa4
                q2 = -(1 + gk) * abb + gk * bbb + bb4
                value = 2 * midpoint[:, k] / 3 - (q0 + q2) / 2 + (1 + gk) * aab - gk * abb
            set_c(value, (A, 1), (B, 1), (four, 1))

        for a in range(3):  # 4. next to the centroid, then the centroid
            b, d = (a + 1) % 3, (a + 2) % 3
            set_c((c((a, 1), (b, 1), (four, 1)) + c((a, 1), (d, 1), (four, 1)) + c((a, 2), (four, 1))) / 3,
                  (a, 1), (four, 2))
        set_c((c((0, 1), (four, 2)) + c((1, 1), (four, 2)) + c((2, 1), (four, 2))) / 3, (four, 3))
        return net

    return _build_chunked("clough-tocher", triangulation, z, gradients, 19, fill, only)


def evaluate_clough_tocher(
    net: ControlNet,
    triangulation: "Triangulation",
    simplex: np.ndarray,
    bary: np.ndarray,
    micro: np.ndarray | None = None,
):
    r"""Values and gradients of Clough–Tocher nets.

    A point with barycentric coordinates :math:`\lambda` and :math:`m = \min_a \lambda_a`,
    attained at :math:`k`, lies in micro-triangle :math:`k = (A, B, V_4)`, where its
    coordinates are :math:`(\lambda_A - m,\ \lambda_B - m,\ 3m)` (scipy's "extended
    barycentric coordinates": :math:`uV_1 + vV_2 + wV_3 = (\lambda_A - \lambda_k)A +
    (\lambda_B - \lambda_k)B + 3\lambda_k V_4`). By the chain rule the micro-triangle's
    partials :math:`(P_A, P_B, P_4)` become the macro-triangle partials
    :math:`\partial_A = P_A`, :math:`\partial_B = P_B`, :math:`\partial_k = 3P_4 - P_A - P_B`,
    from which the Cartesian gradient follows as for a single cubic.

    ``micro`` (m,) forces the micro-triangle (for tests of continuity across the split
    edges); by default it is ``argmin(bary)``, as in scipy.
    """
    if isinstance(net, RefinedNet):  # built with a fitted function: on the 4-split
        return evaluate_clough_tocher(*net.query(triangulation, simplex, bary))
    query = _Query(net, triangulation, "clough-tocher", 19, simplex, bary)
    k, ordinates, local = _micro_cubics(query, micro)
    m, points = query.m, np.arange(query.m)
    a, b = (k + 1) % 3, (k + 2) % 3
    values, p = _cubic_rows(ordinates, local)
    del ordinates
    partials = np.empty((3, m))
    partials[a, points] = p[0]
    partials[b, points] = p[1]
    partials[k, points] = 3.0 * p[2] - p[0] - p[1]
    return values, query.gradient(partials)


def values_clough_tocher(net: ControlNet, triangulation: "Triangulation", simplex: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """Values (m,) of Clough–Tocher nets: those of :func:`evaluate_clough_tocher` without the
    gradients (de Casteljau point by point in the micro-triangle holding the point: the micro
    cubic changes with the point, so the power form of :meth:`_Query.cubic_values` would need
    three per triangle)."""
    if isinstance(net, RefinedNet):  # built with a fitted function: on the 4-split
        return values_clough_tocher(*net.query(triangulation, simplex, bary))
    query = _Query(net, triangulation, "clough-tocher", 19, simplex, bary)
    _, ordinates, local = _micro_cubics(query)
    return _cubic_value_rows(ordinates, local)[0]


def _micro_cubics(query: _Query, micro: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each point: its micro-triangle ``k`` (m,) (``argmin`` of the coordinates unless
    ``micro`` forces it), the micro cubic's ten ordinates (10, m) and the point's coordinates
    (3, m) in the micro-triangle, as described in :func:`evaluate_clough_tocher`."""
    lam, m = query.lam, query.m
    points = np.arange(m)
    k = np.argmin(lam, axis=0) if micro is None else np.asarray(micro, dtype=np.intp)
    lam_k = lam[k, points]
    local = np.empty((3, m))
    np.subtract(lam[(k + 1) % 3, points], lam_k, out=local[0])
    np.subtract(lam[(k + 2) % 3, points], lam_k, out=local[1])
    np.multiply(lam_k, 3.0, out=local[2])
    # Gather each point's ten micro-triangle ordinates from the column-major (ntri, 19) array.
    flat = np.ravel(query.net.ordinates, order="F")
    ordinates = np.empty((10, m))
    for j in range(10):
        np.take(flat, _MICRO[k, j] * query.net.ntriangles + query.simplex, out=ordinates[j], mode="clip")
    return k, ordinates, local


# --------------------------------------------------------------------------------------------
# The 4-split: the full elements on each triangle split at its edge midpoints
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class MidpointRefinement:
    r"""Each triangle :math:`V_0V_1V_2` split at its edge midpoints :math:`M_i` (on the edge
    opposite :math:`V_i`) into four: :math:`4t` = :math:`(V_0, M_2, M_1)`, :math:`4t+1` =
    :math:`(M_2, V_1, M_0)`, :math:`4t+2` = :math:`(M_1, M_0, V_2)` and the middle :math:`4t+3`
    = :math:`(M_0, M_1, M_2)`, all counter-clockwise. Shared edges share their midpoint, so the
    mesh is conforming; it has what the schemes read of a triangulation (``unit_points``: the
    sites, then the midpoints; ``triangles``, ``neighbors``, ``npoints``, ``ntriangles``).

    A point with coordinates :math:`\lambda` in triangle :math:`t` lies in corner :math:`k`
    when :math:`\lambda_k \ge \tfrac12`, with coordinates :math:`2\lambda - e_k` there
    (:math:`P = \lambda_k V_k + \dots` and :math:`M = (V_a + V_b)/2`), else in the middle one,
    with coordinates :math:`1 - 2\lambda` (:meth:`locate`).
    """

    unit_points: np.ndarray
    triangles: np.ndarray
    neighbors: np.ndarray
    nsites: int

    @property
    def npoints(self) -> int:
        return len(self.unit_points)

    @property
    def ntriangles(self) -> int:
        return len(self.triangles)

    @property
    def midpoints(self) -> np.ndarray:
        """The new vertices (unit coordinates), one per edge of the triangulation."""
        return self.unit_points[self.nsites:]

    @classmethod
    def of(cls, triangulation: "Triangulation") -> "MidpointRefinement":
        """The 4-split of ``triangulation``."""
        points, t = triangulation.unit_points, triangulation.triangles
        n = len(points)
        ends = [np.stack([t[:, (i + 1) % 3] for i in range(3)], axis=1), np.stack([t[:, (i + 2) % 3] for i in range(3)], axis=1)]
        low, high = np.minimum(*ends), np.maximum(*ends)
        edges, index = np.unique((low.astype(np.int64) * n + high).ravel(), return_inverse=True)
        m = n + index.reshape(t.shape)  # m[:, i]: the midpoint of the edge opposite vertex i
        midpoints = (points[edges // n] + points[edges % n]) / 2
        v0, v1, v2 = t[:, 0], t[:, 1], t[:, 2]
        m0, m1, m2 = m[:, 0], m[:, 1], m[:, 2]
        split = np.stack([np.stack(c, axis=1) for c in ((v0, m2, m1), (m2, v1, m0), (m1, m0, v2), (m0, m1, m2))],
                         axis=1).reshape(-1, 3)
        return cls(readonly(np.vstack([points, midpoints])), readonly(np.ascontiguousarray(split)),
                   readonly(np.ascontiguousarray(mesh_neighbors(split))), n)

    def locate(self, simplex: np.ndarray, bary: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Sub-triangles (m,) and coordinates in them (m, 3) of points given in the coarse
        triangles (class docstring)."""
        simplex = np.asarray(simplex)
        bary = np.asarray(bary, dtype=float)
        if simplex.ndim != 1 or bary.shape != (len(simplex), 3):
            raise ValueError(
                f"simplex must be (m,) triangle indices and bary (m, 3); got {simplex.shape} and {bary.shape}"
            )
        rows = np.arange(len(simplex))
        k = np.argmax(bary, axis=1)
        corner = bary[rows, k] >= 0.5
        local = 1.0 - 2.0 * bary
        doubled = 2.0 * bary[corner]
        doubled[np.arange(len(doubled)), k[corner]] -= 1.0
        local[corner] = doubled
        return 4 * simplex.astype(np.intp, copy=False) + np.where(corner, k, 3), local


@dataclass(frozen=True, eq=False)
class RefinedNet:
    """A net built on the :class:`MidpointRefinement` of the triangulation (:func:`build_bezier_c1_split`,
    :func:`build_clough_tocher_split`); the scheme's ``evaluate`` and ``values`` read it through
    :meth:`query`."""

    scheme: str
    mesh: MidpointRefinement
    net: ControlNet

    @property
    def ntriangles(self) -> int:
        return self.mesh.ntriangles // 4

    @property
    def nbytes(self) -> int:
        return self.net.nbytes + self.mesh.unit_points.nbytes + self.mesh.triangles.nbytes + self.mesh.neighbors.nbytes

    def query(self, triangulation: "Triangulation", simplex, bary):
        """``(net, mesh, sub_simplex, sub_bary)`` for points given in ``triangulation``'s triangles."""
        if triangulation.ntriangles != self.ntriangles:
            raise ValueError(
                f"control net has {self.ntriangles} triangles but the triangulation has "
                f"{triangulation.ntriangles}: it was built for another triangulation"
            )
        return (self.net, self.mesh, *self.mesh.locate(simplex, bary))

    def __repr__(self) -> str:
        return f"RefinedNet({self.scheme!r}, ntriangles={self.ntriangles}, split into {self.mesh.ntriangles})"


def _split_data(triangulation: "Triangulation", z: np.ndarray, gradients: np.ndarray, fitted: "FittedFunction"):
    """The 4-split and the data at its vertices: the sites' own, then the fitted function's
    values and gradients at the edge midpoints."""
    z, gradients = _check_data(triangulation, z, gradients)
    mesh = MidpointRefinement.of(triangulation)
    midpoints = mesh.midpoints
    values = np.asarray(fitted(midpoints), dtype=float)
    slopes = np.asarray(fitted.gradient(midpoints), dtype=float)
    if values.shape != (len(midpoints),) or slopes.shape != (len(midpoints), 2) \
            or not (np.isfinite(values).all() and np.isfinite(slopes).all()):
        raise ValueError(
            f"the estimator's fitted function gave values {values.shape} and gradients {slopes.shape} "
            f"(or non-finite ones) at {len(midpoints)} edge midpoints; expected finite ({len(midpoints)},) "
            f"and ({len(midpoints)}, 2)"
        )
    return mesh, np.concatenate([z, values]), np.vstack([gradients, slopes])


def build_bezier_c1_split(triangulation: "Triangulation", z: np.ndarray, gradients: np.ndarray,
                          fitted: "FittedFunction") -> RefinedNet:
    r"""``bezier-c1`` with an estimator's fitted function :math:`s`: the full Goodman–Said
    element on the :class:`MidpointRefinement` of the triangulation.

    The edge midpoints become vertices with :math:`s` and :math:`\nabla s` as their data, and
    every cross-boundary derivative takes its midpoint value from :math:`\nabla s`
    (:func:`quadratic_cross_derivative_interior`). Why: a cubic patch between the sites is
    where the surface loses what the global interpolant has (benchmarks/RESULTS.md); halving
    every edge and matching :math:`s` there brings the patches to within :math:`O(h^4/16)`
    of it. The result interpolates the sites' values and gradients, is C1 (the split is
    conforming and every edge's two triangles share its direction and midpoint slope),
    affine invariant given an affine-invariant :math:`s`, and reproduces cubics given a
    cubic's data and :math:`s`.
    """
    mesh, values, slopes = _split_data(triangulation, z, gradients, fitted)
    return RefinedNet("bezier-c1", mesh, build_bezier_c1(mesh, values, slopes, fitted))


def build_clough_tocher_split(triangulation: "Triangulation", z: np.ndarray, gradients: np.ndarray,
                              fitted: "FittedFunction") -> RefinedNet:
    """``clough-tocher`` with an estimator's fitted function: the full Clough–Tocher element on
    the :class:`MidpointRefinement` (as :func:`build_bezier_c1_split`)."""
    mesh, values, slopes = _split_data(triangulation, z, gradients, fitted)
    return RefinedNet("clough-tocher", mesh, build_clough_tocher(mesh, values, slopes, fitted))
