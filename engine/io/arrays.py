"""Reading points from numpy files: ``.npy`` (an (n, 3) or (n, k) array, or a structured array
with fields x, y, z) and ``.npz`` (arrays ``x``, ``y``, ``z``, or a single 2-D array).

Rows are named by their 0-based index in error messages. Object arrays are refused
(``allow_pickle=False``): loading them would run code from the file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from engine.io import columns as column_choice
from engine.io.errors import DataFileError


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
        array = np.load(path, mmap_mode="r", allow_pickle=False)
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
        array = np.load(path, mmap_mode="r", allow_pickle=False)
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
