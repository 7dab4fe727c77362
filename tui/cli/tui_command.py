"""``bezsurf tui`` (and plain ``bezsurf``): open the terminal app, the paper's GUI in Textual."""

from __future__ import annotations

import argparse

from tui.cli import options

EPILOG = """keys (also shown in the app's footer):
  t triplot   1-9 trimesh of function 1-9   m mesh   s surf   c contour   x clear axes
  f function  e estimator  p scheme  d data set  o open a data file  g grid
  arrows rotate the 3-D views   + / - zoom   l light   a keep the aspect   r reset the view
  h hide or show the control column (hidden under 60 columns)   ? every key   q quit

examples:
  bezsurf                                  # table1, franke
  bezsurf tui --data halton:1000 --function cliff
  bezsurf tui --data scan.csv              # reconstruct measured points
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = options.add_command(subparsers, "tui", run, EPILOG, description=__doc__,
                                 help="open the terminal app (the default command)")
    options.add_data(parser)
    options.add_duplicates(parser)
    options.add_function(parser, default="franke", with_file="allow",
                         help="test function sampled at generated sites and drawn by trimesh")
    options.add_method(parser)
    options.add_grid(parser, default=None, largest=500, help="grid nodes per axis for mesh, surf and contour "
                     "(default: as many as the pane shows)")


def run(args: argparse.Namespace) -> int:
    import os
    import sys

    # Textual reads keys from standard input and draws on standard error; without a terminal
    # there (a script, cron, `bezsurf < /dev/null 2> log`) the app ran for ever, writing its
    # control codes into the file, and nothing could make it quit. bezsurf serve's driver
    # (TEXTUAL_DRIVER) talks through pipes on purpose.
    # A data file named here is read here: what is wrong with it (NaN rows, a missing column,
    # a truncated file) is one line naming the file and line, exit 2, as for every command, and
    # its advice (--drop-nan, --columns) is for this command line; the app opened on table1
    # with a notification instead. The app takes what was read (no second reading).
    from tui.render.views import check_view_grid

    check_view_grid(args.grid)  # before reading anything: the app would draw it in gigabytes
    data_set = None
    if options.is_file_spec(args.data):
        from tui.render.pipeline import load_data

        from tui.cli.common import shown

        data_set = load_data(args.data, columns=args.columns, drop_nan=args.drop_nan,
                             duplicates=options.engine_duplicates(args), name=shown(args.data))
    if not os.environ.get("TEXTUAL_DRIVER") and not (_is_terminal(sys.__stdin__) and _is_terminal(sys.__stderr__)):
        raise options.UsageError("the app needs a terminal (its standard input and standard error are not both one); "
                                 "for a picture in a file use bezsurf plot VIEW --out FILE")
    from tui.app import BezsurfApp

    app = BezsurfApp(
        data=args.data,
        function=args.function,
        estimator=args.estimator,
        scheme=args.scheme,
        grid=args.grid,
        columns=args.columns,
        drop_nan=args.drop_nan,
        duplicates=options.engine_duplicates(args),
        data_set=data_set,
    )
    app.run()
    return int(app.return_code or 0)


def _is_terminal(stream) -> bool:
    try:
        return stream is not None and stream.isatty()
    except (ValueError, OSError):  # closed
        return False
