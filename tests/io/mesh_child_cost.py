"""What reading an HDF5-based mesh file in a child process costs (not collected by pytest): the
numbers in docs/data.md, "Exodus and other HDF5 formats".

    PYTHONPATH=. python tests/io/mesh_child_cost.py [READS]      # default 20 reads of each

A small valid Exodus file (5 vertices, 22 kB, written by meshio) is read ``READS`` times by
``engine.load`` (a child process per read: engine.io.isolated) and ``READS`` times by the
in-process path it replaced (``meshio.read`` under the Python-level time limit, warm: meshio
and netCDF4 already imported). Wall time, and CPU time of this process and of its children
(``resource.getrusage``), per read; the load average beside them.
"""

from __future__ import annotations

import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def _cpu() -> tuple[float, float]:
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime, children.ru_utime + children.ru_stime


def measure(read, reads: int) -> tuple[float, float, float]:
    """(wall, own CPU, children's CPU) per read, in seconds."""
    wall, (own, children) = time.perf_counter(), _cpu()
    for _ in range(reads):
        read()
    after_own, after_children = _cpu()
    return ((time.perf_counter() - wall) / reads, (after_own - own) / reads, (after_children - children) / reads)


def main(reads: int) -> None:
    import meshio

    import engine
    from engine.io import meshfiles

    path = Path(tempfile.mkdtemp()) / "small.exo"
    points = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 2.0], [0.0, 1.0, 3.0], [1.0, 1.0, 4.5], [0.5, 0.25, -1.0]])
    meshio.write(path, meshio.Mesh(points, [("triangle", np.array([[0, 1, 2], [1, 3, 2], [0, 4, 1]]))]))
    limit = meshfiles.read_seconds(path.stat().st_size)
    meshfiles._read_here(path, limit, None, False)  # warm: the in-process path's imports done once
    here = measure(lambda: meshfiles._read_here(path, limit, None, False), reads)
    child = measure(lambda: engine.load(path), reads)
    print(f"load average {' '.join(f'{v:.2f}' for v in os.getloadavg())}; {reads} reads of {path.stat().st_size} bytes each")
    print(f"{'read':<22}{'wall ms':>10}{'own CPU ms':>12}{'child CPU ms':>14}")
    for name, (wall, own, children) in (("in process (before)", here), ("child process (now)", child)):
        print(f"{name:<22}{wall * 1e3:>10.1f}{own * 1e3:>12.1f}{children * 1e3:>14.1f}")
    print(f"ratio child/in-process: wall {child[0] / here[0]:.0f} x, CPU {sum(child[1:]) / sum(here[1:]):.0f} x")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 20)
