"""The console script with its standard streams closed (``>&-``, ``2>&-``), full (``/dev/full``)
or read by a reader that is gone (a broken pipe): one line on stderr and exit 2, or exit 141
without a word for the pipe; never a traceback, never a message in the output.

Each test runs the real console script (``bezsurf`` beside the interpreter) through ``sh``, as a
user's shell does: ``subprocess`` cannot start a child with a descriptor closed (``DEVNULL``
is /dev/null, open).
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX shells and descriptors")


def bezsurf() -> list[str]:
    """The console script pip installed beside this interpreter, or ``python -m`` without one."""
    script = Path(sys.executable).with_name("bezsurf")
    return [str(script)] if script.exists() else [sys.executable, "-m", "tui.cli.main"]


def environment(unbuffered: bool = False) -> dict[str, str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}  # this tree's code, not the installed one's
    env.pop("PYTHONUNBUFFERED", None)  # standard output block-buffered, as in a user's shell
    if unbuffered:  # python -u: each write reaches the descriptor (as one over 8 KiB does)
        env["PYTHONUNBUFFERED"] = "1"
    return env


def shell(redirect: str, *argv: str, cwd: Path, unbuffered: bool = False) -> subprocess.CompletedProcess:
    """``bezsurf ARGV REDIRECT`` run by ``sh``, e.g. ``redirect=">&-"``."""
    return subprocess.run(["sh", "-c", f'exec "$@" {redirect}', "sh", *bezsurf(), *argv], capture_output=True,
                          text=True, env=environment(unbuffered), cwd=cwd, timeout=120)


def one_error_line(stderr: str) -> str:
    assert "Traceback" not in stderr and "Exception ignored" not in stderr, stderr
    assert stderr.count("\n") == 1 and stderr.startswith("bezsurf: error: "), stderr
    return stderr.strip()


@pytest.fixture
def queries(tmp_path: Path) -> Path:
    path = tmp_path / "q.csv"
    path.write_text("x,y\n0.5,0.5\n0.25,0.75\n5,5\n")  # (5, 5) is outside the hull: a note on stderr
    return path


SURFACE = ("--data", "halton:40", "--function", "franke", "--quiet")


@pytest.mark.parametrize("argv, what", [
    (("report", "--functions", "franke", "--json", "--quiet"), "nowhere to print the table"),
    (("plugins",), "nowhere to print the list"),
    (("eval", *SURFACE, "--at", "q.csv"), "give --out FILE for the values"),
    (("grid", *SURFACE, "--size", "3", "--out", "/dev/stdout"), "give --out FILE for the grid, not --out /dev/stdout"),
], ids=["report", "plugins", "eval", "grid-dev-stdout"])
def test_output_for_a_closed_standard_output_is_one_line_before_any_work(tmp_path, queries, argv, what):
    # each ended in a traceback ('NoneType' object has no attribute 'flush' / 'write'), exit 1;
    # --out /dev/stdout, once descriptor 1 was held, would have written into /dev/null
    child = shell(">&-", *argv, cwd=tmp_path)
    assert child.returncode == 2
    assert one_error_line(child.stderr).startswith(f"bezsurf: error: standard output is closed: {what}")


NOISY = """
    import os
    import engine

    def f(x, y):
        os.write(1, b"DEBUG from f\\n")  # below sys.stdout: descriptor 1 itself
        return x + y

    @engine.hookimpl
    def bezsurf_test_functions(register):
        register(engine.TestFunction(name="noisy", f=f))
"""


def test_a_command_writing_its_out_file_needs_no_standard_output(tmp_path):
    # `grid --out g.csv >&-` ended in the same traceback, after the file was written. With
    # descriptor 1 closed, the first file opened would have been descriptor 1, and the plugin's
    # os.write(1, ...) gone into it; it is held now and reported, as with an open one
    plugin = tmp_path / "noisy.py"
    plugin.write_text(textwrap.dedent(NOISY))
    child = shell(">&-", "--plugin", str(plugin), "grid", "--data", "halton:40", "--function", "noisy", "--size", "3",
                  "--out", "g.csv", "--quiet", cwd=tmp_path)
    assert child.returncode == 0, child.stderr
    assert (tmp_path / "g.csv").read_text().splitlines()[0] == "x,y,z"
    assert len((tmp_path / "g.csv").read_text().splitlines()) == 10
    assert "DEBUG from f" in child.stderr and "Traceback" not in child.stderr
    assert child.stderr.startswith("bezsurf: warning: ") and child.stderr.count("\n") == 1


def test_with_standard_error_closed_messages_stay_out_of_standard_output(tmp_path, queries):
    # print(..., file=sys.stderr) with sys.stderr None prints to standard output: the note on
    # the point outside the hull went into the CSV, and errors were printed there
    child = shell("2>&-", "eval", "--data", "halton:40", "--function", "franke", "--at", "q.csv", cwd=tmp_path)
    assert child.returncode == 0
    lines = child.stdout.splitlines()
    assert lines[0] == "x,y,z" and len(lines) == 4 and lines[3].split(",")[2] == "nan", child.stdout
    child = shell("2>&-", "eval", "--data", "missing.csv", "--at", "q.csv", cwd=tmp_path)
    assert (child.returncode, child.stdout) == (2, "")


def test_with_both_closed_the_exit_status_tells(tmp_path):
    child = shell(">&- 2>&-", "report", "--functions", "franke", "--quiet", cwd=tmp_path)
    assert child.returncode == 2  # it was 1, a traceback written nowhere


@pytest.mark.parametrize("argv", [
    ("plugins",),  # rich's table: rich's on_broken_pipe exited 1
    ("plot", "surf", "--data", "halton:20", "--color", "always"),  # rich too
    ("grid", *SURFACE, "--size", "3", "--out", "-"),
    ("--help",),  # left to the interpreter's flush at exit: 'Exception ignored ... BrokenPipeError', 120
], ids=["plugins", "plot-color", "grid", "help"])
def test_a_reader_gone_before_the_output_ends_it_quietly_with_141(tmp_path, argv):
    read, write = os.pipe()
    child = subprocess.Popen([*bezsurf(), *argv], stdout=write, stderr=subprocess.PIPE, env=environment(), cwd=tmp_path)
    os.close(write)
    os.close(read)  # gone before bezsurf has imported numpy: every write is EPIPE
    _, err = child.communicate(timeout=120)
    assert (child.returncode, err.decode()) == (141, "")


def test_a_reader_that_stops_early_ends_a_large_grid_quietly_with_141(tmp_path):
    # `bezsurf grid ... --out - | head -c 10`
    child = subprocess.Popen([*bezsurf(), "grid", *SURFACE, "--size", "400", "--out", "-"], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, env=environment(), cwd=tmp_path)
    assert len(child.stdout.read(10)) == 10
    child.stdout.close()
    err = child.stderr.read().decode()
    assert (child.wait(timeout=120), err) == (141, "")


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
@pytest.mark.parametrize("argv", [("report", "--functions", "franke", "--grid", "5", "--quiet"), ("--help",)],
                         ids=["report-table", "help"])
def test_a_full_disk_behind_standard_output_is_named(tmp_path, argv):
    # report's table, its writes unbuffered, said only 'No space left on device' (the write's
    # OSError names no file); --help was 'Exception ignored ... OSError', exit 120
    child = shell("> /dev/full", *argv, cwd=tmp_path, unbuffered=True)
    assert child.returncode == 2
    assert one_error_line(child.stderr) == "bezsurf: error: standard output: cannot write: No space left on device"


def test_serve_needs_no_standard_output(tmp_path):
    # textual-serve prints its banner on standard output: with it closed, `bezsurf serve >&-`
    # ended in a traceback ('NoneType' ...) before listening; the app commands' own prints
    # go nowhere now, as with Python's None, and the server runs until Ctrl+C
    import signal
    import socket
    import time

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    child = subprocess.Popen(["sh", "-c", 'exec "$@" >&-', "sh", *bezsurf(), "serve", "--port", str(port)],
                             stderr=subprocess.PIPE, env=environment(), cwd=tmp_path)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and child.poll() is None:  # listening: its banner is printed
            with socket.socket() as client:
                if client.connect_ex(("127.0.0.1", port)) == 0:
                    break
            time.sleep(0.1)
        assert child.poll() is None, child.stderr.read().decode()
        child.send_signal(signal.SIGINT)
        _, err = child.communicate(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == 0, err.decode()
    assert err.decode() == f"bezsurf: serving the app at http://127.0.0.1:{port} (Ctrl+C stops)\n"
