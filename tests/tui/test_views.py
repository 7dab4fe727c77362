"""The five view builders draw the right data: edges, heights, grid values, contour levels."""

import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

import engine
from tui.render.pipeline import axis1_scene, axis2_scene
from tui.render.views import (
    MAX_LEVELS,
    contour_levels,
    contour_view,
    grid_faces,
    grid_lines,
    mesh_view,
    surf_view,
    triangle_edges,
    triplot_view,
    trimesh_view,
)


def test_triplot_draws_every_edge_once_and_every_site(table1_build):
    scene = axis1_scene("triplot", table1_build)
    tri = table1_build.surface.triangulation
    assert scene.view == "triplot" and scene.dims == 2
    # Euler for a triangulated convex polygon: E = V + T - 1
    assert len(scene.lines) == tri.npoints + tri.ntriangles - 1 == len(tri.edges)
    drawn = {tuple(sorted(map(tuple, pair))) for pair in zip(scene.lines.start.tolist(), scene.lines.end.tolist())}
    expected = {tuple(sorted(((tri.x[i], tri.y[i]), (tri.x[j], tri.y[j])))) for i, j in tri.edges}
    assert drawn == expected
    np.testing.assert_array_equal(scene.sites, np.column_stack([tri.x, tri.y]))


def test_trimesh_lifts_the_triangulation_to_the_function(table1_build):
    cliff = engine.functions()["cliff"]
    scene = axis1_scene("trimesh", table1_build, "cliff")
    assert scene.view == "trimesh" and scene.dims == 3 and scene.info["function"] == "cliff"
    x, y, z = scene.lines.start.T
    np.testing.assert_allclose(z, cliff(x, y))
    np.testing.assert_allclose(scene.lines.values[:, 0], z)
    assert len(scene.faces) == table1_build.surface.triangulation.ntriangles
    np.testing.assert_allclose(scene.faces.triangles[..., 2], cliff(scene.faces.triangles[..., 0], scene.faces.triangles[..., 1]))


def test_trimesh_without_a_function_uses_the_data_heights(table1_build):
    scene = axis1_scene("trimesh", table1_build)
    s = table1_build.surface
    assert scene.info["function"] == "franke"
    np.testing.assert_allclose(scene.faces.triangles[..., 2], np.asarray(s.z)[np.asarray(s.triangulation.triangles)])


@pytest.mark.parametrize("view", ["mesh", "surf", "contour"])
def test_axis2_views_evaluate_the_surface_on_the_grid(table1_build, view):
    scene = axis2_scene(view, table1_build, grid=17)
    xs = np.linspace(0, 1, 17)
    np.testing.assert_allclose(scene.info["Z"], table1_build.surface.grid(xs, xs))
    assert scene.info["grid"] == (17, 17) and scene.view == view


def test_grid_wireframe_has_both_families_of_lines(plane_grid):
    xs, ys, Z = plane_grid
    lines = grid_lines(xs, ys, Z)
    assert len(lines) == (len(xs) - 1) * len(ys) + len(xs) * (len(ys) - 1)
    np.testing.assert_allclose(lines.start[:, 2], lines.start[:, 0] + 2 * lines.start[:, 1])
    np.testing.assert_allclose(lines.values[:, 1], lines.end[:, 2])


def test_nan_outside_the_hull_drops_touching_segments_and_faces(plane_grid):
    xs, ys, Z = plane_grid
    Z = Z.copy()
    Z[0, 0] = np.nan
    lines = grid_lines(xs, ys, Z)
    faces = grid_faces(xs, ys, Z)
    assert len(lines) == (len(xs) - 1) * len(ys) + len(xs) * (len(ys) - 1) - 2
    assert len(faces) == 2 * (len(xs) - 1) * (len(ys) - 1) - 2  # cell (0,0) keeps one triangle
    assert np.isfinite(faces.triangles).all()


def test_surf_is_filled_and_coloured_over_the_height_range(plane_grid):
    xs, ys, Z = plane_grid
    scene = surf_view(xs, ys, Z, name="plane")
    assert scene.filled and scene.legend == "colorbar"
    assert scene.color_range == (0.0, 2.0)
    assert mesh_view(xs, ys, Z).filled is False


def test_contour_lines_lie_on_their_levels(plane_grid):
    xs, ys, Z = plane_grid
    scene = contour_view(xs, ys, Z, levels=[0.5, 1.0, 1.5])
    assert [c.level for c in scene.contours] == [0.5, 1.0, 1.5]
    for level in scene.contours:
        assert level.paths, "each level of a tilted plane is one straight line"
        for path in level.paths:
            # linear interpolation of a linear function is exact
            np.testing.assert_allclose(path[:, 0] + 2 * path[:, 1], level.level, atol=1e-9)


def test_contour_levels_are_round_numbers_strictly_inside_the_range():
    levels = contour_levels(-0.13, 1.21)
    assert levels.min() > -0.13 and levels.max() < 1.21
    assert np.allclose(levels * 10, np.round(levels * 10))
    assert 5 <= len(levels) <= MAX_LEVELS


def _inside(zmin: float, zmax: float, spacing: float) -> int:
    """How many multiples of ``spacing`` lie strictly between zmin and zmax."""
    span = zmax - zmin
    first = np.floor((zmin + 1e-9 * span) / spacing) + 1
    last = np.ceil((zmax - 1e-9 * span) / spacing) - 1
    return int(max(last - first + 1, 0))


@example(zmin=0.014472025073268918, zmax=1.2182387084372988)  # franke on table1: 12 levels before
@settings(max_examples=300, deadline=None)
@given(zmin=st.floats(-1e6, 1e6), zmax=st.floats(-1e6, 1e6))
def test_contour_levels_are_at_most_max_levels_at_the_densest_round_spacing_that_allows_it(zmin, zmax):
    """MAX_LEVELS means what it says (as matplotlib's MaxNLocator: never more levels than
    asked): the franke surface of table1 had 12 levels under a comment promising at most 10.
    The spacing is the densest round one (1, 2, 2.5, 5 x 10^k) that keeps to the limit."""
    assume(zmax - zmin > 1e-6 * max(1.0, abs(zmin), abs(zmax)))
    levels = contour_levels(zmin, zmax)
    assert 1 <= len(levels) <= MAX_LEVELS
    assert levels.min() > zmin and levels.max() < zmax
    if len(levels) >= 2:
        spacing = float(np.diff(levels).mean())
        np.testing.assert_allclose(np.diff(levels), spacing, rtol=1e-6)
        assert len(levels) == _inside(zmin, zmax, spacing)  # every round level in range is there
        power = 10.0 ** np.floor(np.log10(spacing))
        denser = [m * power * 10.0 ** k for k in (-1, 0) for m in (1, 2, 2.5, 5)]
        for d in denser:
            if d < spacing * (1 - 1e-9):
                assert _inside(zmin, zmax, d) > MAX_LEVELS, (d, spacing)


def test_all_nan_grid_gives_an_empty_scene_with_a_message():
    xs = ys = np.linspace(0, 1, 5)
    scene = surf_view(xs, ys, np.full((5, 5), np.nan))
    assert scene.view == "empty" and "undefined" in scene.message


def test_grid_shape_is_checked():
    with pytest.raises(ValueError, match="shape"):
        mesh_view(np.arange(3.0), np.arange(4.0), np.zeros((3, 4)))


def test_triangle_edges_are_unique_and_sorted():
    edges = triangle_edges(np.array([[0, 1, 2], [1, 3, 2], [3, 4, 2]]))
    assert edges.tolist() == [[0, 1], [0, 2], [1, 2], [1, 3], [2, 3], [2, 4], [3, 4]]


def test_triplot_and_trimesh_from_plain_arrays():
    x = np.array([0.0, 1, 0, 1])
    y = np.array([0.0, 0, 1, 1])
    tris = np.array([[0, 1, 3], [0, 3, 2]])
    assert len(triplot_view(x, y, tris).lines) == 5
    scene = trimesh_view(x, y, x + y, tris, name="sum")
    assert scene.bounds == (0.0, 1.0, 0.0, 1.0, 0.0, 2.0)


@pytest.mark.parametrize("view", ["surf", "mesh", "contour"])
def test_constant_data_are_drawn_flat_at_their_height_not_as_rounding_noise(tmp_path, view):
    """A data file of one z (3.7) evaluates to 3.7 ± 4e-16 on the grid; that noise was
    stretched over the whole z axis: a landscape of bumps, the colour bar reading
    ``×1e-15 +3.69999999999999`` and a tick ``7.549517``, contour spaghetti at 8.9e-16."""
    from tui.render.draw import render_scene, to_plain
    from tui.render.pipeline import build, load_data

    rng = np.random.default_rng(1)
    x, y = rng.random((2, 50))
    data = tmp_path / "flat.csv"
    np.savetxt(data, np.column_stack([x, y, np.full(50, 3.7)]), delimiter=",", header="x,y,z", comments="")
    built = build(load_data(str(data)), None)
    scene = axis2_scene(view, built, grid=25)
    assert scene.bounds[4] == scene.bounds[5] == 3.7 and scene.color_range == (3.7, 3.7)
    text = to_plain(render_scene(scene, 70, 16))
    assert "3.7" in text and "e-1" not in text and "×1e" not in text and "3.699" not in text
    if view == "contour":
        assert not scene.contours and "flat at z = 3.7" in scene.title


@given(st.floats(-1e300, 1e300, allow_nan=False), st.integers(0, 4), st.integers(2, 40))
def test_heights_equal_up_to_rounding_are_one_height_and_distinct_ones_are_not(value, ulps, n):
    """:func:`flat_height` takes values a few rounding errors apart for one, a value among
    them, and never merges heights that differ by more than FLAT of their size (near 0, where
    rounding has no size to be relative to, only exact zeros are one height)."""
    from tui.render.views import FLAT, flat_height, snap_flat

    assume(abs(value) > 1e-290 or ulps == 0)

    noise = np.random.default_rng(n).integers(-ulps, ulps + 1, n) * np.spacing(value)
    Z = value + noise
    height = flat_height(Z)
    assert height is not None and Z.min() <= height <= Z.max()
    assert np.all(snap_flat(Z) == height)
    apart = np.array([value, value + 10 * FLAT * max(abs(value), 1e-300)])
    if apart[1] != apart[0]:
        assert flat_height(apart) is None


def test_a_flat_figure_has_no_noise_on_its_axes(tmp_path):
    pytest.importorskip("matplotlib")
    from tui.render.figure import draw_figure

    x, y = np.random.default_rng(1).random((2, 50))
    surface = engine.reconstruct(x, y, np.full(50, 3.7))
    assert np.nanmax(Z := surface.grid(np.linspace(0.1, 0.9, 30), np.linspace(0.1, 0.9, 30))) > np.nanmin(Z)  # noise
    fig = draw_figure("surf", surface, None, grid=30)
    fig.canvas.draw()
    ax = fig.axes[0]
    assert ax.zaxis.get_offset_text().get_text() == ""  # it read "1e-12+3.7"
    assert ax.get_zlim()[0] < 3.7 < ax.get_zlim()[1]
