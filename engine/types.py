"""The value types that plugins register, and the contract of each callable they carry.

Three kinds: test functions, derivative estimators, patch schemes. Each is a frozen dataclass
(a registered object cannot change behind the registry's back) that carries callables, not a
class to subclass, so a plugin stays a few lines long::

    import numpy as np
    import engine

    def peaks(x, y):
        return 3 * (1 - x) ** 2 * np.exp(-x**2 - (y + 1) ** 2)

    @engine.hookimpl
    def bezsurf_test_functions(register):
        register(engine.TestFunction(name="peaks", f=peaks))

Each type also says, as data, everything the host needs to know about its kind: the hook that
registers it (``hook``), the registry table it goes in (``kind``), the word messages use
(``noun``) and, in each callable field's ``metadata["returns"]``, a :class:`Returns`: what the
callable must return, checked on every call by :func:`engine.guard.guard`; each object says
why it cannot be registered (``registration_problem()``). Adding a kind of
plugin object is a new class here, listed in :data:`KINDS`, plus its hookspec in
:mod:`engine.hooks`; the registry, the guard and ``bezsurf plugins`` read the rest from here.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, Any, Callable, ClassVar, Protocol

import numpy as np

from engine.guard import printable

if TYPE_CHECKING:  # pragma: no cover - typing only
    from engine.triangulation import Triangulation

ArrayFn = Callable[[np.ndarray, np.ndarray], Any]

#: Plugin names and registered objects' names: a letter, then letters, digits, ``_``, ``.`` or
#: ``-``; at most 64 characters. Safe on a terminal, usable on the command line (``--functions a,b``).
NAME_PATTERN = re.compile(r"[A-Za-z][A-Za-z0-9_.-]{0,63}")


def name_problem(name: Any) -> str | None:
    """Why ``name`` is not a valid plugin or object name, or ``None`` if it is.

    >>> name_problem("two words")
    "name 'two words' is not valid: use a letter, then letters, digits, '_', '.' or '-' (at most 64)"
    """
    if isinstance(name, str) and NAME_PATTERN.fullmatch(name):
        return None
    return f"name {printable(repr(name)[:80])} is not valid: use a letter, then letters, digits, '_', '.' or '-' (at most 64)"


# ----------------------------------------------------------------------------------------------
# contracts: what a plugin callable must return


@dataclass(frozen=True)
class Part:
    """One array a plugin callable returns.

    Parameters
    ----------
    name : str
        What messages call it (``"gradients"``).
    columns : int or None
        ``None``: the array has exactly the call's leading shape; ``k``: shape ``(n, k)``.
    finite : bool
        Whether NaN and inf are refused (a test function may be undefined somewhere).
    optional : bool
        Whether ``None`` is accepted in its place (an estimator without Hessians).
    """

    name: str
    columns: int | None = None
    finite: bool = True
    optional: bool = False


def inputs_shape(args: tuple) -> tuple[int, ...]:
    """The broadcast shape of a test function's ``(x, y)``."""
    return np.broadcast_shapes(np.shape(args[0]), np.shape(args[1]))


def sites_shape(args: tuple) -> tuple[int, ...]:
    """``(n,)`` for ``estimate(triangulation, z)``: one row per site."""
    return (len(args[1]),)


def points_shape(args: tuple) -> tuple[int, ...]:
    """``(m,)`` for ``evaluate(net, triangulation, simplex, bary)``: one row per query point."""
    return (len(args[2]),)


@dataclass(frozen=True)
class Returns:
    """The contract of one callable field, read by :func:`engine.guard.guard`.

    Parameters
    ----------
    parts : tuple of Part, or None
        One part: the callable returns that array; several: a tuple of them; ``None``: any
        object (a scheme's opaque control net).
    shape : callable
        ``shape(args) -> tuple``: the leading shape every part must have, from the call's
        positional arguments.
    readonly : tuple of int
        Positional arguments passed as read-only views (the caller's data).
    role : str or None
        Named in messages after the object (``"scheme 's' (evaluate)"``); ``None`` for the
        object's main callable.
    hint : str
        Appended to a shape error (how to fix the usual mistake).
    """

    parts: tuple[Part, ...] | None
    shape: Callable[[tuple], tuple[int, ...]] = inputs_shape
    readonly: tuple[int, ...] = ()
    role: str | None = None
    hint: str = ""


def _contract(**kwargs: Any) -> dict[str, Returns]:
    return {"returns": Returns(**kwargs)}


_ONE_PER_POINT = " (one value per input point: write a constant as 0 * x + c)"


class _Registrable:
    """What every registrable type has: a name, an optional label, the kind it belongs to.

    A subclass names its kind in its class statement, ``class TestFunction(_Registrable,
    kind="functions", hook="bezsurf_test_functions", noun="test function")``: the registry's
    table, the hook that registers it, and the word messages use ("test function 'franke'").
    """

    kind: ClassVar[str]
    hook: ClassVar[str]
    noun: ClassVar[str]
    name: str
    label: str | None

    def __init_subclass__(cls, *, kind: str, hook: str, noun: str, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls.kind, cls.hook, cls.noun = kind, hook, noun

    @property
    def title(self) -> str:
        """The label if one was given, else the name."""
        return self.label or self.name

    @classmethod
    def contracts(cls) -> dict[str, Returns]:
        """The callable fields and their contracts (each field's ``metadata["returns"]``)."""
        return {f.name: f.metadata["returns"] for f in fields(cls) if "returns" in f.metadata}

    def registration_problem(self) -> str | None:
        """Why the object cannot be registered, or ``None``: its name, its callables and texts,
        then what its own kind checks (:meth:`invalid`).

        >>> TestFunction(name="nf", f=3).registration_problem()
        "'nf': f must be callable, got int"
        """
        if (problem := name_problem(self.name)) is not None:
            return problem
        for f in fields(self):
            value, optional = getattr(self, f.name), f.default is None
            if "returns" in f.metadata and not callable(value) and not (value is None and optional):
                return f"{self.name!r}: {f.name} must be callable{' or None' if optional else ''}, got {type(value).__name__}"
            if f.name in ("label", "description") and not isinstance(value, (str, type(None))):
                return f"{self.name!r}: {f.name} must be a string, got {type(value).__name__}"
        invalid = self.invalid()
        return None if invalid is None else f"{self.name!r}: {invalid}"

    def invalid(self) -> str | None:
        """What this kind refuses beyond names, callables and texts, or ``None``."""
        return None


# ----------------------------------------------------------------------------------------------
# the three kinds


@dataclass(frozen=True)
class TestFunction(_Registrable, kind="functions", hook="bezsurf_test_functions", noun="test function"):
    """A bivariate function ``z = f(x, y)`` to reconstruct and measure errors against.

    Parameters
    ----------
    name : str
        Registry key (``"franke"``); see :data:`NAME_PATTERN`.
    f : callable
        ``f(x, y) -> z``, vectorised over numpy arrays of any (equal) shape, in the user's
        coordinates; returns an array of that shape (NaN where undefined).
    gradient : callable, optional
        ``gradient(x, y) -> (fx, fy)``. Without it, reconstruction with exact gradients is
        unavailable for this function (reports say so) but everything else works.
    hessian : callable, optional
        ``hessian(x, y) -> (fxx, fxy, fyy)``.
    label : str, optional
        Human-readable name for menus and tables; defaults to ``name``.
    domain : tuple of float
        ``(xmin, xmax, ymin, ymax)`` the function is meant to be sampled on.

    Examples
    --------
    >>> plane = TestFunction(name="plane", f=lambda x, y: x + 2 * y)
    >>> float(plane(1.0, 0.5))
    2.0
    """

    __test__ = False  # not a pytest test class, despite the name

    name: str
    f: ArrayFn = field(metadata=_contract(parts=(Part("values", finite=False),), hint=_ONE_PER_POINT))
    gradient: ArrayFn | None = field(default=None, metadata=_contract(
        parts=(Part("fx", finite=False), Part("fy", finite=False)), role="gradient", hint=_ONE_PER_POINT))
    hessian: ArrayFn | None = field(default=None, metadata=_contract(
        parts=(Part("fxx", finite=False), Part("fxy", finite=False), Part("fyy", finite=False)),
        role="hessian", hint=_ONE_PER_POINT))
    label: str | None = None
    domain: tuple[float, float, float, float] = (0.0, 1.0, 0.0, 1.0)

    def __call__(self, x: Any, y: Any) -> np.ndarray:
        """``f`` on the broadcast float arrays of ``x`` and ``y``."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        return np.asarray(self.f(x, y), dtype=float)

    def sample(self, x: Any, y: Any) -> np.ndarray:
        """The function at the sites ``(x, y)``, as data to reconstruct from: every value finite,
        else a ``ValueError`` naming the function (and, for a plugin's, the plugin).

        >>> TestFunction(name="root", f=lambda x, y: np.sqrt(x - 0.5)).sample([0.9, 0.1], [0.0, 0.0])
        Traceback (most recent call last):
        ...
        ValueError: test function 'root' is NaN or infinite at 1 of the 2 sites (first at (x, y) = (0.1, 0)); it cannot be sampled as data
        """
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        with np.errstate(all="ignore"):  # what is undefined is reported below, not warned about
            z = self(x, y)
        bad = ~np.isfinite(z)
        if bad.any():
            first = np.flatnonzero(bad.ravel())[0]
            raise ValueError(f"{self.described} is NaN or infinite at {int(bad.sum())} of the {z.size} sites (first at "
                             f"(x, y) = ({x.ravel()[first]:.6g}, {y.ravel()[first]:.6g})); it cannot be sampled as data")
        return z

    @property
    def described(self) -> str:
        """How messages name it: ``test function 'name'``, after its plugin for a plugin's (the
        guarded callable, :func:`engine.guard.guard`, carries that text)."""
        return getattr(self.f, "what", f"test function {self.name!r}")

    def invalid(self) -> str | None:
        try:
            xmin, xmax, ymin, ymax = (float(v) for v in self.domain)
        except (TypeError, ValueError):
            return f"domain must be (xmin, xmax, ymin, ymax), got {self.domain!r}"
        if not all(math.isfinite(v) for v in (xmin, xmax, ymin, ymax)) or xmin >= xmax or ymin >= ymax:
            return f"domain {self.domain!r} is not a finite box with xmin < xmax, ymin < ymax"
        return None


class FittedFunction(Protocol):
    """The function an estimator fitted through the data (:attr:`DerivativeEstimator.fitted`),
    in unit coordinates: ``s(points (m, 2)) -> values (m,)`` and ``s.gradient(points) -> (m, 2)``."""

    def __call__(self, points: np.ndarray) -> np.ndarray: ...

    def gradient(self, points: np.ndarray) -> np.ndarray: ...


class EstimateFn(Protocol):
    def __call__(
        self, triangulation: "Triangulation", z: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray | None]: ...


@dataclass(frozen=True)
class DerivativeEstimator(_Registrable, kind="estimators", hook="bezsurf_derivative_estimators",
                          noun="estimator"):
    """Estimates first (and optionally second) partial derivatives at every site.

    Parameters
    ----------
    name : str
        Registry key (``"cubic"``).
    estimate : callable
        ``estimate(triangulation, z) -> (gradients, hessians)``. It receives the triangulation
        in its *unit* coordinates (``triangulation.unit_points``, the sites centred and scaled
        into about [-0.5, 0.5]², so the estimator does not depend on units) and the values
        ``z`` (n,), read-only. It returns gradients (n, 2) as (fx, fy) and hessians (n, 3) as
        (fxx, fxy, fyy) or ``None``, finite, with respect to the unit coordinates; the engine
        converts them back to the user's coordinates.
    label, description : str, optional
        For menus, tables and ``bezsurf plugins``.
    parameters : dict
        The estimator's fixed parameters, for reports.
    needs_triangulation : bool
        An estimator that uses only ``unit_points`` and ``npoints`` (a nearest-neighbour or
        global fit, not the Delaunay neighbours) may set it to ``False``; it then receives a
        :class:`engine.triangulation.Sites` (the same attributes, no triangles) and (from
        ``engine.surface.OVERLAP_MIN_SITES`` sites on) runs while Qhull triangulates, which on
        two cores hides most of its cost.
    fitted : callable, optional
        ``fitted(triangulation, z) -> FittedFunction or None``, called after ``estimate`` with
        the same arguments (so it may reuse the fit): for an estimator that fits one function
        through the data (a global interpolant), that function (:class:`FittedFunction`);
        ``None`` when it has none for these data. A scheme with ``build_full`` then takes its
        cross-boundary derivatives at the edge midpoints from it (:meth:`PatchScheme.build_with`).
    """


    name: str
    estimate: EstimateFn = field(metadata=_contract(
        parts=(Part("gradients", columns=2), Part("hessians", columns=3, optional=True)),
        shape=sites_shape, readonly=(1,)))
    label: str | None = None
    description: str = ""
    parameters: dict[str, Any] = field(default_factory=dict)
    needs_triangulation: bool = True
    fitted: Callable[..., Any] | None = field(default=None, metadata=_contract(
        parts=None, readonly=(1,), role="fitted"))


@dataclass(frozen=True)
class PatchScheme(_Registrable, kind="schemes", hook="bezsurf_patch_schemes", noun="scheme"):
    """Builds per-triangle control nets and evaluates them.

    Parameters
    ----------
    name : str
        Registry key (``"bezier-c1"``).
    build : callable
        ``build(triangulation, z, gradients) -> net`` receives unit coordinates (see
        :class:`DerivativeEstimator`) and returns an opaque object (usually an array of Bézier
        ordinates, shape (ntri, ...)).
    evaluate : callable
        ``evaluate(net, triangulation, simplex, bary) -> (values, gradients)``: ``simplex``
        (m,) are triangle indices, ``bary`` (m, 3) the barycentric coordinates of the query
        points in them; returns values (m,) and gradients (m, 2) with respect to unit
        coordinates, finite.
    continuity : int
        0 for a C0 scheme, 1 for a globally C1 one.
    label, description : str, optional
        For menus, tables and ``bezsurf plugins``.
    values : callable, optional
        ``values(net, triangulation, simplex, bary) -> values``: the values (m,) alone, equal
        to ``evaluate(...)[0]`` up to rounding. Views, reports and ``surf(x, y)`` need only
        values, and a scheme that skips the gradients does less work (on grids the built-in
        ``bezier`` and ``bezier-c1`` take about half the time of their ``evaluate``); without
        it the engine calls ``evaluate`` and drops the gradients.
    build_full : callable, optional
        ``build_full(triangulation, z, gradients, fitted) -> net``, read by the same
        ``evaluate`` and ``values``: the net when the estimator offers its fitted function
        (:attr:`DerivativeEstimator.fitted`), e.g. the full Clough–Tocher element, whose
        cross-boundary derivatives at the edge midpoints come from ``fitted.gradient``.
        ``values`` and ``build_full`` are the last fields, so positional construction is
        unchanged.

    Notes
    -----
    Grid nodes reach ``evaluate`` and ``values`` grouped by triangle (each triangle's points
    consecutive, triangles in increasing order), so a scheme may do per-triangle work once per
    group; ``bary`` is then a transposed view of a (3, m) array (``np.ascontiguousarray(bary.T)``
    costs nothing), so do not rely on it being C-contiguous.
    """


    name: str
    build: Callable[..., Any] = field(metadata=_contract(parts=None, readonly=(1, 2), role="build"))
    evaluate: Callable[..., tuple[np.ndarray, np.ndarray]] = field(metadata=_contract(
        parts=(Part("values"), Part("gradients", columns=2)), shape=points_shape, role="evaluate"))
    continuity: int = 1
    label: str | None = None
    description: str = ""
    values: Callable[..., np.ndarray] | None = field(default=None, metadata=_contract(
        parts=(Part("values"),), shape=points_shape, role="values"))
    build_full: Callable[..., Any] | None = field(default=None, metadata=_contract(
        parts=None, readonly=(1, 2), role="build_full"))

    def build_with(self, estimator: DerivativeEstimator | None, triangulation: "Triangulation",
                   z: np.ndarray, gradients: np.ndarray) -> Any:
        """The net for ``gradients`` from ``estimator`` (``None``: exact gradients): ``build_full``
        with the estimator's fitted function when both are offered, else ``build``."""
        if self.build_full is not None and estimator is not None and estimator.fitted is not None:
            fitted = estimator.fitted(triangulation, z)
            if fitted is not None:
                return self.build_full(triangulation, z, gradients, fitted)
        return self.build(triangulation, z, gradients)

    def invalid(self) -> str | None:
        if self.continuity not in (0, 1):
            return f"continuity must be 0 or 1, got {self.continuity!r}"
        return None


#: Every kind of plugin object, in the order hooks are listed and called.
KINDS: tuple[type, ...] = (TestFunction, DerivativeEstimator, PatchScheme)
