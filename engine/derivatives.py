"""Estimating first and second partial derivatives at scattered sites.

A cubic patch needs the gradient at each vertex; scattered data gives only values. Every
estimator here fits, at each site ``p_i``, a low-degree polynomial (or a local spline) to the
values of nearby sites and differentiates it at ``p_i``. All fits are done in local coordinates
``(ξ, η) = (x − x_i, y − y_i) / h_i`` scaled by the neighbourhood's radius ``h_i``, which keeps
the least-squares matrices well conditioned whatever the data's units, and the least-squares
fits are solved for all sites at once by stacked Householder QR (:mod:`engine.lstsq`).

``lsq`` — the paper's Eq. 1–5 (after Renka & Cline 1984, ref. [21] of the paper)
    Unweighted least-squares fit of all six coefficients of
    ``q(ξ, η) = aξ² + bξη + cη² + dξ + eη + f`` to the site and its nearest neighbours, so
    ``q_x = d/h``, ``q_y = e/h`` (Eq. 4 at the site) and ``q_xx = 2a/h²``, ``q_xy = b/h²``,
    ``q_yy = 2c/h²`` (Eq. 5); exact on quadratics, as any such fit over six or more sites that
    determine a quadric. The neighbours: of the sites within two Delaunay rings, the nearest
    ``m``, with ``m`` growing from ``min_sites`` (6) until the fit's reciprocal condition
    reaches ``min_rcond`` (3e-2); sites without such a fit take the candidates of three rings,
    then four (then the best conditioned fit ≥ ``RANK_RCOND`` that is ≥ ``WEAK_RCOND[2]``
    whitened, then a plane through the
    nearest sites, as do all sites of data with fewer than six).
    Why nearest first, not ring by ring as the paper: beside the hull a site's Delaunay
    neighbours include sites far along the hull edge (the long thin triangles a Delaunay
    triangulation has there), so its first ring is wide and nearly collinear, the second
    reaches across much of the data, and an unweighted fit over it misses the gradient by more
    than its size (scipy's dense case: |∇f| = 6.3, error 5.2 at a site 0.003 from the edge,
    failing scipy's tolerance 1.5 ×). The nearest sites that give a well-posed fit keep the
    fit local everywhere. Mean log10 max error, six functions, lsq × bezier-c1 (rings at 3e-3
    → nearest first at 3e-2): table1 −1.556 → −1.592, halton:100 −1.938 → −2.169,
    halton:1000 −2.814 → −3.513 (benchmarks/RESULTS.md); of 1e-2/2e-2/3e-2/4e-2 and 6 or 7
    sites, 3e-2 and 6 gave the smallest mean over the three sets bar 0.01 (7 sites: −2.433
    against −2.424) and the widest margin on scipy's case (0.30 × its tolerance).
    The condition is the ratio of extreme singular values of the design with the ξη column
    scaled by √2, which a rotation, translation or scaling of the data leaves unchanged, and
    a neighbourhood ends only between two distinct distances (tied sites all in or all out),
    so the choice does not depend on the axes. Because the fit does not pass through the
    site and weighs far and near neighbours alike, it is still less accurate than ``renka``
    or ``cubic``; it is kept as the paper's method.

``renka`` — Renka's weighted quadratic nodal function (QSHEP2D, Renka 1988, ACM TOMS 660)
    Least-squares fit of ``z_j − z_i ≈ dξ + eη + aξ² + bξη + cη²`` (constrained to pass through
    the site) over its ``k`` nearest sites with weights ``w_j = ((R − d_j) / (R d_j))²``, where
    ``R`` is the distance to the (k+1)-th nearest site, so near sites dominate smoothly
    (``d_j`` is taken ≥ 0.1 R, so that on noisy data one very close neighbour cannot dictate
    the slope; see ``WEIGHT_FLOOR``).

``cubic`` — Renka's weighted cubic nodal function (CSHEP2D, Renka 1999, ACM TOMS 790)
    The same with a full cubic (9 unknowns) over the ``k`` nearest sites. The extra degree
    removes the O(h²) bias of a quadratic's gradient: from about 300 sites up it gives the
    smallest errors of all estimators (4–8 × below ``renka`` at 10⁴–10⁵ sites).

``rbf`` — a local polyharmonic spline (r³ + quadratic) through the site and its 40 nearest
    sites, differentiated at the site (:func:`estimate_polyharmonic`); at some 30 times the cost
    of ``cubic``.

``multiquadric`` — a global Hardy multiquadric (+ quadratic) interpolant through all sites, its
    shape chosen by leave-one-out cross-validation (:mod:`engine.multiquadric`): by far the
    most accurate on sparse data (on table1 and halton:100 it comes within a few per cent of
    exact gradients), but dense and O(n³).

``auto`` — the default: ``multiquadric`` up to ``AUTO_GLOBAL_LIMIT`` sites (calmed towards the
    minimum-energy surface where its own leave-one-out error exceeds the data's spread, see
    :mod:`engine.selection`), ``cubic`` above.
    ``benchmarks/RESULTS.md`` has the measurements behind every ``k`` and the limit.

Sites whose fit is rank deficient or nearly so (fewer sites than unknowns, neighbours on a line or
near one circle: ``WEAK_RCOND``) fall back to the next lower degree (cubic → quadratic → plane),
so every site gets finite derivatives that the data support. A fit that is small in rcond only
because its neighbourhood is thin (a strip in other units: x over 1e5, y over 1e-5) is judged
and solved in the neighbourhood's whitened coordinates (:func:`whitening`, :func:`_whitened_fit`),
where it is the same fit with columns of one size. A cubic needs a residual (more neighbours
than its 9 unknowns), or it is the interpolating cubic of 10 sites. ``renka`` and ``cubic`` also drop a
degree where the fit's gradient has a standard error above ``SPREAD_LIMIT`` of the
neighbourhood's slope scale (sites 1e-4…1e-2 off one circle, whose fits pass ``WEAK_RCOND`` but
amplify the data's higher-order part; an exact fit has no such error, so quadratic and cubic
precision stay), and ``rbf`` keeps its quadratic tail only above ``SPLINE_TAIL_RCOND``. A plane
fit keeps only the slope directions its misfit leaves determined (:func:`_supported_plane`:
neighbours along a curved track say nothing of the slope across it), and a plane much steeper
than any difference its neighbours show keeps only its best-determined direction
(:func:`_strong_direction_plane`: on a gently curved track, such as a hyperbola's arm, the
along-track curvature of z fits as a slope across the track with no misfit at all). Neither cuts a
slope the site's quadratic fit confirms (:func:`_confirmed`): the quadratic takes the curvature
itself, so where it is well posed (the sites are off any conic) and puts the slope significantly
away from 0, in agreement with the plane, the slope is the data's (across a strip, whose slope
scale measures slopes along it).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree
from scipy.special import stdtrit

from engine.lstsq import LIVE_WEIGHT, solve_stacked
from engine.multiquadric import IllConditionedError, estimate_multiquadric
from engine.triangulation import FLAT_ULPS, Triangulation, site_rounding

#: a fit whose reciprocal condition number is below this is treated as rank deficient (the local
#: spline's quadratic tail, :func:`estimate_polyharmonic`; lsq's last-depth fits)
RANK_RCOND = 1e-7
#: the smallest reciprocal condition of a quadratic (2) or cubic (3) fit that is used, measured
#: in the neighbourhood's whitened coordinates (:func:`whitened_rcond`); below, the site drops a
#: degree. Sites near one circle (a circular track, a radar sweep, or a circle's sites whose
#: coordinates rounding moved off it at UTM offsets) make a conic through them almost a null
#: vector of the fit, and its coefficient, residual / σ_min, is then set by the data's cubic
#: (quartic) part, or by rounding: accepted down to 1e-7, 50 sites on a circle with radial
#: jitter 1e-8…1e-5 (or none, at a 5.2e6 offset) gave slopes 1e4 times the data's and values
#: 450 times their range between the sites. Whitening (an affine map making the neighbourhood's
#: weighted second moments the identity) leaves a conic a conic, but removes the mere
#: anisotropy of a strip of sites (100 : 1), whose fits are small in rcond yet exact on
#: quadratics. On random, Halton, lattice, clustered and annulus sites no fit falls below it.
WEAK_RCOND = {2: 1e-3, 3: 1e-4}
#: a plane fit below this is taken as one over (nearly) collinear neighbours: its slope across
#: their line is amplified by up to 1 / rcond, so 1e-7 let a site's slope reach 1e6 times the
#: data's (inf for z near 1e300: found by the degenerate-data property test's fuzz profile)
PLANE_RCOND = 1e-5
#: a weighted quadratic or cubic fit (``renka``, ``cubic``) whose gradient's standard error
#: exceeds this fraction of the neighbourhood's own slope scale, max_j |z_j − z_i| / (d_j / R),
#: drops a degree. The standard error is ‖row of R⁻¹‖ · σ̂ (σ̂² the weighted residual over its
#: degrees of freedom, :func:`engine.lstsq.solve_stacked`): what the fit's own misfit, amplified
#: by its conditioning, leaves uncertain in the slope. On data the degree reproduces the residual
#: is rounding, so quadratic (cubic) precision stays; sites within 1e-4…1e-2 of one circle, whose
#: fits pass ``WEAK_RCOND`` yet amplify the data's higher-order part, gave slopes 13 × the data's
#: (max slope error 46 against slopes of 3.6; 0.3 bounds it by 4.6, a plane's error there). On
#: exact data (table1, halton:100/1000, uniform:3000, a 30 × 30 lattice, clusters) it changes
#: 0–28 of 216–18000 sites' gradients, with mean log10 max error equal or lower (cubic on
#: halton:100 −2.300 → −2.344); on data with noise 1e-3 it lowers it on every set (cubic on
#: clusters −0.249 → −0.802)
SPREAD_LIMIT = 0.3
#: a fit solved whitened (:func:`_whitened_fit`) whose gradient's standard error exceeds
#: ``SPREAD_LIMIT`` of the slope scale is still used where each of its components along the
#: neighbourhood's principal directions is known to this fraction of its size (a quadratic's or
#: cubic's also beyond Student's t at ``CONFIRM_LEVEL`` for its effective residual degrees of
#: freedom) and, over the neighbours' reach along that direction, accounts for this fraction of
#: the norm of their differences
SIGNIFICANT = 0.1
#: the fewest residual degrees of freedom (sites minus unknowns) of an ``lsq`` fit solved
#: whitened: its standard error is that of the residual, and over 6 or 7 sites (lsq's smallest
#: neighbourhoods; the weighted fits have 13 and 17 for 5 and 9 unknowns) there is none, or one:
#: sites 1e-7 off a line then got slopes of 5e3 across it with no error to show
WHITENED_MIN_FREEDOM = 4
#: a weighted plane fit (the last degree of ``renka`` and ``cubic``, ``lsq``'s fallback) steeper
#: than this × the neighbourhood's slope scale (the steepest of |z_j − z_i| / (d_j / R)) keeps
#: only its best-determined direction (:func:`_strong_direction_plane`). Planes on linear data
#: along lines, rings, parabola and ellipse tracks and hyperbola arcs measure at most 3.5 ×; the
#: along-track curvature read as a slope across a flat arc, 34-129 ×
STEEP_PLANE = 8.0
#: a slope component that the plane repairs (:func:`_supported_plane`, :func:`_strong_direction_plane`)
#: would set to 0 is kept where the site's quadratic fit, unweighted and solved whitened, puts the
#: slope in that direction away from 0 at this significance (Student's t with the fit's residual
#: degrees of freedom) and the plane's slope there within the same bound of the quadratic's
#: (:func:`_confirmed`). The quadratic allows for the curvature that passes for a slope across a
#: curved track, so where it is well posed and agrees, the slope is the data's
CONFIRM_LEVEL = 1e-3
#: the local spline (``rbf``) keeps its quadratic tail only where the whitened reciprocal condition
#: of the neighbourhood's quadratic design reaches this (else a linear tail): 50 sites within 1e-6
#: of one circle passed the plain rank test and gave slopes 10 × the data's and values 4 × their
#: range; 1e-5 bounds the slope error by 1.6 (the linear tail's there), while from 1e-4 of the
#: radius on the quadratic tail is kept (it is the more accurate there), and table1, halton and
#: clustered sites keep every fit (mean log10 max errors unchanged)
SPLINE_TAIL_RCOND = 1e-5
#: nearest sites per fit. Renka recommends NQ = 13 (quadratic) and NC = 17 (cubic); for the
#: spline a scan of 20/30/40 on table1 and halton:100 chose 40 (benchmarks/RESULTS.md)
RENKA_NEIGHBOURS = 13
CUBIC_NEIGHBOURS = 17
SPLINE_NEIGHBOURS = 40
#: Renka's weights ((R − d)/(R d))² grow without bound as a neighbour approaches the site, so
#: on measured (noisy) data one very close neighbour sets the slope: noise / distance. Taking
#: d ≥ 0.1 R caps the weight ratio at 81; measured on 2·10⁵ UTM-like sites with z rounded to
#: 1e-3, the interior max error drops from 4.2e-2 to 4.8e-3, while on exact data (halton:1000,
#: uniform:10⁴) the mean log10 max error moves by less than 0.01
WEIGHT_FLOOR = 0.1
#: the paper's fit: fewest sites and smallest reciprocal condition accepted before growing a ring
LSQ_MIN_SITES = 6
LSQ_MIN_RCOND = 3e-2
#: candidates for lsq's neighbourhoods: the sites within 2 Delaunay rings, then 3, then 4 for the
#: sites still without a well-posed fit (engine/tiled certifies the 4 rings of a tile's sites)
LSQ_FIRST_DEPTH = 2
LSQ_MAX_DEPTH = 4
#: sites per pass of lsq's fits (their candidate arrays are (chunk, ~40))
LSQ_CHUNK = 8192


def monomials(xi: np.ndarray, eta: np.ndarray, degree: int, constant: bool) -> np.ndarray:
    """Columns ``[ξ, η, ξ², ξη, η², ξ³, ξ²η, ξη², η³][: …]`` (degree 1–3), with a leading 1 if
    ``constant``; shape ``xi.shape + (k,)``."""
    k = (1 if constant else 0) + (2, 5, 9)[degree - 1]
    out = np.empty(xi.shape + (k,))
    col = 0
    if constant:
        out[..., 0] = 1.0
        col = 1
    out[..., col] = xi
    out[..., col + 1] = eta
    if degree >= 2:
        xx, xy, yy = xi * xi, xi * eta, eta * eta
        out[..., col + 2] = xx
        out[..., col + 3] = xy
        out[..., col + 4] = yy
    if degree >= 3:
        out[..., col + 5] = xx * xi
        out[..., col + 6] = xx * eta
        out[..., col + 7] = xy * eta
        out[..., col + 8] = yy * eta
    return out


def derivatives_from_coefficients(coef: np.ndarray, h: np.ndarray, degree: int, constant: bool) -> tuple[np.ndarray, np.ndarray]:
    """Gradient (n, 2) and Hessian (n, 3) at ξ = η = 0 from fitted coefficients."""
    c = coef[:, 1:] if constant else coef
    gradients = c[:, 0:2] / h[:, None]
    if degree >= 2:
        hessians = np.stack([2 * c[:, 2], c[:, 3], 2 * c[:, 4]], axis=1) / (h * h)[:, None]
    else:
        hessians = np.zeros((len(h), 3))
    return gradients, hessians


# --------------------------------------------------------------------------- neighbourhoods


def nearest_neighbourhoods(points: np.ndarray, k: int, chunk: int = 4096):
    """Yield, chunk by chunk, sites (c,) with their ``k`` nearest other sites: indices (c, k),
    distances (c, k) and the weight radius ``R`` (c,), the distance to the (k+1)-th nearest.

    Sites come in the k-d tree's own leaf order, so consecutive queries (and the fits that
    gather the neighbours' data next) touch memory that is already in cache, and only one
    block's neighbourhoods (4 chunks) exist at a time: a million sites never hold (n, k)
    arrays.
    """
    n = len(points)
    k = min(k, n - 1)
    tree = cKDTree(points)
    order = tree.indices
    want = min(k + 2, n)
    block = chunk * 4  # queried together, handed out chunk by chunk
    for first in range(0, n, block):
        queried = order[first : first + block]
        # one thread: reconstruct runs this beside Qhull, which has the other core (measured
        # at 10⁵ sites: median build 1.20 s with one query thread, 1.33 s with two)
        distances, indices = tree.query(points[queried], k=want, workers=1)
        distances = distances.reshape(len(queried), want)
        indices = indices.reshape(len(queried), want)
        for start in range(0, len(queried), chunk):
            rows = slice(start, start + chunk)
            distance, index = distances[rows], indices[rows]
            if want == k + 2:
                radius = distance[:, k + 1]
                # every neighbour as far as the radius (the centre of a ring): all weights were
                # 0, and the site's slope 0 on linear data; widened as when all are neighbours
                radius = np.where(radius <= distance[:, 1] * (1 + TIE_TOLERANCE), distance[:, k] * 1.1, radius)
            else:  # every site is a neighbour: widen the radius a little past the farthest
                radius = distance[:, k] * 1.1
            yield queried[rows], index[:, 1 : k + 1], distance[:, 1 : k + 1], radius


def ring_neighbourhoods(triangulation: Triangulation, sites: np.ndarray, depth: int) -> tuple[np.ndarray, np.ndarray]:
    """Sites within ``depth`` Delaunay edges of each of ``sites``, the site itself first.

    Returns padded indices (s, m) and a mask (s, m) of the valid entries.
    """
    indptr, indices = triangulation.vertex_neighbors
    n = triangulation.npoints
    rows = np.arange(len(sites))
    members_row, members = rows, sites  # (row, site) pairs, starting with the site itself
    frontier_row, frontier = rows, sites
    for _ in range(depth):
        counts = indptr[frontier + 1] - indptr[frontier]
        starts = np.repeat(indptr[frontier], counts)
        offsets = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        new_row = np.repeat(frontier_row, counts)
        new = indices[starts + offsets]
        fresh = np.setdiff1d(new_row * n + new, members_row * n + members)
        members_row = np.concatenate([members_row, fresh // n])
        members = np.concatenate([members, fresh % n])
        frontier_row, frontier = fresh // n, fresh % n
    order = np.argsort(members_row, kind="stable")
    members_row, members = members_row[order], members[order]
    counts = np.bincount(members_row, minlength=len(sites))
    width = counts.max()
    col = np.arange(len(members)) - np.repeat(np.cumsum(counts) - counts, counts)
    padded = np.zeros((len(sites), width), dtype=np.intp)
    mask = np.zeros((len(sites), width), dtype=bool)
    padded[members_row, col] = members
    mask[members_row, col] = True
    return padded, mask


# --------------------------------------------------------------------------- estimators


def estimate_lsq(
    triangulation: Triangulation, z: np.ndarray, min_sites: int = LSQ_MIN_SITES, min_rcond: float = LSQ_MIN_RCOND,
    max_depth: int = LSQ_MAX_DEPTH, chunk: int = LSQ_CHUNK,
) -> tuple[np.ndarray, np.ndarray]:
    """The paper's unweighted quadratic least-squares fit (Eq. 1–5) over each site's nearest
    Delaunay neighbours (the module docstring says how they are chosen)."""
    points = triangulation.unit_points
    n = len(points)
    gradients = np.zeros((n, 2))
    hessians = np.zeros((n, 3))
    # the quadratic fits judged uncertain (gradient, its covariance, residual degrees of freedom;
    # 0 for none): what they do determine confirms the fallback plane's slope (_confirmed)
    quadratic = (np.zeros((n, 2)), np.zeros((n, 2, 2)), np.zeros(n, dtype=np.intp))
    pending = np.arange(n)
    for depth in range(LSQ_FIRST_DEPTH, max_depth + 1):
        if n < 6:  # fewer sites than a quadric's coefficients: the plane below
            break
        last = depth == max_depth
        still = []
        for start in range(0, len(pending), chunk):
            sites = pending[start : start + chunk]
            done, g, h, (cov, dof) = _nearest_first_fits(triangulation, points, z, sites, depth, min_sites, min_rcond, last)
            gradients[sites[done]] = g[done]
            hessians[sites[done]] = h[done]
            judged = sites[dof > 0]
            quadratic[0][judged], quadratic[1][judged], quadratic[2][judged] = g[dof > 0], cov[dof > 0], dof[dof > 0]
            still.append(sites[~done])
        pending = np.concatenate(still) if still else pending[:0]
        if not len(pending):
            break
    if len(pending):  # no well-posed quadratic within max_depth rings (or < 6 sites): a plane through the nearest sites
        # its slope confirmed (_confirmed) by the quadratic with more residual degrees of freedom:
        # the site's own, or the one over its RENKA_NEIGHBOURS nearest, as renka's plane is
        wide = _nearest_quadratic(points, z, pending, RENKA_NEIGHBOURS)
        better = wide[2] > quadratic[2][pending]
        at = pending[better]
        quadratic[0][at], quadratic[1][at], quadratic[2][at] = wide[0][better], wide[1][better], wide[2][better]
        g, _ = estimate_weighted(triangulation, z, k=6, degree=1, quadratic=quadratic)
        gradients[pending] = g[pending]
    return gradients, hessians


def _nearest_quadratic(points: np.ndarray, z: np.ndarray, sites: np.ndarray, k: int) -> tuple[np.ndarray, ...]:
    """The unweighted quadratic fit through each of ``sites`` over its ``k`` nearest sites
    (:func:`_quadratic_check`; sites tied with the (k+1)-th nearest left out, so the choice does
    not depend on which of equal distances rounding makes smaller): its gradient (s, 2) and
    the gradient's covariance (s, 2, 2) in unit coordinates, and its residual degrees of
    freedom (s,), 0 where it is not well posed.

    It confirms lsq's fallback plane (:func:`estimate_lsq`), whose own neighbourhood (six
    sites) leaves no residual to judge a quadratic by, where the site's own quadratic has
    fewer degrees of freedom: on strips of aspect 1e2 of 20-21 sites an end site's quadratic
    over 10 sites (4 degrees of freedom) put its slope across 6-7 standard errors from 0,
    short of Student's t at ``CONFIRM_LEVEL`` (8.6), and it was cut to 0 where it is 10-16;
    over the 13 nearest (8 degrees of freedom, t 5.0) it stands 11-16 errors from 0."""
    n = len(points)
    others = min(k, n - 1)
    extra = int(others < n - 1)  # a (k+1)-th nearest sets the radius; else all sites are taken
    distance, index = cKDTree(points).query(points[sites], k=others + 1 + extra)
    distance = distance.reshape(len(sites), -1)[:, 1:]  # the site itself first
    index = index.reshape(len(sites), -1)[:, 1:]
    radius = distance[:, others] if extra else distance[:, -1] * 1.1
    radius = np.where(radius > 0, radius, 1.0)
    distance, index = distance[:, :others], index[:, :others]
    xi = (points[index, 0] - points[sites, 0][:, None]) / radius[:, None]
    eta = (points[index, 1] - points[sites, 1][:, None]) / radius[:, None]
    gradient, covariance, freedom = _quadratic_check(xi, eta, z[index] - z[sites][:, None],
                                                     distance < radius[:, None] * (1 - TIE_TOLERANCE))
    return gradient / radius[:, None], covariance / (radius * radius)[:, None, None], freedom


def _nearest_first_fits(triangulation, points, z, sites, depth, min_sites, min_rcond, last):
    """:func:`estimate_lsq` for ``sites`` with the candidates of ``depth`` rings: the fit over
    the nearest ``m`` candidates, ``m`` growing from ``min_sites`` until its invariant
    reciprocal condition reaches ``min_rcond``. At the ``last`` depth a site without such a fit
    takes the best conditioned of those ≥ ``WEAK_RCOND[2]``. Returns (done mask, gradients,
    Hessians) for ``sites``, and for those whose whitened fit is judged uncertain its gradient's
    covariance (s, 2, 2) and residual degrees of freedom (s,) (0 for the others)."""
    index, mask = ring_neighbourhoods(triangulation, sites, depth)
    dx = points[index, 0] - points[sites, 0][:, None]
    dy = points[index, 1] - points[sites, 1][:, None]
    distance = np.where(mask, np.hypot(dx, dy), np.inf)
    order = np.argsort(distance, axis=1, kind="stable")  # the site itself (distance 0) first
    index = np.take_along_axis(index, order, axis=1)
    distance = np.take_along_axis(distance, order, axis=1)
    count = mask.sum(axis=1)
    # a neighbourhood of m sites may end only between two distinct distances: sites tied with
    # the m-th (to TIE_TOLERANCE) are all in or all out, so the choice depends on the geometry,
    # not on which of equal distances rounding makes smaller (a rotation would change it)
    width = index.shape[1]
    columns = np.arange(width + 1)
    ends = np.zeros((len(sites), width + 1), dtype=bool)
    ends[:, 1:width] = distance[:, 1:] > distance[:, :-1] * (1 + TIE_TOLERANCE)
    ends[np.arange(len(sites)), count] = True  # all the candidates
    ends &= (columns >= min_sites) & (columns <= count[:, None])
    big = width + 1
    next_end = np.where(ends, columns, big)
    next_end = np.minimum.accumulate(next_end[:, ::-1], axis=1)[:, ::-1]  # smallest allowed size ≥ column
    next_end = np.column_stack([next_end, np.full(len(sites), big)])  # past every candidate: none
    done = np.zeros(len(sites), dtype=bool)
    chosen = np.zeros(len(sites), dtype=np.intp)  # the size each done site takes
    best_rcond = np.zeros(len(sites))
    size = next_end[:, min(min_sites, width)] if min_sites <= width else np.full(len(sites), big)
    active = np.flatnonzero(size < big)
    while len(active):  # the conditions only; each site is solved once, at its size, below
        m = size[active]
        wide = int(m.max())
        rows = np.arange(wide)[None, :] < m[:, None]
        rcond = _fit_rcond(points, sites[active], index[active, :wide], rows)
        if last:  # keep the best conditioned fit seen
            better = (rcond > best_rcond[active]) & (rcond > 0)
            weak = np.flatnonzero(better & (rcond < WEAK_RCOND[2]))
            if len(weak):  # small, but perhaps only anisotropic: judged whitened
                pick = active[weak]
                dx = np.where(rows[weak], points[index[pick, :wide], 0] - points[sites[pick], 0][:, None], 0.0)
                dy = np.where(rows[weak], points[index[pick, :wide], 1] - points[sites[pick], 1][:, None], 0.0)
                # solved whitened, with residuals enough to judge its slope (_whitened_paper_fit)
                # ... and not on a line to rounding, which whitening would stretch into a shape
                # (the nearest six of a transect's site at 5.2e6: slopes of 6e3 where the data's are 3)
                better[weak] = (whitened_rcond(dx, dy, rows[weak].astype(float), 2, constant=True) >= WEAK_RCOND[2]) \
                    & (m[weak] >= 6 + WHITENED_MIN_FREEDOM) \
                    & (_width_across(dx, dy, rows[weak].astype(float)) > FLAT_ULPS * site_rounding(triangulation, sites[pick]))
            keep = active[better]
            chosen[keep], best_rcond[keep] = m[better], rcond[better]
            done[keep] = True
        accepted = rcond >= min_rcond
        chosen[active[accepted]], best_rcond[active[accepted]] = m[accepted], rcond[accepted]
        done[active[accepted]] = True
        active = active[~accepted]
        size[active] = next_end[active, size[active] + 1]
        active = active[size[active] < big]
    gradients = np.zeros((len(sites), 2))
    hessians = np.zeros((len(sites), 3))
    fit = np.flatnonzero(done & (best_rcond >= WEAK_RCOND[2]))
    if len(fit):
        m = chosen[fit]
        rows = np.arange(int(m.max()))[None, :] < m[:, None]
        gradients[fit], hessians[fit] = _paper_fit(points, z, sites[fit], index[fit, : rows.shape[1]], rows)
    covariance = np.zeros((len(sites), 2, 2))
    freedom = np.zeros(len(sites), dtype=np.intp)
    weak = np.flatnonzero(done & (best_rcond < WEAK_RCOND[2]))
    if len(weak):  # small only for its anisotropy (judged whitened above): solved whitened
        m = chosen[weak]
        rows = np.arange(int(m.max()))[None, :] < m[:, None]
        g, h, uncertain, cov = _whitened_paper_fit(points, z, sites[weak], index[weak, : rows.shape[1]], rows)
        gradients[weak], hessians[weak] = g, h
        done[weak[uncertain]] = False  # the data leave its slope undetermined: a plane (estimate_lsq)
        covariance[weak[uncertain]], freedom[weak[uncertain]] = cov[uncertain], m[uncertain] - 6
    return done, gradients, hessians, (covariance, freedom)


def _local_design(points, sites, index, rows):
    """Eq. 2's columns over ``index`` (s, m) in the sites' local coordinates, scaled by the
    farthest of ``rows``: the design (s, m, 6) and that radius (s,)."""
    dx = points[index, 0] - points[sites, 0][:, None]
    dy = points[index, 1] - points[sites, 1][:, None]
    h = np.sqrt(np.where(rows, dx * dx + dy * dy, 0.0).max(axis=1))
    h = np.where(h > 0, h, 1.0)
    return _paper_columns(dx / h[:, None], dy / h[:, None]), h


def _fit_rcond(points, sites, index, rows):
    """The invariant reciprocal condition (s,) of the fit over ``index`` where ``rows``."""
    design, _ = _local_design(points, sites, index, rows)
    return _invariant_rcond(design, rows)


def _paper_fit(points, z, sites, index, rows):
    """The unweighted fit of Eq. 2 over ``index`` (s, m) where ``rows``: gradients (s, 2) and
    Hessians (s, 3) at the sites."""
    design, h = _local_design(points, sites, index, rows)
    coef, _ = solve_stacked(design, z[index], rows.astype(float))
    a, b, c, d, e = coef[:, 0], coef[:, 1], coef[:, 2], coef[:, 3], coef[:, 4]
    gradients = np.stack([d / h, e / h], axis=1)
    hessians = np.stack([2 * a, b, 2 * c], axis=1) / (h * h)[:, None]
    return gradients, hessians


def _whitened_paper_fit(points, z, sites, index, rows):
    """:func:`_paper_fit` solved in whitened coordinates (:func:`_whitened_fit`), for
    neighbourhoods too thin for the local ones: gradients (s, 2), Hessians (s, 3), whether
    the data leave the gradient uncertain (s,), judged as the weighted fits' are, against the
    neighbourhood's slope scale max |Δz| / (d / h), and the gradients' covariance (s, 2, 2)."""
    dx = np.where(rows, points[index, 0] - points[sites, 0][:, None], 0.0)
    dy = np.where(rows, points[index, 1] - points[sites, 1][:, None], 0.0)
    h = np.sqrt((dx * dx + dy * dy).max(axis=1))
    h = np.where(h > 0, h, 1.0)
    xi, eta = dx / h[:, None], dy / h[:, None]
    weights = rows.astype(float)
    dz = np.where(rows, z[index] - z[sites][:, None], 0.0)
    scale = _slope_scale(dz, np.maximum(np.hypot(xi, eta), np.finfo(float).tiny), weights)
    root, px, py = whitening(xi, eta, weights)
    coef, uncertain, cov = _whitened_fit(root, px, py, np.where(rows, z[index], 0.0), weights, 2, scale, constant=True,
                                         covariance=True)
    uncertain |= rows.sum(axis=1) - 6 < WHITENED_MIN_FREEDOM  # too few residuals to tell a slope from its error
    hessians = np.stack([2 * coef[:, 2], coef[:, 3], 2 * coef[:, 4]], axis=1) / (h * h)[:, None]
    return coef[:, :2] / h[:, None], hessians, uncertain, cov / (h * h)[:, None, None]


def _invariant_rcond(design: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """σ_min / σ_max of each fit's design (s, m, 6), padding rows zeroed, with the ξη column
    scaled by √2: a rotation of (ξ, η) acts orthogonally on (ξ², √2 ξη, η²) and on (ξ, η), so
    these singular values, unlike QR's diagonal ratio, do not change under a rotation (nor under
    a translation or scaling, since ξ, η are relative to the site and to ``h``). The decision to
    grow a ring then depends on the geometry, not on the orientation of the axes."""
    scaled = design * mask[..., None]
    scaled[..., 1] *= np.sqrt(2.0)
    singular = np.linalg.svd(scaled, compute_uv=False)
    top = singular[:, 0]
    return np.where(top > 0, singular[:, -1] / np.where(top > 0, top, 1.0), 0.0)


def _paper_columns(xi: np.ndarray, eta: np.ndarray) -> np.ndarray:
    """Columns of the paper's Eq. 2 in its order: ξ², ξη, η², ξ, η, 1."""
    return np.stack([xi * xi, xi * eta, eta * eta, xi, eta, np.ones_like(xi)], axis=-1)


def estimate_weighted(
    triangulation: Triangulation, z: np.ndarray, k: int, degree: int, chunk: int = 4096,
    quadratic: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Renka's inverse-distance-weighted polynomial through each site over its k nearest.

    ``degree`` 2 is QSHEP2D's quadratic, 3 CSHEP2D's cubic; rank-deficient sites drop a degree.
    Sites are processed in chunks so the (chunk, k, unknowns) design matrices stay in cache.
    ``quadratic``: each site's own quadratic fit (gradient (n, 2) in unit coordinates, its
    covariance (n, 2, 2), residual degrees of freedom (n,), 0 for none; lsq's) to confirm a
    plane's slope by (:func:`_confirmed`) instead of the unweighted one over the k nearest.
    """
    points = triangulation.unit_points
    n = len(points)
    gradients = np.zeros((n, 2))
    hessians = np.zeros((n, 3))
    rounding = site_rounding(triangulation)
    for sites, index, distance, radius in nearest_neighbourhoods(points, k, chunk):
        g, h = _weighted_fit(points, z, sites, index, distance, radius, degree, quadratic, rounding=rounding[sites])
        gradients[sites] = g
        hessians[sites] = h
    return gradients, hessians


def _weighted_fit(points, z, sites, index, distance, radius, degree, quadratic=None, rounding=None):
    """One chunk of :func:`estimate_weighted`; ``rounding`` (s,) is the rounding of the sites'
    coordinates in unit coordinates (:func:`engine.triangulation.site_rounding`)."""
    xi = (points[index, 0] - points[sites, 0][:, None]) / radius[:, None]
    eta = (points[index, 1] - points[sites, 1][:, None]) / radius[:, None]
    rel = np.maximum(distance / radius[:, None], WEIGHT_FLOOR)
    weights = ((1.0 - rel) / rel) ** 2
    dz = z[index] - z[sites][:, None]
    gradients = np.zeros((len(sites), 2))
    hessians = np.zeros((len(sites), 3))
    # Neighbours all within the coordinates' rounding of a line through the site (FLAT_ULPS of it,
    # the triangulation's own "on a line") say nothing across it: their offsets across are
    # rounding. Every fit over them, however well its misfit or its whitened condition looks,
    # reads a slope across from that rounding where z is nearly linear along the line (six
    # neighbours of a transect's site turned by 136°: a slope across of 4e13 from offsets of
    # 1e-16, a grid node 1.3e12 with the data within 0.86; at an offset of 5.2e6, 2e4 where the
    # data's slopes are 3). They take the plane along the line alone.
    flat = np.zeros(len(sites), dtype=bool) if rounding is None else \
        _width_across(xi, eta, weights) * radius <= FLAT_ULPS * rounding
    pending = np.arange(len(sites))
    for deg in range(degree, 0, -1):
        unknowns = 2 if deg == 1 else (5 if deg == 2 else 9)
        # the cubic needs a residual: through exactly 10 sites it is an interpolant whose misfit
        # (SPREAD_LIMIT) says nothing, and it swings (10 sites 0.3 off a plane: errors up to 80,
        # scipy's CT 0.8); the quadratic through 6 keeps quadratic precision (FewSitesWarning)
        if index.shape[1] < unknowns + (deg == 3) or not len(pending):
            continue
        design = monomials(xi[pending], eta[pending], deg, constant=False)
        coef, rcond, spread = solve_stacked(design, dz[pending], weights[pending], spread=2)
        scale = _slope_scale(dz[pending], rel[pending], weights[pending])
        uncertain = np.hypot(spread[:, 0], spread[:, 1]) > SPREAD_LIMIT * scale
        ok = rcond >= WEAK_RCOND[deg] if deg > 1 else np.ones(len(pending), dtype=bool)
        if deg > 1:  # small, but perhaps only anisotropic: judged, and solved, whitened
            weak = np.flatnonzero(~ok)
            if len(weak):
                at = pending[weak]
                root, px, py = whitening(xi[at], eta[at], weights[at])
                ok[weak] = _design_rcond(px, py, weights[at], deg, constant=False) >= WEAK_RCOND[deg]
                refit = np.flatnonzero(ok[weak])
                if len(refit):
                    sub = weak[refit]
                    coef[sub, :5], uncertain[sub] = _whitened_fit(root[refit], px[refit], py[refit], dz[pending[sub]],
                                                                  weights[pending[sub]], deg, scale[sub])
            ok &= ~uncertain & ~flat[pending]
        thin = np.zeros(len(pending), dtype=bool)  # planes solved whitened, with a slope across a strip
        if deg == 1 and np.any(rcond < PLANE_RCOND):  # neighbours (nearly) on a line, or across a thin strip
            weak = np.flatnonzero(rcond < PLANE_RCOND)
            coef[weak] = _minimum_norm_plane(design[weak], dz[pending][weak], weights[pending][weak])
            # A strip in other units (x over 1e5, y over 1e-5) is thinner than PLANE_RCOND in every
            # neighbourhood, yet its sites scatter across it, so whitened the plane is well posed
            # and its slope across is known: where its error says so (_whitened_fit), it is kept.
            # The minimum-norm plane set it to 0: lsq's fallback at a strip's end (aspect 1e9) was
            # 3 off in the slope along of 3, 1 off in the slope across of 1, and the surface 0.2
            # off where scipy's is 0.02. Sites a rounding error off a line have no such slope
            # (``flat``, below): there it stays 0
            at = pending[weak]
            root, px, py = whitening(xi[at], eta[at], weights[at])
            plane, unsure = _whitened_fit(root, px, py, dz[at], weights[at], 1, scale[weak])
            known = ~unsure & (_live_rows(weights[at]) > 3) & ~flat[at]
            coef[weak[known]] = plane[known, :2]
            thin[weak[known]] = True
        if deg == 1:  # neighbours along a curve: the slope across it is what they leave uncertain
            curve = np.flatnonzero(uncertain & (rcond >= PLANE_RCOND) & ~thin)
            if len(curve):
                at = pending[curve]
                confirmed = _confirmed(design[curve], dz[at], weights[at],
                                       *_site_quadratic(sites[at], xi[at], eta[at], dz[at], distance[at], radius[at], quadratic))
                coef[curve] = _supported_plane(design[curve], dz[at], weights[at], scale[curve], confirmed)
            # the slope scale measures slopes along a strip, not across it: a whitened plane's is its own
            steep = np.flatnonzero((np.hypot(coef[:, 0], coef[:, 1]) > STEEP_PLANE * scale) & ~thin)
            if len(steep):  # ... or the curvature along it, taken for a slope across it
                at = pending[steep]
                confirmed = _confirmed(design[steep], dz[at], weights[at],
                                       *_site_quadratic(sites[at], xi[at], eta[at], dz[at], distance[at], radius[at], quadratic))
                coef[steep] = _strong_direction_plane(design[steep], dz[at], weights[at], confirmed)
        if deg == 1 and np.any(flat[pending]):  # on a line to rounding: its slope along it only
            along = np.flatnonzero(flat[pending])
            at = pending[along]
            coef[along] = _strong_direction_plane(design[along], dz[at], weights[at])
        g, hs = derivatives_from_coefficients(coef[ok], radius[pending][ok], deg, constant=False)
        gradients[pending[ok]] = g
        hessians[pending[ok]] = hs
        pending = pending[~ok]
    return gradients, hessians


def _supported_plane(design: np.ndarray, dz: np.ndarray, weights: np.ndarray, scale: np.ndarray,
                     confirmed: np.ndarray | None = None) -> np.ndarray:
    """The weighted plane fit's slope (s, 2) along the directions the neighbours determine.

    In the singular basis of the weighted design, the slope's component along singular
    direction i is ``(uᵢ·b)/σᵢ`` with standard error ``σ̂/σᵢ``; a component whose error exceeds
    ``SPREAD_LIMIT`` of the slope scale is set to 0, as :func:`_minimum_norm_plane` does for
    collinear neighbours. Neighbours along a curve (a parabola-shaped or thin elliptical track,
    once the quadratic fits are refused there) gave a plane whose slope across the track was
    the along-track curvature over the track's sag: 8–10 where the data's slopes are at most
    3.6 (errors now 3.2, the data's size). Planes that fit, of any conditioning, are unchanged
    (σ̂ = 0)."""
    root = np.sqrt(weights)
    a, b = design * root[..., None], dz * root
    u, singular, vt = np.linalg.svd(a, full_matrices=False)
    along = np.einsum("smk,sm->sk", u, b)
    residual = b - np.einsum("smk,sk->sm", u, along)
    live = _live_rows(weights)
    sigma = np.sqrt(np.einsum("sm,sm->s", residual, residual) / np.maximum(live - 2, 1))
    tiny = np.finfo(float).tiny
    supported = sigma[:, None] <= SPREAD_LIMIT * scale[:, None] * singular
    cut = 0.0 if confirmed is None else np.where(np.isnan(confirmed), 0.0, confirmed)  # _confirmed's, or 0
    component = np.where(supported, along / np.maximum(singular, tiny), cut)
    return np.einsum("skj,sk->sj", vt, component)


def _strong_direction_plane(design: np.ndarray, dz: np.ndarray, weights: np.ndarray,
                            confirmed: np.ndarray | None = None) -> np.ndarray:
    """The weighted plane fit's slope (s, 2) along its best-determined direction only (the first
    singular direction of the weighted design), the other component 0: for a plane steeper than
    ``STEEP_PLANE`` × the neighbourhood's slope scale (:func:`_weighted_fit`).

    Neighbours along a gently curved track (a hyperbola's flat arms, a road's long bend) lie on
    a conic, so the quadratic fits are refused, and a plane through them fits the along-track
    curvature of z, z_ss s²/2, by a slope across the track times the track's sag, κ s²/2: a slope
    z_ss / κ across the track, with no misfit to show it. Sites on y = 1/x got slopes 34-115
    times the steepest difference the data show (values between the arms 10 times scipy's
    errors). The data cannot tell such a slope from along-track curvature (z = x + 10 y on a
    nearly straight arc is the same sites' other reading), so the undetermined part is 0, as
    for collinear neighbours (:func:`_minimum_norm_plane`)."""
    root = np.sqrt(weights)
    u, singular, vt = np.linalg.svd(design * root[..., None], full_matrices=False)
    along = np.einsum("sm,sm->s", u[:, :, 0], dz * root)
    strong = along / np.maximum(singular[:, 0], np.finfo(float).tiny)
    plane = vt[:, 0, :] * strong[:, None]
    if confirmed is not None:  # the other direction as the site's quadratic fit confirms it (_confirmed), or 0
        plane += vt[:, 1, :] * np.where(np.isnan(confirmed[:, 1]), 0.0, confirmed[:, 1])[:, None]
    return plane


def _site_quadratic(sites, xi, eta, dz, distance, radius, quadratic):
    """The quadratic fit that confirms a plane's slope at ``sites`` (:func:`_confirmed`), in
    units of the plane's weight radius: lsq's own (``quadratic``, over its own neighbourhood)
    where it has one, else the unweighted fit over the sites the plane weighs
    (:func:`_quadratic_check`; those tied with the radius weigh 0 and are left out)."""
    gradient, covariance, freedom = _quadratic_check(xi, eta, dz, distance < radius[:, None] * (1 - TIE_TOLERANCE))
    if quadratic is not None:
        own = quadratic[2][sites] > 0
        at, r = sites[own], radius[own]
        gradient[own], covariance[own] = quadratic[0][at] * r[:, None], quadratic[1][at] * (r * r)[:, None, None]
        freedom[own] = quadratic[2][at]
    return gradient, covariance, freedom


def _quadratic_check(xi: np.ndarray, eta: np.ndarray, dz: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, ...]:
    """The unweighted quadratic fit through the site over ``rows`` (s, m) of ``xi, eta, dz``,
    solved whitened: its gradient (s, 2), the gradient's covariance (s, 2, 2) and its residual
    degrees of freedom (s,), 0 where the fit is not well posed (whitened rcond below
    ``WEAK_RCOND[2]``: the sites are near a conic, where curvature along it and a slope across
    it are one). Unweighted, because its misfit is to measure the gradient's error: Renka's
    weights leave 2.5-4 effective sites of 13 (Kish's (Σw)² / Σw²), and a weighted quadratic's
    slope across sites 1e-7 off a line, which the data do not determine, came out up to 7.9
    of its standard errors from 0 (unweighted at most 4.2, as Student's t with 8 to 12
    degrees of freedom has it)."""
    if rows.shape[1] <= 5:  # no residual to judge it by (fewer than 6 other sites)
        return np.zeros((len(rows), 2)), np.zeros((len(rows), 2, 2)), np.zeros(len(rows), dtype=np.intp)
    weights = rows.astype(float)
    xi, eta, dz = np.where(rows, xi, 0.0), np.where(rows, eta, 0.0), np.where(rows, dz, 0.0)
    root, px, py = whitening(xi, eta, weights)
    posed = _design_rcond(px, py, weights, 2, constant=False) >= WEAK_RCOND[2]
    coef, _, cov = solve_stacked(monomials(px, py, 2, constant=False), dz, weights, spread=2, covariance=True)
    gradient = np.einsum("sij,sj->si", root, coef[:, :2])
    covariance = np.einsum("sij,sjk,slk->sil", root, cov, root)
    return gradient, covariance, np.where(posed, np.maximum(rows.sum(axis=1) - 5, 0), 0)


def _confirmed(design: np.ndarray, dz: np.ndarray, weights: np.ndarray, gradient: np.ndarray,
               covariance: np.ndarray, freedom: np.ndarray) -> np.ndarray:
    """The slopes (s, 2) along the singular directions of the weighted plane fit (``design``
    (s, m, 2), ``dz``, ``weights``) that a quadratic fit of the site (``gradient`` (s, 2), its
    ``covariance`` (s, 2, 2), residual degrees of freedom ``freedom`` (s,), 0 for none, in the
    plane's units) confirms in place of the repairs' 0, NaN where it does not
    (:func:`_confirms`).

    The plane repairs set to 0 a slope the data leave undetermined, judged by the plane's own
    misfit against the slope scale, max |Δz| / (d / R). Across a strip that scale measures slopes
    along it (20 sites on a strip of aspect 1e2: slopes across of 40 in units of R, known to
    10-20 %, against a scale of 1.2), so they were cut: 0.18 off where scipy is 0.019. The plane's
    own misfit cannot say whether such a slope is real: along a curved track the curvature of z
    along it fits as a slope across with no misfit at all. A quadratic can: it takes the
    curvature itself, and where the sites lie near a conic (a track) it is not well posed.
    The plane's slope is taken only as far as the quadratic accepts it: a plane that took
    curvature for slope is brought to the quadratic's bound (renka's slope across of 4.3 where
    the quadratic of sites 1e-3 off a parabola says 1.79 ± 0.015)."""
    root = np.sqrt(weights)
    u, singular, vt = np.linalg.svd(design * root[..., None], full_matrices=False)
    plane = np.einsum("smk,sm->sk", u, dz * root) / np.maximum(singular, np.finfo(float).tiny)
    return _confirms(plane, vt, singular, np.sqrt(np.einsum("sm,sm->s", dz * root, dz * root)), gradient, covariance, freedom)


def _confirms(components: np.ndarray, directions: np.ndarray, reach: np.ndarray, variation: np.ndarray,
              gradient: np.ndarray, covariance: np.ndarray, freedom: np.ndarray) -> np.ndarray:
    """The slopes (s, 2) along the unit ``directions`` (rows of (s, 2, 2)) that a quadratic fit's
    ``gradient``, ``covariance`` and residual degrees of ``freedom`` (0: no fit) confirm in
    place of 0, NaN where they do not: where its slope along the direction is more than
    Student's t at ``CONFIRM_LEVEL`` times its standard error (the bound) from 0, the value
    nearest to ``components`` (s, 2) within the bound of it, if that accounts for
    ``SIGNIFICANT`` of the data's ``variation`` (s,), the norm of the neighbours' differences,
    ``reach`` (s, 2) being the norm of their offsets along each direction. The last keeps a
    slope that makes no difference to the data at 0: across sites
    3.6e-7 off a line (z a function along it) the quadratic put one 7.1 standard errors from 0
    (Student's t, here only approximately its law, gives 8 degrees of freedom 1e-4 of that),
    which over the line's width is 2e-4 of the data's differences, and slopes of 170 where the
    data's are below 3."""
    slope = np.einsum("skj,sj->sk", directions, gradient)
    error = np.sqrt(np.maximum(np.einsum("ski,sij,skj->sk", directions, covariance, directions), 0.0))
    # Student's t quantile from scipy.special: scipy.stats costs ~0.5 s of start-up
    bound = stdtrit(np.maximum(freedom, 1), 1 - CONFIRM_LEVEL / 2)[:, None] * error
    value = np.clip(components, slope - bound, slope + bound)
    confirmed = (freedom > 0)[:, None] & (np.abs(slope) > bound) & (np.abs(value) * reach >= SIGNIFICANT * variation[:, None])
    return np.where(confirmed, value, np.nan)


def _slope_scale(dz: np.ndarray, rel: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """max_j |dz_j| / rel_j over the rows of weight > 0 (s,): the neighbourhood's own slope scale
    in the fit's units (z per weight radius R), which a gradient's standard error is measured
    against (``SPREAD_LIMIT``). ``rel`` is the floored distance ratio d_j / R (> 0); rows count as
    :func:`engine.lstsq.solve_stacked` counts them (``LIVE_WEIGHT``)."""
    live = _live(weights)  # a tie at R has a weight of rounding size
    return np.max(np.where(live, np.abs(dz) / rel, 0.0), axis=1)


#: whitening takes a neighbourhood's second moments no thinner than this ratio (its width no
#: smaller than 1e-12 of its length, the threshold at which ``engine.validation`` calls a whole
#: set collinear): a thinner one is (nearly) collinear to rounding, and left thin its whitened
#: design is rank deficient instead of having coordinates of 1e150 whose cubes overflow
WHITEN_FLOOR = 1e-24


def whitening(dx: np.ndarray, dy: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(root, px, py)``: the map ``root = M^-1/2`` (s, 2, 2) with ``M`` the weighted second
    moments of the offsets ``dx, dy`` (s, m) (``weights`` 0 for padding), and the whitened
    offsets ``(px, py) = root (dx, dy)``, in which the neighbourhood has no preferred direction
    or scale (``WHITEN_FLOOR`` bounds the ratio of the moments)."""
    w = weights / np.maximum(weights.sum(axis=1, keepdims=True), np.finfo(float).tiny)
    moments = np.empty(dx.shape[:1] + (2, 2))
    moments[:, 0, 0] = np.einsum("sm,sm,sm->s", w, dx, dx)
    moments[:, 0, 1] = moments[:, 1, 0] = np.einsum("sm,sm,sm->s", w, dx, dy)
    moments[:, 1, 1] = np.einsum("sm,sm,sm->s", w, dy, dy)
    values, vectors = np.linalg.eigh(moments)
    top = values[:, -1:]
    # no weight on any neighbour (all tied with the weight radius: the centre of a ring) has no
    # moments: left unwhitened, its design is zero and its rcond 0
    top = np.where(top > 0, top, 1.0)
    values = np.maximum(values, np.maximum(WHITEN_FLOOR * top, np.finfo(float).tiny))
    root = np.einsum("sij,sj,skj->sik", vectors, 1.0 / np.sqrt(values), vectors)  # M^-1/2
    px = root[:, 0, 0, None] * dx + root[:, 0, 1, None] * dy
    py = root[:, 1, 0, None] * dx + root[:, 1, 1, None] * dy
    return root, px, py


def whitened_rcond(dx: np.ndarray, dy: np.ndarray, weights: np.ndarray, degree: int, constant: bool) -> np.ndarray:
    """σ_min / σ_max (s,) of weighted polynomial fits in whitened local coordinates.

    ``dx, dy`` (s, m) are the neighbours' offsets from their site, ``weights`` (s, m) the rows'
    weights (0 for padding). The offsets are mapped by ``M^-1/2``, with ``M`` the weighted
    second-moment matrix of the offsets (:func:`whitening`), so the neighbourhood has no
    preferred direction or scale; the monomial columns are scaled so that a rotation acts
    orthogonally on each degree (ξη by √2; ξ²η, ξη² by √3). What remains small is a true
    near-dependency of the columns, such as the conic through sites on a circle, not the
    anisotropy of a strip.
    """
    return _design_rcond(*whitening(dx, dy, weights)[1:], weights, degree, constant)


def _design_rcond(px: np.ndarray, py: np.ndarray, weights: np.ndarray, degree: int, constant: bool) -> np.ndarray:
    """σ_min / σ_max (s,) of the weighted monomial design at ``px, py`` (s, m), its columns
    scaled as :func:`whitened_rcond` says."""
    design = monomials(px, py, degree, constant)
    first = 1 if constant else 0
    if degree >= 2:
        design[..., first + 3] *= np.sqrt(2.0)
    if degree >= 3:
        design[..., first + 6] *= np.sqrt(3.0)
        design[..., first + 7] *= np.sqrt(3.0)
    design *= np.sqrt(weights)[..., None]
    singular = np.linalg.svd(design, compute_uv=False)
    top = singular[:, 0]
    return np.where(top > 0, singular[:, -1] / np.where(top > 0, top, 1.0), 0.0)


def _whitened_fit(root: np.ndarray, px: np.ndarray, py: np.ndarray, dz: np.ndarray, weights: np.ndarray,
                  degree: int, scale: np.ndarray, constant: bool = False, covariance: bool = False) -> tuple[np.ndarray, ...]:
    """The weighted fit of ``dz`` by a polynomial of ``degree`` (with a ``constant`` term, or
    through the site) made in whitened
    coordinates (:func:`whitening`), given back in the local ones: coefficients (s, 5) of
    ``[ξ, η, ξ², ξη, η²]``, whether the data leave its gradient uncertain (s,), and with
    ``covariance`` the gradient's covariance (s, 2, 2).

    A polynomial of full degree in ``p = root d`` is one in ``d``, so in exact arithmetic this
    is the fit of :func:`_weighted_fit` itself, and so is the gradient's covariance (the
    gradient is a linear functional of the fit; it maps by ``root``): only the rounding
    differs. In the local coordinates of a neighbourhood thousands of times longer than wide the
    columns of the thin direction (η³, of width³) fall below rounding of the others, and QR's
    back substitution dropped them (x in 0..1e4 by y in 0..1e-4: every fit fell to a plane).

    The gradient is uncertain where its standard error exceeds ``SPREAD_LIMIT`` of the slope
    scale (``scale``, as for every fit) and a component along a principal direction of the
    neighbourhood is not ``SIGNIFICANT`` (its standard error above that fraction of its size).
    The slope scale, max |Δz| / distance, measures slopes along a strip, not across it: across
    a strip 1e4 times thinner than long the data's own slope is 1e4 times larger, and its error,
    1e-3 of it, was 8 times the scale. A slope across a nearly collinear neighbourhood that is
    no more than its error (the along-track part of z a polynomial does not fit, over the
    track's width: sites 1e-7 off a line got slopes of 4e4) is still uncertain, and so is one
    the data leave to chance: weighted, a quadratic's or cubic's error is judged by Student's t
    for its effective residual degrees of freedom (:func:`_effective_freedom`), not its rows
    less its unknowns, and a component that over the neighbours' reach makes less than
    ``SIGNIFICANT`` of their differences is not taken (sites 1.1e-8 off a line: slopes across
    of 5e4-5e5, 10-16 of their row-counted errors from 0, where the data's are below 8)."""
    first = 1 if constant else 0
    design = monomials(px, py, degree, constant)
    coef, _, cov = solve_stacked(design, dz, weights, spread=2 + first, covariance=True)
    coef, cov = coef[:, first:], cov[:, first:, first:]
    gradient = np.einsum("sij,sj->si", root, coef[:, :2])
    if degree >= 2:
        hw = np.stack([np.stack([2 * coef[:, 2], coef[:, 3]], axis=1), np.stack([coef[:, 3], 2 * coef[:, 4]], axis=1)], axis=1)
        h = np.einsum("sij,sjk,skl->sil", root, hw, root)  # root is symmetric
        local = np.column_stack([gradient, h[:, 0, 0] / 2, h[:, 0, 1], h[:, 1, 1] / 2])
    else:  # a plane: no second derivatives
        local = np.column_stack([gradient, np.zeros((len(gradient), 3))])
    gcov = np.einsum("sij,sjk,slk->sil", root, cov, root)
    total = np.sqrt(np.maximum(np.trace(gcov, axis1=1, axis2=2), 0.0))
    _, axes = np.linalg.eigh(root)  # the neighbourhood's principal directions (columns)
    along = np.einsum("sik,si->sk", axes, gradient)
    error = np.sqrt(np.maximum(np.einsum("sik,sij,sjk->sk", axes, gcov, axes), 0.0))
    # known to SIGNIFICANT of its size and, for a quadratic or cubic, beyond Student's t at
    # CONFIRM_LEVEL for the fit's effective residual degrees of freedom (_effective_freedom). A
    # plane through the site over Renka's weights has about one: a strip's true slope across
    # and a line's chance one stand 17-450 and 10-11 errors from 0, and at one degree of freedom
    # Student's t asks 636, so a plane is judged by what its slope does to the data (below)
    times = np.full(len(gradient), 1.0 / SIGNIFICANT)
    if degree >= 2:
        times = np.maximum(times, stdtrit(np.maximum(_effective_freedom(design, weights), np.finfo(float).tiny),
                                          1 - CONFIRM_LEVEL / 2))
    # ... and making a difference to the data, as _confirms asks of a confirmed slope: over the
    # neighbours' reach along the direction, SIGNIFICANT of the norm of their differences
    offsets = np.linalg.solve(root, np.stack([px, py], axis=1))  # (s, 2, m), back in local units
    reach = np.sqrt(np.einsum("sm,skm->sk", weights, np.einsum("sik,sim->skm", axes, offsets) ** 2))
    if constant:  # dz are the values: their differences from the weighted mean
        dz = dz - np.einsum("sm,sm->s", weights, dz)[:, None] / np.maximum(weights.sum(axis=1), np.finfo(float).tiny)[:, None]
    variation = np.sqrt(np.einsum("sm,sm,sm->s", weights, dz, dz))
    material = np.abs(along) * reach >= SIGNIFICANT * variation[:, None]
    supported = (error <= SPREAD_LIMIT * scale[:, None]) | ((error <= np.abs(along) / times[:, None]) & material)
    uncertain = (total > SPREAD_LIMIT * scale) & ~supported.all(axis=1)
    return (local, uncertain, gcov) if covariance else (local, uncertain)


def _effective_freedom(design: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """The effective residual degrees of freedom (s,) of weighted least-squares fits of
    ``design`` (s, m, k) with row ``weights`` (s, m) (rows counted as
    :func:`engine.lstsq.solve_stacked` counts them), for misfits of one size at every row: the
    weights localise a fit, they are not its rows' precisions.

    With ``P`` the projection on the columns of ``W^½ A``, the weighted residual is ``εᵀ Q ε``,
    ``Q = W^½ (I − P) W^½``, and Satterthwaite's approximation takes it for a multiple of χ²
    with ``ν = (tr Q)² / tr Q²`` degrees of freedom (the "equivalent number of parameters" of
    local regression, Cleveland & Devlin 1988). Unweighted, ``ν`` is rows − unknowns; Renka's
    weights leave 1.5-4 of 13-17 rows (Kish's (Σw)² / Σw² is 1.5-5 sites), and counted as
    rows − unknowns they made a slope across sites 1.1e-8 off a line, which the data do not
    determine, 11.8 of its standard errors from 0 ("known to 10 %")."""
    live = _live(weights)
    w = np.where(live, weights, 0.0)
    q, _ = np.linalg.qr(design * np.sqrt(w)[..., None])
    projection = np.einsum("sik,sjk->sij", q, q)
    leverage = np.einsum("sii->si", projection)
    trace = np.einsum("sm,sm->s", w, 1.0 - leverage)
    square = np.einsum("sm,sm->s", w * w, 1.0 - 2.0 * leverage) + np.einsum("si,sj,sij->s", w, w, projection * projection)
    tiny = np.finfo(float).tiny
    return np.where(square > tiny * np.maximum(trace * trace, tiny), trace * trace / np.maximum(square, tiny), 0.0)


def _width_across(xi: np.ndarray, eta: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """(s,) how far the live neighbours (``weights``, counted as :func:`_live_rows` counts them)
    reach from the line through their site that fits them best (the principal axis of their
    second moments about the site, each neighbour counted once: weighted, the nearest one's
    direction, known only to its rounding over its short distance, tilted the line by that much
    at the farthest), in the units of ``xi, eta``: the width a slope across is read from."""
    live = _live(weights)
    xi, eta = np.where(live, xi, 0.0), np.where(live, eta, 0.0)  # a padded row is at the site: no width
    a = np.einsum("sm,sm->s", xi, xi)
    b = np.einsum("sm,sm->s", xi, eta)
    c = np.einsum("sm,sm->s", eta, eta)
    # the principal axis of [[a, b], [b, c]] is at half the angle atan2(2b, a - c); across it is
    # the normal (in closed form: this runs on every chunk of every weighted fit, where eigh took
    # 0.19 s per 10⁵ sites, this 0.06)
    angle = 0.5 * np.arctan2(2.0 * b, a - c)
    return np.abs(eta * np.cos(angle)[:, None] - xi * np.sin(angle)[:, None]).max(axis=1)


def _live(weights: np.ndarray) -> np.ndarray:
    """Which rows carry data (s, m), as :func:`engine.lstsq.solve_stacked` counts them."""
    return weights > LIVE_WEIGHT * weights.max(axis=1, keepdims=True)


def _live_rows(weights: np.ndarray) -> np.ndarray:
    """Rows that carry data (s,), counted as :func:`engine.lstsq.solve_stacked` counts them."""
    return np.count_nonzero(_live(weights), axis=1)


def _minimum_norm_plane(design: np.ndarray, dz: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """The slope of the weighted plane fit along the neighbours' line only (s, 2): when they are
    (nearly) collinear the data say nothing about the slope across it, and the plain solve
    returns dz / (rounding), up to 1e8 times the data's slopes (1e308, i.e. inf, for z ≈ 1e300)
    on sites along a line. The pseudo-inverse at ``PLANE_RCOND`` sets the undetermined part to 0."""
    root = np.sqrt(weights)
    return np.einsum("skm,sm->sk", np.linalg.pinv(design * root[..., None], rcond=PLANE_RCOND), dz * root)


def estimate_polyharmonic(
    triangulation: Triangulation, z: np.ndarray, k: int = 30, power: int = 3, degree: int = 2, chunk: int = 2048
) -> tuple[np.ndarray, np.ndarray]:
    """Local polyharmonic-spline interpolant through each site and its nearest neighbours.

    At site i, with the ``k`` nearest sites (itself included) in local coordinates
    ``ξ_j = (p_j − p_i)/h`` (h the farthest distance), solve for the polyharmonic spline

        s(ξ) = Σ_j λ_j |ξ − ξ_j|^p + π(ξ),   s(ξ_j) = z_j,   Σ_j λ_j q(ξ_j) = 0 for q ∈ Π_d,

    with π a polynomial of degree d: the bordered system ``[[Φ, P], [Pᵀ, 0]]``
    (Φ_jl = |ξ_j − ξ_l|^p, P the monomials of degree ≤ d at the sites). ``r^p`` (p odd) is
    conditionally positive definite of order ⌈p/2⌉, so for d ≥ ⌈p/2⌉ − 1 the system is
    non-singular when the sites are unisolvent for Π_d (Wendland 2005, Thm. 8.21). With d = 2
    the spline reproduces quadratics exactly, so the estimator has the quadratic precision the
    patch schemes build on. Differentiating at the site (ξ = 0), with r_j = |ξ_j|:

        ∇s(0) = ∇π(0) − p Σ_j λ_j r_j^(p−2) ξ_j,
        ∇²s(0) = ∇²π(0) + Σ_j λ_j (p r_j^(p−2) I + p(p−2) r_j^(p−4) ξ_j ξ_jᵀ)

    (terms with r_j = 0 vanish), divided by h and h² for unit coordinates.

    Two cases where "the k nearest" or "Π_2" is not what the sites support:

    - *Ties.* Sites with the k-th nearest distance (to ``TIE_TOLERANCE`` of it) are all taken
      or all left out (all left out only if more than ``TIE_EXTRA`` are tied), so the
      neighbourhood is a function of the distances, not of which of equal distances rounding
      makes smaller. Unlike Renka's weights, which vanish at the radius, the spline weighs
      every neighbour alike, and an arbitrary pick among tied sites moved its gradients by
      1.7e-2 under a rotation of matplotlib's co-circular rings (3.2e-4 in the surface).
    - *Tail.* Sites not unisolvent for Π_2 (e.g. 5 of 7 on a line, or on one conic: the
      smallest singular value of ``P`` below ``RANK_RCOND`` of the largest) make the
      quadratic-tail system singular; those sites take a linear tail (still a valid order
      for ``r³``: non-singular on any three non-collinear sites), which keeps linear precision.
      Only sites whose neighbours are collinear fall back to a least-squares solve.

    A spline interpolant uses sparse data far better than a least-squares polynomial: it is
    the most accurate estimator here on 36–100 sites, at about 60 µs a site.
    """
    points = triangulation.unit_points
    n = len(points)
    k = min(k, n)
    want = min(k + TIE_EXTRA, n)
    tree = cKDTree(points)
    distance, index = tree.query(points, k=want, workers=-1)
    distance, index = np.asarray(distance).reshape(n, want), np.asarray(index).reshape(n, want)
    sizes = np.full(n, k)
    wide: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # size -> (sites, their neighbourhoods)
    if want > k:
        kth = distance[:, k - 1 : k]
        sizes = np.count_nonzero(distance <= kth * (1 + TIE_TOLERANCE), axis=1)
        saturated = np.flatnonzero(sizes == want)  # more ties than were queried
        if len(saturated):
            sizes[saturated], wide = _past_the_ties(tree, points, distance[saturated], kth[saturated, 0], saturated, k)
    gradients = np.empty((n, 2))
    hessians = np.empty((n, 3))
    for size in np.unique(sizes):
        group = np.flatnonzero(sizes == size)
        for start in range(0, len(group), chunk):
            sites = group[start : start + chunk]
            nb = index[sites, :size] if size <= want else wide[size][1][np.searchsorted(wide[size][0], sites)]
            g, hess = _spline_derivatives(points, z, sites, nb, power, degree)
            gradients[sites] = g
            hessians[sites] = hess
    return gradients, hessians


def _past_the_ties(tree, points, distance, kth, sites, k):
    """Neighbourhood sizes of ``sites`` whose ties at the k-th distance run past the queried
    neighbours, and the neighbourhoods wider than the query: ``(sizes, {size: (sites, nb)})``.

    All the tied sites are taken when they number at most ``TIE_WIDE`` × k (a site at the
    centre of a ring of sites ties with the whole ring); else they are all left out, if that
    leaves at least half of k; else (a ring of thousands) the k nearest as the tree ordered them.
    Leaving them all out regardless gave the centre of a ring a neighbourhood of itself alone,
    0/0 in its local coordinates and numpy's "SVD did not converge".
    """
    tied = np.asarray(tree.query_ball_point(points[sites], kth * (1 + TIE_TOLERANCE), return_length=True))
    inner = np.count_nonzero(distance < kth[:, None] * (1 - TIE_TOLERANCE), axis=1)
    sizes = np.where(inner >= max(k // 2, 1), inner, k)
    take_all = tied <= TIE_WIDE * k
    sizes[take_all] = tied[take_all]
    wide = {}
    for size in np.unique(tied[take_all]):
        group = sites[take_all & (tied == size)]
        _, nb = tree.query(points[group], k=int(size), workers=-1)
        wide[int(size)] = (group, np.asarray(nb).reshape(len(group), int(size)))
    return sizes, wide


#: relative band of distances that count as tied with the k-th nearest (unit coordinates carry
#: rounding of about 1e-10 of the extent at UTM offsets, far inside it)
TIE_TOLERANCE = 1e-7
#: extra neighbours queried to see past ties at the k-th (a square grid ties 4 or 8 at a time)
TIE_EXTRA = 16
#: a site whose ties at the k-th nearest run past ``TIE_EXTRA`` takes them all, up to this many
#: times k sites (:func:`_past_the_ties`)
TIE_WIDE = 4


def _spline_derivatives(points, z, sites, nb, power, degree):
    """:func:`estimate_polyharmonic` for one group of sites with neighbourhoods ``nb`` (c, k)."""
    k = nb.shape[1]
    d = points[nb] - points[sites][:, None, :]  # (c, k, 2)
    h = np.sqrt((d * d).sum(axis=2)).max(axis=1)
    xi = d / h[:, None, None]
    diff = xi[:, :, None, :] - xi[:, None, :, :]
    kernel = np.sqrt((diff * diff).sum(axis=3)) ** power
    gradients = np.empty((len(sites), 2))
    hessians = np.zeros((len(sites), 3))
    rows = np.arange(len(sites))
    if degree >= 2:
        poly = monomials(xi[..., 0], xi[..., 1], 2, constant=True)
        if k >= 6:
            singular = np.linalg.svd(poly, compute_uv=False)
            unisolvent = singular[:, -1] > RANK_RCOND * singular[:, 0]
            # judged whitened, as the fits are: near one circle the conic through the sites
            # makes the quadratic tail's system nearly singular long before RANK_RCOND
            candidates = np.flatnonzero(unisolvent)
            unisolvent[candidates] = whitened_rcond(xi[candidates, :, 0], xi[candidates, :, 1], np.ones((len(candidates), k)),
                                                    2, constant=True) >= SPLINE_TAIL_RCOND
        else:
            unisolvent = np.zeros(len(sites), dtype=bool)
        thin = _thin_spline_sites(xi, z[nb] - z[sites][:, None]) if k >= 6 else rows[:0]
        plain = np.ones(len(sites), dtype=bool)
        plain[thin] = False
        batches = [(rows[unisolvent & plain], 2), (rows[~unisolvent & plain], 1)]
    else:
        thin = rows[:0]
        batches = [(rows, 1)]
    for part, deg in batches:
        if not len(part):
            continue
        g, hess = _spline_solve(kernel[part], xi[part], z[nb[part]], power, deg)
        if deg == 1:
            g = _strong_direction_slope(g, xi[part], z[nb[part]] - z[sites[part]][:, None])
        gradients[part] = g / h[part, None]
        hessians[part] = hess / (h[part] * h[part])[:, None]
    if len(thin):
        g, hess = _whitened_spline(xi[thin], z[nb[thin]], z[nb[thin]] - z[sites[thin]][:, None], power, degree)
        gradients[thin] = g / h[thin, None]
        hessians[thin] = hess / (h[thin] * h[thin])[:, None]
    return gradients, hessians


#: a spline neighbourhood whose second moments have a smaller ratio than this (thinner than
#: 1 : 1000) is solved in its whitened coordinates (:func:`_whitened_spline`) where the data
#: determine its slopes there; at 1e-4 (1 : 100) a short arm of y = 1/x took its curvature for
#: a slope across it (40 where the data's are at most 1.4, tests/engine/test_near_circle.py). No
#: neighbourhood of random, Halton, lattice, clustered or ring sites comes near it (their hull
#: sites' half-discs have ratios of about 0.3)
SPLINE_THIN = 1e-6


def _thin_spline_sites(xi: np.ndarray, dz: np.ndarray) -> np.ndarray:
    """Rows of the neighbourhoods ``xi`` (c, k, 2) thinner than ``SPLINE_THIN`` whose quadratic
    least-squares fit, made whitened, leaves no slope uncertain (:func:`_whitened_fit`): there
    the data determine the slope across, and the isotropic kernel |ξ|³ cannot see it (sites 1 :
    3000 in a strip: errors 0.1 where scipy's CloughTocher2DInterpolator has 0.005).
    Neighbourhoods nearly on a line whose slope across is no more than its error stay as they
    are (their linear tail, or the plane along the line)."""
    ones = np.ones(xi.shape[:2])
    w = ones / xi.shape[1]
    moments = np.stack([np.einsum("ck,ck,ck->c", w, xi[..., 0], xi[..., 0]), np.einsum("ck,ck,ck->c", w, xi[..., 0], xi[..., 1]),
                        np.einsum("ck,ck,ck->c", w, xi[..., 1], xi[..., 1])], axis=1)
    trace, det = moments[:, 0] + moments[:, 2], moments[:, 0] * moments[:, 2] - moments[:, 1] ** 2
    # λ_min / λ_max < SPLINE_THIN, as 4 det / trace² = 4 λ_min λ_max / (λ_min + λ_max)² ~ 4 λ_min / λ_max
    candidates = np.flatnonzero(4 * det < 4 * SPLINE_THIN * trace * trace)
    if not len(candidates):
        return candidates
    root, px, py = whitening(xi[candidates, :, 0], xi[candidates, :, 1], ones[candidates])
    r = np.hypot(xi[candidates, :, 0], xi[candidates, :, 1])
    scale = np.max(np.where(r > 0, np.abs(dz[candidates]) / np.where(r > 0, r, 1.0), 0.0), axis=1)
    rank = _design_rcond(px, py, ones[candidates], 1, constant=True) >= PLANE_RCOND
    _, uncertain = _whitened_fit(root, px, py, dz[candidates], ones[candidates], 2, scale, constant=True)
    return candidates[rank & ~uncertain]


def _whitened_spline(xi: np.ndarray, values: np.ndarray, dz: np.ndarray, power: int, degree: int):
    """:func:`_spline_solve` in each neighbourhood's whitened coordinates (:func:`whitening`),
    derivatives mapped back to the local ones: the spline |M^-1/2 (ξ − ξ_j)|³ + a polynomial,
    an interpolant with the same polynomial precision, whose kernel follows the strip."""
    ones = np.ones(xi.shape[:2])
    root, px, py = whitening(xi[..., 0], xi[..., 1], ones)
    pw = np.stack([px, py], axis=2)
    diff = pw[:, :, None, :] - pw[:, None, :, :]
    kernel = np.sqrt((diff * diff).sum(axis=3)) ** power
    g = np.empty((len(xi), 2))
    hess = np.empty((len(xi), 3))
    tail = _design_rcond(px, py, ones, 2, constant=True) >= SPLINE_TAIL_RCOND if degree >= 2 else np.zeros(len(xi), bool)
    for part, deg in ((np.flatnonzero(tail), 2), (np.flatnonzero(~tail), 1)):
        if not len(part):
            continue
        gw, hw = _spline_solve(kernel[part], pw[part], values[part], power, deg)
        if deg == 1:
            gw = _strong_direction_slope(gw, pw[part], dz[part])
        a = root[part]
        g[part] = np.einsum("sij,sj->si", a, gw)
        hm = np.stack([np.stack([hw[:, 0], hw[:, 1]], axis=1), np.stack([hw[:, 1], hw[:, 2]], axis=1)], axis=1)
        hm = np.einsum("sij,sjk,skl->sil", a, hm, a)
        hess[part] = np.column_stack([hm[:, 0, 0], hm[:, 0, 1], hm[:, 1, 1]])
    return g, hess


def _strong_direction_slope(gradients: np.ndarray, xi: np.ndarray, dz: np.ndarray) -> np.ndarray:
    """The linear-tail spline's slopes (c, 2), in local units, with those steeper than
    ``STEEP_PLANE`` × the neighbourhood's steepest difference |dz_j| / |ξ_j| projected on the
    neighbours' main direction (the first right singular vector of their offsets ``xi``).

    The linear tail is taken where the neighbours lie on one conic (a hyperbola's arm), and
    there, as for the weighted plane (:func:`_strong_direction_plane`), the slope across a gently
    curved arm is the along-track curvature read as a slope: 101 on y = 1/x (x to 20), where
    the data's slopes are at most 1.4, and values 300 off between the arms. The other direction's
    slope is kept where the neighbourhood's quadratic fit confirms it (:func:`_confirms`): across
    a strip the steepest difference measures slopes along it (58 sites on a strip of aspect
    10^3.5: a site's slope across, 1106 in local units, was cut to 0 and the surface was 0.15
    off where scipy is 0.0024)."""
    r = np.sqrt((xi * xi).sum(axis=2))
    scale = np.max(np.where(r > 0, np.abs(dz) / np.where(r > 0, r, 1.0), 0.0), axis=1)
    steep = np.flatnonzero(np.hypot(gradients[:, 0], gradients[:, 1]) > STEEP_PLANE * scale)
    if len(steep):
        _, reach, directions = np.linalg.svd(xi[steep], full_matrices=False)  # (s, 2, 2), the main one first
        components = np.einsum("skd,sd->sk", directions, gradients[steep])
        quadratic = _quadratic_check(xi[steep, :, 0], xi[steep, :, 1], dz[steep], r[steep] > 0)  # the site itself is no residual
        confirmed = _confirms(components, directions, reach, np.sqrt(np.einsum("sk,sk->s", dz[steep], dz[steep])), *quadratic)
        components[:, 1] = np.where(np.isnan(confirmed[:, 1]), 0.0, confirmed[:, 1])
        gradients = gradients.copy()
        gradients[steep] = np.einsum("skd,sk->sd", directions, components)
    return gradients


def _spline_solve(kernel, xi, values, power, degree):
    """Solve the bordered systems (c, k + npoly) and differentiate at ξ = 0 (local units)."""
    c, k = values.shape
    poly = monomials(xi[..., 0], xi[..., 1], degree, constant=True)  # (c, k, npoly)
    size = k + poly.shape[2]
    system = np.zeros((c, size, size))
    system[:, :k, :k] = kernel
    system[:, :k, k:] = poly
    system[:, k:, :k] = np.swapaxes(poly, 1, 2)
    rhs = np.zeros((c, size))
    rhs[:, :k] = values
    solution = _solve_or_lstsq(system, rhs)
    if degree == 1:  # neighbours (nearly) on a line: their offsets across it would set that slope
        singular = np.linalg.svd(poly, compute_uv=False)
        collinear = singular[:, -1] < PLANE_RCOND * singular[:, 0]
        if collinear.any():  # the minimum-norm answer leaves the undetermined slope at 0
            solution[collinear] = np.einsum("cij,cj->ci", np.linalg.pinv(system[collinear], rcond=PLANE_RCOND),
                                            rhs[collinear])
    lam, coef = solution[:, :k], solution[:, k:]
    r = np.sqrt((xi * xi).sum(axis=2))  # (c, k)
    safe_r = np.where(r > 0, r, 1.0)
    radial = np.where(r > 0, power * safe_r ** (power - 2), 0.0)
    g = coef[:, 1:3] - np.einsum("ck,ck,ckd->cd", lam, radial, xi)
    curvature = np.where(r > 0, power * (power - 2) * safe_r ** (power - 4), 0.0)
    outer = xi[..., [0, 0, 1]] * xi[..., [0, 1, 1]] * curvature[..., None]
    hess = np.einsum("ck,ck->c", lam, radial)[:, None] * np.array([1.0, 0.0, 1.0]) + np.einsum("ck,ckt->ct", lam, outer)
    if degree >= 2:
        hess = hess + np.stack([2 * coef[:, 3], coef[:, 4], 2 * coef[:, 5]], axis=1)
    return g, hess


def _solve_or_lstsq(system: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Batched solve; a singular system (sites not unisolvent) gets the least-squares answer."""
    try:
        return np.linalg.solve(system, rhs[..., None])[..., 0]
    except np.linalg.LinAlgError:
        return np.stack([np.linalg.lstsq(s, r, rcond=None)[0] for s, r in zip(system, rhs)])


#: up to this many sites ``auto`` uses the global multiquadric, above it the weighted cubic.
#: Measured on halton:N, six functions (benchmarks/RESULTS.md): the multiquadric has the smaller
#: max error on 5 of 6 at N = 150 and 250, on 3 of 6 at 400 and 2 of 6 at 600 (its best shapes
#: become too ill-conditioned to trust as N grows); it costs 0.1 s at 250 and 0.13 s at 300
#: sites against a few ms for the cubic fit
AUTO_GLOBAL_LIMIT = 300


def estimate_auto(triangulation: Triangulation, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The size rule of the default: :func:`engine.multiquadric.estimate_multiquadric` (global,
    shape by cross-validation) for up to ``AUTO_GLOBAL_LIMIT`` sites, :func:`estimate_weighted`
    (cubic, k = 17) above. The registered ``auto`` (:func:`engine.selection.estimate_auto`)
    adds the calming of the multiquadric on data it does not resolve.

    Sparse data starves every local fit, and there the global interpolant's gradients are
    the closest to exact; from a few hundred sites on the local cubic is nearly as accurate
    at a small fraction of the O(n³) cost. Where no multiquadric system is well conditioned
    (sites a rounding error apart), the cubic fit is used at any size.
    """
    if triangulation.npoints <= AUTO_GLOBAL_LIMIT:
        try:
            return estimate_multiquadric(triangulation, z)
        except IllConditionedError:  # nearly coincident sites: every shape is singular
            pass
    return estimate_weighted(triangulation, z, k=CUBIC_NEIGHBOURS, degree=3)
