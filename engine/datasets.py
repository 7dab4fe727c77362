"""Site sets to reconstruct from: the paper's 36 points and generators over the unit square.

``table1()`` is Table 1 of Awang & Rahma (the 36-point test domain of Whelan 1986 used by
Renka & Cline and by Franke's study), in table order. ``halton`` gives a scrambled Halton
sequence (well spread, reproducible by seed) and ``uniform`` independent uniform points;
``clustered`` (a benchmark set, not a data spec) dense patches with wide gaps between them.

A *data spec* is the string the CLI and the TUI accept: ``table1``, ``halton:N``,
``uniform:N`` (optionally ``halton:N:SEED``), or a path to a data file.
"""

from __future__ import annotations

import numbers

import numpy as np

# (x, y) of Table 1, rows 1..36 in order.
_TABLE1 = np.array(
    [
        (0.00, 0.00), (0.50, 0.00), (1.00, 0.00), (0.15, 0.15), (0.70, 0.15), (0.50, 0.20),
        (0.25, 0.30), (0.40, 0.30), (0.75, 0.40), (0.85, 0.25), (0.55, 0.45), (0.00, 0.50),
        (0.20, 0.45), (0.45, 0.55), (0.60, 0.65), (0.25, 0.70), (0.40, 0.80), (0.65, 0.75),
        (0.80, 0.85), (0.85, 0.65), (1.00, 0.50), (1.00, 1.00), (0.50, 1.00), (0.10, 0.85),
        (0.00, 1.00), (0.25, 0.00), (0.75, 0.00), (0.25, 1.00), (0.00, 0.25), (0.75, 1.00),
        (0.00, 0.75), (1.00, 0.25), (1.00, 0.75), (0.19, 0.19), (0.32, 0.75), (0.79, 0.46),
    ]
)


def table1() -> tuple[np.ndarray, np.ndarray]:
    """The paper's 36 sites (Table 1) as two float arrays ``(x, y)``, in table order.

    >>> x, y = table1(); x.shape, float(x[18]), float(y[18])
    ((36,), 0.8, 0.85)
    """
    return _TABLE1[:, 0].copy(), _TABLE1[:, 1].copy()


def halton(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points of a scrambled 2-D Halton sequence in [0, 1]², reproducible by ``seed``.
    ``ValueError`` unless ``n`` is a positive integer (≤ ``MAX_GENERATED``) and ``seed`` a
    non-negative integer.

    >>> x, y = halton(100, seed=1); x.shape
    (100,)
    """
    from scipy.stats import qmc  # imported here: scipy.stats costs ~0.5 s of start-up

    n, seed = _check_count(n), _check_seed(seed)
    points = qmc.Halton(d=2, scramble=True, rng=seed).random(n)
    return points[:, 0].copy(), points[:, 1].copy()


def uniform(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` independent uniform points in [0, 1]², reproducible by ``seed``.
    ``ValueError`` unless ``n`` is a positive integer (≤ ``MAX_GENERATED``) and ``seed`` a
    non-negative integer.

    >>> x, y = uniform(10); x.shape
    (10,)
    """
    n, seed = _check_count(n), _check_seed(seed)
    points = np.random.default_rng(seed).random((n, 2))
    return points[:, 0].copy(), points[:, 1].copy()


def clustered(n: int = 60, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` sites with wide gaps: the unit square's corners and edge midpoints, the other
    ``n - 8`` in three Gaussian clusters (σ = 0.12, clipped to the square), reproducible by
    ``seed``. The coarse families' clustered set (benchmarks/bench_accuracy.py).
    ``ValueError`` for fewer than 9 points or a seed as :func:`halton` refuses it.

    >>> x, y = clustered(60); x.shape, float(x[4]), float(y[4])
    ((60,), 0.5, 0.0)
    """
    n, seed = _check_count(n), _check_seed(seed)
    if n < 9:
        raise ValueError(f"a clustered set needs at least 9 points (8 frame the square), got {n}")
    rng = np.random.default_rng(seed)
    centres = np.array([[0.25, 0.3], [0.7, 0.65], [0.4, 0.8]])
    k = n - 8
    cloud = np.clip(centres[rng.integers(0, 3, k)] + 0.12 * rng.normal(size=(k, 2)), 0, 1)
    frame = np.array([[0, 0], [1, 0], [0, 1], [1, 1], [0.5, 0], [0.5, 1], [0, 0.5], [1, 0.5]], dtype=float)
    points = np.vstack([frame, cloud])
    return points[:, 0].copy(), points[:, 1].copy()


GENERATORS = {"halton": halton, "uniform": uniform}


#: the largest generated set (160 MB of coordinates, a few seconds to draw). These sets are for
#: trying and measuring the in-memory engine, which needs about 0.7 KB a site to build (10⁷ sites
#: take 7 GB); a larger count is a typo more often than a plan (10⁸ took over a minute and
#: 1.6 GB before anything was shown), and numpy's MemoryError would name no limit
MAX_GENERATED = 10**7


def _is_integral(value) -> bool:
    """An integer, or a float with an integer value (``100.0``); not a bool, a string, None,
    NaN or inf (which ``int()`` turned into TypeErrors, OverflowErrors and "invalid literal"
    messages, and True into 1)."""
    if isinstance(value, (bool, np.bool_)):
        return False
    if isinstance(value, numbers.Integral):
        return True
    return isinstance(value, numbers.Real) and bool(np.isfinite(value)) and float(value) == int(value)


def _check_count(n: int) -> int:
    """The number of points, validated: a positive integer up to ``MAX_GENERATED``."""
    if not _is_integral(n) or n < 1:
        raise ValueError(f"number of points must be a positive integer, got {n!r}")
    if n > MAX_GENERATED:
        raise ValueError(f"a generated data set has at most {MAX_GENERATED:.0e} points, got {int(n)}; "
                         "for more, read them from a file with bezsurf dem, which tiles them")
    return int(n)


def _check_seed(seed: int) -> int:
    """The seed, validated: a non-negative integer (numpy's own messages for -1 or 1.5,
    "expected non-negative integer" and a TypeError, named no seed; None drew a fresh one,
    which is not reproducible)."""
    if not _is_integral(seed) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed)


def is_generated(spec: str) -> bool:
    """True if ``spec`` names a built-in site set rather than a file."""
    head = spec.split(":", 1)[0]
    return spec == "table1" or head in GENERATORS


def sites(spec: str) -> tuple[np.ndarray, np.ndarray]:
    """The sites of a built-in data spec: ``table1``, ``halton:N[:SEED]``, ``uniform:N[:SEED]``.

    >>> x, y = sites("halton:50"); len(x)
    50
    """
    if spec == "table1":
        return table1()
    head, _, rest = spec.partition(":")
    if head not in GENERATORS or not rest:
        raise ValueError(
            f"unknown data set {spec!r}: use table1, halton:N, uniform:N (optionally :SEED) "
            "or a path to a data file"
        )
    count, _, seed = rest.partition(":")
    try:
        n = int(count)
        s = int(seed) if seed else 0
    except ValueError:
        raise ValueError(f"bad data set {spec!r}: N and SEED must be integers, as in halton:100:7") from None
    return GENERATORS[head](n, seed=s)
