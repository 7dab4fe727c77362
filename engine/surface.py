"""The surface users hold: ``reconstruct`` builds it, calling it evaluates it.

Data flows one way: sites → validation → Delaunay triangulation (unit coordinates) →
per-site derivatives (an estimator, or exact gradients) → per-triangle control nets (a patch
scheme) → evaluation at located points. Each step is a pure function of the one before; the
:class:`Surface` keeps the results.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Iterable
from typing import Any

import numpy as np

from scipy.spatial import Delaunay

from engine.background import run_beside
from engine.given import BucketLocator, GivenTriangulation, given_triangulation, vertices_only
from engine.locate import Locator
from engine.registry import default_registry
from engine.triangulation import CoincidentSitesError, Triangulation, readonly, triangulate, triangulate_sites, unit_sites
from engine.types import DerivativeEstimator, PatchScheme
from engine import bezier, validation


#: points evaluated per pass, bounding the schemes' temporaries (~0.5 KiB a point)
EVAL_CHUNK = 1 << 17
#: values whose largest magnitude lies within 2^±VALUE_EXPONENT_BAND are used as they are; beyond,
#: they are scaled by a power of two (see :func:`scaled_values`)
VALUE_EXPONENT_BAND = 64


def scaled_values(z: np.ndarray) -> tuple[np.ndarray, int]:
    """``(z · 2^-e, e)``: the values brought near 1 by a power of two, as the coordinates are
    brought to unit size.

    The method is affine in z (every estimator and scheme is linear in the values for fixed
    sites), so it commutes with the scaling; and multiplying by a power of two is exact in
    binary floating point, so the surface built from the scaled values, times ``2^e``, is the
    surface of ``z`` to the last bit, only without the overflow of z ≈ 1e300 squared in an
    estimator's sums (or the underflow of z ≈ 1e-300). ``e`` is 0 while max |z| lies within
    2^±64 (where nothing can overflow, and the scaling would change no digit anyway), else the
    binary exponent of max |z|. Values below ``2^-1074`` of max |z| (a dynamic range beyond
    the double's) become 0.

    Every path that builds a :class:`Surface` (``reconstruct``, given triangles, complex parts,
    ``engine.tiled``'s tiles) calls this and hands ``e`` to the Surface, which scales what it
    returns.

    >>> scaled_values(np.array([3e300, -1e300]))[1], scaled_values(np.array([0.5, 2.0]))[1]
    (999, 0)
    """
    z = np.asarray(z, dtype=float)
    top = float(np.max(np.abs(z))) if z.size else 0.0
    exponent = int(np.frexp(top)[1]) if top > 0 else 0
    if abs(exponent) <= VALUE_EXPONENT_BAND:
        return z, 0
    with np.errstate(under="ignore"):
        return np.ldexp(z, -exponent), exponent



def _in_axis_order(flat: np.ndarray, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Values of the grid with both axes ascending (row-major, ``len(xs) * len(ys)``) laid out
    as ``numpy.meshgrid(xs, ys)`` for the axes as given (either may be descending)."""
    grid = flat.reshape(len(ys), len(xs))
    if len(ys) > 1 and ys[0] > ys[-1]:
        grid = grid[::-1]
    if len(xs) > 1 and xs[0] > xs[-1]:
        grid = grid[:, ::-1]
    return grid

def _unscaled(a: np.ndarray, exponent: int) -> np.ndarray:
    """``a · 2^exponent``; a result beyond the double range is ±inf (it is not representable)."""
    if exponent == 0:
        return a
    with np.errstate(over="ignore", under="ignore"):
        return np.ldexp(a, exponent)


#: how far :meth:`Surface.at_barycentric` accepts coordinates outside their triangle (below 0, or
#: summing away from 1): rounding of coordinates computed in floating point, nothing more
BARYCENTRIC_TOLERANCE = 1e-9


class Surface:
    """A C1 (or C0, per scheme) piecewise-cubic interpolant of scattered data.

    Evaluate with ``surf(x, y)`` (arrays broadcast; ``fill_value``, NaN by default, outside the
    convex hull of the sites) or ``surf(points)`` with points of shape (..., 2).
    ``surf.grid(xs, ys)`` is the fast path for a rectilinear grid.

    The hull is closed, in floating point: a point within a few rounding errors of it
    (:data:`engine.locate.HULL_ULPS` units of the largest coordinate, relative to the data's
    extent) belongs to the nearest boundary triangle, so points computed on a hull edge,
    ``(1 - t)·P[a] + t·P[b]``, evaluate even at UTM coordinates.

    >>> import engine
    >>> x, y = engine.datasets.table1()
    >>> surf = engine.reconstruct(x, y, 2 * x - y)
    >>> abs(float(surf(0.3, 0.6))) < 1e-12  # exact on linear data
    True
    """

    def __init__(
        self,
        triangulation: Triangulation,
        z: np.ndarray,
        unit_gradients: np.ndarray,
        unit_hessians: np.ndarray | None,
        estimator: str,
        scheme: PatchScheme,
        net: Any,
        build_seconds: float,
        fill_value: float = np.nan,
        imaginary: "Surface | None" = None,
        z_exponent: int = 0,
    ):
        self.fill_value = validation.real_number(fill_value, "fill_value")
        #: ``z``, the gradients, the Hessians and the nets are stored for values ``z · 2^-e``
        #: (:func:`scaled_values`); everything returned is scaled back
        self._z_exponent = int(z_exponent)
        #: complex data: the imaginary part's surface, on the same triangulation (``None`` for real data)
        self._imaginary = imaginary
        self._triangulation = triangulation
        self._z = readonly(z)
        self._unit_gradients = unit_gradients
        self._unit_hessians = unit_hessians
        self._scheme = scheme
        self._net = net
        self._locator = BucketLocator(triangulation) if isinstance(triangulation, GivenTriangulation) else Locator(triangulation)
        self.estimator = estimator
        self.scheme = scheme.name
        self.build_seconds = build_seconds
        with np.errstate(over="ignore", invalid="ignore"):
            slopes_finite = np.all(np.isfinite(self.gradients))
        if not slopes_finite:  # every estimator can meet it: a guard here, not in each
            raise ValueError("the slopes at the sites overflow the double range: the sites are (nearly) collinear "
                             "or z is too large for their spacing; rescale z or the coordinates")

    # ---------------------------------------------------------------- read-only views
    @property
    def triangulation(self) -> Triangulation:
        """The triangulation of the sites (after merging duplicates): their Delaunay
        triangulation, or the triangles given to :func:`reconstruct`."""
        return self._triangulation

    @property
    def x(self) -> np.ndarray:
        """(n,) site x in the user's coordinates, after merging duplicates (read-only)."""
        return self._triangulation.x

    @property
    def y(self) -> np.ndarray:
        """(n,) site y in the user's coordinates, after merging duplicates (read-only)."""
        return self._triangulation.y

    @property
    def z(self) -> np.ndarray:
        """(n,) values at the sites (complex for complex data)."""
        z = _unscaled(self._z, self._z_exponent)
        if self._imaginary is not None:
            return readonly(z + 1j * self._imaginary.z)
        return readonly(z)

    @property
    def gradients(self) -> np.ndarray:
        """(n, 2) gradients at the sites, in the user's coordinates (complex for complex data)."""
        g = _unscaled(self._triangulation.normalization.gradient_to_user(self._unit_gradients), self._z_exponent)
        if self._imaginary is not None:
            g = g + 1j * self._imaginary.gradients
        return readonly(g)

    @property
    def hessians(self) -> np.ndarray | None:
        """(n, 3) second derivatives (fxx, fxy, fyy) at the sites, or None if the estimator
        gave none (e.g. exact gradients were supplied)."""
        if self._unit_hessians is None:
            return None
        h = _unscaled(self._triangulation.normalization.hessian_to_user(self._unit_hessians), self._z_exponent)
        if self._imaginary is not None:
            h = h + 1j * self._imaginary.hessians
        return readonly(h)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) of the sites."""
        x, y = self.x, self.y
        return float(x.min()), float(x.max()), float(y.min()), float(y.max())

    @property
    def continuity(self) -> int:
        """0 for a scheme that is only continuous, 1 for a C1 one."""
        return self._scheme.continuity

    # ---------------------------------------------------------------- evaluation
    def __call__(self, x: Any, y: Any = None) -> np.ndarray:
        """Values of the surface at query points.

        Parameters
        ----------
        x, y : array_like
            Query coordinates (broadcast together); or ``surf(points)`` with points of shape
            (..., 2).

        Returns
        -------
        ndarray
            ``S(x, y)``, shaped like the broadcast queries (complex for complex data);
            :attr:`fill_value` outside the convex hull of the sites (a point within a few rounding
            errors of the hull counts as inside, see :mod:`engine.locate`). Masked-array queries
            give a masked array with their mask (the values under it are not evaluated).

        Examples
        --------
        >>> import engine
        >>> x, y = engine.datasets.table1()
        >>> surf = engine.reconstruct(x, y, x * y)
        >>> round(float(surf(0.5, 0.25)), 12)
        0.125
        """
        values = self._evaluate(x, y, want_gradient=False)[0]
        if self._imaginary is not None:
            values = values + 1j * self._imaginary(x, y)
        return values

    def gradient(self, x: Any, y: Any = None) -> tuple[np.ndarray, np.ndarray]:
        """The exact gradient of the piecewise cubic at query points.

        Parameters
        ----------
        x, y : array_like
            Query coordinates, as for :meth:`__call__`.

        Returns
        -------
        gx, gy : ndarray
            ``(∂S/∂x, ∂S/∂y)``; NaN outside the convex hull whatever :attr:`fill_value` is
            (there is no surface there to differentiate). Masked arrays for masked queries, as
            :meth:`__call__`.
        """
        _, gx, gy = self._evaluate(x, y, want_gradient=True)
        if self._imaginary is not None:
            ix, iy = self._imaginary.gradient(x, y)
            return gx + 1j * ix, gy + 1j * iy
        return gx, gy

    def grid(self, xs: Any, ys: Any) -> np.ndarray:
        """The surface on the rectilinear grid ``xs × ys``: the fast path for many nodes.

        Parameters
        ----------
        xs, ys : array_like
            1-D, monotonic (ascending or descending) node coordinates.

        Returns
        -------
        ndarray
            ``Z`` of shape ``(len(ys), len(xs))``, laid out as ``numpy.meshgrid(xs, ys)``;
            :attr:`fill_value` outside the hull. Equal to ``surf(*numpy.meshgrid(xs, ys))`` to
            rounding (a few units in the last place: the grid's barycentric coordinates come from
            scan conversion, the points' from Cramer's rule), with the same nodes outside.

        Raises
        ------
        ValueError
            An axis that is not 1-D, has NaN or infinite values, is not monotonic, or is a masked
            array that masks any node (a grid has no gaps: call the surface at the points).

        See Also
        --------
        grid_gradient : the same with the gradient at every node.

        Examples
        --------
        >>> import numpy as np, engine
        >>> x, y = engine.datasets.halton(50)
        >>> engine.reconstruct(x, y, x + y).grid(np.linspace(0.2, 0.8, 4), [0.5, 0.6]).shape
        (2, 4)
        """
        values = self._grid_real(xs, ys, gradient=False)
        if self._imaginary is None:
            return values
        return values + 1j * self._imaginary._grid_real(xs, ys, gradient=False)

    def grid_gradient(self, xs: Any, ys: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Values and exact gradients on the grid ``xs × ys``.

        Parameters
        ----------
        xs, ys : array_like
            1-D, monotonic node coordinates, as for :meth:`grid`.

        Returns
        -------
        Z, GX, GY : ndarray
            Each of shape ``(len(ys), len(xs))``: the values (as :meth:`grid`) and ``∂S/∂x``,
            ``∂S/∂y`` (NaN outside the hull).

        Raises
        ------
        ValueError
            As :meth:`grid`.
        """
        result = self._grid_real(xs, ys, gradient=True)
        if self._imaginary is None:
            return result
        other = self._imaginary._grid_real(xs, ys, gradient=True)
        return tuple(a + 1j * b for a, b in zip(result, other))

    def _grid_real(self, xs: Any, ys: Any, gradient: bool = False):
        """The surface on the grid ``xs × ys`` (1-D, monotonic): ``Z`` of shape
        (len(ys), len(xs)) as ``numpy.meshgrid`` would lay it out, or ``(Z, GX, GY)``.

        Locates grid nodes by scan conversion (:meth:`engine.locate.Locator.scan_grid`) instead
        of walking, and evaluates them chunk by chunk as they come, grouped by triangle; values
        alone use the scheme's ``values`` (no gradients computed). Memory beyond the output is
        a chunk's temporaries, plus the locator's per-triangle table, built on the first grid
        and kept (~112 bytes a triangle).
        """
        validation.refuse_masked(**{"grid axis xs": xs, "grid axis ys": ys})  # a grid has no gaps
        xs = np.atleast_1d(validation.real_array(xs, "grid axis xs"))
        ys = np.atleast_1d(validation.real_array(ys, "grid axis ys"))
        for name, axis in (("xs", xs), ("ys", ys)):
            if axis.ndim != 1:  # meshgrid arrays passed for the axes: flattening would misread them
                raise ValueError(f"grid axis {name} must be 1-D, got shape {axis.shape}; "
                                 "for points that are not a grid, call the surface itself")
            if not np.all(np.isfinite(axis)):
                raise ValueError(f"grid axis {name} contains NaN or infinite values")
        flip_x = len(xs) > 1 and xs[0] > xs[-1]
        flip_y = len(ys) > 1 and ys[0] > ys[-1]
        xs_sorted = xs[::-1] if flip_x else xs
        ys_sorted = ys[::-1] if flip_y else ys
        for name, axis in (("xs", xs_sorted), ("ys", ys_sorted)):
            if np.any(np.diff(axis) < 0):
                raise ValueError(f"grid axis {name} must be monotonic")
        if not (len(xs) and len(ys)):  # an empty grid: nothing to locate
            empty = np.full((len(ys), len(xs)), self.fill_value)
            return empty if not gradient else (empty, empty.copy(), empty.copy())
        norm = self._triangulation.normalization
        ux, uy = norm.to_unit(xs_sorted, ys_sorted)
        chunks = self._locator.scan_grid(ux, uy)
        if not gradient:
            return self._values_located(chunks, xs, ys)
        size = len(xs) * len(ys)
        values = np.full(size, self.fill_value)
        grads = np.full((size, 2), np.nan)
        for nodes, simplex, bary in chunks:
            v, g = self._scheme.evaluate(self._net, self._triangulation, simplex, bary)
            values[nodes] = _unscaled(v, self._z_exponent)
            grads[nodes] = _unscaled(norm.gradient_to_user(g), self._z_exponent)
        return tuple(_in_axis_order(a, xs, ys) for a in (values, grads[:, 0], grads[:, 1]))

    def grid_located(self, chunks: Iterable[tuple[np.ndarray, np.ndarray, np.ndarray]], xs: np.ndarray,
                     ys: np.ndarray) -> np.ndarray:
        """:meth:`grid` of a real surface from its grid nodes already located: the chunks
        ``(nodes, simplex, bary)`` of its locator's :meth:`~engine.locate.Locator.scan_grid` of
        ``xs × ys`` with both axes ascending (the unit coordinates of the axes sorted; the nodes
        index that sorted grid, row-major), so a caller that scanned the grid for its own
        reasons (a raster tile's certificate, :mod:`engine.tiled.tile`) does not scan it again.
        The values equal :meth:`grid`'s bit for bit; a complex surface, whose imaginary part
        has no such scan, grids afresh."""
        if self._imaginary is not None:
            return self.grid(xs, ys)
        return self._values_located(chunks, np.asarray(xs, dtype=float).ravel(), np.asarray(ys, dtype=float).ravel())

    def _values_located(self, chunks, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        values = np.full(len(xs) * len(ys), self.fill_value)
        for nodes, simplex, bary in chunks:
            values[nodes] = _unscaled(self._values(simplex, bary), self._z_exponent)
        return _in_axis_order(values, xs, ys)

    def residual(self) -> float:
        """max |S(x_i, y_i) − z_i| over the sites: ~1e-15 times max |z| for an interpolant."""
        return float(np.nanmax(np.abs(self(self.x, self.y) - self.z)))

    def _evaluate(self, x: Any, y: Any, want_gradient: bool):
        px, py, masked = _query_arrays(x, y)
        shape = px.shape
        px, py = px.ravel(), py.ravel()
        m = len(px)
        values = np.full(m, self.fill_value)
        grads = np.full((m, 2), np.nan) if want_gradient else None
        norm = self._triangulation.normalization
        # In chunks: a scheme's evaluation makes a few dozen temporaries per point.
        for start in range(0, m, EVAL_CHUNK):
            rows = slice(start, min(start + EVAL_CHUNK, m))
            simplex, bary = self._locator.locate(*norm.to_unit(px[rows], py[rows]))
            self._evaluate_located(simplex, bary, values[rows], None if grads is None else grads[rows])
        if not want_gradient:
            return _masked_like(values.reshape(shape), masked), None, None
        return tuple(_masked_like(a.reshape(shape), masked) for a in (values, grads[:, 0], grads[:, 1]))

    def at_barycentric(self, triangles: Any, barycentric: Any, gradient: bool = False):
        """The surface at points given by their triangle and barycentric coordinates.

        For callers that already know where their points are (a mesh refining the
        triangulation, a point on a known edge): no point location, so no point is lost to
        rounding, however far the data are from the origin.

        Parameters
        ----------
        triangles : array_like of int, shape (m,)
            Indices into ``surf.triangulation.triangles``.
        barycentric : array_like, shape (m, 3)
            Coordinates with respect to each triangle's vertices, in the triangulation's order.
        gradient : bool, optional
            Also return the gradient ``(gx, gy)``.

        Returns
        -------
        values : ndarray, shape (m,)
            Or ``(values, gx, gy)`` with ``gradient=True``.

        Raises
        ------
        ValueError
            Triangle indices that are not integers or not in ``[0, ntriangles)``, coordinates
            that are not (m, 3), a count that differs from the triangles', coordinates of a
            point outside its triangle (beyond :data:`BARYCENTRIC_TOLERANCE`, or 8 units of
            rounding of a narrower float the coordinates are given in: float32's), or a masked array
            that masks any.

        Examples
        --------
        >>> import engine, numpy as np
        >>> x, y = engine.datasets.table1()
        >>> surf = engine.reconstruct(x, y, x + y)
        >>> corner = surf.triangulation.triangles[0, 0]
        >>> bool(np.isclose(surf.at_barycentric([0], [[1.0, 0.0, 0.0]])[0], x[corner] + y[corner]))
        True
        """
        validation.refuse_masked(triangles=triangles, barycentric=barycentric)
        simplex = np.asarray(triangles).ravel()
        if not validation.holds_indices(simplex):
            raise ValueError("triangle indices must be integers")
        given = np.asarray(barycentric)
        bary = validation.real_array(barycentric, "barycentric coordinates")
        bary = bary[None] if bary.shape == (3,) else bary
        # coordinates kept in a narrower float carry its rounding: float32's [0.2, 0.3, 0.5]
        # sums to 1 + 1.5e-8, beyond the float64 tolerance, and was refused as outside
        tolerance = max(BARYCENTRIC_TOLERANCE, 8 * float(np.finfo(given.dtype).eps) if given.dtype.kind == "f" else 0.0)
        if bary.ndim != 2 or bary.shape[1] != 3:
            raise ValueError(f"barycentric coordinates must be an (m, 3) array, got shape {bary.shape}")
        if len(simplex) != len(bary):
            raise ValueError(f"{len(simplex)} triangles but {len(bary)} barycentric coordinates")
        if len(simplex) and (simplex.min() < 0 or simplex.max() >= self._triangulation.ntriangles):
            raise ValueError(f"triangle indices must lie in [0, {self._triangulation.ntriangles})")
        # outside its triangle a point is another triangle's: the patch's polynomial continued
        # there is not the surface
        off = ~np.isfinite(bary).all(axis=1) | (bary < -tolerance).any(axis=1) \
            | (np.abs(bary.sum(axis=1) - 1.0) > tolerance)
        if off.any():
            k = int(np.flatnonzero(off)[0])
            raise ValueError(f"barycentric coordinates must be finite, at least 0 and sum to 1 (point {k} of "
                             f"{len(bary)} has {bary[k].tolist()}): a point outside its triangle is not on its patch")
        simplex = simplex.astype(np.intp)
        values = np.full(len(simplex), np.nan)
        grads = np.full((len(simplex), 2), np.nan) if gradient else None
        self._evaluate_located(simplex, bary, values, grads)
        if self._imaginary is not None:
            other = self._imaginary.at_barycentric(simplex, bary, gradient)
            if not gradient:
                return values + 1j * other
            return values + 1j * other[0], grads[:, 0] + 1j * other[1], grads[:, 1] + 1j * other[2]
        if not gradient:
            return values
        return values, grads[:, 0], grads[:, 1]

    def _evaluate_located(self, simplex: np.ndarray, bary: np.ndarray, values: np.ndarray, grads: np.ndarray | None):
        """Fill ``values`` (and ``grads``) at the located points; points outside stay NaN."""
        found = np.flatnonzero(simplex >= 0)
        for start in range(0, len(found), EVAL_CHUNK):
            rows = found[start : start + EVAL_CHUNK]
            if grads is None:
                values[rows] = _unscaled(self._values(simplex[rows], bary[rows]), self._z_exponent)
                continue
            v, g = self._scheme.evaluate(self._net, self._triangulation, simplex[rows], bary[rows])
            values[rows] = _unscaled(v, self._z_exponent)
            grads[rows] = _unscaled(self._triangulation.normalization.gradient_to_user(g), self._z_exponent)

    def _values(self, simplex: np.ndarray, bary: np.ndarray) -> np.ndarray:
        """Values alone at located points: the scheme's ``values`` if it has one, else the
        values of its ``evaluate`` (a plugin scheme need not provide ``values``); on a net built
        on some triangles only (:func:`engine.bezier.build_on`), those triangles' rows."""
        if isinstance(self._net, bezier.SubsetNet):
            return bezier.values_on(self.scheme, self._net, simplex, bary)
        if self._scheme.values is not None:
            return self._scheme.values(self._net, self._triangulation, simplex, bary)
        return self._scheme.evaluate(self._net, self._triangulation, simplex, bary)[0]

    def __repr__(self) -> str:
        return (
            f"Surface(n={self._triangulation.npoints}, triangles={self._triangulation.ntriangles}, "
            f"estimator={self.estimator!r}, scheme={self.scheme!r})"
        )


def reconstruct(
    x: Any,
    y: Any = None,
    z: Any = None,
    *,
    estimator: str | None = None,
    scheme: str | None = None,
    gradients: tuple[Any, Any] | None = None,
    rescale: bool = False,
    fill_value: float = np.nan,
    triangulator: str = "qhull",
    triangles: Any = None,
    duplicates: str = "raise",
) -> Surface:
    """Build the smooth surface through scattered points ``(x, y, z)``.

    Parameters
    ----------
    x, y, z : array_like
        1-D arrays of equal length; or ``reconstruct(points, values)`` with points (n, 2), or
        ``reconstruct(delaunay, values)`` with a :class:`scipy.spatial.Delaunay` (its triangles
        are used, as ``triangles=``). Complex values are interpolated part by part on one
        triangulation with the same estimator (for the linear estimators, the same weights;
        the multiquadric chooses its shape for each part).
    estimator : str, optional
        Name of a registered derivative estimator (``engine.estimators()``); default
        ``engine.DEFAULT_ESTIMATOR``. Ignored when ``gradients`` is given.
    scheme : str, optional
        Name of a registered patch scheme (``engine.schemes()``); default
        ``engine.DEFAULT_SCHEME`` (``bezier-c1``).
    gradients : tuple of array_like, optional
        ``(gx, gy)`` exact gradients at the sites, bypassing estimation (a reference).
    rescale : bool, optional
        Scale x and y independently to the unit square before triangulating (for data whose
        axes are in different units), as scipy's ``griddata(rescale=True)``.
    fill_value : float, optional
        The value of points outside the convex hull of the sites (default NaN), as scipy's
        interpolators' ``fill_value``. Gradients there are NaN.
    triangles : array_like of int, optional
        ``(ntri, 3)`` site indices: use these triangles instead of a Delaunay triangulation
        (matplotlib's ``Triangulation(x, y, triangles)``; any non-overlapping mesh, convex or
        not, flat triangles included). Validated (:mod:`engine.given`): indices, repeated
        vertices or triangles, overlaps, and sites that are a vertex of no triangle (the
        surface would not pass through them) raise ``ValueError``, except a repeat of a vertex
        with its value (scipy's ``Delaunay`` leaves those out, as ``coplanar``), which is
        merged; clockwise triangles are reordered. Estimators that need a triangulation use these triangles. The mesh is
        closed as the hull is: a point within a few rounding errors of a boundary edge (the
        outside's or a hole's) belongs to that edge's triangle.
    duplicates : {'raise', 'mean'}, optional
        Sites repeated with different values (overlapping scans or flight lines): a
        ``ValueError`` naming them (default), or one site with their mean, with a warning.
        Repeats with equal values are always merged.
    triangulator : {'qhull', 'triangle'}, optional
        Delaunay backend, ``"qhull"`` (default) or ``"triangle"`` (Shewchuk's Triangle, optional
        package, faster on large sets): the same triangles up to co-circular ties.

    Returns
    -------
    Surface
        The C1 (or C0, per scheme) piecewise-cubic interpolant: call it, take its gradient, or
        evaluate it on a grid.

    Raises
    ------
    ValueError
        Bad input, naming the problem: NaN or infinite values, a masked array that masks any,
        dates or time spans (datetime64, timedelta64: give numbers in a stated unit),
        mismatched lengths, fewer than three sites, collinear or degenerate sites, duplicate
        sites with different values, invalid ``triangles``, an unknown estimator or scheme.
    engine.PluginError
        A plugin's estimator or scheme misbehaved (the message names the plugin).

    See Also
    --------
    scipy.interpolate.CloughTocher2DInterpolator, matplotlib.tri.CubicTriInterpolator

    Examples
    --------
    >>> import engine
    >>> x, y = engine.datasets.halton(50)
    >>> surf = engine.reconstruct(x, y, x * y)
    >>> surf.scheme
    'bezier-c1'
    """
    from engine import DEFAULT_ESTIMATOR, DEFAULT_SCHEME

    started = time.perf_counter()
    if isinstance(x, Delaunay):  # scipy's convention: a triangulation as ``points``
        if rescale:
            raise ValueError("Rescaling is not supported when passing a Delaunay triangulation as ``points``.")
        if triangles is not None:
            raise ValueError("give either a Delaunay triangulation as points or triangles=, not both")
        x, triangles = np.asarray(x.points), np.asarray(x.simplices)
    validation.check_duplicates_option(duplicates)
    if not isinstance(rescale, (bool, np.bool_)):  # rescale="no" is truthy: it rescaled
        raise ValueError(f"rescale must be True or False, got {rescale!r}")
    options = dict(estimator=estimator, scheme=scheme, rescale=rescale, fill_value=fill_value,
                   triangulator=triangulator, duplicates=duplicates)
    values = y if z is None else z
    if values is not None and np.iscomplexobj(np.asarray(values)):
        return _reconstruct_complex(x, y, z, gradients, triangles, options)
    registry = default_registry()
    scheme_obj: PatchScheme = registry.get("schemes", scheme or DEFAULT_SCHEME)
    xs, ys, zs = validation.validate_sites(x, y, z, rescale)
    zs, exponent = scaled_values(zs)  # z ≈ 1e±300 neither overflows nor underflows inside
    if triangles is not None:
        triangulation = given_triangulation(unit_sites(xs, ys, rescale=rescale), triangles)  # the mesh's problems first
        kept = vertices_only(xs, ys, zs, triangles)
        if kept is not None:  # repeats of vertices with their values, left out: number the rest
            triangles = (np.cumsum(kept) - 1)[np.asarray(triangles).astype(np.intp)]
            xs, ys, zs, kept = xs[kept], ys[kept], zs[kept], np.flatnonzero(kept)
            triangulation = given_triangulation(unit_sites(xs, ys, rescale=rescale), triangles)
        if gradients is not None:
            unit_gradients = _scaled_gradients(triangulation, _exact_gradients(gradients, kept, len(xs)), exponent)
            unit_hessians, estimator_name = None, "exact"
            estimator_obj = None
        else:
            estimator_name = estimator or DEFAULT_ESTIMATOR
            estimator_obj = registry.get("estimators", estimator_name)
            unit_gradients, unit_hessians = estimator_obj.estimate(triangulation, zs)
            validation.warn_if_few_sites(triangulation.npoints)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # flat triangles' nets are never read
            net = scheme_obj.build_with(estimator_obj, triangulation, zs, unit_gradients)
        return Surface(triangulation, zs, unit_gradients, unit_hessians, estimator_name, scheme_obj, net,
                       time.perf_counter() - started, fill_value=fill_value, z_exponent=exponent)
    if gradients is not None:
        xs, ys, zs, kept, triangulation = _triangulated(xs, ys, zs, rescale, triangulator=triangulator,
                                                        duplicates=duplicates)
        unit_gradients = _scaled_gradients(triangulation, _exact_gradients(gradients, kept, len(xs)), exponent)
        unit_hessians = None
        estimator_name, estimator_obj = "exact", None
    else:
        estimator_name = estimator or DEFAULT_ESTIMATOR
        estimator_obj = registry.get("estimators", estimator_name)  # guarded: its results are checked
        if estimator_obj.needs_triangulation or len(xs) < OVERLAP_MIN_SITES:
            xs, ys, zs, _, triangulation = _triangulated(xs, ys, zs, rescale, triangulator=triangulator,
                                                         duplicates=duplicates)
            estimate = estimator_obj.estimate(triangulation, zs)
        else:
            try:
                triangulation, estimate = _estimate_while_triangulating(xs, ys, zs, rescale, estimator_obj, triangulator)
            except CoincidentSitesError as reported:  # exact duplicates, most likely: merge, estimate again
                xs, ys, zs, _, triangulation = _triangulated(xs, ys, zs, rescale, reported, triangulator, duplicates)
                estimate = estimator_obj.estimate(triangulation, zs)
        unit_gradients, unit_hessians = estimate
        validation.warn_if_few_sites(triangulation.npoints)
    net = scheme_obj.build_with(estimator_obj, triangulation, zs, unit_gradients)
    elapsed = time.perf_counter() - started
    return Surface(triangulation, zs, unit_gradients, unit_hessians, estimator_name, scheme_obj, net, elapsed,
                   fill_value=fill_value, z_exponent=exponent)


def _reconstruct_complex(x, y, z, gradients, triangles, options) -> Surface:
    """Complex values: the real and imaginary parts are reconstructed on one triangulation
    (the real part's, after any merge of duplicate sites) with the same estimator; the
    estimators are linear in z for a fixed triangulation, so both parts get the same weights
    (the multiquadric's shape search excepted: it runs for each part)."""
    values = np.asarray(y if z is None else z)
    if triangles is not None:  # sites that are no vertex, checked on the complex values
        xs, ys, _ = validation.as_sites(x, y, np.zeros(len(values))) if z is not None \
            else validation.as_sites(x, np.zeros(len(values)))
        kept = None
        if xs.shape == values.shape:
            given_triangulation(unit_sites(xs, ys, rescale=options["rescale"]), triangles)  # the mesh's problems first
            kept = vertices_only(xs, ys, values, triangles)
        if kept is not None:
            triangles = (np.cumsum(kept) - 1)[np.asarray(triangles).astype(np.intp)]
            x, y, z, values = xs[kept], ys[kept], values[kept], values[kept]
            if gradients is not None:
                gradients = tuple(np.asarray(c)[kept] if np.shape(c) == kept.shape else c for c in gradients)
    parts = []
    for take in (np.real, np.imag):
        g = None if gradients is None else tuple(take(np.asarray(c)) for c in gradients)
        if not parts:
            first = take(values)
            real = reconstruct(x, first, **options, gradients=g, triangles=triangles) if z is None else \
                reconstruct(x, y, first, **options, gradients=g, triangles=triangles)
            parts.append(real)
            continue
        tri = real.triangulation
        part = take(values)
        if len(part) != tri.npoints:  # duplicates were merged: keep the same sites
            part = _merged_values(real, x, y, z, part, options["duplicates"])
        # outside the hull the value is fill_value + 0j, as scipy's interpolators give it (a
        # fill for the imaginary part too made -1 read as -1 - 1j)
        parts.append(_on_triangulation(real, tri, part, g, {**options, "fill_value": 0.0}))
    real, imaginary = parts
    real._imaginary = imaginary
    return real


def _merged_values(real: Surface, x, y, z, part: np.ndarray, duplicates: str = "raise") -> np.ndarray:
    """The imaginary parts of the sites the real part kept after merging duplicates (averaged
    as the real parts were, with ``duplicates="mean"``)."""
    xs, ys, _ = validation.as_sites(x, y, np.zeros(len(part)) if z is not None else None) if z is not None \
        else validation.as_sites(x, np.zeros(len(part)))
    with warnings.catch_warnings():  # the real part's merge has said it
        warnings.simplefilter("ignore", validation.DuplicateSitesWarning)
        _, _, merged, _ = validation.merge_duplicates(xs, ys, part, duplicates=duplicates)
    return merged


def _on_triangulation(real: Surface, tri: Triangulation, zs: np.ndarray, gradients, options) -> Surface:
    """The surface of ``zs`` on ``real``'s triangulation, with ``real``'s estimator and scheme."""
    registry = default_registry()
    scheme_obj: PatchScheme = registry.get("schemes", real.scheme)
    zs = np.asarray(zs, dtype=float)
    validation.check_finite(tri.x, tri.y, zs)
    zs, exponent = scaled_values(zs)
    if gradients is not None:
        unit_gradients = _scaled_gradients(tri, _exact_gradients(gradients, None, tri.npoints), exponent)
        unit_hessians, estimator_obj = None, None
    else:
        estimator_obj = registry.get("estimators", real.estimator)
        unit_gradients, unit_hessians = estimator_obj.estimate(tri, zs)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        net = scheme_obj.build_with(estimator_obj, tri, zs, unit_gradients)
    return Surface(tri, zs, unit_gradients, unit_hessians, real.estimator, scheme_obj, net, 0.0,
                   fill_value=options["fill_value"], z_exponent=exponent)


#: below this many sites Qhull takes under ~15 ms, less than starting a thread and handing the
#: GIL back and forth costs when the caller is itself a worker beside a busy UI thread (the TUI)
OVERLAP_MIN_SITES = 5000


def _estimate_while_triangulating(xs, ys, zs, rescale: bool, estimator: DerivativeEstimator, triangulator: str = "qhull"):
    """Run ``estimator`` (one that needs only the sites) in a worker thread while Qhull
    triangulates here: ``(triangulation, (gradients, hessians))``.

    Qhull releases the GIL, and so do the estimators' numpy kernels, so on two cores the two
    overlap. Qhull stays on the calling thread: in a worker its large, short-lived allocations
    would come from a second malloc arena and raise the peak (measured at 10⁶ sites: +100 MiB).
    A problem with the data (Qhull's errors) is raised before one of the estimator's, which
    may only be its consequence; ``CoincidentSitesError`` is left to the caller's merge.
    """
    sites = unit_sites(xs, ys, rescale=rescale)
    pending = run_beside(estimator.estimate, sites, zs, name="bezsurf-estimate")
    try:
        triangulation = triangulate_sites(sites, triangulator)  # here, so Qhull's memory comes from the main arena
    except BaseException:
        pending.exception()  # let the estimate finish before the data's problem is raised
        raise
    return triangulation, pending.result()


def _triangulated(xs: np.ndarray, ys: np.ndarray, zs: np.ndarray, rescale: bool,
                  reported: CoincidentSitesError | None = None, triangulator: str = "qhull",
                  duplicates: str = "raise"):
    """Triangulate validated sites: ``(x, y, z, kept, triangulation)``.

    Exact duplicates are rare, and Qhull reports them anyway (as points it could not use), so
    the O(n log n) duplicate search runs only when it does, or when the caller's own Qhull run
    already did (``reported``); ``kept`` indexes the surviving input sites, or is None when
    nothing was merged.
    """
    if reported is None:
        try:
            return xs, ys, zs, None, triangulate(xs, ys, rescale=rescale, triangulator=triangulator)
        except CoincidentSitesError as exc:
            reported = exc
    xs, ys, zs, kept = validation.merge_duplicates(xs, ys, zs, duplicates=duplicates)
    if kept is None:
        raise reported  # coincident up to rounding but not equal: nothing to merge
    validation.check_count(len(xs))
    validation.check_not_collinear(xs, ys, rescale)
    return xs, ys, zs, kept, triangulate(xs, ys, rescale=rescale, triangulator=triangulator)


def _scaled_gradients(triangulation: Triangulation, gradients: np.ndarray, exponent: int) -> np.ndarray:
    """The user's exact gradients in unit coordinates, for the values scaled by ``2^-exponent``."""
    unit = triangulation.normalization.gradient_to_unit(gradients)
    if exponent == 0:
        return unit
    with np.errstate(under="ignore"):
        return np.ldexp(unit, -exponent)


def _exact_gradients(gradients: tuple[Any, Any], kept: np.ndarray | None, n: int) -> np.ndarray:
    try:
        gx, gy = gradients
    except (TypeError, ValueError):
        raise ValueError("gradients must be a pair (gx, gy) of arrays, one value per site") from None
    g = np.column_stack([validation.real_array(gx, "gradients of real values").ravel(),
                         validation.real_array(gy, "gradients of real values").ravel()])
    if kept is not None and len(g) != n:
        g = g[kept]
    if g.shape != (n, 2):
        raise ValueError(f"gradients must have one (gx, gy) per site: expected {n}, got {len(g)}")
    if not np.all(np.isfinite(g)):
        raise ValueError("gradients contain NaN or infinite values")
    return g


def _query_arrays(x: Any, y: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """``(px, py, masked)``: the query coordinates as float arrays of one shape, and which of
    them a masked array masks (``None`` when neither input is a masked array). The values under
    a mask are not the user's points: they become NaN here, so they are located nowhere."""
    if y is None:
        points = validation.real_array(x, "the query points")
        if points.shape[-1:] != (2,):
            raise ValueError(f"query points must have shape (..., 2) when y is omitted, got {points.shape}")
        masked = np.ma.getmaskarray(x).any(axis=-1) if isinstance(x, np.ma.MaskedArray) else None
        px, py = points[..., 0], points[..., 1]
    else:
        px, py = np.broadcast_arrays(validation.real_array(x, "query x"), validation.real_array(y, "query y"))
        masked = None
        if isinstance(x, np.ma.MaskedArray) or isinstance(y, np.ma.MaskedArray):
            masked = np.broadcast_to(np.ma.getmaskarray(x), px.shape) | np.broadcast_to(np.ma.getmaskarray(y), px.shape)
    if masked is not None and masked.any():
        px, py = np.where(masked, np.nan, px), np.where(masked, np.nan, py)
    return px, py, masked


def _masked_like(array: np.ndarray, masked: np.ndarray | None) -> np.ndarray:
    """``array`` as a masked array with the queries' mask, when the queries were masked arrays
    (numpy.ma's convention: a masked input gives a masked output); else unchanged."""
    if masked is None:
        return array
    return np.ma.masked_array(array, mask=masked.reshape(np.shape(array)))
