"""Hook specifications: the three ways a plugin extends bezsurf.

bezsurf is a pluggy host, like pytest. A plugin is any module (or object) with functions
decorated by :data:`hookimpl` whose names match the specifications below. Each hook receives a
``register`` callback and calls it once per object it contributes (the style of simonw/llm):
that keeps a plugin to a handful of lines and tells the host exactly which plugin registered
which name. The built-in functions, estimators and schemes in the ``plugins`` package are
registered through these very hooks.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable, TypeVar

import pluggy

if TYPE_CHECKING:  # the value types are only named in annotations (as pytest's hookspec.py does)
    from engine.types import DerivativeEstimator, PatchScheme, TestFunction

PROJECT_NAME = "bezsurf"

hookspec = pluggy.HookspecMarker(PROJECT_NAME)
hookimpl = pluggy.HookimplMarker(PROJECT_NAME)

F = TypeVar("F", bound=Callable[..., None])

# Every hook takes the same parameter and returns nothing; these sections are written once and
# put before each hook's Examples (inspect.getdoc and help() show the whole numpydoc docstring).
_SHARED_SECTIONS = """Parameters
    ----------
    register : callable
        Call ``register(engine.{value_type}(...))`` once per object the plugin contributes; the
        host checks it (type, name, callables) and records which plugin registered it.

    Returns
    -------
    None
        A return value is reported as a mistake and ignored.

    """


def _spec(value_type: str) -> Callable[[F], F]:
    """:data:`hookspec`, with the shared sections (for ``value_type``) added to the docstring."""

    def decorate(function: F) -> F:
        if function.__doc__:  # None under python -OO
            intro, examples = function.__doc__.split("Examples\n", 1)
            function.__doc__ = f"{intro}{_SHARED_SECTIONS.format(value_type=value_type)}Examples\n{examples}"
        return hookspec(function)

    return decorate


@_spec("TestFunction")
def bezsurf_test_functions(register: Callable[[TestFunction], None]) -> None:
    """Register test functions: surfaces ``z = f(x, y)`` to sample and reconstruct.

    A registered function appears in ``engine.functions()``, ``bezsurf report --functions``,
    ``bezsurf plot --function`` and the app's function menu. Its ``gradient`` and ``hessian``
    are optional; without ``gradient`` the exact-derivative reference is reported as unavailable.

    Examples
    --------
    >>> import engine
    >>> @engine.hookimpl
    ... def bezsurf_test_functions(register):
    ...     register(engine.TestFunction(name="plane", f=lambda x, y: x + 2 * y,
    ...                                  gradient=lambda x, y: (1 + 0 * x, 2 + 0 * y)))
    """


@_spec("DerivativeEstimator")
def bezsurf_derivative_estimators(register: Callable[[DerivativeEstimator], None]) -> None:
    """Register derivative estimators: per-site gradients (and Hessians) from scattered data.

    ``estimate(triangulation, z)`` must return ``(gradients, hessians)`` with shapes (n, 2)
    and (n, 3) or ``None``, finite, in the triangulation's unit coordinates
    (``triangulation.unit_points``). The engine checks shapes and finiteness on every call and
    names the plugin when they are wrong. An estimator that fits one function through the data
    may also offer it as ``fitted`` (values and gradients anywhere), from which ``bezier-c1``
    and ``clough-tocher`` take the cross-boundary derivatives of their full elements.

    Examples
    --------
    >>> import numpy as np, engine
    >>> def zero_gradients(triangulation, z):
    ...     return np.zeros((len(z), 2)), None
    >>> @engine.hookimpl
    ... def bezsurf_derivative_estimators(register):
    ...     register(engine.DerivativeEstimator(name="flat", estimate=zero_gradients))
    """


@_spec("PatchScheme")
def bezsurf_patch_schemes(register: Callable[[PatchScheme], None]) -> None:
    """Register patch schemes: how each triangle is filled from vertex values and gradients.

    ``build(triangulation, z, gradients)`` returns a control net (any object);
    ``evaluate(net, triangulation, simplex, bary)`` returns ``(values (m,), gradients (m, 2))``
    for query points given by triangle index and barycentric coordinates; the optional
    ``values(...)`` returns the values alone. All work in unit coordinates. Set
    ``continuity=0`` for a scheme that is only C0 across edges.

    Examples
    --------
    ``plugins/schemes.py`` registers ``bezier``, ``bezier-c1`` and ``clough-tocher`` this way:

    >>> import engine
    >>> from engine import bezier
    >>> @engine.hookimpl
    ... def bezsurf_patch_schemes(register):
    ...     register(engine.PatchScheme(name="my-bezier", build=bezier.build_bezier,
    ...                                 evaluate=bezier.evaluate_bezier, continuity=0))
    """
