"""``bezsurf plot VIEW``: draw one of the app's five views without the app.

The picture comes from the same renderer as the terminal app (``tui.render``), at the size
asked for: coloured text on a terminal, plain text when piped or saved as ``.txt``, a coloured
HTML page for ``.html``, and publication figures through matplotlib for ``.png``/``.svg``/
``.pdf`` (the ``figures`` extra).
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys

from tui.cli import options

VIEWS = ("triplot", "trimesh", "mesh", "surf", "contour")
TEXT_SUFFIXES = (".txt", ".html", ".htm")
FIGURE_SUFFIXES = (".png", ".svg", ".pdf")
#: the zoom factors the app's + and - keys reach (:data:`tui.render.camera.MIN_ZOOM`, ``MAX_ZOOM``;
#: not imported: ``bezsurf --help`` loads no numpy) and the elevations there are (MATLAB's
#: ``view``): a value outside was quietly drawn at the nearest one (``--zoom 100`` as 8)
ZOOM_RANGE = (0.25, 8.0)
ELEVATION_RANGE = (-90.0, 90.0)

EPILOG = """examples:
  bezsurf plot surf                                  # franke on table1, in the terminal
  bezsurf plot trimesh --function cliff --azimuth 30 --elevation 45
  bezsurf plot contour --data halton:500 --size 120x40 --out contour.txt
  bezsurf plot mesh --data scan.csv --out mesh.html  # z from the file
  bezsurf plot surf --out surf.png                   # matplotlib figure (figures extra)
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = options.add_command(subparsers, "plot", run, EPILOG, description=__doc__,
                                 help="draw a view (triplot, trimesh, mesh, surf, contour) as text, HTML or a figure")
    parser.add_argument("view", choices=VIEWS, help="what to draw")
    options.add_data(parser)
    options.add_duplicates(parser)
    options.add_function(parser)
    options.add_method(parser)
    parser.add_argument("--size", default=None, metavar="WxH",
                        help="picture size in characters [the terminal's, or 100x40 when not a terminal]")
    parser.add_argument("--azimuth", type=options.number(), default=-37.5, metavar="DEG",
                        help="3-D view azimuth in degrees [-37.5]")
    parser.add_argument("--elevation", type=within(*ELEVATION_RANGE), default=30.0, metavar="DEG",
                        help="3-D view elevation in degrees, from -90 to 90 [30]")
    parser.add_argument("--zoom", type=within(*ZOOM_RANGE), default=1.0, metavar="FACTOR",
                        help="3-D zoom factor of the text views, from 0.25 to 8 (as the app's + and - keys) [1]")
    # the app's l and a keys, which its 3-D panes name in their border ("· unlit · aspect
    # kept"): without these that view could not be drawn again here
    parser.add_argument("--light", choices=("on", "off"), default="on",
                        help="surf's headlight in the text views, as the app's l key [on]")
    parser.add_argument("--aspect", choices=("fill", "keep"), default="fill",
                        help="3-D text views: stretch the box to fill the picture, or keep its proportions, "
                        "as the app's a key [fill]")
    options.add_grid(parser, default=None, largest=500, help="grid nodes per axis for mesh, surf and contour "
                     "[on text: follows --size; 60 on figures]")
    parser.add_argument("--theme", choices=("dark", "light"), default="dark", help="colours for a dark or light background [dark]")
    parser.add_argument("--color", choices=("auto", "always", "never"), default="auto",
                        help="ANSI colours on standard output [auto: when it is a terminal]")
    options.add_output(parser, help="write to FILE.txt (plain text), FILE.html, or FILE.png/.svg/.pdf "
                       "instead of standard output", what="the picture")


def within(low: float, high: float):
    """A ``type=`` converter for finite numbers in ``[low, high]`` (one line otherwise); for a
    positive range, what is not positive is told so first, as ``options.number`` says it."""
    finite = options.number(positive=low > 0)

    def convert(text: str) -> float:
        value = finite(text)
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"expected a number from {low:g} to {high:g}, got {text!r}")
        return value

    return convert


def parse_size(text: str | None) -> tuple[int, int]:
    """``"120x40"`` -> (120, 40); default: the terminal size (100x40 if there is none).

    The smallest picture is the renderer's (:data:`tui.render.draw.MIN_WIDTH` x
    ``MIN_HEIGHT``): it draws nothing smaller, so a terminal narrower than that is told so
    (a picture wider than the terminal wrapped into a jumble of half rows)."""
    from tui.render.draw import MIN_HEIGHT, MIN_WIDTH

    if text is None:
        if sys.stdout.isatty():
            size = shutil.get_terminal_size((100, 40))
            w, h = size.columns, size.lines - 1  # the prompt's row stays on screen
            if w < MIN_WIDTH or h < MIN_HEIGHT:
                raise ValueError(f"the terminal is {size.columns}x{size.lines} characters: a picture needs at "
                                 f"least {MIN_WIDTH}x{MIN_HEIGHT + 1}; make it larger, or give --size WxH "
                                 "(and --out FILE)")
            return w, h
        return 100, 40
    try:
        w, h = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"--size must look like 120x40 (columns x rows), got {text!r}") from None
    if w < MIN_WIDTH or h < MIN_HEIGHT:
        raise ValueError(f"--size {text} is too small: at least {MIN_WIDTH}x{MIN_HEIGHT} characters")
    if w > 2000 or h > 1000:
        raise ValueError(f"--size {text} is too large: at most 2000x1000 characters")
    return w, h


def run(args: argparse.Namespace) -> int:
    out = None if args.out == "-" else args.out
    suffix = os.path.splitext(out)[1].lower() if out else ""
    if out and suffix not in TEXT_SUFFIXES + FIGURE_SUFFIXES:
        raise ValueError(f"--out {out}: use a .txt, .html, .png, .svg or .pdf file")
    if suffix in FIGURE_SUFFIXES and args.zoom != 1.0:
        # matplotlib's 3-D zoom (set_box_aspect(zoom=)) cuts the surface at the axes' box while
        # the panes run on past it, and its layout gives up with a warning: a figure was drawn
        # at zoom 1 without a word instead
        raise ValueError(f"--zoom {args.zoom:g}: a figure (--out {suffix}) is drawn whole; --zoom is for the "
                         "text views (the terminal, .txt, .html)")
    if suffix in FIGURE_SUFFIXES and (args.light, args.aspect) != ("on", "fill"):
        given = "--light off" if args.light == "off" else "--aspect keep"
        raise ValueError(f"{given}: a figure (--out {suffix}) is drawn by matplotlib's own 3-D axes; {given.split()[0]} "
                         "is for the text views (the terminal, .txt, .html)")
    if sys.stdout is None or sys.stdout.closed:
        # `bezsurf plot surf >&-`: Python has no sys.stdout then, and plot ended in a traceback
        # (its size and colours ask whether standard output is a terminal), with --out too
        if not out:
            raise ValueError("standard output is closed: give --out FILE for the picture")
        sys.stdout = open(os.devnull, "w")  # nothing goes there; the command line flushes it at the end
    width, height = parse_size(args.size)
    from tui.render.views import check_view_grid

    check_view_grid(args.grid)

    from tui.render.pipeline import build, load_data

    from tui.cli.common import shown

    # a spooled standard input or pipe is titled as the rest of the command line names it
    # ('<stdin>'), not by its temporary copy's name ('stdin.npy')
    data = load_data(args.data, args.columns, args.drop_nan, options.engine_duplicates(args), name=shown(args.data))
    function = None if data.is_file else (args.function or "franke")
    built = build(data, function, args.estimator, args.scheme)

    if suffix in FIGURE_SUFFIXES:
        return _figure(args, built, out)

    from tui.render.camera import Camera
    from tui.render.draw import render_scene, to_html, to_plain
    from tui.render.pipeline import scene_for

    scene = scene_for(args.view, built, grid=args.grid)  # None: the grid follows --size
    camera = Camera(azimuth=args.azimuth, elevation=args.elevation, keep_aspect=args.aspect == "keep",
                    lighting=args.light == "on").zoomed(args.zoom)
    ansi = render_scene(scene, width, height, camera=camera, dark=args.theme == "dark")
    if out:
        from engine.io.atomic import atomic_write

        text = to_html(ansi, title=scene.title, dark=args.theme == "dark") if suffix in (".html", ".htm") else to_plain(ansi)
        with atomic_write(out, encoding="utf-8") as handle:
            handle.write(text if text.endswith("\n") else text + "\n")
        print(f"wrote {out}", file=sys.stderr)
        return 0
    color = args.color == "always" or (args.color == "auto" and sys.stdout.isatty() and not os.environ.get("NO_COLOR"))
    if color:
        from rich.text import Text

        from tui.cli.common import console as stdout_console
        from tui.cli.common import writing_standard_output

        # Rich reduces the 24-bit colours to what the terminal supports (256, 16); asked for
        # always, colours come even where Rich would give none (NO_COLOR set, TERM=dumb: a
        # command-line flag overrides NO_COLOR, no-color.org says), as drawn
        always = args.color == "always"
        console = stdout_console(width=width, highlight=False, force_terminal=True, no_color=False if always else None)
        if always and console.color_system is None:
            console = stdout_console(width=width, highlight=False, force_terminal=True, no_color=False, color_system="truecolor")
        with writing_standard_output():
            console.print(Text.from_ansi(ansi), crop=True, soft_wrap=False)
    else:
        from tui.cli.common import writing_standard_output

        with writing_standard_output():
            sys.stdout.write(to_plain(ansi) + "\n")
    return 0


def _figure(args: argparse.Namespace, built, out: str) -> int:
    try:
        from tui.render.figure import render_figure
    except ImportError as exc:
        raise ValueError(
            f"PNG/SVG output needs the figures extra (matplotlib): pip install 'bezsurf[figures]' ({exc})"
        ) from None
    try:
        # a data file's figure is named by the file, as its picture in the terminal is (not "200 data sites")
        title = f"{args.view}: {built.data.label}" if built.data.is_file else None
        render_figure(args.view, built.surface, built.function, out, azimuth=args.azimuth,
                      elevation=args.elevation, grid=args.grid or 60, title=title)
    except ImportError as exc:
        raise ValueError(
            f"PNG/SVG output needs the figures extra (matplotlib): pip install 'bezsurf[figures]' ({exc})"
        ) from None
    print(f"wrote {out}", file=sys.stderr)
    return 0
