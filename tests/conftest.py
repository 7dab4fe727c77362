"""Hypothesis profiles: ``default`` for the suite; ``fuzz`` for long runs (the counts in
benchmarks/RESULTS.md): ``pytest --hypothesis-profile=fuzz tests/engine tests/io``. And the
fixtures several test folders share."""

import textwrap

import pytest
from hypothesis import settings

settings.register_profile("fuzz", max_examples=2000)


@pytest.fixture
def write(tmp_path):
    """``write("name.py", source) -> str``: a file (a plugin, a query) in the test's directory."""

    def write(name: str, source: str) -> str:
        path = tmp_path / name
        path.write_text(textwrap.dedent(source))
        return str(path)

    return write


@pytest.fixture
def clean_plugin_environment(monkeypatch):
    """No plugin variables from the developer's shell, wide tables (rich folds long cells at
    the default 80 columns); the process-wide registry fresh before and reset after."""
    from engine.registry import ENV_DISABLE, ENV_PLUGINS, ENV_TIMEOUT, set_default_registry

    for name in (ENV_PLUGINS, ENV_DISABLE, ENV_TIMEOUT):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("COLUMNS", "200")
    set_default_registry(None)
    try:
        yield
    finally:
        set_default_registry(None)
