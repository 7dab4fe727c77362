"""Quoted cells holding the delimiter ("Oslo, N", "1,000") are one cell wherever a text table
is read: in the header line, in numpy's fast path and in the line-by-line path a chunk falls
back to. Split naively, every cell after one shifted into the next column, silently."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.io import DataFileError, load


def test_a_quoted_header_name_with_a_comma_does_not_shift_the_columns(tmp_path):
    # the header '"Station, ID",x,y,z,intensity' was split into six names: x was read from
    # the y column, y from z and z from intensity, without a word
    path = tmp_path / "s.csv"
    path.write_text('"Station, ID",x,y,z,intensity\nA,0,0,0,9\nB,1,0,1,9\nC,0,1,1,9\nD,1,1,2,9\n')
    data = load(path)
    assert data.x.tolist() == [0, 1, 0, 1]
    assert data.y.tolist() == [0, 0, 1, 1]
    assert data.z.tolist() == [0, 1, 1, 2]


def test_a_quoted_cell_with_a_comma_in_a_chunk_read_line_by_line_is_one_cell(tmp_path):
    # one missing value sends the whole chunk to the line-by-line parser, which split
    # '"3,5",0,0,1' into four cells: x = 5, y = 0, z = 0 instead of x = 0, y = 0, z = 1
    path = tmp_path / "plots.csv"
    path.write_text('plot,x,y,z\n"3,5",0,0,1\n"4,1",1,0,2\n"4,2",0,1,3\nlast,1,1,NA\n')
    data = load(path, drop_nan=True)
    assert data.x.tolist() == [0, 1, 0]
    assert data.y.tolist() == [0, 0, 1]
    assert data.z.tolist() == [1, 2, 3]
    assert data.dropped == 1


def test_a_quoted_number_with_a_thousands_separator_is_an_error_not_two_numbers(tmp_path):
    # '"1,000",2,3' under x,y,z was read as x = 1, y = 0, z = 2
    path = tmp_path / "t.csv"
    path.write_text('x,y,z\n"1,000",2,3\n4,5,6\n7,8,10\n')
    with pytest.raises(DataFileError, match=r"t\.csv: line 2, column 1 \(x\): '1,000' is not a number "
                       r"\(decimal commas are not supported: use a point; nor are thousands separators\)"):
        load(path)
    headerless = tmp_path / "h.csv"
    headerless.write_text('1,2,3\n"4,5",6,7\n8,9,10\n')
    with pytest.raises(DataFileError, match=r"h\.csv: line 2, column 1 \(x\): '4,5' is not a number"):
        load(headerless)


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
label = st.text(st.sampled_from('ab ,;"\'1.5-#'), max_size=8)


@settings(max_examples=60, deadline=None)
@given(rows=st.lists(st.tuples(finite, finite, finite, label, label), min_size=1, max_size=12),
       order=st.permutations(["x", "y", "z", "name", "note"]),
       missing=st.booleans(), quote_text=st.booleans())
def test_a_table_written_by_pythons_csv_module_reads_back_exactly(tmp_path_factory, rows, order, missing, quote_text):
    """Any table csv.writer writes (text columns with commas, quotes and '#', in any place)
    reads back to exactly the values written, whichever path parsed it (a missing z forces the
    line-by-line one). An unquoted '#' starts a comment (docs/data.md), so with the minimal
    quoting text cells keep to the other characters."""
    if not quote_text:
        rows = [(x, y, z, name.replace("#", ""), note.replace("#", "")) for x, y, z, name, note in rows]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n", quoting=csv.QUOTE_NONNUMERIC if quote_text else csv.QUOTE_MINIMAL)
    writer.writerow(order)
    for x, y, z, name, note in rows:
        cell = {"x": x, "y": y, "z": z, "name": name, "note": note}  # csv writes a float as its repr
        writer.writerow([cell[c] for c in order])
    if missing:
        writer.writerow(["NA" if c == "z" else 0.0 if c in "xy" else "?" for c in order])
    path = tmp_path_factory.mktemp("csv") / "t.csv"
    path.write_text(buffer.getvalue())
    data = load(path, drop_nan=missing)
    expected = np.array([r[:3] for r in rows])
    np.testing.assert_array_equal(np.column_stack([data.x, data.y, data.z]), expected)


def test_a_cell_numpy_refuses_is_refused_line_by_line_too(tmp_path):
    # Python's float reads "1_5" as 15: a chunk read line by line (one NA in it) took the
    # cell "1_5", an id say, for the number 15, where numpy's parser refuses it
    path = tmp_path / "u.csv"
    path.write_text("x,y,z\n0,0,1_5\n1,0,2\n0,1,NA\n")
    with pytest.raises(DataFileError, match=r"u\.csv: line 2, column 3 \(z\): '1_5' is not a number"):
        load(path, drop_nan=True)


def test_a_hash_inside_a_quoted_cell_is_not_a_comment_line_by_line_either(tmp_path):
    # numpy's parser read '"site #3",0,0,1'; the line-by-line one (a chunk with one NA) cut the
    # line at '#' and said "1 column(s), need at least 4"; the header "point #" was cut too
    path = tmp_path / "h.csv"
    path.write_text('"point #",x,y,z\n"site #3",0,0,1\n"b",1,0,2 # a comment\n"c",0,1,3\n"d",1,1,NA\n')
    data = load(path, drop_nan=True)
    assert data.x.tolist() == [0, 1, 0] and data.z.tolist() == [1, 2, 3] and data.dropped == 1


def test_a_quote_left_open_is_named_as_the_reason_a_line_is_short(tmp_path):
    """Regression: '"0,0,1' said only "line 2: 1 column(s), need at least 3"."""
    path = tmp_path / "open.csv"
    path.write_text('x,y,z\n"0,0,1\n1,0,2\n0,1,3\n')
    with pytest.raises(DataFileError, match=r'open.csv: line 2: 1 column\(s\), need at least 3 \(a quote \(\"\) is not closed\)'):
        load(path)
