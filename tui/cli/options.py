"""Options shared by the sub-commands: defined, documented and checked here, once.

The model is rasterio's ``rio/options.py``: a command does not spell out ``--data`` or
``--grid`` itself, it asks for them (``options.add_data(parser)``), so every command spells,
documents and validates them the same way.

Checks happen in two places:

* at parse time, by the ``type=`` converters below (``--grid 1``, ``--zoom 0``, ``--azimuth
  nan``): argparse reports them through :class:`Parser`, as one line;
* after parsing and after the plugins are loaded, by :func:`check` (names that plugins can
  register, ``--data`` naming a file that does not exist, ``--function`` given with a data file).
  ``main`` calls it before the command runs, so ``bezsurf tui --function nosuch`` fails on the
  command line instead of opening the app.

Both raise :class:`UsageError`, which ``main`` prints as ``bezsurf: error: ...`` with exit 2.

Nothing here imports numpy or the engine at module level: ``bezsurf --help`` must stay fast.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from typing import Any, Callable, NoReturn

#: bounds of ``--grid`` (nodes per axis): a view's grid is drawn on a terminal or a figure, where
#: more than 2000 nodes per axis cannot be seen, and 2000² nodes already take ~100 MB to evaluate
GRID_MIN, GRID_MAX = 2, 2000

DATA_HELP = (
    "table1 | halton:N[:SEED] | uniform:N[:SEED] | a data file "
    "(.csv .tsv .txt .xyz .npy .npz .ply .obj .vtk .las .laz ...)"
)
#: what --data's help adds where standard input can be read (not the app's commands)
STDIN_HELP = " | - (standard input: text, .npy, .npz, .las, .ply)"


class UsageError(ValueError):
    """A command line the user can fix: printed as one line, exit code 2."""


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line (no usage block), raised not exited.

    argparse prints the usage and calls ``sys.exit(2)``; raising instead lets ``main`` print the
    same one-line ``bezsurf: error:`` as every other error and return 2 (and lets tests call
    ``main`` without catching ``SystemExit``).
    """

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{message} (see {self.prog} --help)")

    def _print_message(self, message: str, file: Any = None) -> None:
        """``--help`` and ``--version``: with standard output closed (``>&-``) on stderr, as
        argparse does when ``sys.stdout`` is ``None`` (tui.cli.main puts a closed stand-in
        there); a failed write to standard output raised, not dropped as argparse drops it
        (``bezsurf --help > /dev/full`` exited 0 with nothing written)."""
        if file is sys.stdout and message:
            if standard_output_closed():
                return super()._print_message(message, sys.stderr)
            from tui.cli.common import writing_standard_output

            with writing_standard_output():
                file.write(message)
            return None
        return super()._print_message(message, file)


def standard_output_closed() -> bool:
    """Whether standard output was closed when bezsurf started (``>&-``; ``tui.cli.streams.ClosedOutput``).

    >>> standard_output_closed()
    False
    """
    stream = sys.stdout
    if stream is None:
        return True
    try:
        return bool(stream.closed)
    except (AttributeError, ValueError):
        return False


def names_descriptor(path: str, fd: int) -> bool:
    """Whether ``path`` names this process's descriptor ``fd`` itself, by way of /proc:
    ``/dev/stdout``, ``/dev/fd/1``, ``/proc/self/fd/1``, or a link to one of them.

    Only the names are followed (the descriptor's own link, to whatever it is open on, is
    not): with standard output closed, descriptor 1 is /dev/null (tui.cli.main holds it), and
    ``--out /dev/stdout`` would have been written there without a word, ``--out /dev/null`` is not.

    >>> names_descriptor("/dev/stdout", 1), names_descriptor("/dev/null", 1)
    (True, False)
    """
    import re

    here = re.compile(rf"/proc/{os.getpid()}(/task/\d+)?/fd")
    current = os.path.abspath(path)
    for _ in range(40):  # as many links as the kernel follows
        head, name = os.path.split(current)
        try:
            head = os.path.realpath(head)
        except (OSError, ValueError):
            return False
        if name == str(fd) and here.fullmatch(head):
            return True
        current = os.path.join(head, name)
        try:
            target = os.readlink(current)
        except (OSError, ValueError):  # not a link (or not there): the name is what it is
            return False
        current = os.path.normpath(os.path.join(head, target))
    return False


def check_standard_output(what: str) -> None:
    """Refuse, before any work, output meant for a closed standard output (``>&-``).

    Raises
    ------
    UsageError
        ``standard output is closed: give --out FILE for {what}`` and the like.
    """
    if standard_output_closed():
        raise UsageError(f"standard output is closed: {what}")


# --- converters for ``type=`` ----------------------------------------------------------------


def integer(minimum: int | None = None, maximum: int | None = None) -> Callable[[str], int]:
    """A converter accepting integers in ``[minimum, maximum]`` (either end open when None)."""

    def convert(text: str) -> int:
        try:
            value = int(text.strip())
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if minimum is not None and value < minimum or maximum is not None and value > maximum:
            raise argparse.ArgumentTypeError(f"expected an integer {_range(minimum, maximum)}, got {text!r}")
        return value

    return convert


def number(positive: bool = False) -> Callable[[str], float]:
    """A converter accepting finite numbers (``positive``: greater than 0)."""

    def convert(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
        if positive and value <= 0:
            raise argparse.ArgumentTypeError(f"expected a number greater than 0, got {text!r}")
        return value

    return convert


def _range(minimum: int | None, maximum: int | None) -> str:
    if minimum is not None and maximum is not None:
        return f"from {minimum} to {maximum}"
    return f"of at least {minimum}" if minimum is not None else f"of at most {maximum}"


def data_spec(text: str) -> str:
    """``--data``: a generated set or a path; the path's existence is checked by :func:`check`."""
    spec = text.strip()
    if not spec:
        raise argparse.ArgumentTypeError("expected table1, halton:N, uniform:N or a data file, got ''")
    return spec


# --- commands and the shared options ------------------------------------------------------


def add_command(subparsers: argparse._SubParsersAction, name: str, run: Callable[[argparse.Namespace], int],
                epilog: str, *, help: str, description: str) -> argparse.ArgumentParser:
    """A sub-command's parser, calling ``run(args)``: one-line ``help`` in ``bezsurf --help``,
    a ``description`` (a module docstring: its first line) and an epilog of examples laid out
    as written."""
    first = description.strip().splitlines()[0].replace("``", "")  # a docstring's markup is not for a terminal
    parser = subparsers.add_parser(name, help=help, description=first,
                                   epilog=epilog, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.set_defaults(func=run)
    return parser


def add_quiet(parser: argparse.ArgumentParser) -> None:
    """``--quiet``: no progress bars and no notes on stderr ("wrote ...", NaN counts); errors
    and warnings still show.

    Progress bars are drawn only when stderr is a terminal; see :mod:`tui.cli.progress`.
    """
    parser.add_argument("--quiet", action="store_true", help="no progress bars or notes on stderr (errors and warnings still show)")


def add_data(parser: argparse.ArgumentParser, *, default: str | None = "table1", required: bool = False,
             help: str | None = None) -> None:
    """``--data SPEC`` with the file options ``--columns`` and ``--drop-nan``."""
    suffix = f" [{default}]" if default else ""
    stdin = "" if parser.prog.split()[-1] in _KEYBOARD_COMMANDS else STDIN_HELP
    parser.add_argument("--data", type=data_spec, default=default, required=required, metavar="SPEC",
                        help=(help or DATA_HELP) + stdin + suffix)
    parser.add_argument(
        "--columns",
        metavar="X,Y,Z",
        help="columns of the file holding x, y, z: header names or 0-based indices "
        "(default: x,y,z by name, or the first three)",
    )
    parser.add_argument(
        "--drop-nan", action="store_true", help="leave out rows with NaN or missing values instead of failing"
    )
    _add_check(parser, _check_data)


def add_duplicates(parser: argparse.ArgumentParser) -> None:
    """``--duplicates refuse|mean``: a data file's points repeated at one x, y with different z
    (overlapping scans or flight lines) are refused, naming them, or averaged into one site."""
    parser.add_argument("--duplicates", choices=("refuse", "mean"), default="refuse",
                        help="points of a data file at the same x, y with different z (overlapping scans or "
                        "flight lines): refuse them, or give the site their mean [refuse]")


def engine_duplicates(args: argparse.Namespace) -> str:
    """``--duplicates`` as :func:`engine.reconstruct` spells it."""
    return "mean" if getattr(args, "duplicates", "refuse") == "mean" else "raise"


def add_function(parser: argparse.ArgumentParser, *, default: str | None = None, with_file: str = "refuse",
                 help: str | None = None) -> None:
    """``--function NAME``: the test function sampled at generated sites.

    ``with_file`` says what a command does with ``--function`` and a data file, which brings its
    own z: ``"refuse"`` (an error: the file's values would be silently replaced or ignored) or
    ``"allow"`` (the app, where the function only feeds the trimesh keys).
    """
    suffix = f" [{default}]" if default else " [franke for generated sites]"
    parser.add_argument("--function", default=default, metavar="NAME",
                        help=(help or "test function sampled at generated sites") + suffix)
    parser.set_defaults(_function_with_file=with_file)
    _add_check(parser, _check_function)


def add_method(parser: argparse.ArgumentParser) -> None:
    """``--estimator E`` and ``--scheme S``: how the surface is built (default: the engine's)."""
    parser.add_argument("--estimator", default=None, metavar="E",
                        help="derivative estimator (bezsurf plugins lists them) [the engine's default]")
    parser.add_argument("--scheme", default=None, metavar="S",
                        help="patch scheme (bezsurf plugins lists them) [the engine's default]")
    _add_check(parser, _check_method)


def add_many(parser: argparse.ArgumentParser) -> None:
    """``--functions``, ``--estimators``, ``--schemes``: comma-separated lists, or ``all``."""
    parser.add_argument("--functions", default="all", metavar="F,...",
                        help="comma-separated test functions, or all [all]")
    parser.add_argument("--estimators", default=None, metavar="E,...",
                        help="comma-separated estimators, or all [the default]")
    parser.add_argument("--schemes", default=None, metavar="S,...",
                        help="comma-separated patch schemes, or all [the default]")
    _add_check(parser, _check_many)


def add_grid(parser: argparse.ArgumentParser, *, default: int | None = 33, help: str | None = None,
             largest: int = GRID_MAX) -> None:
    """``--grid N``: nodes per axis of a view's (or an error measurement's) square grid.

    ``largest`` is the bound the help states: the views refuse more than theirs themselves, in
    their own words (tui.render.views.VIEW_GRID_MAX), so the parser keeps the wider one."""
    suffix = f" [{default}]" if default is not None else ""
    parser.add_argument("--grid", type=integer(GRID_MIN, GRID_MAX), default=default, metavar="N",
                        help=(help or "grid nodes per axis for mesh, surf and contour")
                        + f", {GRID_MIN} to {largest}{suffix}")


def add_output(parser: argparse.ArgumentParser, *, required: bool = False, metavar: str = "FILE",
               help: str = "output file", directories: tuple[str, ...] = (), standard_output: bool = True,
               force_help: str = "replace an existing output file; go ahead with work that is big (over 1 GiB)",
               what: str = "the output") -> None:
    """``--out FILE`` (``-``: standard output, unless ``standard_output`` is false) and ``--force``.

    ``what`` names the output in the one line that refuses standard output when it is closed
    (``>&-``), before any work: ``standard output is closed: give --out FILE for {what}``.

    The policy (docs/data.md, "Writing files"): an output never replaces one of the command's
    input files; an existing file is replaced only with ``--force``; a symbolic link is written
    through (the file it points to is replaced); a device or FIFO (``/dev/null``) is written
    into directly. Outputs appear complete or not at all (:mod:`engine.io.atomic`). ``--force``
    also lets work estimated at over 1 GiB run (what cannot fit in free memory is refused
    anyway; ``tui.cli.data_commands.check_fits``). An output whose name ends in one of
    ``directories`` (``.zarr``) is a directory: an existing one is an existing output.
    """
    parser.add_argument("--out", required=required, metavar=metavar,
                        help=f"{help}; - for standard output" if standard_output else help)
    parser.add_argument("--force", action="store_true", help=force_help)
    _add_check(parser, lambda args: _check_output(args, directories, standard_output, what))


def add_standard_output(parser: argparse.ArgumentParser, what: str, example: str) -> None:
    """A command that prints ``what`` on standard output (a table, JSON) refuses, before any
    work, to run with standard output closed (``>&-``): one line, ``example`` the remedy."""
    _add_check(parser, lambda args: check_standard_output(
        f"nowhere to print {what}; redirect it to a file ({example})"))


def _check_output(args: argparse.Namespace, directories: tuple[str, ...] = (), standard_output: bool = True,
                  what: str = "the output") -> None:
    out = args.out
    if out is not None and not out.strip():  # `--out "$OUT"` with OUT unset: it went to the terminal
        raise UsageError(f"--out {out!r}: expected a file name{' (or - for standard output)' * standard_output}")
    if out is None or out == "-":
        if standard_output:
            check_standard_output(f"give --out FILE for {what}")
        return
    if names_descriptor(out, 1):  # --out /dev/stdout >&-
        check_standard_output(f"give --out FILE for {what}, not --out {out}")
    if os.path.isdir(out) and not out.rstrip("/").lower().endswith(directories):
        raise UsageError(f"--out {out}: is a directory; give a file name")
    inputs = [getattr(args, "data", None), getattr(args, "at", None), *getattr(args, "plugins", [])]
    for given in inputs:
        if given and is_file_spec(given) and os.path.exists(given) and os.path.exists(out) \
                and os.path.samefile(given, out):
            raise UsageError(f"--out {out} is the input file {given}: refusing to write over it")
    # os.path.exists follows a link: a link to nothing yet replaces nothing, so it needs no --force
    if os.path.exists(out) and not args.force:
        from engine.io.atomic import is_special

        if not is_special(out):
            raise UsageError(f"--out {out} exists: add --force to replace it")


# --- checks after parsing ------------------------------------------------------------------


def check(args: argparse.Namespace) -> None:
    """Run the checks the command's shared options registered (after the plugins are loaded)."""
    for run in getattr(args, "_checks", ()):
        run(args)


def _add_check(parser: argparse.ArgumentParser, run: Callable[[argparse.Namespace], None]) -> None:
    checks = parser.get_default("_checks") or ()
    parser.set_defaults(_checks=(*checks, run))


def is_file_spec(spec: str | None) -> bool:
    """True if ``--data`` names a file rather than a generated set."""
    if spec is None:
        return False
    head = spec.split(":", 1)[0]
    # kept in step with engine.datasets.is_generated, without importing numpy for it
    return not (spec == "table1" or head in ("halton", "uniform"))


#: the magic numbers of the binary formats a spooled standard input may hold, and the suffix
#: the readers know each by; anything else is read as text (its delimiter sniffed)
_MAGIC = ((b"\x93NUMPY", ".npy"), (b"PK\x03\x04", ".npz"), (b"PK\x05\x06", ".npz"), (b"LASF", ".las"),
          (b"ply\n", ".ply"), (b"ply\r\n", ".ply"))

#: how messages name a spooled standard input (tui.cli.common.shown puts it for the path)
STANDARD_INPUT = "<stdin>"

#: commands that cannot read data from standard input: the app reads the keyboard there
_KEYBOARD_COMMANDS = ("tui", "serve")


def spool_standard_input(args: argparse.Namespace, option: str) -> str:
    """``--data -`` (or ``--at -``): standard input copied to a private temporary file (the
    readers open a file more than once and need its size), named ``stdin`` with the suffix its
    first bytes say (``.npy``, ``.npz``, ``.las``, ``.ply``; none, read as text, otherwise).
    The file is removed when the command ends (``args._cleanups``); messages name it
    :data:`STANDARD_INPUT`. Refused when standard input is a terminal (it would wait for the
    user to type the data) or the command is the app's (the keyboard is read there)."""
    import sys

    if getattr(args, "command", None) in _KEYBOARD_COMMANDS:
        raise UsageError(f"{option} -: the app reads the keyboard on standard input; save the data to a file "
                         "and give its path")
    stdin = sys.stdin
    if stdin is None or stdin.closed:
        raise UsageError(f"{option} -: standard input is closed; pipe the data in (cat scan.xyz | bezsurf ...)")
    if stdin.isatty():
        raise UsageError(f"{option} -: standard input is a terminal; pipe the data in (cat scan.xyz | bezsurf ...) "
                         "or give the file's path")
    if getattr(args, "_stdin_taken", None):
        raise UsageError(f"{args._stdin_taken} - and {option} -: only one of them can be standard input")
    args._stdin_taken = option
    return _spool(args, getattr(stdin, "buffer", stdin), "stdin", STANDARD_INPUT)


def spool_pipe(args: argparse.Namespace, path: str) -> str:
    """A named pipe (``--data <(zcat scan.xyz.gz)``, ``/dev/stdin`` on a pipe) copied to a
    private temporary file as :func:`spool_standard_input` copies standard input; messages
    name it as given. The engine refuses pipes (its readers open a file more than once)."""
    with open(path, "rb") as pipe:
        return _spool(args, pipe, os.path.splitext(os.path.basename(path))[0] or "pipe", path)


def is_pipe(path: str) -> bool:
    """Whether ``path`` is a named pipe (what process substitution, ``<(...)``, gives)."""
    import stat

    try:
        return stat.S_ISFIFO(os.stat(path).st_mode)
    except (OSError, ValueError):
        return False


def _spool(args: argparse.Namespace, source, stem: str, name: str) -> str:
    """``source`` (a binary stream) copied to ``STEM`` + the suffix its first bytes say in a
    private temporary directory, removed when the command ends (``args._cleanups``);
    messages name the copy ``name`` (:func:`tui.cli.common.show_as`)."""
    import shutil
    import tempfile

    directory = tempfile.mkdtemp(prefix="bezsurf-stdin-")
    cleanups = getattr(args, "_cleanups", None)
    if cleanups is None:
        cleanups = args._cleanups = []
    cleanups.append(lambda: shutil.rmtree(directory, ignore_errors=True))
    head = source.read(8)
    if isinstance(head, str):  # a text stream without a buffer (a test's StringIO)
        head, source = head.encode(), _Encoded(source)
    suffix = next((suffix for magic, suffix in _MAGIC if head.startswith(magic)), "")
    path = os.path.join(directory, stem + suffix)
    from tui.cli.common import show_as

    show_as(path, name)
    with open(path, "wb") as spool:
        spool.write(head)
        shutil.copyfileobj(source, spool, 1 << 20)
    return path


class _Encoded:
    """A text stream read as UTF-8 bytes (``shutil.copyfileobj`` into a binary file)."""

    def __init__(self, stream):
        self.stream = stream

    def read(self, size: int = -1) -> bytes:
        return self.stream.read(size).encode()


def _check_data(args: argparse.Namespace) -> None:
    spec = args.data
    if spec is None:
        return
    if spec == "-":
        if getattr(args, "at", None) == "-":  # refused before the data are read (eval spools --at later)
            raise UsageError("--data - and --at -: only one of them can be standard input")
        args.data = spool_standard_input(args, "--data")
        return
    if is_pipe(spec):  # not the keyboard, even for the app: <(...) is a pipe of its own
        args.data = spool_pipe(args, spec)
        return
    if not is_file_spec(spec):
        if getattr(args, "columns", None) is not None:  # it was ignored: a mistyped --data, or a forgotten one
            raise UsageError(f"--columns applies to a data file, and {spec} is a generated site set "
                             "(give --data FILE to choose its columns)")
        if spec == "table1":
            return
        _, _, rest = spec.partition(":")
        count, _, seed = rest.partition(":")
        try:
            n, s = int(count), int(seed or 0)
        except ValueError:
            raise UsageError(f"--data {spec}: N and SEED must be integers, as in halton:100:7") from None
        if n < 1:
            raise UsageError(f"--data {spec}: the number of points N must be at least 1")
        if s < 0:  # numpy's and scipy's generators take no negative seed
            raise UsageError(f"--data {spec}: SEED must be at least 0")
        return
    _check_input_file("--data", spec, " (or use table1, halton:N, uniform:N)")


def add_input_check(parser: argparse.ArgumentParser, dest: str, option: str) -> None:
    """Check, before any work, that the file option ``dest`` (``--at``) names can be read, as
    ``--data``'s is: ``eval --at missing.csv`` built the whole surface first, and then said
    'missing.csv: no such file', without the option (a loop of links was 'no such file' too).
    Standard input (``-``) and a pipe (``<(...)``) are read by the command itself."""

    def check(args: argparse.Namespace) -> None:
        path = getattr(args, dest)
        if path is None or path == "-" or is_pipe(path):
            return
        if not path.strip():
            raise UsageError(f"{option} {path!r}: expected a file name (or - for standard input)")
        _check_input_file(option, path)

    _add_check(parser, check)


def _check_input_file(option: str, path: str, hint: str = "") -> None:
    if not os.path.exists(path):
        if os.path.islink(path):  # os.path.exists follows links: the file is there, its target is not
            raise UsageError(f"{option} {path}: {_broken_link(path)}")
        raise UsageError(f"{option} {path}: no such file{hint}")
    if os.path.isdir(path):
        raise UsageError(f"{option} {path}: is a directory, not a data file")
    if not os.access(path, os.R_OK):
        raise UsageError(f"{option} {path}: permission denied")


def _broken_link(path: str) -> str:
    """Why a symbolic link cannot be followed: a loop, or a target that does not exist."""
    import errno

    try:
        os.stat(path)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return "a loop of symbolic links"
    return f"a symbolic link to {os.path.join(os.path.dirname(path), os.readlink(path))}, which does not exist"


def _check_function(args: argparse.Namespace) -> None:
    if args.function is None:
        return
    import engine

    available = engine.functions()
    if args.function not in available:
        raise UsageError(f"unknown test function {args.function!r}; available: {', '.join(available)}")
    if getattr(args, "_function_with_file", "refuse") == "refuse" and is_file_spec(getattr(args, "data", None)):
        raise UsageError(f"--function does not apply to a data file: {args.data} brings its own z values")


def _check_method(args: argparse.Namespace) -> None:
    import engine

    for option, name, available in (("--estimator", args.estimator, engine.estimators),
                                    ("--scheme", args.scheme, engine.schemes)):
        if name is not None and name not in available():
            kind = option.removeprefix("--")
            raise UsageError(f"unknown {kind} {name!r}; available: {', '.join(available())}")


def _check_many(args: argparse.Namespace) -> None:
    import engine

    args.functions = split_names(args.functions, list(engine.functions()), "function")
    args.estimators = split_names(engine.DEFAULT_ESTIMATOR if args.estimators is None else args.estimators,
                                  list(engine.estimators()), "estimator")
    args.schemes = split_names(engine.DEFAULT_SCHEME if args.schemes is None else args.schemes,
                               list(engine.schemes()), "scheme")


def split_names(text: str | None, available: list[str], kind: str) -> list[str]:
    """A comma-separated list of names (``all``, or ``None`` for an option not given: every
    available one), each checked, each once (``franke,franke`` measured it twice)."""
    if text is None or text == "all":
        return list(available)
    names = list(dict.fromkeys(part.strip() for part in text.split(",") if part.strip()))
    if not names:  # "" or ",," would measure nothing, or (for "") everything: neither was asked for
        raise UsageError(f"--{kind}s {text!r} names no {kind}; give NAME,NAME,... or all")
    unknown = [name for name in names if name not in available]
    if unknown:
        raise UsageError(f"unknown {kind} {', '.join(map(repr, unknown))}; available: {', '.join(available)}")
    return names
