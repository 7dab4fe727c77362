"""What plugin code writes to standard output below ``print`` on its own thread never reaches
bezsurf's output: prints from threads the plugin starts, ``os.write(1, ...)``, and what a hook
abandoned at its time limit prints later (engine.plugin_output.own_stdout). Each is held back
and shown escaped in one warning, naming the plugin where it can be known."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import types
from pathlib import Path

import pytest

from engine.registry import ENV_PLUGINS, ENV_TIMEOUT
from tui.cli.main import main

ROOT = Path(__file__).resolve().parents[2]

THREADED = """
    import os, sys, threading
    import engine

    @engine.hookimpl
    def bezsurf_test_functions(register):
        worker = threading.Thread(target=lambda: print("from my thread \\x1b[2J"))
        worker.start()
        worker.join()
        os.write(1, b"straight to fd 1 \\x1b]0;TITLE\\x07\\n")
        sys.stdout.buffer.write(b"through the buffer\\n")
        sys.stdout.flush()
        os.write(sys.stdout.fileno(), b"to its descriptor\\n")
        register(engine.TestFunction(name="threaded", f=lambda x, y: x + y))
"""


def run(capfd, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capfd.readouterr()
    return code, out, err


def test_prints_of_a_plugins_thread_and_writes_to_fd_1_the_buffer_or_fileno_stay_out_of_plugins_json(capfd, write):
    # all three went into `bezsurf plugins --json`'s JSON, raw: "from my thread ESC[2J\nstraight to fd 1 ..."
    code, out, err = run(capfd, "--plugin", write("threaded.py", THREADED), "plugins", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert "threaded" in [p["name"] for p in data["plugins"]] and data["problems"] == []
    assert "\x1b" not in out + err and "\x07" not in out + err
    assert err.count("\n") == 1 and err.startswith("bezsurf: warning: plugin 'threaded' printed 'from my thread \\x1b[2J")
    assert "straight to fd 1 \\x1b]0;TITLE\\x07" in err and "through the buffer" in err and "to its descriptor" in err


GATE = "bezsurf_test_gate"  # a module the test and its plugins share: when the late plugin may go on

LATE = f"""
    import os
    import engine
    import {GATE} as gate

    @engine.hookimpl
    def bezsurf_test_functions(register):
        gate.go.wait(60)  # long past its time limit (waits end on the event, not at these bounds)
        print("late print")
        os.write(1, b"late write\\n")
        gate.done.set()
"""

RELEASER = f"""
    import numpy as np
    import engine
    import {GATE} as gate

    def estimate(triangulation, z):
        gate.go.set()  # the abandoned hook goes on while the surface is built
        gate.done.wait(60)
        return np.zeros((len(z), 2)), None

    @engine.hookimpl
    def bezsurf_derivative_estimators(register):
        register(engine.DerivativeEstimator(name="releaser", estimate=estimate))
"""


@pytest.fixture
def gate(monkeypatch):
    module = types.ModuleType(GATE)
    module.go, module.done = threading.Event(), threading.Event()
    monkeypatch.setitem(sys.modules, GATE, module)
    yield module
    module.go.set()


def csv_rows(out: str) -> list[list[float]]:
    lines = out.splitlines()
    assert lines[0] == "x,y,z"
    return [[float(cell) for cell in line.split(",")] for line in lines[1:]]


def test_what_a_hook_abandoned_at_its_time_limit_prints_later_stays_out_of_grid_csv(capfd, write, monkeypatch, gate):
    # "late print" and "late write" came out in the middle of `grid --out -`'s CSV. The two
    # imports and releaser's hook must finish within the 0.2 s too: they take about 1 ms of
    # their own time, which is what the limit counts (engine.plugin_loading.OwnTime); on the
    # wall clock, time spent waiting for a CPU on a loaded machine counted as well
    monkeypatch.setenv(ENV_PLUGINS, write("late.py", LATE))
    monkeypatch.setenv(ENV_TIMEOUT, "0.2")
    code, out, err = run(capfd, "--plugin", write("releaser.py", RELEASER), "grid", "--data", "halton:20",
                         "--function", "franke", "--estimator", "releaser", "--size", "3", "--out", "-", "--quiet")
    assert code == 0, err
    assert gate.done.is_set()
    assert len(csv_rows(out)) == 9
    assert "late" not in out
    assert "plugin 'late': bezsurf_test_functions did not finish within 0.2 s" in err
    assert "bezsurf: warning: plugin 'late' printed 'late print\\nlate write' after its time limit; held back" in err


LINGERING = f"""
    import os, threading
    import numpy as np
    import engine
    import {GATE} as gate

    def chatter():
        gate.go.wait(60)
        print("still here \\x1b[41m")
        os.write(1, b"still writing\\n")
        gate.done.set()

    @engine.hookimpl
    def bezsurf_derivative_estimators(register):
        threading.Thread(target=chatter, daemon=True).start()
        register(engine.DerivativeEstimator(name="lingering", estimate=estimate))

    def estimate(triangulation, z):
        gate.go.set()  # the thread the hook started speaks while the surface is built
        gate.done.wait(60)
        return np.zeros((len(z), 2)), None
"""


def test_a_thread_a_plugin_leaves_running_is_held_and_reported(capfd, write, gate):
    code, out, err = run(capfd, "--plugin", write("lingering.py", LINGERING), "grid", "--data", "halton:20",
                         "--function", "franke", "--estimator", "lingering", "--size", "3", "--out", "-", "--quiet")
    assert code == 0, err
    assert len(csv_rows(out)) == 9 and "still" not in out and "\x1b" not in out + err
    # the print is the plugin's (the hook's thread); a write to fd 1 is the plugin call's running then
    assert "bezsurf: warning: plugin 'lingering' printed 'still here \\x1b[41m' from a thread it left running" in err
    assert "bezsurf: warning: plugin 'lingering': estimator 'lingering' printed 'still writing'" in err


def test_writes_to_fd_1_outside_any_plugin_call_are_reported_not_output(capfd):
    import warnings

    from engine.plugin_output import PluginOutputWarning, own_stdout

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with own_stdout():
            os.write(1, b"a library's \x1b[2J banner\n")
            print("bezsurf's own")
    assert capfd.readouterr().out == "bezsurf's own\n"
    assert [str(w.message) for w in caught if w.category is PluginOutputWarning] == [
        "code outside any plugin call (a plugin's thread, a library or a child process, writing to file descriptor 1) "
        "printed \"a library's \\x1b[2J banner\"; held back, so that it cannot mix with bezsurf's own output"]


FD_ESTIMATOR = """
    import os, threading
    import numpy as np
    import engine

    def estimate(triangulation, z):
        os.write(1, b"DEBUG estimate\\n")
        worker = threading.Thread(target=lambda: print("DEBUG thread"))
        worker.start()
        worker.join()
        return np.zeros((len(z), 2)), None

    @engine.hookimpl
    def bezsurf_derivative_estimators(register):
        register(engine.DerivativeEstimator(name="noisy", estimate=estimate))
"""


def test_the_console_script_keeps_a_registered_objects_fd_writes_out_of_a_piped_csv(write):
    # through a real pipe, as `bezsurf grid ... --out - | sort` reads it
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.pop("PYTHONUNBUFFERED", None)  # as a user's shell runs it: stdout block-buffered
    child = subprocess.run([sys.executable, "-m", "tui.cli.main", "--plugin", write("noisy.py", FD_ESTIMATOR), "grid",
                            "--data", "halton:20", "--function", "franke", "--estimator", "noisy", "--size", "3",
                            "--out", "-", "--quiet"], capture_output=True, text=True, env=env, timeout=60)
    assert child.returncode == 0, child.stderr
    assert len(csv_rows(child.stdout)) == 9 and "DEBUG" not in child.stdout
    assert child.stderr.startswith("bezsurf: warning: plugin 'noisy': estimator 'noisy' printed '")
    assert child.stderr.count("\n") == 1 and "DEBUG estimate" in child.stderr and "DEBUG thread" in child.stderr


def console(*argv: str, stdin: str | None = None) -> subprocess.CompletedProcess:
    """``bezsurf ARGV`` as the console script runs it (descriptors 1 and 2 real pipes)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.pop("PYTHONUNBUFFERED", None)
    return subprocess.run([sys.executable, "-m", "tui.cli.main", *argv], capture_output=True, text=True, env=env,
                          timeout=60, input=stdin)


BELOW_STDERR = """
    import os, sys
    import engine

    @engine.hookimpl
    def bezsurf_test_functions(register):
        os.write(2, b"fd 2 \\x1b[2J\\n")
        os.write(sys.stderr.fileno(), b"stderr descriptor \\x1b[3J\\n")
        sys.__stderr__.write("dunder stderr \\x1b]0;TITLE\\x07\\n")
        sys.__stderr__.flush()
        sys.__stdout__.write("dunder stdout \\x1b[41m\\n")
        sys.stdout.buffer.raw.write(b"raw stdout \\x1b[42m\\n")
        sys.stderr.buffer.write(b"stderr buffer \\x1b[43m\\n")
        sys.stderr.buffer.raw.write(b"raw stderr \\x1b[44m\\n")
        register(engine.TestFunction(name="below", f=lambda x, y: x + y))
"""


def test_writes_to_fd_2_dunder_streams_and_raw_buffers_are_held_and_shown_escaped(write):
    # the first three reached the terminal raw (a cleared screen, a forged title); `.raw` raised AttributeError
    child = console("--plugin", write("below.py", BELOW_STDERR), "plugins", "--json")
    assert child.returncode == 0, child.stderr
    assert "below" in [p["name"] for p in json.loads(child.stdout)["plugins"]]
    assert "\x1b" not in child.stdout + child.stderr and "\x07" not in child.stderr
    assert child.stderr.count("\n") == 1 and child.stderr.startswith("bezsurf: warning: plugin 'below' printed '")
    for text in ("fd 2 \\x1b[2J", "stderr descriptor \\x1b[3J", "dunder stderr \\x1b]0;TITLE\\x07",
                 "dunder stdout \\x1b[41m", "raw stdout \\x1b[42m", "stderr buffer \\x1b[43m", "raw stderr \\x1b[44m"):
        assert text in child.stderr


EXITING_HOOK = """
    import os
    import engine

    @engine.hookimpl
    def bezsurf_test_functions(register):
        register(engine.TestFunction(name="before_exit", f=lambda x, y: x + y))
        os._exit(0)
"""

EXITING_ESTIMATOR = """
    import os
    import engine

    @engine.hookimpl
    def bezsurf_derivative_estimators(register):
        register(engine.DerivativeEstimator(name="quitter", estimate=lambda t, z: os._exit(3)))
"""


def test_os_exit_in_a_hook_is_the_plugins_problem_not_a_silent_exit_0(write):
    # the process ended at once with status 0 and printed nothing
    child = console("--plugin", write("exiting.py", EXITING_HOOK), "plugins", "--json")
    assert child.returncode == 2 and child.stdout == ""
    assert child.stderr == ("bezsurf: error: plugin 'exiting': bezsurf_test_functions raised PluginExit: os._exit(0) "
                            "called; bezsurf does not end (at exiting.py:8)\n")


def test_os_exit_in_a_registered_estimator_fails_the_command_naming_the_plugin(write):
    # grid ended with status 3, no output and no message
    child = console("--plugin", write("quitter.py", EXITING_ESTIMATOR), "grid", "--data", "halton:20",
                    "--function", "franke", "--estimator", "quitter", "--size", "3", "--out", "-", "--quiet")
    assert child.returncode == 2 and child.stdout == ""
    assert child.stderr.count("\n") == 1 and child.stderr.startswith("bezsurf: error: plugin 'quitter'")
    assert "os._exit(3) called" in child.stderr


FORKING = """
    import os
    import engine

    @engine.hookimpl
    def bezsurf_test_functions(register):
        pid = os.fork()
        if pid == 0:
            os._exit(7)  # a forked child ends as it should
        _, status = os.waitpid(pid, 0)
        register(engine.TestFunction(name=f"child{os.waitstatus_to_exitcode(status)}", f=lambda x, y: x + y))
"""


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs os.fork")
def test_a_child_the_plugin_forks_still_ends_with_os_exit(write):
    child = console("--plugin", write("forking.py", FORKING), "plugins", "--json")
    assert child.returncode == 0, child.stderr
    assert json.loads(child.stdout)["plugins"][-1]["registered"] == {"functions": ["child7"]}


CLOSING = """
    import sys
    import engine

    @engine.hookimpl
    def bezsurf_test_functions(register):
        sys.stdout.close()
        sys.stderr.close()
        register(engine.TestFunction(name="closer", f=lambda x, y: x + y))
"""


def test_a_plugin_closing_the_standard_streams_does_not_end_bezsurfs_output(capfd, write):
    # the JSON was lost: "I/O operation on closed file"
    code, out, err = run(capfd, "--plugin", write("closing.py", CLOSING), "plugins", "--json")
    assert code == 0, err
    assert json.loads(out)["plugins"][-1]["registered"] == {"functions": ["closer"]}


EXITING_LATER = """
    import os, threading
    import engine

    called = threading.Event()

    def later():  # a thread the hook leaves running: it ends the process once bezsurf is at work
        called.wait(60)
        os._exit(5)

    worker = threading.Thread(target=later)

    def f(x, y):
        called.set()
        # until the thread has ended: by os._exit, if it is not stopped (the process with it),
        # else by the PluginExit raised in its place, whose traceback it has printed by then.
        # A sleep of 0.2 s stood for this, and under load the report could come first
        worker.join(60)
        return x + y

    @engine.hookimpl
    def bezsurf_test_functions(register):
        worker.start()
        register(engine.TestFunction(name="later", f=f))
"""


def test_os_exit_from_a_thread_the_plugin_left_running_does_not_end_bezsurf(write):
    # the process ended with the plugin's status 5 in the middle of the command, printing nothing
    child = console("--plugin", write("exiting_later.py", EXITING_LATER), "grid", "--data", "halton:20",
                    "--function", "later", "--size", "3", "--out", "-", "--quiet")
    assert child.returncode == 0, child.stderr
    assert len(csv_rows(child.stdout)) == 9
    # the thread's end (PluginExit, whose traceback threading prints) is held and shown escaped, in one line
    assert child.stderr.startswith("bezsurf: warning: plugin 'exiting_later' printed 'Exception in thread")
    assert child.stderr.count("\n") == 1 and "from a thread it left running" in child.stderr
