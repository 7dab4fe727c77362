"""Atomic outputs: the target appears complete or not at all, never partially written."""

from __future__ import annotations

import os
import re
import stat

import numpy as np
import pytest

from engine.io import atomic_path, atomic_write


def test_successful_write_lands_at_the_target_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "out.csv"
    with atomic_write(target) as handle:
        handle.write("x,y\n1,2\n")
        assert not target.exists()  # nothing visible until the block succeeds
    assert target.read_text() == "x,y\n1,2\n"
    assert [p.name for p in tmp_path.iterdir()] == ["out.csv"]


def test_failure_removes_the_temporary_and_keeps_the_old_file(tmp_path):
    target = tmp_path / "out.csv"
    target.write_text("old\n")
    with pytest.raises(RuntimeError, match="disk on fire"):
        with atomic_write(target) as handle:
            handle.write("half of the new")
            raise RuntimeError("disk on fire")
    assert target.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["out.csv"]


def test_interrupt_leaves_no_partial_file(tmp_path):
    target = tmp_path / "grid.npy"
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(target) as temporary:
            np.save(temporary, np.zeros(10))
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_temporary_keeps_the_suffix_so_writers_choose_the_format(tmp_path):
    target = tmp_path / "grid.npy"
    with atomic_path(target) as temporary:
        assert temporary.parent == tmp_path and temporary.suffix == ".npy"
        np.save(temporary, np.arange(3.0))  # numpy would append .npy to any other name
    np.testing.assert_array_equal(np.load(target), [0.0, 1.0, 2.0])
    assert [p.name for p in tmp_path.iterdir()] == ["grid.npy"]


def test_new_files_get_umask_permissions_and_existing_ones_keep_theirs(tmp_path):
    fresh = tmp_path / "fresh.txt"
    with atomic_write(fresh) as handle:
        handle.write("a")
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(fresh.stat().st_mode) == 0o666 & ~umask
    kept = tmp_path / "kept.txt"
    kept.write_text("old")
    kept.chmod(0o640)
    with atomic_write(kept) as handle:
        handle.write("new")
    assert stat.S_IMODE(kept.stat().st_mode) == 0o640 and kept.read_text() == "new"


def test_missing_directory_is_reported(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        with atomic_write(tmp_path / "nowhere" / "out.csv"):
            pass


def test_a_file_in_place_of_the_directory_is_named_as_a_file(tmp_path):
    # `--out data.csv/out.csv` said "directory data.csv does not exist", with data.csv right there
    (tmp_path / "data.csv").write_text("x,y,z\n")
    target = tmp_path / "data.csv" / "out.csv"
    with pytest.raises(NotADirectoryError, match=rf"^{re.escape(str(target))}: {re.escape(str(tmp_path / 'data.csv'))} "
                                                 "is not a directory$"):
        with atomic_write(target):
            raise AssertionError("written")
    assert (tmp_path / "data.csv").read_text() == "x,y,z\n"


def test_binary_mode_and_bad_mode(tmp_path):
    with atomic_write(tmp_path / "b.bin", "wb") as handle:
        handle.write(b"\x00\x01")
    assert (tmp_path / "b.bin").read_bytes() == b"\x00\x01"
    with pytest.raises(ValueError, match="mode must be"):
        with atomic_write(tmp_path / "c", "a"):
            pass


@pytest.mark.skipif(not os.path.isdir("/dev/fd"), reason="needs /dev/fd (Linux, macOS)")
def test_a_link_to_a_pipe_is_written_into():
    # `bezsurf export --out /dev/stdout | ...`: /dev/stdout is a link to /proc/PID/fd/1, which
    # resolves to a name like "pipe:[954765]" that is no file; it said "cannot write in
    # /proc/PID/fd: No such file or directory". The link opens the pipe: write through it.
    read_end, write_end = os.pipe()
    try:
        with atomic_write(f"/dev/fd/{write_end}") as handle:
            handle.write("through the pipe\n")
        assert os.read(read_end, 100) == b"through the pipe\n"
    finally:
        os.close(read_end)
        os.close(write_end)
