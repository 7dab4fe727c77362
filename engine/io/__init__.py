"""Data in and out: reading scattered points from files, writing grids, meshes and results.

* :func:`load_sites` gives the sites of a data spec (``table1``, ``halton:N``, a file);
* :func:`load` reads ``(x, y, z)`` points from CSV/TSV/whitespace text, ``.npy``/``.npz``,
  PLY/OBJ/... (meshio) and LAS/LAZ (laspy, optional) into a :class:`PointSet`;
* :func:`atomic_path` / :func:`atomic_write` make every output appear whole or not at all;
* :mod:`engine.io.export` writes a surface's grid (CSV/NPY/NPZ) and triangle meshes.

Problems with a file raise :class:`DataFileError`, a ``ValueError`` naming the file and line.
"""

from engine.io.atomic import atomic_path, atomic_write
from engine.io.errors import DataFileError
from engine.io.pointset import PointSet
from engine.io.reader import load, load_xy
from engine.io.sites import load_sites

__all__ = ["DataFileError", "PointSet", "atomic_path", "atomic_write", "load", "load_sites", "load_xy"]
