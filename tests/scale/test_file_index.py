"""A set of files: each tile task opens only the files whose points touch its tile and halo."""

from __future__ import annotations

import numpy as np

import engine
import engine.tiled as tiled
from engine.tiled.sources import FileReader, file_source
from engine.tiled.tile import tile_values
from scale_data import terrain


class CountingReader(FileReader):
    """A FileReader that records which files it opened."""

    opened: list

    def __call__(self, path):
        self.opened.append(path)
        return super().__call__(path)


def test_a_corner_tile_reads_only_the_files_near_it_and_the_raster_is_exact(tmp_path):
    rng = np.random.default_rng(5)
    paths = []
    for i in range(4):  # a 4 x 4 grid of files, 150 points each, over [0, 4]²
        for j in range(4):
            x, y = i + rng.random(150), j + rng.random(150)
            path = tmp_path / f"f{i}{j}.npy"
            np.save(path, np.column_stack([x, y, terrain(x / 4, y / 4)]))
            paths.append(str(path))
    reader = CountingReader()
    object.__setattr__(reader, "opened", [])
    source = file_source(sorted(paths), reader)
    prepared = tiled.prepare(source, cell=0.1, bounds=(0, 0, 4, 4), tile=10)
    reader.opened.clear()
    tile_values(prepared.facts, prepared.layout, prepared.source, 3, 0)  # south-west corner tile
    opened = {p.rsplit("/", 1)[1] for p in reader.opened}
    # the tile is [0, 1]² and its halo about one unit: the files of the far row and column
    # (x or y in [3, 4]) are never opened
    assert {"f00.npy"} <= opened and not any("3" in name for name in opened)
    points = np.concatenate([np.load(p) for p in sorted(paths)])
    dem = tiled.as_dataarray(prepared)
    reference = engine.reconstruct(*points.T).grid(dem.x.values, dem.y.values)
    np.testing.assert_allclose(dem.values, reference, rtol=1e-9)
    np.testing.assert_array_equal(np.isnan(dem.values), np.isnan(reference))
