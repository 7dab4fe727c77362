"""Progress on long work (issue 10, §6): a rich bar on stderr when it is a terminal (here a
pseudo-terminal), nothing when it is piped or with --quiet, and the same output files either way."""

from __future__ import annotations

import io
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tui.cli.main import main
from tui.cli.progress import Reporter

pty = pytest.importorskip("pty")
ROOT = Path(__file__).resolve().parents[2]


def _run(argv: list[str], terminal: bool) -> tuple[int, bytes]:
    """Run ``bezsurf argv`` in a child with stderr on a pseudo-terminal (or a pipe): (code, stderr)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), COLUMNS="120")
    command = [sys.executable, "-m", "tui.cli.main", *argv]
    if not terminal:
        done = subprocess.run(command, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              env=env, timeout=120)
        return done.returncode, done.stderr
    master, slave = pty.openpty()
    child = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=slave, env=env)
    os.close(slave)
    out = b""
    while True:
        try:
            chunk = os.read(master, 1 << 16)
        except OSError:  # the child closed the terminal
            break
        if not chunk:
            break
        out += chunk
    os.close(master)
    return child.wait(timeout=120), out


class TerminalStream(io.StringIO):
    """A captured stream that says it is a terminal (``--quiet`` must draw nothing even there)."""

    def isatty(self) -> bool:
        return True


@pytest.mark.slow  # a child process
@pytest.mark.parametrize(
    "command, shown",
    [
        (["grid", "--data", "halton:100", "--function", "franke", "--size", "70,30", "--gradient"],
         b"evaluating a 70 x 30 grid"),
        (["export", "--data", "halton:100", "--function", "franke", "--resolution", "4"],
         b"evaluating the mesh vertices"),
    ],
)
def test_a_bar_on_a_terminal_nothing_when_piped_or_quiet_and_the_same_file(tmp_path, monkeypatch, capsys, command, shown):
    """On a real pseudo-terminal (a child process) the bar is drawn; with stderr not a terminal
    (pytest's capture, as a pipe) and with --quiet on a terminal (a stream that says it is
    one) nothing but the one "wrote" line, resp. nothing at all; the three files are the same.
    Only the terminal run needs a child: the other two are the same code in this process."""
    suffix = ".npz" if command[0] == "grid" else ".obj"
    outs = {how: tmp_path / f"{how}{suffix}" for how in ("terminal", "piped", "quiet")}
    code, terminal = _run([*command, "--out", str(outs["terminal"])], terminal=True)
    assert code == 0 and shown in terminal and b"\x1b[" in terminal, terminal[-400:]
    capsys.readouterr()
    assert main([*command, "--out", str(outs["piped"])]) == 0
    piped = capsys.readouterr().err
    assert shown.decode() not in piped and "\x1b" not in piped and piped.count("\n") == 1  # "wrote ..."
    quiet = TerminalStream()
    monkeypatch.setattr(sys, "stderr", quiet)
    assert main([*command, "--out", str(outs["quiet"]), "--quiet"]) == 0
    assert quiet.getvalue() == ""
    monkeypatch.undo()
    # (meshio dates its OBJ header comment: compare what follows it)
    files = [b"".join(line for line in path.read_bytes().splitlines(True) if not line.startswith(b"#"))
             for path in outs.values()]
    assert files[0] == files[1] == files[2] and len(files[0]) > 1000


def test_a_terminal_stream_gets_the_bar_in_process(monkeypatch):
    """Guards the quiet case above: the same stream without --quiet does get the bar, so its
    silence there is --quiet's."""
    stream = TerminalStream()
    monkeypatch.setattr(sys, "stderr", stream)
    with Reporter().task("evaluating", total=2) as update:
        update(1)
    assert "evaluating" in stream.getvalue()


@pytest.mark.slow  # a child process
def test_report_shows_its_combinations_on_a_terminal():
    code, terminal = _run(["report", "--functions", "franke,cliff", "--schemes", "all", "--grid", "9"], terminal=True)
    assert code == 0 and b"measuring" in terminal and b"combinations" in terminal


def test_the_grid_in_row_blocks_equals_the_whole_grid(tmp_path, monkeypatch):
    """The grid is always evaluated in blocks of rows (the bar's steps): the values of one call,
    to rounding (a node on a shared edge may be evaluated from the other triangle), NaN at the same nodes.

    A gradient's rounding is the values' divided by a triangle's size: gx at node (5, 7) differs
    by 3.9e-14 (1.03e-13 of its 0.376), over the 1e-13 the values keep; it is held to 1e-12
    of the largest gradient instead (a block put in the wrong rows is off by O(1))."""
    import engine
    from tui.cli import data_commands

    monkeypatch.setattr(data_commands, "GRID_CHUNK_NODES", 74)  # blocks of 2 rows
    out = tmp_path / "g.npz"
    assert main(["grid", "--data", "halton:200", "--function", "franke", "--size", "37,23", "--gradient",
                 "--out", str(out), "--quiet"]) == 0
    x, y = engine.datasets.halton(200)
    surf = engine.reconstruct(x, y, engine.functions()["franke"](x, y))
    with np.load(out) as saved:
        whole = surf.grid_gradient(saved["x"], saved["y"])
        for name, expected in zip(("z", "gx", "gy"), whole):
            np.testing.assert_array_equal(np.isnan(saved[name]), np.isnan(expected))
            atol = 1e-15 if name == "z" else 1e-12 * np.nanmax(np.abs(expected))
            np.testing.assert_allclose(saved[name], expected, rtol=1e-13, atol=atol)


def test_the_reporter_draws_nothing_off_a_terminal_and_notes_unless_quiet(capsys):
    reporter = Reporter()
    assert not reporter.show  # pytest's stderr is not a terminal
    with reporter.task("work", total=3) as update:
        update(3)
    reporter.note("done")
    Reporter(quiet=True).note("hidden")
    assert capsys.readouterr().err == "bezsurf: done\n"


def test_a_note_sends_no_control_character_of_a_file_name_raw(tmp_path, capsys):
    """``export --out "$(printf 'bad\\x1b[31mname.obj')"`` printed 'wrote ... to bad<ESC>[31mname.obj'
    raw (found by sweep-io): the terminal turned red."""
    out = tmp_path / "bad\x1b[31mname.obj"
    assert main(["export", "--data", "table1", "--function", "franke", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert out.exists() and "\x1b" not in err and "bad\\x1b[31mname.obj" in err


def test_a_bar_shows_a_file_name_as_written_not_as_markup_or_escapes(monkeypatch):
    # "reading [blink]x.csv" blinked as "reading x.csv" on a terminal; an ESC went through raw
    stream = TerminalStream()
    monkeypatch.setattr(sys, "stderr", stream)
    with Reporter().task("reading [blink]x\x1b[41m.csv", total=2) as update:
        update(1)
    drawn = stream.getvalue()
    assert "[blink]x\\x1b[41m.csv" in drawn and "\x1b[41m" not in drawn and "\x1b[5m" not in drawn
