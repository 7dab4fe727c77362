"""Every reader, fed truncated, garbled or re-encoded files: it reads points or raises a
DataFileError (a ValueError) naming the file, and the line for text; never another exception,
never a hang, never meshio's exit(1) (issue 10, §4)."""

from __future__ import annotations

import contextlib
import io
import signal
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, note, settings
from hypothesis import strategies as st

import engine
from engine.io import DataFileError, meshfiles, reader

POINTS = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 2.0], [0.0, 1.0, 3.0], [1.0, 1.0, 4.5], [0.5, 0.25, -1.0]])
TEXT = (".csv", ".tsv", ".txt", ".xyz")


def _valid_bytes(suffix: str) -> bytes:
    """A small valid file of each format the readers take."""
    if suffix == ".csv":
        return ("x,y,z\n" + "".join(f"{a},{b},{c}\n" for a, b, c in POINTS)).encode()
    if suffix == ".tsv":
        return ("x\ty\tz\n" + "".join(f"{a}\t{b}\t{c}\n" for a, b, c in POINTS)).encode()
    if suffix in (".txt", ".xyz"):
        return "".join(f"{a} {b} {c}\n" for a, b, c in POINTS).encode()
    buffer = io.BytesIO()
    if suffix == ".npy":
        np.save(buffer, POINTS)
        return buffer.getvalue()
    if suffix == ".npz":
        np.savez(buffer, x=POINTS[:, 0], y=POINTS[:, 1], z=POINTS[:, 2])
        return buffer.getvalue()
    if suffix == ".las":
        laspy = pytest.importorskip("laspy")
        header = laspy.LasHeader(point_format=3, version="1.2")
        header.scales = [0.001] * 3
        las = laspy.LasData(header)
        las.x, las.y, las.z = POINTS.T
        las.write(buffer)
        return buffer.getvalue()
    import meshio

    mesh = meshio.Mesh(POINTS, [("triangle", np.array([[0, 1, 2], [1, 3, 2]]))])
    path = Path(_SCRATCH) / f"valid{suffix}"
    options = {"binary": False} if suffix in (".ply", ".vtk") else {}
    try:
        with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
            warnings.simplefilter("ignore")
            meshio.write(path, mesh, **options)
    except Exception as exc:  # a writer needing an optional module (netCDF4 for Exodus)
        pytest.skip(f"meshio cannot write {suffix} here: {exc}")
    return path.read_bytes()


_SCRATCH = "/tmp"
#: Exodus's other suffixes: the same reader as .exo's, whose reads (in a child process, a few
#: tenths of a second each: engine.io.isolated) the fuzz need not triple
EXODUS_ALIASES = (".e", ".ex2")
#: every suffix engine.load reads through meshio, except those meshio cannot write here (HDF5
#: formats without h5py, and formats of volume cells only) to make a valid file from. Exodus
#: (netCDF-4, HDF5 underneath) is read in a child process killed at the time limit: a damaged
#: file that keeps the HDF5 library in C code (a run hung 13 min on one draw before) is a
#: "did not finish" error like meshio's endless Python loops
MESH_SUFFIXES = tuple(sorted(
    s for s in meshfiles.meshio_suffixes()
    if s not in reader.TEXT_SUFFIXES and s not in (".cgns", ".f3grid", ".h5m", ".hmf", ".med", ".su2", ".svg", ".xdmf", ".xmf")
    and s not in EXODUS_ALIASES
))
SUFFIXES = (".csv", ".tsv", ".txt", ".xyz", ".npy", ".npz", ".las", *MESH_SUFFIXES)


@st.composite
def damaged(draw):
    suffix = draw(st.sampled_from(SUFFIXES))
    data = _VALID[suffix]
    how = draw(st.sampled_from(["truncate", "garble", "insert", "encode", "empty-lines"]))
    if how == "truncate":
        data = data[: draw(st.integers(0, len(data)))]
    elif how == "garble":
        start = draw(st.integers(0, len(data)))
        junk = draw(st.binary(min_size=1, max_size=16))
        data = data[:start] + junk + data[start + len(junk):]
    elif how == "insert":
        start = draw(st.integers(0, len(data)))
        data = data[:start] + draw(st.binary(min_size=1, max_size=32)) + data[start:]
    elif how == "encode" and suffix in TEXT:
        encoding = draw(st.sampled_from(["utf-16", "utf-32", "latin-1", "utf-8-sig", "cp1252"]))
        data = data.decode().encode(encoding)
    else:
        data = data.replace(b"\n", b"\n\n\x00\n", 1)
    return suffix, how, data


_VALID: dict[str, bytes] = {}


@pytest.fixture(scope="module", autouse=True)
def _valid_files(tmp_path_factory):
    global _SCRATCH
    _SCRATCH = str(tmp_path_factory.mktemp("valid"))
    for suffix in SUFFIXES:
        try:
            _VALID[suffix] = _valid_bytes(suffix)
        except pytest.skip.Exception:
            _VALID[suffix] = b""


class _Hang(Exception):
    pass


def _alarm(signum, frame):
    raise _Hang("the reader did not return within 10 s")


@settings(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(case=damaged())
def test_a_damaged_file_reads_or_fails_with_one_clear_error(tmp_path, case, monkeypatch):
    suffix, how, data = case
    # meshio loops for ever on some truncated files (Nastran, Gmsh, TetGen, MDPA, Tecplot):
    # its reads get a shorter time limit here than the 5 s users get, to keep the run short (a
    # valid read cut off by it on a busy machine is a "did not finish" error, also accepted)
    monkeypatch.setattr(meshfiles, "READ_SECONDS_BASE", 0.1)
    if not _VALID[suffix]:
        pytest.skip(f"no writer for {suffix} here")
    path = tmp_path / f"damaged{suffix}"
    path.write_bytes(data)
    note(f"{suffix} {how} {len(data)} bytes")
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, 10.0)
    try:
        with warnings.catch_warnings(record=True) as shown:
            warnings.simplefilter("error")
            # the one warning a readable file may earn (a damaged mesh can read flat beside other
            # per-vertex values): one line naming the file, as the errors below
            warnings.simplefilter("always", meshfiles.FlatMeshWarning)
            points = engine.load(path)
        for warning in shown:
            assert str(warning.message).startswith(str(path)) and "\n" not in str(warning.message), warning
        assert len(points.x) == len(points.y) == len(points.z) >= 1
        outcome = "points"
        assert np.isfinite(points.x).all() and np.isfinite(points.z).all()
    except DataFileError as exc:
        message = str(exc)
        assert message.startswith(str(path)) and "\n" not in message, message
        assert len(message) < 1000
        outcome = "did not finish" if "did not finish" in message else "DataFileError"
        if suffix in TEXT and "empty" not in message and "encoding" not in message:
            assert exc.lines or "line" in message, f"a text error without its line: {message}"
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    event(f"{suffix}: {outcome}")  # counts by format and outcome: pytest --hypothesis-show-statistics


def test_a_mesh_reader_that_never_returns_is_stopped_with_a_data_file_error(tmp_path, monkeypatch):
    """Regression: meshio's Nastran reader loops for ever on a file cut after its header."""
    monkeypatch.setattr(meshfiles, "READ_SECONDS_BASE", 0.5)
    path = tmp_path / "cut.nas"
    path.write_text("$ Nastran file\nBEGIN BULK")
    with pytest.raises(DataFileError, match=r"cut.nas: meshio did not finish reading it as .nas in 0.5 s: .*truncated"):
        engine.load(path)


def test_the_time_limit_works_in_any_thread_and_leaves_nothing_pending():
    import threading
    import time

    def spin():
        while True:
            pass

    caught = []

    def worker():
        try:
            with meshfiles.time_limit(0.2):
                spin()
        except meshfiles.ReadTimeout:
            caught.append("stopped")

    thread = threading.Thread(target=worker)
    thread.start()
    thread.join(5)
    assert caught == ["stopped"]
    with meshfiles.time_limit(0.05):
        pass
    time.sleep(0.2)  # the cancelled timer raises nothing later


def test_a_time_limit_dropped_once_is_delivered_again():
    """The limit's exception is raised asynchronously: one that lands in a gc callback or a
    ``__del__`` is printed and dropped while meshio's loop goes on (the fuzz run showed one in
    hypothesis's gc callback). It is delivered again until the block ends."""
    import time

    dropped, deadline = [], time.monotonic() + 3.0
    with pytest.raises(meshfiles.ReadTimeout):
        with meshfiles.time_limit(0.05):
            while time.monotonic() < deadline:
                try:
                    while time.monotonic() < deadline:
                        pass
                except meshfiles.ReadTimeout:
                    if dropped:  # the second delivery: let it end the block
                        raise
                    dropped.append(time.monotonic())  # the first: dropped, as a gc callback would
    assert dropped and time.monotonic() < deadline, "the limit was delivered once and the loop ran on"


def test_a_ply_cut_inside_its_header_fails_at_once(tmp_path):
    """Regression: meshio looped for ever (9 minutes, killed) looking for end_header."""
    path = tmp_path / "broken.ply"
    path.write_text("ply\nformat ascii 1.0\nelement vertex 3\n")
    with pytest.raises(DataFileError, match="broken.ply: truncated PLY: the header has no end_header"):
        engine.load(path)


@pytest.mark.parametrize("suffix", [".ply", ".vtk"])
def test_meshio_exit_on_an_empty_file_is_a_data_file_error(tmp_path, suffix, capsys):
    """Regression: meshio calls exit(1) on an empty .ply/.vtk (SystemExit escaped engine.load)."""
    path = tmp_path / f"empty{suffix}"
    path.write_bytes(b"")
    with pytest.raises(DataFileError, match="empty"):
        engine.load(path)
    path.write_bytes(b"# vtk DataFile Version 4.2\n" if suffix == ".vtk" else b"ply\nend_header\n")
    with pytest.raises(DataFileError, match=f"empty{suffix}"):
        engine.load(path)
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err == ""  # meshio's own prints kept off the terminal


def test_a_truncated_npz_and_an_object_npz_name_the_file(tmp_path):
    good = io.BytesIO()
    np.savez(good, x=POINTS[:, 0], y=POINTS[:, 1], z=POINTS[:, 2])
    cut = tmp_path / "cut.npz"
    cut.write_bytes(good.getvalue()[: len(good.getvalue()) // 2])
    with pytest.raises(DataFileError, match="cut.npz: not a readable .npz archive"):
        engine.load(cut)
    objects = tmp_path / "objects.npz"
    np.savez(objects, x=np.array([1, "a"], dtype=object), y=np.zeros(2), z=np.zeros(2))
    with pytest.raises(DataFileError, match="objects.npz: .*Python objects"):
        engine.load(objects)


def test_las_messages_say_what_is_wrong(tmp_path):
    laspy = pytest.importorskip("laspy")
    data = _valid_bytes(".las")
    offset = laspy.read(io.BytesIO(data)).header.offset_to_point_data
    cut = tmp_path / "cut.las"
    cut.write_bytes(data[:offset])
    with pytest.raises(DataFileError, match=f"cut.las: truncated: the header says {len(POINTS)} points but the file holds 0"):
        engine.load(cut)
    junk = tmp_path / "badformat.las"
    junk.write_bytes(b"LASF" + bytes(300))
    with pytest.raises(DataFileError, match="badformat.las: not a readable LAS file"):
        engine.load(junk)
    other = tmp_path / "other.las"
    other.write_bytes(b"PK\x03\x04" + bytes(300))
    with pytest.raises(DataFileError, match="not a LAS file"):
        engine.load(other)


def test_a_message_quotes_at_most_a_few_hundred_characters(tmp_path):
    path = tmp_path / "wide.csv"
    path.write_text(",".join(f"column{i}" for i in range(100_000)) + "\n" + ",".join("1" * 100_000) + "\n")
    with pytest.raises(DataFileError) as caught:
        engine.load(path, columns="a,b,c")
    message = str(caught.value).replace(str(path), "wide.csv")  # the temp dir's length is not ours
    assert len(message) < 300 and "(columns: column0, column1," in message and "column9 and 99990 more)" in message
    with pytest.raises(DataFileError) as caught:
        engine.load(path)
    message = str(caught.value).replace(str(path), "wide.csv")  # the advice at its end survives the cut
    assert len(message) < 300 and message.endswith("choose them with --columns (columns=), e.g. --columns column0,column1,column2 (line 1)")


def test_a_damaged_count_asking_for_petabytes_is_a_data_file_error(tmp_path, monkeypatch):
    """Regression (found by the fuzz): a garbled .meshb count made numpy ask for 4.48 PiB and
    the MemoryError escaped engine.load."""
    import meshio

    def greedy(path, *args, **kwargs):
        raise MemoryError("Unable to allocate 4.48 PiB")

    monkeypatch.setattr(meshio, "read", greedy)
    path = tmp_path / "count.meshb"
    path.write_bytes(b"\x01\x00\x00\x00" + bytes(60))
    with pytest.raises(DataFileError, match="count.meshb: meshio ran out of memory reading it: a damaged"):
        engine.load(path)
