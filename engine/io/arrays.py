"""Reading points from numpy files: ``.npy`` (an (n, 3) or (n, k) array, or a structured array
with fields x, y, z) and ``.npz`` (arrays ``x``, ``y``, ``z``, or a single 2-D array).

Rows are named by their 0-based index in error messages. Object arrays are refused
(``allow_pickle=False``): loading them would run code from the file.
"""

from __future__ import annotations

import struct
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from engine.io import columns as column_choice
from engine.io.errors import DataFileError
from engine.io.npy_headers import HEADER_LOCK, load_npy


def read_npy(path: Path, columns: column_choice.ColumnSpec, want: Sequence[str]) -> list[np.ndarray]:
    """The ``want`` columns of the array in a ``.npy`` file, as 1-D float arrays."""
    array = _opened_npy(path)
    if isinstance(array, np.lib.npyio.NpzFile):  # an archive named .npy: read as what it is
        return _read_open_archive(path, array, columns, want)
    return _columns_of(path, array, columns, want)


def npy_columns(path: Path, columns: column_choice.ColumnSpec, want: Sequence[str]) -> tuple[int, tuple[str | int, ...]]:
    """``(rows, chosen)``: the rows of the array in a ``.npy`` file and the columns ``columns``
    chooses (field names of a structured array, else column indices), from its header alone
    (memory-mapped: no row is read), with every check :func:`read_npy` makes.

    Raises
    ------
    engine.io.DataFileError
        A damaged or cut-short file, an object array, an archive, or columns that are not
        one number per row, as :func:`read_npy` says them.
    """
    array = _opened_npy(path)
    if isinstance(array, np.lib.npyio.NpzFile):  # pragma: no cover - npy_rows counts none in an archive
        array.close()
        raise DataFileError(path, "is a .npz archive named .npy: rename it .npz")
    return len(array), tuple(key for key, _ in _chosen(path, array, columns, want))


def npy_rows(path: Path) -> int:
    """Rows of the array in a ``.npy`` file by its header (memory-mapped, none read); 0 when it
    cannot be read as one (:func:`read_npy` says what is wrong with it)."""
    try:
        array = load_npy(path, "r")
    except Exception:
        return 0
    if not isinstance(array, np.ndarray):  # an archive named .npy
        array.close()
        return 0
    return int(array.shape[0]) if array.ndim else 0


def read_npy_range(path: Path, chosen: Sequence[str | int], start: int, stop: int) -> list[np.ndarray]:
    """Rows ``[start, stop)`` of the array in a ``.npy`` file, the columns ``chosen`` (from
    :func:`npy_columns`) as 1-D float arrays: only those rows are read from the memory map.

    Raises
    ------
    engine.io.DataFileError
        A file no longer readable as it was (damaged, or fewer rows than the range asks for).
    """
    rows = _opened_npy(path)
    if not isinstance(rows, np.ndarray) or rows.ndim == 0 or len(rows) < stop:
        raise DataFileError(path, f"holds fewer than the {stop} rows read from it before; run again once it is complete")
    rows = rows[start:stop]
    return [_as_float(path, _column(rows, key), _label(key)) for key in chosen]


def _opened_npy(path: Path):
    """The array of a ``.npy`` file, memory-mapped (or the archive numpy found in it), refused in
    one line naming the file when it is damaged or holds objects."""
    try:
        array = load_npy(path, "r")
    except MemoryError:
        raise
    except Exception as exc:  # a damaged header: ValueError, SyntaxError from its dict, EOFError...
        problem = _first_line(exc)
        if "allow_pickle" in problem:  # numpy's hint to load it unsafely: never for a data file
            if not _starts_with_npy_magic(path):  # numpy takes any other file for a pickle
                raise DataFileError(path, "not a .npy file: it does not begin with numpy's header") from None
            problem = "holds Python objects, not numbers (refused: loading them could run code)"
        raise DataFileError(path, f"not a readable .npy array ({problem})") from None
    if isinstance(array, np.ndarray) and array.dtype.hasobject:
        raise DataFileError(path, "holds Python objects, not numbers (refused: loading them could run code)")
    return array


def read_npz(path: Path, columns: column_choice.ColumnSpec, want: Sequence[str]) -> list[np.ndarray]:
    """``x``, ``y``, ``z`` arrays of a ``.npz`` archive (names chosen by ``columns``), or the
    columns of its single 2-D array."""
    with HEADER_LOCK:  # np.load parses each member's header as it is read (engine.io.npy_headers)
        return _read_npz_whole(path, columns, want)


def _read_npz_whole(path: Path, columns: column_choice.ColumnSpec, want: Sequence[str]) -> list[np.ndarray]:
    try:
        archive = np.load(path, allow_pickle=False)
    except MemoryError:
        raise
    except Exception as exc:  # BadZipFile, a damaged member header...
        if "allow_pickle" in _first_line(exc):  # numpy takes what is neither zip nor .npy for a pickle
            raise DataFileError(path, "not a .npz archive: it does not begin with a zip file's signature") from None
        raise DataFileError(path, f"not a readable .npz archive ({_first_line(exc)})") from None
    if isinstance(archive, np.ndarray):  # a .npy array named .npz: read as what it is
        if archive.dtype.hasobject:  # pragma: no cover - allow_pickle=False refuses these on load
            raise DataFileError(path, "holds Python objects, not numbers (refused: loading them could run code)")
        return _columns_of(path, archive, columns, want)
    return _read_open_archive(path, archive, columns, want)


def _read_open_archive(path: Path, archive, columns: column_choice.ColumnSpec, want: Sequence[str]) -> list[np.ndarray]:
    """The chosen arrays of an archive numpy opened (and closes here), its lazy errors told."""
    try:
        with archive:
            return _read_archive(path, archive, columns, want)
    except (DataFileError, MemoryError):
        raise
    except Exception as exc:  # zipfile.BadZipFile, zlib.error, EOFError, ValueError...
        # arrays are read lazily: truncation or an object array shows up only now
        problem = _first_line(exc)
        if "allow_pickle" in problem:
            problem = "holds Python objects, not numbers (refused: loading them could run code)"
        raise DataFileError(path, f"not a readable .npz archive ({problem})") from None


def _starts_with_npy_magic(path: Path) -> bool:
    with open(path, "rb") as handle:
        return handle.read(6) == b"\x93NUMPY"


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _read_archive(path: Path, archive, columns: column_choice.ColumnSpec, want: Sequence[str]) -> list[np.ndarray]:
    """The chosen arrays of an open archive (read lazily, so errors surface here)."""
    names = list(archive.files)
    if not names:
        raise DataFileError(path, "no data rows (the archive holds no arrays)")
    spec = column_choice.parse_spec(columns, len(want))
    if spec is None and len(names) == 1:
        return _columns_of(path, archive[names[0]], None, want)
    if spec is not None and len(names) == 1 and all(isinstance(s, int) for s in spec):
        return _columns_of(path, archive[names[0]], columns, want)
    chosen = column_choice.resolve(path, columns, names, len(names), want)
    arrays = []
    for index in chosen:
        a = np.asarray(archive[names[index]])
        if a.ndim != 1:
            raise DataFileError(path, f"array {names[index]!r} has shape {a.shape}, expected 1-D")
        arrays.append(_as_float(path, a, names[index]))
    lengths = {len(a) for a in arrays}
    if len(lengths) > 1:
        detail = ", ".join(f"{names[i]}: {len(a)}" for i, a in zip(chosen, arrays))
        raise DataFileError(path, f"arrays have different lengths ({detail})")
    return arrays


def _columns_of(
    path: Path, array: np.ndarray, columns: column_choice.ColumnSpec, want: Sequence[str]
) -> list[np.ndarray]:
    return [_as_float(path, _column(array, key), label) for key, label in _chosen(path, array, columns, want)]


def _chosen(path: Path, array: np.ndarray, columns: column_choice.ColumnSpec,
            want: Sequence[str]) -> list[tuple[str | int, str]]:
    """``(key, label)`` of each column ``columns`` chooses (a field name, or a column index),
    checked to hold one number per row from the array's shape and dtype alone."""
    if array.dtype.names:
        names = list(array.dtype.names)
        chosen = column_choice.resolve(path, columns, names, len(names), want)
        for i in chosen:
            if array.dtype[names[i]].shape:  # a field with a shape of its own, ("x", "f8", (2,))
                raise DataFileError(path, f"field {names[i]!r} holds arrays of shape "
                                    f"{array.dtype[names[i]].shape}, not one number per point")
        for i in chosen:
            _check_numbers(path, array.dtype[names[i]], names[i])
        return [(names[i], names[i]) for i in chosen]
    if array.ndim != 2:
        raise DataFileError(
            path, f"array has shape {array.shape}; expected (n, {len(want)}) with one point per row"
        )
    rows, width = array.shape
    if columns is None and rows == len(want) and width > rows:
        # np.array([x, y, z]) saved as it is: read by rows it would be 3 points of its first 3 values
        raise DataFileError(
            path, f"array has shape {array.shape}: is it {', '.join(want)} as rows? Points are read one per row, "
            f"shape (n, {len(want)}): save its transpose (array.T), or choose its columns explicitly to read {rows} points")
    chosen = column_choice.resolve(path, columns, None, width, want)
    for i in chosen:
        _check_numbers(path, array.dtype, _label(i))
    return [(i, _label(i)) for i in chosen]


def _column(array: np.ndarray, key: str | int) -> np.ndarray:
    return array[key] if isinstance(key, str) else array[:, key]


def _label(key: str | int) -> str:
    return key if isinstance(key, str) else f"column {key}"


def _check_numbers(path: Path, dtype: np.dtype, label: str) -> None:
    # timedelta64 counts as an integer to numpy: its unit (s? ns?) would be lost as datetime64's is
    if not (np.issubdtype(dtype, np.number) or dtype == bool) or dtype.kind == "m":
        raise DataFileError(path, f"{label} has dtype {dtype}, not numbers")
    if np.issubdtype(dtype, np.complexfloating):
        raise DataFileError(path, f"{label} holds complex numbers")


def _as_float(path: Path, a: np.ndarray, label: str) -> np.ndarray:
    _check_numbers(path, a.dtype, label)
    return np.array(a, dtype=float)  # one copy, out of the memory map, contiguous


# ------------------------------------------------------------------ .npz archives read in ranges
#
# ``np.load`` reads an archive's member whole (it memory-maps none: ``mmap_mode`` is ignored for
# a zip). A member ``np.savez`` writes is stored (``ZIP_STORED``): its bytes, a ``.npy`` file,
# lie contiguous in the archive after the member's local header, so its rows are memory-mapped
# there as a ``.npy`` file's are. A ``np.savez_compressed`` member (``ZIP_DEFLATED``) is streamed
# through :meth:`zipfile.ZipFile.open`: reaching a range's rows decompresses every byte before
# them (a forward seek inflates and drops them), so the k-th range of a member costs k ranges'
# decompression, and one pass over a member of K ranges ~K²/2 (its floats are kept for the second
# pass, :func:`npz_deflated`, so only the first pays).

#: the fixed part of a zip member's local header (then its name and its extra field)
_LOCAL_HEADER = 30


@dataclass(frozen=True)
class _Member:
    """One ``.npy`` member of an archive as its header says: ``data`` is where its array's bytes
    begin, in the archive file (``stored``) or in the member's decompressed stream."""

    name: str
    shape: tuple
    fortran: bool
    dtype: np.dtype
    stored: bool
    data: int


def _npz_open(path: Path) -> zipfile.ZipFile:
    try:
        return zipfile.ZipFile(path)
    except MemoryError:
        raise
    except Exception as exc:  # BadZipFile, a cut-short central directory...
        raise DataFileError(path, f"not a readable .npz archive ({_first_line(exc)})") from None


def _npz_members(path: Path) -> dict[str, _Member] | None:
    """The archive's arrays by name (``x`` for the member ``x.npy``, as ``np.load`` names them),
    from their headers alone, or ``None`` when one cannot be read in ranges (a member that is not
    a stored or deflated ``.npy`` of header version 1.0 or 2.0, encrypted, or damaged): the whole
    archive is then read by :func:`read_npz`, which says what is wrong."""
    try:
        with _npz_open(path) as archive, open(path, "rb") as raw:
            members = {}
            for info in archive.infolist():
                if (not info.filename.endswith(".npy") or info.flag_bits & 0x1
                        or info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED)):
                    return None
                with archive.open(info) as stream:
                    shape, fortran, dtype, header = _npy_header(stream)
                stored = info.compress_type == zipfile.ZIP_STORED
                data = header
                if stored:  # the member's bytes sit in the file after its local header, its name and extra field
                    raw.seek(info.header_offset)
                    local = raw.read(_LOCAL_HEADER)
                    if len(local) < _LOCAL_HEADER or local[:4] != b"PK\x03\x04":
                        return None
                    name_length, extra_length = struct.unpack("<HH", local[26:30])
                    data += info.header_offset + _LOCAL_HEADER + name_length + extra_length
                if dtype.hasobject or header + _nbytes(shape, dtype) > info.file_size:
                    return None  # objects, or fewer bytes than the header's rows: read whole, refused there
                members[info.filename[: -len(".npy")]] = _Member(info.filename, shape, fortran, dtype, stored, data)
            return members or None
    except DataFileError:
        return None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error, struct.error):
        return None


def _nbytes(shape: tuple, dtype: np.dtype) -> int:
    return int(np.prod(shape, dtype=np.int64)) * dtype.itemsize


def _npy_header(stream) -> tuple[tuple, bool, np.dtype, int]:
    """``(shape, fortran_order, dtype, bytes before the data)`` of the ``.npy`` file ``stream``
    begins (versions 1.0 and 2.0; others raise ``ValueError``)."""
    version = np.lib.format.read_magic(stream)
    with HEADER_LOCK:  # the header's dict is parsed by ast.literal_eval (engine.io.npy_headers)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(stream)
        elif version == (2, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(stream)
        else:
            raise ValueError(f"format version {version}")
    return shape, fortran, dtype, stream.tell()


def _stand_in(member: _Member) -> np.ndarray:
    """An array of the member's shape and dtype that holds no rows (what :func:`_chosen` reads)."""
    return np.broadcast_to(np.zeros((), member.dtype), member.shape)


def npz_rows(path: Path) -> int:
    """Rows of a ``.npz`` archive by its members' headers (the longest member's; none read), or 0
    when it cannot be read in ranges (:func:`read_npz` reads it whole and says what is wrong). A
    ``.npy`` file named ``.npz``: its rows (:func:`npy_rows`)."""
    if _starts_with_npy_magic(path):
        return npy_rows(path)
    members = _npz_members(path)
    if not members:
        return 0
    return max((int(m.shape[0]) for m in members.values() if m.shape), default=0)


def npz_deflated(path: Path) -> bool:
    """Whether some member of the archive is compressed (streamed, not memory-mapped: the first
    pass keeps its floats for the second, as a LAZ range's)."""
    members = _npz_members(path) if not _starts_with_npy_magic(path) else None
    return bool(members) and any(not m.stored for m in members.values())


def npz_columns(path: Path, columns: column_choice.ColumnSpec, want: Sequence[str]) -> tuple[int, tuple]:
    """``(rows, chosen)`` of a ``.npz`` archive from its members' headers alone, with every check
    :func:`read_npz` makes, in its words: ``chosen`` holds ``(member, key)`` for each of x, y, z
    (``key`` a field name or column index of a single 2-D or structured member, ``None`` for a
    1-D member).

    Raises
    ------
    engine.io.DataFileError
        A damaged archive, an empty one, or chosen arrays that are not 1-D numbers of one length
        (or columns of a single array that are not one number per row).
    """
    if _starts_with_npy_magic(path):  # a .npy array named .npz: read as what it is
        rows, chosen = npy_columns(path, columns, want)
        return rows, tuple((None, key) for key in chosen)
    members = _npz_members(path)
    if members is None:  # the whole reader's own error (damaged member, objects, ...)
        read_npz(path, columns, want)
        raise DataFileError(path, "not a readable .npz archive (a member cannot be read in ranges)")  # pragma: no cover
    names = list(members)
    spec = column_choice.parse_spec(columns, len(want))
    if len(names) == 1 and (spec is None or all(isinstance(s, int) for s in spec)):
        member = members[names[0]]
        keys = _chosen(path, _stand_in(member), None if spec is None else columns, want)
        return int(member.shape[0]), tuple((names[0], key) for key, _ in keys)
    chosen = column_choice.resolve(path, columns, names, len(names), want)
    for index in chosen:
        member = members[names[index]]
        if len(member.shape) != 1:
            raise DataFileError(path, f"array {names[index]!r} has shape {member.shape}, expected 1-D")
        _check_numbers(path, member.dtype, names[index])
    lengths = [int(members[names[i]].shape[0]) for i in chosen]
    if len(set(lengths)) > 1:
        detail = ", ".join(f"{names[i]}: {n}" for i, n in zip(chosen, lengths))
        raise DataFileError(path, f"arrays have different lengths ({detail})")
    return lengths[0], tuple((names[i], None) for i in chosen)


def read_npz_range(path: Path, chosen: Sequence[tuple], start: int, stop: int) -> list[np.ndarray]:
    """Rows ``[start, stop)`` of the arrays ``chosen`` (from :func:`npz_columns`) of a ``.npz``
    archive as 1-D float arrays: a stored member's rows from a memory map of the archive, a
    compressed one's streamed (decompressed up to ``stop``), only those rows converted.

    Raises
    ------
    engine.io.DataFileError
        An archive no longer readable as it was (damaged, or fewer rows than the range).
    """
    if chosen and chosen[0][0] is None:  # a .npy array named .npz
        return read_npy_range(path, [key for _, key in chosen], start, stop)
    members = _npz_members(path)
    if members is None or any(name not in members or members[name].shape[0] < stop for name, _ in chosen):
        raise DataFileError(path, f"not a readable .npz archive (its arrays no longer hold the {stop} rows read from "
                                  "them before); run again once it is complete")
    out = []
    try:
        for name, key in chosen:
            rows = _member_rows(path, members[name], start, stop, key)
            out.append(_as_float(path, rows if key is None else _column(rows, key), name if key is None else _label(key)))
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        raise DataFileError(path, f"not a readable .npz archive ({_first_line(exc)})") from None
    return out


def _member_rows(path: Path, member: _Member, start: int, stop: int, key) -> np.ndarray:
    """Rows ``[start, stop)`` of a member: a view of the archive's memory map (stored), or the
    bytes of those rows decompressed (deflated; a Fortran-ordered 2-D member's chosen column)."""
    if member.stored:
        order = "F" if member.fortran else "C"
        return np.memmap(path, dtype=member.dtype, mode="r", offset=member.data, shape=member.shape, order=order)[start:stop]
    rows, width = int(member.shape[0]), int(np.prod(member.shape[1:], dtype=np.int64))
    item = member.dtype.itemsize
    with zipfile.ZipFile(path) as archive, archive.open(member.name) as stream:
        if member.fortran and len(member.shape) == 2:  # columns one after another: the chosen one's rows
            column = np.zeros((stop - start, width), dtype=member.dtype)
            _skip(stream, member.data + (key * rows + start) * item)
            column[:, key] = _exactly(stream, (stop - start) * item, member.dtype)
            return column
        _skip(stream, member.data + start * width * item)
        return _exactly(stream, (stop - start) * width * item, member.dtype).reshape((stop - start, *member.shape[1:]))


#: bytes decompressed and dropped at a time on the way to a range (``ZipExtFile.seek`` reads
#: 16 MiB at a time: 60 MiB more in the command at 4·10⁶ rows on two threads)
SKIP_BYTES = 1 << 20


def _skip(stream, count: int) -> None:
    """Decompress and drop the first ``count`` bytes of a member's stream, a MiB at a time."""
    while count > 0:
        dropped = len(stream.read(min(count, SKIP_BYTES)))
        if not dropped:
            raise EOFError(f"{count} bytes short of the rows its header says")
        count -= dropped


def _exactly(stream, count: int, dtype: np.dtype) -> np.ndarray:
    data = stream.read(count)
    if len(data) != count:
        raise EOFError(f"{count - len(data)} bytes short of the rows its header says")
    return np.frombuffer(data, dtype=dtype)
