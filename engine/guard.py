"""The boundary between the engine and plugin code: what crosses it is checked once, here.

:func:`guard` wraps each callable of a registered object, built-ins included, once, when it is
registered. Every call then gets the caller's data as read-only views and has what it returns
checked against the field's :class:`engine.types.Returns` (shapes, types, finiteness); a problem
is one sentence naming the plugin, the object and the part::

    plugin 'my_plugin': estimator 'wobbly' returned gradients of shape (3,); expected (36, 2)

A plugin's ``ValueError`` (the documented way to reject input) stays a ``ValueError`` with the
plugin named in front; anything else it raises, ``SystemExit`` and ``KeyboardInterrupt``
included, becomes a :class:`PluginError`, described in one line (:func:`describe_exception`).
The user's own Ctrl-C still goes through: once :func:`watch_user_interrupts` ran, a real SIGINT
raises :class:`UserInterrupt`. A built-in is not blamed as a plugin: its ``ValueError`` passes
unchanged and a bad result is a ``ValueError`` about the data. Text a plugin supplies (labels,
versions, messages) can reach the terminal, so it is shown through :func:`printable`.
"""

from __future__ import annotations

import dataclasses
import gc
import os
import signal
import sysconfig
import threading
import time
import traceback
import unicodedata
import weakref
from typing import TYPE_CHECKING, Any, Callable

import numpy as np
import pluggy

from engine.plugin_output import call_held
from engine.triangulation import readonly

if TYPE_CHECKING:  # pragma: no cover - typing only
    from engine.types import Part, Returns


class PluginError(Exception):
    """A plugin failed to load, raised in a hook, or registered or returned something invalid."""


def printable(text: str) -> str:
    r"""``text`` with control, format (bidi override) and line-separator characters escaped.

    >>> printable("\x1b]0;TITLE\x07 Bézier")
    '\\x1b]0;TITLE\\x07 Bézier'
    """
    if text.isprintable():
        return text
    return "".join((f"\\x{ord(ch):02x}" if ord(ch) < 0x100 else f"\\u{ord(ch):04x}")
                   if unicodedata.category(ch) in ("Cc", "Cf", "Zl", "Zp") else ch for ch in text)


_NOT_PLUGIN_CODE = (os.path.dirname(__file__) + os.sep, os.path.dirname(pluggy.__file__) + os.sep)
_STDLIB = sysconfig.get_paths()["stdlib"] + os.sep
_SITE = tuple(sysconfig.get_paths()[key] + os.sep for key in ("purelib", "platlib"))


def describe_exception(exc: BaseException) -> str:
    """``"ZeroDivisionError: division by zero (at plugin.py:12)"``: type, message, and the
    innermost frame of plugin code (not the engine, pluggy or the stdlib), so its author knows
    where to look without a traceback."""
    text = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    frames = [f for f in traceback.extract_tb(exc.__traceback__) if not f.filename.startswith("<")
              and not os.path.abspath(f.filename).startswith(_NOT_PLUGIN_CODE)
              and (f.filename.startswith(_SITE) or not f.filename.startswith(_STDLIB))]
    if frames and not isinstance(exc, SyntaxError):  # a SyntaxError's message has file and line
        text += f" (at {os.path.basename(frames[-1].filename)}:{frames[-1].lineno})"
    return printable(text)


class UserInterrupt(KeyboardInterrupt):
    """What a real SIGINT raises once :func:`watch_user_interrupts` ran."""


def _sigint(signum: int, frame: Any) -> None:
    """Raise :class:`UserInterrupt`, or, where an exception could not reach the program, send the
    signal again a moment later (:func:`_redeliver_later`), so it is raised at the first point
    that can take it.

    Python runs a signal handler between any two bytecodes of the main thread, also inside a
    garbage collector callback (hypothesis installs one), a ``__del__`` method or a
    ``weakref.finalize`` callback; an exception raised there is only printed as "unraisable"
    (pytest's ``PytestUnraisableExceptionWarning``) and the user's Ctrl-C was lost."""
    if _in_unraisable_code(frame):
        _redeliver_later(signum)
        return
    raise UserInterrupt


#: how long a deferred SIGINT waits before it is sent again (a garbage collector callback or a
#: destructor takes microseconds; one still running then defers it again)
REDELIVERY_DELAY = 1e-3
_redelivery = threading.Lock()  # held while a deferred SIGINT is on its way


def _redeliver_later(signum: int) -> None:
    """Send ``signum`` to the main thread again after ``REDELIVERY_DELAY``, from a thread of its
    own: the handler cannot ask for itself again at once (Python would run it in its own frame,
    still inside the code that cannot raise, and so on without end). A real signal, not
    :func:`_thread.interrupt_main`, so that a blocking call the main thread has entered by then
    is interrupted as the first one would have been."""
    if not _redelivery.acquire(blocking=False):
        return  # one is on its way

    def send() -> None:
        try:
            time.sleep(REDELIVERY_DELAY)
        finally:
            _redelivery.release()
        signal.pthread_kill(threading.main_thread().ident, signum)

    try:
        threading.Thread(target=send, name="bezsurf-sigint", daemon=True).start()
    except RuntimeError:  # no new thread at interpreter shutdown: there is no program left to stop
        _redelivery.release()


def _in_unraisable_code(frame: Any) -> bool:
    """Whether ``frame`` or a frame that called it is code whose exceptions Python reports as
    unraisable instead of raising: anything the garbage collector runs (its ``gc.callbacks``, and
    the ``__del__`` methods and weakref callbacks of what it frees), a ``__del__`` method, or the
    standard library's weakref callbacks (``WeakSet``, ``WeakValueDictionary``,
    ``weakref.finalize``) run when a count drops to zero. Deferring where it was not needed costs
    a millisecond; raising where it could not be raised loses the Ctrl-C."""
    if _collection.running:
        return True
    if frame is None:
        return False
    codes = {getattr(getattr(callback, "__func__", callback), "__code__", None) for callback in list(gc.callbacks)}
    codes.add(_Collection.__call__.__code__)
    while frame is not None:
        code = frame.f_code
        if code in codes or code.co_name == "__del__" or code.co_filename in _WEAKREF_FILES:
            return True
        frame = frame.f_back
    return False


#: the modules of the standard library's weakref callbacks: a dropped ``WeakSet`` member runs
#: ``_weakrefset.py``'s ``_remove``, a ``WeakValueDictionary`` value ``weakref.py``'s ``remove``
_WEAKREF_FILES = frozenset({weakref.__file__, weakref.WeakSet.add.__code__.co_filename})


class _Collection:
    """Whether the garbage collector is collecting now (a ``gc.callbacks`` function of its own).

    What a collection frees runs its weakref callbacks and ``__del__`` methods from C, in frames
    whose callers say nothing of the collection: a SIGINT handled in a dask ``WeakSet``'s
    ``_remove`` raised there and was lost (a test that sent it from a ``gc.callbacks`` function,
    redelivered a millisecond later, failed whenever a reader fuzz had left garbage behind)."""

    running = False

    def __call__(self, phase: str, info: dict) -> None:
        self.running = phase == "start"


_collection = _Collection()
gc.callbacks.append(_collection)


def watch_user_interrupts() -> None:
    """Make Ctrl-C raise :class:`UserInterrupt` (still a ``KeyboardInterrupt``), so it can be told
    from a plugin's own ``raise KeyboardInterrupt``. Replaces only Python's default handler."""
    if threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _sigint)


def is_user_interrupt(exc: BaseException) -> bool:
    """Whether ``exc`` is the user's Ctrl-C: in the main thread (signals reach no other), and a
    :class:`UserInterrupt`, or any ``KeyboardInterrupt`` while another Python handler has SIGINT
    (never swallow a Ctrl-C we cannot tell apart). With SIGINT ignored (``SIG_IGN``) or not
    handled by Python, no ``KeyboardInterrupt`` is the user's."""
    if not isinstance(exc, KeyboardInterrupt) or threading.current_thread() is not threading.main_thread():
        return False
    handler = signal.getsignal(signal.SIGINT)
    return isinstance(exc, UserInterrupt) or (callable(handler) and handler is not _sigint)


def _readonly(value: Any) -> Any:
    """A read-only float (or, for complex data, complex) view of an argument."""
    if value is None:
        return None
    array = np.asarray(value)
    return readonly(array if array.dtype.kind == "c" else array.astype(float, copy=False))


def _expected(part: Part, lead: tuple[int, ...]) -> tuple[int, ...]:
    return lead if part.columns is None else (*lead, part.columns)


#: what the dtype kinds that are not numbers hold, for messages
_DTYPE_KINDS = {"U": "strings", "S": "bytes", "O": "Python objects", "V": "records"}


def _kind_of(value: Any) -> str:
    """``"of dtype <U5 (strings)"`` for an array (its type, ``ndarray``, says nothing of what it
    holds), ``"of type str"`` for anything else."""
    if isinstance(value, np.ndarray):
        held = _DTYPE_KINDS.get(value.dtype.kind)
        return f"of dtype {value.dtype}" + (f" ({held})" if held else "")
    return f"of type {type(value).__name__}"


def _check_part(what: str, part: Part, value: Any, lead: tuple[int, ...], hint: str) -> np.ndarray | None:
    if value is None and part.optional:
        return None
    shape = _expected(part, lead)
    try:
        array = np.asarray(value)
        if array.dtype.kind == "c":  # plugins see real data only (complex data is split), so this is a bug
            raise PluginError(f"{what} returned complex {part.name}; expected real numbers")
        if array.dtype.kind in "US":  # "1.5" casts to a float: text is still no number a plugin computed
            raise ValueError
        array = array.astype(float, copy=False)
    except (TypeError, ValueError):
        raise PluginError(f"{what} returned {part.name} {_kind_of(value)}; expected an array of shape {shape}") from None
    if array.shape != shape:
        raise PluginError(f"{what} returned {part.name} of shape {array.shape}; expected {shape}{hint}")
    bad = ~np.isfinite(array) if part.finite else None
    if bad is not None and bad.any():
        first = np.flatnonzero(bad.any(axis=-1) if array.ndim > 1 else bad)[0]
        raise PluginError(f"{what} returned {int(bad.sum())} non-finite {part.name} value(s) (NaN or inf), "
                          f"first at index {first}; every value must be finite")
    return array


def _check_result(what: str, returns: Returns, result: Any, args: tuple) -> Any:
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
        try:  # a plugin's print must not mix into the output (engine.plugin_output)
            result = self.function(*args, **kwargs) if self.builtin else call_held(self.what, self.function, *args, **kwargs)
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
            return _check_result(self.what, self.returns, result, args)
        except PluginError as exc:
            if self.builtin:  # a built-in's bad result comes from bad data, not a plugin's bug
                raise ValueError(str(exc)) from None
            raise


def guard(obj: Any, plugin: str, *, builtin: bool = False) -> Any:
    """A copy of ``obj`` whose callables check every call and whose texts are safe to print.

    Parameters
    ----------
    obj : TestFunction, DerivativeEstimator or PatchScheme
        What a plugin registered (checked by its ``registration_problem()`` first).
    plugin : str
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
    prefix = f"{obj.noun} {obj.name!r}" if builtin else f"plugin {plugin!r}: {obj.noun} {obj.name!r}"
    changes: dict[str, Any] = {
        name: Guarded(getattr(obj, name), f"{prefix} ({returns.role})" if returns.role else prefix, returns, builtin)
        for name, returns in obj.contracts().items() if getattr(obj, name) is not None
    }
    changes.update({name: printable(getattr(obj, name)) for name in ("label", "description")
                    if isinstance(getattr(obj, name, None), str)})
    return dataclasses.replace(obj, **changes)
