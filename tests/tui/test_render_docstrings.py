"""The examples in the docstrings of the app and the renderer hold (they are documentation)."""

from __future__ import annotations

import doctest
import importlib
import pkgutil
from pathlib import Path

import pytest

import tui.render
import tui.widgets

MODULES = sorted(
    info.name
    for package in (tui.render, tui.widgets)
    for info in pkgutil.iter_modules([str(Path(package.__file__).parent)], prefix=package.__name__ + ".")
) + ["tui.app", "tui.main_screen"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_hold(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples in {name} failed"
