"""Writing what a surface computes: values at points, regular grids, and triangle meshes.

Every writer goes through :func:`engine.io.atomic.atomic_path`, so a failed or interrupted
export never leaves a partial file.

Triangle meshes refine the Delaunay triangulation rather than sampling a rectangle: each
triangle is split into ``r²`` congruent sub-triangles (its edges cut into ``r`` equal parts,
the lattice points ``(i P0 + j P1 + k P2) / r`` with ``i + j + k = r``). Compared with a grid
over the bounding box clipped to the hull, this covers the convex hull exactly (no ragged
border, no NaN nodes to drop), keeps every data site as a vertex (where the surface takes the
data value), and puts more triangles where the data are dense. Lattice points on an edge
shared by two triangles are created once, from the edge, so the mesh is watertight along
seams: ``r = 1`` gives the Delaunay triangulation itself lifted to the data values.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from engine.io.atomic import atomic_path, atomic_write

#: file formats for triangle meshes -> meshio's format name
MESH_FORMATS = {"obj": "obj", "stl": "stl", "ply": "ply", "vtk": "vtk"}
GRID_SUFFIXES = (".csv", ".npy", ".npz")
#: rows formatted at a time by :func:`write_table`
CSV_CHUNK_ROWS = 1 << 16
#: the ".0" of a whole number's repr ("2.0", "100000.0"; exponent forms have none)
_WHOLE = re.compile(r"\.0(?=[,\n])")


def write_table(target: Any, table: Mapping[str, np.ndarray]) -> None:
    """Write equal-length columns as CSV with a header line, to a path (atomically) or an open
    text stream (e.g. ``sys.stdout``). NaN is written as ``nan``.

    Each number is written in the shortest form that reads back as the same float (Python's
    ``repr``): a query's coordinates come back exactly as given (``0.30000000000000004`` is not
    ``0.3``, nor ``1/3`` a rounded 15 digits), ``0.1`` stays ``0.1`` and ``2.0`` is ``2``. As
    fast as ``numpy.savetxt``, which formats row by row in Python as well.

    >>> import io
    >>> out = io.StringIO(); write_table(out, {"x": np.array([0.1 + 0.2, 1 / 3]), "z": np.array([2.0, np.nan])})
    >>> print(out.getvalue(), end="")
    x,z
    0.30000000000000004,2
    0.3333333333333333,nan
    """
    names = list(table)
    data = np.column_stack([np.asarray(table[name], dtype=float).ravel() for name in names])

    def dump(handle) -> None:
        handle.write(",".join(names) + "\n")
        for start in range(0, len(data), CSV_CHUNK_ROWS):
            rows = data[start : start + CSV_CHUNK_ROWS].tolist()
            handle.write(_WHOLE.sub("", "".join(",".join(map(repr, row)) + "\n" for row in rows)))

    if hasattr(target, "write"):
        dump(target)
        return
    with atomic_write(target) as handle:
        dump(handle)


def grid_axes(bounds: Sequence[float], size: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """``xs`` (nx,) and ``ys`` (ny,): equally spaced nodes covering ``bounds`` edge to edge.

    >>> xs, ys = grid_axes((0, 1, 0, 2), (3, 2)); xs.tolist(), ys.tolist()
    ([0.0, 0.5, 1.0], [0.0, 2.0])
    """
    xmin, xmax, ymin, ymax = (float(b) for b in bounds)
    nx, ny = (int(n) for n in size)
    if nx < 2 or ny < 2:
        raise ValueError(f"grid size must be at least 2 x 2, got {nx} x {ny}")
    if not (np.isfinite([xmin, xmax, ymin, ymax]).all() and xmin < xmax and ymin < ymax):
        raise ValueError(f"bounding box needs xmin < xmax and ymin < ymax, got {xmin},{xmax},{ymin},{ymax}")
    return np.linspace(xmin, xmax, nx), np.linspace(ymin, ymax, ny)


def write_grid(
    path: str | Path,
    xs: np.ndarray,
    ys: np.ndarray,
    z: np.ndarray,
    gradient: tuple[np.ndarray, np.ndarray] | None = None,
    file_format: str | None = None,
) -> None:
    """Write a gridded surface, ``z[j, i] = S(xs[i], ys[j])``, in the format the suffix (or
    ``file_format``: ``csv``, ``npy``, ``npz``) says.

    * ``.csv``: one row per node, columns ``x,y,z`` (``gx,gy`` with a gradient), x fastest;
    * ``.npy``: the ``(ny, nx)`` array ``z`` alone;
    * ``.npz``: arrays ``x`` (nx,), ``y`` (ny,), ``z`` (ny, nx) and ``gx``, ``gy``.
    """
    path = Path(path)
    suffix = f".{file_format}" if file_format else path.suffix.lower()
    if suffix not in GRID_SUFFIXES:
        raise ValueError(f"{path}: grid output must end in {', '.join(GRID_SUFFIXES)}")
    if suffix == ".csv":
        gx_nodes, gy_nodes = np.meshgrid(xs, ys)
        table = {"x": gx_nodes, "y": gy_nodes, "z": z}
        if gradient is not None:
            table.update(gx=gradient[0], gy=gradient[1])
        write_table(path, table)
    elif suffix == ".npy":
        if gradient is not None:
            raise ValueError(f"{path}: a .npy file holds z alone; write the gradient to .npz or .csv")
        with atomic_path(path, suffix) as temporary, open(temporary, "wb") as handle:  # no .npy appended
            np.save(handle, np.asarray(z, dtype=float))
    else:
        arrays = {"x": xs, "y": ys, "z": z}
        if gradient is not None:
            arrays.update(gx=gradient[0], gy=gradient[1])
        with atomic_path(path, suffix) as temporary, open(temporary, "wb") as handle:
            np.savez(handle, **arrays)


def refine_triangles(
    x: np.ndarray, y: np.ndarray, triangles: np.ndarray, r: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Split every triangle into ``r²`` sub-triangles, sharing the points on common edges.

    Returns ``(px, py, faces, owner, bary)``: the new points (the ``n`` sites first, in order,
    then edge points, then interior points), the ``(ntri r², 3)`` counter-clockwise faces, for
    each point a triangle containing it, and the point's barycentric coordinates (npoints, 3) in
    that triangle (exact lattice weights, so a point on a hull edge is on it, whatever rounding
    did to its coordinates). Vectorised over triangles; the only Python loop is
    over the ``(r+1)(r+2)/2`` lattice positions of one triangle.

    >>> import numpy as np
    >>> px, py, faces, _, _ = refine_triangles(np.array([0., 1, 0]), np.array([0., 0, 1]), np.array([[0, 1, 2]]), 2)
    >>> len(px), faces.shape
    (6, (4, 3))
    """
    if int(r) != r or r < 1:
        raise ValueError(f"resolution must be a positive integer, got {r!r}")
    r = int(r)
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    tris = np.asarray(triangles, dtype=np.int64)
    n, ntri = len(x), len(tris)
    # Local lattice position (a, b): the point P0 + a/r (P1 - P0) + b/r (P2 - P0),
    # i.e. barycentric weights (r - a - b, a, b) / r.
    lattice = [(a, b) for a in range(r + 1) for b in range(r + 1 - a)]
    local = {ab: k for k, ab in enumerate(lattice)}
    # Edge e_k of a triangle is opposite its vertex k: (v1, v2), (v2, v0), (v0, v1).
    ends = np.stack([tris[:, [1, 2]], tris[:, [2, 0]], tris[:, [0, 1]]], axis=1)  # (ntri, 3, 2)
    key = np.sort(ends, axis=2).reshape(-1, 2)
    edges, first, edge_of = np.unique(key, axis=0, return_index=True, return_inverse=True)
    edge_of = edge_of.reshape(ntri, 3)
    nedges = len(edges)
    per_edge = r - 1
    per_tri = (r - 1) * (r - 2) // 2
    edge_base = n
    tri_base = n + nedges * per_edge
    ids = np.empty((ntri, len(lattice)), dtype=np.int64)
    interior_slot = 0
    for k, (a, b) in enumerate(lattice):
        weights = (r - a - b, a, b)
        zero = [v for v in range(3) if weights[v] == 0]
        corner = [v for v in range(3) if weights[v] == r]
        if corner:
            ids[:, k] = tris[:, corner[0]]
        elif len(zero) == 1:
            e = zero[0]  # the point lies on edge e, from vertex (e+1)%3 to (e+2)%3
            start, stop = (e + 1) % 3, (e + 2) % 3
            steps_from_start = weights[stop]  # lattice steps away from the start vertex
            forward = tris[:, start] == edges[edge_of[:, e], 0]
            m = np.where(forward, steps_from_start, r - steps_from_start)
            ids[:, k] = edge_base + edge_of[:, e] * per_edge + (m - 1)
        else:
            ids[:, k] = tri_base + np.arange(ntri) * per_tri + interior_slot
            interior_slot += 1
    # Coordinates, each point computed once from its defining simplex.
    steps = np.arange(1, r) / r
    ex = x[edges[:, :1]] * (1 - steps) + x[edges[:, 1:]] * steps  # (nedges, r-1)
    ey = y[edges[:, :1]] * (1 - steps) + y[edges[:, 1:]] * steps
    inner = np.array([(r - a - b, a, b) for (a, b) in lattice if min(r - a - b, a, b) > 0], dtype=float)
    inner = inner.reshape(-1, 3) / r
    tx = x[tris] @ inner.T  # (ntri, per_tri)
    ty = y[tris] @ inner.T
    px = np.concatenate([x, ex.ravel(), tx.ravel()])
    py = np.concatenate([y, ey.ravel(), ty.ravel()])
    site_owner = _site_owner(tris, n)
    edge_owner = first // 3
    owner = np.concatenate([site_owner, np.repeat(edge_owner, per_edge), np.repeat(np.arange(ntri), per_tri)])
    # barycentric coordinates in the owner: a site is its corner; edge point m (from edges[e, 0])
    # has weight 1 - m/r at that end and m/r at the other; interior points their lattice weights
    bary = np.zeros((len(px), 3))
    bary[np.arange(n), np.argmax(tris[site_owner] == np.arange(n)[:, None], axis=1)] = 1.0
    if per_edge:
        local_edge = first % 3
        start = (local_edge + 1) % 3
        stop = (local_edge + 2) % 3
        forward = tris[edge_owner, start] == edges[:, 0]
        low = np.where(forward, start, stop)  # the owner's corner at edges[e, 0]
        high = np.where(forward, stop, start)
        rows = n + np.arange(nedges * per_edge)
        bary[rows, np.repeat(low, per_edge)] = np.tile(1 - steps, nedges)
        bary[rows, np.repeat(high, per_edge)] = np.tile(steps, nedges)
    if per_tri:
        bary[tri_base:] = np.tile(inner, (ntri, 1))
    up = [(local[(a, b)], local[(a + 1, b)], local[(a, b + 1)]) for (a, b) in lattice if a + b <= r - 1]
    down = [
        (local[(a + 1, b)], local[(a + 1, b + 1)], local[(a, b + 1)]) for (a, b) in lattice if a + b <= r - 2
    ]
    pattern = np.array(up + down, dtype=np.int64)  # (r², 3), counter-clockwise like the parent
    faces = ids[:, pattern].reshape(-1, 3)
    return px, py, faces, owner, bary


def _site_owner(tris: np.ndarray, n: int) -> np.ndarray:
    owner = np.zeros(n, dtype=np.int64)
    owner[tris.ravel()] = np.repeat(np.arange(len(tris)), 3)
    return owner


#: vertices evaluated at a time by :func:`surface_mesh` (one ``progress`` call each)
MESH_CHUNK = 1 << 18


def surface_mesh(surface: Any, resolution: int = 4, progress: Callable[[int, int], None] | None = None):
    """The surface as a :class:`meshio.Mesh` of triangles (see the module docstring).

    Vertices at the data sites carry the data values; the others the surface's value at their
    (triangle, barycentric) position, known from the refinement: no point location, so no vertex
    is lost to rounding at the hull, at any coordinate offset.

    ``progress``, if given, is called as ``progress(vertices_done, vertices)`` as the
    vertices are evaluated, :data:`MESH_CHUNK` at a time (the result does not depend on it).
    """
    import meshio

    tri = surface.triangulation
    x, y = np.asarray(surface.x, dtype=float), np.asarray(surface.y, dtype=float)
    px, py, faces, owner, bary = refine_triangles(x, y, tri.triangles, resolution)
    n = len(x)
    pz = np.empty_like(px)
    pz[:n] = np.asarray(surface.z, dtype=float)
    for start in range(n, len(px), MESH_CHUNK):
        stop = min(start + MESH_CHUNK, len(px))
        pz[start:stop] = surface.at_barycentric(owner[start:stop], bary[start:stop])
        if progress:
            progress(stop, len(px))
    if not np.all(np.isfinite(pz)):  # a scheme's failure, not the points': never write it
        raise ValueError(f"{int(np.sum(~np.isfinite(pz)))} mesh vertices evaluate to NaN or infinity; "
                         "cannot export the mesh")
    points = np.column_stack([px, py, pz])
    if len(points) < 2**31:
        faces = faces.astype(np.int32)  # what PLY and most viewers store
    return meshio.Mesh(points, [("triangle", faces)])


class StlOriginWarning(UserWarning):
    """Binary STL coordinates were written relative to an origin (said in the message and in
    the file's 80-byte header), because float32 cannot hold them as they are."""


#: float32 rounding (half an ulp, relative) and how much of the extent it may cost at most
FLOAT32_EPS = 2.0**-24
STL_TOLERANCE = 1e-5


def stl_origin(points: np.ndarray) -> np.ndarray:
    """The origin binary STL coordinates are written relative to: zero on each axis whose
    float32 rounding costs less than ``STL_TOLERANCE`` of the data's extent, otherwise a round
    number (the minimum rounded down to a multiple of the power of ten above the extent).

    Binary STL stores float32 (24-bit mantissa): at UTM coordinates, x ≈ 4.5e5 and
    y ≈ 5.2e6, y is rounded to 0.5 m and thin triangles flip. Relative to an origin near the
    data, the rounding is a fraction of the extent again.

    >>> stl_origin(np.array([[450123.0, 5200456.0, 12.0], [451100.0, 5201300.0, 30.0]])).tolist()
    [450000.0, 5200000.0, 0.0]
    """
    points = np.asarray(points, dtype=float)
    low, high = points.min(axis=0), points.max(axis=0)
    extent = max(float(np.max(high - low)), np.finfo(float).tiny)
    origin = np.zeros(points.shape[1])
    for axis in range(points.shape[1]):
        largest = max(abs(low[axis]), abs(high[axis]))
        if largest * FLOAT32_EPS <= STL_TOLERANCE * extent:
            continue
        step = 10.0 ** np.ceil(np.log10(extent))
        origin[axis] = np.floor(low[axis] / step) * step
    return origin


def flipped_in_float32(points: np.ndarray, faces: np.ndarray) -> int:
    """How many triangles change orientation (or collapse) when their vertices are rounded to
    float32: what a viewer of a binary STL would draw inside out."""
    def signed_area(p: np.ndarray) -> np.ndarray:
        a, b, c = (p[faces[:, k], :2].astype(float) for k in range(3))
        return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])

    exact = signed_area(points)
    rounded = signed_area(points.astype(np.float32))
    return int(np.count_nonzero(np.sign(rounded) != np.sign(exact)))


def write_mesh(path: str | Path, mesh: Any, file_format: str | None = None) -> str:
    """Write a triangle mesh as OBJ, STL, PLY or VTK (legacy), by ``file_format`` or suffix.

    Returns the format written. The file is complete or absent, never partial.

    STL is binary, and binary STL holds float32: where the coordinates are too large for
    their extent (UTM metres), they are written relative to :func:`stl_origin`, which a
    :class:`StlOriginWarning` and the file's header state (``origin x y z``). If triangles
    would still flip in float32, nothing is written and a ``ValueError`` says so.
    """
    import meshio

    name = (file_format or Path(path).suffix.lstrip(".")).lower()
    if name not in MESH_FORMATS:
        raise ValueError(f"unknown mesh format {name!r}: use one of {', '.join(MESH_FORMATS)}")
    header = None
    if name == "vtk":
        mesh = meshio.Mesh(mesh.points, mesh.cells, point_data={"z": mesh.points[:, 2].copy()})
    if name == "stl":
        mesh, header = _relative_for_stl(path, mesh)
    options = {"binary": True} if name == "stl" else {}  # binary STL: compact, what viewers expect
    with atomic_path(path, suffix=f".{name}") as temporary:
        meshio.write(temporary, mesh, file_format=MESH_FORMATS[name], **options)
        if header is not None:
            with open(temporary, "r+b") as handle:  # the 80-byte header says where the origin is
                handle.write(header)
        if name in ("obj", "ply"):
            _blank_timestamp(temporary)
    return name


#: meshio's OBJ and PLY writers stamp their comment line with ``datetime.now().isoformat()``
_TIMESTAMP = re.compile(rb", \d{4}-\d\d-\d\dT\d\d:\d\d:\d\d(\.\d+)?")


def _blank_timestamp(path: Path) -> None:
    """Blank the time meshio wrote into the file's first comment, so the same mesh gives the same
    bytes (a Makefile, a checked-in mesh). Overwritten with as many spaces, in place: the rest of
    a large file is not copied, and a comment may end in spaces in both formats."""
    with open(path, "r+b") as handle:
        head = handle.read(512)
        match = _TIMESTAMP.search(head)
        if match:
            handle.seek(match.start())
            handle.write(b" " * (match.end() - match.start()))


def _relative_for_stl(path: str | Path, mesh: Any) -> tuple[Any, bytes]:
    import meshio

    points = np.asarray(mesh.points, dtype=float)
    origin = stl_origin(points)
    if np.any(origin):
        points = points - origin
        shown = " ".join(f"{value:.17g}" for value in origin)
        warnings.warn(StlOriginWarning(
            f"{path}: binary STL holds float32, too coarse for these coordinates: written "
            f"relative to the origin {shown} (x y z; also in the file's header)"), stacklevel=3)
    faces = mesh.cells[0].data
    flipped = flipped_in_float32(points, faces)
    if flipped:
        raise ValueError(f"{path}: {flipped} of {len(faces)} triangles would flip in binary STL's float32 "
                         "coordinates; write .ply, .obj or .vtk instead (float64)")
    text = f"bezsurf surface; origin {' '.join(f'{value:.17g}' for value in origin)}"
    header = text.encode("ascii")[:79].ljust(79) + b"\n"
    return meshio.Mesh(points, mesh.cells), header
