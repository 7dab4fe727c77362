"""``.npy`` headers are parsed one thread at a time (:mod:`engine.io.npy_headers`): CPython
3.11's AST construction is not thread-safe, and two tile tasks opening block files at once
failed ``.ci/lowest`` with ``SystemError: AST constructor recursion depth mismatch``."""

from __future__ import annotations

import ast
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from engine.io import arrays
from engine.io.npy_headers import load_npy


@pytest.fixture
def overlaps(monkeypatch) -> list[int]:
    """``ast.literal_eval`` made slow (it sleeps, letting other threads run) and counted: the
    list records how many threads were inside it at each entry."""
    inside = 0
    guard = threading.Lock()
    seen: list[int] = []
    real = ast.literal_eval

    def slow(node_or_string):
        nonlocal inside
        with guard:
            inside += 1
            seen.append(inside)
        try:
            time.sleep(0.002)
            return real(node_or_string)
        finally:
            with guard:
                inside -= 1

    monkeypatch.setattr(ast, "literal_eval", slow)
    return seen


def many_threads(function, count: int = 32) -> list:
    with ThreadPoolExecutor(8) as pool:
        return list(pool.map(lambda _: function(), range(count)))


@pytest.mark.parametrize("mmap_mode", [None, "r"])
def test_threads_opening_npy_files_parse_one_header_at_a_time(tmp_path, overlaps, mmap_mode):
    path = tmp_path / "block.npy"
    np.save(path, np.arange(30.0).reshape(3, 10))
    loaded = many_threads(lambda: load_npy(path, mmap_mode))
    assert len(overlaps) == 32 and max(overlaps) == 1
    for array in loaded:
        np.testing.assert_array_equal(array, np.arange(30.0).reshape(3, 10))


def test_threads_reading_ranges_of_npy_and_npz_files_parse_one_header_at_a_time(tmp_path, overlaps):
    xyz = np.random.default_rng(0).random((3, 50))
    np.save(tmp_path / "p.npy", xyz.T)
    np.savez(tmp_path / "p.npz", x=xyz[0], y=xyz[1], z=xyz[2])
    np.savez_compressed(tmp_path / "c.npz", x=xyz[0], y=xyz[1], z=xyz[2])
    chosen = arrays.npz_columns(tmp_path / "p.npz", None, "xyz")[1]
    readers = [lambda: arrays.read_npy_range(tmp_path / "p.npy", [0, 1, 2], 10, 20),
               lambda: arrays.read_npz_range(tmp_path / "p.npz", chosen, 10, 20),
               lambda: arrays.read_npz_range(tmp_path / "c.npz", chosen, 10, 20),
               lambda: arrays.read_npz(tmp_path / "c.npz", None, "xyz")]
    results = many_threads(lambda: [read() for read in readers], count=16)
    assert max(overlaps) == 1
    for ranges_npy, ranges_stored, ranges_compressed, whole in results:
        for got in (ranges_npy, ranges_stored, ranges_compressed):
            np.testing.assert_array_equal(np.array(got), xyz[:, 10:20])
        np.testing.assert_array_equal(np.array(whole), xyz)
