"""Fuzz harness for the mesh readers (not collected by pytest): the counts in benchmarks/RESULTS.md,
"Reliability fuzzing (issue 10)".

    PYTHONPATH=. python tests/io/fuzz_mesh_harness.py truncate        # every line end, first 64 bytes
    PYTHONPATH=. python tests/io/fuzz_mesh_harness.py random 100 1    # 100 damaged files a format, seed 1
    PYTHONPATH=. python tests/io/fuzz_mesh_harness.py random 100 1 .exo,.ply   # those formats only

For every suffix meshio reads and can write here, a small valid triangle mesh is damaged and
given to ``engine.load``; each case is classified as ``points``, ``DataFileError`` (a one-line
message starting with the file), ``bad-message``, ``hang`` (a 5 s alarm) or the name of any
other exception. meshio's own time limit is lowered to 1 s so that a hang of meshio's shows as
a ``DataFileError`` ("did not finish") and a hang the limit misses as ``hang``.
"""

from __future__ import annotations

import collections
import contextlib
import io
import random
import signal
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np


class Hang(Exception):
    pass


def valid_files(directory: Path) -> dict[str, bytes]:
    import meshio

    from engine.io import meshfiles, reader

    points = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 2.0], [0.0, 1.0, 3.0], [1.0, 1.0, 4.5], [0.5, 0.25, -1.0]])
    mesh = meshio.Mesh(points, [("triangle", np.array([[0, 1, 2], [1, 3, 2], [0, 4, 1]]))])
    files = {}
    for suffix in sorted(s for s in meshfiles.meshio_suffixes() if s not in reader.TEXT_SUFFIXES):
        path = directory / f"valid{suffix}"
        try:
            with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
                warnings.simplefilter("ignore")
                meshio.write(path, mesh)
        except Exception:  # no writer here (h5py missing, volume cells only)
            continue
        files[suffix] = path.read_bytes()
    return files


def classify(path: Path) -> str:
    import engine
    from engine.io import DataFileError

    signal.setitimer(signal.ITIMER_REAL, 5)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            engine.load(path)
        return "points"
    except DataFileError as exc:
        message = str(exc)
        ok = message.startswith(str(path)) and "\n" not in message and len(message) < 1000
        return "DataFileError" if ok else "bad-message"
    except Hang:
        return "hang"
    except BaseException as exc:  # what the readers must never let out
        return type(exc).__name__
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)


def cases(mode: str, data: bytes, count: int, rng: random.Random):
    if mode == "truncate":
        cuts = sorted({i + 1 for i, c in enumerate(data) if c == 10} | {i for i, c in enumerate(data) if c == 10}
                      | set(range(min(len(data), 64))))
        if len(cuts) > 400:
            cuts = cuts[:: len(cuts) // 400 + 1]
        yield from (data[:c] for c in cuts)
        return
    for _ in range(count):
        how = rng.choice(["truncate", "garble", "insert", "encode"])
        if how == "truncate":
            yield data[: rng.randint(0, len(data))]
        elif how == "garble":
            i = rng.randint(0, len(data))
            junk = bytes(rng.randrange(256) for _ in range(rng.randint(1, 16)))
            yield data[:i] + junk + data[i + len(junk):]
        elif how == "insert":
            i = rng.randint(0, len(data))
            yield data[:i] + bytes(rng.randrange(256) for _ in range(rng.randint(1, 32))) + data[i:]
        else:
            try:
                yield data.decode().encode(rng.choice(["utf-16", "utf-32", "latin-1"]))
            except UnicodeDecodeError:
                yield data[::-1]


def main(argv: list[str]) -> None:
    from engine.io import meshfiles

    mode = argv[0] if argv else "random"
    count = int(argv[1]) if len(argv) > 1 else 100
    rng = random.Random(int(argv[2]) if len(argv) > 2 else 0)
    meshfiles.READ_SECONDS_BASE = 1.0
    signal.signal(signal.SIGALRM, lambda *a: (_ for _ in ()).throw(Hang()))
    outcomes: collections.Counter = collections.Counter()
    by_format: collections.Counter = collections.Counter()
    with tempfile.TemporaryDirectory() as scratch:
        directory = Path(scratch)
        files = valid_files(directory)
        if len(argv) > 3:  # a comma-separated list of suffixes: those formats only
            files = {suffix: data for suffix, data in files.items() if suffix in argv[3].split(",")}
        for suffix, data in files.items():
            for damaged in cases(mode, data, count, rng):
                path = directory / f"case{suffix}"
                path.write_bytes(damaged)
                outcome = classify(path)
                outcomes[outcome] += 1
                if outcome not in ("points", "DataFileError"):
                    by_format[suffix, outcome] += 1
    print(f"{len(files)} formats: {' '.join(files)}")
    print(f"{sum(outcomes.values())} cases: {dict(outcomes)}")
    print(f"failures by format: {dict(by_format) or 'none'}")


if __name__ == "__main__":
    main(sys.argv[1:])
