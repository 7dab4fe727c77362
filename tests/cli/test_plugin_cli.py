"""``bezsurf plugins`` and plugins on the command line: listing (table and JSON), ``--plugin``,
``BEZSURF_PLUGINS``, blocking, and exit codes: non-zero only when the user asked for the broken
thing."""

from __future__ import annotations

import json
import warnings

import pytest

from tui.cli.main import main
from engine.registry import ENV_DISABLE, ENV_PLUGINS, PluginWarning

GOOD = """
    import engine
    __version__ = "0.3"

    @engine.hookimpl
    def bezsurf_test_functions(register):
        register(engine.TestFunction(name="plane", f=lambda x, y: x + 2 * y, label="x + 2y"))
"""

BROKEN_IMPORT = """
    import engine
    raise ImportError("needs the proprietary toolbox")
"""

# registers a NaN estimator and a test function of the wrong shape: broken only when used
BROKEN_RESULTS = """
    import numpy as np
    import engine

    @engine.hookimpl
    def bezsurf_derivative_estimators(register):
        register(engine.DerivativeEstimator(name="nan-est", estimate=lambda t, z: (np.full((len(z), 2), np.nan), None)))

    @engine.hookimpl
    def bezsurf_test_functions(register):
        register(engine.TestFunction(name="scalar", f=lambda x, y: 1.0))
        register(engine.TestFunction(name="half", f=lambda x, y: np.where(x > 0.5, np.nan, x)))
        # finite at table1's sites, undefined in a small disk between them
        register(engine.TestFunction(name="holey", f=lambda x, y: np.where(
            (x - 0.45) ** 2 + (y - 0.52) ** 2 < 0.0004, np.nan, x + y)))
"""


pytestmark = pytest.mark.usefixtures("clean_plugin_environment")  # tests/conftest.py


def run(capsys, *argv: str) -> tuple[int, str, str]:
    """Run ``bezsurf argv``: exit code, stdout, and stderr with any plugin warnings appended
    (the CLI may print them itself or leave them to the warnings machinery)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PluginWarning)
        code = main(list(argv))
    out, err = capsys.readouterr()
    err += "".join(f"{w.category.__name__}: {w.message}\n" for w in caught if issubclass(w.category, PluginWarning))
    return code, out, err


def test_plugins_table_lists_built_ins_and_a_plugin_file(capsys, write, monkeypatch):
    # wide enough that rich does not fold the plugin file's path, however long the temp dir is
    monkeypatch.setenv("COLUMNS", "400")
    path = write("planes.py", GOOD)
    code, out, err = run(capsys, "--plugin", path, "plugins")
    assert code == 0, err
    for text in ("plugins.functions", "plugins.estimators", "plugins.schemes", "built-in",
                 "test_functions: franke, cliff, saddle, gentle, steep, sphere",
                 "planes", "0.3", path, "test_functions: plane", "loaded"):
        assert text in out
    assert "problems:" not in out
    assert err == ""


@pytest.mark.parametrize("columns", [40, 60, 80, 100, 200])
def test_the_plugins_listing_cuts_nothing_at_any_terminal_width(capsys, write, monkeypatch, columns):
    """At 80 columns a file plugin's path left the table wider than the terminal and rich cropped
    its last column: every status read "loade". Too narrow for the table, each plugin is a short
    paragraph; either way every name, path, registration and status is there whole."""
    monkeypatch.setenv("COLUMNS", str(columns))
    path = write("a_long_named_plugin.py", GOOD)
    code, out, err = run(capsys, "--plugin", path, "plugins")
    assert code == 0, err
    lines = out.splitlines()
    assert max(map(len, lines)) <= columns
    unwrapped = " ".join(line.strip(" │") for line in lines)
    for name in ("plugins.functions", "plugins.estimators", "plugins.schemes", "a_long_named_plugin",
                 "franke", "cliff", "saddle", "gentle", "steep", "sphere", "mq-projected", "clough-tocher", "plane"):
        assert name in unwrapped, name
    statuses = [word for line in lines for word in line.replace("│", " ").split() if word.startswith("load")]
    assert statuses == ["loaded"] * 4
    if "┃" not in out:  # the paragraphs: the path is on one line, whole
        assert path in out.replace("\n", "")


def test_plugins_json_lists_every_plugin_with_source_hooks_and_registrations(capsys, write):
    path = write("planes.py", GOOD)
    code, out, _ = run(capsys, "--plugin", path, "plugins", "--json")
    assert code == 0
    data = json.loads(out)
    assert data["problems"] == []
    names = [p["name"] for p in data["plugins"]]
    assert names[:3] == ["plugins.functions", "plugins.estimators", "plugins.schemes"]
    planes = data["plugins"][names.index("planes")]
    assert planes == {
        "name": "planes", "source": path, "version": "0.3", "builtin": False,
        "hooks": ["bezsurf_test_functions"], "registered": {"functions": ["plane"]}, "problems": [],
        "origin": "--plugin", "status": "loaded", "path": path, "distribution": None,
    }
    assert all(p["origin"] == "built-in" and p["builtin"] for p in data["plugins"][:3])


def test_a_plugin_file_that_fails_to_import_is_an_error_naming_it(capsys, write):
    path = write("toolbox.py", BROKEN_IMPORT)
    code, out, err = run(capsys, "--plugin", path, "plugins")
    assert code == 2
    assert out == ""
    assert err.startswith(f"bezsurf: error: plugin 'toolbox': plugin file {path} failed to import: "
                          "ImportError: needs the proprietary toolbox (at toolbox.py:3)")
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_a_missing_plugin_file_is_an_error_naming_it(capsys, tmp_path):
    code, _, err = run(capsys, "--plugin", str(tmp_path / "nope.py"), "plugins")
    assert code == 2
    assert f"plugin file {tmp_path / 'nope.py'} (--plugin) does not exist" in err


def test_a_broken_file_in_the_environment_is_listed_not_fatal(capsys, write, monkeypatch):
    monkeypatch.setenv(ENV_PLUGINS, write("toolbox.py", BROKEN_IMPORT))
    code, out, err = run(capsys, "plugins", "--json")
    assert code == 0
    assert "toolbox.py failed to import" in err  # a warning, not an error
    data = json.loads(out)
    [toolbox] = [p for p in data["plugins"] if p["name"] == "toolbox"]
    assert toolbox["status"] == "failed" and toolbox["origin"] == ENV_PLUGINS
    assert "ImportError: needs the proprietary toolbox" in toolbox["problems"][0]
    assert any("toolbox" in text for text in data["problems"])


def test_broken_plugins_are_listed_in_the_table_with_their_problems(capsys, write, monkeypatch):
    monkeypatch.setenv(ENV_PLUGINS, write("toolbox.py", BROKEN_IMPORT))
    code, out, _ = run(capsys, "plugins")
    assert code == 0
    assert "failed, 1 problem" in out
    assert "problems:" in out and "needs the proprietary toolbox" in out


def test_disabled_plugins_are_listed_as_disabled(capsys, write, monkeypatch):
    path = write("planes.py", GOOD)
    monkeypatch.setenv(ENV_DISABLE, "planes")
    code, out, _ = run(capsys, "--plugin", path, "plugins")
    assert code == 0
    assert "disabled" in out and "disabled by BEZSURF_DISABLE_PLUGINS: planes" in out
    assert "test_functions: plane" not in out


def test_a_registered_function_appears_in_the_report(capsys, write):
    code, out, err = run(capsys, "--plugin", write("planes.py", GOOD), "report", "--functions", "plane", "--json")
    assert code == 0, err
    rows = json.loads(out)
    assert {row["function"] for row in rows} == {"plane"}
    # it has no gradient: the exact-derivative reference is unavailable, not an error
    assert any(row["estimator"] == "exact" and row["max_error"] is None for row in rows)
    assert any(row["estimator"] != "exact" and row["max_error"] < 1e-12 for row in rows)


@pytest.fixture
def broken_results(write, monkeypatch):
    """A plugin in BEZSURF_PLUGINS whose estimator returns NaN and whose function is scalar."""
    monkeypatch.setenv(ENV_PLUGINS, write("sloppy.py", BROKEN_RESULTS))
    return write("q.csv", "x,y\n0.5,0.5\n0.25,0.3\n")


def test_a_command_using_a_broken_estimator_fails_naming_the_plugin(capsys, broken_results):
    code, out, err = run(capsys, "eval", "--data", "halton:30", "--function", "franke", "--at", broken_results,
                         "--estimator", "nan-est")
    assert code == 2
    assert "bezsurf: error: plugin 'sloppy': estimator 'nan-est' returned 60 non-finite gradients" in err
    assert "Traceback" not in err


def test_a_command_using_a_broken_test_function_fails_naming_the_plugin(capsys, broken_results):
    code, _, err = run(capsys, "report", "--functions", "scalar")
    assert code == 2
    assert "plugin 'sloppy': test function 'scalar' returned values of shape ()" in err


def test_commands_that_do_not_use_the_broken_plugin_still_succeed(capsys, broken_results):
    code, out, err = run(capsys, "eval", "--data", "halton:30", "--function", "franke", "--at", broken_results)
    assert code == 0, err
    assert out.splitlines()[0] == "x,y,z" and len(out.splitlines()) == 3


def test_a_function_undefined_at_a_site_is_named_with_its_plugin_and_the_report_goes_on(capsys, broken_results):
    expected = "plugin 'sloppy': test function 'half' is NaN or infinite at"
    for command in (["eval", "--data", "halton:30", "--function", "half", "--at", broken_results],
                    ["plot", "surf", "--function", "half"]):
        code, _, err = run(capsys, *command)
        assert code == 2 and expected in err and err.count("\n") == 1, err  # it said "z has 15 non-finite value(s)"
    code, out, err = run(capsys, "report", "--functions", "half,franke", "--json")
    assert code == 0, err
    rows = json.loads(out)
    assert all(expected in row["note"] for row in rows if row["function"] == "half")
    assert all(row["max_error"] is not None for row in rows if row["function"] == "franke" and row["estimator"] != "exact")


def test_a_function_undefined_between_the_sites_has_no_error_rather_than_one_on_fewer_nodes(capsys, broken_results):
    code, out, err = run(capsys, "report", "--functions", "holey,franke", "--json")
    assert code == 0, err
    holey = [row for row in json.loads(out) if row["function"] == "holey" and row["estimator"] != "exact"]
    assert holey and all(row["max_error"] is None and "plugin 'sloppy': test function 'holey' is NaN or infinite at 1 of "
                         "the 1089 grid nodes inside the hull" in row["note"] for row in holey)
    code, out, err = run(capsys, "plot", "surf", "--function", "holey", "--size", "60x16")
    assert code == 0 and err == ""  # the surface stands; the status shows its residual


BRACKETS = """
    import engine
    __version__ = "[/]1.0 [bold red]forged"

    def refuses(triangulation, z):
        raise ValueError("needs [/] more [bold red]sites")

    def crashes(triangulation, z):
        raise RuntimeError("licence server down")

    @engine.hookimpl
    def bezsurf_derivative_estimators(register):
        register(engine.DerivativeEstimator(name="refuses", estimate=refuses))
        register(engine.DerivativeEstimator(name="crashes", estimate=crashes))
"""


def test_plugin_text_with_rich_markup_is_shown_as_written(capsys, write):
    # a version "[/]1.0" ended `bezsurf plugins` in rich's MarkupError traceback (and
    # "[bold red]" styled the table), as did an estimator's ValueError "needs [/] more" in
    # `bezsurf report`: rich read plugin text as markup
    path = write("brackets.py", BRACKETS)
    code, out, err = run(capsys, "--plugin", path, "plugins")
    assert code == 0, err
    assert "[/]1.0 [bold red]forged" in out
    code, out, err = run(capsys, "--plugin", path, "report", "--functions", "franke", "--estimators", "refuses,lsq")
    assert code == 0, err
    assert "plugin 'brackets': estimator 'refuses': needs [/] more [bold red]sites" in out


def test_report_with_every_estimator_notes_a_crashing_plugin_and_measures_the_rest(capsys, write):
    # `report --estimators all` ended with "bezsurf: error: plugin 'brackets': estimator
    # 'crashes' raised RuntimeError ...", measuring nothing, though a failing plugin's rows are
    # meant to be noted and the others measured
    code, out, err = run(capsys, "--plugin", write("brackets.py", BRACKETS), "report", "--functions", "franke",
                         "--estimators", "crashes,lsq", "--json")
    assert code == 0, err
    rows = {row["estimator"]: row for row in json.loads(out)}
    assert rows["crashes"]["max_error"] is None
    assert "plugin 'brackets': estimator 'crashes' raised RuntimeError: licence server down" in rows["crashes"]["note"]
    assert rows["lsq"]["max_error"] > 0 and rows["exact"]["max_error"] > 0
