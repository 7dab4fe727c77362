"""``bezsurf plugins``: every plugin, built-in and external, what it registered and what went wrong.

Like ``llm plugins`` and datasette's ``/-/plugins``: one row per plugin with its name, version,
source (built-in module, entry point and distribution, or file path), the hooks it implements,
the names it registered and its problems. A rich table by default, JSON with ``--json``::

    {"plugins": [{"name": ..., "version": ..., "source": ..., "origin": ..., "status": ...,
                  "hooks": [...], "registered": {"functions": [...], ...}, "problems": [...]}],
     "problems": ["plugin 'x': ...", ...]}

The listing itself always succeeds (exit 0) when plugins are merely broken: it is how a user finds
out *why*. A ``--plugin FILE`` that fails still makes the command fail, as for every command.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from tui.cli import options

EXAMPLES = """\
examples:
  bezsurf plugins                                   # table of every plugin
  bezsurf plugins --json                            # the same, machine-readable
  bezsurf --plugin my_functions.py plugins          # check a plugin file loads
  BEZSURF_DISABLE_PLUGINS=peaks bezsurf plugins     # shows "peaks" as disabled

Plugins are loaded from the built-in package, installed entry points (group "bezsurf"),
the files in BEZSURF_PLUGINS (separated by the OS path separator) and --plugin FILE.
See docs/plugins.md.
"""

def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``plugins`` sub-command."""
    parser = options.add_command(
        subparsers, "plugins", run, EXAMPLES,
        help="list plugins: built-in and installed, what they registered, their problems",
        description="List every plugin (built-in and external): name, version, source, hooks implemented, "
        "the test functions, estimators and schemes it registered, and problems.")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    options.add_standard_output(parser, "the list", "bezsurf plugins > plugins.txt")


def listing(registry: Any) -> dict[str, Any]:
    """The JSON document ``bezsurf plugins --json`` prints: built-ins first, then load order."""
    return {"plugins": [info.as_dict() for info in registry.plugins.values()], "problems": list(registry.problems)}


def run(args: argparse.Namespace) -> int:
    from engine.registry import default_registry

    registry = default_registry()
    data = listing(registry)
    from tui.cli.common import writing_standard_output

    with writing_standard_output():
        if args.json:
            json.dump(data, sys.stdout, indent=2)
            sys.stdout.write("\n")
        else:
            _print_table(data)
    return 0


def _status(plugin: dict[str, Any]) -> Any:
    """The status cell: disabled (yellow), loaded with its count of problems (red), or loaded."""
    from rich.text import Text

    if plugin["status"] == "disabled":
        return Text("disabled", style="yellow")
    if plugin["problems"]:
        count = len(plugin["problems"])
        return Text(f"{plugin['status']}, {count} problem{'s' if count > 1 else ''}", style="red")
    return Text(plugin["status"], style="green")


def _hook_lines(plugin: dict[str, Any], kinds: dict[str, str]) -> list[str]:
    """One line per hook the plugin implements: the hook and the names it registered."""
    lines = []
    for hook in plugin["hooks"]:
        names = plugin["registered"].get(kinds.get(hook, ""), [])
        lines.append(f"{hook.removeprefix('bezsurf_')}: {', '.join(names) or '(nothing)'}")
    return lines


def _print_table(data: dict[str, Any]) -> None:
    """One row per plugin; its problems, which are sentences, listed in full below the table.

    Where the table cannot fit the terminal (rich never breaks a word to fit a column: a file
    plugin's path, or ``derivative_estimators:``, and would crop the last column), each plugin
    is a short paragraph instead, so nothing is cut."""
    from rich.padding import Padding
    from rich.segment import Segment
    from rich.table import Table
    from rich.text import Text

    from engine.types import KINDS

    kinds = {cls.hook: cls.kind for cls in KINDS}

    from tui.cli.common import console as make_console

    console = make_console(highlight=False)
    table = Table(title="bezsurf plugins", title_justify="left")
    # at most 24 columns wide (cut with an ellipsis; the problems below name it in full): a 64-character
    # name took the whole width of an 80-column terminal, leaving version, source and hooks none
    table.add_column("plugin", style="bold", no_wrap=True, max_width=24)
    table.add_column("version", overflow="fold")
    table.add_column("source", overflow="fold")
    table.add_column("hooks: registered", overflow="fold", ratio=2, min_width=20)
    table.add_column("status")
    for plugin in data["plugins"]:
        # Text, not str: rich would read a version "[/]1.0" or a path "/tmp/[red]/p.py" as markup
        cells = (plugin["name"], plugin["version"] or "-", plugin["source"],
                 "\n".join(_hook_lines(plugin, kinds)) or "-")
        table.add_row(*map(Text, cells), _status(plugin))
    rendered = Segment.split_lines(console.render(table, console.options))
    if max(Segment.get_line_length(line) for line in rendered) <= console.width:
        console.print(table)
    else:
        console.print(Text("bezsurf plugins", style="bold"))
        for plugin in data["plugins"]:
            version = f" {plugin['version']}" if plugin["version"] else ""
            console.print(Text.assemble((plugin["name"], "bold"), version, " · ", plugin["source"], " · ",
                                        _status(plugin)))
            for line in _hook_lines(plugin, kinds) or ["-"]:
                console.print(Padding(Text(line), (0, 0, 0, 2), expand=False))
    if data["problems"]:
        console.print(Text("problems:", style="bold red"))
        for text in data["problems"]:
            console.print(Text(f"  {text}"))
    disabled = [p["name"] for p in data["plugins"] if p["status"] == "disabled"]
    if disabled:
        console.print(Text(f"disabled by BEZSURF_DISABLE_PLUGINS: {', '.join(disabled)}"))
