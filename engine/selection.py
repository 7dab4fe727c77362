r"""Choosing the derivative estimator from the data: leave-one-out cross-validation of the surface
(``cv-select``), and the default ``auto``, the multiquadric calmed by its own leave-one-out error.

No estimator is best on every coarse data set. The global multiquadric is the most accurate on
smooth data, but overshoots near cliff-like data, where the minimum-energy gradients stay calm;
on some node sets the local cubic wins. :func:`estimate_selected` lets the data decide, with
nothing but the data.

The rule (estimator ``cv-select``)
    Leave out, one at a time, up to ``CV_SITES`` interior sites (sites that are not vertices of
    the convex hull, so the hull, and the region the surface covers, does not change; taken
    evenly along the sites' order on a Morton (Z-order) sort so they are spread over the domain).
    For each, triangulate the remaining sites, estimate the gradients with every candidate,
    build the default ``bezier-c1`` surface and evaluate it at the left-out site. A candidate's
    score is the RMS of these errors; the candidate with the lowest score is used on all the
    data. Ties go to the earlier candidate in :data:`CANDIDATES`.

    What is cross-validated is the *surface* (estimate and patches together), the quantity the
    user sees, not the estimator's own interpolant: Rippa's identity (:mod:`engine.multiquadric`)
    gives the multiquadric's own leave-one-out errors for free, but not the patches' built from
    its gradients, and those are what is compared with the other candidates.

The candidates (:data:`CANDIDATES`)
    ``multiquadric`` (global, shape by Rippa's LOO on each reduced set), ``min-energy`` (the
    energy of the patches relative to the multiquadric's curvature, pulled towards its
    gradients, :mod:`engine.energy`), ``energy`` (the pure bending energy of the patches:
    matplotlib's min_E idea on this project's element) and ``cubic`` (Renka's weighted cubic).
    Within one fold the multiquadric fit and the energy assembly are shared by the candidates
    that use them.

Cost
    ``CV_SITES`` + 1 triangulations, multiquadric fits and energy assemblies: 0.5–1 s at
    36–64 sites, 2 s at 100 (measured on a loaded machine; 0.01–0.05 s for the multiquadric alone), growing as n³ with
    the multiquadric fits; it refuses more than :data:`CV_LIMIT` sites.

Measured (benchmarks/RESULTS.md, "Coarse families"): on 4 node sets × 13 functions the choice
is *no better than the multiquadric alone* (which ``auto`` is at these sizes, but calmed, below): 16
left-out sites cannot tell apart candidates whose grid errors differ by less than ~30 %, and
where they differ more (clustered sites) the errors at the sites miss the errors in the gaps.
So this is the registered estimator ``cv-select``, not the default.

The default ``auto`` (:func:`estimate_auto`, :func:`auto_fitted`): the multiquadric, calmed where the data do not resolve the function
    Up to :data:`engine.derivatives.AUTO_GLOBAL_LIMIT` sites ``auto`` is the global
    multiquadric handing its interpolant :math:`s` to the scheme (the 4-split full element).
    Its shape search already gives, for free, Rippa's leave-one-out errors :math:`e_k` of
    :math:`s` at every site (:mod:`engine.multiquadric`). Their RMS against the data's spread,

    .. math::

        \rho = \mathrm{RMS}(e) / \mathrm{std}(z),

    says how well the sites resolve the function: :math:`\rho < 1` when the interpolant
    through the other sites predicts a left-out value better than the data's mean does (on the
    coarse families 0.000–0.86 for every function the multiquadric handles well), :math:`\rho
    \ge 1` when it predicts it *worse* (under-resolved oscillation, fewer than three sites per
    half-period: 1.39 and 1.86 on table1 for ``rb-oscillating`` and ``waves``, where the
    multiquadric continues the oscillation at full amplitude between the sites). There the
    surface is the convex blend

    .. math::

        S = w\,s + (1 - w)\,S_E, \qquad w = \min(1, 1/\rho^2)
          = \min\bigl(1, \mathrm{var}(z) / \overline{e^2}\bigr),

    with :math:`S_E` the ``bezier-c1`` surface of the pure minimum-energy gradients (the calmest
    surface through the data, matplotlib's min_E idea on these patches, :mod:`engine.energy`):
    the multiquadric is trusted in proportion to how much better than the mean it predicts,
    with no constant tuned on the benchmark. The site gradients are blended the same way, and
    the scheme's fitted function is :math:`w s + (1 - w) S_E` (:class:`CalmedFunction`), so its
    edge-midpoint data follow the blend. For :math:`\rho \le 1` (every other case measured)
    ``auto`` is exactly the multiquadric, bit for bit.

    Cost: nothing more for :math:`\rho \le 1` (the errors come with the shape search); for
    :math:`\rho > 1` one energy assembly and sparse solve (about the multiquadric's own cost at
    36–100 sites). Above the limit ``auto`` is the cubic fit, unchanged.

    Not fixed by it (benchmarks/RESULTS.md, "Coarse families", follow-up 4): the gaps of
    clustered sites (clustered ``rb-wave``: 1.37 × / 1.69 × the pure energy surface), where the
    leave-one-out errors (at sites inside the clusters) see nothing of the error in the gaps.
    Measured and not adopted there, each over the 65 coarse cases: choosing or stacking the
    candidates by cross-validation with whole k-means groups left out (6 folds, or groups of 4
    or 2 sites), a blend towards a calmer candidate by the distance to the nearest site, and
    inverse-MSE weights from a local cubic's leave-one-out errors; all lose more cases than
    they fix. Nor, over the held-out sets too (follow-up 5), the candidates' consensus (the
    one nearest their pointwise median), the multiquadric's kriging variance as an error
    estimate in the holes, or the power-function bound and an area-weighted leave-one-out error
    as shape criteria; nor (follow-up 6) the patches' bending energy over the least possible, a
    leave-one-out error carried to the grid's distances from the sites, or shapes varying with
    the local spacing. What helped is the multiquadric's own shape search: accepting flatter,
    worse-conditioned shapes (:data:`engine.multiquadric.MIN_RCOND`), and reaching the flat end
    of the accepted ones (:data:`engine.multiquadric.SHAPE_EDGE`, uniform:50 ``rb-oscillating``).
    Over 20 draws of the clustered design (follow-up 7) the isotropic multiquadric was more than
    1.25 × its best candidate on 24 of 260 cases, 19 of them straight fronts (Franke's cliff,
    ``front``) ringing across the clusters' gaps; a blend towards the energy surface there and a
    site-by-site calming were measured and not adopted. What fixed them is the multiquadric's
    own kernel, stretched along the front where the data have one (engine/multiquadric.py,
    "Straight fronts"; follow-up 8): 24 → 5 of the 260.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Sequence

import numpy as np
from scipy.spatial import ConvexHull, cKDTree

from engine import bezier, derivatives, multiquadric
from engine.derivatives import AUTO_GLOBAL_LIMIT, CUBIC_NEIGHBOURS, estimate_weighted
from engine.energy import BLEND, EnergySystem, energy_system, minimise, remove_plane
from engine.locate import Locator
from engine.multiquadric import IllConditionedError, MultiquadricFit, estimate_multiquadric
from engine.triangulation import Triangulation, triangulate

#: an estimator's result: site gradients (n, 2) and Hessians (n, 3), or ``None`` for Hessians
Estimate = tuple[np.ndarray, np.ndarray | None]

#: sites left out one at a time (fewer if there are fewer interior sites)
CV_SITES = 16
#: the selection refuses more sites than this (its cost grows as n³ with the multiquadric fits)
CV_LIMIT = 300
CANDIDATES = ("multiquadric", "min-energy", "energy", "cubic")
#: which interior sites are left out (cross_validation_sites)
SPREAD = "isolated"


class _Fold:
    """One data set (all sites, or all but one): the shared pieces the candidates are made of."""

    def __init__(self, triangulation: Triangulation, z: np.ndarray) -> None:
        self.triangulation = triangulation
        self.z = z
        self._mq: tuple[np.ndarray, np.ndarray] | None | bool = False
        self._energy: tuple[EnergySystem, np.ndarray] | None = None

    def multiquadric(self) -> tuple[np.ndarray, np.ndarray] | None:
        if self._mq is False:
            try:
                self._mq = estimate_multiquadric(self.triangulation, self.z)
            except IllConditionedError:
                self._mq = None
        return self._mq

    def energy(self) -> tuple[EnergySystem, np.ndarray]:
        """``(system, slope)``: the plain energy system of the data with its plane removed."""
        if self._energy is None:
            residual, slope = remove_plane(self.triangulation.unit_points, self.z)
            self._energy = (energy_system(self.triangulation, residual, "bezier-c1"), slope)
        return self._energy


def _multiquadric(fold: _Fold) -> Estimate | None:
    return fold.multiquadric()


def _min_energy(fold: _Fold) -> Estimate | None:
    mq = fold.multiquadric()
    if mq is None:
        return None
    g_mq, h_mq = mq
    system, slope = fold.energy()
    g = minimise(system, BLEND, g_mq - slope, system.linear_for(h_mq)) + slope
    return g, h_mq


def _pure_energy(fold: _Fold) -> Estimate:
    system, slope = fold.energy()
    return minimise(system, 0.0, np.zeros((fold.triangulation.npoints, 2))) + slope, None


def _cubic(fold: _Fold) -> Estimate:
    return estimate_weighted(fold.triangulation, fold.z, k=CUBIC_NEIGHBOURS, degree=3)


_ESTIMATES: dict[str, Callable[[_Fold], Estimate | None]] = {
    "multiquadric": _multiquadric, "min-energy": _min_energy, "energy": _pure_energy, "cubic": _cubic,
}


def cross_validation_scores(triangulation: Triangulation, z: np.ndarray, candidates: Sequence[str] = CANDIDATES,
                            sites: int = CV_SITES, spread: str = SPREAD) -> dict[str, float]:
    """RMS leave-one-out error of the ``bezier-c1`` surface of each candidate (module docstring);
    ``inf`` for a candidate that cannot be built on some fold."""
    z = np.asarray(z, dtype=float)
    points = triangulation.unit_points
    left_out = cross_validation_sites(points, sites, spread)
    squared = {name: [] for name in candidates}
    keep = np.ones(len(points), dtype=bool)
    for k in left_out:
        keep[:] = True
        keep[k] = False
        try:
            reduced = triangulate(points[keep, 0], points[keep, 1])
        except ValueError:  # the others are collinear or degenerate: this fold says nothing
            continue
        fold = _Fold(reduced, z[keep])
        at = np.column_stack(reduced.normalization.to_unit(points[k : k + 1, 0], points[k : k + 1, 1]))
        simplex = reduced.delaunay.find_simplex(at, tol=1e-10)
        if simplex[0] < 0:
            continue
        bary = bezier.barycentric(at, reduced.unit_points[reduced.triangles[simplex]])
        for name in candidates:
            estimate = _ESTIMATES[name](fold)
            if estimate is None:
                squared[name].append(np.inf)
                continue
            net = bezier.build_bezier_c1(reduced, fold.z, estimate[0])
            value = bezier.values_bezier_c1(net, reduced, simplex, bary)[0]
            squared[name].append((value - z[k]) ** 2)
    return {name: float(np.sqrt(np.mean(e))) if e else np.inf for name, e in squared.items()}


def cross_validation_sites(points: np.ndarray, count: int = CV_SITES, spread: str = SPREAD) -> np.ndarray:
    """Up to ``count`` interior sites (not hull vertices): with ``spread="isolated"`` those
    farthest from their nearest neighbour (leaving them out opens the largest holes, where the
    grid errors are made: in clustered data, sites in the clusters say little), with
    ``"even"`` every m-th site in order of a space-filling (Morton) sort of the points."""
    n = len(points)
    hull = ConvexHull(points).vertices
    interior = np.setdiff1d(np.arange(n), hull)
    if len(interior) <= count:
        return interior
    if spread == "isolated":
        distance = cKDTree(points).query(points[interior], k=2)[0][:, 1]
        return np.sort(interior[np.argsort(-distance, kind="stable")[:count]])
    lo, span = points.min(axis=0), np.ptp(points, axis=0)
    cells = np.clip(((points[interior] - lo) / np.where(span > 0, span, 1) * 1023).astype(np.int64), 0, 1023)
    order = interior[np.argsort(_morton(cells[:, 0], cells[:, 1]), kind="stable")]
    return order[np.linspace(0, len(order) - 1, count).round().astype(int)]


def _morton(i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Interleave the bits of two 10-bit integers (Z-order key)."""
    key = np.zeros_like(i)
    for bit in range(10):
        key |= ((i >> bit) & 1) << (2 * bit) | ((j >> bit) & 1) << (2 * bit + 1)
    return key


def select_estimator(triangulation: Triangulation, z: np.ndarray, candidates: Sequence[str] = CANDIDATES) -> str:
    """The candidate with the lowest cross-validation score (ties: the earlier one)."""
    scores = cross_validation_scores(triangulation, z, candidates)
    best = min(candidates, key=lambda name: scores[name])
    return best if np.isfinite(scores[best]) else candidates[0]


def estimate_selected(triangulation: Triangulation, z: np.ndarray) -> Estimate:
    """Gradients (and Hessians, when the chosen estimator gives them) of the candidate chosen by
    :func:`select_estimator`, computed on all the data."""
    z = np.asarray(z, dtype=float)
    if triangulation.npoints > CV_LIMIT:
        raise ValueError(
            f"cv-select rebuilds the surface {CV_SITES} times with a dense multiquadric and is meant "
            f"for up to {CV_LIMIT} sites; got {triangulation.npoints}. Use 'auto'"
        )
    name = select_estimator(triangulation, z)
    estimate = _ESTIMATES[name](_Fold(triangulation, z))
    if estimate is None:  # only the multiquadric-based ones can fail, and then they scored inf
        estimate = _cubic(_Fold(triangulation, z))
    return estimate


# --------------------------------------------------------------------------- the default: auto


def resolution(fit: MultiquadricFit, z: np.ndarray) -> float:
    r""":math:`\rho`: the multiquadric's leave-one-out RMS error over the data's standard deviation
    (module docstring); 0 for constant data."""
    spread = float(np.std(z))
    return fit.loo_rms / spread if spread > 0 else 0.0


def multiquadric_weight(rho: float) -> float:
    r""":math:`w = \min(1, 1/\rho^2)`, the multiquadric's share of the ``auto`` surface."""
    return 1.0 if rho <= 1.0 else 1.0 / (rho * rho)


class CalmedFunction:
    r""":math:`w\,s + (1 - w)\,S_E` (module docstring) as a fitted function
    (:class:`engine.types.FittedFunction`, unit coordinates): ``s`` the multiquadric fit,
    ``S_E`` the ``bezier-c1`` surface ``net`` of the minimum-energy gradients on
    ``triangulation``. Points outside the hull (none of the edge midpoints the schemes ask for)
    take the multiquadric alone."""

    def __init__(self, fit: MultiquadricFit, triangulation: Triangulation, net: np.ndarray, weight: float) -> None:
        self.fit = fit
        self.triangulation = triangulation
        self.net = net
        self.weight = weight
        self._locator = Locator(triangulation)

    def _energy_surface(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        simplex, bary = self._locator.locate(points[:, 0], points[:, 1])
        inside = simplex >= 0
        values, gradients = np.zeros(len(points)), np.zeros((len(points), 2))
        if inside.any():
            values[inside], gradients[inside] = bezier.evaluate_bezier_c1(
                self.net, self.triangulation, simplex[inside], bary[inside])
        return values, gradients, inside

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """The blend's values at ``points`` (m, 2), unit coordinates."""
        s = self.fit(points)
        energy, _, inside = self._energy_surface(points)
        return np.where(inside, self.weight * s + (1 - self.weight) * energy, s)

    def gradient(self, points: np.ndarray) -> np.ndarray:
        """The blend's gradients at ``points`` (m, 2), unit coordinates: shape (m, 2)."""
        s = self.fit.gradient(points)
        _, energy, inside = self._energy_surface(points)
        return np.where(inside[:, None], self.weight * s + (1 - self.weight) * energy, s)


#: what estimate_auto made, taken (once) by auto_fitted for the same sites and values (the
#: engine calls the two in turn; multiquadric.py hands its fit over the same way)
_MADE: "OrderedDict[bytes, MultiquadricFit | CalmedFunction | None]" = OrderedDict()
_MADE_LOCK = threading.Lock()
_MADE_MAX = 4


def _key(triangulation: Triangulation, z: np.ndarray) -> bytes:
    points = np.ascontiguousarray(triangulation.unit_points, dtype=float)
    return b"%d|" % len(points) + points.tobytes() + np.ascontiguousarray(z, dtype=float).tobytes()


def _made(triangulation: Triangulation, z: np.ndarray, fitted: "MultiquadricFit | CalmedFunction | None") -> None:
    with _MADE_LOCK:
        _MADE[_key(triangulation, z)] = fitted
        while len(_MADE) > _MADE_MAX:
            _MADE.popitem(last=False)


def estimate_auto(triangulation: Triangulation, z: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """The default estimator (module docstring): up to
    :data:`engine.derivatives.AUTO_GLOBAL_LIMIT` sites the multiquadric's gradients and Hessians,
    blended with the minimum-energy gradients when :func:`resolution` exceeds 1 (then no
    Hessians); above, :func:`engine.derivatives.estimate_auto` (the cubic fit), unchanged.

    Parameters
    ----------
    triangulation : the sites' :class:`~engine.triangulation.Triangulation` (unit coordinates);
        a bare :class:`~engine.triangulation.Sites` (the engine passes one only from 5000 sites
        on) gets the multiquadric unblended.
    z : (n,) values at the sites.

    Returns
    -------
    gradients (n, 2) and Hessians (n, 3) or ``None``, unit coordinates.
    """
    z = np.asarray(z, dtype=float)
    if triangulation.npoints > AUTO_GLOBAL_LIMIT:
        return derivatives.estimate_auto(triangulation, z)  # the cubic fit
    try:
        g_mq, h_mq = estimate_multiquadric(triangulation, z)
    except IllConditionedError:  # nearly coincident sites: the cubic fit, no fitted function
        _made(triangulation, z, None)
        return estimate_weighted(triangulation, z, k=CUBIC_NEIGHBOURS, degree=3)
    fit = multiquadric.fitted_function(triangulation, z)  # the fit just made (taken, not refitted)
    w = multiquadric_weight(resolution(fit, z))
    if w == 1.0 or not isinstance(triangulation, Triangulation):
        _made(triangulation, z, fit)
        return g_mq, h_mq
    residual, slope = remove_plane(triangulation.unit_points, z)
    g_energy = minimise(energy_system(triangulation, residual, "bezier-c1"), 0.0, np.zeros_like(g_mq)) + slope
    net = bezier.build_bezier_c1(triangulation, z, g_energy)
    _made(triangulation, z, CalmedFunction(fit, triangulation, net, w))
    return w * g_mq + (1 - w) * g_energy, None


def auto_fitted(triangulation: Triangulation, z: np.ndarray) -> "MultiquadricFit | CalmedFunction | None":
    """``auto``'s fitted function: the one :func:`estimate_auto` made for these sites and values
    (the multiquadric, or the calmed blend), ``None`` above the size limit or without a
    well-conditioned multiquadric."""
    if triangulation.npoints > AUTO_GLOBAL_LIMIT:
        return None
    with _MADE_LOCK:
        key = _key(triangulation, z)
        made = _MADE.pop(key) if key in _MADE else False
    if made is False:  # not estimated just before: estimate now
        estimate_auto(triangulation, z)
        with _MADE_LOCK:
            made = _MADE.pop(_key(triangulation, z), None)
    return made
