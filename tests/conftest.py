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
