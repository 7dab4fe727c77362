"""The tiled raster equals the global surface on the same nodes, at every node and seam."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import engine
import engine.tiled as tiled
from scale_data import DATASETS, random_points

SCHEMES = ["bezier-c1", "clough-tocher", "bezier"]
ESTIMATORS = ["cubic", "renka", "rbf", "lsq", "auto"]
#: (cell, raster bounds) per data set: the bounds reach past the data, so some nodes are outside
LAYOUT = {
    "random": (0.02, (-0.05, -0.05, 1.05, 1.05)),
    "clustered": (0.02, (0.0, 0.0, 1.0, 1.0)),
    "anisotropic": (0.5, (0.0, 0.0, 100.0, 5.0)),
}


def assert_same_raster(tiled_values: np.ndarray, reference: np.ndarray) -> None:
    assert tiled_values.shape == reference.shape
    np.testing.assert_array_equal(np.isnan(tiled_values), np.isnan(reference))
    inside = ~np.isnan(reference)
    assert inside.any()
    scale = np.abs(reference[inside]).max()
    np.testing.assert_allclose(tiled_values[inside], reference[inside], rtol=1e-9, atol=1e-9 * scale)


def global_raster(x, y, z, dem, **options) -> np.ndarray:
    return engine.reconstruct(x, y, z, **options).grid(dem.x.values, dem.y.values)


@pytest.mark.parametrize("dataset", sorted(DATASETS))
@pytest.mark.parametrize("scheme", SCHEMES)
def test_every_scheme_matches_the_global_surface(dataset, scheme):
    x, y, z = DATASETS[dataset](900)
    cell, bounds = LAYOUT[dataset]
    dem = tiled.grid((x, y, z), cell=cell, bounds=bounds, tile=4 if dataset == "anisotropic" else 9,
                     estimator="cubic", scheme=scheme)
    assert len(dem.chunks[0]) > 2 and len(dem.chunks[1]) > 2  # there are seams to cross
    assert_same_raster(dem.values, global_raster(x, y, z, dem, estimator="cubic", scheme=scheme))


@pytest.mark.parametrize("estimator", ESTIMATORS)
@pytest.mark.parametrize("dataset", sorted(DATASETS))
def test_every_local_estimator_matches_the_global_surface(dataset, estimator):
    x, y, z = DATASETS[dataset](500)
    cell, bounds = LAYOUT[dataset]
    dem = tiled.grid((x, y, z), cell=cell, bounds=bounds, tile=13, estimator=estimator, scheme="clough-tocher")
    assert_same_raster(dem.values, global_raster(x, y, z, dem, estimator=estimator, scheme="clough-tocher"))


@pytest.mark.parametrize("tile", [1, 4, 17, 1000])
def test_tiles_of_very_different_sizes_give_the_same_raster(tile):
    x, y, z = random_points(600, seed=3)
    dem = tiled.grid((x, y, z), cell=0.1 if tile == 1 else 0.03, tile=tile)
    assert_same_raster(dem.values, global_raster(x, y, z, dem))


def test_rescaled_axes_match_the_global_rescaled_surface():
    x, y, z = DATASETS["anisotropic"](800, seed=5)
    dem = tiled.grid((x, y, z), cell=0.5, tile=4, rescale=True)
    assert_same_raster(dem.values, global_raster(x, y, z, dem, rescale=True))


def test_auto_on_few_sites_uses_the_global_multiquadric_choice():
    x, y, z = random_points(120, seed=1)  # below AUTO_GLOBAL_LIMIT: auto is the multiquadric
    dem = tiled.grid((x, y, z), cell=0.05, tile=6)
    assert dem.attrs["estimator"] == "auto"
    assert_same_raster(dem.values, global_raster(x, y, z, dem))


def test_the_halo_matters_without_certificates_the_seams_differ(monkeypatch):
    """Guard for the test above: tiles built from their bins alone, uncertified, are wrong
    somewhere, so agreement is not an accident of the data."""
    from engine.tiled import tile as tile_module

    x, y, z = random_points(900, seed=2)
    reference = tiled.grid((x, y, z), cell=0.02, tile=9).values
    monkeypatch.setattr(tile_module, "INITIAL_HALO", 0)
    monkeypatch.setattr(tile_module, "certified", lambda *args: True)
    naive = tiled.grid((x, y, z), cell=0.02, tile=9).values
    inside = ~np.isnan(reference)
    assert np.nanmax(np.abs(naive[inside] - reference[inside])) > 1e-6


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    n=st.integers(40, 250),
    seed=st.integers(0, 2**31),
    tile=st.integers(2, 40),
    cell=st.floats(0.05, 0.2),
    scheme=st.sampled_from(SCHEMES),
    estimator=st.sampled_from(["cubic", "renka", "lsq", "rbf"]),
)
def test_property_any_points_any_tiling_match_the_global_raster(n, seed, tile, cell, scheme, estimator):
    rng = np.random.default_rng(seed)
    x, y = rng.random((2, n)) * np.array([[1.0], [rng.uniform(0.2, 3.0)]])
    z = np.cos(4 * x) + y
    dem = tiled.grid((x, y, z), cell=cell, tile=tile, estimator=estimator, scheme=scheme)
    assert_same_raster(dem.values, global_raster(x, y, z, dem, estimator=estimator, scheme=scheme))


def test_large_tiles_estimating_beside_qhull_match_the_global_surface():
    from engine.surface import OVERLAP_MIN_SITES

    x, y, z = random_points(3 * OVERLAP_MIN_SITES, seed=11)
    dem = tiled.grid((x, y, z), cell=0.01, tile=64)  # 2 x 2 tiles of over 5000 sites each
    assert dem.chunks == ((64, 36), (64, 36))
    assert_same_raster(dem.values, global_raster(x, y, z, dem))


def test_interior_balls_certified_by_counting_still_give_the_global_raster(monkeypatch):
    """Tiles wide enough (over 7 bins) that most neighbour balls are certified by counting the
    sites of their 3 x 3 bins, not measured with a k-d tree: the raster is still the global one.
    (``rbf``: the weighted fits measure every vertex anyway, for their own neighbourhoods.)"""
    from engine.tiled import tile as tile_module

    counted = []
    real = tile_module._crowded_deep

    def spy(*args):
        deep = real(*args)
        counted.append((int(deep.sum()), len(deep)))
        return deep

    monkeypatch.setattr(tile_module, "_crowded_deep", spy)
    x, y, z = random_points(3000, seed=13)
    dem = tiled.grid((x, y, z), cell=0.01, tile=50, estimator="rbf")  # 2 x 2 tiles of ~12 bins with their halo
    values = dem.values
    # 9 % here (small tiles: a wide band; 12 % when a widening tile read the rectangle around
    # what it lacked, and its last try had a wider interior)
    assert sum(d for d, _ in counted) > 0.05 * sum(n for _, n in counted)
    assert_same_raster(values, global_raster(x, y, z, dem, estimator="rbf"))


@pytest.mark.parametrize("estimator", ["cubic", "renka"])
def test_weighted_fits_only_at_the_vertices_the_nodes_use_still_give_the_global_raster(monkeypatch, estimator):
    """The weighted fits run only at the vertices of the triangles holding nodes, not at the
    halo's other sites (their gradients stay 0, read by no node): fewer fits than sites read,
    and the raster is still the global one."""
    from engine.tiled import tile as tile_module

    fitted, read = [], []
    real_fit, real_attempt = tile_module.weighted_fit, tile_module._attempt

    def fit_spy(points, z, sites, *args, **kwargs):
        fitted.append(len(sites))
        return real_fit(points, z, sites, *args, **kwargs)

    def attempt_spy(x, *args):
        read.append(len(x))
        return real_attempt(x, *args)

    monkeypatch.setattr(tile_module, "weighted_fit", fit_spy)
    monkeypatch.setattr(tile_module, "_attempt", attempt_spy)
    x, y, z = random_points(12_000, seed=14)
    dem = tiled.grid((x, y, z), cell=0.01, tile=50, estimator=estimator)
    values = dem.values
    assert 0 < sum(fitted) < 0.9 * sum(read)
    assert_same_raster(values, global_raster(x, y, z, dem, estimator=estimator))
