"""The tiled raster's API: laziness, layout, refusals, and the small path without Dask."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import engine.tiled as tiled
from scale_data import random_points


def test_nodes_are_cell_centres_north_up_and_outside_the_hull_nan():
    x, y, z = random_points(400)
    dem = tiled.grid((x, y, z), cell=0.25, bounds=(-1.0, -1.0, 2.0, 2.0), tile=5)
    np.testing.assert_allclose(dem.x.values, -1.0 + (np.arange(12) + 0.5) * 0.25)
    np.testing.assert_allclose(dem.y.values, 2.0 - (np.arange(12) + 0.5) * 0.25)
    values = dem.values
    outside = (dem.x.values[None, :] < x.min()) | (dem.y.values[:, None] > y.max())
    assert np.isnan(values[np.broadcast_to(outside, values.shape)]).all()
    assert np.isfinite(values[4:8, 4:8]).all()  # the middle of the data


def test_the_raster_is_lazy_and_a_slice_computes_only_its_tiles(monkeypatch):
    from engine.tiled import tile as tile_module

    calls = []
    real = tile_module.tile_values

    def counting(*args, **kwargs):
        calls.append(args[3:5])
        return real(*args, **kwargs)

    monkeypatch.setattr(tiled, "tile_values", counting)
    x, y, z = random_points(800)
    dem = tiled.grid((x, y, z), cell=0.05, tile=5)  # 4 x 4 tiles
    assert calls == [] and dem.chunks == ((5, 5, 5, 5), (5, 5, 5, 5))
    corner = dem[:5, :5].compute()
    assert calls == [(0, 0)]
    assert corner.shape == (5, 5)


@pytest.mark.parametrize(
    "estimator, message",
    [("multiquadric", "fits all sites at once"), ("nonesuch", "unknown estimator")],
)
def test_estimators_that_cannot_be_tiled_are_refused(estimator, message):
    x, y, z = random_points(400)
    with pytest.raises(ValueError, match=message):
        tiled.grid((x, y, z), cell=0.1, estimator=estimator)


@pytest.mark.parametrize(
    "kwargs, message",
    [({"cell": 0}, "cell size"), ({"cell": 0.1, "bounds": (1, 0, 0, 1)}, "bounds"), ({"cell": 0.1, "tile": 0}, "tile")],
)
def test_bad_layouts_are_refused(kwargs, message):
    x, y, z = random_points(50)
    with pytest.raises(ValueError, match=message):
        tiled.grid((x, y, z), **kwargs)


def test_collinear_or_too_few_points_are_refused_before_any_tile():
    t = np.linspace(0, 1, 20)
    with pytest.raises(ValueError, match="collinear"):
        tiled.grid((t, 2 * t, t), cell=0.1)
    with pytest.raises(ValueError, match="at least 3"):
        tiled.grid((t[:2], t[:2], t[:2]), cell=0.1)


def test_reconstruct_and_grid_work_without_dask_or_xarray():
    code = (
        "import sys\n"
        "for name in ('dask', 'xarray', 'distributed', 'zarr', 'rioxarray'): sys.modules[name] = None\n"
        "import numpy as np, engine\n"
        "x, y = engine.datasets.halton(60)\n"
        "s = engine.reconstruct(x, y, x * y)\n"
        "print(np.isfinite(s.grid(np.linspace(0.2, 0.8, 5), np.linspace(0.2, 0.8, 5))).all())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "True"


@settings(max_examples=40, deadline=None)
@given(n=st.integers(3, 400), seed=st.integers(0, 2**31), offset=st.sampled_from([0.0, 5e5, 1e9]),
       extent=st.sampled_from([1e-6, 1.0, 1e6]), kind=st.sampled_from(["uniform", "disk", "line", "lattice"]))
def test_hull_candidates_keep_every_hull_vertex(n, seed, offset, extent, kind):
    """The octagon filter before Qhull drops only points inside the hull: the hull of the
    candidates is the hull of all the points, with the same vertices."""
    from scipy.spatial import ConvexHull, QhullError

    from engine.tiled.plan import hull_candidates

    rng = np.random.default_rng(seed)
    if kind == "uniform":
        u, v = rng.random((2, n))
    elif kind == "disk":
        angle, radius = rng.random((2, n)) * [[2 * np.pi], [1.0]]
        u, v = np.sqrt(radius) * np.cos(angle), np.sqrt(radius) * np.sin(angle)
    elif kind == "line":
        u = rng.random(n)
        v = 0.5 * u
    else:
        u, v = np.divmod(np.arange(n), 20)
        u, v = u / 20.0, v / 20.0
    x, y = offset + extent * u, offset + extent * v
    keep = hull_candidates(x, y)
    try:
        everything = set(map(tuple, np.column_stack([x, y])[ConvexHull(np.column_stack([x, y])).vertices]))
    except QhullError:
        return  # no area: summarize takes the two ends, and keeps every point as a candidate here
    candidates = np.column_stack([x[keep], y[keep]])
    assert everything == set(map(tuple, candidates[ConvexHull(candidates).vertices]))


def test_in_memory_input_a_tile_could_not_read_right_is_refused_by_name():
    x, y, z = random_points(300, seed=21)
    with pytest.raises(ValueError, match=r"z holds complex numbers; this takes real values"):
        tiled.grid((x, y, z + 1j * z), cell=0.1)  # a float cast dropped the imaginary part
    with pytest.raises(ValueError, match=r"z is a masked array with 1 masked value\(s\) \(at index 7\)"):
        tiled.grid((x, y, np.ma.masked_array(z, mask=np.arange(300) == 7)), cell=0.1)
    # a tile's indices are not the user's: a conflict is named by its position
    x, y, z = np.r_[x, x[:1]], np.r_[y, y[:1]], np.r_[z, z[:1] + 1]
    with pytest.raises(ValueError, match=rf"duplicate sites with different values at \(x, y\) = \({float(x[0])!r}, {float(y[0])!r}\)"):
        tiled.grid((x, y, z), cell=0.1).values


def test_bounds_in_the_order_of_surface_bounds_are_refused_not_a_raster_of_one_node():
    import engine

    rng = np.random.default_rng(8)
    x, y = rng.random((2, 200))
    surf = engine.reconstruct(x, y, x + y)
    # (xmin, xmax, ymin, ymax) read as (xmin, ymin, xmax, ymax): the unit square gave a 1 x 1 raster
    with pytest.raises(ValueError, match=r"XMIN < XMAX and YMIN < YMAX.*Surface\.bounds is \(xmin, xmax, ymin, ymax\)"):
        tiled.grid((x, y, x + y), cell=0.1, bounds=(0.0, 1.0, 0.0, 1.0))
    xmin, xmax, ymin, ymax = surf.bounds
    dem = tiled.grid((x, y, x + y), cell=0.1, bounds=(xmin, ymin, xmax, ymax))
    assert dem.shape == (np.ceil((ymax - ymin) / 0.1 - 1e-9), np.ceil((xmax - xmin) / 0.1 - 1e-9))


@pytest.mark.parametrize("offset, refused", [(1e15, True), (1e14, True), (1e13, False), (5e5, False), (1e9, False)])
def test_sites_too_few_doubles_across_are_refused_as_the_global_surface_refuses_them(offset, refused):
    """Regression: the tiles build their sites in the global frame without reconstruct's
    resolution check; 400 sites 4 across at 1e14 (255 doubles) gave a raster 2164 off data of
    range 5, where ``engine.reconstruct`` and ``bezsurf grid`` refused them. Now both refuse
    alike, with the same message; where the global surface is built, the raster equals it."""
    import engine

    rng = np.random.default_rng(0)
    u, v = rng.random((2, 400)) * 4
    x, y, z = offset + u, offset + v, np.sin(u) + v
    try:
        surf = engine.reconstruct(x, y, z)
    except ValueError as exc:
        assert refused
        with pytest.raises(ValueError, match="too coarse to resolve") as tiled_refusal:
            tiled.grid((x, y, z), cell=0.5, tile=4)
        assert str(tiled_refusal.value) == str(exc)
        return
    assert not refused
    dem = tiled.grid((x, y, z), cell=0.5, tile=4)
    expected = surf.grid(dem.x.values, dem.y.values)
    np.testing.assert_allclose(dem.values, expected, rtol=0, atol=1e-12 * np.nanmax(np.abs(expected)))
    assert np.array_equal(np.isnan(dem.values), np.isnan(expected))


def test_sites_just_off_a_line_at_an_offset_are_tiled_where_the_global_surface_is_built():
    """Regression (a tiled = global fuzz): 90 sites 3e-10 off a line 3e-3 long at 4.5e5 (about
    five doubles), which reconstruct triangulates, were "collinear" to the tiled path: the
    summary's Qhull saw them in user coordinates, judged flat against their magnitude, and kept
    only the two ends as the chunk's hull."""
    import engine
    from engine.tiled.plan import summarize

    rng = np.random.default_rng(112208)
    u = rng.random(90)
    v = 0.3 * u + 1e-7 * rng.standard_normal(90)
    turn = 2.373408115072896
    u, v = np.cos(turn) * u - np.sin(turn) * v, np.sin(turn) * u + np.cos(turn) * v
    extent = 10**-2.5179723704269703
    x, y, z = 4.5e5 + extent * u, 4.5e5 + extent * v, np.sin(3 * u) + v
    surface = engine.reconstruct(x, y, z, estimator="renka")
    assert len(summarize(x, y).hull_x) > 2
    dem = tiled.grid((x, y, z), cell=extent * max(np.ptp(u), np.ptp(v)) / 10, tile=2, estimator="renka")
    reference = surface.grid(dem.x.values, dem.y.values)
    np.testing.assert_array_equal(np.isnan(dem.values), np.isnan(reference))
    inside = ~np.isnan(reference)
    np.testing.assert_allclose(dem.values[inside], reference[inside], rtol=1e-9, atol=1e-12)
