"""Fixtures of the plugin tests: a clean plugin environment, and plugins registered on the
process-wide registry for one test (unregistered in ``finally``)."""

from __future__ import annotations

from pathlib import Path

import pytest

from engine.registry import Registry, default_registry


@pytest.fixture(autouse=True)
def clean_environment(clean_plugin_environment):
    """Every plugin test starts from a clean plugin environment (tests/conftest.py)."""


@pytest.fixture
def registry() -> Registry:
    """The process-wide registry; the problems it reports are collected in ``registry.reported``."""
    registry = default_registry()
    registry.reported = []
    registry.on_problem = registry.reported.append
    return registry


@pytest.fixture
def plugin(registry):
    """``plugin(name, obj) -> registry``: register a plugin object on the process-wide
    registry; every one is unregistered afterwards."""
    names = []

    def register(name: str, obj) -> Registry:
        registry.register(obj, name, source="test")
        names.append(name)
        return registry

    try:
        yield register
    finally:
        for name in names:
            registry.unregister(name)


@pytest.fixture
def plugin_file(write):
    """``plugin_file("name", source) -> Path``: a plugin file ``name.py`` (``write`` is in tests/conftest.py)."""
    return lambda name, source: Path(write(f"{name}.py", source))
