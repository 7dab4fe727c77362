"""engine.load on binary and mesh formats: numpy arrays, meshio files, LAS (optional)."""

from __future__ import annotations

import os
import sys
import threading
import warnings

import meshio
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings, strategies as st

import engine
from engine.io import DataFileError, load


@pytest.fixture
def points():
    rng = np.random.default_rng(11)
    return rng.random((25, 3))


def as_array(data):
    return np.column_stack([data.x, data.y, data.z])


def test_npy_n_by_3_round_trip(tmp_path, points):
    np.save(tmp_path / "p.npy", points)
    np.testing.assert_array_equal(as_array(load(tmp_path / "p.npy")), points)


def test_npy_wider_array_with_columns_by_index(tmp_path, points):
    wide = np.column_stack([points, points[:, 0] * 10]).astype(np.float32)
    np.save(tmp_path / "w.npy", wide)
    data = load(tmp_path / "w.npy", columns="0,1,3")
    np.testing.assert_allclose(data.z, wide[:, 3])
    assert data.z.dtype == np.float64


def test_npy_structured_array_by_field_names(tmp_path, points):
    record = np.zeros(len(points), dtype=[("z", "f8"), ("x", "f8"), ("y", "f4")])
    record["x"], record["y"], record["z"] = points[:, 0], points[:, 1], points[:, 2]
    np.save(tmp_path / "r.npy", record)
    data = load(tmp_path / "r.npy")
    np.testing.assert_array_equal(data.x, points[:, 0])
    np.testing.assert_array_equal(data.z, points[:, 2])


def test_npy_of_wrong_shape_is_refused(tmp_path):
    np.save(tmp_path / "flat.npy", np.arange(9.0))
    with pytest.raises(DataFileError, match=r"shape \(9,\); expected \(n, 3\)"):
        load(tmp_path / "flat.npy")


def test_npy_of_x_y_z_as_rows_is_refused_not_read_as_three_points(tmp_path, points):
    np.save(tmp_path / "rows.npy", points.T)  # np.array([x, y, z]): by rows, 3 points of 25 values
    with pytest.raises(DataFileError, match=r"shape \(3, 25\): is it x, y, z as rows\? .*array\.T"):
        load(tmp_path / "rows.npy")
    three = load(tmp_path / "rows.npy", columns="0,1,2")  # asked for explicitly: three points
    np.testing.assert_array_equal(three.z, points.T[:, 2])


def test_npy_object_arrays_are_not_unpickled(tmp_path):
    np.save(tmp_path / "o.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    with pytest.raises(DataFileError, match="not a readable .npy"):
        load(tmp_path / "o.npy")


def test_npy_nan_rows_are_named_by_index(tmp_path, points):
    points[[3, 17], 2] = np.nan
    np.save(tmp_path / "n.npy", points)
    with pytest.raises(DataFileError, match=r"2 rows with NaN.*\(rows 3, 17\)"):
        load(tmp_path / "n.npy")
    assert load(tmp_path / "n.npy", drop_nan=True).n == len(points) - 2


def test_npz_with_x_y_z_arrays(tmp_path, points):
    np.savez(tmp_path / "p.npz", x=points[:, 0], y=points[:, 1], z=points[:, 2], extra=np.arange(3))
    np.testing.assert_array_equal(as_array(load(tmp_path / "p.npz")), points)


def test_npz_with_a_single_array(tmp_path, points):
    np.savez(tmp_path / "one.npz", points)
    np.testing.assert_array_equal(as_array(load(tmp_path / "one.npz")), points)


def test_npz_with_other_names_chosen_by_columns(tmp_path, points):
    np.savez(tmp_path / "g.npz", lon=points[:, 0], lat=points[:, 1], h=points[:, 2])
    with pytest.raises(DataFileError, match=r"no column named .height. \(columns: lon, lat, h\)"):
        load(tmp_path / "g.npz", columns="lon,lat,height")
    np.testing.assert_array_equal(load(tmp_path / "g.npz", columns="lon,lat,h").z, points[:, 2])
    # three arrays of any names are x, y, z in the archive's order
    np.testing.assert_array_equal(load(tmp_path / "g.npz").z, points[:, 2])


def test_npz_arrays_of_unequal_length_are_refused(tmp_path):
    np.savez(tmp_path / "u.npz", x=np.zeros(3), y=np.zeros(3), z=np.zeros(4))
    with pytest.raises(DataFileError, match="different lengths"):
        load(tmp_path / "u.npz")


@pytest.mark.parametrize("suffix", [".ply", ".obj", ".vtk", ".off"])
def test_mesh_files_give_their_vertices(tmp_path, points, suffix):
    triangles = np.array([[0, 1, 2], [2, 3, 4]])
    path = tmp_path / f"scan{suffix}"
    meshio.write(path, meshio.Mesh(points, [("triangle", triangles)]))
    data = load(path)
    np.testing.assert_allclose(as_array(data), points, rtol=0, atol=1e-6 if suffix == ".off" else 0)


@pytest.mark.parametrize("extra", ["vt 0 0\nvt 1 0\nvt 0 1\nvt 1 1\n", "vn 0 0 1\n", "vt 0 0\nvn 0 0 1\nvn 0 1 0\n"])
def test_an_obj_with_more_or_fewer_texture_coordinates_than_vertices_gives_its_vertices(tmp_path, points, extra):
    # valid OBJ (a textured scan's seams give a vertex several vt lines): meshio 5.3 refused it,
    # "len(points) = 25, but len(point_data["obj:vt"]) = 4"
    path = tmp_path / "textured.obj"
    path.write_text("# a scan\n" + "".join(f"v {x!r} {y!r} {z!r}\n" for x, y, z in points.tolist()) + extra
                    + "f 1/1 2/2 3/3\nf 2/2 3/3 4/4\n")
    np.testing.assert_array_equal(as_array(load(path)), points)


def test_an_obj_whose_vertices_are_ragged_is_still_refused(tmp_path):
    path = tmp_path / "ragged.obj"
    path.write_text("v 0 0 1\nv 1 0 2 0.5 0.5 0.5\nv 0 1 3\nvt 0 0\nf 1 2 3\n")
    with pytest.raises(DataFileError, match="meshio could not read it as .obj"):
        load(path)


def test_ply_point_cloud_without_faces(tmp_path, points):
    path = tmp_path / "cloud.ply"
    meshio.write(path, meshio.Mesh(points, []))
    np.testing.assert_array_equal(as_array(load(path)), points)


def test_mesh_vertices_can_be_reordered_by_columns(tmp_path, points):
    path = tmp_path / "m.ply"
    meshio.write(path, meshio.Mesh(points, []))
    data = load(path, columns="z,x,y")
    np.testing.assert_array_equal(data.x, points[:, 2])


def _ascii_ply(path, names, rows):
    header = "".join(f"property double {name}\n" for name in names)
    body = "".join(" ".join(map(str, row)) + "\n" for row in rows)
    path.write_text(f"ply\nformat ascii 1.0\nelement vertex {len(rows)}\n{header}end_header\n{body}")
    return path


@pytest.mark.parametrize("order", [("x", "z", "y"), ("x", "y", "intensity", "z"), ("x", "intensity", "y", "z")])
def test_ply_vertex_properties_are_found_by_name_in_any_order(tmp_path, points, order):
    # meshio makes coordinates only of consecutive x y z properties (the rest is point data):
    # "x y intensity z", the layout of some scanners, was "vertices have 2 coordinate(s), need 3"
    value = {"x": points[:, 0], "y": points[:, 1], "z": points[:, 2], "intensity": 99 + 0 * points[:, 0]}
    path = _ascii_ply(tmp_path / "scan.ply", order, np.column_stack([value[n] for n in order]).tolist())
    np.testing.assert_array_equal(as_array(load(path)), points)


def test_a_ply_vertex_value_is_chosen_by_name_and_never_taken_for_z_by_position(tmp_path, points):
    path = _ascii_ply(tmp_path / "flat.ply", ("x", "y", "intensity"), points.tolist())
    with pytest.raises(DataFileError, match=r"flat\.ply: its vertices have no z \(vertex columns: x, y, "
                       r"intensity\); choose them with --columns"):
        load(path)
    np.testing.assert_array_equal(load(path, columns="x,y,intensity").z, points[:, 2])
    np.testing.assert_array_equal(engine.io.load_xy(path)[1], points[:, 1])


@pytest.mark.parametrize("order", [("z", "y", "x"), ("x", "a", "z"), ("a", "y", "z"), ("intensity", "x", "y", "z")])
def test_an_ascii_ply_meshio_would_misread_is_refused_naming_the_order(tmp_path, points, order):
    # meshio read "z y x" as points y alone (z lost, x as point data): labelled by position, x
    # would have been y's values
    path = _ascii_ply(tmp_path / "odd.ply", order, np.column_stack([points] * 2)[:, : len(order)].tolist())
    with pytest.raises(DataFileError, match=rf"odd\.ply: its vertex properties come in the order {' '.join(order)}: "
                       "meshio, which reads ASCII PLY, finds the coordinates only in the order x y z"):
        load(path)


def test_broken_mesh_file_names_the_reader(tmp_path):
    path = tmp_path / "broken.ply"
    path.write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n1\n")
    with pytest.raises(DataFileError, match=r"broken\.ply: meshio could not read it"):
        load(path)


def test_xyz_is_whitespace_text(tmp_path, points):
    path = tmp_path / "p.xyz"
    np.savetxt(path, points, fmt="%.17g")
    np.testing.assert_array_equal(as_array(load(path)), points)


def test_las_without_laspy_says_what_to_install(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "laspy", None)  # import laspy -> ImportError
    path = tmp_path / "scan.las"
    path.write_bytes(b"LASF")
    with pytest.raises(DataFileError, match=r"needs laspy: pip install 'bezsurf\[lidar\]'"):
        load(path)


def test_laz_round_trip(tmp_path, points):
    """Compressed lidar (.laz) through laspy's lazrs backend (the ``lidar`` and ``test`` extras)."""
    laspy = pytest.importorskip("laspy")
    pytest.importorskip("lazrs")
    header = laspy.LasHeader(point_format=3, version="1.2")
    header.scales = np.array([1e-6, 1e-6, 1e-6])
    header.offsets = np.zeros(3)
    las = laspy.LasData(header)
    las.x, las.y, las.z = points[:, 0], points[:, 1], points[:, 2]
    path = tmp_path / "scan.laz"
    las.write(path)
    with laspy.open(path) as reader:
        assert reader.header.are_points_compressed
    np.testing.assert_allclose(as_array(load(path)), points, atol=1e-6)


def test_las_round_trip(tmp_path, points):
    laspy = pytest.importorskip("laspy")
    header = laspy.LasHeader(point_format=3, version="1.2")
    header.scales = np.array([1e-6, 1e-6, 1e-6])
    header.offsets = np.zeros(3)
    las = laspy.LasData(header)
    las.x, las.y, las.z = points[:, 0], points[:, 1], points[:, 2]
    las.intensity = np.arange(len(points), dtype=np.uint16)
    path = tmp_path / "scan.las"
    las.write(path)
    data = load(path)
    np.testing.assert_allclose(as_array(data), points, atol=1e-6)
    assert load(path, columns="x,y,intensity").z.tolist() == list(range(len(points)))


@pytest.mark.parametrize("claimed", [26, 10**9])
def test_a_las_header_claiming_more_points_than_the_file_holds_is_refused_before_reading(tmp_path, points, claimed):
    """Regression: a damaged count of 10⁹ points said "not a readable LAS file: its header or
    point records are damaged or cut short (laspy: MemoryError)": laspy asked for 34 GB first."""
    import struct

    laspy = pytest.importorskip("laspy")
    las = laspy.LasData(laspy.LasHeader(point_format=3, version="1.2"))
    las.x, las.y, las.z = points.T
    path = tmp_path / "count.las"
    las.write(path)
    data = bytearray(path.read_bytes())
    data[107:111] = struct.pack("<I", claimed)  # LAS 1.2's number of point records
    path.write_bytes(bytes(data))
    with pytest.raises(DataFileError, match=f"count.las: truncated: the header says {claimed} points but the file "
                                            f"holds {len(points)}$"):
        load(path)


def test_npy_structured_field_holding_a_subarray_is_refused_naming_the_file(tmp_path):
    # a field x of shape (2,) per record: "operands could not be broadcast together with shapes
    # (30,2) (30,)", without the file's name
    records = np.zeros(5, dtype=[("x", "f8", (2,)), ("y", "f8"), ("z", "f8")])
    path = tmp_path / "sub.npy"
    np.save(path, records)
    with pytest.raises(DataFileError, match=r"sub\.npy: field 'x' holds arrays of shape \(2,\), not one number"):
        load(path)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="named pipes are POSIX")
@pytest.mark.parametrize("name", ["pipe.csv", "pipe.npy", "pipe.ply"])
def test_a_named_pipe_is_refused_at_once(tmp_path, name):
    # `--data fifo` waited for ever: the readers open the file more than once (to sniff it, to
    # count its lines), and a pipe's data are gone after the first reading
    path = tmp_path / name
    os.mkfifo(path)
    outcome = []

    def read():
        try:
            load(path)
        except DataFileError as exc:
            outcome.append(str(exc))

    thread = threading.Thread(target=read, daemon=True)
    thread.start()
    thread.join(5)
    if thread.is_alive():  # unblock the reader, or the test process would hang at exit
        os.close(os.open(path, os.O_WRONLY | os.O_NONBLOCK))
    assert outcome and outcome[0].startswith(f"{path}: is not a regular file (a named pipe)")


def test_a_npy_that_is_not_one_is_said_so_without_numpys_hint_to_unpickle_it(tmp_path):
    """3000 random bytes named .npy said: 'This file contains pickled (object) data. If you trust
    the file you can load it unsafely using the `allow_pickle=` keyword argument' (found by
    sweep-views): an invitation to run code from a file nobody vouched for."""
    path = tmp_path / "garbage.npy"
    path.write_bytes(np.random.default_rng(0).bytes(3000))
    with pytest.raises(DataFileError, match="not a .npy file: it does not begin with numpy's header") as caught:
        load(path)
    assert "pickle" not in str(caught.value)


def test_a_npz_that_is_not_one_is_said_so_without_numpys_hint_to_unpickle_it(tmp_path):
    """As for .npy above: random bytes (or a pickle) named .npz said 'not a readable .npz archive
    (This file contains pickled (object) data. If you trust the file ...)'."""
    import pickle

    for name, data in (("garbage.npz", np.random.default_rng(0).bytes(3000)), ("pickled.npz", pickle.dumps([1, 2]))):
        path = tmp_path / name
        path.write_bytes(data)
        with pytest.raises(DataFileError, match=f"{name}: not a .npz archive: it does not begin with a zip") as caught:
            load(path)
        assert "allow_pickle" not in str(caught.value)


def test_a_npz_named_npy_and_a_npy_named_npz_are_read_as_what_they_are(tmp_path, points):
    """Regression: an archive named .npy ended in a traceback ("AttributeError: 'NpzFile' object
    has no attribute 'dtype'"); an array named .npz said "not a readable .npz archive ('numpy.ndarray'
    object does not support the context manager protocol)". numpy reads each by its content."""
    with open(tmp_path / "archive.npy", "wb") as handle:
        np.savez(handle, x=points[:, 0], y=points[:, 1], z=points[:, 2])
    np.testing.assert_array_equal(as_array(load(tmp_path / "archive.npy")), points)
    with open(tmp_path / "array.npz", "wb") as handle:
        np.save(handle, points)
    np.testing.assert_array_equal(as_array(load(tmp_path / "array.npz")), points)


def test_timedeltas_are_not_numbers_as_datetimes_are_not(tmp_path):
    """numpy counts timedelta64 as an integer type: a column of durations was read as plain
    numbers in a unit the file does not say to the reader (seconds? nanoseconds?)."""
    np.save(tmp_path / "durations.npy", np.arange(12).reshape(4, 3).astype("timedelta64[ms]"))
    with pytest.raises(DataFileError, match=r"durations.npy: column 0 has dtype timedelta64\[ms\], not numbers"):
        load(tmp_path / "durations.npy")


def test_a_flat_mesh_with_heights_as_point_data_warns_naming_them(tmp_path, points):
    # a 2-D VTK mesh with z = 0 and its elevation as point data read as a flat surface, silently
    path = tmp_path / "flat.vtk"
    flat = np.column_stack([points[:, :2], 0 * points[:, 0]])
    meshio.write(path, meshio.Mesh(flat, [("triangle", np.array([[0, 1, 2], [2, 3, 4]]))], point_data={"height": points[:, 2]}))
    with pytest.warns(UserWarning, match=r"flat\.vtk: z is 0 at every vertex; its other per-vertex values \(height\) "
                      r"may hold the heights: choose one with --columns x,y,NAME"):
        assert load(path).z.tolist() == [0] * len(points)
    np.testing.assert_array_equal(load(path, columns="x,y,height").z, points[:, 2])


def _ply_bytes(tmp_path, points, binary: bool) -> bytes:
    path = tmp_path / f"whole-{binary}.ply"
    meshio.write(path, meshio.Mesh(points, []), binary=binary)
    return path.read_bytes()


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(binary=st.booleans(), cut=st.floats(0, 1, exclude_max=True), at_line=st.booleans())
@example(binary=False, cut=0.9, at_line=True)  # 4 of 5 declared vertices: a surface through 4 points, without a word
@example(binary=False, cut=0.9839, at_line=False)  # inside the last number: 5 vertices, read
def test_a_ply_cut_after_its_header_is_refused_never_read_short(tmp_path, points, binary, cut, at_line):
    whole = _ply_bytes(tmp_path, points[:5], binary)
    body = whole.index(b"end_header\n") + len(b"end_header\n")
    end = body + int(cut * (len(whole) - body))
    if at_line:  # a whole number of lines (of vertices, for ASCII)
        end = whole.rindex(b"\n", 0, end) + 1
    path = tmp_path / "cut.ply"
    path.write_bytes(whole[:end])
    if at_line and not binary:
        held = whole[body:end].count(b"\n")
        with pytest.raises(DataFileError, match=r"cut\.ply: truncated PLY: its header declares 5 vertices, the file "
                                                f"holds {held}$"):
            load(path)
        return
    try:  # a cut inside the last ASCII number leaves 5 vertices that read: never fewer
        assert len(load(path).x) == 5
    except DataFileError as exc:
        assert "cut.ply: " in str(exc)


def test_a_ply_with_its_header_only_is_one_error_and_no_warning(tmp_path, points):
    """meshio's ASCII reader left numpy's 'genfromtxt: Empty input file' UserWarning to an
    engine.load caller before the error; its readers' warnings are now kept with its chatter."""
    whole = _ply_bytes(tmp_path, points[:5], False)
    path = tmp_path / "header.ply"
    path.write_bytes(whole[: whole.index(b"end_header\n") + len(b"end_header\n")])
    with warnings.catch_warnings(record=True) as shown:
        warnings.simplefilter("always")
        with pytest.raises(DataFileError, match=r"header\.ply: truncated PLY: its header declares 5 vertices, the file holds 0$"):
            load(path)
    assert not shown, [str(w.message) for w in shown]
