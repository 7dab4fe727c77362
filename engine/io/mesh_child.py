"""The program a child process runs to read one mesh file with meshio (:mod:`engine.io.isolated`).

Run as ``python -I -S mesh_child.py JSON``, the JSON an object: ``path`` (the parent's
``sys.path``), ``file``, ``seconds`` (the read's time limit) and ``preload`` (modules the
reader will import, imported before the read's time starts: netCDF4 for Exodus takes a tenth
of a second). It imports nothing of bezsurf (only the standard library, numpy and meshio,
found on the parent's ``sys.path``), so that it starts in a few tenths of a second; it reads
``file`` and writes, on its standard output:

* ``R`` once it is about to read (its start-up, on a busy machine seconds, is not the file's
  fault: the parent's time limit for the read starts here);
* then ``D`` and the vertices as a ``.npz`` archive (``points``, then each numeric per-vertex
  array, named in ``names.json``'s JSON list), or ``E`` and one JSON object
  ``{"kind": "memory" | "exit" | "error", "message": ...}`` for what meshio raised.

Whatever meshio or the libraries under it print goes to standard error, which the parent
keeps to itself. The process ends itself (``SIGALRM``, default action: the kernel ends it even
inside C code) ``seconds`` + 2 s after the read began, and when its parent dies (Linux's
``PR_SET_PDEATHSIG``): a read stuck inside the HDF5 library never outlives its reader.
"""

import sys


def _die_with_parent() -> None:
    """Linux: be sent SIGKILL when the parent process ends (a parent killed by SIGKILL cannot
    kill its child itself). Elsewhere nothing: the alarm still ends the process."""
    try:
        import ctypes
        import signal

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError, TypeError):  # not Linux, or no prctl: the alarm suffices
        pass


def _end_by_alarm(seconds: float) -> None:
    """End this process ``seconds`` from now, whatever it is doing (a handler in Python would
    wait for C code to return; the default action does not)."""
    import math
    import signal

    if hasattr(signal, "alarm"):
        signal.signal(signal.SIGALRM, signal.SIG_DFL)
        if hasattr(signal, "pthread_sigmask"):  # a mask inherited from the parent's thread
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGALRM})
        signal.alarm(max(1, math.ceil(seconds)))


def main(argv: list) -> int:
    import json
    import os

    job = json.loads(argv[1])
    name, seconds = job["file"], float(job["seconds"])
    sys.path[:] = [p for p in job["path"] if isinstance(p, str)]
    _die_with_parent()
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # what meshio and the C libraries print goes to standard error, not into the result

    import io
    import warnings

    import numpy as np

    import meshio

    for module in job.get("preload", ()):
        try:
            __import__(module)
        except ImportError:  # meshio's reader says so itself, as it would in the parent
            pass
    out.write(b"R")
    out.flush()
    _end_by_alarm(seconds + 2.0)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the parent reports the file's problems, not the readers' warnings
            mesh = meshio.read(name)
        points = np.asarray(mesh.points, dtype=float)
        names, arrays = [], [points]
        for key, data in mesh.point_data.items():
            data = np.asarray(data)
            if points.ndim == 2 and data.shape == (len(points),) and data.dtype.kind in "biuf":
                names.append(str(key))
                arrays.append(data)
    except KeyboardInterrupt:  # the user's Ctrl-C reached the process group: the parent has it too
        raise
    except BaseException as exc:  # what meshio raises on a malformed file, its exit(1) included
        kind = "memory" if isinstance(exc, MemoryError) else "exit" if isinstance(exc, SystemExit) else "error"
        out.write(b"E" + json.dumps({"kind": kind, "type": type(exc).__name__, "message": str(exc)[:2000]}).encode())
        out.flush()
        return 1
    buffer = io.BytesIO()
    np.savez(buffer, *arrays, names=np.array(json.dumps(names)))
    out.write(b"D" + buffer.getvalue())
    out.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
