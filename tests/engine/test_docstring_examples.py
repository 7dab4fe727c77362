"""The Examples in the engine's docstrings run and give what they show (the public API's docs
cannot drift from the code)."""

from __future__ import annotations

import doctest
import importlib
import pkgutil
from pathlib import Path

import pytest

import engine

MODULES = sorted(
    info.name for info in pkgutil.walk_packages([str(Path(engine.__file__).parent)], prefix="engine.")
) + ["engine"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_hold(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples in {name} failed"


def test_the_public_api_has_examples_that_run():
    attempted = sum(doctest.testmod(importlib.import_module(name)).attempted
                    for name in ("engine.surface", "engine.accuracy", "engine.io.reader"))
    assert attempted >= 8
