r"""``linear-lsq``: gradients from the least-squares plane through each site and its neighbours.

At site :math:`i` with Delaunay neighbours :math:`j \in N(i)`, offsets
:math:`d_j = p_j - p_i` and differences :math:`\delta_j = z_j - z_i`, the gradient :math:`g_i`
minimises

.. math::

    \sum_{j \in N(i)} w_j \,(\delta_j - g_i \cdot d_j)^2, \qquad w_j = 1 / |d_j|^2,

the plane through :math:`(p_i, z_i)` that best fits the neighbours. The weights make every
neighbour's difference quotient count equally, so one far neighbour does not dominate. The
normal equations are 2 × 2 per site, :math:`(\sum w d d^T)\, g = \sum w \delta d`, solved in
closed form for all sites at once. The matrix is non-singular: every site of a triangulation
has at least two neighbours that are not collinear with it.

The fit is exact when the data lie on a plane and first-order accurate otherwise. It
estimates no second derivatives, so it returns ``hessians=None``, as the estimator contract
allows. Works, like every estimator, in the triangulation's unit coordinates.
"""

from __future__ import annotations

import numpy as np


def plane_fit_gradients(triangulation, z: np.ndarray) -> tuple[np.ndarray, None]:
    """Per-site gradients (n, 2) in unit coordinates, and ``None`` for the Hessians."""
    points = np.asarray(triangulation.unit_points, dtype=float)
    z = np.asarray(z, dtype=float)
    indptr, indices = triangulation.vertex_neighbors
    n = len(points)
    site = np.repeat(np.arange(n), np.diff(indptr))  # row i of the CSR, once per neighbour
    d = points[indices] - points[site]
    delta = z[indices] - z[site]
    w = 1.0 / np.einsum("ij,ij->i", d, d)

    def total(values: np.ndarray) -> np.ndarray:
        return np.bincount(site, weights=w * values, minlength=n)

    sxx, sxy, syy = total(d[:, 0] ** 2), total(d[:, 0] * d[:, 1]), total(d[:, 1] ** 2)
    bx, by = total(d[:, 0] * delta), total(d[:, 1] * delta)
    det = sxx * syy - sxy**2
    gradients = np.column_stack([(syy * bx - sxy * by) / det, (sxx * by - sxy * bx) / det])
    return gradients, None
