"""Hook specifications: the three ways a plugin extends bezsurf.

bezsurf is a pluggy host, like pytest. A plugin is any module (or object) with functions
decorated by :data:`hookimpl` whose names match the specifications below. Each hook receives a
``register`` callback and calls it once per object it contributes (the style of simonw/llm):
that keeps a plugin to a handful of lines and lets the host know exactly which plugin
registered which name.

The built-in functions, estimators and schemes in the ``plugins`` package are registered through
these very hooks.
"""

from __future__ import annotations

from typing import Callable

import pluggy

PROJECT_NAME = "bezsurf"

hookspec = pluggy.HookspecMarker(PROJECT_NAME)
hookimpl = pluggy.HookimplMarker(PROJECT_NAME)


@hookspec
def bezsurf_test_functions(register: Callable[["TestFunction"], None]) -> None:  # noqa: F821
    """Register test functions: surfaces ``z = f(x, y)`` to sample and reconstruct.

    :param register: call ``register(engine.TestFunction(...))`` once per function.
    :return: nothing; the return value is ignored.

    A registered function appears in ``engine.functions()``, ``bezsurf report --functions``,
    ``bezsurf plot --function`` and the TUI's pop-up menu. Its ``gradient`` and ``hessian`` are
    optional; without ``gradient`` the exact-derivative reference is reported as unavailable.

    Example::

        @engine.hookimpl
        def bezsurf_test_functions(register):
            register(engine.TestFunction(name="plane", f=lambda x, y: x + 2 * y,
                                         gradient=lambda x, y: (1 + 0 * x, 2 + 0 * y)))
    """


@hookspec
def bezsurf_derivative_estimators(register: Callable[["DerivativeEstimator"], None]) -> None:  # noqa: F821
    """Register derivative estimators: per-site gradients (and Hessians) from scattered data.

    :param register: call ``register(engine.DerivativeEstimator(...))`` once per estimator.
    :return: nothing; the return value is ignored.

    ``estimate(triangulation, z)`` must return ``(gradients, hessians)`` with shapes (n, 2)
    and (n, 3) or ``None``, finite, in the triangulation's unit coordinates
    (``triangulation.unit_points``). The engine checks shapes and finiteness and names the
    plugin when they are wrong.

    Example::

        def zero_gradients(triangulation, z):
            return np.zeros((len(z), 2)), None

        @engine.hookimpl
        def bezsurf_derivative_estimators(register):
            register(engine.DerivativeEstimator(name="flat", estimate=zero_gradients))
    """


@hookspec
def bezsurf_patch_schemes(register: Callable[["PatchScheme"], None]) -> None:  # noqa: F821
    """Register patch schemes: how each triangle is filled from vertex values and gradients.

    :param register: call ``register(engine.PatchScheme(...))`` once per scheme.
    :return: nothing; the return value is ignored.

    ``build(triangulation, z, gradients)`` returns a control net (any object);
    ``evaluate(net, triangulation, simplex, bary)`` returns ``(values (m,), gradients (m, 2))``
    for query points given by triangle index and barycentric coordinates. Both work in unit
    coordinates. Set ``continuity=0`` for a scheme that is only C0 across edges.

    Example: see ``plugins/schemes.py``, which registers ``bezier``, ``bezier-c1`` and
    ``clough-tocher`` this way.
    """
