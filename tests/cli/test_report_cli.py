"""bezsurf report: the table and JSON it promises, exact-gradient rows, data files."""

from __future__ import annotations

import json

import numpy as np

import engine
from tui.cli.main import main


def run_json(capsys, *args):
    assert main(["report", "--json", *args]) == 0
    return json.loads(capsys.readouterr().out)


def test_json_rows_have_the_documented_keys_and_match_the_api(capsys):
    rows = run_json(capsys, "--functions", "franke,steep")
    assert [(r["function"], r["estimator"]) for r in rows] == [
        ("franke", "auto"), ("franke", "exact"), ("steep", "auto"), ("steep", "exact")]
    assert set(rows[0]) == {"function", "estimator", "scheme", "data", "n", "max_error", "rms_error"}
    x, y = engine.datasets.table1()
    f = engine.functions()["franke"]
    expected = engine.errors(engine.reconstruct(x, y, f(x, y)), f)
    assert rows[0]["max_error"] == expected.max_error and rows[0]["n"] == 36
    assert rows[1]["max_error"] < rows[0]["max_error"]  # exact gradients: the scheme's own error


def test_every_combination_is_reported(capsys):
    rows = run_json(capsys, "--data", "halton:40", "--functions", "gentle", "--estimators", "lsq,cubic",
                    "--schemes", "all")
    assert len(rows) == 3 * 3  # 3 schemes x (2 estimators + exact)
    assert {r["scheme"] for r in rows} == set(engine.schemes())


def test_a_data_file_gives_its_sites_and_columns_can_be_chosen(capsys, tmp_path):
    x, y = engine.datasets.halton(60, seed=4)
    path = tmp_path / "scan.csv"
    np.savetxt(path, np.column_stack([np.zeros(60), x, y]), delimiter=",", header="id,east,north", comments="")
    rows = run_json(capsys, "--data", str(path), "--columns", "east,north,id", "--functions", "saddle")
    assert rows[0]["n"] == 60
    f = engine.functions()["saddle"]
    u, v = (x - x.min()) / np.ptp(x), (y - y.min()) / np.ptp(y)  # the file's sites on the unit square
    assert rows[0]["max_error"] == engine.errors(engine.reconstruct(u, v, f(u, v)), f).max_error


def test_a_name_given_twice_is_measured_once(capsys):
    """Regression: --functions franke,,franke printed every franke row twice."""
    assert main(["report", "--data", "halton:30", "--functions", "franke,,franke", "--estimators", "lsq,lsq",
                 "--schemes", "bezier", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [(r["function"], r["estimator"], r["scheme"]) for r in rows] == [("franke", "lsq", "bezier"),
                                                                            ("franke", "exact", "bezier")]


def test_unknown_names_are_one_line_errors(capsys):
    assert main(["report", "--estimators", "nope"]) == 2
    assert "unknown estimator 'nope'" in capsys.readouterr().err


def test_a_combination_that_cannot_be_built_is_reported_and_the_rest_measured(capsys, monkeypatch):
    monkeypatch.setattr("engine.multiquadric.MAX_SITES", 50)
    rows = run_json(capsys, "--data", "halton:60", "--functions", "gentle", "--estimators", "multiquadric,cubic")
    by_estimator = {r["estimator"]: r for r in rows}
    assert by_estimator["multiquadric"]["max_error"] is None
    assert "up to 50 sites; got 60" in by_estimator["multiquadric"]["note"]
    assert by_estimator["cubic"]["max_error"] > 0 and by_estimator["exact"]["max_error"] > 0


def test_data_no_combination_can_use_is_one_error(capsys, tmp_path):
    path = tmp_path / "line.csv"
    np.savetxt(path, np.column_stack([np.arange(5.0), 2 * np.arange(5.0), np.zeros(5)]), delimiter=",")
    assert main(["report", "--data", str(path), "--functions", "franke"]) == 2
    assert "collinear" in capsys.readouterr().err


def test_a_data_file_whose_name_looks_like_markup_is_named_as_it_is(capsys, tmp_path):
    # the title said "data scan.csv" for sc[red]an.csv: rich took "[red]" for a style
    x, y = engine.datasets.halton(30, seed=2)
    path = tmp_path / "sc[red]an.csv"
    np.savetxt(path, np.column_stack([x, y, x]), delimiter=",", header="x,y,z", comments="")
    assert main(["report", "--data", str(path), "--functions", "franke"]) == 0
    assert "sc[red]an.csv" in "".join(capsys.readouterr().out.split())


def test_a_data_file_named_with_an_escape_sequence_is_shown_escaped(tmp_path, capsys):
    # the table's title passed "\x1b[31m" in the file's name to the terminal (rich keeps it)
    path = tmp_path / "\x1b[31mred.csv"
    x, y = engine.datasets.halton(30)
    np.savetxt(path, np.column_stack([x, y, x + y]), delimiter=",", header="x,y,z", comments="")
    assert main(["report", "--data", str(path), "--functions", "franke", "--grid", "5"]) == 0
    out = capsys.readouterr().out
    assert "\x1b" not in out and "\\x1b[31mred.csv" in out.replace("\n", "").replace(" ", "")
