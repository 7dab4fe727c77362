r"""Global gradient estimation: the site gradients that minimise the bending energy of the patches.

A local fit sees a few neighbours; on coarse data (tens of sites) they say little about the
shape, and near cliff-like data a fit that passes through every neighbour overshoots. A
*global* estimator chooses all gradients at once so that the whole C1 surface bends as little
as possible. matplotlib's ``CubicTriInterpolator(kind='min_E')`` (its reduced HCT element,
after Bernadou & Hassan 1981) and Renka's ``GRADG`` (SRFPACK, ACM TOMS 752, 1993, which
minimises a linearised curvature along the triangulation arcs) do this for their own
elements; this module does it for *this project's* patches, ``clough-tocher`` and
``bezier-c1`` (:mod:`engine.bezier`).

The energy
    For a surface :math:`S` built from the values :math:`z` and gradients :math:`g` at the sites,
    the thin-plate (bending) energy is

    .. math::

        E(g) = \sum_t \iint_t \bigl(S_{xx}^2 + 2 S_{xy}^2 + S_{yy}^2\bigr)\,dx\,dy .

    Every ordinate of every patch is linear in :math:`(z, g)`, and on each triangle only the
    data at its three vertices enter, so on triangle :math:`t` the Hessian at a point :math:`q`
    is :math:`H_{tq} = D_{tq}\,g_t + r_{tq}` with :math:`g_t \in \mathbb R^6` the three vertices'
    gradients, :math:`D_{tq}` (3 × 6) and :math:`r_{tq}` the Hessian of the patch built from
    the values alone. With a quadrature rule (points :math:`q`, weights :math:`w_{tq}`) and
    :math:`W = \mathrm{diag}(1, 2, 1)`,

    .. math::

        E(g) = g^T K g + 2 b^T g + c, \qquad
        K = \sum_t P_t^T \Bigl(\sum_q w_{tq} D_{tq}^T W D_{tq}\Bigr) P_t, \qquad
        b = \sum_t P_t^T \sum_q w_{tq} D_{tq}^T W r_{tq},

    :math:`P_t` scattering the six local unknowns into the :math:`2n` global ones: a sparse
    symmetric positive semi-definite matrix with the sparsity of the Delaunay graph.

    Needles and flat slivers: each triangle's term is multiplied by
    :math:`\delta_t = \min(1, q_t/q_0)^2` (:func:`sliver_damping`, :math:`q_t` the shape
    quality, :math:`q_0` = ``SLIVER_QUALITY``), so that a degenerate element, whose energy
    grows as :math:`1/q_t^2` whatever the gradients, cannot outweigh the rest of the surface.

    ``clough-tocher`` is a cubic on each of its three micro-triangles, so its Hessian is linear
    there and the three-point edge-midpoint rule (exact for quadratics) integrates :math:`E`
    *exactly*. ``bezier-c1`` (Goodman & Said) adds the rational term
    :math:`6\,uvw\,N/s` (:func:`engine.bezier.evaluate_bezier_c1`); its second derivatives are
    bounded but not polynomial, so its energy is integrated by a composite rule
    (``GS_SUBDIVISIONS``² sub-triangles, the degree-2 Strang–Fix rule on each). That rule
    converges slowly at the vertices, where the rational term's second derivatives are bounded
    but discontinuous: with 4² sub-triangles it *underestimates* the energy of random patches
    by 15–25 % against a 32² rule (8²: 5–7 %, at 2.5× the cost). The energy here is a smoothness
    prior, not a quantity reported to the user, and 4² was kept for the cost (it is assembled
    once per fold of :mod:`engine.selection`); the exactness claims below hold for any positive
    rule.

    :math:`D_{tq}` and :math:`r_{tq}` are not derived by hand: they are read off the project's
    own ``build`` functions, which are linear. The sites are coloured so that the three vertices
    of every triangle have different colours (a greedy colouring of the Delaunay graph, about
    6 colours); building the nets with unit gradient components on the sites of one colour and
    zero elsewhere gives, in every triangle, the column of its one vertex of that colour. So
    :math:`2C + 1` builds (``C`` colours) give every element matrix, vectorised over triangles.

Blending with the data-fitted estimate (exact on quadratics)
    Pure energy minimisation is exact on linear data (zero energy) but *not* on quadratics: a
    quadratic has constant non-zero Hessian, and the boundary terms of
    :math:`\int H_q : \nabla^2 e` do not vanish. So the estimator minimises instead

    .. math::

        F(g) = \sum_t \iint_t \lVert H_S - \hat H_t \rVert_W^2
               + \lambda \sum_i a_i \lVert g_i - \hat g_i \rVert^2,

    with :math:`(\hat g_i, \hat H_i)` the gradient and Hessian of a local fit at the sites
    (``reference``: the global multiquadric on coarse data, Renka's cubic above
    :data:`engine.derivatives.AUTO_GLOBAL_LIMIT` sites), :math:`\hat H_t` the mean of its vertices'
    :math:`\hat H_i`, and :math:`a_i` the mean of the diagonal of :math:`K` at site :math:`i`
    (so :math:`\lambda` is dimensionless and both terms scale alike). The normal equations
    :math:`(K + \lambda A) g = \lambda A \hat g - b'` (:math:`b'` with :math:`r_{tq} - \hat H_t`
    in place of :math:`r_{tq}`) are sparse, symmetric and, for :math:`\lambda > 0`, positive
    definite; they are solved by sparse LU (``scipy.sparse.linalg.spsolve``) after a symmetric
    diagonal (Jacobi) scaling (:func:`solve_spd`: the energy of a sliver is ~1e11 times that of a
    fat triangle, and unscaled LU lost five digits there).

    *Claim: if the reference fit is exact on quadratics, so is the estimator.* For quadratic
    data :math:`q`, :math:`\hat g = \nabla q` and :math:`\hat H = \nabla^2 q`; every scheme here
    reproduces :math:`q` from its exact gradients, so :math:`g = \nabla q` gives
    :math:`H_S = \nabla^2 q = \hat H_t` and :math:`F = 0`. :math:`F \ge 0`, and for
    :math:`\lambda > 0` it is strictly convex, so :math:`\nabla q` is its unique minimiser. The
    same argument gives exactness on linear data for ``reference=None`` (:math:`\hat H = 0`,
    :math:`\hat g` = 0, pure energy), which is matplotlib's min_E idea on these patches.

    ``BLEND`` (:math:`\lambda`) = 0.3 was picked from an exploratory scan of 0.01, 0.05, 0.3 and 1
    on four coarse node sets × 13 functions (small :math:`\lambda` trusts the energy, large
    :math:`\lambda` returns the reference fit). No value made the estimator better than the
    multiquadric alone overall: it is calmer at steep fronts and worse on smooth data
    (benchmarks/RESULTS.md, "Coarse families"), so it is not the default.

Cost: one local fit, :math:`2C + 1` builds, a few vectorised passes over the triangles and
one sparse factorisation of a :math:`2n` system with the Delaunay graph's sparsity.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterator

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import MatrixRankWarning, spsolve

from engine import bezier
from engine.derivatives import AUTO_GLOBAL_LIMIT, CUBIC_NEIGHBOURS, estimate_weighted
from engine.multiquadric import IllConditionedError, estimate_multiquadric
from engine.triangulation import Triangulation

#: λ of the module docstring: the weight of the reference fit against the energy
BLEND = 0.3
#: sub-triangles per side for the composite quadrature of the Goodman–Said energy
GS_SUBDIVISIONS = 4
#: triangles per assembly pass
ENERGY_CHUNK = 1024
#: shape quality (:func:`shape_quality`) below which a triangle's energy is damped by (q / q₀)²
SLIVER_QUALITY = 0.05
SCHEMES = ("bezier-c1", "clough-tocher")


def estimate_min_energy(
    triangulation: Triangulation, z: np.ndarray, scheme: str = "bezier-c1", blend: float = BLEND,
    reference: str | None = "local",
) -> tuple[np.ndarray, np.ndarray | None]:
    r"""Gradients (n, 2) minimising the energy of ``scheme``'s surface, blended with a local fit.

    Parameters
    ----------
    triangulation : the Delaunay triangulation (unit coordinates).
    z : (n,) values at the sites.
    scheme : ``"bezier-c1"`` or ``"clough-tocher"``: whose patches' energy is minimised.
    blend : λ ≥ 0 of the module docstring; 0 with ``reference=None`` is the pure energy.
    reference : ``"local"`` (the default: ``"multiquadric"`` up to
        :data:`engine.derivatives.AUTO_GLOBAL_LIMIT` sites, ``"cubic"`` above), ``"multiquadric"``
        (the global multiquadric, exact on quadratics), ``"cubic"`` (Renka's weighted cubic, exact
        on cubics) or ``None`` (no reference: the pure bending energy, exact on linear data only).

    Returns
    -------
    gradients (n, 2) and the reference fit's Hessians (n, 3) (or ``None``).

    Raises
    ------
    ValueError
        for an unknown scheme or reference, or a negative ``blend``.
    """
    z = np.asarray(z, dtype=float)
    if scheme not in SCHEMES:
        raise ValueError(f"min-energy: scheme must be one of {', '.join(SCHEMES)}; got {scheme!r}")
    if not blend >= 0:
        raise ValueError(f"min-energy: blend must be ≥ 0, got {blend!r}")
    n = triangulation.npoints
    if reference == "local":
        reference = "multiquadric" if n <= AUTO_GLOBAL_LIMIT else "cubic"
    if reference == "multiquadric":
        try:
            return _minimise(triangulation, z, scheme, blend, *estimate_multiquadric(triangulation, z))
        except IllConditionedError:  # nearly coincident sites: no trustworthy shape
            reference = "cubic"
    if reference == "cubic":
        g_ref, h_ref = estimate_weighted(triangulation, z, k=CUBIC_NEIGHBOURS, degree=3)
    elif reference is None:
        if blend:
            raise ValueError("min-energy: blend > 0 needs a reference fit to blend with; use blend=0 with reference=None")
        g_ref, h_ref = np.zeros((n, 2)), None
    else:
        raise ValueError(f"min-energy: reference must be 'local', 'cubic', 'multiquadric' or None; got {reference!r}")
    return _minimise(triangulation, z, scheme, blend, g_ref, h_ref)


def _minimise(triangulation: Triangulation, z: np.ndarray, scheme: str, blend: float, g_ref: np.ndarray,
              h_ref: np.ndarray | None) -> tuple[np.ndarray, np.ndarray | None]:
    """Solve the normal equations of the module docstring for the reference fit (g_ref, h_ref).

    The least-squares plane through the data is taken out first and its gradient added back:
    the same minimiser (the estimator is exact on planes, and the energy is blind to them), but
    the system then balances small residuals instead of cancelling the patches' large
    curvatures, which on slivers (condition ~1e10) loses digits."""
    z, slope = remove_plane(triangulation.unit_points, z)
    g = minimise(energy_system(triangulation, z, scheme, hessians=h_ref), blend, g_ref - slope)
    return g + slope, h_ref


def remove_plane(points: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(z − plane, (plane_x, plane_y))`` for the least-squares plane through the data."""
    design = np.column_stack([np.ones(len(points)), points])
    coef = np.linalg.lstsq(design, z, rcond=None)[0]
    return z - design @ coef, coef[1:]


def minimise(system: "EnergySystem", blend: float, g_ref: np.ndarray, linear: np.ndarray | None = None) -> np.ndarray:
    r"""The gradients (n, 2) solving :math:`(K + λA) g = λA\hat g - b'` for an assembled
    ``system`` (``linear`` replaces its :math:`b'`, e.g. from :meth:`EnergySystem.linear_for`)."""
    n = len(g_ref)
    a = system.site_weights()
    weights = np.repeat(a, 2)
    matrix = system.matrix + sp.diags(blend * weights)
    rhs = blend * weights * np.asarray(g_ref, dtype=float).ravel() - (system.linear if linear is None else linear)
    g = solve_spd(matrix, rhs).reshape(n, 2)
    if not np.all(np.isfinite(g)):
        raise ValueError("min-energy: the energy system is singular for these sites (collinear or coincident?)")
    return g


def solve_spd(matrix: sp.spmatrix, rhs: np.ndarray) -> np.ndarray:
    r"""The solution of a sparse symmetric positive (semi-)definite system, by sparse LU on its
    symmetric diagonal scaling :math:`(DMD)(D^{-1}x) = Db`, :math:`D = \mathrm{diag}(M)^{-1/2}`.

    Why the scaling: the bending energy of a sliver triangle is ~1e11 times that of a fat one, so
    the diagonal of :math:`K + \lambda A` spans eleven orders of magnitude while the scaled matrix
    is well conditioned (condition ~1e2–1e3 against ~1e11 unscaled). SuperLU's threshold pivoting
    on the unscaled matrix then lost five digits (an error of 4e-6 on a quadratic's exact
    gradients: tests/engine/test_min_energy.py, seed 382); on the scaled one it keeps all but
    two or three. A non-positive or non-finite diagonal entry is left unscaled; a singular system gives
    non-finite values (no warning), which the callers report.
    """
    diagonal = matrix.diagonal()
    usable = (diagonal > 0) & np.isfinite(diagonal)
    scale = np.where(usable, 1.0 / np.sqrt(np.where(usable, diagonal, 1.0)), 1.0)
    d = sp.diags(scale)
    with warnings.catch_warnings():  # a singular system shows as non-finite values
        warnings.simplefilter("ignore", MatrixRankWarning)
        return scale * spsolve((d @ matrix @ d).tocsc(), scale * np.asarray(rhs, dtype=float))


class EnergySystem:
    r"""The quadratic form :math:`E(g) = g^T K g + 2 b^T g + c` of the module docstring.

    ``matrix`` is :math:`K` (2n × 2n, sparse CSR, unknowns ordered ``g_x0, g_y0, g_x1, …``),
    ``linear`` is :math:`b` (2n,), ``constant`` is :math:`c`.
    """

    def __init__(self, matrix: sp.csr_matrix, linear: np.ndarray, constant: float, curvature: sp.csr_matrix) -> None:
        self.matrix = matrix
        self.linear = linear
        self.constant = constant
        self.curvature = curvature

    def linear_for(self, hessians: np.ndarray) -> np.ndarray:
        r""":math:`b'` for the energy of :math:`H_S - \hat H_t` with further reference Hessians
        ``hessians`` (n, 3) subtracted: :math:`b - C\hat h`, with :math:`C = \sum_t P_t^T
        (\sum_q w_{tq} D_{tq}^T W)\,\tfrac13[I\ I\ I]` (so several references share one
        assembly)."""
        return self.linear - self.curvature @ np.asarray(hessians, dtype=float).ravel()

    def __call__(self, gradients: np.ndarray) -> float:
        """The energy of the surface with these gradients (n, 2), unit coordinates."""
        g = np.asarray(gradients, dtype=float).ravel()
        return float(g @ (self.matrix @ g) + 2 * self.linear @ g + self.constant)

    def site_weights(self) -> np.ndarray:
        """:math:`a_i`: the mean of the two diagonal entries of :math:`K` at each site."""
        d = self.matrix.diagonal().reshape(-1, 2).mean(axis=1)
        positive = d > 0
        return np.where(positive, d, d[positive].mean() if positive.any() else 1.0)


def energy_system(triangulation: Triangulation, z: np.ndarray, scheme: str = "bezier-c1",
                  hessians: np.ndarray | None = None) -> EnergySystem:
    r"""Assemble the energy of ``scheme``'s surface as a quadratic form in the gradients.

    With ``hessians`` (n, 3), the energy is that of :math:`H_S - \hat H_t` (module docstring);
    without, the plain bending energy.
    """
    z = np.asarray(z, dtype=float)
    n = triangulation.npoints
    triangles = triangulation.triangles
    ntri = len(triangles)
    rule = _QUADRATURE[scheme](triangulation)
    weights = rule.weights * sliver_damping(triangulation)[:, None]
    build = {"bezier-c1": bezier.build_bezier_c1, "clough-tocher": bezier.build_clough_tocher}[scheme]
    zero_gradients = build(triangulation, z, np.zeros((n, 2))).ordinates
    colour = colour_sites(triangulation)
    probes = []  # (colour, component, net ordinates) for unit gradient components on one colour
    for c in range(colour.max() + 1):
        for comp in range(2):
            g = np.zeros((n, 2))
            g[colour == c, comp] = 1.0
            probes.append((c, comp, build(triangulation, np.zeros(n), g).ordinates))
    element = np.empty((ntri, 6, 6))
    element_rhs = np.empty((ntri, 6))
    element_curvature = np.empty((ntri, 6, 3))
    constant = 0.0
    w = np.array([1.0, 2.0, 1.0])
    for start in range(0, ntri, ENERGY_CHUNK):  # chunks bound the (chunk, nq, 3, 6) working set
        rows = slice(start, min(start + ENERGY_CHUNK, ntri))
        maps = rule.maps(rows)  # (c, width, nq, 3)
        residual = np.einsum("tj,tjqh->tqh", zero_gradients[rows], maps)  # r_tq: (c, nq, 3)
        if hessians is not None:
            residual -= np.asarray(hessians, dtype=float)[triangles[rows]].mean(axis=1)[:, None, :]
        local_colour = colour[triangles[rows]]  # (c, 3), three different colours
        columns = np.zeros(residual.shape + (6,))  # D_tq: (c, nq, 3, 6)
        for c, comp, ordinates in probes:
            hit, slot = np.nonzero(local_colour == c)  # at most one vertex of colour c per triangle
            columns[hit, :, :, 2 * slot + comp] = np.einsum("tj,tjqh->tqh", ordinates[rows][hit], maps[hit])
        weighted = columns * (weights[rows, :, None, None] * w[:, None])  # w_tq W D_tq
        flat = weighted.reshape(len(weighted), -1, 6)  # batched matrix products, not einsum: 5× faster
        element[rows] = np.matmul(np.swapaxes(flat, 1, 2), columns.reshape(flat.shape))
        element_rhs[rows] = np.matmul(np.swapaxes(flat, 1, 2), residual.reshape(len(flat), -1, 1))[..., 0]
        element_curvature[rows] = weighted.sum(axis=1).transpose(0, 2, 1) / 3  # Σ_q w W D, / 3 vertices
        constant += float(np.einsum("tq,h,tqh->", weights[rows], w, residual * residual))
    dof = (2 * triangles[:, :, None] + np.arange(2)).reshape(ntri, 6)
    matrix = sp.coo_matrix(
        (element.ravel(), (np.repeat(dof, 6, axis=1).ravel(), np.tile(dof, (1, 6)).ravel())), shape=(2 * n, 2 * n)
    ).tocsr()
    linear = np.bincount(dof.ravel(), weights=element_rhs.ravel(), minlength=2 * n)
    hessian_dof = (3 * triangles[:, :, None] + np.arange(3)).reshape(ntri, 9)
    curvature = sp.coo_matrix(
        (np.tile(element_curvature, (1, 1, 3)).ravel(),
         (np.repeat(dof, 9, axis=1).ravel(), np.tile(hessian_dof, (1, 6)).ravel())), shape=(2 * n, 3 * n)
    ).tocsr()
    return EnergySystem(matrix, linear, constant, curvature)


def shape_quality(triangulation: Triangulation) -> np.ndarray:
    r"""(ntri,) :math:`q_t = 4\sqrt3\,A_t / (\ell_1^2 + \ell_2^2 + \ell_3^2)` in unit
    coordinates: 1 for an equilateral triangle, → 0 for a needle or a flat sliver (a needle of
    apex angle θ has :math:`q ≈ \sqrt3\,θ`)."""
    p = triangulation.unit_points[triangulation.triangles]
    edges = p - np.roll(p, 1, axis=1)
    squared = np.einsum("tij,tij->t", edges, edges)
    area = np.abs(bezier._doubled_area(p)) / 2
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(squared > 0, 4 * np.sqrt(3) * area / squared, 0.0)


def sliver_damping(triangulation: Triangulation, quality: float = SLIVER_QUALITY) -> np.ndarray:
    r"""(ntri,) :math:`\min(1, q_t / q_0)^2`: the factor on each triangle's energy.

    Why: a C1 cubic element on a needle bends by :math:`O(1/q)` even for the *exact*
    gradients of a smooth function, so its energy grows as :math:`1/q^2` (two sites 1e-8 apart
    gave the needles beside them 1e19 times the median site's stiffness), and the minimiser
    then bought those needles' energy with the gradients at their far vertices: errors of 1e3
    on :math:`\sin 3x + y^2` (tests/engine/test_min_energy.py). Damped, a needle weighs no more
    than a triangle of quality :math:`q_0`; triangles above :math:`q_0` (all but a few hull
    slivers on the benchmark's node sets) are untouched. Any positive factor keeps the
    exactness argument of the module docstring."""
    return np.minimum(1.0, shape_quality(triangulation) / quality) ** 2


def colour_sites(triangulation: Triangulation) -> np.ndarray:
    """Greedy colouring of the Delaunay graph: adjacent sites (hence the three vertices of every
    triangle) get different colours. Returns (n,) colours 0..C-1, in order of decreasing degree
    (Welsh–Powell), which keeps C at about 6 for planar triangulations."""
    indptr, indices = triangulation.vertex_neighbors
    n = triangulation.npoints
    colour = np.full(n, -1, dtype=np.intp)
    for site in np.argsort(-(np.diff(indptr)), kind="stable"):
        taken = colour[indices[indptr[site] : indptr[site + 1]]]
        free = np.ones(len(taken) + 2, dtype=bool)
        free[taken[(taken >= 0) & (taken < len(free))]] = False
        colour[site] = int(np.argmax(free))
    return colour


# --------------------------------------------------------------------------- Hessians of the nets


class HessianRule:
    """A quadrature rule on every triangle with the linear maps from a net's ordinates to the
    patch's Hessians at the rule's points.

    ``maps(rows)`` gives ``L`` (c, width, nq, 3) for the triangles ``rows``, with
    ``H[t, q] = Σ_j ordinates[t, j] L[t, j, q]`` as (Hxx, Hxy, Hyy); ``weights`` (ntri, nq) are
    the rule's weights (area included); calling the rule with ordinates gives the Hessians.
    """

    def __init__(self, maps: Callable[[slice], np.ndarray], weights: np.ndarray) -> None:
        self.maps = maps
        self.weights = weights

    def __call__(self, ordinates: np.ndarray, rows: slice = slice(None)) -> np.ndarray:
        """The Hessians (len(rows), nq, 3) of the patches with these ordinates at the rule's points."""
        return np.einsum("tj,tjqh->tqh", ordinates, self.maps(rows))

    def __iter__(self) -> Iterator[object]:  # unpacks as (rule, weights)
        return iter((self, self.weights))


def _second_partials(lam: np.ndarray) -> np.ndarray:
    r"""Second barycentric partials of a cubic per ordinate: (10, nq, 3, 3), since
    :math:`\partial_a\partial_b P = 6\sum_c \lambda_c\, b_{e_a + e_b + e_c}` at the points
    ``lam`` (nq, 3) (ordinates in :data:`engine.bezier.CUBIC_INDICES` order)."""
    position = {index: column for column, index in enumerate(bezier.CUBIC_INDICES)}
    out = np.zeros((10, len(lam), 3, 3))
    for a in range(3):
        for b in range(3):
            for c in range(3):
                index = [0, 0, 0]
                for slot in (a, b, c):
                    index[slot] += 1
                out[position[tuple(index)], :, a, b] += 6.0 * lam[:, c]
    return out


def _outer_gradients(grad: np.ndarray) -> np.ndarray:
    r""":math:`(\nabla\lambda_a \nabla\lambda_b^T)` as (Hxx, Hxy, Hyy) components: (c, 3, 3, 3)
    from barycentric gradients (c, 3, 2), so that :math:`H = \sum_{ab} F_{ab}\,G_{ab}` (any
    smooth extension of :math:`F` off :math:`\sum\lambda = 1` gives the same :math:`H`, since
    :math:`\lambda` is affine in x)."""
    gx, gy = grad[..., 0], grad[..., 1]
    return np.stack([gx[:, :, None] * gx[:, None, :], gx[:, :, None] * gy[:, None, :], gy[:, :, None] * gy[:, None, :]],
                    axis=-1)


def _apply(partials: np.ndarray, outer: np.ndarray) -> np.ndarray:
    """``einsum("jqab,tabh->tjqh")`` as one batched matrix product: (j, q, 3, 3) × (t, 3, 3, 3)."""
    j, q = partials.shape[:2]
    return np.matmul(partials.reshape(1, j * q, 9), outer.reshape(len(outer), 9, 3)).reshape(len(outer), j, q, 3)


#: edge midpoints of a triangle, in barycentric coordinates: exact for quadratics (weights 1/3)
_MIDPOINTS = np.array([[0.0, 0.5, 0.5], [0.5, 0.0, 0.5], [0.5, 0.5, 0.0]])


def clough_tocher_hessians(triangulation: Triangulation, points: np.ndarray = _MIDPOINTS) -> HessianRule:
    r"""The :class:`HessianRule` of Clough–Tocher nets (19 ordinates): the points ``points``
    (nq, 3) of each micro-triangle's own barycentric coordinates (micro-triangle k =
    (V_{k+1}, V_{k+2}, centroid); 3·nq points in all), weights area/(3 nq). With the default
    edge midpoints the rule is exact for the piecewise-linear Hessians: the exact energy."""
    points_xy = triangulation.unit_points[triangulation.triangles]
    grad = bezier.barycentric_gradients(points_xy)
    area = np.abs(bezier._doubled_area(points_xy)) / 2
    partials = _second_partials(points)
    nq = len(points)

    def maps(rows: slice) -> np.ndarray:
        g = grad[rows]
        out = np.zeros((len(g), 19, 3 * nq, 3))
        for k in range(3):
            A, B = (k + 1) % 3, (k + 2) % 3
            # P = αA + βB + γV4 with λ_A = α + γ/3, λ_B = β + γ/3, λ_k = γ/3
            micro = np.stack([g[:, A] - g[:, k], g[:, B] - g[:, k], 3 * g[:, k]], axis=1)
            out[:, bezier._MICRO[k], k * nq : (k + 1) * nq] = _apply(partials, _outer_gradients(micro))
        return out

    return HessianRule(maps, np.repeat(area[:, None] / (3 * nq), 3 * nq, axis=1))


def _composite_rule(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    """Points (nq, 3) and weights (nq,) (summing to 1) of the degree-2 Strang–Fix rule
    ((2/3, 1/6, 1/6) and permutations) on each of ``subdivisions``² congruent sub-triangles."""
    m = subdivisions
    base = np.array([[4, 1, 1], [1, 4, 1], [1, 1, 4]]) / 6.0
    points = []
    for i in range(m):
        for j in range(m - i):
            k = m - 1 - i - j  # "upward" sub-triangle with corner (i, j, k)/m
            corners = np.array([[i + 1, j, k], [i, j + 1, k], [i, j, k + 1]]) / m
            points.append(base @ corners)
            if k > 0:  # "downward" sub-triangle
                corners = np.array([[i + 1, j + 1, k - 1], [i, j + 1, k], [i + 1, j, k]]) / m
                points.append(base @ corners)
    points = np.concatenate(points)
    return points, np.full(len(points), 1.0 / len(points))


def bezier_c1_hessians(triangulation: Triangulation, subdivisions: int = GS_SUBDIVISIONS,
                       points: np.ndarray | None = None) -> HessianRule:
    r"""The :class:`HessianRule` of Goodman–Said nets (12 ordinates) at the composite rule's
    points (or at ``points`` (nq, 3), with equal weights).

    :math:`P = Q + 6RN` with :math:`Q` the cubic with :math:`b_{111} = 0`, :math:`R = T/s`,
    :math:`T = uvw`, :math:`s = vw + wu + uv`, :math:`N = vw\,b^{(1)} + wu\,b^{(2)} + uv\,b^{(3)}`
    (:func:`engine.bezier.evaluate_bezier_c1`). By the product and quotient rules
    :math:`\partial_{ab}(RN) = R_{ab}N + R_aN_b + R_bN_a + RN_{ab}`,
    :math:`R_a = (T_a - R s_a)/s`, :math:`R_{ab} = (T_{ab} - R_a s_b - R_b s_a - R s_{ab})/s`,
    where :math:`T_u = vw`, :math:`T_{uv} = w`, :math:`s_u = v + w`, :math:`s_{uv} = 1` and
    diagonal second partials of :math:`T, s` vanish (likewise by symmetry).
    """
    if points is None:
        points, rule = _composite_rule(subdivisions)
    else:
        rule = np.full(len(points), 1.0 / len(points))
    points_xy = triangulation.unit_points[triangulation.triangles]
    grad = bezier.barycentric_gradients(points_xy)
    area = np.abs(bezier._doubled_area(points_xy)) / 2
    lam = points
    u, v, w = lam.T
    T, s = u * v * w, v * w + w * u + u * v
    R = T / s
    Ta = np.stack([v * w, w * u, u * v], axis=1)  # (nq, 3)
    sa = np.stack([v + w, w + u, u + v], axis=1)
    off = 1.0 - np.eye(3)  # s_ab = 1 (a ≠ b), 0 on the diagonal
    Tab = np.einsum("qc,abc->qab", lam, np.abs(np.array(
        [[[0, 0, 0], [0, 0, 1], [0, 1, 0]], [[0, 0, 1], [0, 0, 0], [1, 0, 0]], [[0, 1, 0], [1, 0, 0], [0, 0, 0]]]
    )))  # T_uv = w, T_uw = v, T_vw = u
    Ra = (Ta - R[:, None] * sa) / s[:, None]
    Rab = (Tab - Ra[:, :, None] * sa[:, None, :] - sa[:, :, None] * Ra[:, None, :] - R[:, None, None] * off) / s[:, None, None]
    # N = Σ_i m_i b_i with m = (vw, wu, uv) = T_a; its partials are those of T
    m, ma, mab = Ta, _monomial_partials(lam), _monomial_second_partials()
    # ∂_ab(R m_i) for each i: (nq, 3 i, 3 a, 3 b)
    blend = (Rab[:, None] * m[:, :, None, None] + Ra[:, None, :, None] * ma[:, :, None, :]
             + ma[:, :, :, None] * Ra[:, None, None, :] + R[:, None, None, None] * mab[None])
    partials = _second_partials(lam)[:9]  # Q: the cubic with b111 = 0
    outer = _outer_gradients(grad)

    def maps(rows: slice) -> np.ndarray:
        return _apply(np.concatenate([partials, 6.0 * np.swapaxes(blend, 0, 1)]), outer[rows])

    return HessianRule(maps, area[:, None] * rule[None, :])


def _monomial_partials(lam: np.ndarray) -> np.ndarray:
    """∂_a of (vw, wu, uv) at ``lam`` (nq, 3): (nq, 3 monomials, 3 a)."""
    u, v, w = lam.T
    zero = np.zeros_like(u)
    return np.stack([np.stack([zero, w, v], axis=1), np.stack([w, zero, u], axis=1), np.stack([v, u, zero], axis=1)], axis=1)


def _monomial_second_partials() -> np.ndarray:
    """∂_ab of (vw, wu, uv): constants (3 monomials, 3, 3)."""
    out = np.zeros((3, 3, 3))
    for i, (a, b) in enumerate(((1, 2), (2, 0), (0, 1))):
        out[i, a, b] = out[i, b, a] = 1.0
    return out


_QUADRATURE = {"clough-tocher": clough_tocher_hessians, "bezier-c1": bezier_c1_hessians}
