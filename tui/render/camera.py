r"""The orthographic camera of the 3-D views, with MATLAB's ``view(az, el)`` convention.

MATLAB's ``viewmtx(az, el)`` (and so the paper's Fig. 5/6 pictures) maps a point
:math:`p = (x, y, z)` of the plot box to

.. math::

    \begin{pmatrix} u \\ v \\ d \end{pmatrix} =
    \begin{pmatrix}
        \cos a            & \sin a            & 0      \\
        -\sin e \sin a    & \sin e \cos a     & \cos e \\
        \cos e \sin a     & -\cos e \cos a    & \sin e
    \end{pmatrix} p

with azimuth :math:`a` measured counter-clockwise about :math:`z` from the negative
:math:`y` axis and elevation :math:`e` above the :math:`xy` plane. :math:`u` runs to the right
of the screen, :math:`v` up, and :math:`d` towards the viewer: of two points on one line of
sight, the one with the larger :math:`d` hides the other. The default view
``az = -37.5°, el = 30°`` puts the viewer at negative :math:`x` and :math:`y`, above the data,
so the corner :math:`(x_{min}, y_{min})` is nearest.

Before projection the data are mapped into a plot box centred on the origin whose sides have
the ratio :data:`BOX_ASPECT` (MATLAB stretches each axis to fill its box the same way), so a
surface with z in millimetres and x, y in metres is still drawn at a readable height.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

#: MATLAB's default 3-D view
DEFAULT_AZIMUTH = -37.5
DEFAULT_ELEVATION = 30.0
#: relative side lengths of the plot box (x, y, z): a cube, as MATLAB's default 3-D axes
#: (``PlotBoxAspectRatio`` [1 1 1]); the height reads better in coarse terminal cells than
#: a flatter box
BOX_ASPECT = (1.0, 1.0, 1.0)
MIN_ZOOM, MAX_ZOOM = 0.25, 8.0
#: the zoom factors the app's + and - keys step through: the powers of 1.25 between the bounds,
#: rounded to three significant digits, and the bounds. A level is a short decimal, so the pane's
#: border writes the very factor ``bezsurf plot --zoom`` redraws (1.25**3 = 1.953125 was written
#: 1.95); and n presses out undo n presses in, at the bounds too (a product clipped at 8 did not)
ZOOM_LEVELS = (MIN_ZOOM, *(float(f"{1.25**k:.3g}") for k in range(-5, 10)), MAX_ZOOM)


@dataclass(frozen=True)
class Camera:
    """View direction and zoom of a 3-D view; immutable, so each change makes a new camera.

    >>> cam = Camera()
    >>> cam.rotated(15, 0).azimuth
    -22.5
    >>> Camera(elevation=85).rotated(0, 30).elevation
    90.0
    """

    azimuth: float = DEFAULT_AZIMUTH
    elevation: float = DEFAULT_ELEVATION
    zoom: float = 1.0
    #: keep the plot box's proportions on screen (MATLAB's ``axis vis3d``); by default the
    #: picture is stretched to fill the pane in both directions (MATLAB's stretch-to-fill)
    keep_aspect: bool = False
    #: shade ``surf`` with a headlight (Lambert + a little Phong highlight); off: height colour only
    lighting: bool = True

    def rotated(self, d_azimuth: float, d_elevation: float) -> "Camera":
        """Turn the viewpoint; azimuth wraps into (-180, 180], elevation stops at ±90."""
        azimuth = (self.azimuth + d_azimuth + 180.0) % 360.0 - 180.0
        if azimuth == -180.0:
            azimuth = 180.0
        elevation = float(np.clip(self.elevation + d_elevation, -90.0, 90.0))
        return replace(self, azimuth=azimuth, elevation=elevation)

    def zoomed(self, factor: float) -> "Camera":
        """Multiply the zoom by ``factor`` (kept within [0.25, 8])."""
        return replace(self, zoom=float(np.clip(self.zoom * factor, MIN_ZOOM, MAX_ZOOM)))

    def zoom_stepped(self, steps: int) -> "Camera":
        """Zoom ``steps`` levels of :data:`ZOOM_LEVELS` in (> 0) or out (< 0), stopping at the ends;
        a zoom between levels (``bezsurf plot --zoom 1.1``) goes first to the next level that way.

        >>> Camera().zoom_stepped(3).zoom, Camera(zoom=1.1).zoom_stepped(-1).zoom
        (1.95, 1.0)
        """
        levels = np.asarray(ZOOM_LEVELS)
        if steps >= 0:
            index = int(np.searchsorted(levels, self.zoom, side="right")) - 1 + steps
        else:
            index = int(np.searchsorted(levels, self.zoom, side="left")) + steps
        return replace(self, zoom=float(levels[min(max(index, 0), len(levels) - 1)]))

    def with_aspect_kept(self, keep: bool | None = None) -> "Camera":
        """Keep the box's proportions (``True``), stretch to fill (``False``); ``None`` toggles."""
        return replace(self, keep_aspect=(not self.keep_aspect) if keep is None else bool(keep))

    def with_lighting(self, on: bool | None = None) -> "Camera":
        """Turn the headlight on or off; ``None`` toggles."""
        return replace(self, lighting=(not self.lighting) if on is None else bool(on))

    def matrix(self) -> np.ndarray:
        """The 3x3 rotation ``[right; up; towards viewer]`` of MATLAB's ``viewmtx``."""
        a = np.radians(self.azimuth)
        e = np.radians(self.elevation)
        sa, ca, se, ce = np.sin(a), np.cos(a), np.sin(e), np.cos(e)
        return np.array(
            [
                [ca, sa, 0.0],
                [-se * sa, se * ca, ce],
                [ce * sa, -ce * ca, se],
            ]
        )

    def project(self, points: np.ndarray) -> np.ndarray:
        """Project plot-box points ``(..., 3)`` to ``(..., 3)`` = (u right, v up, depth to viewer).

        >>> p = Camera(azimuth=0, elevation=0).project(np.array([[1.0, 0, 0], [0, -1, 0], [0, 0, 1]]))
        >>> p.round(12).tolist()
        [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]
        """
        return np.asarray(points, dtype=float) @ self.matrix().T


def to_box(
    points: np.ndarray,
    bounds: tuple[float, float, float, float, float, float],
    aspect: tuple[float, float, float] = BOX_ASPECT,
) -> np.ndarray:
    """Map data points ``(..., 3)`` into the plot box centred on 0 with sides ``aspect``.

    ``bounds`` is ``(xmin, xmax, ymin, ymax, zmin, zmax)``; a flat axis (min == max) maps to 0.

    >>> to_box(np.array([[0.0, 0, 0], [1, 2, 3]]), (0, 1, 0, 2, 0, 3)).tolist()
    [[-0.5, -0.5, -0.5], [0.5, 0.5, 0.5]]
    """
    points = np.asarray(points, dtype=float)
    lo = np.array(bounds[0::2], dtype=float)
    hi = np.array(bounds[1::2], dtype=float)
    extent = hi - lo
    safe = np.where(extent > 0, extent, 1.0)
    unit = np.where(extent > 0, (points - lo) / safe - 0.5, 0.0)
    return unit * np.asarray(aspect, dtype=float)


def turning_bound(camera: Camera, aspect: tuple[float, float, float] = BOX_ASPECT) -> tuple[float, float, float]:
    r"""What the plot box covers on screen as it turns through every azimuth at ``camera``'s
    elevation: ``(half_width, v_low, v_high)`` in box units (u = 0 is the box's axis).

    A point at height :math:`z` and distance :math:`\rho` from the box's vertical axis turns on a
    circle whose orthographic image at elevation :math:`e` has :math:`|u| \le \rho` and
    :math:`z\cos e - \rho|\sin e| \le v \le z\cos e + \rho|\sin e|`, whatever the azimuth.
    Everything a 3-D view draws lies in the box, whose corners have the largest :math:`\rho`;
    and the views draw the box's floor and back walls up to its top edges, so at most
    azimuths the picture reaches this bound. Fitting it to the pane, instead of the picture's
    outline at this very azimuth, keeps the picture the same size while it turns, whatever
    the data.

    >>> turning_bound(Camera(elevation=90), (1.0, 1.0, 0.75))
    (0.7071067811865476, -0.7071067811865476, 0.7071067811865476)
    """
    half = np.asarray(aspect, dtype=float) / 2
    e = np.radians(camera.elevation)
    se, ce = abs(float(np.sin(e))), float(np.cos(e))
    r = float(np.hypot(half[0], half[1]))
    return r, float(-half[2] * ce - r * se), float(half[2] * ce + r * se)


def box_corners(aspect: tuple[float, float, float] = BOX_ASPECT) -> np.ndarray:
    """The eight corners (8, 3) of the plot box, index bits = (x high, y high, z high)."""
    half = np.asarray(aspect, dtype=float) / 2
    bits = np.array([[(i >> 2) & 1, (i >> 1) & 1, i & 1] for i in range(8)], dtype=float)
    return (bits * 2 - 1) * half
