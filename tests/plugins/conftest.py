"""Fixtures of the plugin tests: a clean plugin environment, and plugins registered on the
process-wide registry for one test (unregistered in ``finally``)."""

from __future__ import annotations

from pathlib import Path

import pytest

from engine.registry import ENV_DISABLE, ENV_PLUGINS, ENV_TIMEOUT, Registry, default_registry, set_default_registry


@pytest.fixture(autouse=True)
def clean_environment(monkeypatch):
    """No plugin variables from the developer's shell, wide tables; the default registry fresh
    before and reset after."""
    for name in (ENV_PLUGINS, ENV_DISABLE, ENV_TIMEOUT):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("COLUMNS", "200")  # rich folds long cells at the default 80
    set_default_registry(None)
    try:
        yield
    finally:
        set_default_registry(None)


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
