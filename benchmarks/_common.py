"""Shared helpers for the hand-run benchmarks: machine description, timing, JSON output.

The benchmarks are scripts, not a package: each one puts the repository root on ``sys.path``
and imports this module as ``_common``.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import platform
import resource
import sys
import time
from pathlib import Path
from typing import Any, Callable

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def cpu_model() -> str:
    """The CPU model name from /proc/cpuinfo (or platform's guess elsewhere)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def total_ram_gib() -> float:
    """Physical memory in GiB (Linux sysconf)."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    except (ValueError, OSError, AttributeError):
        return float("nan")


def machine_info() -> dict[str, Any]:
    """Machine and library versions, recorded with every result file."""
    import matplotlib
    import numpy
    import scipy

    try:
        load = os.getloadavg()
    except OSError:
        load = (float("nan"),) * 3
    return {
        "date": _dt.datetime.now().isoformat(timespec="seconds"),
        "nproc": os.cpu_count(),
        "cpu": cpu_model(),
        "ram_gib": round(total_ram_gib(), 1),
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
        "matplotlib": matplotlib.__version__,
        "platform": platform.platform(),
        "loadavg_at_start": [round(v, 2) for v in load],
        "openblas_coretype": os.environ.get("OPENBLAS_CORETYPE"),
        **git_state(),
    }


def git_state() -> dict[str, Any]:
    """The commit measured, and whether engine/ or plugins/ differ from it in the work tree."""
    import subprocess

    def git(*args: str) -> str:
        try:
            return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, timeout=10).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            return ""

    return {"commit": git("rev-parse", "--short", "HEAD") or "unknown",
            "engine_dirty": bool(git("status", "--porcelain", "--", "engine", "plugins"))}


def describe_machine(info: dict[str, Any]) -> str:
    return (
        f"{info['nproc']} cores, {info['cpu']}, {info['ram_gib']} GiB RAM; Python {info['python']}, "
        f"numpy {info['numpy']}, scipy {info['scipy']}, matplotlib {info['matplotlib']}; "
        f"load average at start {info['loadavg_at_start']}; commit {info.get('commit')}"
        f"{' (engine/plugins modified in the work tree)' if info.get('engine_dirty') else ''}"
    )


def best_time(fn: Callable[[], Any], repeats: int) -> tuple[float, Any]:
    """Best wall time (time.perf_counter) of ``repeats`` calls, and the last result."""
    best = math.inf
    result = None
    for _ in range(max(1, repeats)):
        result = None  # let the previous result go before the next run
        started = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - started)
    return best, result


def max_rss_mib() -> float:
    """Peak resident set size of this process so far, in MiB (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def write_json(path: str | None, payload: dict[str, Any]) -> None:
    if not path:
        return
    Path(path).write_text(json.dumps(payload, indent=2, default=_jsonable) + "\n")


def _jsonable(obj: Any) -> Any:
    try:
        return float(obj)
    except (TypeError, ValueError):
        return str(obj)


def fmt(value: float, digits: int = 2) -> str:
    """A compact number for tables: 3 significant digits in e-notation below 1e-2."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "nan"
    if value == 0:
        return "0"
    if abs(value) < 1e-2 or abs(value) >= 1e4:
        return f"{value:.{digits}e}"
    return f"{value:.{digits + 1}g}"
