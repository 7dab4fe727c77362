"""Colour maps for height colouring, and the fixed colours of the views, per light/dark theme.

Heights are coloured with a parula-like map (MATLAB's default since R2014b, so the pictures
read like the paper's Fig. 5-6): dark blue for low, through cyan and green, to yellow for high.
The map is stored as a few anchor colours and interpolated linearly; no matplotlib needed.
Colours are 24-bit RGB tuples; Textual and Rich reduce them to the nearest of 256 colours
when the terminal has no true colour.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

RGB = tuple[int, int, int]

# anchors of MATLAB's parula, sampled evenly from 0 to 1
_PARULA = np.array(
    [
        (0.2422, 0.1504, 0.6603),
        (0.2810, 0.3228, 0.9579),
        (0.1786, 0.5289, 0.9682),
        (0.0689, 0.6948, 0.8394),
        (0.2161, 0.7843, 0.5923),
        (0.6720, 0.7793, 0.2227),
        (0.9970, 0.7659, 0.2199),
        (0.9769, 0.9839, 0.0805),
    ]
)


def parula(t: np.ndarray) -> np.ndarray:
    """RGB in [0, 1], shape (..., 3), for ``t`` in [0, 1] (clipped; NaN gives the low end).

    >>> parula(np.array([0.0, 1.0])).round(4).tolist()
    [[0.2422, 0.1504, 0.6603], [0.9769, 0.9839, 0.0805]]
    """
    t = np.nan_to_num(np.clip(np.asarray(t, dtype=float), 0.0, 1.0), nan=0.0)
    grid = np.linspace(0.0, 1.0, len(_PARULA))
    return np.stack([np.interp(t, grid, _PARULA[:, c]) for c in range(3)], axis=-1)



@dataclass(frozen=True)
class Palette:
    """The fixed colours of the views for one background (dark or light)."""

    dark: bool
    line: RGB  # triangulation edges, trimesh wireframe
    site: RGB  # data sites
    axis: RGB  # 3-D box axes and ticks
    grid: RGB  # 3-D box back walls and their grid lines (dimmer than the axes)
    text: RGB | None  # tick labels; None = the terminal's default foreground

    def level_colors(self, t: np.ndarray) -> np.ndarray:
        """Colour-map colours (float RGB) for lines on this background: on a light background
        the bright end of the map is darkened so yellow lines stay readable."""
        rgb = parula(t)
        return rgb if self.dark else rgb * 0.78


DARK = Palette(dark=True, line=(102, 178, 255), site=(255, 96, 96), axis=(150, 150, 150), grid=(88, 88, 88),
               text=None)
LIGHT = Palette(dark=False, line=(0, 70, 170), site=(200, 0, 0), axis=(110, 110, 110), grid=(185, 185, 185),
                text=None)


def palette(dark: bool) -> Palette:
    """The palette for a dark (True) or light (False) background."""
    return DARK if dark else LIGHT
