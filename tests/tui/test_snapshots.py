"""Snapshot tests of the app's main screens (pytest-textual-snapshot), grouped by screen.

Deterministic: fixed terminal sizes, no timing text (``show_timings=False``), and each
snapshot is taken only once both axes show their final pictures.
"""

from __future__ import annotations

from tui import BezsurfApp
from tui_helpers import ready, settle


def app(**kwargs) -> BezsurfApp:
    return BezsurfApp(show_timings=False, **kwargs)


def showing(axis1: str = "triplot", axis2: str = "surf", keys: tuple[str, ...] = ()):
    async def run_before(pilot) -> None:
        await ready(pilot)
        if keys:
            await pilot.press(*keys)
            await settle(pilot)
        assert (pilot.app.axis1.view, pilot.app.axis2.view) == (axis1, axis2)

    return run_before


class TestMainScreen:
    def test_triplot_and_surf_wide(self, snap_compare):
        assert snap_compare(app(), terminal_size=(200, 60), run_before=showing())

    def test_trimesh_and_mesh_wide(self, snap_compare):
        assert snap_compare(app(), terminal_size=(200, 60), run_before=showing("trimesh", "mesh", ("2", "m")))

    def test_contour_and_rotated_trimesh(self, snap_compare):
        keys = ("1", "c", "left", "left", "up")
        assert snap_compare(app(), terminal_size=(160, 48), run_before=showing("trimesh", "contour", keys))

    def test_narrow_terminal_stacks_the_axes(self, snap_compare):
        assert snap_compare(app(), terminal_size=(80, 24), run_before=showing())

    def test_cleared_axes(self, snap_compare):
        assert snap_compare(app(), terminal_size=(120, 40), run_before=showing("empty", "empty", ("x",)))


class TestDataDialog:
    def test_open_data_dialog(self, snap_compare, tmp_path):
        async def run_before(pilot) -> None:
            await ready(pilot)
            await pilot.press("o")
            await settle(pilot)
            await pilot.press(*"halton:500")
            await settle(pilot)

        # the tree lists the working directory: snapshot a fixed, empty one
        import os

        here = os.getcwd()
        os.chdir(tmp_path)
        try:
            assert snap_compare(app(), terminal_size=(120, 40), run_before=run_before)
        finally:
            os.chdir(here)
