"""engine.load on delimited text: layouts, column choice, and every bad file reported precisely."""

from __future__ import annotations

import numpy as np
import pytest

import engine
from engine.io import DataFileError, load, load_xy
from engine.io import text as text_reader


@pytest.fixture
def points():
    rng = np.random.default_rng(5)
    return rng.random((40, 3))


def write(path, content: str, encoding="utf-8"):
    path.write_text(content, encoding=encoding)
    return path


@pytest.mark.parametrize(
    ("name", "delimiter", "header"),
    [
        ("a.csv", ",", "x,y,z"),
        ("a.tsv", "\t", "x\ty\tz"),
        ("a.txt", " ", "x y z"),
        ("a.xyz", " ", None),
        ("a.dat", ";", "x;y;z"),
        ("a.csv", ",", None),
    ],
)
def test_text_round_trip_recovers_the_values_exactly(tmp_path, points, name, delimiter, header):
    path = tmp_path / name
    np.savetxt(path, points, delimiter=delimiter, header=header or "", comments="", fmt="%.17g")
    data = load(path)
    assert data.n == len(points)
    np.testing.assert_array_equal(np.column_stack([data.x, data.y, data.z]), points)
    assert data.source == str(path)


def test_engine_exports_load_and_pointset(tmp_path):
    path = write(tmp_path / "p.csv", "x,y,z\n0,0,1\n1,0,2\n0,1,3\n")
    data = engine.load(path)
    assert isinstance(data, engine.PointSet)
    assert data.z.tolist() == [1.0, 2.0, 3.0]


def test_columns_by_name_are_case_insensitive_and_reorderable(tmp_path):
    path = write(tmp_path / "s.csv", "id,East,North,Height\n1,10,20,5\n2,11,21,6\n3,12,23,7\n")
    data = load(path, columns="east,north,height")
    assert data.x.tolist() == [10, 11, 12] and data.y.tolist() == [20, 21, 23] and data.z.tolist() == [5, 6, 7]
    swapped = load(path, columns=["North", "East", 3])
    assert swapped.x.tolist() == [20, 21, 23] and swapped.z.tolist() == [5, 6, 7]


def test_header_names_x_y_z_are_found_among_other_columns(tmp_path):
    path = write(tmp_path / "s.csv", '"id","z","x","y"\n1,5,10,20\n2,6,11,21\n3,7,12,22\n')
    data = load(path)
    assert data.x.tolist() == [10, 11, 12] and data.z.tolist() == [5, 6, 7]


def test_columns_by_index_without_header(tmp_path):
    path = write(tmp_path / "s.txt", "1 10 20 5\n2 11 21 6\n3 12 23 7\n")
    assert load(path).x.tolist() == [1, 2, 3]  # no header: the first three columns
    data = load(path, columns="1,2,3")
    assert data.x.tolist() == [10, 11, 12] and data.z.tolist() == [5, 6, 7]


def test_comments_blank_lines_crlf_and_quotes_are_handled(tmp_path):
    path = tmp_path / "c.csv"
    path.write_bytes(b'# scan 7\r\nx,y,z\r\n\r\n"0",0,1\r\n# note\r\n1,0,2 # inline\r\n  \r\n0,1,3\r\n')
    data = load(path)
    assert data.z.tolist() == [1, 2, 3]


def test_latin1_header_is_read(tmp_path):
    path = write(tmp_path / "l.csv", "x,y,Höhe\n0,0,1\n1,0,2\n0,1,3\n", encoding="latin-1")
    assert load(path).z.tolist() == [1, 2, 3]


def test_a_byte_that_is_not_utf8_past_the_start_is_its_lines_error_or_harmless_in_a_comment(tmp_path):
    # found by the fuzz profile: a garbled last byte raised a bare UnicodeDecodeError
    head = "x\ty\tz\n" + "".join(f"{i}\t{i % 7}\t{i * 0.5}\n" for i in range(20000))  # past the sniffed start
    assert len(head) > text_reader._SNIFF_BYTES
    damaged = tmp_path / "damaged.tsv"
    damaged.write_bytes(head.encode() + b"0.5\t0.25\t-1.HH43w\xdd")
    with pytest.raises(DataFileError) as info:
        load(damaged)
    assert str(info.value).startswith(str(damaged)) and info.value.lines == (20002,)
    short = tmp_path / "short.tsv"  # the bad byte inside the sniffed start, at the very end
    short.write_bytes(b"x\ty\tz\n0\t0\t1\n1\t0\t2\n0\t1\t3\n0.5\t0.25\t-1.HH43w\xdd")
    with pytest.raises(DataFileError) as info:
        load(short)
    assert info.value.lines == (5,)
    commented = tmp_path / "commented.tsv"
    commented.write_bytes(head.encode() + b"# r\xe9sum\xe9 of the survey\n1\t1\t9\n")
    assert load(commented).z[-1] == 9


def test_five_percent_bad_rows_are_all_counted_with_line_numbers(tmp_path, points):
    rng = np.random.default_rng(0)
    rows = rng.random((1000, 3))
    lines = ["x,y,z"] + [f"{a},{b},{c}" for a, b, c in rows]
    bad = np.sort(rng.choice(1000, size=50, replace=False))
    for row in bad:
        lines[row + 1] = f"{rows[row, 0]},oops,{rows[row, 2]}"
    path = write(tmp_path / "bad.csv", "\n".join(lines) + "\n")
    with pytest.raises(DataFileError) as info:
        load(path)
    message = str(info.value)
    expected_lines = bad + 2  # header is line 1, data row 0 is line 2
    assert str(path) in message
    assert "50 bad lines" in message
    assert f"lines {', '.join(map(str, expected_lines[:5]))} and 45 more" in message
    assert f"line {expected_lines[0]}, column 2 (y): 'oops' is not a number" in message
    assert info.value.lines == tuple(expected_lines[:5])


def test_bad_rows_are_located_across_chunk_boundaries(tmp_path, monkeypatch):
    monkeypatch.setattr(text_reader, "CHUNK_LINES", 7)
    lines = ["x y z"] + [f"{i} {i % 5} {i * 0.5}" for i in range(60)]
    lines[33] = "32 2 abc"  # line 34
    lines[50] = "49 4 nan"  # line 51: NaN, reported only if nothing worse
    path = write(tmp_path / "c.txt", "\n".join(lines) + "\n")
    with pytest.raises(DataFileError, match=r"line 34, column 3 \(z\): 'abc' is not a number"):
        load(path)
    lines[33] = "32 2 16"
    write(path, "\n".join(lines) + "\n")
    with pytest.raises(DataFileError, match=r"1 line with NaN.*\(line 51\)") as info:
        load(path)
    assert info.value.lines == (51,)
    data = load(path, drop_nan=True)
    assert data.n == 59 and data.dropped == 1
    np.testing.assert_array_equal(data.x, [i for i in range(60) if i != 49])


def test_nan_and_empty_cells_are_errors_naming_lines_unless_dropped(tmp_path):
    path = write(tmp_path / "n.csv", "x,y,z\n0,0,1\n1,0,\n\n0,1,NA\n1,1,4\n2,2,inf\n3,3,nan\n5,0,1\n")
    with pytest.raises(DataFileError) as info:
        load(path)
    message = str(info.value)
    assert "4 lines with NaN, missing or infinite values (lines 3, 5, 7, 8)" in message
    assert "--drop-nan" in message
    data = load(path, drop_nan=True)
    assert data.x.tolist() == [0, 1, 5] and data.z.tolist() == [1, 4, 1]
    assert data.dropped == 4


def test_a_file_with_only_nan_rows_has_no_points_even_with_drop_nan(tmp_path):
    path = write(tmp_path / "n.csv", "x,y,z\n1,2,\n,,\n")
    with pytest.raises(DataFileError, match="no points to read"):
        load(path, drop_nan=True)


@pytest.mark.parametrize(
    ("content", "problem"),
    [
        ("", "no data rows (the file is empty)"),
        ("\n\n   \n", "no data rows (the file is empty)"),
        ("# only a comment\n\n", "no data rows (only blank or comment lines)"),
        ("x,y,z\n", "no data rows (only a header line)"),
    ],
)
def test_empty_files_say_so(tmp_path, content, problem):
    path = write(tmp_path / "e.csv", content)
    with pytest.raises(DataFileError) as info:
        load(path)
    assert str(info.value) == f"{path}: {problem}"


@pytest.mark.parametrize("pack, what, command", [
    ("gzip", "gzip-compressed", "gunzip -k"), ("bz2", "bzip2-compressed", "bunzip2 -k"),
    ("lzma", "xz-compressed", "unxz -k"), ("zipfile", "a ZIP archive", "unzip")])
def test_a_compressed_table_says_to_decompress_it(tmp_path, pack, what, command):
    # it was "this is a binary file ... If it is a .npy, .npz, .ply, .las or .laz file, give it that suffix"
    import importlib

    text = b"x,y,z\n0,0,1\n1,0,2\n0,1,3\n"
    path = tmp_path / "scan.csv.packed"
    if pack == "zipfile":
        import zipfile

        with zipfile.ZipFile(path, "w") as archive:
            archive.writestr("scan.csv", text)
    else:
        path.write_bytes(importlib.import_module(pack).compress(text))
    with pytest.raises(DataFileError) as info:
        load(path)
    assert str(info.value).startswith(f"{path}: is {what}, not delimited text: decompress it first "
                                      f"({command} scan.csv.packed)")


def test_a_header_starting_with_bzh_is_a_header(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("BZh,y,z\n0,0,1\n1,0,2\n0,1,3\n")
    assert list(load(path, columns="BZh,y,z").z) == [1, 2, 3]


def test_binary_file_passed_as_csv_is_refused_clearly(tmp_path, points):
    npy = tmp_path / "points.npy"
    np.save(npy, points)
    disguised = tmp_path / "points.csv"
    disguised.write_bytes(npy.read_bytes())
    with pytest.raises(DataFileError, match="binary file, not delimited text"):
        load(disguised)
    noise = tmp_path / "noise.csv"
    noise.write_bytes(np.random.default_rng(1).integers(1, 256, 4000, dtype=np.uint8).tobytes())
    with pytest.raises(DataFileError, match="binary file"):
        load(noise)


def test_missing_column_names_the_column_and_lists_the_available_ones(tmp_path):
    path = write(tmp_path / "m.csv", "x,y,height\n0,0,1\n1,0,2\n0,1,3\n")
    with pytest.raises(DataFileError, match=r"no column named 'z' \(columns: x, y, height\)"):
        load(path, columns="x,y,z")
    with pytest.raises(DataFileError, match=r"no column 5 \(columns are 0-based; the file has 3"):
        load(path, columns="0,1,5")
    headerless = write(tmp_path / "h.csv", "0,0,1\n1,0,2\n")
    with pytest.raises(DataFileError, match="no header, choose columns by 0-based index"):
        load(headerless, columns="x,y,z")


def test_too_few_columns_and_ambiguous_headers_are_errors(tmp_path):
    two = write(tmp_path / "two.csv", "0,0\n1,0\n")
    with pytest.raises(DataFileError, match=r"2 column\(s\), need 3"):
        load(two)
    wide = write(tmp_path / "wide.csv", "a,b,c,d\n0,0,1,2\n")
    with pytest.raises(DataFileError, match=r"choose them with --columns \(columns=\), e.g. --columns a,b,c"):
        load(wide)
    short = write(tmp_path / "short.csv", "x,y,z\n0,0,1\n1,0\n0,1,3\n")
    with pytest.raises(DataFileError, match=r"line 3: 2 column\(s\), need at least 3"):
        load(short)


def test_bad_columns_option_is_a_value_error():
    from engine.io.columns import parse_spec

    with pytest.raises(ValueError, match="needs 3 columns"):
        parse_spec("x,y", 3)
    with pytest.raises(ValueError, match="cannot be negative"):
        parse_spec("0,1,-1", 3)


def test_missing_file_is_an_os_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such file"):
        load(tmp_path / "nope.csv")


def test_progress_is_reported_in_bytes_and_does_not_change_the_result(tmp_path, points, capsys, monkeypatch):
    import engine.io.text as text

    monkeypatch.setattr(text, "CHUNK_LINES", 7)  # several chunks
    path = tmp_path / "p.csv"
    np.savetxt(path, points, delimiter=",", fmt="%.17g")
    calls = []
    shown = load(path, progress=lambda done, total: calls.append((done, total)))
    hidden = load(path)
    np.testing.assert_array_equal(shown.z, hidden.z)
    size = path.stat().st_size
    assert len(calls) == -(-len(points) // 7) and calls[-1] == (size, size)
    assert all(a[0] < b[0] for a, b in zip(calls, calls[1:]))
    assert capsys.readouterr() == ("", "")  # the engine draws nothing


def test_columns_are_contiguous_read_only_float_arrays(tmp_path, points):
    path = tmp_path / "p.csv"
    np.savetxt(path, points, delimiter=",")
    data = load(path)
    for column in (data.x, data.y, data.z):
        assert column.dtype == np.float64 and column.flags.c_contiguous and not column.flags.writeable


def test_load_xy_reads_query_points(tmp_path):
    path = write(tmp_path / "q.csv", "x,y\n0.5,0.25\n0.1,0.9\n")
    qx, qy = load_xy(path)
    assert qx.tolist() == [0.5, 0.1] and qy.tolist() == [0.25, 0.9]


def test_old_mac_line_endings_are_read(tmp_path):
    path = tmp_path / "mac.csv"
    path.write_bytes(b"x,y,z\r0,0,1\r1,0,2\r0,1,3\r")
    assert load(path).z.tolist() == [1, 2, 3]


def test_decimal_commas_get_a_hint(tmp_path):
    path = write(tmp_path / "eu.csv", "x;y;z\n0,5;1,0;2,25\n")
    with pytest.raises(DataFileError, match=r"'0,5' is not a number \(decimal commas are not supported"):
        load(path)


def test_a_column_chosen_twice_is_refused_naming_it(tmp_path):
    # --columns x,x,z said "all 50 sites are collinear" (x against itself), and --at-columns 0,0
    # evaluated on the diagonal without a word
    path = write(tmp_path / "d.csv", "x,y,z\n0,0,1\n1,0,2\n0,1,3\n")
    with pytest.raises(DataFileError, match=r"d\.csv: --columns \(columns=\) chooses column 'x' \(0\) for both x and y"):
        load(path, columns="x,X,z")
    with pytest.raises(DataFileError, match=r"--at-columns \(columns=\) chooses column 'x' \(0\) for both x and y"):
        load_xy(path, columns="0,0")


def test_a_header_naming_the_wanted_column_twice_is_ambiguous_not_the_first(tmp_path):
    # two columns named z (two sensors): the first was taken without a word
    path = write(tmp_path / "zz.csv", "x,y,z,z\n0,0,1,5\n1,0,2,6\n0,1,3,7\n")
    with pytest.raises(DataFileError, match=r"zz\.csv: 2 columns are named 'z' \(2, 3\); choose one by 0-based index "
                       r"with --columns \(columns=\)"):
        load(path)
    assert load(path, columns="0,1,3").z.tolist() == [5, 6, 7]


def test_a_row_wider_than_the_header_is_an_error_not_a_shifted_row(tmp_path):
    # "1,000.5,2,3" (a thousands separator) under the header x,y,z was read as x=1, y=0.5, z=2
    path = write(tmp_path / "t.csv", "x,y,z\n0,0,1\n1,000.5,2,3\n0,1,3\n1,1,4\n")
    with pytest.raises(DataFileError, match=r"t\.csv: line 3: 4 cells, but the header has 3 columns "
                       r"\(a thousands separator, or an unquoted comma in a cell\?\)"):
        load(path)
    spaced = write(tmp_path / "s.txt", "x y z\n0 0 1\n1 0 2 7\n0 1 3\n")
    with pytest.raises(DataFileError, match=r"line 3: 4 cells, but the header has 3 columns"):
        load(spaced)


def test_trailing_empty_cells_and_rows_under_a_wide_header_are_read(tmp_path):
    trailing = write(tmp_path / "t.csv", "x,y,z\n0,0,1,\n1,0,2,\n0,1,3,\n")
    assert load(trailing).z.tolist() == [1, 2, 3]
    commented = write(tmp_path / "c.csv", "x,y,z\n0,0,1 # a, b, c\n\n1,0,2\n0,1,3\n")
    assert load(commented).z.tolist() == [1, 2, 3]
    quoted = write(tmp_path / "q.csv", 'x,y,site,z\n0,0,"Oslo, N",1\n1,0,"Bergen, W",2\n0,1,x,3\n')
    assert load(quoted, columns="x,y,z").z.tolist() == [1, 2, 3]


@pytest.mark.parametrize("encoding", ["utf-16", "utf-16-be", "utf-32"])
def test_unicode_text_with_a_byte_order_mark_is_read(tmp_path, encoding):
    # Excel's "Unicode Text" export (UTF-16 with a byte-order mark, tabs, CRLF) was refused as
    # "a binary file ... If it is a .npy, .npz, .ply, .las or .laz file, give it that suffix"
    text = "x\ty\tz\r\n0\t0\t1\r\n1\t0\t2\r\n0\t1\t3\r\n"
    data = text.encode(encoding)
    if encoding == "utf-16-be":
        data = "\ufeff".encode(encoding) + data  # the codec adds no mark of its own
    path = tmp_path / "excel.txt"
    path.write_bytes(data)
    assert load(path).z.tolist() == [1, 2, 3]


@pytest.mark.parametrize("columns", [np.array([0, 1, 2]), (np.int32(0), np.int64(1), 2), ["x", np.uint8(1), "z"]])
def test_columns_may_be_numpy_integers(tmp_path, columns):
    # columns=np.array([0, 1, 2]) ended in "AttributeError: 'numpy.int64' object has no attribute 'strip'"
    path = write(tmp_path / "t.csv", "x,y,z\n0,0,1\n1,0,2\n0,1,3\n")
    assert load(path, columns=columns).z.tolist() == [1, 2, 3]


@pytest.mark.parametrize("columns", [[0, 1, True], [0, 1, 2.0], [0, 1, None]])
def test_columns_that_are_neither_names_nor_indices_are_a_value_error(tmp_path, columns):
    path = write(tmp_path / "t.csv", "x,y,z\n0,0,1\n1,0,2\n0,1,3\n")
    with pytest.raises(ValueError, match=r"--columns \(columns=\) takes header names \(str\) or 0-based indices \(int\), got"):
        load(path, columns=columns)
