"""The one check between the engine and plugin code: every registered object is guarded.

:func:`guard` wraps each callable of a registered object, built-ins included, once, when it is
registered. Every call then gets the caller's data as read-only views and has what it returns
checked against the field's :class:`engine.types.Returns` (shapes, types, finiteness); a problem
is one sentence naming the plugin, the object and the part::

    plugin 'my_plugin': estimator 'wobbly' returned gradients of shape (3,); expected (36, 2)

A plugin's ``ValueError`` (the documented way to reject input) stays a ``ValueError`` with the
plugin named in front; anything else it raises, ``SystemExit`` and ``KeyboardInterrupt``
included, becomes a :class:`PluginError` (the user's own Ctrl-C goes through:
:mod:`engine.interrupts`). A built-in is not blamed as a plugin: its ``ValueError`` passes
unchanged and a bad result is a ``ValueError`` about the data.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import numpy as np

from engine.interrupts import UserInterrupt, is_user_interrupt
from engine.plugin_text import describe_exception, name_problem, printable
from engine.triangulation import readonly
from engine.types import Part, Returns


class PluginError(Exception):
    """A plugin failed to load, raised in a hook, or registered or returned something invalid."""


def _array(value: Any) -> np.ndarray:
    """Float, or complex if complex (complex data stays complex); raises on non-numbers."""
    array = np.asarray(value)
    return array if array.dtype.kind == "c" else array.astype(float, copy=False)


def _readonly(value: Any) -> Any:
    return None if value is None else readonly(_array(value))


def _expected(part: Part, lead: tuple[int, ...]) -> tuple[int, ...]:
    return lead if part.columns is None else (*lead, part.columns)


def _check_part(what: str, part: Part, value: Any, lead: tuple[int, ...], hint: str) -> np.ndarray | None:
    if value is None and part.optional:
        return None
    shape = _expected(part, lead)
    try:
        array = _array(value)
    except (TypeError, ValueError):
        raise PluginError(f"{what} returned {part.name} of type {type(value).__name__}; expected an array of shape {shape}") from None
    if array.shape != shape:
        raise PluginError(f"{what} returned {part.name} of shape {array.shape}; expected {shape}{hint}")
    bad = ~np.isfinite(array) if part.finite else None
    if bad is not None and bad.any():
        first = np.flatnonzero(bad.any(axis=-1) if array.ndim > 1 else bad)[0]
        raise PluginError(f"{what} returned {int(bad.sum())} non-finite {part.name} value(s) (NaN or inf), "
                          f"first at index {first}; every value must be finite")
    return array


def check_result(what: str, returns: Returns, result: Any, args: tuple) -> Any:
    """``result`` of a call with positional ``args``, checked against ``returns``: float (or
    complex) arrays of the contract's shapes, or :class:`PluginError` naming ``what``."""
    if returns.parts is None:
        return result
    lead = tuple(returns.shape(args))
    if len(returns.parts) == 1:
        return _check_part(what, returns.parts[0], result, lead, returns.hint)
    if not isinstance(result, (tuple, list)) or len(result) != len(returns.parts):
        got = f"a {type(result).__name__}" + (f" of length {len(result)}" if isinstance(result, (tuple, list)) else "")
        if isinstance(result, np.ndarray):
            got = f"an array of shape {result.shape}"
        expected = ", ".join(f"{p.name} {_expected(p, lead)}" + (" or None" if p.optional else "") for p in returns.parts)
        raise PluginError(f"{what} returned {got}; expected a tuple ({expected})")
    return tuple(_check_part(what, p, v, lead, returns.hint) for p, v in zip(returns.parts, result))


@dataclasses.dataclass(frozen=True)
class Guarded:
    """A plugin callable that checks every call (module docstring). A module-level class, not
    a closure, so a guarded object pickles (to worker processes) when its callable does."""

    function: Callable[..., Any]
    what: str  # "plugin 'p': scheme 's' (evaluate)"
    returns: Returns
    builtin: bool = False

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        args = tuple(_readonly(a) if i in self.returns.readonly else a for i, a in enumerate(args))
        try:
            result = self.function(*args, **kwargs)
        except (PluginError, UserInterrupt):
            raise
        except ValueError as exc:
            if self.builtin:
                raise
            raise ValueError(printable(f"{self.what}: {exc}")) from exc
        except BaseException as exc:
            if is_user_interrupt(exc) or (self.builtin and not isinstance(exc, Exception)):
                raise
            raise PluginError(f"{self.what} raised {describe_exception(exc)}") from exc
        try:
            return check_result(self.what, self.returns, result, args)
        except PluginError as exc:
            if self.builtin:  # a built-in's bad result comes from bad data, not a plugin's bug
                raise ValueError(str(exc)) from None
            raise


def guard(obj: Any, plugin: str | None, *, builtin: bool = False) -> Any:
    """A copy of ``obj`` whose callables check every call and whose texts are safe to print.

    Parameters
    ----------
    obj : TestFunction, DerivativeEstimator or PatchScheme
        What a plugin registered (checked by its ``registration_problem()`` first).
    plugin : str or None
        The plugin that registered it, named in every message.
    builtin : bool
        Whether it is a built-in's: then not blamed as a plugin (module docstring).

    Returns
    -------
    object
        A copy of ``obj``, each callable field wrapped in a :class:`Guarded`.

    Examples
    --------
    >>> from engine.types import TestFunction
    >>> guard(TestFunction(name="bad", f=lambda x, y: 1.0), "p")(np.zeros(3), np.zeros(3))
    Traceback (most recent call last):
    ...
    engine.guard.PluginError: plugin 'p': test function 'bad' returned values of shape (); expected (3,) (one value per input point: write a constant as 0 * x + c)
    """
    prefix = f"{obj.noun} {obj.name!r}" if builtin or not plugin else f"plugin {plugin!r}: {obj.noun} {obj.name!r}"
    changes: dict[str, Any] = {
        name: Guarded(getattr(obj, name), f"{prefix} ({returns.role})" if returns.role else prefix, returns, builtin)
        for name, returns in obj.contracts().items() if getattr(obj, name) is not None
    }
    changes.update({name: printable(getattr(obj, name)) for name in ("label", "description")
                    if isinstance(getattr(obj, name, None), str)})
    return dataclasses.replace(obj, **changes)
