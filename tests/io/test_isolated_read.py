"""HDF5-based mesh files (Exodus, ...) are read in a child process with a time limit: a read
stuck in C code (the HDF5 library under a damaged file), which no limit inside the process
stops, ends with one line naming the file, and leaves no process behind (issue 10, §4)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import engine
from engine.io import DataFileError, isolated, meshfiles

POINTS = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 2.0], [0.0, 1.0, 3.0], [1.0, 1.0, 4.5]])

#: a meshio whose read is stuck in C code (libc's sleep: no Python exception reaches it) for
#: this long, after writing its process id beside the file
STUCK_SECONDS = 20

STUCK_READ = f"""
import ctypes, os

def read(path, *args, **kwargs):
    with open(str(path) + ".pid", "w") as handle:
        handle.write(str(os.getpid()))
    ctypes.CDLL(None).sleep({STUCK_SECONDS})
    raise RuntimeError("the stuck read ended on its own")
"""


def _exodus(tmp_path: Path) -> Path:
    meshio = pytest.importorskip("meshio")
    pytest.importorskip("netCDF4")
    path = tmp_path / "mesh.exo"
    meshio.write(path, meshio.Mesh(POINTS, [("triangle", np.array([[0, 1, 2], [1, 3, 2]]))]))
    return path


@pytest.fixture
def stuck_meshio(tmp_path, monkeypatch):
    """meshio.read stuck in C code, in this process and in a child (a ``meshio`` package first on
    the ``sys.path`` the child is given)."""
    import meshio

    fake = tmp_path / "fake"
    (fake / "meshio").mkdir(parents=True)
    (fake / "meshio" / "__init__.py").write_text(STUCK_READ)
    namespace: dict = {}
    exec(STUCK_READ, namespace)
    monkeypatch.setattr(meshio, "read", namespace["read"])
    monkeypatch.syspath_prepend(str(fake))
    monkeypatch.setattr(meshfiles, "READ_SECONDS_BASE", 0.5)


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    with open(f"/proc/{pid}/stat") as handle:  # a zombie waiting for its new parent to reap it
        return handle.read().rsplit(")", 1)[1].split()[0] == "Z"


def test_a_valid_exodus_file_reads_in_a_child_as_it_did_in_the_process(tmp_path):
    path = _exodus(tmp_path)
    assert isolated.needs_child(path)
    points = engine.load(path)
    np.testing.assert_array_equal(np.column_stack([points.x, points.y, points.z]), POINTS)


def test_a_read_stuck_in_c_code_ends_at_the_limit_and_leaves_no_process(tmp_path, stuck_meshio):
    """Regression: a damaged Exodus file kept the HDF5 library busy in C code, where the
    in-process limit never lands (a fuzz run hung 13 minutes). Before: this took the whole
    20 s of the stuck read; now the child is killed at the limit (0.5 s after it started)."""
    path = _exodus(tmp_path)
    started = time.monotonic()
    with pytest.raises(DataFileError) as caught:
        engine.load(path)
    assert time.monotonic() - started < STUCK_SECONDS * 0.75
    assert str(caught.value).startswith(f"{path}: meshio did not finish reading it as .exo in 0.5")  # + 2 s a MiB
    assert str(caught.value).endswith(" s: the file is probably truncated or damaged")
    assert _gone(int(Path(f"{path}.pid").read_text()))


def test_ctrl_c_during_a_stuck_read_leaves_no_process(tmp_path, stuck_meshio, monkeypatch):
    import gc

    monkeypatch.setattr(meshfiles, "READ_SECONDS_BASE", 60.0)
    path = _exodus(tmp_path)
    pid_file = Path(f"{path}.pid")
    main, interrupted = threading.main_thread().ident, threading.Event()

    def interrupt() -> None:  # Ctrl-C once the child is inside its read
        deadline = time.monotonic() + 30
        while not pid_file.exists() and time.monotonic() < deadline:
            time.sleep(0.02)
        # again only if the first was lost (a handler run inside a __del__ is dropped): a second
        # one during the clean-up would interrupt the clean-up itself
        while not interrupted.is_set() and time.monotonic() < deadline:
            signal.pthread_kill(main, signal.SIGINT)
            interrupted.wait(5)

    thread = threading.Thread(target=interrupt, daemon=True)
    thread.start()
    gc.disable()  # hypothesis's gc callback is Python code: an interrupt raised in it is dropped
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)  # a fresh process's (a test may ignore it)
    try:
        with pytest.raises(KeyboardInterrupt):
            engine.load(path)
    finally:
        interrupted.set()
        signal.signal(signal.SIGINT, previous)
        gc.enable()
        thread.join()
    assert _gone(int(pid_file.read_text()))


def test_a_reader_killed_outright_takes_its_child_with_it(tmp_path, stuck_meshio):
    """SIGKILL runs no clean-up in the reader; the child (Linux's PR_SET_PDEATHSIG) ends too."""
    if not sys.platform.startswith("linux"):
        pytest.skip("PR_SET_PDEATHSIG is Linux's")
    path = _exodus(tmp_path)
    code = textwrap.dedent(f"""
        import sys
        import engine, meshio  # the real meshio here; the stuck one first on the path the child gets
        sys.path.insert(0, {str(tmp_path / "fake")!r})
        engine.load({str(path)!r})
    """)
    real = [p for p in sys.path if p and p != str(tmp_path / "fake")]
    reader = subprocess.Popen([sys.executable, "-c", code], env=dict(os.environ, PYTHONPATH=os.pathsep.join(real)),
                              stderr=subprocess.DEVNULL)
    try:
        pid_file = Path(f"{path}.pid")
        deadline = time.monotonic() + 60
        while not pid_file.exists() and time.monotonic() < deadline and reader.poll() is None:
            time.sleep(0.02)
        assert pid_file.exists(), "the child never began its read"
    finally:
        reader.kill()
        reader.wait()
    child = int(pid_file.read_text())
    deadline = time.monotonic() + 30
    while not _gone(child) and time.monotonic() < deadline:
        time.sleep(0.02)
    assert _gone(child)


def test_what_meshio_raises_in_the_child_is_one_line_naming_the_file(tmp_path):
    _exodus(tmp_path)
    path = tmp_path / "junk.exo"
    path.write_bytes(b"not netCDF at all\n" * 10)
    with pytest.raises(DataFileError, match=r"junk.exo: meshio could not read it as .exo: .*Unknown file format") as caught:
        engine.load(path)
    assert "\n" not in str(caught.value)


def test_a_child_that_cannot_start_is_one_line_naming_the_file(tmp_path, monkeypatch):
    path = _exodus(tmp_path)
    monkeypatch.setattr(isolated, "_CHILD", tmp_path / "no-such-child.py")
    with pytest.raises(OSError, match=r"mesh.exo: the process started to read it ended before it gave a result "
                                      r"\(exit status 2\): .*no-such-child.py"):
        engine.load(path)


def test_a_format_whose_reader_needs_a_missing_package_says_which(tmp_path):
    """Regression: a .cgns, .med or .h5m file without h5py said "meshio could not read it as
    .cgns: No module named 'h5py'"."""
    try:
        import h5py  # noqa: F401
    except ImportError:
        pass
    else:
        pytest.skip("h5py is installed here")
    path = tmp_path / "mesh.cgns"
    path.write_bytes(b"\x89HDF\r\n\x1a\n" + bytes(100))
    with pytest.raises(DataFileError, match=r"^.*mesh.cgns: reading .cgns files needs the Python package h5py, "
                                            r"which is not installed: pip install h5py$"):
        engine.load(path)


def test_a_process_with_many_files_open_still_reads_in_a_child(tmp_path):
    """Regression: the wait for the child used select.select, which refuses descriptors past
    1023: in a process with that many files open the read was "filedescriptor out of range"."""
    import resource

    path = _exodus(tmp_path)
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if max(soft, hard if hard != resource.RLIM_INFINITY else 4096) < 1100:
        pytest.skip("cannot open 1100 files here")
    resource.setrlimit(resource.RLIMIT_NOFILE, (max(soft, 1100), hard))
    held = []
    try:
        while not held or held[-1] < 1030:
            held.append(os.open(os.devnull, os.O_RDONLY))
        points = engine.load(path)
    finally:
        for fd in held:
            os.close(fd)
        resource.setrlimit(resource.RLIMIT_NOFILE, (soft, hard))
    assert len(points.x) == len(POINTS)
