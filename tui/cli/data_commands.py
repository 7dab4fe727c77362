"""``bezsurf eval``, ``bezsurf grid``, ``bezsurf export``: a surface from a data file, used headless.

All three read the data with :func:`engine.load` (``--columns``, ``--drop-nan``), build the
surface with :func:`engine.reconstruct` (``--estimator``, ``--scheme``, ``--rescale``,
``--duplicates``) and write their output atomically (never a partial file).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import warnings

from tui.cli import options, progress
from tui.cli.progress import Reporter

#: data files larger than this get a reading bar (on a terminal)
LARGE_FILE_BYTES = 20 * 1024 * 1024

EVAL_EXAMPLES = """\
examples:
  bezsurf eval --data scan.csv --at queries.csv                  # CSV x,y,z on stdout
  bezsurf eval --data scan.csv --at queries.csv --gradient --out values.csv
  bezsurf eval --data survey.txt --columns east,north,height --at q.csv
  bezsurf eval --data halton:200 --function franke --at q.csv    # generated sites

Query points outside the convex hull of the data get NaN; their count is printed on stderr.
The query file takes the same formats as --data (columns x,y by name, or the first two;
--at-columns east,north chooses others).
"""

GRID_EXAMPLES = """\
examples:
  bezsurf grid --data scan.csv --size 200,100 --out grid.csv     # rows x,y,z (x fastest)
  bezsurf grid --data scan.csv --size 256 --out z.npy            # the (ny, nx) array only
  bezsurf grid --data scan.ply --size 101,101 --bbox 0,1,0,1 --gradient --out grid.npz

Nodes outside the convex hull of the data are NaN. .npz holds x (nx,), y (ny,), z (ny, nx)
and, with --gradient, gx and gy.
"""

EXPORT_EXAMPLES = """\
examples:
  bezsurf export --data scan.csv --out surface.obj               # format from the suffix
  bezsurf export --data scan.csv --format stl --resolution 8 --out surface.stl
  bezsurf export --data points.npy --format vtk --out surface.vtk

Each Delaunay triangle of the data is split into RESOLUTION² triangles (edges cut into
RESOLUTION parts); the mesh covers the convex hull exactly and passes through the data.
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``eval``, ``grid`` and ``export`` sub-commands."""
    p = surface_command(subparsers, "eval", run_eval, EVAL_EXAMPLES, help="surface values (and gradients) at query points",
                        description="Evaluate the surface through the data at the points of a query file.")
    p.add_argument("--at", required=True, metavar="QUERY", help="file of query points (columns x, y); - for standard input")
    options.add_input_check(p, "at", "--at")
    p.add_argument("--at-columns", metavar="X,Y", help="columns of the query file holding x, y: header names or "
                   "0-based indices (default: x,y by name, or the first two)")
    options.add_output(p, metavar="OUT.csv", help="write the CSV here instead of standard output", what="the values")
    p.add_argument("--gradient", action="store_true", help="add columns gx, gy (the surface gradient)")

    p = surface_command(subparsers, "grid", run_grid, GRID_EXAMPLES, help="surface on a regular grid (CSV, NPY or NPZ)",
                        description="Evaluate the surface through the data on a regular grid of NX x NY nodes.")
    p.add_argument("--size", required=True, type=_size, metavar="NX,NY", help="nodes along x and y (N means N,N)")
    p.add_argument("--bbox", type=_bbox, metavar="XMIN,XMAX,YMIN,YMAX",
                   help="grid extent (default: the data's bounding box)")
    options.add_output(p, required=True, metavar="OUT", help="output file: .csv, .npy or .npz (CSV where there is no suffix)",
                       what="the grid")
    p.add_argument("--gradient", action="store_true", help="also write gx, gy (CSV and NPZ)")

    p = surface_command(subparsers, "export", run_export, EXPORT_EXAMPLES,
                        help="triangle mesh of the surface (OBJ, STL, PLY, VTK)",
                        description="Write the surface through the data as a triangle mesh, via meshio.")
    p.add_argument("--format", choices=("obj", "stl", "ply", "vtk"), help="mesh format (default: from --out)")
    p.add_argument("--resolution", type=options.integer(1), default=4, metavar="N",
                   help="split each triangle edge in N [4]")
    options.add_output(p, required=True, help="output mesh file: .obj, .stl, .ply or .vtk (or give --format)",
                       what="the mesh")


def surface_command(subparsers: argparse._SubParsersAction, name: str, run, epilog: str, *, help: str,
                    description: str) -> argparse.ArgumentParser:
    """A command building a surface from ``--data`` (see :func:`add_surface_options`)."""
    parser = options.add_command(subparsers, name, run, epilog, help=help, description=description)
    add_surface_options(parser)
    options.add_quiet(parser)
    return parser


def add_surface_options(parser: argparse.ArgumentParser) -> None:
    """``--data`` (required: these commands have no default data) and how to build the surface."""
    options.add_data(parser, default=None, required=True)
    options.add_function(parser)
    options.add_method(parser)
    parser.add_argument("--rescale", action="store_true", help="scale x and y separately (different units)")
    options.add_duplicates(parser)


def build_surface(args: argparse.Namespace, reporter: Reporter | None = None):
    """The surface through the sites ``args`` names (file or generated set + ``--function``),
    with a bar while a large file is read and a spinner while a large surface is built."""
    import engine
    from engine.io import load_sites

    reporter = reporter or progress.for_args(args)
    with reporter.task(f"reading {os.path.basename(args.data)}") as update:
        x, y, z = load_sites(args.data, columns=args.columns, drop_nan=args.drop_nan, report=_noted(reporter),
                             progress=update if _large_file(args.data) else None)
    if args.function:  # options.check refused --function with a data file
        z = engine.functions()[args.function].sample(x, y)
    elif z is None:
        raise ValueError(f"{args.data} is a generated site set without values: add --function NAME (e.g. franke)")
    big = len(x) >= progress.LARGE_SITES
    try:
        with reporter.stage(f"building the surface from {len(x)} sites") if big else contextlib.nullcontext(), \
                warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            surf = engine.reconstruct(x, y, z, estimator=args.estimator, scheme=args.scheme, rescale=args.rescale,
                                      duplicates=options.engine_duplicates(args))
    except ValueError as exc:
        raise ValueError(f"{args.data}: {_for_the_command_line(exc, x, y, z, args)}") from None
    for warning in caught:  # as they came, the engine's merged repeats named as the file's user knows them
        warnings.warn(_warning_for_the_command_line(warning.message, x, y, z, args), stacklevel=2)
    return surf


def _warning_for_the_command_line(message: Warning, x, y, z, args: argparse.Namespace) -> Warning:
    """The engine names the repeats it merged by index, which counts the sites it was given
    (not the file's lines, and not even its rows after ``--drop-nan``): for a file they are
    named by their (x, y), as :func:`_for_the_command_line` names conflicting ones."""
    from engine.validation import DuplicateSitesWarning, merge_duplicates

    if not (isinstance(message, DuplicateSitesWarning) and "(indices " in str(message)
            and options.is_file_spec(args.data)):
        return message
    with warnings.catch_warnings(record=True) as again:
        warnings.simplefilter("always")
        try:
            merge_duplicates(x, y, z, by_position=True)
        except ValueError:
            return message
    return next((w.message for w in again if isinstance(w.message, DuplicateSitesWarning)), message)


def _for_the_command_line(exc: ValueError, x, y, z, args: argparse.Namespace) -> str:
    """The engine's message about a file's sites, as the command line's user can act on it.

    The engine names conflicting duplicates by index, which counts the sites it was given:
    after ``--drop-nan`` those are no longer the file's rows (index 0 was the file's second row
    when its first was dropped). The sites are named by their (x, y) instead, found in any
    format, and the remedy is spelled as the option (``--duplicates mean``)."""
    message = str(exc)
    if options.is_file_spec(args.data) and message.startswith("duplicate sites with different values: indices"):
        from engine.validation import merge_duplicates

        try:
            merge_duplicates(x, y, z, by_position=True)
        except ValueError as by_position:
            message = str(by_position)
    return message.replace("(duplicates='mean')", "(--duplicates mean)")


def _noted(reporter: Reporter):
    """``reporter.note``, naming a spooled standard input ``<stdin>`` (:func:`tui.cli.common.shown`)."""
    from tui.cli.common import shown

    return lambda text: reporter.note(shown(text))


def _large_file(spec: str) -> bool:
    """A data file big enough to deserve a reading bar (smaller ones are read in a blink)."""
    return options.is_file_spec(spec) and os.path.getsize(spec) > LARGE_FILE_BYTES


def run_eval(args: argparse.Namespace) -> int:
    from engine.io import load_xy
    from engine.io.export import write_table

    import numpy as np

    if args.out and args.out != "-" and not args.out.lower().endswith((".csv", ".txt")):
        from engine.io.atomic import is_special

        if not is_special(args.out):  # /dev/stdout, a FIFO: written into as they are
            raise ValueError(f"{args.out}: eval writes CSV: give --out a name ending in .csv or .txt, "
                             "or - for standard output")
    reporter = progress.for_args(args)
    surf = build_surface(args, reporter)
    if args.at == "-":  # after the data were read: --data - and --at - are refused there
        args.at = options.spool_standard_input(args, "--at")
    elif options.is_pipe(args.at):  # --at <(...)
        args.at = options.spool_pipe(args, args.at)
    qx, qy = load_xy(args.at, columns=args.at_columns, drop_nan=args.drop_nan, report=_noted(reporter))
    table = {"x": qx, "y": qy, "z": surf(qx, qy)}
    if args.gradient:
        table["gx"], table["gy"] = surf.gradient(qx, qy)
    outside = int(np.isnan(table["z"]).sum())
    if outside:
        reporter.note(f"{outside} of {len(qx)} query points are outside the convex hull of the data: their values are NaN")
    if args.out and args.out != "-":
        write_table(args.out, table)
        reporter.note(f"wrote {len(qx)} values to {args.out}")
        return 0
    try:
        write_table(sys.stdout, table)
        sys.stdout.flush()
    except BrokenPipeError:  # `bezsurf eval ... | head`: main ends quietly with 141, as grid does
        raise
    except OSError as exc:  # a full disk behind the redirection
        raise OSError(exc.errno, f"standard output: cannot write: {exc.strerror or exc}") from None
    return 0


#: grid nodes evaluated at a time (whole rows): the unit of the grid's progress bar
GRID_CHUNK_NODES = 1 << 18


def run_grid(args: argparse.Namespace) -> int:
    import numpy as np

    from engine.io.atomic import is_special
    from engine.io.export import grid_axes, write_grid

    suffixed = args.out.lower().endswith((".csv", ".npy", ".npz"))
    as_text = args.out == "-" or is_special(args.out) and not suffixed  # stdout, /dev/stdout, a FIFO: CSV
    if not as_text and not suffixed:
        raise ValueError(f"{args.out}: grid output must end in .csv, .npy or .npz")
    if args.gradient and args.out.lower().endswith(".npy"):
        raise ValueError(f"{args.out}: a .npy file holds z alone; write --gradient to .npz or .csv")
    nodes = args.size[0] * args.size[1]
    check_fits(nodes * 8 * (3 if args.gradient else 1) * (3 if as_text or args.out.lower().endswith(".csv") else 1),
               f"a {args.size[0]} x {args.size[1]} grid", "--size", args.force)
    reporter = progress.for_args(args)
    surf = build_surface(args, reporter)
    xs, ys = grid_axes(args.bbox or surf.bounds, args.size)
    layers = np.empty((3 if args.gradient else 1, len(ys), len(xs)))
    rows = max(1, GRID_CHUNK_NODES // len(xs))
    # by blocks of whole rows, bar or not (so the output never depends on the terminal); the
    # values are those of one surf.grid call, to rounding at nodes on shared edges
    with reporter.task(f"evaluating a {len(xs)} x {len(ys)} grid", total=len(ys)) as update:
        for start in range(0, len(ys), rows):
            block = ys[start : start + rows]
            layers[:, start : start + len(block)] = surf.grid_gradient(xs, block) if args.gradient \
                else surf.grid(xs, block)[None]
            update(start + len(block))
    gradient = (layers[1], layers[2]) if args.gradient else None
    with reporter.stage(f"writing {args.out}"):
        write_grid(args.out, xs, ys, layers[0], gradient=gradient, file_format="csv" if as_text else None)
    outside = int(np.isnan(layers[0]).sum())
    note = f" ({outside} nodes outside the convex hull are NaN)" if outside else ""
    reporter.note(f"wrote a {len(xs)} x {len(ys)} grid to {args.out}{note}")
    return 0


def run_export(args: argparse.Namespace) -> int:
    from engine.io.export import surface_mesh, write_mesh

    suffix = args.out.rsplit(".", 1)[-1].lower() if "." in os.path.basename(args.out) else ""
    name = args.format or suffix
    if name not in ("obj", "stl", "ply", "vtk"):
        raise ValueError(f"{args.out}: give --format obj|stl|ply|vtk or an output file with one of those suffixes")
    if args.format and suffix and suffix != args.format:
        raise ValueError(f"--format {args.format} does not match the suffix of {args.out}")
    reporter = progress.for_args(args)
    surf = build_surface(args, reporter)
    # per sub-triangle: about half a vertex (x, y, z, barycentrics, owner: ~72 bytes) and a face
    check_fits(surf.triangulation.ntriangles * args.resolution**2 * 100,
               f"a mesh of {_count(surf.triangulation.ntriangles * args.resolution**2)} triangles", "--resolution",
               args.force)
    with reporter.task("evaluating the mesh vertices") as update:
        mesh = surface_mesh(surf, args.resolution, progress=update)
    with reporter.stage(f"writing {args.out}"):
        write_mesh(args.out, mesh, name)
    ntri = len(mesh.cells[0].data)
    reporter.note(f"wrote {len(mesh.points)} vertices and {ntri} triangles to {args.out} ({name})")
    return 0


#: work estimated to need more memory than this is "big": it runs only with --force, since it
#: takes minutes and most of the machine (a mistyped --resolution 500 ran for 10 minutes)
BIG_BYTES = 1 << 30


def check_fits(nbytes: int, what: str, option: str, force: bool = False) -> None:
    """Refuse, before any work, what cannot fit in the memory available now, and what merely
    is big (over :data:`BIG_BYTES`) unless ``force`` (one line each)."""
    try:
        available = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # not a POSIX system: no estimate
        available = None
    if available is not None and nbytes > available:
        raise ValueError(f"{what} needs about {_gib(nbytes)} GiB, and {available / 2**30:.1f} GiB "
                         f"of memory is free: choose a smaller {option}")
    if nbytes > BIG_BYTES and not force:
        raise ValueError(f"{what} needs about {_gib(nbytes)} GiB and will take minutes: "
                         f"add --force to go ahead, or choose a smaller {option}")



def _gib(nbytes: int) -> str:
    """A size in GiB as a person reads it: ``74.5``, or ``4.47e+15`` (not "4470348358154297.0").

    >>> _gib(80 * 2**30), _gib(48 * 10**23)
    ('80.0', '4.47e+15')
    """
    gib = nbytes / 2**30
    return f"{gib:.1f}" if gib < 1e6 else f"{gib:.3g}"


def _count(n: int) -> str:
    """A count as a person reads it: ``512``, or ``4.9e+41`` (a mistyped --resolution's 42 digits)."""
    return str(n) if n < 10**12 else f"{n:.2g}"


def _size(text: str) -> tuple[int, int]:
    parts = [p.strip() for p in text.split(",")]
    try:
        values = [int(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected NX,NY (integers), got {text!r}") from None
    if len(values) == 1:
        values *= 2
    if len(values) != 2 or min(values) < 2:
        raise argparse.ArgumentTypeError(f"expected NX,NY with both at least 2, got {text!r}")
    return values[0], values[1]


def _bbox(text: str) -> tuple[float, float, float, float]:
    try:
        values = [float(p) for p in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected XMIN,XMAX,YMIN,YMAX (numbers), got {text!r}") from None
    if len(values) == 4 and not all(math.isfinite(v) for v in (values[1] - values[0], values[3] - values[2])):
        # inf or NaN in a bound, or a span like -1e308..1e308 that overflows: no grid spacing
        raise argparse.ArgumentTypeError(f"expected XMIN,XMAX,YMIN,YMAX with finite extents "
                                         f"(XMAX - XMIN and YMAX - YMIN), got {text!r}")
    if len(values) != 4 or not (values[0] < values[1] and values[2] < values[3]):
        raise argparse.ArgumentTypeError(f"expected XMIN,XMAX,YMIN,YMAX with XMIN < XMAX and YMIN < YMAX, got {text!r}")
    return values[0], values[1], values[2], values[3]
