"""Shared parametrisation of the conformance suites: every built-in scheme and estimator."""

from __future__ import annotations

import pytest

SCHEMES = ("bezier", "bezier-c1", "clough-tocher")
C1_SCHEMES = ("bezier-c1", "clough-tocher")
ESTIMATORS = ("lsq", "renka", "cubic", "rbf", "multiquadric", "auto")


@pytest.fixture(params=SCHEMES)
def scheme(request) -> str:
    return request.param


@pytest.fixture(params=ESTIMATORS)
def estimator(request) -> str:
    return request.param
