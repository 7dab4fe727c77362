"""``bezsurf serve``'s command line: the options reach the app each page starts."""

from __future__ import annotations

import shlex
import sys

import pytest

from tui.cli.main import build_parser, main
from tui.cli.serve import app_command


def test_the_app_command_carries_the_options_and_absolute_paths(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "scan.csv").write_text("x,y,z\n0,0,0\n1,0,1\n0,1,1\n")
    args = build_parser().parse_args(["--plugin", "mine.py", "serve", "--port", "8123", "--data", "scan.csv",
                                      "--columns", "x,y,z", "--drop-nan", "--estimator", "lsq", "--grid", "49",
                                      "--duplicates", "mean"])
    assert (args.host, args.port) == ("127.0.0.1", 8123)
    argv = shlex.split(app_command(args))
    # exec'd by textual-serve's shell: the server's child is the app, which its signals reach
    assert argv[:4] == ["exec", sys.executable, "-m", "tui.cli.main"]
    assert argv[4:6] == ["--plugin", str(tmp_path / "mine.py")]
    tui = argv[argv.index("tui") + 1:]
    assert tui[tui.index("--data") + 1] == str(tmp_path / "scan.csv")
    assert tui[tui.index("--grid") + 1] == "49" and tui[tui.index("--estimator") + 1] == "lsq"
    assert "--drop-nan" in tui and tui[tui.index("--columns") + 1] == "x,y,z" and "--scheme" not in tui
    assert tui[tui.index("--duplicates") + 1] == "mean"
    plain = build_parser().parse_args(["serve", "--data", "scan.csv"])
    assert "--duplicates" not in shlex.split(app_command(plain))  # refusing is the app's default too


@pytest.mark.parametrize("port", ["0", "65536", "http"])
def test_a_bad_port_is_one_line_and_exit_2(port, capsys):
    assert main(["serve", "--port", port]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--port" in err


def test_an_address_in_use_is_one_line_and_exit_2(capsys):
    import socket

    with socket.create_server(("127.0.0.1", 0)) as taken:
        port = taken.getsockname()[1]
        assert main(["serve", "--port", str(port)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"127.0.0.1:{port}" in err and "in use" in err


def test_the_served_app_fits_its_grid_to_the_pane_as_bezsurf_tui_does_unless_given_one():
    """``bezsurf serve`` started each page's app with ``--grid 33``: the browser showed a
    33 x 33 surf where ``bezsurf tui`` fits the grid to the pane (57 x 57 at 120 x 40)."""
    parser = build_parser()
    argv = shlex.split(app_command(parser.parse_args(["serve"])))
    tui = argv[argv.index("tui"):]
    assert "--grid" not in tui
    assert parser.parse_args(tui).grid is None  # what `bezsurf tui` then uses: the pane's grid


@pytest.mark.parametrize("host", ["", "  "])
def test_an_empty_host_is_refused_not_served_on_every_interface(host, capsys, monkeypatch):
    """An empty ``--host`` (``--host "$HOST"`` with HOST unset) listened on every interface
    (``http://:8000``, 0.0.0.0), exposing the app to the network without a word."""
    import tui.cli.serve as serve

    class NeverServe:
        def __init__(self, *args, **kwargs) -> None:
            raise AssertionError("the server was started")

    monkeypatch.setattr(serve, "_server_class", lambda: NeverServe)
    assert main(["serve", "--host", host, "--port", "8199"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--host" in err and "0.0.0.0" in err


def test_a_data_file_that_cannot_be_read_is_one_line_before_serving(tmp_path, capsys, monkeypatch):
    """``bezsurf serve --data bad.csv`` served the app, and every page that opened it said
    "Could not build bad.csv … Showing table1 / franke instead."; the file is read once first."""
    import tui.cli.serve as serve

    class NeverServe:
        def __init__(self, *args, **kwargs) -> None:
            raise AssertionError("the server was started")

    monkeypatch.setattr(serve, "_server_class", lambda: NeverServe)
    bad = tmp_path / "bad.csv"
    bad.write_bytes(b"x,y,z\n\x00\x01\x02garbage\n")
    assert main(["serve", "--data", str(bad), "--port", "8199"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bad.csv" in err


@pytest.mark.parametrize("host, warned", [("127.0.0.1", False), ("localhost", False), ("0.0.0.0", True)])
def test_serving_beyond_this_machine_warns_what_the_page_can_do(host, warned, capsys, monkeypatch):
    """``--host 0.0.0.0`` served every visitor an app whose open dialog browses and reads the
    server's files, without a word."""
    import tui.cli.serve as serve

    served = []

    class RecordingServer:
        def __init__(self, command, host, port, title) -> None:
            served.append((host, port))

        def serve(self) -> None:
            pass

    monkeypatch.setattr(serve, "_server_class", lambda: RecordingServer)
    monkeypatch.setattr(serve, "_check_free", lambda host, port: None)
    import os

    monkeypatch.setenv("PYTHONPATH", os.environ.get("PYTHONPATH", ""))  # serve sets it for its pages
    assert main(["serve", "--host", host, "--port", "8199"]) == 0 and served == [(host, 8199)]
    err = capsys.readouterr().err
    assert ("warning" in err and "reads any file" in err) == warned


def test_help_is_plain_text(capsys):
    """``bezsurf serve --help`` opened with its docstring's markup ("``bezsurf serve``: …")."""
    with pytest.raises(SystemExit):
        main(["serve", "--help"])
    out = capsys.readouterr().out
    assert "``" not in out and "bezsurf serve: the terminal app in a web browser" in out
