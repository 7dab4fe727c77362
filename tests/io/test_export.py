"""Exports: grids (CSV/NPY/NPZ) and triangle meshes (OBJ/STL/PLY/VTK) read back with numpy/meshio."""

from __future__ import annotations

import warnings

import meshio
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull

import engine
from engine.io.export import (StlOriginWarning, flipped_in_float32, grid_axes, refine_triangles, stl_origin,
                              surface_mesh, write_grid, write_mesh, write_table)


@pytest.fixture(scope="module")
def surface():
    x, y = engine.datasets.halton(60, seed=2)
    return engine.reconstruct(x, y, engine.functions()["franke"](x, y))


def signed_areas(px, py, faces):
    a, b = px[faces], py[faces]
    return 0.5 * ((a[:, 1] - a[:, 0]) * (b[:, 2] - b[:, 0]) - (a[:, 2] - a[:, 0]) * (b[:, 1] - b[:, 0]))


@pytest.mark.parametrize("r", [1, 2, 3, 6])
def test_refinement_tiles_the_hull_with_ccw_triangles_and_shared_seams(surface, r):
    x, y, tris = surface.x, surface.y, surface.triangulation.triangles
    px, py, faces, owner, bary = refine_triangles(x, y, tris, r)
    assert faces.shape == (len(tris) * r * r, 3)
    areas = signed_areas(px, py, faces)
    assert areas.min() > 0
    assert areas.sum() == pytest.approx(ConvexHull(np.column_stack([x, y])).volume, rel=1e-12)
    np.testing.assert_array_equal(px[: len(x)], x)  # the sites come first, in order
    # watertight: every edge is shared by two faces except the hull's, each cut into r pieces
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    hull_edges = len(ConvexHull(np.column_stack([x, y])).simplices)
    assert set(counts.tolist()) <= {1, 2} and (counts == 1).sum() == hull_edges * r
    assert len(np.unique(np.round(np.column_stack([px, py]), 12), axis=0)) == len(px)  # no duplicate points
    # each point lies in (or on) the triangle said to own it
    corners = tris[owner]
    for k in range(3):
        i, j = corners[:, (k + 1) % 3], corners[:, (k + 2) % 3]
        cross = (x[j] - x[i]) * (py - y[i]) - (y[j] - y[i]) * (px - x[i])
        assert cross.min() > -1e-12
    # ... at the barycentric coordinates given for it: lattice weights, summing to 1
    assert bary.min() >= 0 and np.allclose(bary.sum(axis=1), 1.0, rtol=0, atol=1e-15)
    assert set(np.unique(np.round(bary * r, 9)).tolist()) <= set(range(r + 1))
    np.testing.assert_allclose(np.einsum("pk,pk->p", bary, x[corners]), px, rtol=0, atol=1e-14)
    np.testing.assert_allclose(np.einsum("pk,pk->p", bary, y[corners]), py, rtol=0, atol=1e-14)


@pytest.mark.parametrize("resolution", [4, 9])
def test_export_at_utm_coordinates_has_no_nan_vertex(resolution):
    """Regression: subdivided hull vertices rounded a hair outside the hull were NaN (29 of them
    at resolution 4 on a 20 000-point UTM scan); export evaluates at known barycentrics."""
    rng = np.random.default_rng(7)
    x = 4.5e5 + 800 * rng.random(3000)
    y = 5.2e6 + 600 * rng.random(3000)
    z = 100 + np.sin(x / 97.0) + np.cos(y / 61.0)
    surf = engine.reconstruct(x, y, z)
    mesh = surface_mesh(surf, resolution=resolution)
    assert np.isfinite(mesh.points).all()
    n = len(surf.x)
    inner = slice(n, None)
    # locating the rounded vertex coordinates again agrees to rounding (z ~ 100, thin hull triangles)
    np.testing.assert_allclose(mesh.points[inner, 2], surf(mesh.points[inner, 0], mesh.points[inner, 1]),
                               rtol=1e-9, atol=0)


def test_refinement_rejects_a_bad_resolution():
    with pytest.raises(ValueError, match="positive integer"):
        refine_triangles(np.zeros(3), np.zeros(3), np.array([[0, 1, 2]]), 0)


def test_surface_mesh_passes_through_the_data_and_follows_the_surface(surface):
    mesh = surface_mesh(surface, resolution=3)
    p = mesh.points
    n = len(surface.x)
    np.testing.assert_array_equal(p[:n, 2], surface.z)
    np.testing.assert_allclose(p[n:, 2], surface(p[n:, 0], p[n:, 1]), rtol=0, atol=1e-12)
    assert not np.isnan(p).any()


@pytest.mark.parametrize("fmt", ["obj", "stl", "ply", "vtk"])
def test_mesh_formats_read_back_with_meshio(tmp_path, surface, fmt):
    mesh = surface_mesh(surface, resolution=2)
    path = tmp_path / f"surface.{fmt}"
    assert write_mesh(path, mesh) == fmt
    back = meshio.read(path)
    triangles = back.cells_dict["triangle"]
    assert len(triangles) == len(mesh.cells[0].data)
    # compare the triangles as sets of corner coordinates (STL stores no shared vertices)
    tol = 1e-6 if fmt == "stl" else 1e-12  # STL is float32

    def corner_sets(points, faces):
        corners = points[faces][:, :, :3]
        order = np.lexsort(corners.reshape(len(faces), -1).T[::-1])
        return corners[order]

    np.testing.assert_allclose(
        corner_sets(back.points, triangles), corner_sets(mesh.points, mesh.cells[0].data), atol=tol, rtol=0
    )
    assert [p.name for p in tmp_path.iterdir()] == [path.name]


def test_unknown_mesh_format_is_refused(tmp_path, surface):
    with pytest.raises(ValueError, match="unknown mesh format 'dxf'"):
        write_mesh(tmp_path / "s.dxf", surface_mesh(surface, 1))
    assert list(tmp_path.iterdir()) == []


def test_grid_csv_npy_npz_round_trip(tmp_path, surface):
    xs, ys = grid_axes(surface.bounds, (7, 5))
    z, gx, gy = surface.grid_gradient(xs, ys)
    write_grid(tmp_path / "g.csv", xs, ys, z, gradient=(gx, gy))
    rows = np.genfromtxt(tmp_path / "g.csv", delimiter=",", names=True)
    assert rows.dtype.names == ("x", "y", "z", "gx", "gy")
    np.testing.assert_allclose(rows["x"], np.tile(xs, len(ys)), rtol=1e-14)
    np.testing.assert_allclose(rows["y"], np.repeat(ys, len(xs)), rtol=1e-14)
    np.testing.assert_allclose(rows["z"], z.ravel(), rtol=1e-13, equal_nan=True)
    np.testing.assert_allclose(rows["gy"], gy.ravel(), rtol=1e-13, equal_nan=True)
    write_grid(tmp_path / "g.npy", xs, ys, z)
    np.testing.assert_array_equal(np.load(tmp_path / "g.npy"), z)
    write_grid(tmp_path / "g.npz", xs, ys, z, gradient=(gx, gy))
    with np.load(tmp_path / "g.npz") as archive:
        np.testing.assert_array_equal(archive["x"], xs)
        np.testing.assert_array_equal(archive["z"], z)
        np.testing.assert_array_equal(archive["gx"], gx)
    with pytest.raises(ValueError, match="must end in"):
        write_grid(tmp_path / "g.txt", xs, ys, z)


def test_grid_axes_validates_the_box_and_size():
    with pytest.raises(ValueError, match="at least 2 x 2"):
        grid_axes((0, 1, 0, 1), (1, 5))
    with pytest.raises(ValueError, match="xmin < xmax"):
        grid_axes((1, 0, 0, 1), (3, 3))


def test_write_table_to_a_stream(capsys):
    import sys

    write_table(sys.stdout, {"x": np.array([0.5, 1.0]), "z": np.array([np.nan, 0.1])})
    assert capsys.readouterr().out == "x,z\n0.5,nan\n1,0.1\n"


def _utm_surface():
    rng = np.random.default_rng(3)
    x = 4.5e5 + 1000 * rng.random(2000)
    y = 5.2e6 + 1000 * rng.random(2000)
    return engine.reconstruct(x, y, np.sin(x / 100) + np.cos(y / 200))


def test_stl_at_utm_coordinates_is_written_relative_to_a_stated_origin(tmp_path):
    """Regression: binary STL is float32; at UTM coordinates y was rounded to 0.5 m and 127 of
    63 584 triangles flipped. Now the coordinates are relative to an origin that a warning and
    the header state, and no triangle flips."""
    mesh = surface_mesh(_utm_surface(), resolution=4)
    path = tmp_path / "utm.stl"
    with pytest.warns(StlOriginWarning, match=r"utm.stl: .*relative to the origin 450000 5200000 0"):
        write_mesh(path, mesh)
    header = path.read_bytes()[:80].decode("ascii")
    assert header.startswith("bezsurf surface; origin 450000 5200000 0") and not header.startswith("solid")
    back = meshio.read(path)
    origin = np.array([float(v) for v in header.split("origin")[1].split()])
    points = back.points.astype(float) + origin
    faces = back.cells_dict["triangle"]
    a, b = points[faces][..., 0], points[faces][..., 1]
    areas = (a[:, 1] - a[:, 0]) * (b[:, 2] - b[:, 0]) - (a[:, 2] - a[:, 0]) * (b[:, 1] - b[:, 0])
    assert np.count_nonzero(areas <= 0) == 0
    # float32 relative to the origin: within ~1e-4 m of the float64 mesh (extent 1000 m)
    expected = mesh.points[mesh.cells[0].data].reshape(-1, 3)
    np.testing.assert_allclose(np.sort(points[faces].reshape(-1, 3), axis=0), np.sort(expected, axis=0), atol=2e-4)


def test_stl_near_the_origin_keeps_its_coordinates(tmp_path, surface):
    path = tmp_path / "plain.stl"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        write_mesh(path, surface_mesh(surface, resolution=1))
    assert path.read_bytes()[:80].decode("ascii").startswith("bezsurf surface; origin 0 0 0")


def test_stl_that_would_flip_in_float32_is_refused_and_not_written(tmp_path):
    x, y = engine.datasets.halton(30, seed=1)
    mesh = meshio.Mesh(np.column_stack([x * 1e-46, y * 1e-46, x]), [("triangle", engine.reconstruct(x, y, x).triangulation.triangles)])
    assert flipped_in_float32(mesh.points, mesh.cells[0].data) > 0  # float32 has no such numbers
    path = tmp_path / "tiny.stl"
    with pytest.raises(ValueError, match=r"tiny.stl: \d+ of \d+ triangles would flip in binary STL's float32.*\.ply"):
        write_mesh(path, mesh)
    assert list(tmp_path.iterdir()) == []


def test_stl_origin_is_a_round_number_below_the_data():
    points = np.array([[450123.0, 5200456.0, 12.0], [451100.0, 5201300.0, 30.0]])
    origin = stl_origin(points)
    assert origin.tolist() == [450000.0, 5200000.0, 0.0]
    assert np.all(points - origin >= 0)
    assert stl_origin(np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]])).tolist() == [0.0, 0.0, 0.0]


def test_surface_mesh_reports_progress_and_chunks_change_nothing(surface, monkeypatch):
    import engine.io.export as export

    whole = surface_mesh(surface, resolution=5)
    monkeypatch.setattr(export, "MESH_CHUNK", 50)
    calls = []
    chunked = surface_mesh(surface, resolution=5, progress=lambda done, total: calls.append((done, total)))
    np.testing.assert_array_equal(chunked.points, whole.points)
    assert calls[-1] == (len(whole.points), len(whole.points)) and len(calls) == -(-(len(whole.points) - 60) // 50)


@pytest.mark.parametrize("fmt", ["obj", "stl", "ply", "vtk"])
def test_the_same_surface_gives_the_same_mesh_file(tmp_path, surface, fmt):
    # meshio stamps OBJ and PLY with the time it wrote them ("# Created by meshio v5.3.5,
    # 2026-12-16T15:17:18.100290"): two exports of one surface differed, and a Makefile or a
    # checked-in mesh saw a change each time
    mesh = surface_mesh(surface, resolution=1)
    first, second = tmp_path / f"a.{fmt}", tmp_path / f"b.{fmt}"
    write_mesh(first, mesh)
    write_mesh(second, mesh)
    assert first.read_bytes() == second.read_bytes()
    assert len(meshio.read(second).points) == len(mesh.points)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=1, max_size=30))
def test_a_csv_table_reads_back_to_exactly_the_floats_written(values):
    # 15 significant digits turned a query x = 0.30000000000000004 into 0.3, and the grid's
    # linspace nodes into numbers that are not the nodes: every float now round-trips
    import io

    column = np.array(values)
    buffer = io.StringIO()
    write_table(buffer, {"x": column, "z": -column})
    lines = buffer.getvalue().splitlines()
    assert lines[0] == "x,z" and len(lines) == len(values) + 1
    back = np.array([[float(cell) for cell in line.split(",")] for line in lines[1:]])
    np.testing.assert_array_equal(back, np.column_stack([column, -column]))


def test_eval_writes_the_query_points_as_given(tmp_path, capsys):
    from tui.cli.main import main

    xs = np.linspace(0.1, 0.9, 7)  # 0.2333333333333333...: more digits than 15
    data, queries = tmp_path / "d.csv", tmp_path / "q.csv"
    data.write_text("x,y,z\n0,0,0\n1,0,1\n0,1,1\n1,1,2\n")
    queries.write_text("x,y\n" + "".join(f"{a!r},{b!r}\n" for a, b in zip(xs.tolist(), xs[::-1].tolist())))
    assert main(["eval", "--data", str(data), "--at", str(queries)]) == 0
    table = np.loadtxt(capsys.readouterr().out.splitlines(), delimiter=",", skiprows=1)
    np.testing.assert_array_equal(table[:, 0], xs)
    np.testing.assert_array_equal(table[:, 1], xs[::-1])
