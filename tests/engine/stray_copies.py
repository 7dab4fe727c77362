"""Random sites with a stray copy of one of them: the data of the near-duplicate tests."""

from __future__ import annotations

import numpy as np

import engine


def sin_3x_plus_y2(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.sin(3 * x) + y * y


def with_stray_copy(seed: int, n: int, k: int, exponent: float, angle: float):
    """``(x, y, near_x, near_y)``: ``n`` uniform sites, and the same with a copy of site
    ``k % n`` moved by ``10**exponent`` in the direction ``angle``."""
    x, y = engine.datasets.uniform(n, seed=seed)
    k %= n
    d = 10.0**exponent
    return x, y, np.append(x, x[k] + d * np.cos(angle)), np.append(y, y[k] + d * np.sin(angle))
