r"""MATLAB's ``peaks`` function, mapped onto the unit square, with exact derivatives.

MATLAB defines, on :math:`(u, v) \in [-3, 3]^2`,

.. math::

    P(u, v) = 3(1-u)^2 e^{-u^2-(v+1)^2}
              - 10\left(\tfrac{u}{5} - u^3 - v^5\right) e^{-u^2-v^2}
              - \tfrac13 e^{-(u+1)^2-v^2}.

bezsurf's site sets live in [0, 1]², so the plugin registers
:math:`f(x, y) = P(6x - 3, 6y - 3)`; by the chain rule :math:`f_x = 6 P_u`,
:math:`f_{xx} = 36 P_{uu}` and so on. Values range over about [-6.5, 8.1].

Each of the three terms has the form :math:`p(u, v)\, e^{q(u, v)}` with :math:`p` a polynomial
and :math:`q` a quadratic with :math:`q_{uv} = 0`, so

.. math::

    (p e^q)_u &= (p_u + p q_u) e^q, \\
    (p e^q)_{uu} &= (p_{uu} + 2 p_u q_u + p (q_{uu} + q_u^2)) e^q, \\
    (p e^q)_{uv} &= (p_{uv} + p_u q_v + p_v q_u + p q_u q_v) e^q,

and symmetrically in :math:`v`. :func:`_terms` lists :math:`p, q` and their partial derivatives
for each term; the functions below only sum them.
"""

from __future__ import annotations

import numpy as np

SCALE = 6.0  # u = SCALE * x - 3


def _terms(u: np.ndarray, v: np.ndarray):
    """For each term: (p, p_u, p_v, p_uu, p_uv, p_vv), (q, q_u, q_v, q_uu, q_vv)."""
    zero = np.zeros_like(u)
    one = np.ones_like(u)
    return [
        # 3 (1-u)^2 exp(-u^2 - (v+1)^2)
        ((3 * (1 - u) ** 2, -6 * (1 - u), zero, 6 * one, zero, zero),
         (-(u**2) - (v + 1) ** 2, -2 * u, -2 * (v + 1), -2 * one, -2 * one)),
        # -10 (u/5 - u^3 - v^5) exp(-u^2 - v^2) = (-2u + 10u^3 + 10v^5) exp(...)
        ((-2 * u + 10 * u**3 + 10 * v**5, -2 + 30 * u**2, 50 * v**4, 60 * u, zero, 200 * v**3),
         (-(u**2) - v**2, -2 * u, -2 * v, -2 * one, -2 * one)),
        # -1/3 exp(-(u+1)^2 - v^2)
        ((-one / 3, zero, zero, zero, zero, zero),
         (-((u + 1) ** 2) - v**2, -2 * (u + 1), -2 * v, -2 * one, -2 * one)),
    ]


def _uv(x, y) -> tuple[np.ndarray, np.ndarray]:
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    return SCALE * x - 3.0, SCALE * y - 3.0


def peaks(x, y) -> np.ndarray:
    """``peaks`` on [0, 1]²: ``f(0.5, 0.5) = P(0, 0) = 3/e - 1/(3e) ≈ 0.981``."""
    u, v = _uv(x, y)
    return sum(p[0] * np.exp(q[0]) for p, q in _terms(u, v))


def peaks_gradient(x, y) -> tuple[np.ndarray, np.ndarray]:
    """``(f_x, f_y)``, exact."""
    u, v = _uv(x, y)
    fu = fv = 0.0
    for (p, pu, pv, *_), (q, qu, qv, *_) in _terms(u, v):
        e = np.exp(q)
        fu = fu + (pu + p * qu) * e
        fv = fv + (pv + p * qv) * e
    return SCALE * fu, SCALE * fv


def peaks_hessian(x, y) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(f_xx, f_xy, f_yy)``, exact."""
    u, v = _uv(x, y)
    fuu = fuv = fvv = 0.0
    for (p, pu, pv, puu, puv, pvv), (q, qu, qv, quu, qvv) in _terms(u, v):
        e = np.exp(q)
        fuu = fuu + (puu + 2 * pu * qu + p * (quu + qu**2)) * e
        fuv = fuv + (puv + pu * qv + pv * qu + p * qu * qv) * e
        fvv = fvv + (pvv + 2 * pv * qv + p * (qvv + qv**2)) * e
    s2 = SCALE * SCALE
    return s2 * fuu, s2 * fuv, s2 * fvv
