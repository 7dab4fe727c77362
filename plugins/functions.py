r"""The six standard test functions of Franke (1979) and Renka & Cline (1984) on [0, 1]².

Each is registered as an :class:`engine.TestFunction` with its *analytic* gradient
``(fx, fy)`` and Hessian ``(fxx, fxy, fyy)``, so reconstructions can be compared with exact
derivatives, not finite-difference estimates of them.

.. math::

    F_1 &= \tfrac34 e^{-((9x-2)^2 + (9y-2)^2)/4}
           + \tfrac34 e^{-(9x+1)^2/49 - (9y+1)/10}
           + \tfrac12 e^{-((9x-7)^2 + (9y-3)^2)/4}
           - \tfrac15 e^{-(9x-4)^2 - (9y-7)^2}
           && \text{franke, "Franke's exponential"} \\
    F_2 &= \bigl(\tanh(9y - 9x) + 1\bigr) / 9                  && \text{cliff} \\
    F_3 &= \bigl(1.25 + \cos 5.4y\bigr) / \bigl(6 + 6(3x-1)^2\bigr) && \text{saddle} \\
    F_4 &= \tfrac13 \exp\bigl(-\tfrac{81}{16}\,r^2\bigr)      && \text{gentle} \\
    F_5 &= \tfrac13 \exp\bigl(-\tfrac{81}{4}\,r^2\bigr)       && \text{steep} \\
    F_6 &= \sqrt{64 - 81 r^2}\,/\,9 - \tfrac12                 && \text{sphere}

with :math:`r^2 = (x - \tfrac12)^2 + (y - \tfrac12)^2`.

Derivatives, in closed form:

* ``franke``, ``gentle`` and ``steep`` are sums of separable bumps
  :math:`g = A e^{-(u(x) + v(y))}`, for which :math:`g_x = -u'g`, :math:`g_y = -v'g`,
  :math:`g_{xx} = (u'^2 - u'')g`, :math:`g_{xy} = u'v'g`, :math:`g_{yy} = (v'^2 - v'')g`.
* ``cliff`` is :math:`c(y - x)` with :math:`c(s) = (\tanh 9s + 1)/9`, so
  :math:`f_y = -f_x = \operatorname{sech}^2 9s` and
  :math:`f_{xx} = f_{yy} = -f_{xy} = -18 \tanh(9s) \operatorname{sech}^2 9s`.
* ``saddle`` is :math:`N(y)/D(x)`; with :math:`R = 1/D`, :math:`R' = -D'/D^2` and
  :math:`R'' = (2D'^2 - D D'')/D^3`.
* ``sphere``, with :math:`a = x - \tfrac12`, :math:`b = y - \tfrac12`, :math:`w = \sqrt{64 - 81r^2}`:
  :math:`f_x = -9a/w`, :math:`f_y = -9b/w`, :math:`f_{xx} = -9(64 - 81b^2)/w^3`,
  :math:`f_{xy} = -729ab/w^3`, :math:`f_{yy} = -9(64 - 81a^2)/w^3`. It is defined on the disc
  :math:`r < 8/9`, which contains [0, 1]²; outside it the values are NaN.

A note on the source paper (Awang & Rahma, in ``/work/shared/paper``): its equations print the
saddle with :math:`\cos 4.5y` and the sphere as :math:`\sqrt{64 - 81r^2/9 - 0.5}` (the root
closing after the :math:`-0.5`). Both are typesetting slips; this module uses the standard
definitions above, as published by Franke and by Renka & Cline (the paper cites the latter).

All functions are vectorised: inputs broadcast against each other, and every returned array
(constant terms included) has the broadcast input shape.

References
----------
R. Franke (1979). *A critical comparison of some methods for interpolation of scattered data.*
Naval Postgraduate School, report NPS-53-79-003.

R. J. Renka and A. K. Cline (1984). A triangle-based C¹ interpolation method.
*Rocky Mountain Journal of Mathematics* 14(1), 223-237.
"""

from __future__ import annotations

from functools import partial
from typing import Callable

import numpy as np

from engine.hooks import hookimpl
from engine.types import TestFunction

Jet = tuple[np.ndarray, np.ndarray, np.ndarray]  # (u, u', u'') of a one-variable function


def _inputs(x, y) -> tuple[np.ndarray, np.ndarray]:
    """Float arrays of the common broadcast shape."""
    return np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))


# --- separable Gaussian bumps: franke, gentle, steep ------------------------------------------


def _square(scale: float, shift: float, width: float) -> Callable[[np.ndarray], Jet]:
    """``t -> (scale*t - shift)**2 / width`` with its first and second derivatives."""

    def jet(t: np.ndarray) -> Jet:
        d = scale * t - shift
        return d * d / width, 2 * scale * d / width, np.full_like(t, 2 * scale**2 / width)

    return jet


def _line(scale: float, shift: float, width: float) -> Callable[[np.ndarray], Jet]:
    """``t -> (scale*t - shift) / width`` with its first and second derivatives."""

    def jet(t: np.ndarray) -> Jet:
        return (scale * t - shift) / width, np.full_like(t, scale / width), np.zeros_like(t)

    return jet


# Each bump is (A, u, v) for A * exp(-(u(x) + v(y))).
Bump = tuple[float, Callable[[np.ndarray], Jet], Callable[[np.ndarray], Jet]]

_FRANKE_BUMPS: tuple[Bump, ...] = (
    (0.75, _square(9, 2, 4), _square(9, 2, 4)),
    (0.75, _square(9, -1, 49), _line(9, -1, 10)),
    (0.50, _square(9, 7, 4), _square(9, 3, 4)),
    (-0.20, _square(9, 4, 1), _square(9, 7, 1)),
)
# 81/16 (x - 1/2)^2 = (9x - 4.5)^2 / 16, and 81/4 (x - 1/2)^2 = (9x - 4.5)^2 / 4.
_GENTLE_BUMPS: tuple[Bump, ...] = ((1 / 3, _square(9, 4.5, 16), _square(9, 4.5, 16)),)
_STEEP_BUMPS: tuple[Bump, ...] = ((1 / 3, _square(9, 4.5, 4), _square(9, 4.5, 4)),)


def _bumps_value(bumps: tuple[Bump, ...], x, y) -> np.ndarray:
    x, y = _inputs(x, y)
    f = np.zeros_like(x)
    for amplitude, u, v in bumps:
        f += amplitude * np.exp(-(u(x)[0] + v(y)[0]))
    return f


def _bumps_gradient(bumps: tuple[Bump, ...], x, y) -> tuple[np.ndarray, np.ndarray]:
    x, y = _inputs(x, y)
    fx, fy = np.zeros_like(x), np.zeros_like(x)
    for amplitude, u, v in bumps:
        (u0, u1, _), (v0, v1, _) = u(x), v(y)
        g = amplitude * np.exp(-(u0 + v0))
        fx -= u1 * g
        fy -= v1 * g
    return fx, fy


def _bumps_hessian(bumps: tuple[Bump, ...], x, y) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    x, y = _inputs(x, y)
    fxx, fxy, fyy = np.zeros_like(x), np.zeros_like(x), np.zeros_like(x)
    for amplitude, u, v in bumps:
        (u0, u1, u2), (v0, v1, v2) = u(x), v(y)
        g = amplitude * np.exp(-(u0 + v0))
        fxx += (u1 * u1 - u2) * g
        fxy += u1 * v1 * g
        fyy += (v1 * v1 - v2) * g
    return fxx, fxy, fyy


# --- cliff ----------------------------------------------------------------------------------


def _cliff_tanh_sech2(x, y) -> tuple[np.ndarray, np.ndarray]:
    """``tanh(9(y - x))`` and ``sech²(9(y - x))``; the latter as 4e/(1+e)², e = exp(-2|s|),
    which neither overflows (as cosh would) nor cancels (as 1 - tanh² would) far from the cliff."""
    x, y = _inputs(x, y)
    s = 9 * (y - x)
    e = np.exp(-2 * np.abs(s))
    return np.tanh(s), 4 * e / (1 + e) ** 2


def _cliff(x, y) -> np.ndarray:
    x, y = _inputs(x, y)
    return (np.tanh(9 * (y - x)) + 1) / 9


def _cliff_gradient(x, y) -> tuple[np.ndarray, np.ndarray]:
    _, sech2 = _cliff_tanh_sech2(x, y)
    return -sech2, sech2


def _cliff_hessian(x, y) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    tanh, sech2 = _cliff_tanh_sech2(x, y)
    c2 = -18 * tanh * sech2
    return c2, -c2, c2.copy()


# --- saddle ---------------------------------------------------------------------------------

_SADDLE_K = 5.4  # the paper prints 4.5; 5.4 is Franke's


def _saddle_parts(x, y):
    """N(y) = 1.25 + cos(5.4y) and R(x) = 1/(6 + 6(3x-1)²), each with two derivatives."""
    x, y = _inputs(x, y)
    ky = _SADDLE_K * y
    n = (1.25 + np.cos(ky), -_SADDLE_K * np.sin(ky), -(_SADDLE_K**2) * np.cos(ky))
    d = 6 + 6 * (3 * x - 1) ** 2
    d1 = 36 * (3 * x - 1)
    r = (1 / d, -d1 / d**2, (2 * d1**2 - 108 * d) / d**3)
    return n, r


def _saddle(x, y) -> np.ndarray:
    x, y = _inputs(x, y)
    return (1.25 + np.cos(_SADDLE_K * y)) / (6 + 6 * (3 * x - 1) ** 2)


def _saddle_gradient(x, y) -> tuple[np.ndarray, np.ndarray]:
    (n0, n1, _), (r0, r1, _) = _saddle_parts(x, y)
    return n0 * r1, n1 * r0


def _saddle_hessian(x, y) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    (n0, n1, n2), (r0, r1, r2) = _saddle_parts(x, y)
    return n0 * r2, n1 * r1, n2 * r0


# --- sphere ---------------------------------------------------------------------------------


def _sphere_parts(x, y) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """a = x - 1/2, b = y - 1/2 and w = sqrt(64 - 81(a² + b²)), NaN outside the disc."""
    x, y = _inputs(x, y)
    a, b = x - 0.5, y - 0.5
    with np.errstate(invalid="ignore"):
        w = np.sqrt(64 - 81 * (a * a + b * b))
    return a, b, w


def _sphere(x, y) -> np.ndarray:
    _, _, w = _sphere_parts(x, y)
    return w / 9 - 0.5


def _sphere_gradient(x, y) -> tuple[np.ndarray, np.ndarray]:
    a, b, w = _sphere_parts(x, y)
    with np.errstate(divide="ignore", invalid="ignore"):
        return -9 * a / w, -9 * b / w


def _sphere_hessian(x, y) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    a, b, w = _sphere_parts(x, y)
    with np.errstate(divide="ignore", invalid="ignore"):
        w3 = w**3
        return -9 * (64 - 81 * b * b) / w3, -729 * a * b / w3, -9 * (64 - 81 * a * a) / w3


# --- registration ---------------------------------------------------------------------------

def _bumps(name: str, bumps: tuple[Bump, ...], label: str) -> TestFunction:
    """A sum of separable bumps, its value and derivatives bound to its bump list (partials,
    not closures, so the functions pickle)."""
    return TestFunction(name, partial(_bumps_value, bumps), partial(_bumps_gradient, bumps),
                        partial(_bumps_hessian, bumps), label=label)


#: The built-in test functions, in the order menus and reports list them.
FUNCTIONS: tuple[TestFunction, ...] = (
    _bumps("franke", _FRANKE_BUMPS, "Franke's exponential"),
    TestFunction("cliff", _cliff, _cliff_gradient, _cliff_hessian, label="Cliff"),
    TestFunction("saddle", _saddle, _saddle_gradient, _saddle_hessian, label="Saddle"),
    _bumps("gentle", _GENTLE_BUMPS, "Gentle"),
    _bumps("steep", _STEEP_BUMPS, "Steep"),
    TestFunction("sphere", _sphere, _sphere_gradient, _sphere_hessian, label="Sphere"),
)


@hookimpl
def bezsurf_test_functions(register: Callable[[TestFunction], None]) -> None:
    """Register Franke's six test functions."""
    for function in FUNCTIONS:
        register(function)
