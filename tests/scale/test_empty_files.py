"""A survey directory with a tile that holds no points (over water, or filtered empty): the
others make the raster, with a warning naming it; only when no file holds a point is it an error.
"""

from __future__ import annotations

import numpy as np
import pytest

import engine.tiled as tiled
from scale_data import write_las

laspy = pytest.importorskip("laspy")


def test_an_empty_tile_among_others_is_left_out_with_a_warning(tmp_path):
    rng = np.random.default_rng(3)
    x, y = 100 * rng.random(400), 100 * rng.random(400)
    z = np.sin(x / 20) + y / 50
    write_las(tmp_path / "a.las", x[:200], y[:200], z[:200])
    write_las(tmp_path / "b.las", x[200:], y[200:], z[200:])
    write_las(tmp_path / "water.las", np.zeros(0), np.zeros(0), np.zeros(0))
    with pytest.warns(tiled.EmptyFilesWarning, match=r"left out 1 of the 3 files, which hold no points: .*water\.las"):
        raster = tiled.grid(str(tmp_path), cell=10.0, bounds=(0, 0, 100, 100)).compute()
    alone = tmp_path / "alone"
    alone.mkdir()
    for name in ("a.las", "b.las"):
        (alone / name).write_bytes((tmp_path / name).read_bytes())
    np.testing.assert_array_equal(raster.values, tiled.grid(str(alone), cell=10.0, bounds=(0, 0, 100, 100)).compute().values)


def test_no_file_holding_a_point_is_an_error(tmp_path):
    for name in ("w1.las", "w2.las"):
        write_las(tmp_path / name, np.zeros(0), np.zeros(0), np.zeros(0))
    with pytest.raises(ValueError, match=r"none of the 2 files holds a point"):
        tiled.grid(str(tmp_path), cell=10.0)
    with pytest.raises(ValueError, match=r"w1\.las: holds no points"):
        tiled.grid(str(tmp_path / "w1.las"), cell=10.0)
