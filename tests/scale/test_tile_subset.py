"""Less work per tile, the same raster: ``engine.bezier.build_on`` (a control net built on
some triangles only evaluates there exactly as the full net does; tiles build only the
triangles that hold their nodes) and one scan of a tile's nodes (the certificate's, reused)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import engine.tiled as tiled
from engine import bezier
from engine.locate import Locator
from engine.triangulation import triangulate
from scale_data import random_points

BUILDS = {"bezier": bezier.build_bezier, "bezier-c1": bezier.build_bezier_c1, "clough-tocher": bezier.build_clough_tocher}
EVALUATE = {"bezier": bezier.evaluate_bezier, "bezier-c1": bezier.evaluate_bezier_c1,
            "clough-tocher": bezier.evaluate_clough_tocher}
VALUES = {"bezier": bezier.values_bezier, "bezier-c1": bezier.values_bezier_c1, "clough-tocher": bezier.values_clough_tocher}


def surface_data(n: int, seed: int):
    rng = np.random.default_rng(seed)
    x, y = rng.random((2, n))
    tri = triangulate(x, y)
    z = np.sin(3 * x) + y * y
    gradients = rng.normal(size=(n, 2))
    return rng, tri, z, gradients


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(4, 300), seed=st.integers(0, 2**31), scheme=st.sampled_from(sorted(BUILDS)),
       share=st.floats(0.05, 1.0))
def test_property_subset_net_evaluates_exactly_as_the_full_net(n, seed, scheme, share):
    rng, tri, z, gradients = surface_data(n, seed)
    full = BUILDS[scheme](tri, z, gradients)
    chosen = rng.permutation(tri.ntriangles)[: max(1, int(share * tri.ntriangles))]
    part = bezier.build_on(scheme, tri, z, gradients, chosen)
    # the chosen rows, in increasing order, are the full net's, bit for bit; no other row is held
    np.testing.assert_array_equal(part.triangles, np.unique(chosen))
    np.testing.assert_array_equal(part.net.ordinates, full.ordinates[np.unique(chosen)])
    np.testing.assert_array_equal(part.net.slopes, full.slopes[np.unique(chosen)])
    # scattered points in the chosen triangles (corners, edges and insides), values and gradients
    simplex = rng.choice(chosen, size=200)
    bary = rng.dirichlet(np.ones(3), size=200)
    bary[:10] = np.eye(3)[rng.integers(0, 3, 10)]
    bary[10:20, rng.integers(0, 3)] = 0.0
    bary[10:20] /= bary[10:20].sum(axis=1, keepdims=True)
    np.testing.assert_array_equal(bezier.values_on(scheme, part, simplex, bary), VALUES[scheme](full, tri, simplex, bary))
    for a, b in zip(bezier.evaluate_on(scheme, part, simplex, bary), EVALUATE[scheme](full, tri, simplex, bary)):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("scheme", sorted(BUILDS))
def test_grid_nodes_in_runs_of_one_triangle_evaluate_exactly_as_on_the_full_net(scheme):
    """Grid nodes reach ``values`` grouped by triangle (the power-form path): build only the
    triangles the scan meets, and every node's value is the full net's."""
    _, tri, z, gradients = surface_data(400, 7)
    axis = np.linspace(-0.45, 0.45, 120)
    chunks = list(Locator(tri).scan_grid(axis, axis))
    used = np.unique(np.concatenate([simplex for _, simplex, _ in chunks]))
    assert len(used) < tri.ntriangles  # the grid misses some triangles: a real subset
    full = BUILDS[scheme](tri, z, gradients)
    part = bezier.build_on(scheme, tri, z, gradients, used)
    for _, simplex, bary in chunks:
        np.testing.assert_array_equal(bezier.values_on(scheme, part, simplex, bary), VALUES[scheme](full, tri, simplex, bary))
        for a, b in zip(bezier.evaluate_on(scheme, part, simplex, bary), EVALUATE[scheme](full, tri, simplex, bary)):
            np.testing.assert_array_equal(a, b)


def test_points_outside_the_built_triangles_are_refused_not_a_value():
    _, tri, z, gradients = surface_data(50, 3)
    part = bezier.build_on("bezier-c1", tri, z, gradients, [0, 0, 2])  # repeats allowed
    assert len(part.triangles) == 2 and part.net.ntriangles == 2
    bary = np.full((2, 3), 1 / 3)
    assert np.isfinite(bezier.values_on("bezier-c1", part, np.array([0, 2]), bary)).all()
    with pytest.raises(ValueError, match=r"1 point\(s\) in triangles the net was not built on \(triangle 1\)"):
        bezier.values_on("bezier-c1", part, np.array([0, 1]), bary)
    with pytest.raises(ValueError, match="must lie in"):
        bezier.evaluate_on("bezier-c1", part, np.array([0, tri.ntriangles]), bary)
    with pytest.raises(ValueError, match="not a bezier control net"):
        bezier.values_on("bezier", part, np.array([0]), bary[:1])
    with pytest.raises(ValueError, match="not a bezier-c1 control net"):  # the scheme's own evaluation refuses it
        bezier.values_bezier_c1(part, tri, np.array([0]), bary[:1])


def test_only_the_corners_gradients_are_read():
    _, tri, z, gradients = surface_data(60, 4)
    chosen = np.arange(0, tri.ntriangles, 3)
    garbled = gradients.copy()
    elsewhere = np.setdiff1d(np.arange(tri.npoints), tri.triangles[chosen])
    assert len(elsewhere)
    garbled[elsewhere] = 1e6
    a = bezier.build_on("clough-tocher", tri, z, gradients, chosen)
    b = bezier.build_on("clough-tocher", tri, z, garbled, chosen)
    np.testing.assert_array_equal(a.net.ordinates, b.net.ordinates)


@pytest.mark.parametrize("triangles, message", [
    ([-1], "must lie in"), ([10**6], "must lie in"), (np.array([0.5]), "1-D array of indices"),
    (np.zeros((2, 2), dtype=int), "1-D array of indices"),
])
def test_triangles_that_are_not_indices_of_the_triangulation_are_refused(triangles, message):
    _, tri, z, gradients = surface_data(20, 1)
    with pytest.raises(ValueError, match=message):
        bezier.build_on("bezier", tri, z, gradients, triangles)


def test_an_unknown_scheme_is_refused_naming_the_ones_available():
    _, tri, z, gradients = surface_data(20, 1)
    with pytest.raises(ValueError, match="no subset build for scheme 'mine'; available: bezier, bezier-c1"):
        bezier.build_on("mine", tri, z, gradients, [0])


@pytest.mark.parametrize("scheme", sorted(BUILDS))
def test_tiles_build_only_the_triangles_holding_nodes_and_match_the_global_raster(monkeypatch, scheme):
    import engine

    built, real = [], bezier.build_on

    def spy(name, tri, z, gradients, triangles):
        built.append((len(np.unique(triangles)), tri.ntriangles))
        return real(name, tri, z, gradients, triangles)

    monkeypatch.setattr(bezier, "build_on", spy)
    x, y, z = random_points(4000, seed=21)
    dem = tiled.grid((x, y, z), cell=0.01, tile=40, scheme=scheme)
    values = dem.values
    assert len(built) == 9  # every tile of the 3 x 3, on the default (weighted) estimator
    assert sum(b for b, _ in built) < 0.8 * sum(t for _, t in built)
    reference = engine.reconstruct(x, y, z, scheme=scheme).grid(dem.x.values, dem.y.values)
    np.testing.assert_array_equal(np.isnan(values), np.isnan(reference))
    inside = ~np.isnan(reference)
    np.testing.assert_allclose(values[inside], reference[inside], rtol=1e-9, atol=1e-9 * np.abs(reference[inside]).max())


@pytest.mark.parametrize("scheme", sorted(BUILDS))
@pytest.mark.parametrize("flip", [(False, True), (True, False), (True, True), (False, False)])
def test_a_grid_from_the_certificates_scan_equals_surface_grid_bit_for_bit(scheme, flip):
    import engine

    x, y, z = random_points(500, seed=8)
    surf = engine.reconstruct(x, y, z, scheme=scheme)
    xs, ys = np.linspace(-0.05, 1.05, 37), np.linspace(-0.05, 1.05, 23)  # nodes outside the hull too
    xs, ys = (xs[::-1] if flip[0] else xs), (ys[::-1] if flip[1] else ys)
    ux, uy = surf.triangulation.normalization.to_unit(xs, ys)
    scan = list(surf._locator.scan_grid(np.sort(ux), np.sort(uy)))
    expected = surf.grid(xs, ys)
    assert np.isnan(expected).any() and np.isfinite(expected).any()
    np.testing.assert_array_equal(surf.grid_located(scan, xs, ys), expected)


def test_a_tile_scans_its_grid_once(monkeypatch):
    """The certificate's scan of the nodes is the grid's: one scan a tile (a second one was 4 %
    of a 256² tile), and the raster is still the global one."""
    import engine
    from engine.locate import Locator

    scans, real = [], Locator.scan_grid

    def spy(self, xs, ys):
        scans.append(len(xs) * len(ys))
        return real(self, xs, ys)

    monkeypatch.setattr(Locator, "scan_grid", spy)
    x, y, z = random_points(3000, seed=9)
    dem = tiled.grid((x, y, z), cell=0.01, tile=50)
    values = dem.values
    assert len(scans) == 4  # 2 x 2 tiles, each certified at its first halo
    monkeypatch.setattr(Locator, "scan_grid", real)
    reference = engine.reconstruct(x, y, z).grid(dem.x.values, dem.y.values)
    np.testing.assert_array_equal(np.isnan(values), np.isnan(reference))
    inside = ~np.isnan(reference)
    np.testing.assert_allclose(values[inside], reference[inside], rtol=1e-9, atol=1e-9 * np.abs(reference[inside]).max())


def test_the_tiles_worker_processes_run_one_blas_thread_each():
    """Two workers on two cores: OpenBLAS's own threads in each (its default, one per core)
    would spin on the other worker's core after every BLAS call; ``local.processes`` starts the
    workers with one (unless the user set ``OPENBLAS_NUM_THREADS``)."""
    import os

    import dask

    from engine.tiled import local

    if "OPENBLAS_NUM_THREADS" in os.environ and os.environ["OPENBLAS_NUM_THREADS"] != "1":
        pytest.skip("the user's own OPENBLAS_NUM_THREADS is kept")
    with local.processes(1):
        pid, seen = dask.compute(dask.delayed(_worker_blas)())[0]
    assert pid != os.getpid() and seen == "1"


def _worker_blas():
    import os

    return os.getpid(), os.environ.get("OPENBLAS_NUM_THREADS")


def test_a_surface_on_a_subset_net_grids_its_triangles_and_refuses_the_others():
    import engine

    x, y, z = random_points(300, seed=5)
    surf = engine.reconstruct(x, y, z, estimator="cubic", scheme="bezier-c1")
    xs, ys = np.linspace(0.3, 0.6, 25), np.linspace(0.6, 0.35, 19)  # a descending axis too
    expected, wider = surf.grid(xs, ys), surf.grid(np.linspace(0, 1, 30), np.linspace(0, 1, 30))
    ux, uy = surf.triangulation.normalization.to_unit(xs, ys)
    used = np.unique(np.concatenate([s for _, s, _ in surf._locator.scan_grid(np.sort(ux), np.sort(uy))]))
    surf._net = bezier.build_on("bezier-c1", surf.triangulation, surf._z, surf._unit_gradients, used)
    np.testing.assert_array_equal(surf.grid(xs, ys), expected)
    with pytest.raises(ValueError, match="triangles the net was not built on"):
        surf.grid(np.linspace(0, 1, 30), np.linspace(0, 1, 30))
    assert np.isfinite(wider).any()


def _refaults_of_tile_like_temporaries() -> int:
    """Minor page faults of five cycles of 4–30 MiB temporaries, freed in a different order
    than allocated (as a tile's are), after one cycle to warm up."""
    import resource

    def cycle():
        a = np.ones(30 << 17)
        b = np.ones(16 << 17)
        del a
        c, d = np.ones(24 << 17), np.ones(4 << 17)
        del b, c, d

    cycle()
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(5):
        cycle()
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before


def test_the_tiles_worker_processes_keep_freed_temporaries_mapped():
    """A tile worker keeps its freed temporaries for the next tile (local._keep_freed_memory):
    the same allocations fault no pages in again, where a process with glibc's defaults (the
    control: a fresh interpreter) faults hundreds."""
    import platform
    import subprocess
    import sys

    import dask

    from engine.tiled import local

    if platform.libc_ver()[0] != "glibc":
        pytest.skip("the setting is glibc's")
    control = subprocess.run([sys.executable, "-c", "import test_tile_subset as t; print(t._refaults_of_tile_like_temporaries())"],
                             capture_output=True, text=True, check=True, cwd=Path(__file__).parent)
    with local.processes(1):
        in_worker = dask.compute(dask.delayed(_refaults_of_tile_like_temporaries)())[0]
    assert int(control.stdout) > 200 and in_worker < 20
