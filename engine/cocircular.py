"""One Delaunay triangulation among co-circular ties, chosen by the sites alone.

Four sites on one circle (every cell of a lattice) have two Delaunay triangulations, and a
cubic patch surface differs between them by O(h² · curvature). Qhull picks one by the order of
its insertions (which is not the input order, but depends on it and on every other site) and
Triangle by its divide-and-conquer splits, so the same sites shuffled, or a tile's subset of
them (:mod:`engine.tiled`), got the other diagonal: on a 40 × 40 lattice half the triangles
differed under a shuffle and the surface moved by 4e-6 of its range (1e-3 on rougher data).

:func:`settle_ties` fixes the choice by *symbolic perturbation* (Edelsbrunner & Mücke 1990,
"Simulation of simplicity", ACM TOG 9): lower each site's lifted point ``x² + y²`` by
``ε^rank``, its rank in the lexicographic order of its (x, y), for an infinitesimal ε. The
lifted points are then in general position, so the lower convex hull — the *regular*
triangulation — is unique, and it is one of the Delaunay triangulations (ε changes only ties).
Its local test on a co-circular quad is decided by the lowest-ranked site of the four (the
largest ε term), lowered below the plane of the other three: the quad's diagonal is the one
incident to that site. Lawson's flips (1977) reach the regular triangulation from any
triangulation of the sites, because a triangulation whose edges are all locally convex in the
lift is the lower hull; every flip here is of a convex quad (four points on a circle, or a
site inside the circumcircle across the edge), so it always exists.

The test is the in-circle determinant of each interior edge's quad, computed on coordinates
relative to one of the four (Shewchuk's ``incircle``), with the four in rank order so that a
tile and the global triangulation, which list the quad differently, do the same arithmetic.
|det| within :data:`TIE` of its permanent (the sum of the absolute terms, which bounds the
rounding) is a tie; beyond it the sign decides, which also corrects the rare quad Qhull's
lifted arithmetic (relative error ~ε/h² on cells of size h) got the wrong way round.

Every rule reads only the four sites of a quad, so any triangle whose circumdisk holds only
sites a tile has is chosen the same way in the tile and in the whole set: the property that
makes tiled rasters equal the global surface on lattices as on random points.
"""

from __future__ import annotations

import numpy as np

#: |in-circle determinant| at most this times its permanent is a tie (the determinant of
#: four sites relative to one of them carries rounding of a few ε of the permanent; 1e-10
#: leaves room for the rounding of the unit coordinates themselves, ~ε/h on cells of size h)
TIE = 1e-10
#: a tie quad whose flipped triangles would have less doubled area than this × their longest
#: edge² (sites nearly on a line at the hull) is left as it is
FLAT = 1e-12
#: interior edges tested per vectorised pass (about 30 float arrays of this length are live)
CHUNK = 1 << 18
#: rounds of flips at most; a lattice needs one, a co-circular polygon of m sites about m
ROUNDS = 1000


def settle_ties(points: np.ndarray, x: np.ndarray, y: np.ndarray, simplices: np.ndarray,
                neighbors: np.ndarray) -> np.ndarray:
    """Flip, in place, the Delaunay triangulation ``simplices``/``neighbors`` (scipy's
    conventions: counter-clockwise triangles, ``neighbors[t, i]`` across the edge opposite
    vertex ``i``, -1 on the hull) of ``points`` (unit coordinates) into the one that breaks
    co-circular ties by the lexicographic order of the sites' ``(x, y)``.

    Returns the indices of the triangles that changed (empty for sites in general position,
    where this costs one vectorised in-circle test per interior edge).
    """
    changed = np.zeros(len(simplices), dtype=bool)
    rows = None  # first round: every triangle; then the ones the last round flipped
    for _ in range(ROUNDS):
        t, i, u, j = _edges_to_flip(points, x, y, simplices, neighbors, rows)
        if not len(t):
            break
        t, i, u, j = _independent(t, i, u, j, len(simplices))
        _flip(simplices, neighbors, t, i, u, j)
        changed[t] = changed[u] = True
        # the triangles just flipped, sorted and each once: a mask, not np.unique (numpy 2.4's
        # hash-based unique took 2-3 CPU s for the 3·10⁶ rows of a 10⁶-site lattice's one round)
        flipped = np.zeros(len(simplices), dtype=bool)
        flipped[t] = flipped[u] = True
        rows = np.flatnonzero(flipped)
    return np.flatnonzero(changed)


#: a triangle's next corner counter-clockwise, (i + 1) % 3 as a table
_NEXT = np.array([1, 2, 0])


def _edges_to_flip(points, x, y, simplices, neighbors, rows):
    """Interior edges ``(t, i, u, j)`` (triangle t's edge opposite its vertex i is u's opposite
    j) whose quad wants the other diagonal; only edges of triangles ``rows`` (all if None)."""
    found = [[], [], [], []]
    if rows is None:
        rows = np.arange(len(simplices))
        inset = None
    else:
        inset = np.zeros(len(simplices), dtype=bool)
        inset[rows] = True
    # corners read by flat index (t·3 + i): cheaper than numpy's 2-D fancy indexing; a copy when
    # not contiguous, which is read only here
    flat = simplices.reshape(-1)
    for start in range(0, len(rows), CHUNK // 3):
        r = rows[start : start + CHUNK // 3]
        nb = neighbors[start : start + CHUNK // 3] if inset is None else neighbors[r]  # rows = all: a slice
        # each edge once: from the lower-numbered triangle, or from the only one of the pair in rows
        keep = (nb >= 0) & ((nb > r[:, None]) if inset is None else ((nb > r[:, None]) | ~inset[np.maximum(nb, 0)]))
        e = np.flatnonzero(keep)  # row-major: as np.nonzero lists them
        rr, i = np.divmod(e, 3)
        t, u = r[rr], nb.reshape(-1)[e]
        at = 3 * t
        p, a, b = flat[at + i], flat[at + _NEXT[i]], flat[at + _NEXT[_NEXT[i]]]
        u3 = 3 * u
        q = flat[u3].astype(np.int64) + flat[u3 + 1] + flat[u3 + 2] - a - b  # u's corner off the edge
        flip = np.flatnonzero(_wants_flip(points, x, y, p, a, b, q))
        t, i, u = t[flip], i[flip], u[flip]
        j = np.argmax(neighbors[u] == t[:, None], axis=1)
        for store, part in zip(found, (t, i, u, j)):
            store.append(part)
    return tuple(np.concatenate(s) if s else np.zeros(0, dtype=np.intp) for s in found)


def _incircle(points, a, b, c, d):
    """Shewchuk's in-circle determinant of sites ``a, b, c`` (counter-clockwise) and ``d``
    (positive when d is inside their circle), on coordinates relative to d, and its permanent."""
    # the two coordinates as contiguous columns, gathered one by one: the same differences as of
    # the (n, 2) rows, without their strided views (half of the function's cost on 10⁶ sites)
    px, py = points[:, 0], points[:, 1]
    dx, dy = px[d], py[d]
    adx, ady = px[a] - dx, py[a] - dy
    bdx, bdy = px[b] - dx, py[b] - dy
    cdx, cdy = px[c] - dx, py[c] - dy
    alift, blift, clift = adx * adx + ady * ady, bdx * bdx + bdy * bdy, cdx * cdx + cdy * cdy
    bc, cb = bdx * cdy, cdx * bdy
    ca, ac = cdx * ady, adx * cdy
    ab, ba = adx * bdy, bdx * ady
    det = alift * (bc - cb) + blift * (ca - ac) + clift * (ab - ba)
    permanent = (np.abs(bc) + np.abs(cb)) * alift + (np.abs(ca) + np.abs(ac)) * blift + (np.abs(ab) + np.abs(ba)) * clift
    return det, permanent


def _wants_flip(points, x, y, p, a, b, q) -> np.ndarray:
    """Whether the quad of triangles (p, a, b) and (q, b, a) wants the diagonal p–q."""
    det, permanent = _incircle(points, p, a, b, q)
    near = np.abs(det) <= 1e3 * TIE * permanent
    want = det > 1e3 * TIE * permanent  # q clearly inside p, a, b's circle: not Delaunay
    if near.any():
        k = np.flatnonzero(near)
        quad = np.stack([p[k], a[k], b[k], q[k]], axis=1)  # (m, 4) in the order det was taken
        # the four in rank order (lexicographic (x, y)), so every listing of the quad computes alike
        order = _rank_order(x, y, quad)
        ranked = np.take_along_axis(quad, order, axis=1)
        d, perm = _incircle(points, ranked[:, 0], ranked[:, 1], ranked[:, 2], ranked[:, 3])
        # the determinant alternates under a permutation of its sites: back to (p, a, b; q)'s sign
        d = d * _parity(order)
        tie = np.abs(d) <= TIE * perm
        # a tie keeps the diagonal incident to the quad's lowest-ranked site: flip when it is p or q
        lowest = order[:, 0]
        want[k] = np.where(tie, (lowest == 0) | (lowest == 3), d > 0)
    if want.any():
        k = np.flatnonzero(want)
        want[k] = _convex(points, p[k], a[k], b[k], q[k])
    return want


def _rank_order(x, y, quad):
    """Per row of ``quad`` (m, 4), the argsort of its sites by (x, then y)."""
    qx, qy = x[quad], y[quad]
    # sorted by x, then y, along each row (the four are distinct sites, so the order is strict):
    # the same as ranking each among the four by the pairwise comparisons, 7 × cheaper
    return np.lexsort((qy, qx), axis=-1)


def _parity(order) -> np.ndarray:
    """+1 for even, -1 for odd permutations (rows of ``order``), by counting inversions."""
    inversions = np.zeros(len(order), dtype=int)
    for s in range(4):
        for t in range(s + 1, 4):
            inversions += order[:, s] > order[:, t]
    return np.where(inversions % 2, -1.0, 1.0)


def _convex(points, p, a, b, q) -> np.ndarray:
    """Whether the flipped triangles (p, a, q) and (q, b, p) are counter-clockwise and not flat."""
    ok = np.ones(len(p), dtype=bool)
    for u, v, w in ((p, a, q), (q, b, p)):
        e1, e2 = points[v] - points[u], points[w] - points[u]
        doubled = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
        e3 = points[w] - points[v]
        longest = np.maximum.reduce([(e * e).sum(axis=1) for e in (e1, e2, e3)])
        ok &= doubled > FLAT * longest
    return ok


def _independent(t, i, u, j, ntri):
    """A subset of the edges no two of which share a triangle (each flip rewrites both of its
    triangles): an edge is kept when it is the first listed for both of them."""
    first = np.full(ntri, len(t), dtype=np.intp)
    e = np.arange(len(t))
    np.minimum.at(first, t, e)
    np.minimum.at(first, u, e)
    keep = (first[t] == e) & (first[u] == e)
    return t[keep], i[keep], u[keep], j[keep]


def _flip(simplices, neighbors, t, i, u, j) -> None:
    """Flip the edges (t's opposite its vertex i, u's opposite j), none sharing a triangle.

    t = (p, a, b) and u = (q, b, a) counter-clockwise become t = (p, a, q), u = (q, b, p).
    """
    p, a, b = simplices[t, i], simplices[t, (i + 1) % 3], simplices[t, (i + 2) % 3]
    q = simplices[u, j]
    n_bp, n_pa = neighbors[t, (i + 1) % 3], neighbors[t, (i + 2) % 3]  # across b–p, p–a
    n_aq, n_qb = neighbors[u, (j + 1) % 3], neighbors[u, (j + 2) % 3]  # across a–q, q–b
    simplices[t] = np.stack([p, a, q], axis=1)
    simplices[u] = np.stack([q, b, p], axis=1)
    neighbors[t] = np.stack([n_aq, u, n_pa], axis=1)
    neighbors[u] = np.stack([n_bp, t, n_qb], axis=1)
    # the triangles beyond a–q and b–p now face t and u. Such a triangle may itself have been
    # flipped in this pass, its side (a–q or b–p: never a diagonal) moving to its partner,
    # whose row then holds the old reference
    partner = np.full(len(simplices), -1, dtype=np.intp)
    partner[t], partner[u] = u, t
    for outer, old, new in ((n_aq, u, t), (n_bp, t, u)):
        has = outer >= 0
        outer, old, new = outer[has], old[has], new[has]
        moved = ~(neighbors[outer] == old[:, None]).any(axis=1)
        outer[moved] = partner[outer[moved]]
        slot = np.argmax(neighbors[outer] == old[:, None], axis=1)
        neighbors[outer, slot] = new
