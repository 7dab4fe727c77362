"""Shared fixtures for the terminal app and renderer tests."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture(scope="session")
def table1_build():
    """franke reconstructed from the paper's 36 sites (through the same pipeline as the app)."""
    from tui.render.pipeline import build, load_data

    return build(load_data("table1"), "franke")


@pytest.fixture
def plane_grid():
    """A tilted plane z = x + 2y on a 21 x 11 grid: every view of it is easy to predict."""
    xs = np.linspace(0.0, 1.0, 21)
    ys = np.linspace(0.0, 0.5, 11)
    X, Y = np.meshgrid(xs, ys)
    return xs, ys, X + 2 * Y


@pytest.hookimpl(tryfirst=True)
def pytest_pyfunc_call(pyfuncitem):
    """Run ``async def`` tests (Textual's pilot API) in a fresh event loop, without needing a
    pytest plugin for asyncio."""
    import asyncio
    import inspect

    if inspect.iscoroutinefunction(pyfuncitem.obj):
        kwargs = {name: pyfuncitem.funcargs[name] for name in inspect.signature(pyfuncitem.obj).parameters}
        asyncio.run(pyfuncitem.obj(**kwargs))
        return True
    return None
