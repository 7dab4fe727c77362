"""A text table too large to read again line by line (over ``partition.LOCATE_BYTES``, 1 GiB)
still has its bad line named: the table is checked in byte ranges in parallel, and only the
first range with a problem is read line by line, its first line number counted from the line
ends before it (``\\n``, ``\\r\\n`` or ``\\r``, as Python's universal newlines count them).
The limits are shrunk here so that a table of 20 000 lines stands for one of 10⁸."""

from __future__ import annotations

import pytest

from engine.tiled import partition
from scale_data import random_points
from tui.cli.main import main

pytest.importorskip("pandas")


def table(tmp_path, row: int, cell: str, newline: str = "\n", comments: int = 0):
    x, y, z = (a.tolist() for a in random_points(20000, seed=27))
    lines = ["x,y,z"] + [f"{a!r},{b!r},{c!r}" for a, b, c in zip(x, y, z)]
    lines[row + 1] = f"{x[row]!r},{cell},{z[row]!r}" if cell == "five" else f"{x[row]!r},{y[row]!r},{cell}"
    for k in range(comments):  # blank and comment lines count as lines too
        lines.insert(1 + 37 * k, "# strip 7" if k % 2 else "")
    data = tmp_path / "points.csv"
    data.write_bytes(newline.join(lines).encode() + newline.encode())
    return data


@pytest.mark.parametrize("row, cell, newline, comments, expected", [
    (15000, "five", "\n", 0, "line 15002, column 2 (y): 'five' is not a number"),
    (19998, "five", "\r\n", 0, "line 20000, column 2 (y): 'five' is not a number"),
    (8000, "nan", "\n", 0, "1 line with NaN, missing or infinite values (line 8002)"),
    (12345, "five", "\n", 40, "line 12387, column 2 (y): 'five' is not a number"),
    (3, "five", "\n", 0, "line 5, column 2 (y): 'five' is not a number"),
])
def test_dem_names_the_line_of_a_bad_cell_in_a_table_too_large_to_read_again(
        row, cell, newline, comments, expected, tmp_path, capsys, monkeypatch):
    data = table(tmp_path, row, cell, newline, comments)
    monkeypatch.setattr(partition, "LOCATE_BYTES", 100_000)  # the table is "too large" (1.1 MB)
    monkeypatch.setattr(partition, "LOCATE_SPAN", 50_000, raising=False)  # checked in ~23 ranges
    assert data.stat().st_size > 10 * partition.LOCATE_BYTES
    code = main(["dem", "--data", str(data), "--cell", "0.05", "--out", str(tmp_path / "dem.tif"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith(f"bezsurf: error: {data}: {expected}"), err
    assert not (tmp_path / "dem.tif").exists()
