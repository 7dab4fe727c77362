"""engine.background.run_beside: results and exceptions reach the caller; a stuck job never
keeps the process alive (``q`` in the app must end ``bezsurf tui`` even while a plugin hangs)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from engine.background import run_beside

ROOT = Path(__file__).resolve().parents[2]


def test_the_result_and_any_exception_reach_the_caller():
    assert run_beside(divmod, 7, 2).result(timeout=10) == (3, 1)
    with pytest.raises(SystemExit):  # BaseException too: a plugin's SystemExit is not lost
        run_beside(sys.exit, 3).result(timeout=10)


def test_a_job_that_never_ends_does_not_keep_the_interpreter_alive():
    code = "import time; from engine.background import run_beside; run_beside(time.sleep, 600)"
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, timeout=60, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
