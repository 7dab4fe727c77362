"""The shared options (tui/cli/options.py): one definition, one check, one line, exit 2."""

from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
import pytest

from tui.cli.main import build_parser, main


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.startswith("bezsurf: error: ") and err.count("\n") == 1 and "Traceback" not in err
    return err


@pytest.mark.parametrize(
    "argv, message",
    [
        (["plot", "surf", "--zoom", "0"], "argument --zoom: expected a number greater than 0, got '0'"),
        (["plot", "surf", "--zoom", "-1"], "argument --zoom: expected a number greater than 0, got '-1'"),
        (["plot", "surf", "--azimuth", "nan"], "argument --azimuth: expected a finite number, got 'nan'"),
        # a negative size is the size's error, not argparse's "expected one argument"
        (["plot", "surf", "--size", "-5x10"], "--size -5x10 is too small"),
        (["plot", "surf", "--elevation", "inf"], "argument --elevation: expected a finite number"),
        (["plot", "surf", "--grid", "100000"], "argument --grid: expected an integer from 2 to 2000"),
        (["report", "--grid", "0"], "argument --grid: expected an integer from 2 to 2000"),
        (["tui", "--grid", "x"], "argument --grid: expected an integer, got 'x'"),
        (["tui", "--function", "nosuch"], "unknown test function 'nosuch'; available: franke"),
        (["tui", "--estimator", "nosuch"], "unknown estimator 'nosuch'; available:"),
        (["plot", "mesh", "--scheme", "nosuch"], "unknown scheme 'nosuch'; available:"),
        (["report", "--schemes", "bezier-c1,nosuch"], "unknown scheme 'nosuch'"),
        (["tui", "--data", "nosuch.csv"], "--data nosuch.csv: no such file"),
        (["plot", "surf", "--data", "halton:0"], "--data halton:0: the number of points N must be at least 1"),
        (["report", "--data", "uniform:ten"], "--data uniform:ten: N and SEED must be integers"),
        (["export", "--data", "table1", "--function", "franke", "--resolution", "0", "--out", "m.obj"],
         "argument --resolution: expected an integer of at least 1"),
        (["plot", "nosuchview"], "argument view: invalid choice"),
        (["grid", "--size", "5", "--out", "g.npy"], "the following arguments are required: --data"),
        # these three were: "bezsurf: error: expected non-negative integer" (scipy's words, naming
        # nothing); an empty table with exit 0; an _ArrayMemoryError traceback of 30 lines
        # "usage: main.py [--plugin PLUGINS]" and a second line naming main.py, not bezsurf
        (["--plugin"], "argument --plugin: expected one argument (see bezsurf --help)"),
        # "unrecognized arguments: nosuch", as if it were an option of the app
        (["nosuch", "--data", "table1"], "unknown command 'nosuch' (choose from tui, report, plot, plugins, "),
        (["report", "--data", "halton:10:-1"], "--data halton:10:-1: SEED must be at least 0"),
        (["report", "--functions", ",,"], "--functions ',,' names no function; give NAME,NAME,... or all"),
        # an empty list measured every function (--functions), or the default method alone
        # (--estimators, --schemes), with exit 0: what --functions ',,' refuses
        (["report", "--functions", ""], "--functions '' names no function; give NAME,NAME,... or all"),
        # --columns with a generated set was ignored without a word (a mistyped or forgotten --data)
        (["grid", "--data", "halton:30", "--function", "franke", "--columns", "lon,lat,h", "--size", "3", "--out", "-"],
         "--columns applies to a data file, and halton:30 is a generated site set (give --data FILE"),
        (["report", "--columns", "0,1,2"],
         "--columns applies to a data file, and table1 is a generated site set"),
        (["report", "--estimators", ""], "--estimators '' names no estimator; give NAME,NAME,... or all"),
        (["report", "--schemes", " "], "--schemes ' ' names no scheme; give NAME,NAME,... or all"),
        (["report", "--functions", "franke", "--data", "halton:100000000000000"],
         "a generated data set has at most 1e+07 points, got 100000000000000"),
    ],
)
def test_bad_options_are_one_line_and_exit_2(capsys, argv, message):
    assert main(argv) == 2
    assert message in _one_error_line(capsys)


def test_running_out_of_memory_is_one_line_and_exit_2(capsys, monkeypatch):
    """What no limit catches ends as one line, not numpy's MemoryError traceback."""
    import engine.datasets

    def exhausted(n, seed=0):
        raise MemoryError("Unable to allocate 745. GiB for an array with shape (99999999999,) and data type float64")

    monkeypatch.setitem(engine.datasets.GENERATORS, "halton", exhausted)
    assert main(["report", "--functions", "franke", "--data", "halton:100"]) == 2
    assert "out of memory (Unable to allocate 745. GiB" in _one_error_line(capsys)


def test_the_app_is_not_opened_when_its_options_are_bad(capsys, monkeypatch, tmp_path):
    import tui.cli.tui_command as tui_command

    def opened(args):  # pragma: no cover - reaching it is the failure
        raise AssertionError("the app was started")

    monkeypatch.setattr(tui_command, "run", opened)
    build = build_parser  # the parser binds run at registration: rebuild it after the patch
    assert build().parse_args(["tui"]).func is opened
    assert main(["tui", "--function", "nosuch"]) == 2
    assert main(["tui", "--data", str(tmp_path / "nosuch.csv")]) == 2
    assert main(["tui", "--data", str(tmp_path)]) == 2
    assert "is a directory" in capsys.readouterr().err


def test_plain_bezsurf_takes_the_app_s_options(capsys, monkeypatch, tmp_path):
    """``bezsurf --data X`` is ``bezsurf tui --data X`` (argparse read X as a command name)."""
    import tui.cli.tui_command as tui_command

    opened = []
    monkeypatch.setattr(tui_command, "run", lambda args: opened.append((args.data, args.grid)) or 0)
    assert main(["--data", "halton:200", "--grid", "9"]) == 0
    assert main([]) == 0
    assert opened[0] == ("halton:200", 9), opened
    assert len(opened) == 2 and opened[1][0] != "halton:200"
    assert main(["--data", str(tmp_path / "nosuch.csv")]) == 2
    assert "--data " in _one_error_line(capsys)
    assert main(["--plugin", str(tmp_path / "nosuch.py"), "--data", "table1"]) == 2
    assert "nosuch.py" in _one_error_line(capsys)


@pytest.mark.parametrize("command", [["eval", "--at", "q.csv"], ["grid", "--size", "5", "--out", "g.npy"],
                                     ["export", "--out", "m.obj"], ["plot", "surf"]])
def test_function_with_a_data_file_is_refused_by_every_command(tmp_path, capsys, command):
    data = tmp_path / "p.csv"
    np.savetxt(data, np.array([[0, 0, 0], [1, 0, 1], [0, 1, 1], [1, 1, 2.0]]), delimiter=",")
    argv = [*command[:2], *command[2:], "--data", str(data), "--function", "cliff"]
    assert main(argv) == 2
    assert f"--function does not apply to a data file: {data} brings its own z values" in _one_error_line(capsys)


@pytest.mark.parametrize("flag", ["--columns", "--drop-nan", "--estimator", "--scheme"])
def test_the_shared_options_read_the_same_in_every_command(capsys, flag):
    """One definition: every command's --help describes a shared option in the same words."""
    described = set()
    for command in (["tui"], ["plot", "surf"], ["eval"], ["grid"], ["export"], ["report"]):
        with pytest.raises(SystemExit):
            main([*command, "--help"])
        lines = capsys.readouterr().out.replace("\n   ", " ").splitlines()
        described |= {" ".join(line.split()) for line in lines if line.strip().startswith(flag + " ")}
    assert len(described) == 1, described  # report has none of --estimator/--scheme (it takes lists)


def test_the_command_line_imports_nothing_heavy_to_parse():
    """``bezsurf --help`` builds every parser: that must not import numpy, the engine or the app."""
    code = (
        "import sys\n"
        "from tui.cli.main import build_parser\n"
        "build_parser().parse_args(['plot', 'surf', '--grid', '10'])\n"
        "heavy = sorted({m.split('.')[0] for m in sys.modules} & {'numpy', 'engine', 'scipy', 'rich', 'textual', 'plotext'})\n"
        "print(','.join(heavy))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_help_and_version_work_in_a_fresh_interpreter():
    for flag in ("--help", "--version"):
        out = subprocess.run([sys.executable, "-m", "tui.cli.main", flag], capture_output=True, text=True)
        assert out.returncode == 0 and "bezsurf" in out.stdout


def test_warnings_are_one_bezsurf_line(tmp_path, capsys):
    path = tmp_path / "dup.csv"
    path.write_text("x,y,z\n0,0,1\n1,0,2\n0,1,3\n1,1,4\n1,1,4\n")
    import warnings

    saved = warnings.showwarning
    try:
        assert main(["grid", "--data", str(path), "--size", "3", "--out", str(tmp_path / "g.npy")]) == 0
    finally:
        warnings.showwarning = saved
    err = capsys.readouterr().err
    assert "bezsurf: warning: merged 1 duplicate site(s) with equal values" in err
    assert "DuplicateSitesWarning" not in err and ".py:" not in err


def test_report_on_a_file_maps_its_sites_onto_the_unit_square(tmp_path):
    import engine
    from tui.cli.report import rows

    rng = np.random.default_rng(2)
    u, v = rng.random(60), rng.random(60)
    path = tmp_path / "utm.csv"
    np.savetxt(path, np.column_stack([4.5e5 + 800 * u, 5.2e6 + 800 * v, np.zeros(60)]), delimiter=",",
               header="x,y,z", comments="")
    table = rows(str(path), ["franke"], ["cubic"], ["bezier-c1"], 17)
    f = engine.functions()["franke"]
    uu = (u - u.min()) / (u.max() - u.min())
    vv = (v - v.min()) / (v.max() - v.min())
    expected = engine.errors(engine.reconstruct(uu, vv, f(uu, vv), estimator="cubic"), f, grid=17).max_error
    assert table[0]["max_error"] == pytest.approx(expected, rel=1e-9) and table[0]["max_error"] > 1e-4


def test_a_list_of_numbers_starting_with_a_minus_sign_is_an_option_s_value(tmp_path, capsys):
    from tui.cli.main import with_negative_values_attached

    assert with_negative_values_attached(["grid", "--bbox", "-1,2,-1.5e0,2", "--size", "3,3"]) == \
        ["grid", "--bbox=-1,2,-1.5e0,2", "--size", "3,3"]
    # a single negative number argparse reads itself; an option name stays an option
    assert with_negative_values_attached(["plot", "--azimuth", "-30", "--out", "-"]) == ["plot", "--azimuth", "-30", "--out", "-"]
    assert with_negative_values_attached(["grid", "--bbox", "--size"]) == ["grid", "--bbox", "--size"]
    out = tmp_path / "g.npz"
    assert main(["grid", "--data", "table1", "--function", "franke", "--size", "3,3", "--bbox", "-1,2,-1,2",
                 "--out", str(out), "--quiet"]) == 0, capsys.readouterr().err
    assert np.load(out)["x"].tolist() == [-1.0, 0.5, 2.0]


@pytest.mark.parametrize("value", ["-1e300", "-2.5e1", "-5."])
def test_a_negative_number_argparse_does_not_read_as_one_is_the_option_s_value(value, capsys):
    """``--elevation -1e300`` was "expected one argument": argparse takes only ``-\\d+`` and
    ``-\\d*.\\d+`` for negative numbers. Now the value reaches the option, which judges it."""
    code = main(["plot", "surf", "--elevation", value, "--size", "40x10", "--out", "-"])
    err = capsys.readouterr().err
    assert "expected one argument" not in err
    if float(value) < -90:
        assert code == 2 and f"argument --elevation: expected a number from -90 to 90, got '{value}'" in err
    else:
        assert code == 0, err


def test_a_data_link_to_nothing_or_a_loop_of_links_says_so(tmp_path, capsys):
    # both said "--data loop: no such file", though `ls` shows the file right there
    (tmp_path / "a").symlink_to(tmp_path / "b")
    (tmp_path / "b").symlink_to(tmp_path / "a")
    (tmp_path / "dangling.csv").symlink_to(tmp_path / "gone.csv")
    assert main(["report", "--data", str(tmp_path / "a")]) == 2
    assert f"--data {tmp_path / 'a'}: a loop of symbolic links" in _one_error_line(capsys)
    assert main(["report", "--data", str(tmp_path / "dangling.csv")]) == 2
    assert f"--data {tmp_path / 'dangling.csv'}: a symbolic link to {tmp_path / 'gone.csv'}, which does not exist" \
        in _one_error_line(capsys)


@pytest.mark.parametrize("command", ["tui", "report", "plot", "plugins", "eval", "grid", "export", "dem"])
def test_every_commands_help_reads_as_plain_text(capsys, command):
    # report, plot and tui opened with their module docstring's markup
    # ("``bezsurf report``: max and RMS errors..."), and grid and export said "- for standard
    # output" twice in one line ("(- writes CSV); - for standard output")
    with pytest.raises(SystemExit) as info:
        main([command, "--help"])
    text = capsys.readouterr().out
    assert info.value.code == 0 and text.startswith(f"usage: bezsurf {command}")
    assert "``" not in text
    # the option's own entry: the last " --out " (the usage line names it first, then --data's help)
    words = " ".join(text.split())
    out_help = words.rpartition(" --out ")[2].partition(" --force ")[0] if " --out " in words else ""
    assert len(re.findall(r"(?<![\w-])-(?![\w-])", out_help)) <= 1, out_help  # "-" explained once


def test_control_characters_in_a_file_name_reach_no_terminal_raw(tmp_path, capsys):
    # `bezsurf eval --data *.csv` in a directory holding a file named "x\x1b[2J.csv" cleared
    # the screen with the error naming it
    name = str(tmp_path / "x\x1b[2J\u202e.csv")
    assert main(["eval", "--data", name, "--at", name]) == 2
    err = _one_error_line(capsys)
    assert "\x1b" not in err and "\u202e" not in err and "x\\x1b[2J\\u202e.csv: no such file" in err


@pytest.mark.parametrize("argv, alternative", [
    (["eval", "--data", "halton:20", "--function", "franke", "--at", "{q}"], " (or - for standard output)"),
    (["plot", "surf"], " (or - for standard output)"),
    (["dem", "--data", "{q}", "--cell", "1"], ""),
])
def test_an_empty_out_is_refused_not_taken_for_the_terminal(tmp_path, capsys, argv, alternative):
    # `bezsurf eval ... --out "$OUT"` with OUT unset wrote the CSV to the terminal, exit 0
    queries = tmp_path / "q.csv"
    queries.write_text("x,y,z\n0.2,0.3,1\n0.5,0.5,2\n0.6,0.1,3\n")
    assert main([word.format(q=queries) for word in argv] + ["--out", ""]) == 2
    err = _one_error_line(capsys)
    assert err == f"bezsurf: error: --out '': expected a file name{alternative}\n"
