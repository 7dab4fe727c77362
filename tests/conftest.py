"""Hypothesis profiles: ``default`` for the suite; ``fuzz`` for long runs (the counts in
benchmarks/RESULTS.md): ``pytest --hypothesis-profile=fuzz tests/engine tests/io``, 2000
examples a property, or 25 × the property's own count where it sets one (at most 2000). And the
fixtures several test folders share; one BLAS thread per test process."""

import os
import textwrap

import pytest
from hypothesis import settings

FUZZ_EXAMPLES = 2000
#: under the fuzz profile a property that sets its own (small, for the suite's time) count runs
#: this many times that count, at most FUZZ_EXAMPLES: its count says what one example costs
FUZZ_FACTOR = 25
settings.register_profile("fuzz", max_examples=FUZZ_EXAMPLES)


def pytest_collection_modifyitems(config, items):
    """Raise the explicit ``@settings(max_examples=...)`` counts under the fuzz profile.

    Hypothesis lets a test's own settings win over the loaded profile, so without this a
    property with ``max_examples=12`` ran 12 examples under ``--hypothesis-profile=fuzz`` too."""
    if settings.default.max_examples != FUZZ_EXAMPLES:
        return
    for item in items:
        test = getattr(item, "obj", None)
        test = getattr(test, "__func__", test)
        own = getattr(test, "_hypothesis_internal_use_settings", None)
        if not getattr(test, "is_hypothesis_test", False) or own is None or getattr(test, "_fuzz_raised", False):
            continue
        if own.max_examples < FUZZ_EXAMPLES:
            test._hypothesis_internal_use_settings = settings(
                own, max_examples=min(FUZZ_EXAMPLES, FUZZ_FACTOR * own.max_examples))
        test._fuzz_raised = True

# One BLAS thread per test process. Under pytest-xdist every core already runs a worker, and
# with BLAS's default (a thread per core in every process) the threads spin waiting for each
# other; on a loaded machine a single process suffers the same. Measured on the 2 cores here
# (load 3): test_dense[multiquadric-plain] (904 sites) took 223 s on the wall and 100 s of CPU
# with two BLAS threads, 7.6 s and 7.6 s with one; the suite's matrices are too small to gain
# from a second thread (a 910² factorisation takes 15 ms either way). Set when this file is
# loaded: before the xdist workers start (they inherit it) and before scipy loads its BLAS in
# a plain run (numpy's is loaded by then and keeps its threads). A value the developer set is kept.
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")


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
