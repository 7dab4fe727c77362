"""Reading points from delimited text: CSV, TSV, semicolon- or whitespace-separated tables.

The file is parsed chunk by chunk with :func:`numpy.loadtxt` (numpy's C parser) straight into
one preallocated ``(k, n)`` array, so a large file is held in memory once, as floats; ``n`` is
bounded beforehand by counting newlines, which costs one fast binary pass. A chunk that
numpy cannot parse is re-read line by line in Python, only to say exactly what is wrong: the
line, the column and the cell. Empty cells and the usual missing-value markers (``NA``,
``nan``, ``null``, ...) become NaN, which :func:`engine.io.pointset.finish` then reports
with line numbers (or drops on request).

Detected from the first non-comment line: the delimiter (tab, else ``;``, else ``,``, else
runs of whitespace; ``.tsv`` means tab) and whether it is a header (no cell is a number).
Lines starting with ``#`` are comments.
"""

from __future__ import annotations

import codecs
import csv
import io
import itertools
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from engine.io import columns as column_choice
from engine.io.errors import DataFileError, list_some

#: cells read as NaN (compared lower-case, after stripping quotes and spaces)
MISSING = frozenset({"", "nan", "na", "n/a", "null", "none", "-", "?"})
#: lines per chunk handed to numpy at once
CHUNK_LINES = 1 << 17
_SNIFF_BYTES = 1 << 16
_DECIMAL_COMMA = re.compile(r"^[-+]?\d+(,\d+)+(\.\d*)?$")


@dataclass(frozen=True)
class Layout:
    """What the first lines say about a text table."""

    encoding: str
    delimiter: str | None  # None: runs of whitespace
    header: tuple[str, ...] | None
    ncols: int
    first_data_line: int  # 1-based line number of the first line after the header


@dataclass(frozen=True)
class Table:
    """The chosen columns of a text table: ``values`` (k, n) and where each row came from."""

    values: np.ndarray
    line_of: Callable[[np.ndarray], np.ndarray]  # 0-based row indices -> 1-based line numbers


def read_table(
    path: str | Path,
    columns: column_choice.ColumnSpec = None,
    want: Sequence[str] = ("x", "y", "z"),
    progress: Callable[[int, int], None] | None = None,
) -> Table:
    """Read the ``want`` columns of a text table (see the module docstring for the rules).

    ``progress``, if given, is called as ``progress(bytes_read, file_size)`` after each chunk.
    """
    path = Path(path)
    size = os.path.getsize(path)
    layout, usecols = _layout_and_columns(path, columns, want)
    capacity = _count_lines(path) + 1
    out = np.empty((len(usecols), capacity))
    rows = 0
    bad_lines: dict[int, int] = {}  # row index -> line number, for rows holding NaN/inf
    problems: list[str] = []
    problem_lines: list[int] = []
    done = 0
    for chunk, line_number, block, chunk_problems, chunk_lines in _chunks(path, layout, usecols, want):
        if progress:
            done += sum(map(len, chunk))  # characters, close to bytes for ASCII numbers
            progress(min(done, size), size)
        problems.extend(chunk_problems[: max(0, 5 - len(problems))])
        problem_lines.extend(chunk_lines)
        if not problem_lines:
            count = block.shape[0]
            if rows + count > out.shape[1]:  # only if the line count was off; never expected
                out = np.concatenate([out, np.empty((out.shape[0], rows + count))], axis=1)
            out[:, rows : rows + count] = block.T
            nonfinite = ~np.isfinite(block).all(axis=1)
            if nonfinite.any():
                lines = _data_line_numbers(chunk, line_number)
                for r in np.flatnonzero(nonfinite):
                    bad_lines[rows + int(r)] = int(lines[r])
            rows += count
    if problem_lines:
        raise DataFileError(
            path,
            _describe_problems(problems, problem_lines),
            lines=problem_lines[:5],
        )
    if rows == 0:
        what = "only a header line" if layout.header is not None else "the file is empty"
        raise DataFileError(path, f"no data rows ({what})")

    def line_of(indices: np.ndarray) -> np.ndarray:
        return np.array([bad_lines.get(int(i), -1) for i in indices], dtype=int)

    return Table(values=out[:, :rows], line_of=line_of)


def first_problem(path: str | Path, columns: column_choice.ColumnSpec = None, want: Sequence[str] = ("x", "y", "z"),
                  drop_nan: bool = False, start: tuple[int, int] | None = None) -> DataFileError | None:
    """What :func:`read_table` (and :func:`engine.load`) would say is wrong with a text table, found
    by streaming it one chunk at a time (for tables too large to read whole: ``bezsurf dem``):
    the bad lines of the first chunk that has any, else, unless ``drop_nan``, the first lines
    with NaN or infinite values; ``None`` when there is nothing to say.

    It stops at the first chunk with something wrong, so the lines it names are the first ones
    and a count is of the lines read so far (the message then says up to which line).
    ``start`` = ``(offset, line)``: begin at byte ``offset`` (past the header, at the start of a
    line), which is line number ``line`` (``bezsurf dem`` finds there the range of a large table
    that holds its first problem).
    """
    from engine.io.pointset import nonfinite_message

    path = Path(path)
    layout, usecols = _layout_and_columns(path, columns, want)
    chunks = _chunks(path, layout, usecols, want, start)
    for chunk, line_number, block, problems, lines in chunks:
        nonfinite: list[int] = []
        if not lines and not drop_nan:
            nonfinite = list(_data_line_numbers(chunk, line_number)[~np.isfinite(block).all(axis=1)])
        if not lines and not nonfinite:
            continue
        last = next(chunks, None) is None
        more = "" if last else f" (counted up to line {line_number + len(chunk) - 1}; the rest was not read)"
        if lines:
            return DataFileError(path, _describe_problems(problems[:5], lines) + more, lines=lines[:5])
        return DataFileError(path, nonfinite_message(len(nonfinite), nonfinite[:5], "line") + more, lines=nonfinite[:5])
    return None


def _layout_and_columns(path: Path, columns: column_choice.ColumnSpec, want: Sequence[str]):
    """The table's :class:`Layout` and the indices of the ``want`` columns."""
    layout = sniff(path)
    header_line = layout.first_data_line - 1 if layout.header is not None else layout.first_data_line
    return layout, column_choice.resolve(path, columns, layout.header, layout.ncols, want, line=header_line)


def _chunks(path: Path, layout: Layout, usecols: tuple[int, ...], want: Sequence[str],
            start: tuple[int, int] | None = None):
    """The data lines, ``CHUNK_LINES`` at a time: ``(chunk, its first line number, values,
    problems, problem line numbers)``, the values parsed by numpy, or line by line where numpy
    refused (the problems then say what is wrong, and those lines are not among the values).
    ``start``: ``(byte offset, its line number)`` to begin at, past the header."""
    # A byte that is not UTF-8 past the sniffed start (a damaged or mixed file) becomes U+FFFD:
    # in a number it is that line's parse error, in a comment nothing, never a bare
    # UnicodeDecodeError from the middle of the read
    with open(path, "rb") as raw, io.TextIOWrapper(raw, encoding=layout.encoding, errors="replace", newline=None) as handle:
        if start is not None and start[0] > 0:
            raw.seek(start[0])  # before any read, so the text layer starts there
            line_number = start[1]
        else:
            for _ in range(layout.first_data_line - 1):
                handle.readline()
            line_number = layout.first_data_line
        while chunk := list(itertools.islice(handle, CHUNK_LINES)):
            block = None if _has_wide_rows(chunk, layout) else _parse_fast(chunk, layout.delimiter, usecols)
            problems: list[str] = []
            lines: list[int] = []
            if block is None:
                block, problems, lines = _parse_slow(chunk, line_number, layout, usecols, want)
            yield chunk, line_number, block, problems, lines
            line_number += len(chunk)


def sniff(path: Path) -> Layout:
    """Encoding, delimiter, header and column count from the start of the file."""
    with open(path, "rb") as handle:
        head = handle.read(_SNIFF_BYTES)
    if not head.strip():
        raise DataFileError(path, "no data rows (the file is empty)")
    # UTF-16/32 text (Excel's "Unicode Text") is all NUL bytes to the binary check: its mark says what it is
    encoding = next((name for mark, name in _WIDE_MARKS if head.startswith(mark)), None)
    if encoding is None:
        _refuse_binary(path, head)
        encoding = "utf-8-sig"
        try:
            codecs.getincrementaldecoder("utf-8")().decode(head, final=False)
        except UnicodeDecodeError:
            encoding = "latin-1"  # numbers are ASCII; only header names could be affected
    with open(path, encoding=encoding, errors="replace", newline=None) as handle:  # as read_table
        for number, line in enumerate(handle, start=1):
            content = _content(line)
            if content:
                break
        else:
            raise DataFileError(path, "no data rows (only blank or comment lines)")
    delimiter = _delimiter(path, content)
    cells = _cells(content, delimiter)  # '"Station, ID",x,y,z' has four names, not five
    is_header = not any(_is_number(cell) for cell in cells) and not all(
        _clean(cell).lower() in MISSING for cell in cells
    )
    header = tuple(_clean(cell) for cell in cells) if is_header else None
    return Layout(
        encoding=encoding,
        delimiter=delimiter,
        header=header,
        ncols=len(cells),
        first_data_line=number + 1 if is_header else number,
    )


#: byte-order marks of UTF-32 and UTF-16 text (UTF-32's first: it begins like UTF-16's) and the
#: codec that reads it (which consumes the mark)
_WIDE_MARKS = ((codecs.BOM_UTF32_LE, "utf-32"), (codecs.BOM_UTF32_BE, "utf-32"),
               (codecs.BOM_UTF16_LE, "utf-16"), (codecs.BOM_UTF16_BE, "utf-16"))


#: the first bytes of compressed files and archives, and what to say of each
_PACKED = ((b"\x1f\x8b", "gzip-compressed", "gunzip -k"), (b"BZh", "bzip2-compressed", "bunzip2 -k"),
           (b"\xfd7zXZ\x00", "xz-compressed", "unxz -k"), (b"\x28\xb5\x2f\xfd", "zstd-compressed", "unzstd"),
           (b"PK\x03\x04", "a ZIP archive", "unzip"))


def _refuse_binary(path: Path, head: bytes) -> None:
    for magic, what, command in _PACKED:
        # 'BZh' could begin a header cell: bzip2's fourth byte is its block size, '1'-'9', then a magic
        if head.startswith(magic) and (magic != b"BZh" or head[3:4].isdigit() and head[4:10] == b"1AY&SY"):
            hint = "; if it is NumPy's .npz, give it that suffix" if magic == b"PK\x03\x04" else ""
            raise DataFileError(path, f"is {what}, not delimited text: decompress it first ({command} "
                                f"{path.name}) and give the file it makes{hint}", [1])
    controls = [c for c in range(32) if c not in (9, 10, 12, 13)]
    control = sum(head.count(bytes([c])) for c in controls)
    if b"\x00" in head or control > len(head) // 100:
        first = min(p for p in (head.find(bytes([c])) for c in controls) if p >= 0)
        line = head[:first].count(b"\n") + 1
        raise DataFileError(
            path,
            f"this is a binary file, not delimited text (a NUL or control byte on line {line}); "
            "text tables must be CSV, TSV or whitespace-separated. If it is a .npy, .npz, .ply, "
            ".las or .laz file, give it that suffix",
            [line],
        )


def _delimiter(path: Path, line: str) -> str | None:
    if path.suffix.lower() in (".tsv", ".tab"):
        return "\t"
    for candidate in ("\t", ";", ","):  # "1,5;2,0" is semicolon-separated
        if candidate in line:
            return candidate
    return None


def _split(line: str, delimiter: str | None) -> list[str]:
    return line.split(delimiter) if delimiter is not None else line.split()


def _clean(cell: str) -> str:
    return cell.strip().strip("\"'").strip()


def _is_number(cell: str) -> bool:
    try:
        _number(_clean(cell))
    except ValueError:
        return False
    return True


def _number(cell: str) -> float:
    """``float(cell)`` as numpy's parser reads numbers: Python's own ``float`` also takes
    ``1_5`` (as 15), which numpy refuses; a line read line by line must read as numpy would."""
    if "_" in cell:
        raise ValueError(cell)
    return float(cell)


def _wider_than_header(cells: list[str], layout: Layout) -> bool:
    """A row with more cells than its header: a value split in two ("1,000.5", an unquoted comma
    in a cell) would shift the cells after it into the wrong columns. Empty cells past the
    header's width (a trailing delimiter, "1,2,3,") are harmless."""
    return layout.header is not None and len(cells) > layout.ncols and any(c.strip() for c in cells[layout.ncols:])


def _has_wide_rows(chunk: list[str], layout: Layout) -> bool:
    """Whether any line of ``chunk`` is :func:`_wider_than_header`: numpy, given ``usecols``,
    ignores cells beyond them. One count over the chunk settles the common case (every line
    has exactly the header's delimiters); otherwise the lines are split one by one."""
    if layout.header is None:
        return False  # a headerless x y z [more...] table may carry any further columns
    if layout.delimiter is not None and "".join(chunk).count(layout.delimiter) == (layout.ncols - 1) * len(chunk):
        return False
    for line in chunk:
        content = _content(line)
        if content and _wider_than_header(_cells(content, layout.delimiter), layout):
            return True
    return False


def _content(line: str) -> str:
    """A line without its comment (``#`` and what follows, outside quotes: numpy's parser keeps
    ``"site #3"`` a cell), stripped."""
    if "#" not in line:
        return line.strip()
    if '"' not in line:
        return line.split("#", 1)[0].strip()
    inside = False
    for index, char in enumerate(line):
        if char == '"':
            inside = not inside
        elif char == "#" and not inside:
            return line[:index].strip()
    return line.strip()


def _cells(content: str, delimiter: str | None) -> list[str]:
    """The cells of a line, a delimiter inside quotes ("a,b") not splitting (as numpy's parser)."""
    if delimiter is not None and '"' in content:
        return next(csv.reader([content], delimiter=delimiter))
    return _split(content, delimiter)


def _parse_fast(chunk: list[str], delimiter: str | None, usecols: tuple[int, ...]) -> np.ndarray | None:
    """numpy's C parser on a chunk of lines: (m, k) floats, or None if any line is not clean."""
    try:
        return np.loadtxt(
            chunk, delimiter=delimiter, usecols=usecols, comments="#", quotechar='"', ndmin=2, dtype=float
        ).reshape(-1, len(usecols))
    except ValueError:
        return None


def _parse_slow(
    chunk: list[str], first_line: int, layout: Layout, usecols: tuple[int, ...], want: Sequence[str]
) -> tuple[np.ndarray, list[str], list[int]]:
    """Parse a chunk numpy refused, line by line: the values and a description of each bad line."""
    values: list[list[float]] = []
    problems: list[str] = []
    lines: list[int] = []
    need = max(usecols) + 1
    names = layout.header
    for offset, line in enumerate(chunk):
        content = _content(line)
        if not content:
            continue
        number = first_line + offset
        cells = _cells(content, layout.delimiter)  # as numpy's parser: '"3,5",0,0,1' is four cells
        if len(cells) < need:
            lines.append(number)
            # a quote left open swallows the rest of the line into one cell: say so, not just the count
            unclosed = " (a quote (\") is not closed)" if content.count('"') % 2 else ""
            problems.append(f"line {number}: {len(cells)} column(s), need at least {need}{unclosed}")
            continue
        if _wider_than_header(cells, layout):
            lines.append(number)
            problems.append(f"line {number}: {len(cells)} cells, but the header has {layout.ncols} columns "
                            "(a thousands separator, or an unquoted comma in a cell?)")
            continue
        row = []
        for k, index in enumerate(usecols):
            cell = _clean(cells[index])
            if cell.lower() in MISSING:
                row.append(np.nan)
                continue
            try:
                row.append(_number(cell))
            except ValueError:
                label = names[index] if names is not None else want[k]
                lines.append(number)
                hint = (" (decimal commas are not supported: use a point; nor are thousands separators)"
                        if _DECIMAL_COMMA.match(cell) else "")
                problems.append(f"line {number}, column {index + 1} ({label}): {cell[:40]!r} is not a number{hint}")
                break
        else:
            values.append(row)
    block = np.array(values, dtype=float).reshape(-1, len(usecols))
    return block, problems, lines


def _describe_problems(problems: list[str], lines: list[int]) -> str:
    unique = sorted(set(lines))
    if len(unique) == 1:
        return problems[0]
    return (
        f"{len(unique)} bad lines (lines {list_some(unique)}); first: {problems[0]}"
        + ("".join(f"; {p}" for p in problems[1:3]))
    )


def _data_line_numbers(chunk: list[str], first_line: int) -> np.ndarray:
    """1-based line numbers of the lines in ``chunk`` that hold data (not blank, not comment)."""
    return np.array(
        [first_line + i for i, line in enumerate(chunk) if _content(line)], dtype=int
    )


def _count_lines(path: Path) -> int:
    """Upper bound on the number of lines: newlines (LF, or CR for old Mac files)."""
    newlines = returns = 0
    with open(path, "rb") as handle:
        while block := handle.read(1 << 24):
            newlines += block.count(b"\n")
            returns += block.count(b"\r")
    return max(newlines, returns)
