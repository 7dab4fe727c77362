"""engine.guard on its own: the messages about what a plugin returned, and the user's Ctrl-C
(the handler of :func:`engine.guard.watch_user_interrupts`) wherever it arrives."""

from __future__ import annotations

import gc
import signal
import sys
import time
import weakref

import numpy as np
import pytest

from engine.guard import PluginError, UserInterrupt, _sigint, guard
from engine.types import TestFunction


@pytest.mark.parametrize("returned, said", [
    (np.array(["1", "2", "3"]), r"returned values of dtype <U1 \(strings\); expected an array of shape \(3,\)"),
    (np.array([b"a", b"b", b"c"]), r"returned values of dtype \|S1 \(bytes\); expected"),
    (np.array([{}, 1, 2], dtype=object), r"returned values of dtype object \(Python objects\); expected"),
    ("steep", r"returned values of type str; expected an array of shape \(3,\)"),
])
def test_a_result_that_is_not_numbers_is_named_by_what_it_holds(returned, said):
    """Regression: a string array was described by its Python type, "of type ndarray", which
    says nothing of what is wrong with it; an array is named by its dtype."""
    f = guard(TestFunction(name="words", f=lambda x, y: returned), "p")
    with pytest.raises(PluginError, match=r"^plugin 'p': test function 'words' " + said):
        f(np.zeros(3), np.zeros(3))


@pytest.fixture
def handler_installed():
    """The guard's SIGINT handler in force, and every unraisable exception recorded."""
    unraisable = []
    previous_hook, sys.unraisablehook = sys.unraisablehook, unraisable.append
    previous = signal.signal(signal.SIGINT, _sigint)
    try:
        yield unraisable
    finally:
        signal.signal(signal.SIGINT, previous)
        sys.unraisablehook = previous_hook


def _spin():
    total = 0
    for i in range(1000):  # bytecodes (and backward jumps) at which Python checks for signals
        total += i
    return total


def _wait_for_the_interrupt(seconds: float = 30.0) -> None:
    """Run Python code (where signals are handled) until the deferred SIGINT arrives: it is sent
    again a millisecond after the code that could not raise; generous for a loaded machine."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        _spin()
        time.sleep(1e-3)


def test_ctrl_c_inside_a_garbage_collector_callback_still_reaches_the_program(handler_installed):
    """Regression: hypothesis installs a ``gc.callbacks`` function; a SIGINT handled while it ran
    raised UserInterrupt inside it, which Python only reports as unraisable (pytest's
    PytestUnraisableExceptionWarning), and the Ctrl-C was lost. It now arrives after the
    callback, where the program can take it."""
    fired = []

    def callback(phase, info):
        if phase == "start" and not fired:
            fired.append(phase)
            signal.raise_signal(signal.SIGINT)  # handled at once, inside this callback
            _spin()

    gc.callbacks.append(callback)
    try:
        with pytest.raises(UserInterrupt):
            gc.collect()
            _wait_for_the_interrupt()
    finally:
        gc.callbacks.remove(callback)
    assert fired and handler_installed == []


@pytest.mark.parametrize("where", ["__del__", "finalizer"])
def test_ctrl_c_inside_a_destructor_still_reaches_the_program(handler_installed, where):
    """The same for a ``__del__`` method and a ``weakref.finalize`` callback, whose exceptions
    Python reports as unraisable too."""

    class Held:
        def __del__(self):
            if where == "__del__":
                signal.raise_signal(signal.SIGINT)
                _spin()

    def finalizer():
        signal.raise_signal(signal.SIGINT)
        _spin()

    held = Held()
    if where == "finalizer":
        weakref.finalize(held, finalizer)
    with pytest.raises(UserInterrupt):
        del held
        _wait_for_the_interrupt()
    assert handler_installed == []


def test_ctrl_c_inside_a_weakref_callback_of_a_collection_still_reaches_the_program(handler_installed):
    """Regression: what a collection frees runs its weakref callbacks from C, in frames whose
    callers say nothing of the collection. A SIGINT handled in one (dask's ``WeakSet`` members,
    freed in the collection that redelivered a deferred Ctrl-C, after the reader fuzz) raised
    UserInterrupt there, reported as unraisable, and the Ctrl-C was lost."""

    class Node:
        pass

    fired = []

    def callback(ref):
        fired.append(ref)
        signal.raise_signal(signal.SIGINT)
        _spin()

    node = Node()
    node.itself = node  # a cycle: only the collector frees it
    ref = weakref.ref(node, callback)
    del node
    with pytest.raises(UserInterrupt):
        gc.collect()
        _wait_for_the_interrupt()
    assert fired == [ref] and handler_installed == []


def test_the_standard_librarys_weakref_code_on_the_stack_defers_a_ctrl_c():
    """A ``WeakSet`` member dropped outside a collection runs ``_weakrefset.py``'s ``_remove``
    from C as well; any frame of the weakref modules defers (a millisecond where it was not
    needed). Seen from a member's ``__hash__``, called by ``WeakSet.__contains__``."""
    from engine.guard import _in_unraisable_code

    seen = []

    class Member:
        def __hash__(self):
            seen.append(_in_unraisable_code(sys._getframe()))
            return 0

    member = Member()
    members = weakref.WeakSet([member])
    seen.clear()
    assert member in members and seen and all(seen)
    assert not _in_unraisable_code(sys._getframe())


def test_ctrl_c_in_ordinary_code_is_raised_where_it_arrives(handler_installed):
    with pytest.raises(UserInterrupt):
        signal.raise_signal(signal.SIGINT)
    assert handler_installed == []
