"""The layers point one way: engine at the bottom, plugins/ and the front ends (tui/) above it.

Each module is imported in a fresh interpreter (a forked child of a bare one), and what it
pulled into ``sys.modules`` is checked against what its layer may see.
"""

from __future__ import annotations

import json
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: top-level modules each layer must never import, even lazily at import time
FORBIDDEN = {
    "engine": ("tui", "plugins", "textual", "plotext"),
    "plugins": ("tui", "textual", "plotext"),
}

# The child script: pre-import the heavy third-party numerics (allowed everywhere, and slow to
# import 60 times), then fork once per module so that each import starts from that clean state.
_PROBE = r"""
import json, os, sys
import numpy, scipy.spatial, scipy.linalg, pluggy  # allowed in every layer
results = {}
for name in sys.argv[1:]:
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(read)
        try:
            __import__(name)
            loaded = sorted({m.split(".")[0] for m in sys.modules})
            payload = json.dumps({"ok": True, "loaded": loaded})
        except BaseException as exc:  # report, never hang the parent
            payload = json.dumps({"ok": False, "error": f"{type(exc).__name__}: {exc}"})
        os.write(write, payload.encode())
        os._exit(0)
    os.close(write)
    chunks = []
    while chunk := os.read(read, 65536):
        chunks.append(chunk)
    os.close(read)
    os.waitpid(pid, 0)
    results[name] = json.loads(b"".join(chunks))
print(json.dumps(results))
"""


def _modules(package: str) -> list[str]:
    names = [package]
    for info in pkgutil.walk_packages([str(ROOT / package)], prefix=f"{package}."):
        names.append(info.name)
    return names


def _probe(names: list[str]) -> dict[str, dict]:
    out = subprocess.run(
        [sys.executable, "-c", _PROBE, *names],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
    )
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


@pytest.mark.skipif(not hasattr(__import__("os"), "fork"), reason="needs os.fork")
@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_no_module_of_a_layer_imports_a_layer_above_it(layer):
    names = _modules(layer)
    assert len(names) > 3, names  # the walk found the package's modules
    results = _probe(names)
    problems = []
    for name, result in results.items():
        if not result["ok"]:
            problems.append(f"{name}: import failed: {result['error']}")
            continue
        above = sorted(set(result["loaded"]) & set(FORBIDDEN[layer]))
        if above:
            problems.append(f"{name} imports {', '.join(above)}")
    assert not problems, "\n".join(problems)


def test_the_probe_sees_an_import_of_a_forbidden_layer():
    # the check above must be able to fail: the app imports Textual at import time
    result = _probe(["tui.app"])["tui.app"]
    assert result["ok"] and "textual" in result["loaded"]
