"""Vectorised rasterisation onto a pixel grid: line segments, depth-buffered triangles.

Pixel ``(i, j)`` is the unit square centred on the integer point ``(i, j)``; ``i`` grows to
the right, ``j`` upwards (plotext's convention: row 0 is the bottom of the canvas). Every
function works on whole arrays of segments or triangles at once: numpy does the loops.

Hidden parts are removed with a depth buffer (z-buffer): for every pixel only the triangle
sample with the largest depth *towards the viewer* (see :mod:`tui.render.camera`) is kept.
Wireframes use the same buffer for hidden-line removal: a line pixel is drawn only if it is not
behind the surface by more than a small tolerance (MATLAB's ``mesh`` hides lines the same way).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: triangles are rasterised in chunks of at most this many candidate pixels (memory bound:
#: a chunk holds about 15 arrays of this length, ~30 MB; 2**21 made them 250 MB, a third of
#: ``bezsurf plot mesh --size 2000x1000``'s 765 MB, for no measurable speed)
CHUNK_PIXELS = 1 << 18


def clip_segments(
    start: np.ndarray, end: np.ndarray, width: int, height: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Clip segments to the canvas rectangle [-0.5, width-0.5] x [-0.5, height-0.5].

    Vectorised Liang–Barsky. Returns ``(keep, t0, t1)``: which segments intersect the canvas,
    and the parameter interval ``[t0, t1]`` of ``start + t (end - start)`` inside it.
    """
    start = np.asarray(start, dtype=float)
    end = np.asarray(end, dtype=float)
    d = end - start
    t0 = np.zeros(len(start))
    t1 = np.ones(len(start))
    keep = np.all(np.isfinite(start), axis=1) & np.all(np.isfinite(end), axis=1)
    lows = (-0.5, -0.5)
    highs = (width - 0.5, height - 0.5)
    with np.errstate(divide="ignore", invalid="ignore"):
        for axis in (0, 1):
            p = d[:, axis]
            for bound, sign in ((lows[axis], -1.0), (highs[axis], 1.0)):
                # inside when sign * (start + t d - bound) <= 0
                q = sign * (bound - start[:, axis])
                pp = sign * p
                parallel = pp == 0
                keep &= ~(parallel & (q < 0))
                t = q / np.where(parallel, 1.0, pp)
                entering = ~parallel & (pp < 0)
                leaving = ~parallel & (pp > 0)
                t0 = np.where(entering, np.maximum(t0, t), t0)
                t1 = np.where(leaving, np.minimum(t1, t), t1)
    keep &= t0 <= t1
    return keep, t0, t1


def segment_pixels(
    start: np.ndarray,
    end: np.ndarray,
    width: int,
    height: int,
    depth: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Pixels covered by straight segments ``start[k] -> end[k]`` (both (m, 2), pixel units).

    Each clipped segment is sampled once per pixel column (or row, whichever axis it is longer
    along), at the pixel centres: a DDA line, vectorised with ``np.repeat``. Returns ``(ix, iy, segment, d)``: integer pixel
    columns and rows, the index of the segment each pixel came from, and the depth linearly
    interpolated between ``depth = (d_start, d_end)`` (zeros without it).

    >>> ix, iy, seg, _ = segment_pixels(np.array([[0.0, 0.0]]), np.array([[3.0, 1.0]]), 10, 10)
    >>> list(zip(ix.tolist(), iy.tolist()))
    [(0, 0), (1, 0), (2, 1), (3, 1)]
    """
    start = np.asarray(start, dtype=float).reshape(-1, 2)
    end = np.asarray(end, dtype=float).reshape(-1, 2)
    empty = np.zeros(0, dtype=np.intp)
    if len(start) == 0:
        return empty, empty, empty, np.zeros(0)
    keep, t0, t1 = clip_segments(start, end, width, height)
    index = np.flatnonzero(keep)
    if len(index) == 0:
        return empty, empty, empty, np.zeros(0)
    s, e = start[index], end[index]
    a = s + t0[index, None] * (e - s)
    b = s + t1[index, None] * (e - s)
    # DDA: one sample per pixel column (or row) of the longer axis, at the pixel centres
    d = b - a
    major = (np.abs(d[:, 1]) > np.abs(d[:, 0])).astype(np.intp)
    rows = np.arange(len(a))
    a_major, d_major = a[rows, major], d[rows, major]
    first = np.floor(a_major + 0.5)
    last = np.floor(a_major + d_major + 0.5)
    step = np.where(last >= first, 1.0, -1.0)
    counts = (np.abs(last - first) + 1).astype(np.intp)
    segment = np.repeat(rows, counts)
    start_at = np.cumsum(counts) - counts
    k = np.arange(counts.sum()) - np.repeat(start_at, counts)
    major_coord = first[segment] + step[segment] * k
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(d_major[segment] != 0, (major_coord - a_major[segment]) / d_major[segment], 0.0)
    t = np.clip(t, 0.0, 1.0)
    p = a[segment] + t[:, None] * d[segment]
    p[np.arange(len(p)), major[segment]] = major_coord
    ix = np.clip(np.floor(p[:, 0] + 0.5).astype(np.intp), 0, width - 1)
    iy = np.clip(np.floor(p[:, 1] + 0.5).astype(np.intp), 0, height - 1)
    if depth is not None:
        d0 = np.asarray(depth[0], dtype=float)[index]
        d1 = np.asarray(depth[1], dtype=float)[index]
        tt = t0[index][segment] + t * (t1[index] - t0[index])[segment]
        dd = d0[segment] + tt * (d1 - d0)[segment]
    else:
        dd = np.zeros(len(ix))
    return ix, iy, index[segment], dd


@dataclass
class DepthBuffer:
    """Result of :func:`rasterize_triangles`: per pixel, the nearest triangle sample.

    ``depth`` (height, width) is ``-inf`` where no triangle covers the pixel; ``face`` is the
    index of the visible triangle (-1 if none) and ``value`` the per-vertex value interpolated
    at the pixel (NaN if none), (height, width) or (height, width, k) for k values a vertex;
    ``None`` when no values were asked for (a buffer only for hiding lines: at braille
    resolution a channel of float64 is 128 MB for a 2000 x 1000 picture).
    Index as ``buffer.depth[row, column]``.
    """

    depth: np.ndarray
    face: np.ndarray
    value: np.ndarray | None

    @classmethod
    def empty(cls, width: int, height: int, channels: tuple[int, ...] | None = ()) -> "DepthBuffer":
        """A buffer where nothing is drawn yet; ``channels=None``: without values."""
        return cls(
            depth=np.full((height, width), -np.inf),
            # int32: a picture has far fewer than 2**31 triangles, and it halves the array
            face=np.full((height, width), -1, dtype=np.int32),
            value=None if channels is None else np.full((height, width, *channels), np.nan),
        )

    @property
    def covered(self) -> np.ndarray:
        """Boolean (height, width): pixels some triangle covers."""
        return self.face >= 0

    def visible(self, ix: np.ndarray, iy: np.ndarray, depth: np.ndarray, tolerance: float) -> np.ndarray:
        """Which points ``(ix, iy)`` at ``depth`` are not hidden behind the surface."""
        return depth >= self.depth[iy, ix] - tolerance


def rasterize_triangles(
    vertices: np.ndarray,
    depth: np.ndarray,
    width: int,
    height: int,
    values: np.ndarray | None = None,
) -> DepthBuffer:
    """Depth-buffer triangles ``vertices`` (m, 3, 2) in pixel units onto a width x height grid.

    A pixel belongs to a triangle when its centre lies inside it or on its boundary (so a
    shared edge leaves no crack); barycentric coordinates interpolate ``depth`` (m, 3) and
    ``values`` (m, 3) there. Where triangles overlap, the largest depth (nearest the viewer)
    wins. Triangles with a non-finite vertex or no area are skipped. ``values`` may also be
    (m, 3, k): k values per vertex (a colour and a normal, say), each interpolated; without
    them the buffer's ``value`` is ``None``.

    >>> tri = np.array([[[0.0, 0.0], [4.0, 0.0], [0.0, 4.0]]])
    >>> buf = rasterize_triangles(tri, np.zeros((1, 3)), 6, 6)
    >>> int(buf.covered.sum())  # pixel centres with i + j <= 4
    15
    """
    vertices = np.asarray(vertices, dtype=float).reshape(-1, 3, 2)
    depth = np.asarray(depth, dtype=float).reshape(-1, 3)
    if values is not None:
        values = np.asarray(values, dtype=float)
        values = values.reshape((-1, 3) + values.shape[2:] if values.ndim >= 2 else (-1, 3))
    buffer = DepthBuffer.empty(width, height, None if values is None else values.shape[2:])
    if len(vertices) == 0:
        return buffer
    x, y = vertices[..., 0], vertices[..., 1]
    with np.errstate(invalid="ignore"):
        x0 = np.ceil(np.nanmin(x, axis=1) - 1e-9)
        x1 = np.floor(np.nanmax(x, axis=1) + 1e-9)
        y0 = np.ceil(np.nanmin(y, axis=1) - 1e-9)
        y1 = np.floor(np.nanmax(y, axis=1) + 1e-9)
    area2 = (x[:, 1] - x[:, 0]) * (y[:, 2] - y[:, 0]) - (x[:, 2] - x[:, 0]) * (y[:, 1] - y[:, 0])
    finite = np.all(np.isfinite(vertices), axis=(1, 2)) & np.all(np.isfinite(depth), axis=1)
    x0 = np.clip(np.where(finite, x0, 0), 0, width - 1)
    x1 = np.clip(np.where(finite, x1, -1), -1, width - 1)
    y0 = np.clip(np.where(finite, y0, 0), 0, height - 1)
    y1 = np.clip(np.where(finite, y1, -1), -1, height - 1)
    bw = (x1 - x0 + 1).astype(np.intp)
    bh = (y1 - y0 + 1).astype(np.intp)
    live = finite & (np.abs(area2) > 1e-12) & (bw > 0) & (bh > 0)
    faces = np.flatnonzero(live)
    if len(faces) == 0:
        return buffer
    counts = bw[faces] * bh[faces]
    # chunk so that no more than about CHUNK_PIXELS candidate pixels exist at once
    total = np.cumsum(counts)
    splits = np.searchsorted(total, np.arange(CHUNK_PIXELS, total[-1], CHUNK_PIXELS), side="right")
    for part in np.split(np.arange(len(faces)), splits):
        if len(part):
            _rasterize_chunk(buffer, faces[part], counts[part], x0, y0, bw, x, y, area2, depth, values, width)
    return buffer


def _rasterize_chunk(buffer, faces, counts, x0, y0, bw, x, y, area2, depth, values, width) -> None:
    tri = np.repeat(faces, counts)
    first = np.cumsum(counts) - counts
    k = np.arange(counts.sum()) - np.repeat(first, counts)
    w = bw[tri]
    px = x0[tri] + k % w
    py = y0[tri] + k // w
    xa, xb, xc = x[tri, 0], x[tri, 1], x[tri, 2]
    ya, yb, yc = y[tri, 0], y[tri, 1], y[tri, 2]
    a = area2[tri]
    # barycentric coordinates from signed sub-triangle areas
    l0 = ((xb - px) * (yc - py) - (xc - px) * (yb - py)) / a
    l1 = ((xc - px) * (ya - py) - (xa - px) * (yc - py)) / a
    l2 = 1.0 - l0 - l1
    eps = -1e-9
    inside = (l0 >= eps) & (l1 >= eps) & (l2 >= eps)
    if not inside.any():
        return
    tri, px, py = tri[inside], px[inside].astype(np.intp), py[inside].astype(np.intp)
    bary = np.stack([l0[inside], l1[inside], l2[inside]], axis=1)
    d = np.einsum("ij,ij->i", bary, depth[tri])
    flat = py * width + px
    order = np.lexsort((-d, flat))
    flat, d, tri, bary = flat[order], d[order], tri[order], bary[order]
    head = np.ones(len(flat), dtype=bool)
    head[1:] = flat[1:] != flat[:-1]
    flat, d, tri, bary = flat[head], d[head], tri[head], bary[head]
    current = buffer.depth.reshape(-1)
    nearer = d > current[flat]
    flat, d, tri, bary = flat[nearer], d[nearer], tri[nearer], bary[nearer]
    current[flat] = d
    if values is not None:
        # interpolated only at the pixels kept (the sums are the same, done for fewer pixels)
        v = np.einsum("ij,ij...->i...", bary, values[tri])
        buffer.value.reshape((-1,) + buffer.value.shape[2:])[flat] = v
    buffer.face.reshape(-1)[flat] = tri
