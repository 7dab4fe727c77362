"""The renderer's memory grows with the picture by a bounded number of bytes a character cell.

``bezsurf plot surf --size 2000x1000`` (the largest size it takes) peaked at 880 MB of resident
memory, mesh at 765 MB: the hidden-line buffer kept a float64 value channel nobody read, the
triangle rasteriser's chunks of 2**21 candidate pixels held 250 MB of temporaries, and surf
coloured and lit the whole half-block grid in float64. Measured here with ``tracemalloc`` (numpy
reports its arrays to it) on a coarse grid, so that what is measured is the drawing, at a size
where the old code took 913 (mesh), 1054 (trimesh) and 400 (surf) bytes a cell, the new 465, 437
and 275.
"""

import tracemalloc

import pytest

from tui.render.draw import render_scene
from tui.render.pipeline import build, load_data, scene_for

WIDTH, HEIGHT = 500, 200
#: bytes a character cell at most (tracemalloc's peak / cells), by view
LIMIT = {"mesh": 650, "trimesh": 650, "surf": 340}


@pytest.fixture(scope="module")
def built():
    return build(load_data("table1"), "franke")


@pytest.mark.parametrize("view", ["mesh", "surf", "trimesh"])
def test_a_large_picture_takes_a_bounded_number_of_bytes_a_cell(built, view):
    scene = scene_for(view, built, grid=9)  # a coarse grid: the memory measured is the drawing's
    tracemalloc.start()
    try:
        render_scene(scene, WIDTH, HEIGHT)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak / (WIDTH * HEIGHT) < LIMIT[view], f"{view}: {peak / (WIDTH * HEIGHT):.0f} bytes a cell"


def test_the_hidden_line_buffer_keeps_no_values():
    import numpy as np

    from tui.render.raster import rasterize_triangles

    buffer = rasterize_triangles(np.array([[[0.0, 0], [9, 0], [0, 9]]]), np.zeros((1, 3)), 12, 12)
    assert buffer.value is None and buffer.covered.sum() == 55
