"""``bezsurf serve``: the terminal app in a web browser, served by textual-serve.

textual-serve is a small aiohttp server: each browser tab that opens the page starts its own
``bezsurf tui`` process (with the options given here) and talks to it over a websocket, so the
page is exactly the terminal app. It comes with the ``web`` extra:
``pip install 'bezsurf[web]'``.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from pathlib import Path

from tui.cli import options

EPILOG = """examples:
  bezsurf serve                            # http://127.0.0.1:8000, table1 / franke
  bezsurf serve --port 8080 --data halton:1000 --function cliff
  bezsurf serve --host 0.0.0.0             # reachable from other machines: mind who can
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "serve",
        help="serve the terminal app in a web browser (textual-serve)",
        description=__doc__.splitlines()[0],
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--host", default="127.0.0.1", help="address to listen on [127.0.0.1: this machine only]")
    parser.add_argument("--port", type=options.integer(1, 65535), default=8000, help="port to listen on [8000]")
    options.add_data(parser)
    options.add_function(parser, default="franke", with_file="allow",
                         help="test function sampled at generated sites and drawn by trimesh")
    options.add_method(parser)
    options.add_grid(parser)
    parser.set_defaults(func=run)


def app_command(args: argparse.Namespace) -> str:
    """The shell command textual-serve runs for each page: ``bezsurf tui`` with these options."""
    data = args.data
    if options.is_file_spec(data):
        data = os.path.abspath(data)  # the app may not start in this directory
    argv = [sys.executable, "-m", "tui.cli.main"]
    for plugin in getattr(args, "plugins", ()):
        argv += ["--plugin", os.path.abspath(plugin)]
    argv += ["tui", "--data", data, "--function", args.function, "--grid", str(args.grid)]
    for flag, value in (("--columns", args.columns), ("--estimator", args.estimator), ("--scheme", args.scheme)):
        if value is not None:
            argv += [flag, value]
    if args.drop_nan:
        argv.append("--drop-nan")
    return shlex.join(argv)


def _check_free(host: str, port: int) -> None:
    """Fail in one line before textual-serve prints its banner when the address is taken."""
    import socket

    try:
        with socket.create_server((host, port)):
            pass
    except OSError as exc:
        raise options.UsageError(f"cannot serve on {host}:{port}: {exc.strerror or exc}") from None


def run(args: argparse.Namespace) -> int:
    try:
        from textual_serve.server import Server
    except ImportError:
        raise options.UsageError("bezsurf serve needs textual-serve: pip install 'bezsurf[web]'") from None
    _check_free(args.host, args.port)
    # the app runs as ``python -m tui.cli.main``: make this very copy of bezsurf importable there
    root = str(Path(__file__).resolve().parents[2])
    os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH")) if p)
    print(f"bezsurf: serving the app at http://{args.host}:{args.port} (Ctrl+C stops)", file=sys.stderr, flush=True)
    Server(app_command(args), host=args.host, port=args.port, title="bezsurf").serve()
    return 0
