"""Publication figures: every view to PNG and SVG, drawn headless, written atomically."""

from __future__ import annotations

import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import engine

pytest.importorskip("matplotlib")
from tui.render.figure import VIEWS, render_figure  # noqa: E402


@pytest.fixture(scope="module")
def franke_surface():
    x, y = engine.datasets.table1()
    f = engine.functions()["franke"]
    return engine.reconstruct(x, y, f(x, y)), f


def test_view_names_are_the_five_of_the_paper():
    assert VIEWS == ("triplot", "trimesh", "mesh", "surf", "contour")


@pytest.mark.parametrize("view", VIEWS)
def test_each_view_makes_a_nonblank_png(tmp_path, franke_surface, view):
    from matplotlib.image import imread

    surf, f = franke_surface
    out = render_figure(view, surf, f, tmp_path / f"{view}.png", grid=20)
    assert out == tmp_path / f"{view}.png"
    image = imread(out)
    assert image.shape[:2] == (960, 1280)
    ink = (image[..., :3] < 0.9).any(axis=-1).mean()  # share of pixels that are not white-ish
    assert 0.01 < ink < 0.9
    assert [p.name for p in tmp_path.iterdir()] == [f"{view}.png"]  # no temporary left


@pytest.mark.parametrize("view", VIEWS)
def test_each_view_makes_an_svg_with_its_title_as_text(tmp_path, franke_surface, view):
    surf, _ = franke_surface
    out = render_figure(view, surf, None, tmp_path / f"{view}.svg", grid=12, title=f"Fig. {view}")
    root = ET.parse(out).getroot()
    assert root.tag.endswith("svg")
    assert f"Fig. {view}" in out.read_text()  # fonts kept as text, editable in the paper


def test_camera_angles_change_3d_pictures(tmp_path, franke_surface):
    surf, f = franke_surface
    a = render_figure("surf", surf, f, tmp_path / "a.png", grid=12)
    b = render_figure("surf", surf, f, tmp_path / "b.png", grid=12, azimuth=60.0, elevation=10.0)
    c = render_figure("surf", surf, f, tmp_path / "c.png", grid=12)
    assert a.read_bytes() != b.read_bytes()
    assert a.read_bytes() == c.read_bytes()  # reproducible: no timestamps in the file


def test_data_surfaces_with_holes_outside_the_hull_draw(tmp_path):
    x, y = engine.datasets.uniform(40, seed=3)
    surf = engine.reconstruct(x, y, x * y)
    assert np.isnan(surf.grid(np.linspace(*surf.bounds[:2], 15), np.linspace(*surf.bounds[2:], 15))).any()
    for view in ("mesh", "surf", "contour", "trimesh"):
        render_figure(view, surf, None, tmp_path / f"{view}.png", grid=15)


def test_bad_requests_are_value_errors_and_write_nothing(tmp_path, franke_surface):
    surf, f = franke_surface
    with pytest.raises(ValueError, match="unknown view 'surface'; views: triplot, trimesh"):
        render_figure("surface", surf, f, tmp_path / "x.png")
    with pytest.raises(ValueError, match="must end in .png, .svg, .pdf"):
        render_figure("surf", surf, f, tmp_path / "x.jpg")
    with pytest.raises(ValueError, match="grid must be an integer of at least 2"):
        render_figure("surf", surf, f, tmp_path / "x.png", grid=1)
    assert list(tmp_path.iterdir()) == []


def test_missing_matplotlib_says_which_extra_to_install(tmp_path, franke_surface, monkeypatch):
    surf, f = franke_surface
    monkeypatch.setitem(sys.modules, "matplotlib.figure", None)
    with pytest.raises(ValueError, match=r"pip install 'bezsurf\[figures\]'"):
        render_figure("surf", surf, f, tmp_path / "x.png")
