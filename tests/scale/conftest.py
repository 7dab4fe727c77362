"""tests/scale: skipped without the ``scale`` extra; dask runs synchronously (fast, debuggable)."""

from __future__ import annotations

import signal

import pytest

pytest.importorskip("dask")
pytest.importorskip("xarray")


@pytest.fixture(autouse=True)
def _synchronous_dask():
    import dask

    with dask.config.set(scheduler="synchronous"):
        yield


@pytest.fixture
def sigint_handled():
    """SIGINT handled as in a process started from a terminal (Python's ``KeyboardInterrupt``),
    for the tests that stop ``bezsurf dem`` by sending SIGINT to this process.

    A process that a shell without job control starts in the background (``cmd &`` in a script,
    as a CI runner may start the suite) inherits SIGINT *ignored*. Python keeps it so, and so
    does the command (no Ctrl-C can reach such a process); the signal those tests sent was then
    dropped and the run went on to write its output: exit 0 where 130 was expected, in
    clean-clone CI runs only (``bash -c 'trap "" INT; exec pytest ...'`` reproduces it)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@pytest.fixture
def chunk(monkeypatch):
    """Files of more than ``scale_data.FILE_CHUNK`` rows read in ranges of at most that many."""
    from engine.tiled import ranges
    from scale_data import FILE_CHUNK

    monkeypatch.setattr(ranges, "CHUNK_POINTS", FILE_CHUNK)
    return FILE_CHUNK
