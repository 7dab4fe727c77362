"""End to end: a data file in -> ``bezsurf eval/grid/export`` -> read back -> same as the Python API."""

from __future__ import annotations

import meshio
import numpy as np
import pytest

import engine
from tui.cli.main import main


@pytest.fixture(scope="module")
def scan(tmp_path_factory):
    """A CSV 'scan' of Franke's function at 80 Halton sites, with an id column first."""
    x, y = engine.datasets.halton(80, seed=4)
    z = engine.functions()["franke"](x, y)
    path = tmp_path_factory.mktemp("data") / "scan.csv"
    np.savetxt(path, np.column_stack([np.arange(80), x, y, z]), delimiter=",", header="id,x,y,z", comments="", fmt="%.17g")
    return path, engine.reconstruct(x, y, z)


@pytest.fixture
def queries(tmp_path, scan):
    """30 random convex combinations of three sites (inside the hull), then two points outside."""
    _, surf = scan
    rng = np.random.default_rng(9)
    sites = np.column_stack([surf.x, surf.y])
    inside = np.einsum("mk,mkd->md", rng.dirichlet([1, 1, 1], 30), sites[rng.choice(len(sites), (30, 3))])
    q = np.vstack([inside, [[1.5, 0.5], [-0.2, 0.1]]])
    path = tmp_path / "q.csv"
    np.savetxt(path, q, delimiter=",", header="x,y", comments="", fmt="%.17g")
    return path, q


def test_eval_matches_the_python_api_and_counts_outside_points(tmp_path, scan, queries, capsys):
    data, surf = scan
    qpath, q = queries
    out = tmp_path / "values.csv"
    assert main(["eval", "--data", str(data), "--at", str(qpath), "--gradient", "--out", str(out)]) == 0
    assert "2 of 32 query points are outside the convex hull" in capsys.readouterr().err
    rows = np.genfromtxt(out, delimiter=",", names=True)
    assert rows.dtype.names == ("x", "y", "z", "gx", "gy")
    gx, gy = surf.gradient(q[:, 0], q[:, 1])
    np.testing.assert_allclose(rows["z"], surf(q[:, 0], q[:, 1]), rtol=1e-13, atol=1e-15, equal_nan=True)
    np.testing.assert_allclose(rows["gx"], gx, rtol=1e-13, atol=1e-14, equal_nan=True)
    np.testing.assert_allclose(rows["gy"], gy, rtol=1e-13, atol=1e-14, equal_nan=True)
    assert np.isnan(rows["z"][-2:]).all() and not np.isnan(rows["z"][:-2]).any()


def test_eval_writes_csv_to_stdout_without_out(scan, queries, capsys):
    data, surf = scan
    qpath, q = queries
    assert main(["eval", "--data", str(data), "--at", str(qpath)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "x,y,z" and len(lines) == len(q) + 1
    assert float(lines[1].split(",")[2]) == pytest.approx(float(surf(q[0, 0], q[0, 1])), rel=1e-13)


@pytest.mark.parametrize("suffix", [".csv", ".npy", ".npz"])
def test_grid_matches_surface_grid(tmp_path, scan, suffix):
    data, surf = scan
    out = tmp_path / f"grid{suffix}"
    assert main(["grid", "--data", str(data), "--size", "9,6", "--bbox", "0,1,0,1", "--out", str(out)]) == 0
    xs, ys = np.linspace(0, 1, 9), np.linspace(0, 1, 6)
    expected = surf.grid(xs, ys)
    if suffix == ".csv":
        rows = np.genfromtxt(out, delimiter=",", names=True)
        got = rows["z"].reshape(len(ys), len(xs))
    elif suffix == ".npy":
        got = np.load(out)
    else:
        with np.load(out) as archive:
            got = archive["z"]
            np.testing.assert_array_equal(archive["x"], xs)
    np.testing.assert_allclose(got, expected, rtol=1e-13, atol=1e-15, equal_nan=True)


@pytest.mark.parametrize("fmt", ["obj", "stl", "ply", "vtk"])
def test_export_writes_a_mesh_on_the_surface(tmp_path, scan, fmt, capsys):
    data, surf = scan
    out = tmp_path / f"surface.{fmt}"
    assert main(["export", "--data", str(data), "--format", fmt, "--resolution", "3", "--out", str(out)]) == 0
    assert f"to {out} ({fmt})" in capsys.readouterr().err
    mesh = meshio.read(out)
    assert len(mesh.cells_dict["triangle"]) == surf.triangulation.ntriangles * 9
    p = mesh.points
    expected = surf(p[:, 0], p[:, 1])
    inside = ~np.isnan(expected)  # float32 STL rounds some hull points a hair outside the hull
    assert inside.mean() > (0.9 if fmt == "stl" else 1 - 1e-12)
    np.testing.assert_allclose(p[inside, 2], expected[inside], atol=1e-5 if fmt == "stl" else 1e-12)


def test_columns_and_drop_nan_reach_the_loader(tmp_path, capsys):
    x, y = engine.datasets.halton(40, seed=1)
    z = x + 2 * y
    path = tmp_path / "s.txt"
    lines = ["h e n"] + [f"{c} {a} {b}" for a, b, c in zip(x, y, z)] + ["nan 0.5 0.5"]
    path.write_text("\n".join(lines) + "\n")
    q = tmp_path / "q.csv"
    q.write_text("x,y\n0.5,0.5\n")
    out = tmp_path / "v.csv"
    argv = ["eval", "--data", str(path), "--columns", "e,n,h", "--at", str(q), "--out", str(out)]
    assert main(argv) == 2
    assert "line 42" in capsys.readouterr().err and not out.exists()
    assert main([*argv, "--drop-nan"]) == 0
    assert "left out 1 row(s)" in capsys.readouterr().err
    assert np.genfromtxt(out, delimiter=",", names=True)["z"] == pytest.approx(0.5 + 2 * 0.5, abs=1e-12)


def test_generated_sites_need_a_function(tmp_path, queries, capsys):
    qpath, q = queries
    assert main(["eval", "--data", "halton:50", "--at", str(qpath)]) == 2
    assert "add --function NAME" in capsys.readouterr().err
    assert main(["eval", "--data", "halton:50", "--function", "saddle", "--at", str(qpath)]) == 0


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("", "no data rows (the file is empty)"),
        ("x,y,z\n0,0,1\n1,0,2\n0,1,3\n0,0,5\n", "duplicate"),
        ("x,y,z\n0,0,1\n1,0,oops\n0,1,3\n", "line 3, column 3 (z): 'oops' is not a number"),
    ],
)
def test_bad_data_fails_with_one_line_and_leaves_no_output(tmp_path, content, message, capsys):
    data = tmp_path / "bad.csv"
    data.write_text(content)
    out = tmp_path / "grid.npy"
    assert main(["grid", "--data", str(data), "--size", "5", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("bezsurf: error: ") and message in err.lower() and err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv"]


def test_binary_file_as_data_is_a_clear_error(tmp_path, capsys):
    data = tmp_path / "scan.csv"
    data.write_bytes(b"\x93NUMPY\x01\x00v\x00" + bytes(200))
    assert main(["export", "--data", str(data), "--out", str(tmp_path / "s.obj")]) == 2
    assert "binary file, not delimited text" in capsys.readouterr().err
    assert not (tmp_path / "s.obj").exists()


def test_export_format_and_suffix_must_agree(tmp_path, scan, capsys):
    data, _ = scan
    assert main(["export", "--data", str(data), "--format", "stl", "--out", str(tmp_path / "s.obj")]) == 2
    assert "does not match" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["eval", "grid", "export"])
def test_every_data_command_has_help_with_examples(command, capsys):
    with pytest.raises(SystemExit) as info:
        main([command, "--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    assert "examples:" in text and f"bezsurf {command} --data" in text
    assert "--columns" in text and "--drop-nan" in text


def test_eval_chooses_the_query_files_columns_with_at_columns(tmp_path, capsys):
    queries = tmp_path / "q.csv"
    queries.write_text("id,east,north\n7,0.4,0.5\n8,0.6,0.3\n")
    argv = ["eval", "--data", "halton:60", "--function", "franke", "--at", str(queries)]
    assert main(argv) == 2
    assert "choose them with --at-columns (columns=), e.g. --at-columns id,east" in capsys.readouterr().err
    assert main([*argv, "--at-columns", "east,north"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "x,y,z" and [line.split(",")[:2] for line in out[1:]] == [["0.4", "0.5"], ["0.6", "0.3"]]
    assert main([*argv, "--at-columns", "east"]) == 2
    assert "--at-columns (columns=) needs 2 columns" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["values.npy", "values.npz", "values.json"])
def test_eval_refuses_an_output_suffix_it_would_not_honour(tmp_path, scan, queries, name, capsys):
    # `eval --out values.npy` wrote CSV text into values.npy ("wrote 32 values"), which
    # numpy.load then could not read
    data, _ = scan
    qpath, _ = queries
    assert main(["eval", "--data", str(data), "--at", str(qpath), "--out", str(tmp_path / name)]) == 2
    err = capsys.readouterr().err
    assert err == f"bezsurf: error: {tmp_path / name}: eval writes CSV: give --out a name ending in .csv or .txt, or - for standard output\n"
    assert not (tmp_path / name).exists()


@pytest.mark.parametrize("bbox", ["0,inf,0,1", "0,1,nan,1", "-1e308,1e308,0,1", "0,1,-1.7e308,1.7e308"])
def test_grid_refuses_a_bbox_that_is_not_finite_or_spans_more_than_floats_hold(tmp_path, scan, bbox, capsys):
    # "0,inf,0,1" said "bounding box needs xmin < xmax ..., got 0.0,inf,..." (0 < inf holds) and
    # "-1e308,1e308,0,1" said "grid axis xs contains NaN or infinite values", both after
    # building the surface
    data, _ = scan
    assert main(["grid", "--data", str(data), "--size", "5", "--bbox", bbox, "--out", str(tmp_path / "g.csv")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("bezsurf: error: argument --bbox: expected XMIN,XMAX,YMIN,YMAX with finite extents")
    assert err.count("\n") == 1 and not (tmp_path / "g.csv").exists()


def test_eval_says_how_many_query_rows_drop_nan_left_out(tmp_path, capsys):
    # --drop-nan dropped the query file's NaN rows too, in silence: the output had a row fewer
    # than the queries, the rest shifted up against them
    queries = tmp_path / "q.csv"
    queries.write_text("x,y\n0.5,0.5\nnan,0.3\n0.2,0.2\n")
    assert main(["eval", "--data", "halton:60", "--function", "franke", "--at", str(queries), "--drop-nan"]) == 0
    out, err = capsys.readouterr()
    assert len(out.splitlines()) == 1 + 2
    assert f"bezsurf: {queries}: left out 1 query row(s) with NaN or missing values (--drop-nan)" in err


def test_grid_averages_repeated_sites_with_duplicates_mean(tmp_path, capsys):
    """Two overlapping scans of one surface, the second 0.4 higher where they meet: refused by
    default (naming the sites), averaged with --duplicates mean, as engine.reconstruct does."""
    import warnings

    import engine
    from engine.validation import DuplicateSitesWarning

    x, y = engine.datasets.halton(80)
    z = np.sin(3 * x) + y
    data = tmp_path / "scans.csv"
    rows = np.vstack([np.column_stack([x, y, z]), np.column_stack([x[:20], y[:20], z[:20] + 0.4])])
    np.savetxt(data, rows, delimiter=",", header="x,y,z", comments="")
    out = tmp_path / "g.csv"
    assert main(["grid", "--data", str(data), "--size", "9", "--out", str(out)]) == 2
    assert "duplicate sites with different values" in capsys.readouterr().err
    assert main(["grid", "--data", str(data), "--size", "9", "--out", str(out), "--duplicates", "mean"]) == 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DuplicateSitesWarning)
        surf = engine.reconstruct(rows[:, 0], rows[:, 1], rows[:, 2], duplicates="mean")
    written = np.loadtxt(out, delimiter=",", skiprows=1)
    np.testing.assert_allclose(written[:, 2], surf(written[:, 0], written[:, 1]), rtol=1e-9, atol=1e-12, equal_nan=True)


@pytest.mark.parametrize("make, said", [
    (lambda p: p.mkdir(), "is a directory, not a data file"),
    (lambda p: None, "no such file"),
    (lambda p: (p.symlink_to(p.with_name("other")), p.with_name("other").symlink_to(p)), "a loop of symbolic links"),
], ids=["directory", "missing", "link-loop"])
def test_a_query_file_that_cannot_be_read_is_refused_before_the_surface_is_built(scan, tmp_path, capsys, monkeypatch,
                                                                                   make, said):
    # the surface was built first, then 'q: no such file' without the option (a loop of links too)
    from tui.cli import data_commands

    def never(args, reporter):
        raise AssertionError("the surface was built")

    monkeypatch.setattr(data_commands, "build_surface", never)
    data, _ = scan
    query = tmp_path / "q"
    make(query)
    assert main(["eval", "--data", str(data), "--at", str(query)]) == 2
    assert capsys.readouterr().err == f"bezsurf: error: --at {query}: {said}\n"


@pytest.mark.parametrize("drop_nan", [False, True])
def test_conflicting_repeats_are_named_by_position_even_after_drop_nan(tmp_path, capsys, drop_nan):
    # after --drop-nan left out the first row, "indices 0 and 4 ... (indices count the data rows
    # from 0)" named the file's rows 1 and 5 as 0 and 4: the user was sent to the NaN row
    data = tmp_path / "scan.csv"
    data.write_text("x,y,z\n" + "0,0,nan\n" * drop_nan + "0.5,0.5,7\n1,0,2\n0,1,3\n1,1,4\n0.5,0.5,2.5\n")
    assert main(["grid", "--data", str(data), "--size", "3", "--out", "-", "--quiet", *["--drop-nan"] * drop_nan]) == 2
    assert capsys.readouterr().err == (f"bezsurf: error: {data}: duplicate sites with different values at (x, y) = "
                                       "(0.5, 0.5) with z 7.0 and 2.5; average them (--duplicates mean) or remove them first\n")


def test_an_empty_query_path_says_so_not_that_the_current_directory_is_a_directory(scan, capsys):
    # "--at ''" was "bezsurf: error: .: is a directory, not a data file"
    data, _ = scan
    assert main(["eval", "--data", str(data), "--at", ""]) == 2
    assert capsys.readouterr().err == "bezsurf: error: --at '': expected a file name (or - for standard input)\n"
    with pytest.raises(ValueError, match=r"^no data file given \(the path is empty\)$"):
        engine.load("")


@pytest.mark.parametrize("drop_nan", [False, True])
def test_merged_repeats_of_a_file_are_named_by_position_not_index(tmp_path, capsys, drop_nan):
    # "merged 1 duplicate site(s) with equal values (indices 4)": an index counting the sites the
    # engine got, which is neither the file's line (6 or 7) nor, after --drop-nan, its row
    data = tmp_path / "scan.csv"
    data.write_text("x,y,z\n" + "0,0,nan\n" * drop_nan + "0.5,0.5,7\n1,0,2\n0,1,3\n1,1,4\n0.5,0.5,7\n")
    assert main(["grid", "--data", str(data), "--size", "3", "--out", "-", "--quiet", *["--drop-nan"] * drop_nan]) == 0
    assert capsys.readouterr().err == ("bezsurf: warning: merged 1 duplicate site(s) with equal values (at (x, y) = "
                                       "(0.5, 0.5))\n")
