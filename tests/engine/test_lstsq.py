"""engine.lstsq.solve_stacked: the stacked Householder solve against LAPACK, and its inputs kept."""

from __future__ import annotations

import numpy as np
import pytest

from engine.lstsq import solve_stacked


@pytest.mark.parametrize("count", [1, 2, 5])
def test_leaves_the_design_and_the_right_hand_sides_unchanged(count):
    """Regression: for a stack of one problem the solve wrote R over the caller's design (its
    moved axes were contiguous, so no copy was made), and lsq then took the reciprocal
    condition of that, which flipped its choice of neighbourhood under a rotation."""
    rng = np.random.default_rng(count)
    design, rhs, weights = rng.random((count, 9, 6)), rng.random((count, 9)), rng.random((count, 9))
    kept = design.copy(), rhs.copy(), weights.copy()
    solve_stacked(design, rhs, weights)
    solve_stacked(design, rhs)
    for before, after in zip(kept, (design, rhs, weights)):
        np.testing.assert_array_equal(after, before)


@pytest.mark.parametrize("count", [1, 3, 1500])  # 1500: two chunks
def test_matches_lapack_least_squares(count):
    rng = np.random.default_rng(0)
    design, rhs, weights = rng.random((count, 12, 6)), rng.random((count, 12)), rng.random((count, 12)) + 0.1
    coef, rcond = solve_stacked(design, rhs, weights)
    root = np.sqrt(weights)
    for i in range(0, count, max(1, count // 7)):
        expected = np.linalg.lstsq(design[i] * root[i, :, None], rhs[i] * root[i], rcond=None)[0]
        np.testing.assert_allclose(coef[i], expected, rtol=1e-9, atol=1e-12)
    assert np.all((rcond > 0) & (rcond <= 1))


@pytest.mark.parametrize("count", [1, 4, 1100])  # 1100: two chunks
def test_standard_errors_are_the_textbook_ones(count):
    """``spread=2``: the standard errors of the first two coefficients, σ̂ √((AᵀWA)⁻¹)_ii with
    σ̂² = ‖√w (A c − b)‖² / (rows of weight > 0 − k); padding rows (weight 0) are not counted."""
    rng = np.random.default_rng(count)
    design, rhs, weights = rng.random((count, 14, 5)), rng.random((count, 14)), rng.random((count, 14)) + 0.1
    weights[:, -3:] = 0.0  # padding
    coef, rcond, spread = solve_stacked(design, rhs, weights, spread=2)
    assert spread.shape == (count, 2)
    for i in range(0, count, max(1, count // 5)):
        a, b, w = design[i], rhs[i], weights[i]
        normal = np.linalg.inv(a.T @ (w[:, None] * a))
        residual = b - a @ coef[i]
        sigma2 = np.sum(w * residual**2) / (11 - 5)
        np.testing.assert_allclose(spread[i], np.sqrt(sigma2 * np.diag(normal)[:2]), rtol=1e-8)


def test_an_exact_fit_has_no_spread():
    """Data the columns reproduce leave only rounding in the residual: standard errors ~0."""
    rng = np.random.default_rng(1)
    design = rng.random((3, 10, 4))
    rhs = np.einsum("nmk,k->nm", design, [1.0, -2.0, 3.0, 0.5])
    _, _, spread = solve_stacked(design, rhs, spread=2)
    assert np.all(spread < 1e-12)


def test_a_weight_of_rounding_size_is_padding_for_the_standard_errors():
    """A neighbour tied with Renka's weight radius has a weight of rounding size or 0 as rounding
    falls (a rotation of co-circular sites flips it): both count as padding, so the standard
    errors, and the degree a fit keeps, do not move by a degree of freedom (matplotlib's
    rotation case moved them by 7 %)."""
    rng = np.random.default_rng(2)
    design, rhs, weights = rng.random((2, 12, 5)), rng.random((2, 12)), rng.random((2, 12)) + 0.1
    zero, tiny = weights.copy(), weights.copy()
    zero[:, -1], tiny[:, -1] = 0.0, 1e-30
    np.testing.assert_allclose(solve_stacked(design, rhs, tiny, spread=2)[2],
                               solve_stacked(design, rhs, zero, spread=2)[2], rtol=1e-12)
