"""Tick positions at "nice" numbers (1, 2, 2.5, 5 x 10^k) and compact labels for them."""

from __future__ import annotations

import math

import numpy as np

_STEPS = (1.0, 2.0, 2.5, 5.0, 10.0)
#: an axis spanning less than this share of its size is one value up to rounding (about 45
#: float steps): one tick
TICK_FLAT = 1e-14


def nice_ticks(lo: float, hi: float, max_ticks: int = 5) -> np.ndarray:
    """At most ``max_ticks`` evenly spaced round numbers within [lo, hi] (or the ends when
    the interval holds no round number at all).

    >>> nice_ticks(0.0, 1.0, 5).tolist()
    [0.0, 0.25, 0.5, 0.75, 1.0]
    >>> nice_ticks(-0.13, 1.21, 4).tolist()
    [0.0, 0.5, 1.0]
    >>> nice_ticks(0.021, 1.21, 2).tolist()
    [0.5, 1.0]
    """
    lo, hi = float(lo), float(hi)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return np.zeros(0)
    if hi < lo:
        lo, hi = hi, lo
    # one value up to rounding, relative to its size: an absolute floor (it was 1e-12 of
    # max(1, |lo|, |hi|)) made heights spanning [0, 5e-13] one tick "0" and their contour one
    # level, however they varied. 1e-12 relative (the views' FLAT, for heights) was too coarse
    # for coordinates: 1e15 + [18.5, 980] spans 7700 steps of a float there, yet read as one
    # tick "18.5 +1e15"; ~45 steps (TICK_FLAT) are left to rounding
    if hi - lo <= TICK_FLAT * max(abs(lo), abs(hi)):
        return np.array([lo])
    max_ticks = max(int(max_ticks), 2)
    if not math.isfinite(hi - lo):  # beyond the largest float (-1e308 to 1e308): half as large, twice
        return 2.0 * nice_ticks(lo / 2, hi / 2, max_ticks)
    raw = (hi - lo) / (max_ticks - 1)
    if not raw > 0 or raw < 1e-300:  # subnormal spans: no round spacing to take a logarithm of
        return np.array([lo, hi])
    power = 10.0 ** (math.floor(math.log10(raw)) - 1)
    # the densest round spacing that gives at most max_ticks ticks (and, if any does, two or more)
    best = None
    for spacing in (step * power * 10.0 ** k for k in range(3) for step in _STEPS[:-1]):
        first = math.ceil(lo / spacing - 1e-9)
        last = math.floor(hi / spacing + 1e-9)
        count = last - first + 1
        if count <= max_ticks and (count >= 2 or best is None):
            best = (spacing, first, last)
            if count >= 2:
                break
    if best is None:
        return np.array([lo, hi])
    spacing, first, last = best
    ticks = np.arange(first, last + 1) * spacing
    if len(ticks) == 0:
        return np.array([lo, hi])
    # 0.1 * 3 = 0.30000000000000004: round to the spacing's decimals
    decimals = max(0, -math.floor(math.log10(spacing)) + 2)
    return np.round(ticks, decimals) + 0.0


def format_ticks(ticks: np.ndarray) -> list[str]:
    """Short labels for tick values: as few decimals as tell them apart, scientific for very
    large or small magnitudes.

    >>> format_ticks(np.array([0.0, 0.25, 0.5]))
    ['0', '0.25', '0.5']
    >>> format_ticks(np.array([0.0, 20000.0, 40000.0]))
    ['0', '2e+04', '4e+04']
    """
    ticks = np.asarray(ticks, dtype=float)
    if len(ticks) == 0:
        return []
    big = np.nanmax(np.abs(ticks))
    if big >= 1e4 or (0 < big < 1e-3):
        return [f"{t:.3g}" if t != 0 else "0" for t in ticks]
    for decimals in range(0, 7):
        labels = [f"{t:.{decimals}f}" for t in ticks]
        if np.allclose([float(s) for s in labels], ticks, rtol=0, atol=1e-9 * max(big, 1e-300)):
            break
    return [_clean(s) for s in labels]



def _clean(label: str) -> str:
    if "." in label and "e" not in label:
        label = label.rstrip("0").rstrip(".")
    return "0" if label in ("-0", "") else label



def tick_labels(ticks: np.ndarray, axis: tuple[float, float] | None = None) -> tuple[list[str], str]:
    """Labels for ticks with few digits, and the text that makes them exact: ``""``, an
    offset added to every label (``"+4.5e5"``) or a factor (``"×1e4"``), as matplotlib's
    ``ScalarFormatter`` writes once at the end of the axis.

    An offset is used when the ticks share leading digits (UTM coordinates: ``450000, 450250,
    450500`` read ``0 250 500`` with ``+4.5e5``), so no two labels read the same; a factor when
    the values are very large or very small but start near zero. ``axis``, the axis' range
    ``(lo, hi)``, decides the offset when the ticks alone cannot: a narrow axis with room for
    one tick still reads ``500`` with ``+4.5e5`` (as its neighbours do), not ``4.505`` ``×1e5``.

    >>> tick_labels(np.array([450000.0, 450250.0, 450500.0]))
    (['0', '250', '500'], '+4.5e5')
    >>> tick_labels(np.array([0.0, 20000.0, 40000.0]))
    (['0', '2', '4'], '×1e4')
    >>> tick_labels(np.array([0.0, 0.5, 1.0]))
    (['0', '0.5', '1'], '')
    >>> tick_labels(np.array([450500.0]), axis=(450000.6, 450799.0))
    (['500'], '+4.5e5')
    """
    ticks = np.asarray(ticks, dtype=float)
    finite = ticks[np.isfinite(ticks)]
    if len(finite) == 0:
        return format_ticks(ticks), ""
    lo, hi = float(finite.min()), float(finite.max())
    big = max(abs(lo), abs(hi))
    span = hi - lo
    if axis is not None and np.all(np.isfinite(axis)):
        span = max(span, abs(float(axis[1]) - float(axis[0])))
    offset = 0.0
    if span > 0 and big / span >= 100:
        # round the lowest tick down at the first digit the ticks differ in: what is left has
        # about as many digits as the span
        unit = 10.0 ** (math.floor(math.log10(span)) + 1)
        if hi - math.floor(lo / unit + 1e-9) * unit >= 1e4:
            unit /= 10  # the ticks cross a round number (9089000 to 9091000): one digit finer
        # rounded to the unit's decimals: 41323829 * 0.1 is 4132382.9000000004, above the tick
        offset = round(math.floor(lo / unit + 1e-9) * unit, max(0, -math.floor(math.log10(unit))))
        if offset == 0.0 or abs(offset) < span:
            offset = 0.0
    rest = ticks - offset
    if offset:
        rest[np.abs(rest) < 1e-6 * unit] = 0.0  # what is left of the rounding
    small = np.nanmax(np.abs(rest)) if len(rest) else 0.0
    factor = 0
    if small >= 1e4 or (0 < small < 1e-3):
        factor = math.floor(math.log10(small))
        rest = rest / 10.0**factor
    labels = format_ticks(rest)
    parts = []
    if factor:
        parts.append(f"×1e{factor}")
    if offset:
        parts.append(("+" if offset > 0 else "-") + _short_sci(abs(offset)))
    return labels, " ".join(parts)


def _short_sci(value: float) -> str:
    """``450000`` -> ``"4.5e5"``: scientific notation with as few digits as are exact
    (``5234567.5`` -> ``"5.2345675e6"``: the offset must not round what the labels add to),
    or the plain number when that is as short (``14``)."""
    if value == 0:
        return "0"
    for digits in range(0, 17):
        text = f"{value:.{digits}e}"
        if float(text) == value:
            break
    mantissa, _, exponent = text.partition("e")
    exponent = str(int(exponent))
    sci = mantissa if exponent == "0" else f"{mantissa}e{exponent}"
    plain = _clean(repr(float(value))) if "e" not in repr(float(value)) else ""
    return plain if plain and len(plain) <= len(sci) else sci  # +14, not +1.4e1
