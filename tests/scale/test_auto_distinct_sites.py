"""``auto`` picks the multiquadric up to ``AUTO_GLOBAL_LIMIT`` *distinct* sites, as
``engine.reconstruct`` counts them (after repeats are merged): the tiled raster counts the same
thing, so 290 distinct sites measured 310 times still tile as the global multiquadric surface,
and 310 distinct sites as the cubic fit, on either side of the limit."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import engine
import engine.tiled as tiled
from engine.derivatives import AUTO_GLOBAL_LIMIT
from engine.validation import DuplicateSitesWarning
from scale_data import random_points


def repeated(distinct: int, repeats: int, shift: float, seed: int = 3):
    """``distinct`` random sites, the first ``repeats`` of them measured again, ``shift`` higher."""
    x, y, z = random_points(distinct, seed=seed)
    return np.r_[x, x[:repeats]], np.r_[y, y[:repeats]], np.r_[z, z[:repeats] + shift]


@pytest.mark.parametrize("distinct", [AUTO_GLOBAL_LIMIT - 10, AUTO_GLOBAL_LIMIT, AUTO_GLOBAL_LIMIT + 10])
@pytest.mark.parametrize("shift, duplicates", [(0.25, "mean"), (0.0, "raise")])
def test_auto_tiles_as_the_global_surface_by_distinct_sites(distinct, shift, duplicates):
    x, y, z = repeated(distinct, 20, shift)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DuplicateSitesWarning)
        dem = tiled.grid((x, y, z), cell=0.05, tile=7, duplicates=duplicates)
        values = dem.values
        surf = engine.reconstruct(x, y, z, duplicates=duplicates)
        reference = surf.grid(dem.x.values, dem.y.values)
    assert surf.triangulation.npoints == distinct
    np.testing.assert_array_equal(np.isnan(values), np.isnan(reference))
    inside = ~np.isnan(reference)
    np.testing.assert_allclose(values[inside], reference[inside], rtol=1e-9, atol=1e-9)
    # the choice each made: the whole (multiquadric) surface up to the limit, the cubic fit above
    assert dem.attrs["estimator"] == ("auto" if distinct <= AUTO_GLOBAL_LIMIT else "cubic")


def test_a_table_of_repeats_counts_its_distinct_sites(tmp_path):
    """The summaries of a table's pieces (the partition pass) count distinct sites too."""
    x, y, z = repeated(AUTO_GLOBAL_LIMIT - 10, 40, 0.0)
    data = tmp_path / "repeats.csv"
    np.savetxt(data, np.column_stack([x, y, z]), delimiter=",", header="x,y,z", comments="", fmt="%.17g")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DuplicateSitesWarning)
        dem = tiled.grid(str(data), cell=0.05, tile=7)
        values = dem.values
        reference = engine.reconstruct(x, y, z).grid(dem.x.values, dem.y.values)
    assert dem.attrs["estimator"] == "auto"
    np.testing.assert_allclose(values, reference, rtol=1e-9, atol=1e-9, equal_nan=True)
