"""``bezsurf``: the command line. Plain ``bezsurf`` opens the terminal app.

Each sub-command lives in its own module exposing ``register(subparsers)``, which adds its
parser and sets ``func`` (called with the parsed arguments, returning an exit code). Options
several commands share (``--data``, ``--grid``, ...) come from :mod:`tui.cli.options`, which
also checks them before the command runs. Errors the
user can fix (bad data, unknown names, a broken plugin they asked for) are printed as one clear
line on stderr with exit code 2, never as a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys
from typing import Callable, Sequence

from tui.cli import streams
from tui.cli.common import STDOUT_FAILED  # how a failed write to standard output is told

#: sub-command modules, in the order ``bezsurf --help`` lists them
COMMAND_MODULES = (
    "tui.cli.tui_command",
    "tui.cli.report",
    "tui.cli.plot",
    "tui.cli.plugins_command",
    "tui.cli.data_commands",
    "tui.cli.serve",
    "tui.cli.dem",
)


def _version() -> str:
    # importlib.metadata, not ``engine.__version__``: --version must not import numpy
    from importlib import metadata

    try:
        return metadata.version("bezsurf")
    except metadata.PackageNotFoundError:  # pragma: no cover - a bare source tree
        return "0+unknown"


def build_parser() -> argparse.ArgumentParser:
    from tui.cli.options import Parser

    parser = Parser(
        prog="bezsurf",
        description="Smooth surfaces from scattered points (Delaunay + least-squares derivatives "
        "+ cubic Bézier triangles). Without a command, opens the terminal app.",
    )
    parser.add_argument("--version", action="version", version=f"bezsurf {_version()}")
    parser.add_argument(
        "--plugin",
        dest="plugins",
        action="append",
        default=[],
        metavar="FILE.py",
        help="load a plugin from this file (repeatable); see docs/plugins.md",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module_name in COMMAND_MODULES:
        importlib.import_module(module_name).register(subparsers)
    parser.set_defaults(commands=tuple(subparsers.choices))  # for with_default_command
    return parser


def with_default_command(argv: Sequence[str], commands: Sequence[str]) -> list[str]:
    """``bezsurf [--plugin F] [tui options]`` means ``bezsurf [--plugin F] tui [tui options]``.

    argparse alone would take the first word after the top-level options for a command name
    (``bezsurf --data table1`` read ``table1`` as one), so the app's options are moved behind
    an explicit ``tui`` unless a command, ``--help`` or ``--version`` is already there.

    >>> with_default_command(["--plugin", "p.py", "--data", "table1"], ["tui", "plot"])
    ['--plugin', 'p.py', 'tui', '--data', 'table1']
    >>> with_default_command(["plot", "surf"], ["tui", "plot"])
    ['plot', 'surf']
    """
    from tui.cli.options import Parser, UsageError

    top = Parser(prog="bezsurf", add_help=False, allow_abbrev=False)  # its errors: one line, as the others
    top.add_argument("--plugin", dest="plugins", action="append", default=[])
    known, rest = top.parse_known_args(list(argv))
    if rest and (rest[0] in commands or rest[0] in ("-h", "--help", "--version")):
        return list(argv)
    if rest and not rest[0].startswith("-"):  # the app takes no positional words: a mistyped command
        raise UsageError(f"unknown command {rest[0]!r} (choose from {', '.join(commands)}; see bezsurf --help)")
    return [*(word for path in known.plugins for word in ("--plugin", path)), "tui", *rest]


#: a list of numbers that starts with a minus sign ("-10,-10,10,10", "-1e3,5"): never an option
_NEGATIVE_LIST = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?([,x][-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?)+$")
#: a single negative number argparse does not take for one ("-1e300", "-5."): its own test is
#: ``-\d+`` or ``-\d*.\d+``, so ``--elevation -1e300`` was "expected one argument"
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)[eE][-+]?\d+$|^-\d+\.$")


def with_negative_values_attached(argv: Sequence[str]) -> list[str]:
    """``--bounds -10,-10,10,10`` as ``--bounds=-10,-10,10,10``.

    argparse takes a word that starts with ``-`` for an option unless it is a single negative
    number, so a comma-separated list of them (bounds, a box) or a size ``-5x10`` after its
    option was "expected one argument". Such a word cannot be an option; it is attached to the
    option before it (which then says what is wrong with the value).

    >>> with_negative_values_attached(["dem", "--bounds", "-10,-10,10,10", "--cell", "-1"])
    ['dem', '--bounds=-10,-10,10,10', '--cell', '-1']
    >>> with_negative_values_attached(["plot", "--size", "-5x10"])
    ['plot', '--size=-5x10']
    >>> with_negative_values_attached(["plot", "surf", "--elevation", "-1e300"])
    ['plot', 'surf', '--elevation=-1e300']
    """
    words = list(argv)
    out: list[str] = []
    for word in words:
        if out and out[-1].startswith("--") and "=" not in out[-1] \
                and (_NEGATIVE_LIST.match(word) or _NEGATIVE_NUMBER.match(word)):
            out[-1] = f"{out[-1]}={word}"
        else:
            out.append(word)
    return out


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so that the same clean-up runs (temporary files removed)."""


def _terminate_like_interrupt() -> Callable[[], None]:
    """SIGTERM raises :class:`_Terminated` (on the main thread; signals reach no other);
    returns what puts the previous handler back, for a caller of :func:`main` that goes on."""
    import signal
    import threading

    def terminated(signum, frame):
        raise _Terminated()

    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    previous = signal.signal(signal.SIGTERM, terminated)
    return lambda: signal.signal(signal.SIGTERM, previous)


def _warnings_as_one_line() -> Callable[[], None]:
    """Our warnings (merged duplicates, ...) as one ``bezsurf: warning:`` line, without the
    source path and code line Python shows; numpy's RuntimeWarnings never reach the user
    (a result they would concern is checked and reported as an error instead). Returns what
    puts Python's display back."""
    import warnings

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, RuntimeWarning):
            return
        from engine.guard import printable
        from tui.cli.common import shown

        print(f"bezsurf: warning: {printable(shown(str(message)))}", file=sys.stderr)

    previous, warnings.showwarning = warnings.showwarning, show

    def put_back() -> None:
        warnings.showwarning = previous

    return put_back


def _printed_and_exited(exc: SystemExit | OSError) -> int:
    """After ``--help`` or ``--version``: argparse's ``SystemExit`` once printed, or the
    ``OSError`` of printing (``Parser._print_message``). Standard output is flushed here: left to
    the interpreter's exit, ``bezsurf --help | true`` was "Exception ignored ... BrokenPipeError"
    and exit status 120; argparse itself dropped a failed write, so ``> /dev/full`` exited 0.
    Once flushed, argparse's ``SystemExit`` goes on as it was."""
    from tui.cli.common import fail

    try:
        if isinstance(exc, OSError):
            raise exc
        streams.flush_standard_output()
    except BrokenPipeError:
        return streams.quiet_broken_pipe()
    except OSError as failed:
        streams.quiet_broken_pipe()
        return fail(streams.os_error_message(failed))
    raise exc  # printed whole: argparse's exit, as before


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``bezsurf`` console script."""
    from tui.cli import options
    from tui.cli.common import fail

    in_process = argv is not None  # a caller (a test) goes on after main: put standard output back
    if not in_process:
        streams.hold_closed_descriptors()
    restore = [streams.stand_ins_for_closed_streams()]  # first: a usage error is printed to stderr
    try:
        parser = build_parser()
        try:
            argv = with_negative_values_attached(sys.argv[1:] if argv is None else argv)
            argv = with_default_command(argv, parser.get_default("commands"))
            args = parser.parse_args(argv)
        except options.UsageError as exc:
            return fail(str(exc))
        except (SystemExit, OSError) as exc:  # --help, --version: printed (or not), flushed as a command's output is
            return _printed_and_exited(exc)
        restore += [_terminate_like_interrupt(), _warnings_as_one_line()]
        if args.command in _APP_COMMANDS and isinstance(sys.stdout, streams.ClosedOutput):
            sys.stdout = streams.Discarded()  # the app's own prints (textual-serve's banner) go nowhere, as with None
        with _machine_output(args.command, release=in_process, out=getattr(args, "out", None)):
            return _run(args)
    finally:
        if in_process:  # the caller goes on: its streams, SIGTERM handler and warnings as they were
            for put_back in reversed(restore):
                put_back()


#: commands whose standard output is a terminal app, not bezsurf's text or files
_APP_COMMANDS = ("tui", "serve")


def _machine_output(command: str | None, release: bool, out: str | None = None):
    """Standard output written by bezsurf's main thread alone (engine.plugin_output.own_stdout):
    what plugin code writes to file descriptor 1 or prints from threads of its own is held back
    and reported, so ``grid --out -``'s CSV and ``plugins --json`` stay whole. Not for the app,
    which draws on the terminal itself. ``release`` is false in the console script: the process
    ends next, so the guard stays until it does. An ``out`` that names descriptor 1 itself
    (``--out /dev/stdout``, ``/dev/fd/1``) keeps the descriptor where it is: the output is
    written there by name."""
    import contextlib

    if command in _APP_COMMANDS:
        return contextlib.nullcontext()
    from engine.plugin_output import own_stdout

    return own_stdout(release=release, descriptors=not _names_standard_output(out))


def _names_standard_output(path: str | None) -> bool:
    """Whether ``path`` is the file descriptor 1 points at (``/dev/stdout``, ``/proc/self/fd/1``)."""
    import os

    if not path or path == "-":
        return False
    try:
        return os.path.samestat(os.stat(path), os.fstat(1))
    except (OSError, ValueError):
        return False


def _run(args: argparse.Namespace) -> int:
    try:
        return _run_command(args)
    finally:
        for cleanup in getattr(args, "_cleanups", ()):  # a spooled standard input (options.spool_standard_input)
            cleanup()


def _run_command(args: argparse.Namespace) -> int:
    from tui.cli import options
    from tui.cli.common import configure_plugins, fail

    try:
        configure_plugins(args.plugins)
        options.check(args)
        code = int(args.func(args) or 0)
        streams.flush_standard_output()
        return code
    except _Terminated:
        return 143
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # `bezsurf grid --out - | head`: the reader has what it wanted
        return streams.quiet_broken_pipe()
    except MemoryError as exc:  # what no estimate caught: numpy's "Unable to allocate 745. GiB ..."
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else "MemoryError"
        return fail(f"out of memory ({reason}): choose a smaller input")
    except OSError as exc:
        if streams.standard_output_failed(exc):  # what is still buffered would fail again at exit
            streams.quiet_broken_pipe()
            if not str(exc.strerror or exc).startswith(STDOUT_FAILED):  # rich's console.print, say
                return fail(f"{STDOUT_FAILED}: {exc.strerror or exc}")
        return fail(streams.os_error_message(exc))
    except ValueError as exc:
        return fail(str(exc))
    except Exception as exc:  # plugin errors and anything unexpected: one line, not a traceback
        from engine.registry import PluginError

        if isinstance(exc, PluginError):
            return fail(str(exc))
        raise


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
