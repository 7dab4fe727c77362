"""Files out (issue 10, §5): never lose the user's data, never replace what is not a regular file."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys

import numpy as np
import pytest

from engine.io.atomic import atomic_path, remove_stale
from tui.cli.main import main


@pytest.fixture
def data(tmp_path):
    path = tmp_path / "good.csv"
    x, y = np.meshgrid(np.linspace(0, 1, 5), np.linspace(0, 1, 5))
    np.savetxt(path, np.column_stack([x.ravel(), y.ravel(), (x + y).ravel()]), delimiter=",",
               header="x,y,z", comments="")
    return path


def test_an_output_never_replaces_an_input(data, tmp_path, capsys):
    before = data.read_bytes()
    assert main(["eval", "--data", str(data), "--at", str(data), "--out", str(data), "--force"]) == 2
    assert "is the input file" in capsys.readouterr().err
    assert data.read_bytes() == before


def test_an_existing_file_is_replaced_only_with_force(data, tmp_path, capsys):
    out = tmp_path / "z.npy"
    out.write_bytes(b"precious")
    assert main(["grid", "--data", str(data), "--size", "4", "--out", str(out)]) == 2
    assert "exists: add --force to replace it" in capsys.readouterr().err
    assert out.read_bytes() == b"precious"
    assert main(["grid", "--data", str(data), "--size", "4", "--out", str(out), "--force"]) == 0
    assert np.load(out).shape == (4, 4)


def test_a_symlink_is_written_through(data, tmp_path):
    real = tmp_path / "real.csv"
    real.write_text("old\n")
    link = tmp_path / "link.csv"
    link.symlink_to(real)
    assert main(["eval", "--data", str(data), "--at", str(data), "--out", str(link), "--force"]) == 0
    assert link.is_symlink() and real.read_text().startswith("x,y,z")


def test_a_link_to_nothing_yet_creates_its_target_without_force(data, tmp_path):
    target = tmp_path / "new.csv"
    link = tmp_path / "link.csv"
    link.symlink_to(target)
    assert main(["eval", "--data", str(data), "--at", str(data), "--out", str(link)]) == 0
    assert link.is_symlink() and target.read_text().startswith("x,y,z")


def test_a_fifo_is_written_into_not_replaced(data, tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    reader = subprocess.Popen([sys.executable, "-c", f"import sys; sys.stdout.write(open({str(fifo)!r}).read())"],
                              stdout=subprocess.PIPE, text=True)
    assert main(["eval", "--data", str(data), "--at", str(data), "--out", str(fifo)]) == 0
    text, _ = reader.communicate(timeout=30)
    assert text.startswith("x,y,z\n") and fifo.is_fifo()


def test_dev_null_stays_a_device(data):
    assert main(["grid", "--data", str(data), "--size", "4", "--out", os.devnull]) == 0  # no suffix: CSV, as for -
    assert main(["export", "--data", str(data), "--format", "obj", "--out", os.devnull]) == 0
    assert not os.path.isfile(os.devnull) and not os.path.exists(os.devnull + ".npy")


def test_out_dash_is_standard_output(data, capfdbinary):
    assert main(["grid", "--data", str(data), "--size", "3", "--out", "-"]) == 0
    out = capfdbinary.readouterr().out.decode()
    assert out.splitlines()[0] == "x,y,z" and len(out.splitlines()) == 10
    assert main(["export", "--data", str(data), "--format", "obj", "--out", "-"]) == 0
    assert b"\nv " in capfdbinary.readouterr().out
    assert not os.path.exists("-")


def test_gradient_to_npy_is_refused_not_dropped(data, tmp_path, capsys):
    assert main(["grid", "--data", str(data), "--size", "4", "--gradient", "--out", str(tmp_path / "g.npy")]) == 2
    assert "holds z alone" in capsys.readouterr().err


def test_errors_name_the_target_not_the_temporary(data, tmp_path, capsys):
    assert main(["grid", "--data", str(data), "--size", "4", "--out", str(tmp_path)]) == 2
    assert "is a directory" in capsys.readouterr().err
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if os.access(locked, os.W_OK):
            pytest.skip("running as root: a read-only directory is writable")
        assert main(["grid", "--data", str(data), "--size", "4", "--out", str(locked / "z.npy")]) == 2
        err = capsys.readouterr().err
        assert f"{locked / 'z.npy'}: cannot write" in err and ".tmp-" not in err
    finally:
        locked.chmod(0o700)


def test_a_stale_temporary_of_a_killed_writer_is_removed(tmp_path):
    target = tmp_path / "mesh.obj"
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".mesh.obj.tmp-{dead.pid}-abc123.obj"
    stale.write_text("half a mesh")
    live = tmp_path / f".mesh.obj.tmp-{os.getpid()}-def456.obj"
    live.write_text("being written")
    with atomic_path(target) as temporary:
        temporary.write_text("whole\n")
    assert not stale.exists() and live.exists() and target.read_text() == "whole\n"
    assert remove_stale(target) == []


def test_sigterm_cleans_up_like_ctrl_c(data, tmp_path):
    """SIGTERM mid-export leaves no temporary file (it did: 2.2 GB).

    The child waits for the signal in short sleeps, not one long one: a signal that arrives
    after the interpreter's last check for signals and before a sleep starts is handled only
    when that sleep ends (Python's handlers run between bytecodes). With ``time.sleep(30)``
    that was 30 s later, as long as the wait below (1 run in 1,200 of a bare model of this
    test under load 10 missed its sleep so: the flake). Now the handler runs within 50 ms."""
    code = (
        "import sys, time, meshio\n"
        "from tui.cli.main import main\n"
        "real = meshio.write\n"
        "def slow(*a, **k):\n"  # the temporary is written, not yet renamed: then the signal
        "    real(*a, **k); print('ready', flush=True)\n"
        "    while True: time.sleep(0.05)\n"
        "meshio.write = slow\n"
        f"sys.exit(main(['export', '--data', {str(data)!r}, '--out', {str(tmp_path / 'm.obj')!r}]))\n"
    )
    env = dict(os.environ, PYTHONPATH=os.getcwd())
    child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, env=env)
    try:
        assert child.stdout.readline().strip() == "ready"
        child.send_signal(signal.SIGTERM)
        assert child.wait(timeout=120) == 143  # generous: only a machine under heavy load takes seconds
    finally:
        child.kill()  # if an assertion failed with the child still running: never leave it behind
        child.wait()
        child.stdout.close()
    assert [p.name for p in tmp_path.iterdir()] == ["good.csv"]  # no .m.obj.tmp-... left


def test_what_cannot_fit_is_refused_before_any_work(data, tmp_path, capsys):
    """Regression: grid --size 100000 ended in a traceback (_ArrayMemoryError, 74.5 GiB)."""
    assert main(["grid", "--data", str(data), "--size", "100000000", "--out", str(tmp_path / "z.npy")]) == 2
    err = capsys.readouterr().err
    assert "needs about" in err and "choose a smaller --size" in err and err.count("\n") == 1
    assert main(["export", "--data", str(data), "--resolution", "1000000", "--out", str(tmp_path / "m.obj")]) == 2
    assert "choose a smaller --resolution" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == [data]


def test_an_absurd_size_is_told_in_readable_numbers(data, tmp_path, capsys):
    """Regression: a mistyped --resolution said "a mesh of 489999999999999999990200000000000000000049
    triangles needs about 45634806156158446864017599955468288.0 GiB"."""
    assert main(["export", "--data", str(data), "--resolution", "99999999999999999999", "--out",
                 str(tmp_path / "m.obj")]) == 2
    err = capsys.readouterr().err
    assert "a mesh of 3.2e+41 triangles needs about " in err and "e+34 GiB, and " in err, err
    assert main(["grid", "--data", str(data), "--size", "99999999999999999999999,2", "--out", str(tmp_path / "z.npy")]) == 2
    assert re.search(r"grid needs about \d\.\d\de\+15 GiB, and ", capsys.readouterr().err)


def test_what_merely_is_big_runs_only_with_force(data, tmp_path, capsys, monkeypatch):
    """Big work (over data_commands.BIG_BYTES, 1 GiB; lowered here) asks for --force before any
    work; with it, the command runs. What cannot fit is refused even with --force."""
    from tui.cli import data_commands

    monkeypatch.setattr(data_commands, "BIG_BYTES", 10_000)
    out = tmp_path / "z.npy"
    assert main(["grid", "--data", str(data), "--size", "50", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "a 50 x 50 grid needs about" in err and "add --force to go ahead, or choose a smaller --size" in err
    assert not out.exists()
    assert main(["export", "--data", str(data), "--resolution", "20", "--out", str(tmp_path / "m.ply")]) == 2
    assert "add --force to go ahead, or choose a smaller --resolution" in capsys.readouterr().err
    assert main(["grid", "--data", str(data), "--size", "50", "--out", str(out), "--force"]) == 0
    assert np.load(out).shape == (50, 50)
    assert main(["grid", "--data", str(data), "--size", "100000000", "--out", str(out), "--force"]) == 2
    assert "of memory is free: choose a smaller --size" in capsys.readouterr().err


def test_a_reader_that_stops_early_ends_the_command_quietly_as_sigpipe_would():
    # `bezsurf grid --out - | head -1`: it printed "bezsurf: error: [Errno 32] Broken pipe", exit 2
    child = subprocess.Popen([sys.executable, "-m", "tui.cli.main", "grid", "--data", "halton:40", "--function", "franke",
                              "--size", "400,400", "--out", "-"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert child.stdout.readline() == b"x,y,z\n"
    child.stdout.close()  # the reader is done
    assert child.wait(timeout=60) == 141
    assert child.stderr.read() == b""


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full (Linux)")
@pytest.mark.parametrize("command", [["eval", "--at", "{data}"], ["grid", "--size", "5"],
                                     ["export", "--format", "obj"]])
@pytest.mark.parametrize("out", ["/dev/full", "-"])
def test_a_full_disk_is_one_line_naming_the_output(data, command, out):
    # it was "bezsurf: error: [Errno 28] /dev/full: cannot write: ..." (the errno first), and
    # on standard output "bezsurf: error: [Errno 28] No space left on device", naming nothing
    argv = [word.format(data=data) for word in command]
    with open("/dev/full", "wb") as full:
        child = subprocess.run([sys.executable, "-m", "tui.cli.main", *argv, "--data", str(data),
                                *(["--out", out] if out != "-" or command[0] != "eval" else [])],
                               stdout=full, stderr=subprocess.PIPE, text=True, timeout=60)
    shown = "/dev/full" if out != "-" else "standard output"
    assert (child.returncode, child.stderr) == (2, f"bezsurf: error: {shown}: cannot write: No space left on device\n")


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full (Linux)")
@pytest.mark.parametrize("command", [["eval", "--at", "{data}", "--data", "{data}"], ["plugins", "--json"],
                                     ["report", "--functions", "franke"]])
def test_a_full_disk_behind_block_buffered_standard_output_is_one_line(data, command):
    # a user's shell leaves stdout block-buffered (no PYTHONUNBUFFERED): the text still buffered at
    # exit failed again there, "Exception ignored in: <_io.TextIOWrapper name='<stdout>' ...>
    # OSError: [Errno 28]", exit status 120 (plugins --json and report said nothing else at all)
    env = {key: value for key, value in os.environ.items() if key != "PYTHONUNBUFFERED"}
    with open("/dev/full", "wb") as full:
        child = subprocess.run([sys.executable, "-m", "tui.cli.main", *(word.format(data=data) for word in command)],
                               stdout=full, stderr=subprocess.PIPE, text=True, timeout=60, env=env)
    assert (child.returncode, child.stderr) == (2, "bezsurf: error: standard output: cannot write: No space left on device\n")


@pytest.mark.skipif(not os.path.exists("/dev/stdout"), reason="needs /dev/stdout (Linux, macOS)")
@pytest.mark.parametrize("out", ["/dev/stdout", "/dev/fd/1"])
def test_out_dev_stdout_writes_into_the_pipe(data, out):
    # with descriptor 1 on the plugin-output scratch file, /dev/stdout named that file: "--out
    # /dev/stdout exists: add --force to replace it", and with --force the grid went nowhere
    child = subprocess.run([sys.executable, "-m", "tui.cli.main", "grid", "--data", str(data), "--size", "2",
                            "--out", out, "--quiet"], capture_output=True, text=True, timeout=60)
    assert (child.returncode, child.stderr) == (0, "")
    assert child.stdout.splitlines() == ["x,y,z", "0,0,0", "1,0,1", "0,1,1", "1,1,2"]


@pytest.mark.skipif(not os.path.isdir("/dev/fd"), reason="needs /dev/fd (Linux, macOS)")
@pytest.mark.parametrize("fmt", ["stl", "npy"])
def test_a_pipe_gets_the_same_bytes_as_a_file(data, tmp_path, fmt):
    # `export --format stl --out /dev/stdout | ...` delivered 84 bytes: the STL writer seeks
    # back to fill in its header, which a pipe cannot do
    command = ["export", "--format", "stl", "--resolution", "1"] if fmt == "stl" else ["grid", "--size", "4"]
    assert main([*command, "--data", str(data), "--out", str(tmp_path / f"file.{fmt}")]) == 0
    read_end, write_end = os.pipe()
    try:
        assert main([*command, "--data", str(data), "--out", f"/dev/fd/{write_end}"]) == 0
        os.close(write_end)
        received = b"".join(iter(lambda: os.read(read_end, 1 << 16), b""))
    finally:
        os.close(read_end)
    written = (tmp_path / f"file.{fmt}").read_bytes()
    assert len(written) < 60000  # within a pipe's buffer: nobody reads while the command writes
    assert received == written if fmt == "stl" else received.startswith(b"x,y,z\n")


def test_eval_into_a_reader_that_stops_early_ends_as_sigpipe_would_like_grid(tmp_path):
    # `bezsurf eval ... | head -1` exited 0 where `bezsurf grid ... | head -1` exits 141
    queries = tmp_path / "q.csv"
    np.savetxt(queries, np.full((50000, 2), 0.5), delimiter=",", header="x,y", comments="")
    child = subprocess.Popen([sys.executable, "-m", "tui.cli.main", "eval", "--data", "halton:40", "--function",
                              "franke", "--at", str(queries)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert child.stdout.readline() == b"x,y,z\n"
    child.stdout.close()  # the reader is done
    assert child.wait(timeout=60) == 141
    assert child.stderr.read() == b""
