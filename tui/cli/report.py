"""``bezsurf report``: max and RMS errors against the true functions, as a table or JSON.

For every function × estimator × scheme asked for, the sites of the data set (a data file's
sites mapped onto the unit square, where the test functions live) are sampled from the function, the surface is rebuilt and compared with the function on a grid × grid lattice
(:func:`engine.errors`). An ``exact`` row per scheme, built from the function's analytic
gradient, is the reference: it shows the error of the patch scheme alone. A function registered
without a gradient gets that row marked unavailable instead of an error.

``report`` takes no ``--duplicates`` (the commands that build from a file's *values* do): it
uses only a file's sites, and a site repeated in the file gets one value from each function,
so the repeats are merged (with a warning) and there is nothing to refuse or average.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any, Callable

from tui.cli import options

EPILOG = """examples:
  bezsurf report                                   # table1, six functions, default method
  bezsurf report --data halton:1000 --estimators all --schemes all
  bezsurf report --functions franke,steep --json   # machine-readable
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = options.add_command(subparsers, "report", run, EPILOG, description=__doc__,
                                 help="error table of reconstructions against the test functions")
    options.add_data(parser, help="table1 | halton:N | uniform:N | a data file (its sites)")
    options.add_many(parser)
    options.add_grid(parser, help="measure the errors on an N x N lattice")
    parser.add_argument("--json", action="store_true", help="print a JSON list instead of a table")
    options.add_quiet(parser)
    options.add_standard_output(parser, "the table", "bezsurf report > report.txt")


def rows(data: str, functions: list[str], estimators: list[str], schemes: list[str], grid: int,
         columns: str | None = None, drop_nan: bool = False,
         progress: Callable[[int, int], None] | None = None) -> list[dict[str, Any]]:
    """One dict per (function, estimator or exact, scheme) with the measured errors; for a data
    file only its sites are used (the values come from each function).

    A combination that cannot be built (an estimator's size limit, a failing plugin) gets
    ``max_error = None`` and its reason in ``note``, and the other rows are still measured; if
    no combination can be built at all (bad data), the first error is raised as it is.
    ``progress(rows_done, rows)`` is called after each row."""
    import engine
    from engine.io import load_sites
    from engine.registry import PluginError
    from tui.cli.common import shown

    x, y, values = load_sites(data, columns=columns, drop_nan=drop_nan)
    if values is not None:
        x, y = to_unit_square(x, y)
    table = engine.functions()
    out: list[dict[str, Any]] = []
    failures: list[Exception] = []
    total = len(functions) * len(schemes) * (len(estimators) + 1)
    for name in functions:
        f = table[name]
        try:
            z, undefined = f.sample(x, y), None
        except (ValueError, PluginError) as exc:  # undefined at a site: its rows say so, the other functions go on
            z, undefined = None, exc
            failures.append(exc)
        for scheme in schemes:
            for estimator in [*estimators, "exact"]:
                row: dict[str, Any] = {
                    "function": name,
                    "estimator": estimator,
                    "scheme": scheme,
                    "data": shown(data),
                    "n": int(len(x)),
                }
                if progress and out:
                    progress(len(out), total)
                if undefined is not None:
                    row.update(max_error=None, rms_error=None, note=str(undefined))
                    out.append(row)
                    continue
                if estimator == "exact" and f.gradient is None:
                    row.update(max_error=None, rms_error=None, note=f"{name} has no analytic gradient")
                    out.append(row)
                    continue
                try:
                    if estimator == "exact":
                        surf = engine.reconstruct(x, y, z, scheme=scheme, gradients=f.gradient(x, y))
                    else:
                        surf = engine.reconstruct(x, y, z, estimator=estimator, scheme=scheme)
                    summary = engine.errors(surf, f, grid=grid)  # refuses an f undefined inside the hull
                except (ValueError, PluginError) as exc:  # a plugin's estimator or scheme that crashed
                    failures.append(exc)
                    row.update(max_error=None, rms_error=None, note=str(exc))
                    out.append(row)
                    continue
                row.update(max_error=summary.max_error, rms_error=summary.rms_error)
                out.append(row)
    if progress:
        progress(len(out), total)
    if failures and all(row["max_error"] is None for row in out):
        raise failures[0]
    return out


def to_unit_square(x, y):
    """A data file's sites mapped onto [0, 1]² by their bounding box (each axis on its own).

    The test functions are defined on the unit square: sampled at a file's own coordinates
    (UTM metres) they are constant or meaningless, and the table would show errors of 0. The
    map keeps the file's distribution of sites, which is what a report on a file measures.
    """
    import numpy as np

    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    spans = [float(a.max() - a.min()) for a in (x, y)]
    if min(spans) <= 0:
        raise ValueError("the file's sites span no area: there is nothing to map onto the unit square")
    return (x - x.min()) / spans[0], (y - y.min()) / spans[1]


def run(args: argparse.Namespace) -> int:
    # options.check has turned --functions, --estimators and --schemes into checked lists
    from tui.cli import progress

    count = len(args.functions) * len(args.schemes) * (len(args.estimators) + 1)
    with progress.for_args(args).task(f"measuring {count} combinations", total=count) as update:
        results = rows(args.data, args.functions, args.estimators, args.schemes, args.grid, args.columns,
                       args.drop_nan, progress=update)
    from tui.cli.common import writing_standard_output

    with writing_standard_output():
        if args.json:
            json.dump(results, sys.stdout, indent=2)
            sys.stdout.write("\n")
        else:
            _print_table(results, args)
    return 0


def _print_table(results: list[dict[str, Any]], args: argparse.Namespace) -> None:
    from rich.table import Table
    from rich.text import Text

    from engine.guard import printable

    # every text as Text: rich would read "[red]" in a file name or a plugin's message as markup;
    # and printable: rich passes an escape sequence in a file's name to the terminal as it is
    n = results[0]["n"] if results else 0
    mapped = " (its sites mapped onto [0, 1]²)" if options.is_file_spec(args.data) else ""
    from tui.cli.common import shown

    title = shown(f"Errors on a {args.grid}x{args.grid} grid, data {args.data}{mapped} (n = {n})")
    table = Table(title=Text(printable(title)))
    for column in ("function", "estimator", "scheme"):
        table.add_column(column)
    table.add_column("max error", justify="right")
    table.add_column("RMS error", justify="right")
    notes: list[str] = []
    for row in results:
        if row["max_error"] is None:
            note = row.get("note", "")
            if note not in notes:  # rows failing alike (a function undefined at a site) share one note
                notes.append(note)
            cells = ("unavailable", f"note {notes.index(note) + 1}")
        else:
            cells = (f"{row['max_error']:.3e}", f"{row['rms_error']:.3e}")
        style = "dim" if row["estimator"] == "exact" else None
        table.add_row(*map(Text, (row["function"], row["estimator"], row["scheme"], *cells)), style=style)
    from tui.cli.common import console as make_console

    console = make_console()
    console.print(table)
    for number, note in enumerate(notes, start=1):
        console.print(Text(printable(f"note {number}: {note}")), highlight=False)
