"""``bezsurf dem``: a raster (DEM) of the surface through a survey, tile by tile on Dask.

The raster comes from :func:`engine.tiled.grid`: each tile is computed by a task that reads
only its points plus a halo and certifies that it equals the global surface there, so the
result is the surface :func:`engine.reconstruct` would build from all the points, evaluated at
the cell centres, without ever holding all the points in one process (for LAS/LAZ files, each
task reads only the files that touch its tile).
"""

from __future__ import annotations

import argparse
import errno
import os
import shutil
import sys
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from tui.cli import options

EXAMPLES = """\
examples:
  bezsurf dem --data scan.laz --cell 1 --out dem.tif           # GeoTIFF, CRS from the LAS header
  bezsurf dem --data 'tiles/*.laz' --cell 0.5 --out dem.zarr   # a directory of tiles, chunked output
  bezsurf dem --data points.csv --cell 2 --crs EPSG:25832 --out dem.tif
  bezsurf dem --data tiles/ --cell 1 --scheduler tcp://10.0.0.5:8786 --out dem.zarr

Nodes are cell centres (xmin + (i + 1/2) cell, ymax - (j + 1/2) cell), rows north up; nodes
outside the convex hull of all the points are NaN (nodata). Outputs by suffix: .tif (GeoTIFF),
.zarr (chunked like the tiles), .nc (netCDF), .npy (heights; x and y go to FILE.xy.npz beside
it). Every output is written whole or not at all.
"""

SUFFIXES = (".tif", ".tiff", ".zarr", ".nc", ".npy")


def bounds_spec(text: str) -> tuple[float, float, float, float]:
    """``--bounds XMIN,YMIN,XMAX,YMAX``."""
    parts = text.split(",")
    if len(parts) != 4:
        raise argparse.ArgumentTypeError(f"expected XMIN,YMIN,XMAX,YMAX, got {text!r}")
    convert = options.number()
    xmin, ymin, xmax, ymax = (convert(p) for p in parts)
    if xmax <= xmin or ymax <= ymin:
        raise argparse.ArgumentTypeError(f"expected XMIN < XMAX and YMIN < YMAX, got {text!r}")
    return xmin, ymin, xmax, ymax


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``dem`` sub-command."""
    p = subparsers.add_parser(
        "dem",
        help="a raster (DEM) of the surface, tile by tile on Dask",
        description="Grid the surface through the data at cell centres, tile by tile on Dask; "
        "the raster equals the global surface at every node, seams included.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--data", required=True, type=options.data_spec, metavar="PATH_OR_GLOB",
                   help="a data file, a directory or glob of files ('tiles/*.laz'), or a generated set "
                   "(halton:N, uniform:N, table1, with --function)")
    p.add_argument("--columns", metavar="X,Y,Z", help="columns of text files holding x, y, z")
    p.add_argument("--drop-nan", action="store_true", help="leave out rows with NaN or missing values")
    options.add_function(p)
    options.add_method(p)
    p.add_argument("--cell", required=True, type=options.number(positive=True), metavar="SIZE",
                   help="cell size (node spacing), in the data's units")
    options.add_output(p, required=True, help=f"output raster ({' '.join(SUFFIXES)})", directories=(".zarr",),
                       standard_output=False, force_help="replace an existing output raster; go ahead with a raster over 1 GiB in memory")
    p.add_argument("--bounds", type=bounds_spec, metavar="XMIN,YMIN,XMAX,YMAX",
                   help="raster extent [the points' bounding box]")
    p.add_argument("--tile", type=options.integer(16, 8192), default=None, metavar="NODES",
                   help="nodes along a side of a tile (one task) [256]")
    p.add_argument("--workers", type=options.integer(1, 1024), default=None, metavar="N",
                   help="processes of the local scheduler (threads for points held in memory: one .npy, a "
                   "generated set) [all cores]; not with --scheduler (the cluster's workers run the tiles)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a distributed scheduler, e.g. tcp://host:8786")
    p.add_argument("--crs", metavar="CRS", help="CRS of the output (EPSG:25832, WKT ...) [from the LAS/LAZ header]")
    p.add_argument("--rescale", action="store_true", help="scale x and y separately (different units)")
    options.add_duplicates(p)
    p.add_argument("--triangulator", choices=("qhull", "triangle"), default="qhull",
                   help="Delaunay backend: qhull, or Shewchuk's Triangle (faster; pip install triangle, "
                   "non-commercial licence) [qhull]")
    p.add_argument("--scratch", metavar="DIR",
                   help="where CSV/Parquet input is shuffled into blocks, removed after (on a cluster: storage "
                   "every worker reads) [the system's temporary directory; with --scheduler, beside --out]")
    p.add_argument("--quiet", action="store_true", help="no progress bar or messages")
    p.set_defaults(func=run_dem)


def run_dem(args: argparse.Namespace) -> int:
    out = Path(args.out)
    suffix = out.suffix.lower()
    if suffix not in SUFFIXES:
        raise options.UsageError(f"--out {args.out}: unknown raster format {suffix or '(none)'}; use {', '.join(SUFFIXES)}")
    if not (out.parent if str(out.parent) else Path(".")).is_dir():
        raise options.UsageError(f"--out {args.out}: directory {out.parent} does not exist")
    if args.workers is not None and args.scheduler:  # refused, not ignored: it would size nothing
        raise options.UsageError(f"--workers {args.workers} has no effect with --scheduler: the cluster's own workers "
                                 "run the tiles (size it where it is started, e.g. dask worker --nworkers N)")
    _check_not_an_input(args, out, suffix)
    _check_writable(out)
    crs = _check_crs(args.crs) if args.crs else None
    if crs and suffix == ".npy":  # said even with --quiet: the label the user asked for is nowhere
        print(f"bezsurf: warning: --crs {args.crs} is not recorded: a .npy raster (and its .xy.npz) carries no CRS; "
              "write .tif, .nc or .zarr to keep it", file=sys.stderr)
    import importlib.util

    # found, not imported: xarray (and pandas with it) loads later, while the workers start
    if any(importlib.util.find_spec(name) is None for name in ("dask", "xarray")):
        raise ValueError("bezsurf dem needs Dask and xarray: pip install 'bezsurf[scale]'")
    import contextlib

    import engine.tiled as tiled

    if args.scratch and not Path(args.scratch).is_dir():
        raise options.UsageError(f"--scratch {args.scratch}: no such directory")
    if args.scratch:  # its blocks are made after a whole pass over the points: a directory without room for them is said now
        _check_writable_directory(Path(args.scratch), f"--scratch {args.scratch}")
    if args.bounds is not None and not args.scheduler:  # the raster's size is known before any point is read
        from engine.tiled.plan import Layout

        _check_fits(Layout.make(args.bounds, args.cell, args.tile or tiled.DEFAULT_TILE), suffix, args.force, out, False)
    client = _client(args) if args.scheduler else None
    source = None
    try:
        # whether the cluster's workers write the raster into --out's directory themselves
        in_memory = client is not None and not _workers_share(client, out, suffix, args.quiet)
        if args.bounds is not None and client is not None:
            from engine.tiled.plan import Layout

            _check_fits(Layout.make(args.bounds, args.cell, args.tile or tiled.DEFAULT_TILE), suffix, args.force, out,
                        in_memory)
        scratch = args.scratch or (str(out.parent) if client is not None else None)
        # a cluster's workers run in directories of their own: every path they open is absolute
        source = _source(args, scratch=os.path.abspath(scratch) if scratch else None, absolute=client is not None)
        compute = None
        if client is not None:
            compute = lambda objs: client.gather(client.compute(list(objs)))  # noqa: E731
        from engine.background import run_beside
        from engine.tiled import local

        # what the raster needs (dask.array; xarray and pandas but for .npy: ~0.6 s) loads beside the passes
        run_beside(_import_raster_libraries, suffix != ".npy", name="bezsurf-imports")
        # tables: the passes on threads here, the tiles' workers starting beside them
        on_threads = _on_processes(args, source, client) and local.passes_on_threads(source)
        tiles = _local_scheduler(args, source, client, None if on_threads else _input_tasks(source))
        with tiles if on_threads else contextlib.nullcontext():
            with local.threads(args.workers) if on_threads else tiles:
                prepared = tiled.prepare(source, args.cell, args.bounds, args.tile or tiled.DEFAULT_TILE,
                                         args.estimator, args.scheme, args.rescale, crs, compute, args.triangulator,
                                         duplicates=options.engine_duplicates(args))
            source = prepared.source
            if args.bounds is None:  # with --bounds, this very layout was checked before any point was read
                _check_fits(prepared.layout, suffix, args.force, out, in_memory)
            _warn_if_relabelled(args.crs, crs, getattr(source, "crs", None))
            # fresh workers for the tiles (forked from the fork server) when the passes ran on processes:
            # they leave pyarrow's or laspy's libraries and buffers resident in theirs (measured at
            # 10⁶ points: 53 MiB at the start, 238 after the passes; a tile adds ~90)
            with contextlib.nullcontext() if on_threads else _local_scheduler(args, source, client, prepared.tiles):
                _tiles(args, tiled, prepared, client, out, suffix, in_memory)
    except ValueError as exc:
        raise _naming_the_data(args, exc) from None
    except BrokenProcessPool:  # a worker killed (the OOM killer, a signal): its tiles are lost with the pool
        raise ChildProcessError(f"a worker process died (killed by a signal, or the system ran out of memory), so "
                                f"{out} was not written; run again (with fewer --workers or a smaller --tile if "
                                "memory is short)") from None
    finally:
        if isinstance(source, tiled.BlockSource):
            source.cleanup()  # the shuffled blocks: gone whether the run succeeded or not
        if client is not None:
            client.close()
    if not args.quiet:
        _note(f"wrote {out}")
    return 0


#: how the engine's messages about the sites themselves begin (too few, collinear, repeated
#: with other values, near-duplicates): they name no file, so dem names --data before them
ABOUT_THE_SITES = ("need at least 3 sites", "all ", "duplicate sites", "cannot triangulate", "sites ")


def _naming_the_data(args: argparse.Namespace, exc: ValueError) -> ValueError:
    """``exc``, or a ValueError of its text after ``--data PATH:`` when it is about the sites of
    a file and names none ("need at least 3 sites to triangulate, got 2" said nothing of which
    input, and a duplicate's advice named the Python option)."""
    text = str(exc)
    if options.is_file_spec(args.data) and text.startswith(ABOUT_THE_SITES):
        # the engine's advice names its Python option; here it is the command's
        return ValueError(f"--data {args.data}: " + text.replace("(duplicates='mean')", "(--duplicates mean)"))
    return exc


#: bytes a node of a raster assembled in memory (.tif, .nc, .npy from a cluster): its tile, and
#: the joined raster (float64 each)
IN_MEMORY_NODE_BYTES = 16


def _check_fits(layout, suffix: str, force: bool, out: Path, cluster: bool) -> None:
    """Refuse, before any tile, a raster that cannot be written: from a cluster (assembled in this
    process's memory: ``.tif``, ``.nc``, ``.npy``) one larger than the free memory; on this
    machine (written by the tiles' tasks, :mod:`engine.tiled.spool`) one larger than the free
    space beside ``--out`` (a GeoTIFF's or netCDF's spool and the output: twice the raster).
    Without ``--force``, one over 1 GiB either way. ``.zarr`` is written chunk by chunk by the
    tiles' tasks, compressed, so its size is not known ahead: without ``--force``, one whose
    uncompressed size (its bound: heights compress little, 0.88 of it measured on a smooth
    terrain) is larger than the free space beside ``--out`` is refused; it was met, if at all,
    once chunks had been written for minutes."""
    from tui.cli import data_commands

    nodes = layout.nx * layout.ny
    what = f"a {layout.nx:,} × {layout.ny:,} raster"
    smaller = "raster (a larger --cell or smaller --bounds)"
    parent = out.parent if str(out.parent) else Path(".")
    if suffix == ".zarr":
        needed, free = nodes * 8, shutil.disk_usage(parent).free
        if needed > free and not force:
            raise ValueError(f"--out {out}: {what} takes up to {_bytes(needed)} uncompressed (Zarr compresses heights "
                             f"little), and {_bytes(free)} is free in {parent}: choose a smaller {smaller}, or add "
                             "--force to try (a full disk stops the run, its partial store removed)")
        return
    if cluster:
        data_commands.check_fits(nodes * IN_MEMORY_NODE_BYTES, f"{what} in memory", f"{smaller}, or write --out FILE.zarr "
                                 "(tile by tile)", force)
        return
    copies = 1 if suffix == ".npy" else 2
    needed = nodes * 8 * copies
    free = shutil.disk_usage(parent).free
    if needed > free:
        raise ValueError(f"--out {out}: {what} needs about {_bytes(needed)} on disk"
                         f"{' (its spool and the output)' if copies > 1 else ''}, and {_bytes(free)} is free "
                         f"in {parent}: choose a smaller {smaller}")
    if nodes * 8 > data_commands.BIG_BYTES and not force:
        raise ValueError(f"{what} needs about {nodes * 8 / 2**30:.1f} GiB and will take minutes: add --force to go "
                         f"ahead, or choose a smaller {smaller}")


def _bytes(count: int) -> str:
    """``count`` bytes in GiB, or MiB below one (a small disk said "needs 0.0 GiB, 0.0 GiB free")."""
    return f"{count / 2**30:.1f} GiB" if count >= 2**30 else f"{count / 2**20:.1f} MiB"


def _check_writable(out: Path) -> None:
    """Refuse, before any work, an output whose directory takes no new file (a read-only file
    system, /proc, /sys): the raster was computed whole and then refused (a .zarr's message
    named its temporary directory, not the target). A file is made there and removed."""
    _check_writable_directory(out.parent if str(out.parent) else Path("."), f"--out {out}", f".{out.name}.probe-")


def _check_writable_directory(directory: Path, option: str, prefix: str = ".bezsurf-probe-") -> None:
    """One line naming ``option`` if ``directory`` takes no new file (a file is made there and removed)."""
    import tempfile

    try:
        with tempfile.TemporaryFile(dir=directory, prefix=prefix):
            pass
    except OSError as exc:
        raise OSError(exc.errno, f"{option}: cannot write in {directory}: {exc.strerror or exc}") from None


def _sidecar(out: Path) -> Path:
    """Where a ``.npy`` raster's x and y go: ``FILE.xy.npz`` beside it."""
    return out.with_name(out.name[: -len(out.suffix)] + ".xy.npz")


def _check_not_an_input(args: argparse.Namespace, out: Path, suffix: str) -> None:
    """Refuse an output (or a ``.npy``'s sidecar) that is one of the files ``--data`` names
    through a glob or directory (the common check sees only a path given as it is), and an
    existing sidecar without ``--force``."""
    targets = [out, _sidecar(out)] if suffix == ".npy" else [out]
    if suffix == ".npy" and _sidecar(out).exists() and not args.force:
        raise options.UsageError(f"--out {args.out}: its coordinates go to {_sidecar(out)}, which exists: "
                                 "add --force to replace it")
    if not options.is_file_spec(args.data):
        return
    from engine.tiled.sources import expand_paths

    try:
        inputs = expand_paths(args.data)
    except (FileNotFoundError, OSError):  # reported, in its own words, where the data is read
        return
    for target in targets:
        if target.exists() and any(os.path.samefile(target, given) for given in inputs if os.path.exists(given)):
            raise options.UsageError(f"--out {args.out}: {target} is one of the input files of --data {args.data}; "
                                     "refusing to write over it")


def _tiles(args: argparse.Namespace, tiled, prepared, client, out: Path, suffix: str, in_memory: bool = False) -> None:
    """The raster's tiles, computed and written (a ``.npy`` without xarray: it needs no labels).

    The tile tasks write their blocks into a file themselves (:mod:`engine.tiled.spool`): the
    ``.npy`` output, or a spool beside ``--out`` that the GeoTIFF and netCDF writers read back
    one band of tiles at a time, so this process never holds the raster (it held every tile
    and their join: at 10⁸ points 1.5 of its 2 GiB) — on this machine, and on a cluster whose
    workers see ``--out``'s directory (:func:`_workers_share`). From a cluster that does not
    (``in_memory``), the tiles come back to be joined here. A Zarr is written chunk by chunk by
    the workers."""
    if not args.quiet:
        ny, nx = prepared.shape
        _note(f"{prepared.facts.count} points -> {nx} x {ny} raster in {prepared.tiles} tiles "
              f"({prepared.facts.estimator}, {prepared.facts.scheme})")
    if prepared.misses_the_points():  # said even with --quiet: a raster of nothing but NaN
        print("bezsurf: warning: every node of the raster lies outside the points' extent, so every value is "
              "NaN (check --bounds and --cell)", file=sys.stderr)
    progress = not args.quiet and sys.stderr.isatty()
    if not in_memory and suffix == ".npy":
        _write_npy_spooled(prepared, out, progress, client)
    elif not in_memory and suffix != ".zarr":
        with _spool(out, prepared) as path:
            _run_writes(prepared, path, 0, progress, client)
            dem = tiled.as_dataarray(prepared, data=_spool_module().read_back(prepared, path))
            _write(dem, out, suffix, prepared.crs, None, False, prepared.layout, spooled=True)
    elif suffix == ".npy":
        dem = tiled.as_dask_array(prepared, client)
        _write_npy(_run(dem, client, progress), prepared.layout.xs(), prepared.layout.ys(), out)
    else:
        _write(tiled.as_dataarray(prepared, client), out, suffix, prepared.crs, client, progress, prepared.layout)


def _workers_share(client, out: Path, suffix: str, quiet: bool) -> bool:
    """Whether every worker of the cluster sees ``--out``'s directory as this process does (a
    shared file system), so that the tiles' tasks can write the raster there themselves: a
    file of a random token is made there and each worker reads it back under the same
    (absolute) path. Workers that join later are assumed to see what these see.

    A ``.zarr``, whose chunks only the workers write, is refused when they do not (it was
    written into directories of the workers' own machines and renamed here with its chunks
    missing: a raster of NaN), and when there is no worker to ask (an adaptive cluster before
    its first task); the other formats then come back to this process to be joined in its
    memory, which is said (even with ``quiet``)."""
    import secrets

    from engine.tiled import stale

    def read_token(path: str) -> str | None:  # on a worker; nested: pickled by value, no import of this module there
        try:
            with open(path) as handle:
                return handle.read()
        except OSError:
            return None

    parent = (out.parent if str(out.parent) else Path(".")).absolute()
    token = secrets.token_hex(16)
    probe = parent / stale.owned_name(f".{out.name}.probe-", ".txt")
    try:
        probe.write_text(token)
        try:
            seen = client.run(read_token, str(probe))
        finally:
            probe.unlink(missing_ok=True)
    except OSError as exc:
        raise OSError(exc.errno, f"--out {out}: cannot write in {parent}: {exc.strerror or exc}") from None
    if seen and all(found == token for found in seen.values()):
        return True
    if not seen:  # an adaptive cluster starts its workers for the tasks: nothing to ask yet
        if suffix == ".zarr":  # written by workers that may not see it: renamed here with its chunks missing (NaN)
            raise ValueError(f"--out {out}: the cluster has no workers yet, so whether they see {parent} (they write "
                             "the Zarr's chunks there) cannot be checked: start a worker first (an adaptive cluster "
                             "with at least one), or write .tif, .nc or .npy (sent back and joined here)")
        print(f"bezsurf: warning: the cluster has no workers yet, so whether they see {parent} is not known; "
              "the raster comes back here and is joined in memory (16 bytes a node)", file=sys.stderr)
        return False
    blind = sum(found != token for found in seen.values())
    who = f"{blind} of the cluster's {len(seen)} workers do not"
    if suffix == ".zarr":
        raise ValueError(f"--out {out}: {who} see {parent} (its chunks are written by the workers): put --out on "
                         "storage they share with this process")
    print(f"bezsurf: warning: {who} see {parent} (no file system shared with this process), so the raster comes "
          "back here and is joined in memory (16 bytes a node); put --out on storage they share to keep it "
          "out of memory", file=sys.stderr)
    return False


def _spool_module():
    from engine.tiled import spool

    return spool


#: how the spool of a GeoTIFF or netCDF raster beside ``--out`` is named (:mod:`engine.tiled.stale`)
SPOOL_SUFFIX = ".raw"


class _spool:
    """A file beside ``out`` for the raster's float64 rows (:mod:`engine.tiled.spool`), its
    space reserved, removed at the end whatever happens; named after this process, so that the
    one a killed run left is removed by the next run there."""

    def __init__(self, out: Path, prepared):
        self.out, self.prepared = out, prepared

    def __enter__(self) -> str:
        import socket
        import tempfile

        from engine.tiled import stale

        parent = self.out.parent if str(self.out.parent) else Path(".")
        prefix = f".{self.out.name}.spool-"
        stale.remove_stale(parent, prefix, SPOOL_SUFFIX)
        ny, nx = self.prepared.shape
        try:
            fd, self.path = tempfile.mkstemp(prefix=f"{prefix}{socket.gethostname()}-{os.getpid()}-",
                                             suffix=SPOOL_SUFFIX, dir=parent)
            os.close(fd)
            _allocate(self.out, self.path, 0, ny * nx * _spool_module().NODE_BYTES)
        except OSError:
            self.__exit__(None, None, None)
            raise
        return self.path

    def __exit__(self, *exc) -> None:
        if getattr(self, "path", None):
            Path(self.path).unlink(missing_ok=True)


def _allocate(out: Path, path, offset: int, nbytes: int) -> None:
    """Reserve the raster's room in ``path`` before any tile: a disk without it is one line naming
    ``--out`` at once (it was found, if at all, after every tile had been computed)."""
    try:
        _spool_module().allocate(path, offset, nbytes)
    except OSError as exc:
        parent = out.parent if str(out.parent) else Path(".")
        raise OSError(exc.errno, f"--out {out}: cannot write the raster's {nbytes / 2**20:,.1f} MiB in {parent}: "
                      f"{exc.strerror or exc}") from None


def _run_writes(prepared, path, offset: int, progress: bool, client=None) -> None:
    """The tile tasks, each writing its block into ``path`` (:func:`engine.tiled.spool.write_tasks`),
    on the current local scheduler or on ``client``'s cluster (whose workers see ``path``:
    :func:`_workers_share`), with a progress bar on the terminal."""
    import contextlib

    import dask

    # absolute: a cluster's workers run in directories of their own
    tasks = _spool_module().write_tasks(prepared, os.path.abspath(path), offset, client)
    if client is not None:
        tasks = dask.optimize(*tasks)  # here, so the keys the workers run are known: what a stop waits for
        futures = client.compute(list(tasks), optimize_graph=False)
        try:
            if progress:
                from distributed import progress as show

                with contextlib.redirect_stdout(sys.stderr):  # distributed draws its bar on stdout
                    show(futures)
                print(file=sys.stderr)
            client.gather(futures)
        except BaseException:  # Ctrl-C, SIGTERM, a failed tile: no task may write once the file is removed
            _cancel_on_cluster(client, futures, {key for task in tasks for key in task.__dask_graph__()})
            raise
        return
    bar = contextlib.nullcontext()
    if progress:
        from dask.diagnostics import ProgressBar

        bar = ProgressBar(out=sys.stderr)
    with bar:
        dask.compute(*tasks)


def _write_npy_spooled(prepared, out: Path, progress: bool, client=None) -> None:
    """``.npy``: the header, then the tiles written into the file by their tasks (the very bytes
    ``numpy.save`` writes), atomically; the coordinates beside (``FILE.xy.npz``)."""
    import numpy as np

    from engine.io.atomic import atomic_path

    ny, nx = prepared.shape
    no_room = None
    try:
        with atomic_path(out) as tmp, atomic_path(_sidecar(out)) as tmp_xy:
            with open(tmp, "wb") as handle:
                np.lib.format.write_array_header_1_0(handle, {"descr": "<f8", "fortran_order": False, "shape": (ny, nx)})
                offset = handle.tell()
            try:
                _allocate(out, tmp, offset, ny * nx * _spool_module().NODE_BYTES)
            except OSError as exc:
                no_room = exc
                raise
            _run_writes(prepared, tmp, offset, progress, client)
            np.savez(tmp_xy, x=prepared.layout.xs(), y=prepared.layout.ys())
    except OSError:
        if no_room is not None:  # its own words: the two atomic paths prefixed it with both their names
            raise no_room from None
        raise


def _import_raster_libraries(labelled: bool) -> None:
    import dask.array  # noqa: F401

    if labelled:
        import xarray  # noqa: F401


def _note(text: str) -> None:
    print(f"bezsurf: {text}", file=sys.stderr)


def _check_crs(text: str) -> str:
    try:
        from pyproj import CRS

        return CRS.from_user_input(text).to_wkt()
    except ImportError:
        raise ValueError("--crs needs pyproj: pip install 'bezsurf[scale]'") from None
    except Exception as exc:  # pyproj's CRSError
        raise options.UsageError(f"--crs {text}: not a CRS pyproj knows ({str(exc).splitlines()[0]})") from None


def _warn_if_relabelled(given: str | None, wkt: str | None, files: str | None) -> None:
    """Warn (even with ``--quiet``) when ``--crs`` differs from the CRS in the LAS/LAZ headers: the
    raster is labelled with it, but the points are not reprojected."""
    if not (given and wkt and files):
        return
    from engine.tiled.sources import _same_crs, _short_crs

    if not _same_crs(wkt, files):
        print(f"bezsurf: warning: --crs {given} replaces the files' CRS ({_short_crs(files)}) in the raster's "
              "label; the points are not reprojected", file=sys.stderr)


def _client(args: argparse.Namespace):
    """A :class:`distributed.Client` on ``--scheduler``; one line (exit 2) if unreachable."""
    try:
        from distributed import Client
    except ImportError:
        raise ValueError("--scheduler needs dask.distributed: pip install 'bezsurf[scale]'") from None
    try:
        client = Client(args.scheduler, timeout="3s")
    except (OSError, TimeoutError, ValueError) as exc:
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise OSError(f"--scheduler {args.scheduler}: cannot connect ({reason})") from None
    if not args.quiet:
        _note(f"scheduler {args.scheduler}, {_dashboard(client)}")
    return client


def _dashboard(client) -> str:
    """The scheduler's dashboard link, if it answers there. distributed reports the port of the
    scheduler's HTTP server as its dashboard whether or not the dashboard runs on it (with
    ``dask scheduler --no-dashboard`` the link is ``http://host:8787/status`` all the same, and
    the page is a 404), so the link is asked for once before it is shown."""
    import urllib.error
    import urllib.request

    try:
        link = client.dashboard_link
    except (KeyError, AttributeError, ValueError):  # no HTTP server at all
        return "no dashboard"
    if not link:
        return "no dashboard"
    # the client reaches the scheduler directly, not through a web proxy: the page is asked for likewise
    opener = urllib.request.build_opener(urllib.request.ProxyHandler({}))
    try:
        with opener.open(link, timeout=DASHBOARD_TIMEOUT):
            return f"dashboard {link}"
    except urllib.error.HTTPError as exc:
        if exc.code == 404:
            return "no dashboard (the scheduler runs without one)"
        return f"dashboard {link} (it answers HTTP {exc.code})"
    except (urllib.error.URLError, OSError, ValueError):  # refused, unreachable from here, timed out
        return f"dashboard {link} (not answering from here)"


#: seconds to wait for the dashboard page before saying it does not answer
DASHBOARD_TIMEOUT = 2.0


def _input_tasks(source) -> int | None:
    """Tasks of a pass over the input when known before it (one a file), else ``None``."""
    paths = getattr(source, "paths", None)
    return len(paths) if paths else None


def _local_scheduler(args: argparse.Namespace, source, client, tasks: int | None = None):
    """Where the run computes without ``--scheduler``: on ``--workers`` processes started once
    (:func:`engine.tiled.local.processes`) when the tasks read their own points from files,
    but no more than the ``tasks`` there are (each started process costs a fork and the imports:
    ``--workers 32`` for two files and one tile took 25 s, 7 s with 2),
    on threads when the points are in this process; a scheduler set in dask's own
    configuration (``DASK_SCHEDULER=threads``, a dask config file) is kept."""
    import contextlib

    import dask

    from engine.tiled import local

    if client is not None:
        return contextlib.nullcontext()
    if dask.config.get("scheduler", None) is not None:
        return dask.config.set(num_workers=args.workers) if args.workers else contextlib.nullcontext()
    if _on_processes(args, source, client):
        workers = args.workers or os.cpu_count() or 1
        return local.processes(min(workers, tasks) if tasks else args.workers)
    return local.threads(args.workers)


def _on_processes(args: argparse.Namespace, source, client) -> bool:
    """Whether :func:`_local_scheduler` runs the tiles on worker processes."""
    import dask

    from engine.tiled import local

    return (client is None and dask.config.get("scheduler", None) is None and local.reads_by_itself(source)
            and (args.workers or os.cpu_count() or 1) > 1)


def _source(args: argparse.Namespace, scratch: str | None, absolute: bool = False):
    """What :func:`engine.tiled.prepare` reads: LAS/LAZ files stay on disk (each task reads the
    files touching its tile, or, where one is too large to read whole, the blocks of it that
    :mod:`engine.tiled.ranges` writes under ``scratch``), and so does one ``.npy`` array too large
    to read whole; CSV-like text and Parquet tables are partitioned with dask.dataframe
    (:mod:`engine.tiled.partition`); one other file or a generated set is read here."""
    import engine
    from engine.tiled.partition import TableSource, is_table
    from engine.tiled.ranges import too_large_file
    from engine.tiled.sources import FileReader, expand_paths, file_source

    if not options.is_file_spec(args.data):
        from engine.io import load_sites

        x, y, z = load_sites(args.data)
        if not args.function:
            raise ValueError(f"--data {args.data} is a generated site set without values: add --function NAME")
        return x, y, engine.functions()[args.function].sample(x, y)
    paths = expand_paths(args.data)
    if absolute:  # for workers whose working directory is not this one's (a cluster's)
        paths = [os.path.abspath(p) for p in paths]
    if is_table(paths):
        return TableSource(paths, args.columns, args.drop_nan, scratch=scratch)
    reader = FileReader(args.columns, args.drop_nan)
    if len(paths) == 1 and Path(paths[0]).suffix.lower() not in (".las", ".laz") and not too_large_file(paths[0]):
        return engine.tiled.ArraySource(*reader(paths[0]))
    # scratch: where a LAS/LAZ or .npy file too large to read whole is cut into blocks (on a cluster,
    # beside --out unless --scratch says: without it each task read the whole file, 24 GB at 10⁹
    # points; a .npy was read whole here, then sorted by bin in copies)
    return file_source(paths, reader, crs=args.crs, scratch=scratch)


def _write(dem, out: Path, suffix: str, crs: str | None, client, progress: bool, layout, spooled: bool = False) -> None:
    """Compute and write the raster atomically (a temporary beside ``out``, then a rename);
    ``spooled``: ``dem`` reads computed values back from a spool, written one band at a time."""
    import numpy as np

    from engine.io.atomic import atomic_path

    geotiff = suffix in (".tif", ".tiff")
    if crs or geotiff:
        import rioxarray  # noqa: F401  (registers the .rio accessor)
        from affine import Affine

        if crs:
            dem = dem.rio.write_crs(crs)
        # the layout's own transform: rioxarray derives one from the coordinates, which for a single
        # row or column is the identity (origin 0, 0 and 1 × 1 pixels), and is rounded at 1e12
        dem = dem.rio.write_transform(Affine(layout.cell, 0.0, layout.xmin, 0.0, -layout.cell, layout.ymax))
    if suffix == ".zarr":  # chunk by chunk: never the whole raster in memory
        import warnings

        with _atomic_directory(out) as tmp, warnings.catch_warnings():
            # zarr 3 warns that consolidated metadata is not in its spec yet; xarray reads it fast
            warnings.filterwarnings("ignore", message="Consolidated metadata", category=UserWarning)
            _run(dem.to_dataset(name="z").to_zarr(tmp, mode="w", compute=False), client, progress)
        return
    if spooled:
        _write_bands(dem, out, geotiff)
        return
    values = _run(dem.data, client, progress)
    dem = dem.copy(data=values)
    if geotiff:
        import warnings

        with atomic_path(out) as tmp, warnings.catch_warnings():
            # rioxarray's own use of Affine's old * operator: not the user's to act on
            warnings.filterwarnings("ignore", category=PendingDeprecationWarning)
            dem.rio.write_nodata(np.nan, inplace=True).rio.to_raster(tmp, dtype="float64", recalc_transform=False)
    elif suffix == ".nc":
        with atomic_path(out) as tmp:
            dem.to_netcdf(tmp)
    else:
        _write_npy(values, dem.x.values, dem.y.values, out)


def _write_bands(dem, out: Path, geotiff: bool) -> None:
    """A GeoTIFF or netCDF of ``dem`` read from its spool band by band (dask's synchronous
    scheduler, here: one band in memory at a time), atomically."""
    import threading
    import warnings

    import dask
    import dask.local
    import numpy as np

    from engine.io.atomic import atomic_path

    # the function, not its name "synchronous": with --scheduler the command's client is active
    # here, and dask up to 2024.8 warns on stderr of any single-machine scheduler chosen by name
    # then ("Running on a single-machine scheduler when a distributed client is active ...")
    with atomic_path(out) as tmp, dask.config.set(scheduler=dask.local.get_sync):
        if geotiff:
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", category=PendingDeprecationWarning)  # as in _write
                # a lock: rioxarray then stores the dask array window by window, not all at once
                dem.rio.write_nodata(np.nan, inplace=True).rio.to_raster(tmp, dtype="float64", recalc_transform=False,
                                                                         lock=threading.Lock())
        else:
            dem.to_netcdf(tmp)


def _write_npy(values, xs, ys, out: Path) -> None:
    """``.npy``: the heights, atomically; the coordinates beside them (``FILE.xy.npz``)."""
    import numpy as np

    from engine.io.atomic import atomic_path

    sidecar = _sidecar(out)
    with atomic_path(out) as tmp, atomic_path(sidecar) as tmp_xy:
        np.save(tmp, values)
        np.savez(tmp_xy, x=xs, y=ys)


def _run(lazy, client, progress: bool):
    """Compute ``lazy`` (a dask collection), with a progress bar on the terminal."""
    import dask

    if client is not None:
        # optimised here, so the keys the workers run are known: what a stop waits for (below)
        (lazy,) = dask.optimize(lazy)
        future = client.compute(lazy, optimize_graph=False)
        try:
            if progress:
                import contextlib

                from distributed import progress as show

                with contextlib.redirect_stdout(sys.stderr):  # distributed draws its bar on stdout
                    show(future)
                print(file=sys.stderr)
            return future.result()
        except BaseException:  # Ctrl-C, SIGTERM, a failed tile
            _cancel_on_cluster(client, future, set(lazy.__dask_graph__()))
            raise
    import contextlib

    import dask.array as da

    bar = contextlib.nullcontext()
    if progress:
        from dask.diagnostics import ProgressBar

        bar = ProgressBar(out=sys.stderr)
    with bar:
        if not isinstance(lazy, da.Array):  # a store (Zarr): each worker writes its chunks
            return dask.compute(lazy)[0]
        # the tiles come back one by one and are joined here: dask's own final concatenation
        # would run in a worker, which then holds the whole raster (twice) and sends it back
        tiles = lazy.to_delayed()
        values = dask.compute(*tiles.ravel())
    import numpy as np

    return np.block([list(values[r * tiles.shape[1] : (r + 1) * tiles.shape[1]]) for r in range(tiles.shape[0])])


def _cancel_on_cluster(client, future, keys: set) -> None:
    """Cancel a computation on a cluster and wait until its workers have stopped running its
    tasks. Cancelling only forgets the tasks: those running go on, and a Zarr's store tasks
    would write their chunks after the temporary directory was removed, leaving a hidden
    partial raster beside the target (found with a LocalCluster)."""
    import time

    def executing_keys(dask_worker) -> list:  # nested: pickled by value, no import of this module on the worker
        return [task.key for task in dask_worker.state.executing]

    try:
        client.cancel(future)
        deadline = time.monotonic() + CANCEL_WAIT
        while time.monotonic() < deadline:
            running = client.run(executing_keys)
            if not any(key in keys for found in running.values() for key in found):
                return
            time.sleep(0.05)
        print(f"bezsurf: warning: the cluster still runs tasks of this raster after {CANCEL_WAIT:.0f} s; they may "
              "leave a temporary beside --out (removed by the next run there)", file=sys.stderr)
    except (OSError, TimeoutError):  # the scheduler went away: nothing left to wait for there
        return


#: seconds a stopped run waits for the cluster's running tasks to end (a tile takes about one)
CANCEL_WAIT = 60.0


def _drain_local_pool() -> None:
    """Wait for the tasks running on the local worker processes, if any (the pending ones are
    cancelled): the pool of :func:`engine.tiled.local.processes`, whose own exit shuts it down
    again (a no-op then)."""
    from concurrent.futures import Executor

    import dask

    pool = dask.config.get("pool", None)
    if isinstance(pool, Executor):
        pool.shutdown(wait=True, cancel_futures=True)


#: errors of a write that found no room (a full disk, a quota, a file-size limit)
OUT_OF_ROOM = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG})


class _atomic_directory:
    """Like :func:`engine.io.atomic.atomic_path`, for outputs that are directories (Zarr): write
    into a temporary directory beside the target, then swap it in (the old one, if any, is
    moved aside first and removed once the new one is in place). The temporaries are named
    after this process (:mod:`engine.tiled.stale`): those a killed run left are removed first."""

    def __init__(self, path: Path):
        self.path = path

    def __enter__(self) -> Path:
        from engine.tiled import stale

        parent = self.path.parent if str(self.path.parent) else Path(".")
        try:
            stale.remove_stale(parent, f".{self.path.name}.old-", self.path.suffix)
            self.tmp = Path(stale.make_directory(parent, f".{self.path.name}.tmp-", self.path.suffix))
        except OSError as exc:  # the target's name, not the temporary's
            raise OSError(exc.errno, f"--out {self.path}: cannot write in {parent}: {exc.strerror or exc}") from None
        return self.tmp

    def __exit__(self, kind, value, traceback) -> None:
        if kind is not None:
            # the worker processes write the chunks: the tasks running when the run stopped (Ctrl-C,
            # SIGTERM, a failed tile) would write theirs into it after its removal, leaving a hidden
            # partial raster; the pool (engine.tiled.local.processes) finishes them first
            _drain_local_pool()
            shutil.rmtree(self.tmp, ignore_errors=True)
            if isinstance(value, OSError) and value.errno in OUT_OF_ROOM:
                # a chunk's write found the disk full: said naming --out (it was "No space left on
                # device" and nothing else); a Zarr's compressed size is not known ahead, so not reserved
                parent = self.path.parent if str(self.path.parent) else Path(".")
                raise OSError(value.errno, f"--out {self.path}: cannot write in {parent}: "
                                           f"{value.strerror or os.strerror(value.errno)}") from None
            return
        from engine.tiled import stale

        old = None
        if self.path.exists():
            old = self.path.with_name(stale.owned_name(f".{self.path.name}.old-", self.path.suffix))
            os.replace(self.path, old)
        os.replace(self.tmp, self.path)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True) if old.is_dir() else old.unlink()
