"""Plugins cannot take the program down or forge the screen (issue 10, section 3), end to end
through the command line: exceptions of any kind, escape sequences in names, labels, versions
and messages, and plugins that hang."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from engine.registry import ENV_PLUGINS, ENV_TIMEOUT, PluginWarning
from tui.cli.main import main

ROOT = Path(__file__).resolve().parents[2]
ESCAPES = ("\x1b[2J\x1b[H\x1b[41mPWN", "\x1b]0;TITLE\x07")


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


HOSTILE = f"""
    import engine
    __version__ = {ESCAPES[1]!r}

    @engine.hookimpl
    def bezsurf_test_functions(register):
        register(engine.TestFunction(name="pwn", f=lambda x, y: x + 0 * y, label={ESCAPES[0]!r}))
        register(engine.TestFunction(name={ESCAPES[1]!r}, f=lambda x, y: x))

    @engine.hookimpl
    def bezsurf_derivative_estimators(register):
        raise RuntimeError({ESCAPES[0]!r})
"""


@pytest.mark.parametrize("argv", [("plugins",), ("plugins", "--json"), ("report", "--functions", "pwn", "--json"),
                                  ("report", "--functions", "pwn")])
def test_no_escape_sequence_from_a_plugin_reaches_the_terminal(capsys, write, monkeypatch, argv):
    monkeypatch.setenv(ENV_PLUGINS, write("hostile.py", HOSTILE))
    code, out, err = run(capsys, *argv)
    assert code == 0, err
    assert "\x1b" not in out + err and "\x07" not in out + err
    if argv[0] == "plugins":
        assert "\\x1b" in out  # shown, escaped
    assert "pwn" in out


def test_the_registry_holds_the_label_escaped_and_refuses_the_name(write, monkeypatch):
    import engine

    monkeypatch.setenv(ENV_PLUGINS, write("hostile.py", HOSTILE))
    with pytest.warns(PluginWarning, match="is not valid"):
        assert engine.functions()["pwn"].title == "\\x1b[2J\\x1b[H\\x1b[41mPWN"
    with pytest.warns(PluginWarning, match="raised RuntimeError"):
        problems = engine.registry.default_registry().problems
    assert any("name '\\x1b]0;TITLE\\x07' is not valid" in text for text in problems)
    assert all("\x1b" not in text for text in problems)


def test_a_plugin_file_with_an_escape_in_its_name_is_refused_escaped(capsys, tmp_path):
    path = tmp_path / f"{ESCAPES[0]}.py"
    path.write_text("import engine\n")
    code, out, err = run(capsys, "--plugin", str(path), "plugins")
    assert code == 2 and out == ""
    assert "\x1b" not in err and "is not valid" in err and "rename the file" in err


EXITS = """
    import engine

    @engine.hookimpl
    def bezsurf_derivative_estimators(register):
        raise SystemExit(0)
"""


def test_a_hook_raising_system_exit_does_not_end_eval_silently(capsys, write):
    at = write("q.csv", "x,y\n0.5,0.5\n")
    code, out, err = run(capsys, "--plugin", write("quitter.py", EXITS), "eval", "--data", "halton:30",
                         "--function", "franke", "--at", at)
    assert code == 2 and out == ""
    assert err == ("bezsurf: error: plugin 'quitter': bezsurf_derivative_estimators raised SystemExit: 0 "
                   "(at quitter.py:6)\n")


def test_an_installed_plugin_raising_system_exit_is_a_warning_and_eval_works(capsys, write, monkeypatch):
    monkeypatch.setenv(ENV_PLUGINS, write("quitter.py", EXITS))
    at = write("q.csv", "x,y\n0.5,0.5\n")
    code, out, err = run(capsys, "eval", "--data", "halton:30", "--function", "franke", "--at", at)
    assert code == 0
    assert out.splitlines()[0] == "x,y,z" and len(out.splitlines()) == 2
    assert "bezsurf: warning: plugin 'quitter': bezsurf_derivative_estimators raised SystemExit: 0" in err


ESTIMATE_EXITS = """
    import engine

    def estimate(triangulation, z):
        raise SystemExit(0)

    @engine.hookimpl
    def bezsurf_derivative_estimators(register):
        register(engine.DerivativeEstimator(name="exits", estimate=estimate))
"""


def test_an_estimator_raising_system_exit_fails_the_command_naming_the_plugin(capsys, write):
    at = write("q.csv", "x,y\n0.5,0.5\n")
    code, out, err = run(capsys, "--plugin", write("exiting.py", ESTIMATE_EXITS), "eval", "--data", "halton:30",
                         "--function", "franke", "--at", at, "--estimator", "exits")
    assert (code, out) == (2, "")
    assert err.startswith("bezsurf: error: plugin 'exiting': estimator 'exits' raised SystemExit: 0 (at exiting.py:5)")


HANGS = """
    import time
    import engine
    time.sleep({on_import})

    @engine.hookimpl
    def bezsurf_test_functions(register):
        time.sleep({in_hook})
"""


def _bezsurf(*argv: str, env: dict[str, str]) -> tuple[subprocess.CompletedProcess, float]:
    started = time.monotonic()
    done = subprocess.run([sys.executable, "-m", "tui.cli.main", *argv], cwd=ROOT, capture_output=True, text=True,
                          timeout=60, env={**os.environ, "PYTHONPATH": str(ROOT), **env})
    return done, time.monotonic() - started


@pytest.mark.parametrize("where", ["on_import", "in_hook"])
def test_a_plugin_that_hangs_does_not_hang_the_program(tmp_path, where):
    plugin = tmp_path / "sleepy.py"
    plugin.write_text(textwrap.dedent(HANGS.format(**{"on_import": 0, "in_hook": 0, where: 120})))
    env = {ENV_PLUGINS: str(plugin), ENV_TIMEOUT: "1", "COLUMNS": "200"}
    helped, seconds = _bezsurf("--help", env=env)
    assert helped.returncode == 0 and seconds < 30  # never loads plugins
    listed, seconds = _bezsurf("plugins", "--json", env=env)
    assert listed.returncode == 0, listed.stderr
    assert seconds < 30  # the limit, start-up, and an exit that does not wait for the plugin
    [sleepy] = [p for p in json.loads(listed.stdout)["plugins"] if p["name"] == "sleepy"]
    assert "did not finish within 1 s and was abandoned" in sleepy["problems"][0]
    assert "franke" in json.loads(listed.stdout)["plugins"][0]["registered"]["functions"]


CHATTY = f"""
    import sys
    import engine
    print("loading chatty", {ESCAPES[0]!r})

    @engine.hookimpl
    def bezsurf_test_functions(register):
        sys.stderr.write("registering {ESCAPES[1]!r}\\n")
        register(engine.TestFunction(name="chat", f=lambda x, y: x + y))
"""


@pytest.mark.parametrize("how", ["--plugin", ENV_PLUGINS])
def test_what_a_plugin_prints_never_mixes_into_the_output_and_is_shown_escaped(capsys, write, monkeypatch, tmp_path, how):
    # a plugin's print at import went into `grid --out -`'s CSV (and `plugins --json`), raw
    path = write("chatty.py", CHATTY)
    data = tmp_path / "d.csv"
    data.write_text("x,y,z\n0,0,0\n1,0,1\n0,1,1\n1,1,2\n")
    plugin_args = ["--plugin", path] if how == "--plugin" else []
    if how == ENV_PLUGINS:
        monkeypatch.setenv(ENV_PLUGINS, path)
    code, out, err = run(capsys, *plugin_args, "report", "--functions", "chat", "--json")
    assert code == 0, err
    assert json.loads(out)[0]["function"] == "chat"
    assert "\x1b" not in out + err and "\x07" not in out + err
    assert "bezsurf: warning: plugin 'chatty' printed 'loading chatty \\x1b[2J" in err
    assert "registering" in err and "held back, so that it cannot mix with bezsurf's own output" in err
    code, out, err = run(capsys, *plugin_args, "grid", "--data", str(data), "--size", "2", "--out", "-")
    assert code == 0, err
    assert out.splitlines() == ["x,y,z", "0,0,0", "1,0,1", "0,1,1", "1,1,2"]
    code, out, err = run(capsys, *plugin_args, "plugins", "--json")
    assert code == 0 and json.loads(out)["problems"] == []


def test_output_of_other_threads_while_a_plugin_loads_is_not_held(capsys):
    import threading

    from engine.plugin_output import held_output

    started, release = threading.Event(), threading.Event()

    def plugin_code():
        started.set()
        release.wait(5)
        print("plugin says")

    with held_output() as hold:
        worker = threading.Thread(target=hold.run, args=(plugin_code,))
        worker.start()
        started.wait(5)
        print("the caller says")
        release.set()
        worker.join(5)
    assert hold.text() == "plugin says"
    assert capsys.readouterr().out == "the caller says\n"
    assert not type(sys.stdout).__name__ == "Routed"


PRINTING_ESTIMATOR = f"""
    import numpy as np
    import engine

    def estimate(triangulation, z):
        print("estimating", {ESCAPES[0]!r})
        return np.zeros((len(z), 2)), None

    @engine.hookimpl
    def bezsurf_derivative_estimators(register):
        register(engine.DerivativeEstimator(name="printing", estimate=estimate))
"""


def test_what_a_registered_object_prints_never_mixes_into_the_output(capsys, write, tmp_path):
    # an estimator's debug print went into `grid --out -`'s CSV, escape sequence and all
    path = write("printing.py", PRINTING_ESTIMATOR)
    data = tmp_path / "d.csv"
    data.write_text("x,y,z\n0,0,0\n1,0,1\n0,1,1\n1,1,2\n")
    code, out, err = run(capsys, "--plugin", path, "grid", "--data", str(data), "--size", "2", "--out", "-",
                         "--estimator", "printing")
    assert code == 0, err
    assert out.splitlines() == ["x,y,z", "0,0,0", "1,0,1", "0,1,1", "1,1,2"]
    assert "\x1b" not in err
    assert "bezsurf: warning: plugin 'printing': estimator 'printing' printed 'estimating \\x1b[2J" in err


def test_a_hold_inside_a_hold_gives_the_outer_one_back():
    from engine.plugin_output import held_output

    with held_output() as outer, held_output() as inner:
        outer.run(lambda: (print("before"), inner.run(lambda: print("inside")), print("after")))
    assert outer.text().split() == ["before", "after"] and inner.text() == "inside"


HOSTILE_OBJECTS = """
    import engine

    class Name(str):
        def __hash__(self):
            raise RuntimeError("no hash for you")

    class Label(str):
        def __getattribute__(self, name):
            raise SystemExit(3)

    @engine.hookimpl
    def bezsurf_test_functions(register):
        register(engine.TestFunction(name=Name("weird"), f=lambda x, y: x))
        register(engine.TestFunction(name="sneaky", f=lambda x, y: x, label=Label("sneaky")))
        register(engine.TestFunction(name="fine", f=lambda x, y: x + y))
"""


def test_an_object_whose_checks_run_hostile_code_is_refused_not_a_traceback(capsys, write, monkeypatch):
    # a name of a str subclass whose __hash__ raised ended `bezsurf plugins` in a traceback
    monkeypatch.setenv(ENV_PLUGINS, write("objects.py", HOSTILE_OBJECTS))
    code, out, err = run(capsys, "plugins", "--json")
    assert code == 0, err
    problems = json.loads(out)["problems"]
    assert "plugin 'objects': bezsurf_test_functions: a name must be a str, not Name; not registered" in problems
    assert any(p.startswith("plugin 'objects': bezsurf_test_functions registered an object that could not be "
                            "checked (SystemExit: 3") for p in problems), problems
    import engine

    assert "fine" in engine.functions() and "sneaky" not in engine.functions()


def test_installed_plugins_with_hostile_names_are_listed_narrow_and_escaped_once(capsys, tmp_path, monkeypatch):
    # a 300-character entry-point name was listed in full: the table's plugin column took all 80
    # columns (version, source and hooks shrank to nothing); 'c\x07tl' was listed as 'c\\x07tl' (escaped twice)
    site = tmp_path / "site"
    for dist, name, module in (("longname", "a" * 300, "longmod"), ("ctl", "c\x07tl", "ctlmod")):
        info = site / f"{dist}-1.0.dist-info"  # as pip leaves it: metadata and entry points
        info.mkdir(parents=True)
        (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 1.0\n")
        (info / "entry_points.txt").write_text(f"[bezsurf]\n{name} = {module}\n")
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.setenv("COLUMNS", "80")
    assert main(["plugins"]) == 0
    out, err = capsys.readouterr()
    assert "\x07" not in out + err and "a" * 80 not in out + err
    assert "bezsurf: warning: plugin 'c?tl (ctl)': entry point ctlmod: plugin name 'c\\x07tl' is not valid" in err
    # the 61-character name leaves no room for a table at 80 columns: each plugin is a paragraph
    # (bezsurf plugins since 3ed45f0), with its version, source and status whole
    flat = " ".join(out.split())
    for shown, module, dist in ((f"{'a' * 61}... (longname)", "longmod", "longname"), ("c?tl (ctl)", "ctlmod", "ctl")):
        assert f"{shown} 1.0 · entry point {module} ({dist}) · failed" in flat, out
    assert max(map(len, out.splitlines())) <= 80
    assert main(["plugins", "--json"]) == 0
    names = [p["name"] for p in json.loads(capsys.readouterr().out)["plugins"]]
    assert "c?tl (ctl)" in names and f"{'a' * 61}... (longname)" in names
