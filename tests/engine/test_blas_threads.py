"""The multiquadric's dense solves run on one BLAS thread (engine/blas_threads.py), and the
process's own count comes back afterwards."""

from __future__ import annotations

import numpy as np
import scipy.linalg  # noqa: F401  (loads scipy's BLAS before the counts are read)
from threadpoolctl import ThreadpoolController, threadpool_limits

import engine
from engine import multiquadric
from engine.blas_threads import one_blas_thread


def blas_threads() -> set[int]:
    return {lib.num_threads for lib in ThreadpoolController().select(user_api="blas").lib_controllers}


def test_one_thread_inside_and_the_count_restored_after():
    with threadpool_limits(limits=2, user_api="blas"):
        assert blas_threads() == {2}
        with one_blas_thread():
            assert blas_threads() == {1}
            with one_blas_thread():  # nested: still one, and the outer exit restores
                assert blas_threads() == {1}
            assert blas_threads() == {1}
        assert blas_threads() == {2}


def test_the_shape_search_runs_on_one_thread(monkeypatch):
    counts = []
    search = multiquadric.search_log_shape

    def recording(score):
        counts.append(blas_threads())
        return search(score)

    monkeypatch.setattr(multiquadric, "search_log_shape", recording)
    x, y = engine.datasets.halton(40)
    with threadpool_limits(limits=2, user_api="blas"):
        engine.reconstruct(x, y, np.sin(3 * x) + y * y, estimator="multiquadric")
        assert blas_threads() == {2}
    assert counts == [{1}]
