"""The one check between the engine and plugin code: every registered object is guarded.

A plugin is code we did not write: its test function may return the wrong shape, its estimator
NaN, its scheme gradients of shape (m,) instead of (m, 2). :func:`guard` wraps each callable of
a registered object, built-ins included, once, when it is registered; every call then checks
what came back against the field's :class:`engine.types.Returns` and turns a problem into one
sentence naming the plugin, the object and the part, e.g.::

    plugin 'my_plugin': estimator 'wobbly' returned gradients of shape (3,); expected (36, 2)

instead of a broadcasting error three calls later. Exceptions raised by plugin code are turned
the same way: a ``ValueError`` (the documented way to reject input) stays a ``ValueError`` with
the plugin named in front; anything else, ``SystemExit`` and ``KeyboardInterrupt`` included,
becomes a :class:`PluginError` (the user's own Ctrl-C is let through, see
:func:`is_user_interrupt`). The built-ins' own exceptions pass through unchanged: they are the
engine's messages about the data, not a plugin's fault.

The data a plugin receives (``z``, gradients) comes as read-only views, so a plugin cannot
change the caller's arrays. Checking costs a shape comparison and one ``isfinite`` pass a call.

Text a plugin supplies reaches the terminal (labels in menus, exception messages in errors):
:func:`printable` escapes control and bidirectional-override characters, and names must match
:data:`NAME_PATTERN`.
"""

from __future__ import annotations

import dataclasses
import os
import re
import signal
import sysconfig
import threading
import traceback
import unicodedata
from typing import Any, Callable

import numpy as np

from engine.types import Part, Returns


class PluginError(Exception):
    """A plugin failed to load, raised in a hook, or registered or returned something invalid."""


#: What a plugin name and a registered object's name must look like: a letter, then letters,
#: digits, ``_``, ``.`` or ``-``; at most 64 characters. Such names are safe on a terminal and
#: usable on the command line (``--functions a,b``).
NAME_PATTERN = re.compile(r"[A-Za-z][A-Za-z0-9_.-]{0,63}")


def name_problem(name: Any) -> str | None:
    """Why ``name`` is not a valid plugin or object name, or ``None`` if it is.

    >>> name_problem("bezier-c1") is None
    True
    >>> name_problem("two words")
    "name 'two words' is not valid: use a letter, then letters, digits, '_', '.' or '-' (at most 64)"
    """
    if isinstance(name, str) and NAME_PATTERN.fullmatch(name):
        return None
    shown = printable(repr(name)[:80])
    return f"name {shown} is not valid: use a letter, then letters, digits, '_', '.' or '-' (at most 64)"


_UNSAFE_CATEGORIES = {"Cc", "Cf", "Zl", "Zp"}  # controls, format (bidi overrides), line breaks


def printable(text: str) -> str:
    r"""``text`` with control, format (bidi override) and line-separator characters escaped.

    >>> printable("\x1b]0;TITLE\x07 Bézier")
    '\\x1b]0;TITLE\\x07 Bézier'
    """
    if text.isprintable():
        return text
    return "".join(
        (f"\\x{ord(ch):02x}" if ord(ch) < 0x100 else f"\\u{ord(ch):04x}")
        if unicodedata.category(ch) in _UNSAFE_CATEGORIES else ch
        for ch in text
    )


# ----------------------------------------------------------------------------------------------
# describing exceptions


def describe_exception(exc: BaseException) -> str:
    """``"ZeroDivisionError: division by zero (at plugin.py:12)"``: type, message, and the
    innermost frame of plugin code, so its author knows where to look without a traceback."""
    text = printable(f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__)
    if isinstance(exc, SyntaxError):
        return text  # its message already carries file and line
    frames = [frame for frame in traceback.extract_tb(exc.__traceback__) if _is_plugin_frame(frame.filename)]
    if not frames:
        return text
    last = frames[-1]
    return printable(f"{text} (at {os.path.basename(last.filename)}:{last.lineno})")


_STDLIB = sysconfig.get_paths()["stdlib"] + os.sep
_SITE = tuple({sysconfig.get_paths()[key] + os.sep for key in ("purelib", "platlib")})
_HOST = os.path.dirname(os.path.abspath(__file__)) + os.sep
_PLUGGY = os.path.dirname(os.path.abspath(__import__("pluggy").__file__)) + os.sep


def _is_plugin_frame(filename: str) -> bool:
    """Frames worth pointing a plugin author at: not ``<frozen ...>``, the stdlib, pluggy or
    the engine itself."""
    if filename.startswith("<"):
        return False
    path = os.path.abspath(filename)
    if path.startswith((_HOST, _PLUGGY)):
        return False
    return path.startswith(_SITE) or not path.startswith(_STDLIB)  # site-packages lies inside stdlib


# ----------------------------------------------------------------------------------------------
# telling the user's Ctrl-C from a plugin's KeyboardInterrupt


class UserInterrupt(KeyboardInterrupt):
    """The ``KeyboardInterrupt`` a real SIGINT raises once :func:`watch_user_interrupts` ran."""


def _sigint(signum: int, frame: Any) -> None:
    raise UserInterrupt


def watch_user_interrupts() -> None:
    """Make Ctrl-C raise :class:`UserInterrupt`, so it can be told from a plugin's own
    ``raise KeyboardInterrupt``. Only replaces Python's default handler, only from the main
    thread; behaves exactly like it otherwise (a ``KeyboardInterrupt`` all the same)."""
    if threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _sigint)


def is_user_interrupt(exc: BaseException) -> bool:
    """Whether ``exc`` is the user's Ctrl-C (to be let through), not a plugin's doing.

    A ``KeyboardInterrupt`` outside the main thread is always a plugin's (signals reach only the
    main thread); in it, the user's once :func:`watch_user_interrupts` installed its handler,
    and, if someone else installed theirs, any (never swallow a Ctrl-C we cannot tell apart).
    """
    if not isinstance(exc, KeyboardInterrupt) or threading.current_thread() is not threading.main_thread():
        return False
    return isinstance(exc, UserInterrupt) or signal.getsignal(signal.SIGINT) is not _sigint


# ----------------------------------------------------------------------------------------------
# checking what a call returned


def _numbers(what: str, part: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    try:
        array = np.asarray(value)
        if array.dtype.kind not in "c":  # complex data stays complex; everything else is float
            array = array.astype(float, copy=False)
    except (TypeError, ValueError):
        raise PluginError(f"{what} returned {part} of type {type(value).__name__}; expected an array of shape {shape}") from None
    return array


def _check_part(what: str, part: Part, value: Any, lead: tuple[int, ...], hint: str) -> np.ndarray | None:
    if value is None and part.optional:
        return None
    shape = lead if part.columns is None else (*lead, part.columns)
    array = _numbers(what, part.name, value, shape)
    if array.shape != shape:
        raise PluginError(f"{what} returned {part.name} of shape {array.shape}; expected {shape}{hint}")
    if part.finite:
        bad = ~np.isfinite(array)
        if bad.any():
            rows = np.flatnonzero(bad.any(axis=-1)) if array.ndim > 1 else np.flatnonzero(bad)
            raise PluginError(
                f"{what} returned {int(bad.sum())} non-finite {part.name} value(s) (NaN or inf), first at index "
                f"{int(rows[0])}; every value must be finite"
            )
    return array


def _describe(value: Any) -> str:
    if isinstance(value, np.ndarray):
        return f"an array of shape {value.shape}"
    if isinstance(value, (tuple, list)):
        return f"a {type(value).__name__} of length {len(value)}"
    return f"a {type(value).__name__}"


def check_result(what: str, returns: Returns, result: Any, args: tuple) -> Any:
    """``result`` checked against ``returns`` for a call with positional ``args``: float (or
    complex) arrays of the contract's shapes, or :class:`PluginError` naming ``what``."""
    if returns.parts is None:
        return result
    lead = tuple(returns.shape(args))
    if len(returns.parts) == 1:
        return _check_part(what, returns.parts[0], result, lead, returns.hint)
    if not isinstance(result, (tuple, list)) or len(result) != len(returns.parts):
        expected = ", ".join(
            f"{p.name} {lead if p.columns is None else (*lead, p.columns)}" + (" or None" if p.optional else "")
            for p in returns.parts
        )
        raise PluginError(f"{what} returned {_describe(result)}; expected a tuple ({expected})")
    return tuple(_check_part(what, p, v, lead, returns.hint) for p, v in zip(returns.parts, result))


# ----------------------------------------------------------------------------------------------
# the guard


def _readonly(value: Any) -> Any:
    if value is None:
        return None
    view = np.asarray(value)
    if view.dtype.kind not in "c":
        view = view.astype(float, copy=False)
    view = view.view()
    view.flags.writeable = False
    return view


@dataclasses.dataclass(frozen=True)
class Guarded:
    """A plugin callable that checks every call and names its plugin when something is wrong.

    A module-level class rather than a closure, so a guarded object can still be pickled when
    its callable can (to worker processes).
    """

    function: Callable[..., Any]
    what: str  # "plugin 'p': scheme 's' (evaluate)"
    returns: Returns
    builtin: bool = False

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        if self.returns.readonly:
            args = tuple(_readonly(a) if i in self.returns.readonly else a for i, a in enumerate(args))
        try:
            result = self.function(*args, **kwargs)
        except PluginError:
            raise
        except BaseException as exc:
            if self.builtin or is_user_interrupt(exc):
                raise
            if isinstance(exc, ValueError):
                raise ValueError(printable(f"{self.what}: {exc}")) from exc
            raise PluginError(f"{self.what} raised {describe_exception(exc)}") from exc
        try:
            return check_result(self.what, self.returns, result, args)
        except PluginError as exc:
            if self.builtin:  # a built-in's bad result comes from bad data, not a plugin's bug
                raise ValueError(str(exc)) from None
            raise


def contracts(obj: Any) -> dict[str, Returns]:
    """The callable fields of a registrable object and their contracts."""
    return {f.name: f.metadata["returns"] for f in dataclasses.fields(obj) if "returns" in f.metadata}


def registration_problem(obj: Any) -> str | None:
    """Why ``obj`` (already of a registrable type) cannot be registered, or ``None``.

    >>> from engine.types import TestFunction
    >>> registration_problem(TestFunction(name="nf", f=3))
    "'nf': f must be callable, got int"
    """
    problem = name_problem(obj.name)
    if problem is not None:
        return problem
    defaults = {f.name: f.default for f in dataclasses.fields(obj)}
    for name in contracts(obj):
        fn, optional = getattr(obj, name), defaults[name] is None
        if fn is None and optional:
            continue
        if not callable(fn):
            return f"{obj.name!r}: {name} must be callable{' or None' if optional else ''}, got {type(fn).__name__}"
    for text_field in ("label", "description"):
        value = getattr(obj, text_field, None)
        if value is not None and not isinstance(value, str):
            return f"{obj.name!r}: {text_field} must be a string, got {type(value).__name__}"
    invalid = obj.invalid()
    return None if invalid is None else f"{obj.name!r}: {invalid}"


def guard(obj: Any, plugin: str | None, *, builtin: bool = False) -> Any:
    """A copy of a registrable object whose callables check every call (module docstring) and
    whose label and description are safe to print.

    Parameters
    ----------
    obj : TestFunction, DerivativeEstimator or PatchScheme
        What a plugin registered (see :func:`registration_problem` first).
    plugin : str or None
        The plugin that registered it, named in every message.
    builtin : bool
        A built-in's exceptions pass through unchanged, and a bad result is a ``ValueError``
        (about the data), not a :class:`PluginError`.

    Returns
    -------
    object
        A copy of ``obj`` with each callable field wrapped in a :class:`Guarded`.

    Examples
    --------
    >>> from engine.types import TestFunction
    >>> tf = guard(TestFunction(name="bad", f=lambda x, y: 1.0), "p")
    >>> tf(np.zeros(3), np.zeros(3))
    Traceback (most recent call last):
    ...
    engine.guard.PluginError: plugin 'p': test function 'bad' returned values of shape (); expected (3,) (one value per input point: write a constant as 0 * x + c)
    """
    thing = f"{obj.noun} {obj.name!r}"
    prefix = f"plugin {plugin!r}: {thing}" if plugin and not builtin else thing
    changes: dict[str, Any] = {}
    for name, returns in contracts(obj).items():
        fn = getattr(obj, name)
        if fn is not None:
            what = f"{prefix} ({returns.role})" if returns.role else prefix
            changes[name] = Guarded(fn, what, returns, builtin)
    for text_field in ("label", "description"):
        value = getattr(obj, text_field, None)
        if isinstance(value, str):
            changes[text_field] = printable(value)
    return dataclasses.replace(obj, **changes)
