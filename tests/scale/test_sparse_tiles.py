"""Tiles over a few far points: a raster region whose nodes all lie outside the hull, though the
tile's rectangle meets it (a thin spike of the hull between node rows)."""

from __future__ import annotations

import numpy as np
import pytest

import engine
import engine.tiled as tiled


def spike():
    """A dense square and three far points: the hull is the square with a thin spike to x = 50."""
    rng = np.random.default_rng(0)
    x, y = rng.random((2, 400))
    x, y = np.r_[x, 50, 50, 30], np.r_[y, 0.4, 0.6, 0.5]
    return x, y, x + y


@pytest.mark.parametrize("estimator", ["cubic", "renka", "rbf", "lsq"])
def test_a_tile_over_a_few_far_points_with_no_node_inside_is_nodata(estimator):
    x, y, z = spike()
    # rows at y = 1.2 and 0.2 pass above and below the spike: every node outside the hull; the
    # tile read 3 sites and fitted each to 16 neighbours: IndexError (cubic, renka)
    dem = tiled.grid((x, y, z), cell=1.0, bounds=(40, -0.3, 60, 1.7), tile=32, estimator=estimator)
    values = dem.values
    reference = engine.reconstruct(x, y, z, estimator=estimator).grid(dem.x.values, dem.y.values)
    assert np.isnan(reference).all() and np.isnan(values).all()


def test_the_raster_over_the_square_and_the_spike_is_the_global_one():
    x, y, z = spike()
    dem = tiled.grid((x, y, z), cell=0.5, bounds=(-1, -0.25, 51, 1.25), tile=16)
    reference = engine.reconstruct(x, y, z).grid(dem.x.values, dem.y.values)
    np.testing.assert_array_equal(np.isnan(dem.values), np.isnan(reference))
    np.testing.assert_allclose(dem.values, reference, rtol=1e-9)
