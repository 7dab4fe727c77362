"""docs/img/capture.py's PNGs: each character in its own cell, whatever rsvg makes of the font.

rsvg-convert (librsvg 2.54) ignores SVG's ``textLength``, with which Rich's SVG export (and so
``App.save_screenshot``) sets each run of text to its cells' width; and DejaVu Sans Mono, the
``monospace`` fontconfig gives it for Rich's "Fira Code", has no braille, so the dots come from
DejaVu Sans, 14.6 px a character where a cell is 12.2. A run of braille drifted 2.4 px a cell:
20 cells of dots ended four cells late, and the labels after them moved. tmux shows the same
text aligned: the drift is the SVG renderer's, not the app's (measured with rsvg-convert 2.54.7
on 24 cells of U+2847: a step of 14.6 px instead of 12.2). ``capture.to_png`` writes one
``<text>`` per character at its cell's x, so no drift can add up; the test pins that down.
"""

import importlib.util
import shutil
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
CELLS = 24

pytestmark = pytest.mark.skipif(shutil.which("rsvg-convert") is None, reason="needs rsvg-convert (librsvg2-bin)")


def _capture():
    spec = importlib.util.spec_from_file_location("capture", ROOT / "docs" / "img" / "capture.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _dot_columns(svg: str, png: Path, convert) -> tuple[np.ndarray, float]:
    """x of the first lit pixel column of each braille character (one dot column each), and
    the cell width Rich laid the SVG out with."""
    import re

    import matplotlib.image as image

    convert(svg, png)
    pixels = image.imread(str(png))[..., :3].mean(axis=2)
    # white dots on Rich's dark window, in its lower half (the title bar and its buttons above)
    lit = pixels[pixels.shape[0] // 2:] > 0.65
    lit[:, :10] = lit[:, -10:] = False  # the window's edges
    cols = np.flatnonzero(lit.any(axis=0))
    starts = cols[np.r_[True, np.diff(cols) > 1]]
    cell = float(re.search(r'textLength="([0-9.]+)"', svg).group(1)) / CELLS
    return starts, cell


def _svg() -> str:
    from rich.console import Console
    from rich.text import Text

    console = Console(record=True, width=CELLS, file=open("/dev/null", "w"), color_system="truecolor",
                      force_terminal=True)
    console.print(Text("⡇" * CELLS, style="#ffffff"), end="")
    return console.export_svg(title="braille")


def test_each_braille_character_is_drawn_in_its_own_cell(tmp_path):
    capture = _capture()
    svg = _svg()
    starts, cell = _dot_columns(svg, tmp_path / "cells.png", capture.to_png)
    assert len(starts) == CELLS
    steps = np.diff(starts)
    assert np.all(np.abs(steps - cell) <= 1.5), steps  # one cell apart, none drifting

