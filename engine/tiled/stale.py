"""Temporaries named after the process that made them, so that a later run removes those a killed
run left behind.

A run killed outright (SIGKILL, the OOM killer) runs no clean-up: its scratch blocks (a copy of
every point of a table, gigabytes at 10⁸ points) and its half-written Zarr directory stayed for
ever. Their names hold the host and process id, ``{prefix}{host}-{pid}-{random}{suffix}``, and
:func:`remove_stale` removes, in one directory, those of this host whose process no longer runs
(the host, since a scratch directory on shared storage is seen by the processes of other
machines, whose ids say nothing here).
"""

from __future__ import annotations

import os
import re
import shutil
import socket
import tempfile

from engine.io.atomic import process_running


def make_directory(directory: str | os.PathLike | None, prefix: str, suffix: str = "") -> str:
    """A new directory ``{prefix}{host}-{pid}-{random}{suffix}`` in ``directory`` (default the
    system's temporary directory), after removing the stale ones of the same naming there."""
    remove_stale(directory if directory is not None else tempfile.gettempdir(), prefix, suffix)
    return tempfile.mkdtemp(prefix=f"{prefix}{socket.gethostname()}-{os.getpid()}-", suffix=suffix, dir=directory)


def owned_name(prefix: str, suffix: str = "", tag: str = "0") -> str:
    """The name ``{prefix}{host}-{pid}-{tag}{suffix}`` (one this process owns, for a rename)."""
    return f"{prefix}{socket.gethostname()}-{os.getpid()}-{tag}{suffix}"


def remove_stale(directory: str | os.PathLike, prefix: str, suffix: str = "") -> list[str]:
    """Remove the files and directories of this naming in ``directory`` whose process (on this
    host) no longer runs; return their paths. Errors (another user's, a race) leave them."""
    pattern = re.compile(re.escape(prefix) + r"(.+)-(\d+)-[A-Za-z0-9_]+" + re.escape(suffix) + "$")
    host, removed = socket.gethostname(), []
    try:
        names = os.listdir(directory)
    except OSError:
        return removed
    for name in names:
        match = pattern.match(name)
        if not match or match.group(1) != host or process_running(int(match.group(2))):
            continue
        path = os.path.join(directory, name)
        try:
            if os.path.isdir(path) and not os.path.islink(path):
                shutil.rmtree(path)
            else:
                os.unlink(path)
        except OSError:
            continue
        removed.append(path)
    return removed
