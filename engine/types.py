"""The small value types that plugins register: test functions, derivative estimators, patch schemes.

Each is a frozen dataclass so a registered object cannot be changed behind the registry's back.
They carry callables, not classes to subclass, so a plugin stays a few lines long::

    import numpy as np
    import engine

    def peaks(x, y):
        return 3 * (1 - x) ** 2 * np.exp(-x**2 - (y + 1) ** 2)

    @engine.hookimpl
    def bezsurf_test_functions(register):
        register(engine.TestFunction(name="peaks", f=peaks))
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, Protocol

import numpy as np

if TYPE_CHECKING:  # pragma: no cover - typing only
    from engine.triangulation import Triangulation

ArrayFn = Callable[[np.ndarray, np.ndarray], Any]


@dataclass(frozen=True)
class TestFunction:
    """A bivariate function ``z = f(x, y)`` to reconstruct and measure errors against.

    Parameters
    ----------
    name:
        Registry key, lower case, no spaces (``"franke"``).
    f:
        ``f(x, y) -> z``, vectorised over numpy arrays of any (equal) shape.
    gradient:
        Optional ``gradient(x, y) -> (fx, fy)``. Without it, reconstruction with exact
        gradients is unavailable for this function (reports say so) but everything else works.
    hessian:
        Optional ``hessian(x, y) -> (fxx, fxy, fyy)``.
    label:
        Human-readable name for menus and tables; defaults to ``name``.
    domain:
        ``(xmin, xmax, ymin, ymax)`` the function is meant to be sampled on.
    """

    __test__ = False  # not a pytest test class, despite the name

    name: str
    f: ArrayFn
    gradient: ArrayFn | None = None
    hessian: ArrayFn | None = None
    label: str | None = None
    domain: tuple[float, float, float, float] = (0.0, 1.0, 0.0, 1.0)

    def __call__(self, x: Any, y: Any) -> np.ndarray:
        """Evaluate ``f`` on broadcast arrays and check the shape it returned."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        z = np.asarray(self.f(x, y), dtype=float)
        if z.shape != x.shape:
            raise ValueError(
                f"test function {self.name!r} returned shape {z.shape} for inputs of shape "
                f"{x.shape}; it must return one value per point"
            )
        return z

    @property
    def title(self) -> str:
        """The label if one was given, else the name."""
        return self.label or self.name


class EstimateFn(Protocol):
    def __call__(
        self, triangulation: "Triangulation", z: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray | None]: ...


@dataclass(frozen=True)
class DerivativeEstimator:
    """Estimates first (and optionally second) partial derivatives at every site.

    ``estimate(triangulation, z)`` receives the triangulation in its *unit* coordinates
    (``triangulation.unit_points``, the sites centred and scaled into about [-0.5, 0.5]²,
    so the estimator does not depend on units) and the values ``z`` (n,). It returns
    ``(gradients, hessians)``: gradients of shape (n, 2) as (fx, fy) and hessians of shape
    (n, 3) as (fxx, fxy, fyy) or ``None``, all with respect to the unit coordinates.
    The engine converts them back to the user's coordinates.

    ``needs_triangulation``: an estimator that uses only ``unit_points`` and ``npoints`` (a
    nearest-neighbour or global fit, not the Delaunay neighbours) may set it to ``False``; it
    then receives a :class:`engine.triangulation.Sites` (the same attributes, no triangles)
    and (from ``engine.surface.OVERLAP_MIN_SITES`` sites on) runs while Qhull triangulates,
    which on two cores hides most of its cost.
    """

    name: str
    estimate: EstimateFn
    label: str | None = None
    description: str = ""
    parameters: dict[str, Any] = field(default_factory=dict)
    needs_triangulation: bool = True

    @property
    def title(self) -> str:
        return self.label or self.name


@dataclass(frozen=True)
class PatchScheme:
    """Builds per-triangle control nets and evaluates them.

    ``build(triangulation, z, gradients) -> net`` receives unit coordinates (see
    :class:`DerivativeEstimator`) and returns an opaque object (usually an array of Bézier
    ordinates, shape (ntri, ...)).
    ``evaluate(net, triangulation, simplex, bary) -> (values, gradients)``: ``simplex`` (m,)
    are triangle indices, ``bary`` (m, 3) the barycentric coordinates of the query points in
    them; it returns values (m,) and gradients (m, 2) with respect to unit coordinates.
    ``continuity`` is 0 for a C0 scheme and 1 for a globally C1 one.

    ``values(net, triangulation, simplex, bary) -> values`` is optional: the values (m,) alone,
    equal to ``evaluate(...)[0]`` up to rounding. Views, reports and ``surf(x, y)`` need only
    values, and a scheme that skips the gradients does less work (on grids the built-in
    ``bezier`` and ``bezier-c1`` take about half the time of their ``evaluate``); without it
    the engine calls ``evaluate`` and drops the gradients. It is the last field, so
    positional construction is unchanged.

    Grid nodes reach both callables grouped by triangle (each triangle's points consecutive,
    triangles in increasing order), so a scheme may do per-triangle work once per group;
    ``bary`` is then a transposed view of a (3, m) array (``np.ascontiguousarray(bary.T)``
    costs nothing), so do not rely on it being C-contiguous.
    """

    name: str
    build: Callable[..., Any]
    evaluate: Callable[..., tuple[np.ndarray, np.ndarray]]
    continuity: int = 1
    label: str | None = None
    description: str = ""
    values: Callable[..., np.ndarray] | None = None

    @property
    def title(self) -> str:
        return self.label or self.name
