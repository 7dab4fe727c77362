"""The multiquadric stretched along a straight front (engine/multiquadric.py, "Straight fronts"):
when it is used, what it keeps (interpolation, exact quadratics, the chain rule, rotations) and
the accuracy it buys where the isotropic kernel rings across the gaps of clustered sites."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import engine
from engine import multiquadric
from engine.datasets import clustered
from engine.multiquadric import fit_multiquadric, front_direction

cliff = engine.functions()["cliff"]


def centred(x, y):
    """Sites about the origin, as the engine's unit coordinates are."""
    return np.column_stack([x, y]) - 0.5


def grid_inside(points, count=33):
    from scipy.spatial import Delaunay

    g = np.linspace(points.min(), points.max(), count)
    nodes = np.column_stack([a.ravel() for a in np.meshgrid(g, g)])
    return nodes[Delaunay(points).find_simplex(nodes) >= 0]


def isotropic(monkeypatch, points, z):
    """The fit as it was before the stretch (no anisotropy reaches an impossible bound)."""
    with monkeypatch.context() as patch:
        patch.setattr(multiquadric, "ANISOTROPY", 2.0)
        return fit_multiquadric(points, z)


def test_data_that_vary_in_all_directions_keep_the_isotropic_fit(monkeypatch):
    x, y = engine.datasets.halton(64)
    p, z = centred(x, y), engine.functions()["franke"](x, y)
    fit = fit_multiquadric(p, z)
    assert front_direction(fit.gradient(p))[0] < multiquadric.ANISOTROPY
    assert fit.metric is None
    reference = isotropic(monkeypatch, p, z)
    assert fit.shape == reference.shape and np.array_equal(fit.weights, reference.weights)


@pytest.mark.parametrize("seed", [3, 6, 14])
def test_a_straight_front_across_clustered_sites_is_stretched_and_rings_less(monkeypatch, seed):
    """RESULTS.md ("Coarse families", follow-up 8): on these draws of the clustered design the
    isotropic multiquadric was 1.62 x, 1.94 x and 1.57 x the best of auto's candidates on
    Franke's cliff (max error); stretched, its grid error is 0.25-0.32 x the isotropic one's."""
    x, y = clustered(60, seed)
    p, z = centred(x, y), cliff(x, y)
    fit, plain = fit_multiquadric(p, z), isotropic(monkeypatch, p, z)
    assert fit.metric is not None
    assert fit.loo_rms < plain.loo_rms
    nodes = grid_inside(p)
    truth = cliff(nodes[:, 0] + 0.5, nodes[:, 1] + 0.5)
    stretched_error, plain_error = np.abs(fit(nodes) - truth), np.abs(plain(nodes) - truth)
    assert stretched_error.max() < 0.6 * plain_error.max()
    assert np.sqrt(np.mean(stretched_error**2)) < 0.6 * np.sqrt(np.mean(plain_error**2))


def forced_stretch(points, z):
    """A stretched fit whatever its leave-one-out error (the isotropic one made to look worst)."""
    fit = fit_multiquadric(points, z)
    fit.loo_rms = np.inf
    stretched = multiquadric._stretched(fit, z)
    assert stretched.metric is not None
    return stretched


def test_a_stretched_fit_reproduces_quadratics_exactly():
    """The tail is quadratic in the stretched coordinates, so quadratic in the sites' own."""
    x, y = clustered(60, 2)
    p = centred(x, y)
    u = p[:, 0] - 0.8 * p[:, 1]  # one-directional: the anisotropy is 1

    def quadratic(q):
        s = q[:, 0] - 0.8 * q[:, 1]
        return 3 * s * s - 0.5 * s + 0.01 * q[:, 1] + 2.0

    z = 3 * u * u - 0.5 * u + 0.01 * p[:, 1] + 2.0
    fit = forced_stretch(p, z)
    nodes = grid_inside(p)
    assert np.max(np.abs(fit(nodes) - quadratic(nodes))) < 1e-9
    s = nodes[:, 0] - 0.8 * nodes[:, 1]
    exact = np.column_stack([6 * s - 0.5, -0.8 * (6 * s - 0.5) + 0.01])
    assert np.max(np.abs(fit.gradient(nodes) - exact)) < 1e-7


def test_a_stretched_fit_interpolates_and_its_derivatives_follow_the_chain_rule():
    x, y = clustered(60, 5)
    p = centred(x, y)
    fit = forced_stretch(p, cliff(x, y))
    assert np.max(np.abs(fit(p) - cliff(x, y))) < 1e-9
    at = np.random.default_rng(1).uniform(-0.4, 0.4, (20, 2))
    h = 1e-5
    steps = np.eye(2) * h
    numeric = np.column_stack([(fit(at + e) - fit(at - e)) / (2 * h) for e in steps])
    gradients, hessians = fit.derivatives(at)
    scale = np.abs(numeric).max()
    assert np.max(np.abs(fit.gradient(at) - numeric)) < 1e-6 * scale
    assert np.max(np.abs(gradients - numeric)) < 1e-6 * scale
    second = [(fit.gradient(at + e) - fit.gradient(at - e)) / (2 * h) for e in steps]
    numeric_hessians = np.column_stack([second[0][:, 0], second[0][:, 1], second[1][:, 1]])
    assert np.max(np.abs(hessians - numeric_hessians)) < 1e-5 * np.abs(numeric_hessians).max()


@settings(max_examples=12, deadline=None)
@given(angle=st.floats(0.0, 2 * np.pi))
def test_the_stretch_turns_with_the_data(angle):
    """Rotating the sites and the front together rotates the surface: the metric comes from the
    data's own gradients, not from the axes."""
    x, y = clustered(60, 3)
    p = centred(x, y)
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    z = cliff(x, y)
    fit, turned = fit_multiquadric(p, z), fit_multiquadric(p @ rotation.T, z)
    assert (fit.metric is None) == (turned.metric is None)
    nodes = grid_inside(p, 17)
    assert np.max(np.abs(turned(nodes @ rotation.T) - fit(nodes))) < 1e-6 * np.ptp(z)


def test_the_front_direction_does_not_depend_on_the_scale_of_the_gradients():
    gradients = np.array([[1.0, 0.9], [2.0, 2.1], [-1.0, -1.05], [0.5, 0.4]])
    anisotropy, vectors = front_direction(gradients)
    for scale in (1e-200, 1e200):
        scaled, turned = front_direction(gradients * scale)
        assert scaled == pytest.approx(anisotropy, rel=1e-12)
        np.testing.assert_allclose(np.abs(turned), np.abs(vectors), atol=1e-12)
    assert front_direction(np.zeros((5, 2)))[0] == 0.0  # flat data: nothing to stretch along
    assert front_direction(np.array([[np.inf, 0.0], [0.0, 1.0]]))[0] == 0.0
