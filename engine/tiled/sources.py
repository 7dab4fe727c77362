"""Point sources for tiles: every site whose bin lies in a rectangle of bins.

* :class:`ArraySource` — arrays in memory, sorted once by bin, so a tile's read is a few slices.
* :class:`FileSource` — a set of files (LAS/LAZ tiles of a survey, or any file
  :func:`engine.load` reads): a small spatial index of the files' exact bounds sends each tile
  only the files that touch its bins; a task reads them itself, so no process ever holds all
  the points.
* large tables (:mod:`engine.tiled.partition`) — one large text or Parquet file (or several),
  and LAS/LAZ, ``.npy`` or ``.npz`` files too large to read whole (:mod:`engine.tiled.ranges`), are cut into pieces,
  and each piece is written out sorted by bin block (a shuffle by tile through the file
  system), so that a tile reads only its blocks.

Every source first yields per-chunk :class:`engine.tiled.plan.Summary` objects and bin counts:
the global facts are computed from those, never from all the points at once.
"""

from __future__ import annotations

import glob as globbing
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np

from engine.tiled.plan import Bins, GlobalFacts, Summary, summarize


class ArraySource:
    """Sites held in memory (the Python API with arrays, and the tests)."""

    def __init__(self, x, y, z):
        from engine.validation import as_sites, check_finite

        self.x, self.y, self.z = as_sites(x, y, z)
        check_finite(self.x, self.y, self.z)
        self._sorted: tuple | None = None

    def summaries(self) -> list[Summary]:
        return [summarize(self.x, self.y)]

    def bin_counts(self, facts_norm, bins: Bins) -> np.ndarray:
        return bins.count(*facts_norm.to_unit(self.x, self.y))

    def prepare(self, facts: GlobalFacts) -> "ArraySource":
        """Sort the sites by bin (row-major), keeping the start of each bin."""
        bins = facts.bins
        bx, by = bins.index(*facts.normalization.to_unit(self.x, self.y))
        key = by * bins.shape[1] + bx
        order = np.argsort(key, kind="stable")
        starts = np.searchsorted(key[order], np.arange(bins.shape[0] * bins.shape[1] + 1))
        self._sorted = (self.x[order], self.y[order], self.z[order], starts)
        return self

    def read(self, facts: GlobalFacts, covered):
        if self._sorted is None:
            self.prepare(facts)
        x, y, z, starts = self._sorted
        bx0, bx1, by0, by1 = covered
        nbx = facts.bins.shape[1]
        pieces = [np.arange(starts[by * nbx + bx0], starts[by * nbx + bx1]) for by in range(by0, by1)]
        rows = np.concatenate(pieces) if pieces else np.zeros(0, np.intp)
        return x[rows], y[rows], z[rows]


#: reads ``(x, y, z)`` of a whole file
Reader = Callable[[str], tuple[np.ndarray, np.ndarray, np.ndarray]]


@dataclass
class FileSource:
    """Sites in a set of files; ``bounds[k]`` (xmin, xmax, ymin, ymax) are file k's exact
    extremes, measured by the summary pass, and index which tiles need which files.

    ``stamps`` maps each path to its :func:`file_stamp` as the summary pass read it: every later
    read (the bin counts, the tiles) checks it, since the global facts hold only for the points
    the summary saw (a file still being copied when the run began would otherwise feed the tiles
    points the facts know nothing of, a raster of neither the old points nor the new).
    """

    paths: list[str]
    reader: Reader
    bounds: list[tuple[float, float, float, float]] = field(default_factory=list)
    crs: str | None = None
    stamps: dict[str, tuple[int, int, int]] = field(default_factory=dict)
    #: where the blocks go should a file hold too many points to read whole (:mod:`engine.tiled.ranges`)
    scratch: str | None = None
    #: each LAS/LAZ (or ``.npy``) file's row count by its header, once :mod:`engine.tiled.ranges` read them
    points: dict[str, int] | None = None

    def summarize_file(self, path: str) -> tuple[Summary, tuple[int, int, int]]:
        """The file's :class:`Summary` and its stamp (refused if the file changed while read)."""
        before = file_stamp(path)
        x, y, _ = self.reader(path)
        if file_stamp(path) != before:
            raise TaskInputError(f"{path}: changed while it was being read; run again once it is complete")
        return summarize(x, y), before

    def occupancy_file(self, path: str, norm, bins: Bins):
        """Which bins the file's points fall in, as the rectangle of bins they span and its
        bit-packed occupancy (:func:`engine.tiled.partition.occupancy_of`): a survey's tile spans
        a few bins, not the grid (its counts were the whole grid, 8 MiB at 2²⁰ bins, a file)."""
        from engine.tiled.partition import occupancy_of

        x, y, _ = self.read_file(path)
        return occupancy_of(*bins.index(*norm.to_unit(x, y)))

    def read_file(self, path: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(x, y, z)`` of one file, refused if it is not the file the summary pass read."""
        points = self.reader(path)
        expected = self.stamps.get(path)
        if expected is not None and file_stamp(path) != expected:
            raise TaskInputError(f"{path}: changed since this run first read it (its size, modification time or inode "
                                 "differ); run again once the files are complete")
        return points

    def read(self, facts: GlobalFacts, covered):
        return points_in_bins(self._touching(facts, covered), facts, covered)

    def _touching(self, facts: GlobalFacts, covered):
        """The points of each file whose header bounds reach into the rectangle, one file at a time."""
        bins, norm = facts.bins, facts.normalization
        bx0, bx1, by0, by1 = covered
        for path, (xmin, xmax, ymin, ymax) in zip(self.paths, self.bounds):
            ux0, uy0 = norm.to_unit(xmin, ymin)
            ux1, uy1 = norm.to_unit(xmax, ymax)
            fx0, fx1 = bins.bin_range(float(ux0), float(ux1), 0)
            fy0, fy1 = bins.bin_range(float(uy0), float(uy1), 1)
            if fx1 <= bx0 or fx0 >= bx1 or fy1 <= by0 or fy0 >= by1:
                continue  # the file's points all lie in bins outside the rectangle
            yield self.read_file(path)


def file_stamp(path: str) -> tuple[int, int, int]:
    """``(size, modification time in ns, inode)``: what changes when a file is written or replaced."""
    status = os.stat(path)
    return status.st_size, status.st_mtime_ns, status.st_ino


def points_in_bins(chunks: Iterable[tuple[np.ndarray, np.ndarray, np.ndarray]], facts: GlobalFacts,
                   covered: tuple[int, int, int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The points of ``chunks`` (x, y, z arrays each) whose bins lie in the rectangle
    ``covered`` = (bx0, bx1, by0, by1), bins counted as the plan counts them, concatenated.

    ``chunks`` may be a generator: each chunk is filtered as it comes, so only the kept points
    of all chunks are held at once."""
    bx0, bx1, by0, by1 = covered
    kept = []
    for x, y, z in chunks:
        bx, by = facts.bins.index(*facts.normalization.to_unit(x, y))
        keep = (bx >= bx0) & (bx < bx1) & (by >= by0) & (by < by1)
        kept.append((x[keep], y[keep], z[keep]))
    if not kept:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    return tuple(np.concatenate(part) for part in zip(*kept))


def expand_paths(data: str | os.PathLike | Sequence) -> list[str]:
    """A path, a directory (its LAS/LAZ files, else all its files but rasters, :data:`RASTER_OUTPUTS`),
    a glob, or a list of them:
    the sorted list of files. Raises ``FileNotFoundError`` naming what matched nothing."""
    if isinstance(data, (list, tuple)):
        return [p for item in data for p in expand_paths(item)]
    text = os.fspath(data)
    path = Path(text)
    if path.is_dir():
        files = sorted(str(p) for p in path.iterdir() if p.is_file() and p.suffix.lower() in (".las", ".laz"))
        if not files:
            files = sorted(str(p) for p in path.iterdir()
                           if p.is_file() and not p.name.startswith(".") and not _is_raster_output(p))
        if not files:
            raise FileNotFoundError(f"{text}: directory holds no data files")
        return files
    if path.exists():
        return [text]
    if any(ch in text for ch in "*?["):
        files = sorted(p for p in globbing.glob(text) if Path(p).is_file())
        if not files:
            raise FileNotFoundError(f"{text}: no file matches this pattern")
        return files
    raise FileNotFoundError(f"{text}: no such file")


#: what ``bezsurf dem`` (and GDAL beside it) writes: a raster in a directory of tables is not data
#: (nor a ``.npy`` with ``.xy.npz`` coordinates beside it)
RASTER_OUTPUTS = (".tif", ".tiff", ".nc", ".xy.npz", ".aux.xml", ".ovr")


def _is_raster_output(path: Path) -> bool:
    """A raster, or a ``.npy`` raster with its coordinates beside it (``FILE.xy.npz``, as dem writes)."""
    name = path.name.lower()
    return name.endswith(RASTER_OUTPUTS) or (name.endswith(".npy") and path.with_name(path.name[:-4] + ".xy.npz").exists())


@dataclass(frozen=True)
class FileReader:
    """Reads ``(x, y, z)`` of any file :func:`engine.load` reads (LAS/LAZ, text, npy/npz,
    meshes), with its ``columns`` and ``drop_nan``; a plain object, so tasks can be pickled."""

    columns: str | None = None
    drop_nan: bool = False

    def __call__(self, path: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        from engine.io import load
        from engine.io.errors import DataFileError, NoPointsError

        try:
            points = load(path, columns=self.columns, drop_nan=self.drop_nan, progress=False)
        except NoPointsError:  # no rows at all: the summary pass leaves the file out, or says so
            empty = np.zeros(0)
            return empty, empty.copy(), empty.copy()
        except DataFileError as exc:
            raise TaskInputError(str(exc)) from None
        return np.asarray(points.x), np.asarray(points.y), np.asarray(points.z)


class TaskInputError(ValueError):
    """A data file's problem met inside a task, with the reader's whole message. A plain
    ``ValueError``: ``DataFileError``'s own arguments (path, problem) do not survive the trip
    back from a worker process, where pickle rebuilds an exception from its message alone."""


read_any = FileReader()


def las_crs(path: str) -> str | None:
    """The CRS of a LAS/LAZ file as WKT, or None if its header carries none."""
    return las_header(path)[0]


def las_header(path: str) -> tuple[str | None, int]:
    """``(crs, points)``: a LAS/LAZ file's CRS as WKT (None if its header carries none) and its
    header's point count, from one opening of the header."""
    import laspy

    with laspy.open(path) as reader:
        points = int(reader.header.point_count)
        try:
            crs = reader.header.parse_crs()
        except Exception:  # a malformed GeoKey/WKT record: treat as absent, the user can --crs
            return None, points
    return (None if crs is None else crs.to_wkt()), points


def file_source(paths: Sequence[str], reader: Reader = read_any, crs: str | None = None,
                scratch: str | None = None) -> FileSource:
    """A :class:`FileSource` for files :func:`engine.load` reads; for LAS/LAZ files the CRS
    in their headers must agree (checked before any point is read).

    ``scratch`` is where :func:`engine.tiled.prepare` writes the blocks of LAS/LAZ, ``.npy`` or ``.npz``
    files too large to read whole (:mod:`engine.tiled.ranges`; on a cluster, storage every worker reads).

    ``crs``, the CRS the caller gives (``--crs``), stands for the files whose header has none; without
    it, files with a CRS and files without one are refused together (which CRS the latter are in
    is the user's to say). The source's ``crs`` is the files' own (``None`` if none has one).
    """
    paths = list(paths)
    found: dict = {}
    points: dict[str, int] = {}
    for p in paths:
        # a text, NumPy or mesh file carries no CRS: beside LAS files that have one it is a file
        # "without one" (docs/scale.md), never silently taken to be in theirs
        wkt = None
        if Path(p).suffix.lower() in (".las", ".laz"):
            wkt, points[p] = las_header(p)
        same = next((known for known in found if known is not None and wkt is not None and _same_crs(known, wkt)), wkt)
        found.setdefault(same, []).append(p)
    missing = found.pop(None, [])
    if len(found) > 1 or (found and missing and crs is None):
        names = "; ".join(f"{Path(v[0]).name}{' and others' if len(v) > 1 else ''}: "
                          f"{_short_crs(k)}" for k, v in [*found.items(), *([(None, missing)] if missing else [])])
        hint = ("reproject them to one CRS first" if len(found) > 1 else
                "give --crs (crs=) to say which CRS the files without one are in")
        raise ValueError(f"the files do not share one CRS ({names}); {hint}")
    return FileSource(paths, reader, crs=next(iter(found), None), scratch=scratch,
                      points=points if len(points) == len(paths) else None)


def _same_crs(a: str, b: str) -> bool:
    """Whether two WKT strings name one CRS (written by different software, they differ as text)."""
    if a == b:
        return True
    try:
        from pyproj import CRS

        return CRS.from_wkt(a).equals(CRS.from_wkt(b), ignore_axis_order=True)
    except Exception:  # pyproj missing, or a WKT it cannot read: only equal text is the same
        return False


def _short_crs(wkt: str | None) -> str:
    if wkt is None:
        return "no CRS"
    try:
        from pyproj import CRS

        crs = CRS.from_wkt(wkt)
        epsg = crs.to_epsg()
        return f"EPSG:{epsg}" if epsg else crs.name
    except Exception:
        return wkt[:40]
