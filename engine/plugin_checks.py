"""Checks on what plugins register and return, with errors that name the plugin.

A plugin is code we did not write: its test function may return the wrong shape, its estimator
may return NaN, its scheme may return gradients of shape (m,) instead of (m, 2). Each check here
turns such a result into one clear sentence naming the plugin, the object and the problem, e.g.::

    plugin 'my_plugin': estimator 'wobbly' returned gradients of shape (3,); expected (36, 2)

instead of a broadcasting error three calls later. Exceptions *raised* by plugin code are
wrapped the same way: a ``ValueError`` (the documented way to reject input, "needs at least 6
sites") stays a ``ValueError`` with the plugin named in front; anything else becomes a
:class:`PluginError` chained to the original.

Two layers use these checks:

* the registry stores every object registered by an *external* plugin wrapped by
  :func:`guard`, so each call of its callables is checked wherever it happens (API, CLI, TUI);
* :func:`checked_estimate`, :func:`checked_build` and :func:`checked_evaluate` check one call
  explicitly, for the engine's own call sites (they also accept objects that never went through
  the registry). Checking twice costs a shape comparison and one ``isfinite`` pass.

Shapes and conventions are those of :mod:`engine.types`; derivatives are with respect to the
triangulation's unit coordinates.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sysconfig
import traceback
from typing import Any, Callable

import numpy as np

from engine.types import DerivativeEstimator, PatchScheme, TestFunction


class PluginError(Exception):
    """A plugin failed to load, raised in a hook, or registered or returned something invalid."""


# ----------------------------------------------------------------------------------------------
# describing plugins and their exceptions


def label(kind: str, name: str, owner: str | None) -> str:
    """``"plugin 'p': estimator 'e'"`` (or just ``"estimator 'e'"`` without an owner)."""
    thing = f"{kind} {name!r}"
    return f"plugin {owner!r}: {thing}" if owner else thing


def describe_exception(exc: BaseException) -> str:
    """``"ZeroDivisionError: division by zero (at plugin.py:12)"``: type, message, and the
    innermost frame, so the plugin author knows where to look without a traceback."""
    text = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    if isinstance(exc, SyntaxError):
        return text  # its message already carries file and line
    frames = [frame for frame in traceback.extract_tb(exc.__traceback__) if _is_plugin_frame(frame.filename)]
    if not frames:
        return text
    last = frames[-1]
    return f"{text} (at {os.path.basename(last.filename)}:{last.lineno})"


_STDLIB = sysconfig.get_paths()["stdlib"] + os.sep
_SITE = tuple({sysconfig.get_paths()[key] + os.sep for key in ("purelib", "platlib")})
_HOST_FILES = {os.path.abspath(__file__), os.path.join(os.path.dirname(os.path.abspath(__file__)), "registry.py")}


def _is_plugin_frame(filename: str) -> bool:
    """Frames worth pointing a plugin author at: not ``<frozen ...>``, the stdlib or the host."""
    if filename.startswith("<"):
        return False
    path = os.path.abspath(filename)
    if path in _HOST_FILES:
        return False
    return path.startswith(_SITE) or not path.startswith(_STDLIB)  # site-packages lies inside stdlib


def _reraise(what: str, exc: Exception) -> None:
    if isinstance(exc, ValueError):
        raise ValueError(f"{what}: {exc}") from exc
    raise PluginError(f"{what} raised {describe_exception(exc)}") from exc


# ----------------------------------------------------------------------------------------------
# what a hook registers


def check_registration(obj: Any) -> str | None:
    """Why ``obj`` (already of the right type) cannot be registered, or ``None`` if it can.

    Names must be usable on the command line (``--functions a,b``): non-empty, no whitespace or
    commas. Callables must be callable; a test function's domain must be a finite box.

    >>> check_registration(TestFunction(name="two words", f=lambda x, y: x))
    "name 'two words' must not contain whitespace or commas"
    """
    name = getattr(obj, "name", None)
    if not isinstance(name, str) or not name.strip():
        return f"registered a {type(obj).__name__} without a name (name={name!r})"
    if any(ch.isspace() or ch == "," for ch in name):
        return f"name {name!r} must not contain whitespace or commas"
    if isinstance(obj, TestFunction):
        required, optional = {"f": obj.f}, {"gradient": obj.gradient, "hessian": obj.hessian}
    elif isinstance(obj, DerivativeEstimator):
        required, optional = {"estimate": obj.estimate}, {}
    elif isinstance(obj, PatchScheme):
        required, optional = {"build": obj.build, "evaluate": obj.evaluate}, {"values": obj.values}
    else:
        return f"cannot register a {type(obj).__name__}"
    for field, fn in required.items():
        if not callable(fn):
            return f"{name!r}: {field} must be callable, got {type(fn).__name__}"
    for field, fn in optional.items():
        if fn is not None and not callable(fn):
            return f"{name!r}: {field} must be callable or None, got {type(fn).__name__}"
    if isinstance(obj, TestFunction):
        try:
            xmin, xmax, ymin, ymax = (float(v) for v in obj.domain)
        except (TypeError, ValueError):
            return f"{name!r}: domain must be (xmin, xmax, ymin, ymax), got {obj.domain!r}"
        if not all(math.isfinite(v) for v in (xmin, xmax, ymin, ymax)) or xmin >= xmax or ymin >= ymax:
            return f"{name!r}: domain {obj.domain!r} is not a finite box with xmin < xmax, ymin < ymax"
    if isinstance(obj, PatchScheme) and obj.continuity not in (0, 1):
        return f"{name!r}: continuity must be 0 or 1, got {obj.continuity!r}"
    return None


# ----------------------------------------------------------------------------------------------
# test functions


def check_function_result(what: str, result: Any, shape: tuple[int, ...], parts: int = 1) -> Any:
    """Check a test function's ``f`` (``parts=1``), ``gradient`` (2) or ``hessian`` (3) result.

    ``shape`` is the broadcast shape of the inputs; every array must have exactly that shape.
    Returns the result as float arrays (a tuple for ``parts > 1``). Non-finite values are
    allowed: a function may be undefined somewhere (``sphere`` outside its disc).
    """
    if parts == 1:
        return _array_of_shape(what, "values", result, shape)
    names = ("fx", "fy") if parts == 2 else ("fxx", "fxy", "fyy")
    if isinstance(result, (str, bytes)) or not hasattr(result, "__len__") or len(result) != parts:
        got = _shape_text(result)
        raise PluginError(
            f"{what} returned {got}; expected a tuple ({', '.join(names)}) of {parts} arrays of shape {shape}"
        )
    return tuple(_array_of_shape(what, part, value, shape) for part, value in zip(names, result))


def _array_of_shape(what: str, part: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise PluginError(f"{what} returned {part} of type {type(value).__name__}; expected numbers") from None
    if array.shape != shape:
        raise PluginError(
            f"{what} returned {part} of shape {array.shape} for inputs of shape {shape}; "
            "it must return one value per point (hint: add 0 * x to broadcast a constant)"
        )
    return array


def _shape_text(value: Any) -> str:
    if isinstance(value, np.ndarray):
        return f"an array of shape {value.shape}"
    if isinstance(value, (tuple, list)):
        return f"a {type(value).__name__} of length {len(value)}"
    return f"a {type(value).__name__}"


# ----------------------------------------------------------------------------------------------
# estimators


def check_estimate_result(
    name: str, owner: str | None, result: Any, n: int
) -> tuple[np.ndarray, np.ndarray | None]:
    """Check what ``estimate(triangulation, z)`` returned for ``n`` sites.

    It must be a pair ``(gradients, hessians)``: gradients (n, 2), hessians (n, 3) or ``None``,
    all finite. Returns them as float arrays; raises :class:`PluginError` naming the plugin.

    >>> g, h = check_estimate_result("flat", None, (np.zeros((4, 2)), None), 4)
    >>> check_estimate_result("flat", "p", (np.zeros(3), None), 4)
    Traceback (most recent call last):
    ...
    engine.plugin_checks.PluginError: plugin 'p': estimator 'flat' returned gradients of shape (3,); expected (4, 2)
    """
    what = label("estimator", name, owner)
    if not isinstance(result, (tuple, list)) or len(result) != 2:
        raise PluginError(
            f"{what} returned {_shape_text(result)}; expected a pair (gradients (n, 2), hessians (n, 3) or None)"
        )
    gradients = _finite_array(what, "gradients", result[0], (n, 2))
    hessians = None if result[1] is None else _finite_array(what, "hessians", result[1], (n, 3))
    return gradients, hessians


def checked_estimate(
    estimator: DerivativeEstimator, owner: str | None, triangulation: Any, z: np.ndarray, **parameters: Any
) -> tuple[np.ndarray, np.ndarray | None]:
    """Call ``estimator.estimate(triangulation, z, **parameters)`` and check the result.

    ``z`` is passed as a read-only view, so a plugin cannot change the caller's data.
    """
    z = _readonly(np.asarray(z, dtype=float))
    what = label("estimator", estimator.name, owner)
    try:
        result = estimator.estimate(triangulation, z, **parameters)
    except (PluginError, KeyboardInterrupt):
        raise
    except Exception as exc:
        _reraise(what, exc)
    return check_estimate_result(estimator.name, owner, result, len(z))


def _finite_array(what: str, part: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise PluginError(f"{what} returned {part} of type {type(value).__name__}; expected an array {shape}") from None
    if array.shape != shape:
        raise PluginError(f"{what} returned {part} of shape {array.shape}; expected {shape}")
    bad = ~np.isfinite(array)
    if bad.any():
        rows = np.flatnonzero(bad.any(axis=-1)) if array.ndim > 1 else np.flatnonzero(bad)
        raise PluginError(
            f"{what} returned {int(bad.sum())} non-finite {part} value(s) (NaN or inf), first at index "
            f"{int(rows[0])}; every value must be finite"
        )
    return array


# ----------------------------------------------------------------------------------------------
# schemes


def check_scheme_result(name: str, owner: str | None, result: Any, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Check what ``evaluate(net, triangulation, simplex, bary)`` returned for ``m`` points:
    a pair ``(values (m,), gradients (m, 2))``, finite. Raises :class:`PluginError`.

    >>> v, g = check_scheme_result("flat", None, (np.zeros(2), np.zeros((2, 2))), 2)
    """
    what = label("scheme", name, owner)
    if not isinstance(result, (tuple, list)) or len(result) != 2:
        raise PluginError(f"{what} returned {_shape_text(result)}; expected a pair (values (m,), gradients (m, 2))")
    return _finite_array(what, "values", result[0], (m,)), _finite_array(what, "gradients", result[1], (m, 2))


def check_values_result(name: str, owner: str | None, result: Any, m: int) -> np.ndarray:
    """Check what the optional ``values(net, triangulation, simplex, bary)`` returned for ``m``
    points: values (m,), finite. Raises :class:`PluginError`.

    >>> check_values_result("flat", "p", np.zeros((2, 1)), 2)
    Traceback (most recent call last):
    ...
    engine.plugin_checks.PluginError: plugin 'p': scheme 'flat' returned values of shape (2, 1); expected (2,)
    """
    return _finite_array(label("scheme", name, owner), "values", result, (m,))


def checked_build(scheme: PatchScheme, owner: str | None, triangulation: Any, z: np.ndarray, gradients: np.ndarray) -> Any:
    """Call ``scheme.build(triangulation, z, gradients)``; exceptions name the plugin."""
    what = label("scheme", scheme.name, owner)
    try:
        return scheme.build(triangulation, _readonly(np.asarray(z, float)), _readonly(np.asarray(gradients, float)))
    except (PluginError, KeyboardInterrupt):
        raise
    except Exception as exc:
        _reraise(f"{what} (build)", exc)


def checked_evaluate(
    scheme: PatchScheme, owner: str | None, net: Any, triangulation: Any, simplex: np.ndarray, bary: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Call ``scheme.evaluate(net, triangulation, simplex, bary)`` and check the result."""
    what = label("scheme", scheme.name, owner)
    try:
        result = scheme.evaluate(net, triangulation, simplex, bary)
    except (PluginError, KeyboardInterrupt):
        raise
    except Exception as exc:
        _reraise(f"{what} (evaluate)", exc)
    return check_scheme_result(scheme.name, owner, result, len(simplex))


def _readonly(a: np.ndarray) -> np.ndarray:
    view = a.view()
    view.flags.writeable = False
    return view


# ----------------------------------------------------------------------------------------------
# wrapping registered objects


@dataclasses.dataclass(frozen=True)
class Guarded:
    """A plugin callable that checks every call and names its plugin when something is wrong.

    ``check(self, result, args)`` validates the result (and may convert it); exceptions are
    re-raised as described in the module docstring. A module-level class rather than a
    closure, so a guarded object can still be pickled when its callable can.
    """

    function: Callable[..., Any]
    kind: str  # "test function", "estimator", "scheme"
    name: str
    owner: str | None
    role: str | None  # "gradient", "evaluate", ... or None for the main callable
    check: Callable[["Guarded", Any, tuple], Any]
    readonly: tuple[int, ...] = ()  # positional arguments passed as read-only views (the data)

    @property
    def what(self) -> str:
        text = label(self.kind, self.name, self.owner)
        return f"{text} ({self.role})" if self.role else text

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        if self.readonly:
            args = tuple(
                _readonly(np.asarray(a, dtype=float)) if i in self.readonly and a is not None else a
                for i, a in enumerate(args)
            )
        try:
            result = self.function(*args, **kwargs)
        except (PluginError, KeyboardInterrupt):
            raise
        except Exception as exc:
            _reraise(self.what, exc)
        return self.check(self, result, args)


def _function_result(parts: int) -> Callable[[Guarded, Any, tuple], Any]:
    def check(guarded: Guarded, result: Any, args: tuple) -> Any:
        shape = np.broadcast_shapes(*(np.shape(a) for a in args[:2]))
        return check_function_result(guarded.what, result, shape, parts=parts)

    return check


_check_values, _check_gradient, _check_hessian = (_function_result(p) for p in (1, 2, 3))


def _check_estimate(guarded: Guarded, result: Any, args: tuple) -> Any:
    return check_estimate_result(guarded.name, guarded.owner, result, len(args[1]))


def _check_evaluate(guarded: Guarded, result: Any, args: tuple) -> Any:
    return check_scheme_result(guarded.name, guarded.owner, result, len(args[2]))


def _check_scheme_values(guarded: Guarded, result: Any, args: tuple) -> Any:
    return check_values_result(guarded.name, guarded.owner, result, len(args[2]))


def _check_nothing(guarded: Guarded, result: Any, args: tuple) -> Any:
    return result


def guard(obj: Any, owner: str | None) -> Any:
    """A copy of a registered object whose callables check every call (see module docstring).

    >>> tf = guard(TestFunction(name="bad", f=lambda x, y: 1.0), "p")
    >>> tf(np.zeros(3), np.zeros(3))
    Traceback (most recent call last):
    ...
    engine.plugin_checks.PluginError: plugin 'p': test function 'bad' returned values of shape () for inputs of shape (3,); it must return one value per point (hint: add 0 * x to broadcast a constant)
    """

    def wrap(fn: Callable[..., Any] | None, kind: str, role: str | None, check: Callable,
             readonly: tuple[int, ...] = ()) -> Any:
        return None if fn is None else Guarded(fn, kind, obj.name, owner, role, check, readonly)

    if isinstance(obj, TestFunction):
        return dataclasses.replace(
            obj,
            f=wrap(obj.f, "test function", None, _check_values),
            gradient=wrap(obj.gradient, "test function", "gradient", _check_gradient),
            hessian=wrap(obj.hessian, "test function", "hessian", _check_hessian),
        )
    if isinstance(obj, DerivativeEstimator):
        return dataclasses.replace(obj, estimate=wrap(obj.estimate, "estimator", None, _check_estimate, (1,)))
    if isinstance(obj, PatchScheme):
        return dataclasses.replace(
            obj,
            build=wrap(obj.build, "scheme", "build", _check_nothing, (1, 2)),
            evaluate=wrap(obj.evaluate, "scheme", "evaluate", _check_evaluate),
            values=wrap(obj.values, "scheme", "values", _check_scheme_values),
        )
    raise TypeError(f"cannot guard a {type(obj).__name__}")
