"""``dem``'s errors about the sites of a file name the file (``--data PATH:``), and their advice
is the command's option: "need at least 3 sites to triangulate, got 2" said nothing of which
input, and duplicates were told to use ``duplicates='mean'``, a Python argument."""

from __future__ import annotations

import numpy as np
import pytest

from tui.cli.main import main


def write(path, rows) -> str:
    np.savetxt(path, np.asarray(rows, dtype=float), delimiter=",", header="x,y,z", comments="")
    return str(path)


@pytest.mark.parametrize("rows, says", [
    ([[0, 0, 1], [1, 0, 2]], "need at least 3 sites to triangulate, got 2"),
    ([[1, 1, 1]] * 5, "all 5 sites are collinear (or coincide)"),
    ([[0, 0, 1], [1, 1, 2], [2, 2, 3], [3, 3, 3]], "all 4 sites are collinear"),
    ([[0, 0, 1], [1, 0, 2], [0, 1, 3], [1, 1, 4], [0, 0, 5]], "duplicate sites with different values at (x, y) = (0.0, 0.0)"),
])
def test_an_error_about_the_sites_names_the_file(tmp_path, capsys, rows, says):
    data = write(tmp_path / "points.csv", rows)
    out = tmp_path / "dem.tif"
    code = main(["dem", "--data", data, "--cell", "0.1", "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith(f"bezsurf: error: --data {data}: {says}"), err
    assert len(err.strip().splitlines()) == 1
    assert "duplicates='mean'" not in err  # the command's own option instead
    assert sorted(p.name for p in tmp_path.iterdir()) == ["points.csv"]


def test_a_message_that_names_its_file_already_is_left_as_it_is(tmp_path, capsys):
    data = write(tmp_path / "points.csv", [[0, 0, 1], [1, 0, np.nan], [0, 1, 3], [1, 1, 4]])
    code = main(["dem", "--data", data, "--cell", "0.1", "--out", str(tmp_path / "dem.tif"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith(f"bezsurf: error: {data}: "), err
    assert "--data" not in err.split(":")[1]
