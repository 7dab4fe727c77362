"""Checks on user data before any numerics: every problem becomes a ``ValueError`` naming it.

Scattered data from real scans is messy. The method needs finite coordinates and values, at
least three sites that span an area, and distinct sites. Exact duplicates with equal values are
harmless repeats of one measurement: they are merged with a warning. Duplicates with different
values make the interpolation problem ill-posed (a surface cannot pass through both), so they are
an error that names the offending indices.
"""

from __future__ import annotations

import warnings

from typing import Any

import numpy as np


class DuplicateSitesWarning(UserWarning):
    """Repeated sites with equal values were merged."""


class FewSitesWarning(UserWarning):
    """So few sites that one polynomial through all of them decides every slope: see
    :func:`warn_if_few_sites`."""


#: with this many sites the slopes every estimator gives are those of the one quadratic through
#: all of them (a quadratic has 6 coefficients; with fewer sites the estimators fit planes by
#: least squares, which do not swing)
FEW_SITES = 6


def warn_if_few_sites(n: int, stacklevel: int = 3) -> None:
    """Warn (:class:`FewSitesWarning`) when the ``n`` sites are exactly ``FEW_SITES``.

    Every estimator is exact on quadratics, and six sites determine one: the quadratic through
    them is then the only answer exact on quadratics, and all of them give its slopes. On sites
    that nearly fit a plane it swings: the corners of the unit square and its centre on the
    plane 1 + x + y, and (0.2, 0.7) 0.3 above it, give 0 at (0.5, 0), where the plane (and
    scipy's CloughTocher2DInterpolator) give about 1.5. The surface is still the interpolant
    the method defines, exact on quadratics, so this is a warning, not an error: it says that
    each value moves the whole surface, which more sites, or exact gradients, would not."""
    if n == FEW_SITES:
        warnings.warn(f"only {n} sites: every slope comes from the one quadratic through all of them, so each value "
                      "moves the whole surface (a site off a plane bends it everywhere); give more sites, or their "
                      "gradients", FewSitesWarning, stacklevel=stacklevel)


def _describe_indices(indices: np.ndarray, limit: int = 8) -> str:
    shown = ", ".join(str(int(i)) for i in indices[:limit])
    more = f" and {len(indices) - limit} more" if len(indices) > limit else ""
    return f"{shown}{more}"


def as_sites(x, y=None, z=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Accept ``(x, y, z)`` or ``(points (n, 2), values (n,))`` and return three 1-D float arrays;
    a complex array, or a masked one that masks values (:func:`refuse_masked`), is a ValueError.

    >>> x, y, z = as_sites([[0, 0], [1, 0], [0, 1]], [1, 2, 3]); x.tolist(), z.tolist()
    ([0.0, 1.0, 0.0], [1.0, 2.0, 3.0])
    """
    named = {"points": x, "values": y} if z is None else {"x": x, "y": y, "z": z}
    refuse_masked(**named)
    refuse_times(**named)
    for name, given in named.items():
        if given is not None and np.iscomplexobj(given):  # a float cast would drop the imaginary part
            if name in ("z", "values"):
                raise ValueError(f"{name} holds complex numbers; this takes real values: give the real and "
                                 "imaginary parts one at a time (engine.reconstruct takes complex values)")
            raise ValueError(f"{name} holds complex numbers; site coordinates must be real")
    if z is None:
        points = np.asarray(x, dtype=float)
        if y is None:
            raise ValueError("values are missing: call reconstruct(x, y, z) or reconstruct(points, values)")
        if points.ndim != 2 or points.shape[1] != 2:
            raise ValueError(
                f"points must be an (n, 2) array when given without separate y, got shape {points.shape}"
            )
        xs, ys, zs = points[:, 0], points[:, 1], np.asarray(y, dtype=float)
    else:
        xs, ys, zs = (np.asarray(a, dtype=float) for a in (x, y, z))
    for name, arr in (("x", xs), ("y", ys), ("z", zs)):
        if arr.ndim != 1:
            raise ValueError(f"{name} must be one-dimensional, got shape {arr.shape}")
    if not (len(xs) == len(ys) == len(zs)):
        raise ValueError(f"x, y and z must have the same length, got {len(xs)}, {len(ys)} and {len(zs)}")
    return xs, ys, zs


def refuse_masked(**arrays) -> None:
    """Reject a masked array that masks anything: ``numpy.asarray`` would hand on the values
    under its mask, so data the user marked missing would shape the surface. Each keyword
    names its array in the message.

    >>> refuse_masked(z=np.ma.masked_array([1.0, 2.0, 3.0], mask=[0, 1, 0]))
    Traceback (most recent call last):
    ...
    ValueError: z is a masked array with 1 masked value(s) (at index 1); the values under a mask would be used: leave those points out or fill them (numpy.ma.filled)
    """
    for name, array in arrays.items():
        if isinstance(array, np.ma.MaskedArray) and np.ma.is_masked(array):
            mask = np.ma.getmaskarray(array)
            rows = np.flatnonzero(mask.reshape(len(mask), -1).any(axis=1)) if mask.ndim else np.array([0])
            raise ValueError(
                f"{name} is a masked array with {int(mask.sum())} masked value(s) (at index {_describe_indices(rows)}); "
                "the values under a mask would be used: leave those points out or fill them (numpy.ma.filled)"
            )


def refuse_times(**arrays) -> None:
    """Reject datetime64 and timedelta64 arrays: a float cast counts them in their own unit
    (days for ``datetime64[D]``, seconds for ``[s]``), so sites in one unit and queries in
    another would be silently apart. Each keyword names its array in the message."""
    for name, array in arrays.items():
        kind = getattr(array, "dtype", np.dtype(float)).kind
        if kind in "mM":
            raise ValueError(f"{name} holds {'dates' if kind == 'M' else 'time spans'} ({array.dtype}); give numbers "
                             "in the unit you mean, e.g. (t - t[0]) / numpy.timedelta64(1, 's') for seconds")


def real_array(values: Any, name: str) -> np.ndarray:
    """``values`` as a float array; a complex one is a ValueError naming it (a float cast would
    drop the imaginary part, with only a warning), and so are dates and time spans
    (:func:`refuse_times`)."""
    if np.iscomplexobj(values):
        raise ValueError(f"{name} must be real, got complex numbers")
    refuse_times(**{name: values})
    return np.asarray(values, dtype=float)


def holds_indices(array: np.ndarray) -> bool:
    """Whether ``array`` can be read as indices: integers, or floats that are whole numbers
    (strings, objects and booleans are not; the range is the caller's to check)."""
    return array.dtype.kind in "iu" or (
        array.dtype.kind == "f" and bool(np.all(np.isfinite(array))) and bool(np.all(array == np.round(array))))


def real_number(value: Any, name: str) -> float:
    """``value`` as one float; anything else (a string, a sequence, a complex number) is a
    ValueError naming it, not numpy's TypeError about 0-dimensional arrays."""
    if isinstance(value, (str, bytes)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    array = real_array(value, name)
    if array.ndim != 0:
        raise ValueError(f"{name} must be one number, got an array of shape {array.shape}")
    return float(array)


def check_finite(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> None:
    """Reject NaN or infinite coordinates or values, naming the first offending indices."""
    for name, arr in (("x", x), ("y", y), ("z", z)):
        bad = ~np.isfinite(arr)
        if bad.any():
            where = np.flatnonzero(bad)
            kind = "NaN" if np.isnan(arr[where[0]]) else "infinite"
            raise ValueError(
                f"{name} has {len(where)} non-finite value(s) ({kind} at index {_describe_indices(where)}); "
                "remove or fill those points"
            )


def check_count(n: int) -> None:
    if n < 3:
        raise ValueError(f"need at least 3 sites to triangulate, got {n}")


#: what :func:`merge_duplicates` (and ``reconstruct(duplicates=...)``) does with repeated sites of
#: different values: refuse them, or give the site their mean
DUPLICATES = ("raise", "mean")


def check_duplicates_option(duplicates: str) -> str:
    if duplicates not in DUPLICATES:
        raise ValueError(f"duplicates must be one of {', '.join(map(repr, DUPLICATES))}, got {duplicates!r}")
    return duplicates


def merge_duplicates(
    x: np.ndarray, y: np.ndarray, z: np.ndarray, by_position: bool = False, duplicates: str = "raise"
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """Merge exact repeats of a site with equal z; repeats with different z are refused, or with
    ``duplicates="mean"`` merged into one site with their mean (overlapping flight lines of a
    survey), with a warning saying how many.

    Returns ``(x, y, z, kept)`` where ``kept`` are the indices of the original sites that
    survive (``None`` when nothing was merged, the common case, so no copy is made). The
    messages name the sites by index, or with ``by_position`` by their (x, y) (for the sites a
    raster tile read, whose indices are not the user's).
    """
    order = np.lexsort((y, x))
    xs, ys = x[order], y[order]
    same = (xs[1:] == xs[:-1]) & (ys[1:] == ys[:-1])
    if not same.any():
        return x, y, z, None
    zs = z[order]
    conflict = same & (zs[1:] != zs[:-1])
    if conflict.any() and check_duplicates_option(duplicates) == "mean":
        first = np.flatnonzero(np.concatenate([[True], ~same]))  # the first of each run of one site
        runs = np.diff(np.append(first, len(zs)))
        means = np.add.reduceat(zs, first) / runs
        in_input_order = np.argsort(order[first])
        kept = order[first][in_input_order]
        warnings.warn(f"merged {int(runs[runs > 1].sum())} repeated sites into {int((runs > 1).sum())}, "
                      "their values averaged (duplicates='mean')", DuplicateSitesWarning, stacklevel=3)
        return x[kept], y[kept], means[in_input_order], kept
    if conflict.any():
        k = np.flatnonzero(conflict)
        more = f" (and {len(k) - 5} more)" if len(k) > 5 else ""
        if by_position:
            sites = ", ".join(f"({float(xs[i])!r}, {float(ys[i])!r}) with z {float(zs[i])!r} and {float(zs[i + 1])!r}"
                              for i in k[:5])
            raise ValueError(f"duplicate sites with different values at (x, y) = {sites}{more}; average them "
                             "(duplicates='mean') or remove them first")
        pairs = ", ".join(f"{int(order[i])} and {int(order[i + 1])}" for i in k[:5])
        raise ValueError(
            f"duplicate sites with different values: indices {pairs}{more} share (x, y) but not z; "
            "average them (duplicates='mean') or remove them first"
        )
    drop = order[1:][same]
    keep = np.ones(len(x), dtype=bool)
    keep[drop] = False
    kept = np.flatnonzero(keep)
    if by_position:
        shown = ", ".join(f"({float(x[i])!r}, {float(y[i])!r})" for i in np.sort(drop)[:3])
        where = f"at (x, y) = {shown}" + (f" and {len(drop) - 3} more" if len(drop) > 3 else "")
    else:
        where = f"indices {_describe_indices(np.sort(drop))}"
    warnings.warn(f"merged {len(drop)} duplicate site(s) with equal values ({where})", DuplicateSitesWarning,
                  stacklevel=3)
    return x[kept], y[kept], z[kept], kept


#: sites whose cloud is narrower across its best-fit line than this fraction of its extent are
#: collinear: at 1e-12 the width is a few thousand rounding errors of the extent, and the
#: triangles across it are slivers no estimate of a slope across them can trust
COLLINEAR_WIDTH = 1e-12

#: sites all within this many spacings of doubles at their magnitude (ulps) of one line are
#: collinear up to rounding, however wide that is beside their extent: 7 sites meant on a line at
#: 1e308 · (1 + 1e-6 t), 2e-10 of their extent off it, were built into slivers of one ulp. A site
#: computed as a · (1 + b) is off by at most 1.5 ulps; a square 8 ulps across (1e15 + the unit
#: square) is 4 from its mid-line, and is too coarse instead (engine.triangulation.check_resolution)
ROUNDING_WIDTH = 2


def check_not_collinear(x: np.ndarray, y: np.ndarray, rescale: bool = False) -> None:
    """Reject sites that all lie on one line (they span no area to triangulate), in the frame
    the engine works in: with ``rescale=True`` each axis scaled by its own extent.

    A set thinner than ``COLLINEAR_WIDTH`` of its extent is refused; when it is thin along an
    axis (x and y in different units: 1e6 by 1e-6), the message names ``rescale=True``, with
    which such a set is an ordinary one."""
    # centred on the bounding box's midpoint and divided by its half-extent before any sum: the
    # mean of sites near 1e308 overflowed (a RuntimeWarning, then NaN took collinear sites
    # past this check to Qhull's 'initial simplex is flat')
    px, py = _centred(x), _centred(y)
    scale = max(np.abs(px).max(), np.abs(py).max())
    if scale == 0:
        step = float(np.spacing(max(abs(float(x[0])), abs(float(y[0])))))
        raise ValueError(f"all {len(x)} sites are the same point ({float(x[0])!r}, {float(y[0])!r}), to double "
                         f"precision (doubles there are {step:.3g} apart)")
    if rescale:  # the axes as the engine will scale them (a zero extent stays 0: collinear)
        sx, sy = max(np.abs(px).max(), np.finfo(float).tiny), max(np.abs(py).max(), np.finfo(float).tiny)
    else:
        sx = sy = scale
    px, py = px / sx, py / sy
    px, py = px - px.mean(), py - py.mean()  # within [-1, 1]: the sums cannot overflow
    # The smallest singular value of the centred (n, 2) coordinate matrix measures the width of
    # the point cloud across its best-fit line.
    cov = np.array([[px @ px, px @ py], [px @ py, py @ py]])
    vectors = np.linalg.eigh(cov)[1]
    # measured across the minor axis, not as the smaller eigenvalue, which carries rounding of
    # the larger (1e-16 of it: a slanted line's width read as 1e-8 of its length, whatever it was)
    across = px * vectors[0, 0] + py * vectors[1, 0]
    # the spacing of doubles at the coordinates' magnitude, across the line, in the same frame
    step_x, step_y = float(np.spacing(np.abs(x).max())), float(np.spacing(np.abs(y).max()))
    rounding = abs(vectors[0, 0]) * step_x / sx + abs(vectors[1, 0]) * step_y / sy
    if np.abs(across).max() <= ROUNDING_WIDTH * rounding:
        raise ValueError(
            f"all {len(x)} sites are collinear to within the rounding of their coordinates (within "
            f"{ROUNDING_WIDTH} steps of one line, where doubles are {max(step_x, step_y):.3g} apart): they span no "
            "area the coordinates can resolve; subtract an origin near the data first if they are meant to span one"
        )
    if across @ across <= COLLINEAR_WIDTH**2 * len(x):
        spans = f"x spans {np.ptp(x):.3g} and y {np.ptp(y):.3g}"
        # thin along an axis, not along a slanted line: x and y are most likely in other units
        if not rescale and np.ptp(x) > 0 and np.ptp(y) > 0 and min(abs(vectors[0, 0]), abs(vectors[1, 0])) < 1e-6:
            raise ValueError(f"all {len(x)} sites are collinear to within {COLLINEAR_WIDTH:g} of their extent ({spans}); "
                             "if x and y are in different units, pass rescale=True to scale each axis on its own")
        raise ValueError(
            f"all {len(x)} sites are collinear: they span no area, so there is no surface to build"
        )


def _centred(a: np.ndarray) -> np.ndarray:
    """``a`` minus the midpoint of its range, halved first so that neither the midpoint nor the
    differences overflow (a finite range is checked by :func:`check_scales`)."""
    return a - (float(a.min()) / 2 + float(a.max()) / 2)


def _span(a: np.ndarray) -> float:
    """max(a) - min(a), or inf where that difference overflows (without a RuntimeWarning)."""
    with np.errstate(over="ignore"):
        return float(a.max()) - float(a.min())


def check_scales(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> None:
    """Reject data whose differences or slopes do not fit in floating point.

    The method works with coordinate differences (the extent) and slopes (Δz / Δx): an extent
    that overflows (sites near ±1e308 on both sides of 0), one below the smallest normal double
    (subnormal coordinates lose their digits, and slopes over them are infinite), values whose
    differences overflow (z from -1e308 to 1e308: finite, but no slope between them is), or
    slopes beyond ~1e304 cannot give a surface with finite gradients. Sites near 1e308 whose
    differences are finite are fine: nothing here, nor in the engine, sums their squares.

    >>> check_scales(np.array([-1e308, 1e308, 0.0]), np.array([0.0, 1.0, 2.0]), np.zeros(3))
    Traceback (most recent call last):
    ...
    ValueError: x runs from -1e+308 to 1e+308: differences of the sites' coordinates overflow the largest double (1.8e+308), and the method works with them; scale the coordinates down (e.g. x / 2**16) and the queries with them
    """
    biggest = np.finfo(float).max
    extent = max(_span(x), _span(y))
    spread = _span(z)
    if not np.isfinite(extent):
        name, a = ("x", x) if not np.isfinite(_span(x)) else ("y", y)
        raise ValueError(f"{name} runs from {float(a.min()):.3g} to {float(a.max()):.3g}: differences of the sites' "
                         f"coordinates overflow the largest double ({biggest:.3g}), and the method works with them; "
                         f"scale the coordinates down (e.g. {name} / 2**16) and the queries with them")
    if 0 < extent < np.finfo(float).tiny:
        raise ValueError(
            f"the sites span only {extent:.3g}, below the smallest normal double "
            f"({np.finfo(float).tiny:.3g}): their slopes would overflow; rescale the coordinates"
        )
    if not np.isfinite(spread):
        raise ValueError(f"z runs from {float(z.min()):.3g} to {float(z.max()):.3g}: differences of the values "
                         f"overflow the largest double ({biggest:.3g}), and every slope is one; scale the values "
                         "down (e.g. z / 2**16) and the surface back up")
    if extent > 0 and spread / extent > biggest / 1e4:
        raise ValueError(
            f"z varies by {spread:.3g} over an extent of {extent:.3g}: slopes of {spread / extent:.3g} are within "
            f"1e4 of the largest double ({biggest:.3g}), where the steeper slopes between close sites and the second "
            "derivatives may overflow floating point; rescale the values or the coordinates"
        )


def validate_sites(x, y=None, z=None, rescale: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The checks that run before triangulating: shapes, count, finiteness, collinearity.

    Duplicates are not searched here: Qhull reports coincident sites anyway, and only then
    does :func:`merge_duplicates` run (see ``engine.surface``), so the common case pays no sort.
    """
    xs, ys, zs = as_sites(x, y, z)
    check_count(len(xs))
    check_finite(xs, ys, zs)
    check_scales(xs, ys, zs)
    check_not_collinear(xs, ys, rescale)
    return xs, ys, zs
