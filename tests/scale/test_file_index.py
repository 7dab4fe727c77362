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


def test_the_bin_pass_over_files_returns_one_grid_of_booleans_not_counts_a_file(tmp_path):
    """Each file's task returned its counts over the whole grid of bins (int64: 8 MiB a file at
    2²⁰ bins, so 8 GiB in the command for a survey of 1 000 LAZ tiles); they are now joined by a
    tree of tasks into which bins hold a point, one byte a bin, and the raster is unchanged."""
    import pickle

    import dask

    import engine.tiled as tiled

    rng = np.random.default_rng(4)
    paths = []
    for k in range(6):  # six strips side by side: each file spans a sixth of the bins
        x, y = rng.random((2, 600))
        path = tmp_path / f"strip{k}.npy"
        np.save(path, np.column_stack([(x + k) / 6, y, np.sin(3 * x) + y]))
        paths.append(str(path))
    returned = []

    def compute(objs):
        results = dask.compute(*objs)
        returned.append(sum(len(pickle.dumps(r)) for r in results))
        return results

    source = tiled.file_source(paths)
    prepared = tiled.prepare(source, cell=0.05, tile=16, compute=compute)
    bins = prepared.facts.bins
    assert len(returned) == 2  # the summaries, then the bins
    assert returned[1] < bins.shape[0] * bins.shape[1] + 1000, (returned, bins.shape)
    together = tiled.prepare(tiled.ArraySource(*np.concatenate([np.load(p) for p in paths]).T), cell=0.05, tile=16)
    np.testing.assert_array_equal(prepared.facts.bins.occupied, together.facts.bins.occupied)
    np.testing.assert_array_equal(tiled.as_dataarray(prepared).values, tiled.as_dataarray(together).values)
