"""One lock around parsing ``.npy`` headers, for the threads that read tiles and ranges at once.

numpy reads a ``.npy`` header's dict with :func:`ast.literal_eval`, and CPython 3.11's AST
construction keeps its recursion depth in per-interpreter state: two threads parsing at once
can fail with ``SystemError: AST constructor recursion depth mismatch`` (python/cpython#106905).
It happened in ``.ci/lowest`` (Python 3.11.7) with tile tasks on a ``distributed`` client of
two threads, each opening block files by ``np.load(..., mmap_mode="r")``. Opening a memory map
is only its header and an ``mmap``, so holding one lock for it costs the readers nothing; the
rows are read outside it.
"""

from __future__ import annotations

import os
import threading
from typing import Any

import numpy as np

#: held while numpy parses a ``.npy`` header anywhere in the engine (re-entrant: a whole ``.npz``
#: read holds it around ``np.load``)
HEADER_LOCK = threading.RLock()


def load_npy(path: str | os.PathLike, mmap_mode: str | None = None) -> Any:
    """``np.load(path, mmap_mode=...)`` (never unpickling) with its header parsed under
    :data:`HEADER_LOCK`.

    Parameters
    ----------
    path : str or path-like
        A ``.npy`` file (or what ``np.load`` makes of another file: an ``NpzFile`` for an archive).
    mmap_mode : {None, 'r', 'r+', 'c'}, optional
        As for ``np.load``. With ``None`` the array is memory-mapped under the lock and copied
        into memory outside it, so concurrent whole reads do not wait for each other.

    Returns
    -------
    numpy.ndarray or numpy.memmap or numpy.lib.npyio.NpzFile
        What ``np.load`` returns.
    """
    with HEADER_LOCK:
        loaded = np.load(path, mmap_mode=mmap_mode or "r", allow_pickle=False)
    if mmap_mode is None and isinstance(loaded, np.ndarray):
        return np.array(loaded)
    return loaded
