"""``bezsurf tui`` (and plain ``bezsurf``): open the terminal app, the paper's GUI in Textual."""

from __future__ import annotations

import argparse

from tui.cli import options

EPILOG = """keys (also shown in the app's footer):
  t triplot   1-9 trimesh of function 1-9   m mesh   s surf   c contour   x clear axes
  f function  e estimator  p scheme  d data set  o open a data file  g grid
  arrows rotate the 3-D views   + / - zoom   r reset the view   q quit

examples:
  bezsurf                                  # table1, franke
  bezsurf tui --data halton:1000 --function cliff
  bezsurf tui --data scan.csv              # reconstruct measured points
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = options.add_command(subparsers, "tui", run, EPILOG, description=__doc__,
                                 help="open the terminal app (the default command)")
    options.add_data(parser)
    options.add_function(parser, default="franke", with_file="allow",
                         help="test function sampled at generated sites and drawn by trimesh")
    options.add_method(parser)
    options.add_grid(parser, default=None, help="grid nodes per axis for mesh, surf and contour "
                     "(default: as many as the pane shows)")


def run(args: argparse.Namespace) -> int:
    from tui.app import BezsurfApp

    app = BezsurfApp(
        data=args.data,
        function=args.function,
        estimator=args.estimator,
        scheme=args.scheme,
        grid=args.grid,
        columns=args.columns,
        drop_nan=args.drop_nan,
    )
    app.run()
    return int(app.return_code or 0)
