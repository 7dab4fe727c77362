"""Property: survey-like points — real-world coordinates (UTM offsets), quantised to a LAS
scale, clustered with empty regions, strips measured twice (repeats averaged) — tile exactly
as the global surface, for any tiling, any raster bounds (past the data or inside it) and every
local estimator, ``auto`` on either side of its limit."""

from __future__ import annotations

import warnings

import numpy as np
from hypothesis import HealthCheck, given, settings, strategies as st

import engine
import engine.tiled as tiled
from engine.validation import DuplicateSitesWarning
from test_tiled_exact import assert_same_raster


def survey(n: int, seed: int, offset: tuple[float, float], quantum: float, repeats: float, kind: str):
    """``n`` sites over 100 × 60 (units) at ``offset``, rounded to ``quantum`` (a LAS scale),
    ``repeats`` of them measured again 0.05 higher; ``kind``: uniform, clustered (tight clusters
    and a sparse sprinkle: empty regions inside the hull) or strips (two flight lines)."""
    rng = np.random.default_rng(seed)
    if kind == "clustered":
        centres = rng.random((3, 2)) * [100, 60]
        p = np.concatenate([centres[rng.integers(0, 3, n // 2)] + 4 * rng.standard_normal((n // 2, 2)),
                            rng.random((n - n // 2, 2)) * [100, 60]])
    elif kind == "strips":
        p = rng.random((n, 2)) * [100, 35] + np.where(rng.random(n) < 0.5, 0, 25)[:, None] * [0, 1]
    else:
        p = rng.random((n, 2)) * [100, 60]
    x = np.round((p[:, 0] + offset[0]) / quantum) * quantum
    y = np.round((p[:, 1] + offset[1]) / quantum) * quantum
    z = 300 + 5 * np.sin((x - offset[0]) / 13) + 0.05 * (y - offset[1])
    again = rng.random(len(x)) < repeats
    return np.r_[x, x[again]], np.r_[y, y[again]], np.r_[z, z[again] + 0.05]


@settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    n=st.integers(60, 360), seed=st.integers(0, 2**31),
    offset=st.sampled_from([(0.0, 0.0), (452_000.0, 5_231_000.0), (3.5e6, 1e7)]),
    quantum=st.sampled_from([0.001, 0.01]), repeats=st.sampled_from([0.0, 0.1]),
    kind=st.sampled_from(["uniform", "clustered", "strips"]),
    tile=st.integers(16, 60), cell=st.floats(1.5, 7.0),
    margin=st.tuples(*[st.floats(-20.0, 15.0)] * 4),
    estimator=st.sampled_from(["auto", "cubic", "renka", "lsq", "rbf"]),
    scheme=st.sampled_from(["bezier-c1", "clough-tocher", "bezier"]),
)
def test_property_survey_points_tile_as_the_global_surface(n, seed, offset, quantum, repeats, kind, tile, cell,
                                                           margin, estimator, scheme):
    x, y, z = survey(n, seed, offset, quantum, repeats, kind)
    bounds = (x.min() - margin[0], y.min() - margin[1], x.max() + margin[2], y.max() + margin[3])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DuplicateSitesWarning)
        dem = tiled.grid((x, y, z), cell=cell, bounds=bounds, tile=tile, estimator=estimator, scheme=scheme,
                         duplicates="mean")
        values = dem.values
        reference = engine.reconstruct(x, y, z, estimator=estimator, scheme=scheme, duplicates="mean").grid(
            dem.x.values, dem.y.values)
    if np.isnan(reference).all():
        assert np.isnan(values).all()
        return
    assert_same_raster(values, reference)
