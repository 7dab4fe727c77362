"""tests/scale: skipped without the ``scale`` extra; dask runs synchronously (fast, debuggable)."""

from __future__ import annotations

import pytest

pytest.importorskip("dask")
pytest.importorskip("xarray")


@pytest.fixture(autouse=True)
def _synchronous_dask():
    import dask

    with dask.config.set(scheduler="synchronous"):
        yield
