"""Overlapping flight lines repeat sites with different heights: ``duplicates="mean"`` gives each
such site the mean of its values, tiled exactly as the global surface does (``dem --duplicates
mean``); without it both refuse, naming the sites."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import engine
import engine.tiled as tiled
from engine.validation import DuplicateSitesWarning
from scale_data import random_points


def overlapping(n=700, repeated=150, seed=5):
    """``n`` sites, the first ``repeated`` of them measured again 0.3 higher (a second strip)."""
    x, y, z = random_points(n, seed=seed)
    return np.r_[x, x[:repeated]], np.r_[y, y[:repeated]], np.r_[z, z[:repeated] + 0.3]


@pytest.mark.parametrize("estimator, tile", [("cubic", 7), ("lsq", 11), ("auto", 5)])
def test_averaged_duplicates_tile_as_the_global_surface(estimator, tile):
    x, y, z = overlapping()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DuplicateSitesWarning)
        dem = tiled.grid((x, y, z), cell=0.04, tile=tile, estimator=estimator, duplicates="mean")
        values = dem.values
        reference = engine.reconstruct(x, y, z, estimator=estimator, duplicates="mean").grid(dem.x.values, dem.y.values)
    np.testing.assert_array_equal(np.isnan(values), np.isnan(reference))
    inside = ~np.isnan(reference)
    np.testing.assert_allclose(values[inside], reference[inside], rtol=1e-9, atol=1e-9)


def test_the_mean_is_the_value_at_the_site_and_refusal_stays_the_default():
    x, y, z = overlapping(300, 40)
    with pytest.warns(DuplicateSitesWarning, match=r"merged 80 repeated sites into 40, their values averaged"):
        surf = engine.reconstruct(x, y, z, duplicates="mean")
    np.testing.assert_allclose(surf(x[:40], y[:40]), z[:40] + 0.15, atol=1e-12)
    with pytest.raises(ValueError, match=r"average them \(duplicates='mean'\) or remove them first"):
        engine.reconstruct(x, y, z)
    with pytest.raises(ValueError, match="duplicates must be one of 'raise', 'mean', got 'median'"):
        tiled.grid((x, y, z), cell=0.1, duplicates="median")


def test_dem_averages_overlapping_strips_with_duplicates_mean(tmp_path, capsys):
    from tui.cli.main import main

    x, y, z = overlapping(400, 60)
    data = tmp_path / "strips.csv"
    np.savetxt(data, np.column_stack([x, y, z]), delimiter=",", header="x,y,z", comments="")
    out = tmp_path / "dem.npy"
    assert main(["dem", "--data", str(data), "--cell", "0.05", "--out", str(out), "--quiet"]) == 2
    assert "duplicate sites with different values" in capsys.readouterr().err and not out.exists()
    assert main(["dem", "--data", str(data), "--cell", "0.05", "--out", str(out), "--quiet", "--duplicates", "mean"]) == 0
    raster = np.load(out)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DuplicateSitesWarning)
        dem = tiled.grid((x, y, z), cell=0.05, duplicates="mean")
    np.testing.assert_allclose(raster, dem.values, rtol=1e-12, atol=1e-12, equal_nan=True)
