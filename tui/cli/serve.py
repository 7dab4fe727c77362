"""``bezsurf serve``: the terminal app in a web browser, served by textual-serve.

textual-serve is a small aiohttp server: each browser tab that opens the page starts its own
``bezsurf tui`` process (with the options given here) and talks to it over a websocket, so the
page is exactly the terminal app. It comes with the ``web`` extra:
``pip install 'bezsurf[web]'``.

Every app process ends with its page or with the server. A closed page (the websocket closes)
makes textual-serve send the app ``quit``; the server stopping (Ctrl+C, SIGTERM) closes every
page first, which does the same; the server dying outright closes the app's stdin, which the
app's driver takes as a quit (:mod:`tui.web_driver`). The app is ``exec``'d by the shell
textual-serve starts it with, so the server's child is the app itself, not a shell.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import os
import shlex
import signal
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
        description=__doc__.splitlines()[0].replace("``", ""),  # a docstring's markup is not for a terminal
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--host", default="127.0.0.1", help="address to listen on [127.0.0.1: this machine only]")
    parser.add_argument("--port", type=options.integer(1, 65535), default=8000, help="port to listen on [8000]")
    options.add_data(parser)
    options.add_duplicates(parser)
    options.add_function(parser, default="franke", with_file="allow",
                         help="test function sampled at generated sites and drawn by trimesh")
    options.add_method(parser)
    options.add_grid(parser, default=None, largest=500, help="grid nodes per axis for mesh, surf and contour "
                     "(default: as many as the pane shows, as in bezsurf tui)")
    parser.set_defaults(func=run)


def app_command(args: argparse.Namespace) -> str:
    """The shell command textual-serve runs for each page: ``bezsurf tui`` with these options."""
    data = args.data
    if options.is_file_spec(data):
        data = os.path.abspath(data)  # the app may not start in this directory
    argv = ["exec", sys.executable, "-m", "tui.cli.main"]  # exec: no shell between server and app
    for plugin in getattr(args, "plugins", ()):
        argv += ["--plugin", os.path.abspath(plugin)]
    argv += ["tui", "--data", data, "--function", args.function]
    for flag, value in (("--columns", args.columns), ("--estimator", args.estimator), ("--scheme", args.scheme),
                        ("--grid", None if args.grid is None else str(args.grid))):
        if value is not None:
            argv += [flag, value]
    if args.drop_nan:
        argv.append("--drop-nan")
    if args.duplicates != "refuse":
        argv += ["--duplicates", args.duplicates]
    return shlex.join(argv)


def _check_free(host: str, port: int) -> None:
    """Fail in one line before textual-serve prints its banner when the address is taken."""
    import socket

    try:
        with socket.create_server((host, port)):
            pass
    except OSError as exc:
        raise options.UsageError(f"cannot serve on {host}:{port}: {exc.strerror or exc}") from None


def _loopback(host: str) -> bool:
    """``host`` is this machine only (127.0.0.0/8, ::1, localhost)."""
    import ipaddress

    if host.lower() in ("localhost", "localhost."):
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:  # a name: it may resolve to anything
        return False


def _server_class() -> type:
    """textual-serve's ``Server``, closing its pages when it stops (imported only to serve)."""
    from textual_serve.server import Server

    class PageClosingServer(Server):
        """A ``Server`` whose shutdown closes the open pages, so their apps quit and it exits.

        textual-serve 1.1's ``on_shutdown`` does nothing, and aiohttp's graceful shutdown waits
        (up to 60 s) for request handlers to finish, and a page's handler lasts as long as its
        websocket: with a page open, Ctrl+C took about 20 s (until the heartbeat gave up). Here
        ``on_shutdown`` cancels each page's handler, whose own clean-up (textual-serve's
        ``handle_websocket``) closes the websocket and sends the app ``quit``, waiting for it.
        """

        def __init__(self, *args, **kwargs) -> None:
            super().__init__(*args, **kwargs)
            self.pages: set[asyncio.Task] = set()

        async def handle_websocket(self, request):
            page = asyncio.current_task()
            self.pages.add(page)
            try:
                return await super().handle_websocket(request)
            finally:
                self.pages.discard(page)

        async def on_shutdown(self, app) -> None:
            pages = list(self.pages)
            for page in pages:
                page.cancel()
            if pages:
                _, stuck = await asyncio.wait(pages, timeout=SHUTDOWN_SECONDS)
                if stuck:  # an app that does not quit: its page's handler waits for it
                    for pid in _child_pids():
                        with contextlib.suppress(OSError):
                            os.kill(pid, signal.SIGKILL)
                    await asyncio.wait(stuck, timeout=SHUTDOWN_SECONDS)

    return PageClosingServer


def _child_pids() -> list[int]:
    """This process's children (the pages' apps), from /proc; none where there is no /proc."""
    me, pids = os.getpid(), []
    for entry in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(entry.read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue  # gone meanwhile
        if ppid == me:
            pids.append(int(entry.parent.name))
    return pids


#: how long stopping the server waits for the pages' apps to quit
SHUTDOWN_SECONDS = 10.0


def run(args: argparse.Namespace) -> int:
    try:
        Server = _server_class()
    except ImportError:
        raise options.UsageError("bezsurf serve needs textual-serve: pip install 'bezsurf[web]'") from None
    if not args.host.strip():  # the socket layer takes "" for every interface: never by accident
        raise options.UsageError("--host is empty: give 127.0.0.1 (this machine only) or 0.0.0.0 (every interface)")
    from tui.render.views import check_view_grid

    check_view_grid(args.grid)  # every page's app would refuse it: say so once, here
    _check_free(args.host, args.port)
    if options.is_file_spec(args.data):  # read it once: a file every page would fail on is one line here
        from tui.render.pipeline import load_data

        load_data(args.data, args.columns, args.drop_nan)
    # the app runs as ``python -m tui.cli.main``: make this very copy of bezsurf importable there
    root = str(Path(__file__).resolve().parents[2])
    os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH")) if p)
    if not _loopback(args.host):
        print(f"bezsurf: warning: {args.host} is reachable from other machines: anyone who opens the page runs "
              "the app as you, and its open dialog reads any file you can", file=sys.stderr, flush=True)
    print(f"bezsurf: serving the app at http://{args.host}:{args.port} (Ctrl+C stops)", file=sys.stderr, flush=True)
    Server(app_command(args), host=args.host, port=args.port, title="bezsurf").serve()
    return 0
