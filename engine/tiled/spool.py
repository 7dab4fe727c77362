"""A raster written tile by tile into a file of float64 rows by the tasks that compute the tiles.

``dask.compute`` of a raster's tiles returns every tile to the calling process, which then
joins them: the raster twice in the command's memory (a 10⁴ × 10⁴ raster at 10⁸ points is
763 MiB, so 1.5 GiB of that process's 2 GiB peak; at 10⁷, 153 of its 367 MiB). Here each tile's
task writes its block into its place in a file the caller made — ``os.pwrite`` of each row, at
disjoint byte ranges, so the tasks write at once from threads or processes — and returns
nothing, so the caller never holds a tile. The file is the ``.npy`` output itself (its header,
then the rows), or a spool that the GeoTIFF and netCDF writers read back one band of tiles at a
time (:func:`read_back`).

The file's space is reserved before any tile (:func:`allocate`): a disk too small for the
raster is refused at once, not after the tiles' work.
"""

from __future__ import annotations

import errno
import os

import numpy as np

from engine.tiled.tile import tile_bounds

#: bytes a node takes in the file (little-endian float64, as the ``.npy`` header says: ``<f8``)
NODE_BYTES = 8


def allocate(path: str | os.PathLike, offset: int, nbytes: int) -> None:
    """Reserve ``nbytes`` after ``offset`` in the existing file ``path`` (``posix_fallocate``;
    where the file system cannot, the file is only extended, sparse). Raises ``OSError``
    (``ENOSPC``) when the disk has not the room."""
    fd = os.open(path, os.O_WRONLY)
    try:
        try:
            os.posix_fallocate(fd, offset, nbytes)
        except OSError as exc:
            if exc.errno not in (errno.EOPNOTSUPP, errno.EINVAL, errno.ENOSYS):
                raise
        except AttributeError:  # no posix_fallocate on this platform (macOS)
            pass
        os.ftruncate(fd, offset + nbytes)
    finally:
        os.close(fd)


def write_block(values: np.ndarray, path: str, offset: int, nx: int, j0: int, i0: int) -> None:
    """Write ``values`` (rows, columns) into the raster file at node row ``j0``, column ``i0``
    (rows of ``nx`` nodes from byte ``offset``); a block as wide as the raster is one write."""
    values = np.ascontiguousarray(values, dtype="<f8")  # what the .npy header says
    rows, width = values.shape
    fd = os.open(path, os.O_WRONLY)  # never O_CREAT: a run stopped meanwhile removed it, and stays so
    try:
        if width == nx:
            _write_all(fd, values, offset + NODE_BYTES * j0 * nx)
        else:
            for r in range(rows):
                _write_all(fd, values[r], offset + NODE_BYTES * ((j0 + r) * nx + i0))
    finally:
        os.close(fd)


def _write_all(fd: int, values: np.ndarray, at: int) -> None:
    data = memoryview(values).cast("B")
    while len(data):  # pwrite may write less than asked (a signal, a large write)
        done = os.pwrite(fd, data, at)
        data, at = data[done:], at + done


def computed_and_written(function, *arguments_and_target):
    """Compute a tile's block, ``function(*arguments)``, and write it (:func:`write_block`): one
    task, so the block goes from the worker to the file, never through the caller."""
    *arguments, (path, offset, nx, j0, i0) = arguments_and_target
    write_block(function(*arguments), path, offset, nx, j0, i0)


def write_tasks(prepared, path: str, offset: int = 0, client=None) -> list:
    """Dask delayed objects, one a tile, that compute the raster of ``prepared`` (a
    :class:`engine.tiled.Prepared`) and write it into ``path`` from byte ``offset`` on, row-major,
    north up (``allocate`` it first). ``dask.compute(*tasks)`` returns ``None`` for each."""
    import dask

    from engine.tiled import tile_tasks

    layout = prepared.layout
    task = tile_tasks(prepared, client)
    rows, cols = layout.chunks()
    written = []
    for r in range(len(rows)):
        for c in range(len(cols)):
            function, arguments = task(r, c)
            j0, _, i0, _ = tile_bounds(layout, r, c)
            written.append(dask.delayed(computed_and_written, pure=True)(
                function, *arguments, (str(path), offset, layout.nx, j0, i0)))
    return written


def read_band(path: str, offset: int, nx: int, j0: int, j1: int) -> np.ndarray:
    """Rows ``j0:j1`` of the raster file (read, not memory-mapped: the pages are not the caller's
    to keep)."""
    count = (j1 - j0) * nx
    values = np.fromfile(path, dtype="<f8", count=count, offset=offset + NODE_BYTES * j0 * nx)
    if values.size != count:
        raise OSError(errno.EIO, f"{path}: shorter than the raster it holds")
    return values.reshape(j1 - j0, nx)


def read_back(prepared, path: str, offset: int = 0):
    """The raster file as a lazy :class:`dask.array.Array`, one chunk a band of tiles (rows of
    the tiles' height, the raster's width), read when computed."""
    import dask
    import dask.array as da

    layout = prepared.layout
    rows, _ = layout.chunks()
    bands, j0 = [], 0
    for h in rows:
        bands.append(da.from_delayed(dask.delayed(read_band, pure=True)(str(path), offset, layout.nx, j0, j0 + h),
                                     shape=(h, layout.nx), dtype=np.float64))
        j0 += h
    return da.concatenate(bands, axis=0) if bands else da.zeros((0, layout.nx))
