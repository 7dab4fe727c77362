"""``--data -`` (and ``eval --at -``): points read from standard input, as from a file.

``cat scan.xyz | bezsurf grid --data - ...`` said "--data -: no such file"; now standard input is
spooled to a private temporary file (the format of its first bytes: text, .npy, .npz, .las,
.ply), read as that file would be, and named ``<stdin>`` in messages.
"""

from __future__ import annotations

import glob
import io
import os
import sys
import tempfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import engine
from tui.cli.main import main


class Piped(io.TextIOWrapper):
    """``sys.stdin`` as a pipe gives it: bytes behind a text layer, not a terminal."""

    def __init__(self, data: bytes, tty: bool = False):
        super().__init__(io.BytesIO(data), encoding="utf-8")
        self._tty = tty

    def isatty(self) -> bool:
        return self._tty


def run(monkeypatch, capsys, data: bytes, *argv: str, tty: bool = False) -> tuple[int, str, str]:
    capsys.readouterr()
    monkeypatch.setattr(sys, "stdin", Piped(data, tty))
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def spools() -> list[str]:
    return glob.glob(os.path.join(tempfile.gettempdir(), "bezsurf-stdin-*"))


POINTS = np.array([[0, 0, 1.0], [1, 0, 2.0], [0, 1, 3.0], [1, 1, 5.0], [0.4, 0.6, 2.5]])


def text_of(points: np.ndarray, delimiter: str, newline: str, bom: bool, header: bool, comment: bool) -> bytes:
    lines = (["# a scan"] if comment else []) + ([delimiter.join("xyz")] if header else [])
    lines += [delimiter.join(repr(float(v)) for v in row) for row in points]
    return ("\ufeff" * bom + newline.join(lines) + newline).encode()


# monkeypatch and capsys are reset by run() itself, so sharing them across examples is sound
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(delimiter=st.sampled_from([",", "\t", " ", ";"]), newline=st.sampled_from(["\n", "\r\n"]), bom=st.booleans(),
       header=st.booleans(), comment=st.booleans())
def test_grid_from_standard_input_is_grid_from_the_same_bytes_in_a_file(monkeypatch, capsys, tmp_path_factory,
                                                                     delimiter, newline, bom, header, comment):
    data = text_of(POINTS, delimiter, newline, bom, header, comment)
    path = tmp_path_factory.mktemp("scan") / "scan.txt"
    path.write_bytes(data)
    argv = ("grid", "--size", "4", "--out", "-", "--quiet")
    code, from_file, err = run(monkeypatch, capsys, b"", *argv, "--data", str(path))
    assert code == 0, err
    code, from_stdin, err = run(monkeypatch, capsys, data, *argv, "--data", "-")
    assert code == 0, err
    assert from_stdin == from_file and len(from_stdin.splitlines()) == 17


def test_eval_reads_npy_from_standard_input_and_removes_its_spool(monkeypatch, capsys, tmp_path):
    buffer = io.BytesIO()
    np.save(buffer, POINTS)
    queries = tmp_path / "q.csv"
    queries.write_text("x,y\n0.5,0.5\n0.25,0.1\n")
    before = set(spools())
    code, out, err = run(monkeypatch, capsys, buffer.getvalue(), "eval", "--data", "-", "--at", str(queries))
    assert code == 0, err
    surf = engine.reconstruct(*POINTS.T)
    got = np.genfromtxt(io.StringIO(out), delimiter=",", names=True)
    np.testing.assert_allclose(got["z"], surf([0.5, 0.25], [0.5, 0.1]), rtol=1e-13)
    assert set(spools()) == before  # nothing left behind


def test_eval_reads_its_query_points_from_standard_input(monkeypatch, capsys, tmp_path):
    data = tmp_path / "scan.csv"
    data.write_bytes(text_of(POINTS, ",", "\n", False, True, False))
    code, out, err = run(monkeypatch, capsys, b"x y\n0.5 0.5\n", "eval", "--data", str(data), "--at", "-")
    assert code == 0, err
    assert float(out.splitlines()[1].split(",")[2]) == pytest.approx(float(engine.reconstruct(*POINTS.T)(0.5, 0.5)))


@pytest.mark.parametrize("data, message", [
    (b"x,y,z\n0,0,1\n1,0,zz\n", "bezsurf: error: <stdin>: line 3, column 3 (z): 'zz' is not a number\n"),
    (b"", "bezsurf: error: <stdin>: no data rows (the file is empty)\n"),
    (b"x,y,z\n", "bezsurf: error: <stdin>: no data rows (only a header line)\n"),
])
def test_bad_data_on_standard_input_is_one_line_naming_it(monkeypatch, capsys, data, message):
    code, out, err = run(monkeypatch, capsys, data, "grid", "--data", "-", "--size", "3", "--out", "-")
    assert (code, out, err) == (2, "", message)


@pytest.mark.parametrize("argv, tty, message", [
    (("grid", "--data", "-", "--size", "3", "--out", "-"), True,
     "--data -: standard input is a terminal; pipe the data in (cat scan.xyz | bezsurf ...) or give the file's path"),
    (("eval", "--data", "-", "--at", "-"), False, "--data - and --at -: only one of them can be standard input"),
    (("tui", "--data", "-"), False,
     "--data -: the app reads the keyboard on standard input; save the data to a file and give its path"),
])
def test_standard_input_that_cannot_be_read_is_refused_in_one_line(monkeypatch, capsys, argv, tty, message):
    # a terminal on stdin would wait for the user to type the points; the app needs the keyboard
    code, out, err = run(monkeypatch, capsys, POINTS.tobytes(), *argv, tty=tty)
    assert (code, out, err) == (2, "", f"bezsurf: error: {message}\n")


def _fifo_with(tmp_path, name: str, data: bytes) -> str:
    """A named pipe a thread writes ``data`` into (as ``<(cat scan.xyz)`` gives one)."""
    import threading

    path = tmp_path / name
    os.mkfifo(path)

    def feed():
        with open(path, "wb") as pipe:
            pipe.write(data)

    threading.Thread(target=feed, daemon=True).start()
    return str(path)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs named pipes")
def test_a_named_pipe_is_read_as_the_same_bytes_in_a_file(monkeypatch, capsys, tmp_path):
    # `--data <(zcat scan.xyz.gz)` said "/dev/fd/63: is not a regular file (a named pipe)"
    data = text_of(POINTS, " ", "\n", False, True, False)
    (tmp_path / "scan.xyz").write_bytes(data)
    argv = ("grid", "--size", "4", "--out", "-", "--quiet")
    code, from_file, err = run(monkeypatch, capsys, b"", *argv, "--data", str(tmp_path / "scan.xyz"))
    assert code == 0, err
    code, from_pipe, err = run(monkeypatch, capsys, b"", *argv, "--data", _fifo_with(tmp_path, "scan.pipe", data))
    assert (code, err) == (0, "") and from_pipe == from_file
    queries = _fifo_with(tmp_path, "q.pipe", b"x y\n0.5 0.5\n")
    code, out, err = run(monkeypatch, capsys, b"", "eval", "--data", str(tmp_path / "scan.xyz"), "--at", queries)
    assert code == 0, err
    assert float(out.splitlines()[1].split(",")[2]) == pytest.approx(float(engine.reconstruct(*POINTS.T)(0.5, 0.5)))
    bad = _fifo_with(tmp_path, "bad.pipe", b"x,y,z\n0,0,zz\n")
    code, out, err = run(monkeypatch, capsys, b"", *argv, "--data", bad)
    assert (code, out, err) == (2, "", f"bezsurf: error: {bad}: line 2, column 3 (z): 'zz' is not a number\n")


def test_a_spool_is_named_as_the_user_knows_it(monkeypatch, tmp_path):
    """The io side's part of `plot --data -`'s title (the plot takes the name from here): a
    spooled standard input is shown as ``<stdin>`` and a named pipe as given, whatever the
    temporary copy is called (``stdin.npy``)."""
    import argparse

    from tui.cli import options
    from tui.cli.common import shown

    buffer = io.BytesIO()
    np.save(buffer, POINTS)
    monkeypatch.setattr(sys, "stdin", Piped(buffer.getvalue()))
    args = argparse.Namespace(command="plot")
    try:
        spooled = options.spool_standard_input(args, "--data")
        assert os.path.basename(spooled) == "stdin.npy" and shown(spooled) == "<stdin>"
        assert shown(f"{spooled}: line 3") == "<stdin>: line 3"
        if hasattr(os, "mkfifo"):
            pipe = _fifo_with(tmp_path, "scan.pipe", b"x y z\n0 0 1\n")
            assert shown(options.spool_pipe(args, pipe)) == pipe
    finally:
        for cleanup in args._cleanups:
            cleanup()
    assert not os.path.exists(spooled)
