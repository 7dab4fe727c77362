"""Plugin files and the environment variables that name them, block plugins or limit their time.

Entry points are pluggy's to load (``load_setuptools_entrypoints``); a plugin *file* is
imported here, under a private module name, without putting its directory on ``sys.path``.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Mapping

#: environment variables: plugin files (``os.pathsep``-separated), names to block
#: (comma-separated), and the seconds plugin code may take to import or to run one hook
ENV_PLUGINS = "BEZSURF_PLUGINS"
ENV_DISABLE = "BEZSURF_DISABLE_PLUGINS"
ENV_TIMEOUT = "BEZSURF_PLUGIN_TIMEOUT"
DEFAULT_TIMEOUT = 10.0

#: ``PluginFile.origin`` of a file named with ``--plugin``: its problems make the CLI fail
ORIGIN_COMMAND_LINE = "--plugin"


@dataclass(frozen=True)
class PluginFile:
    """A plugin file to load: its path and who named it (``--plugin`` or ``BEZSURF_PLUGINS``)."""

    path: str
    origin: str = ORIGIN_COMMAND_LINE


def from_environment(environ: Mapping[str, str] | None = None) -> tuple[list[PluginFile], list[str]]:
    """The files in ``BEZSURF_PLUGINS`` and the names in ``BEZSURF_DISABLE_PLUGINS``.

    >>> from_environment({ENV_PLUGINS: "a.py" + os.pathsep + "b.py", ENV_DISABLE: "peaks, x"})[1]
    ['peaks', 'x']
    """
    env = os.environ if environ is None else environ
    files = [PluginFile(p, ENV_PLUGINS) for p in env.get(ENV_PLUGINS, "").split(os.pathsep) if p.strip()]
    return files, [n.strip() for n in env.get(ENV_DISABLE, "").split(",") if n.strip()]


def timeout_from_environment() -> tuple[float, str | None]:
    """``BEZSURF_PLUGIN_TIMEOUT`` in seconds, and the problem if it is not a positive number."""
    text = os.environ.get(ENV_TIMEOUT, "").strip()
    try:
        if not text or 0 < float(text) < float("inf"):
            return float(text or DEFAULT_TIMEOUT), None
    except ValueError:
        pass
    return DEFAULT_TIMEOUT, f"{ENV_TIMEOUT}={text!r} is not a positive number of seconds; using {DEFAULT_TIMEOUT:g}"


def block_key(name: str) -> str:
    """How ``BEZSURF_DISABLE_PLUGINS`` compares names: case-insensitive, with ``-``, ``_`` and
    ``.`` equivalent, as distribution names are (``Bezsurf_Peaks`` blocks ``bezsurf-peaks``)."""
    return re.sub(r"[-_.]+", "-", name.strip()).lower()


def file_problem(path: Path) -> str | None:
    """Why ``path`` cannot be a plugin file, or ``None``."""
    if not path.is_file():
        return ("is a directory" if path.is_dir() else "does not exist") + "; give the path of a .py file"
    return None if path.suffix == ".py" else "is not a Python file (.py)"


def import_file(path: Path) -> ModuleType:
    """Import one file under a unique module name (its directory is *not* put on ``sys.path``).

    The module is entered in ``sys.modules`` while it runs, as a normal import would (dataclasses
    and pickling look it up there), and removed again if it fails.
    """
    digest = hashlib.sha1(str(path).encode()).hexdigest()[:10]
    module_name = f"bezsurf_plugin_{re.sub(r'[^0-9A-Za-z_]', '_', path.stem)}_{digest}"
    spec = importlib.util.spec_from_file_location(module_name, path)
    if spec is None or spec.loader is None:  # pragma: no cover - .py files always have a loader
        raise ImportError(f"cannot import {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        sys.modules.pop(module_name, None)
        raise
    return module
