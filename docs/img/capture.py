"""Make the pictures of docs/tui.md: each view drawn by the renderer, and the app itself.

Run from the repository's root (needs ``rsvg-convert``, Debian's librsvg2-bin)::

    python docs/img/capture.py

Each view is drawn by ``render_scene`` at 110 x 34 (what ``bezsurf plot VIEW --size 110x34``
prints), and the triplot of 2,000 Halton sites at 100 x 30, recorded by Rich as SVG; the app at 160 x 48 after ``1`` (trimesh) is saved by
``App.save_screenshot``. ``rsvg-convert`` turns the SVGs into PNGs.
"""

from __future__ import annotations

import asyncio
import html
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
OUT = ROOT / "docs" / "img"
VIEWS = ("triplot", "trimesh", "mesh", "surf", "contour")


_RUN = re.compile(r'<text([^>]*?) x="([0-9.]+)"([^>]*?) textLength="([0-9.]+)"([^>]*)>([^<]*)</text>')


def _one_per_cell(match: re.Match) -> str:
    """A text run as one ``<text>`` per character at its cell's x: rsvg ignores
    ``textLength``, so a run in a font whose braille glyphs are narrower than a cell
    ended short, and a label after braille dots moved left onto its neighbour."""
    before, x, middle, length, after, content = match.groups()
    chars = html.unescape(content)
    if not chars:
        return match.group(0)
    width = float(length) / len(chars)
    return "".join(f'<text{before} x="{float(x) + k * width:.1f}"{middle}{after}>{html.escape(ch)}</text>'
                   for k, ch in enumerate(chars) if not ch.isspace())


def to_png(svg: str, png: Path) -> None:
    """Rich's SVG (as ``App.save_screenshot`` writes it) to a PNG with ``rsvg-convert``,
    each character placed in its own cell (:func:`_one_per_cell`)."""
    svg = _RUN.sub(_one_per_cell, svg)
    with tempfile.NamedTemporaryFile("w", suffix=".svg", delete=False) as f:
        f.write(svg)
    subprocess.run(["rsvg-convert", f.name, "-o", str(png)], check=True)
    Path(f.name).unlink()


def _plot_png(view: str, built, size: tuple[int, int], title: str, png: Path) -> None:
    from rich.console import Console
    from rich.text import Text

    from tui.render.draw import render_scene
    from tui.render.pipeline import scene_for

    ansi = render_scene(scene_for(view, built), *size)
    with open("/dev/null", "w") as null:
        console = Console(record=True, width=size[0], file=null, color_system="truecolor", force_terminal=True)
        console.print(Text.from_ansi(ansi), end="", overflow="crop", no_wrap=True)
    to_png(console.export_svg(title=title), png)


def views(size: tuple[int, int] = (110, 34)) -> None:
    from tui.render.pipeline import build, load_data

    built = build(load_data("table1"), "franke")
    for view in VIEWS:
        _plot_png(view, built, size, f"bezsurf plot {view} --size {size[0]}x{size[1]}", OUT / f"view-{view}.png")
    # a dense triangulation, thinned to the pane
    dense = build(load_data("halton:2000"), "franke")
    _plot_png("triplot", dense, (100, 30), "bezsurf plot triplot --data halton:2000 --size 100x30",
              OUT / "view-triplot-2000.png")


async def app(size: tuple[int, int] = (160, 48), keys: tuple[str, ...] = ("1",)) -> None:
    sys.path.insert(0, str(ROOT / "tests" / "tui"))
    from tui_helpers import settle

    from tui.app import BezsurfApp

    bezsurf = BezsurfApp(show_timings=False)
    async with bezsurf.run_test(size=size) as pilot:
        await settle(pilot)
        for key in keys:
            await pilot.press(key)
            await settle(pilot)
        with tempfile.TemporaryDirectory() as tmp:
            path = bezsurf.save_screenshot(filename="app.svg", path=tmp)
            to_png(Path(path).read_text(), OUT / "app.png")


if __name__ == "__main__":
    views()
    asyncio.run(app())
