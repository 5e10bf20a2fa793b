"""The two cameras, built as :class:`mujoco.MjvCamera` (independent of the XML's cameras).

``"chase"`` follows the car from behind and above at a three-quarter angle; its target and
heading are Gaussian-smoothed over the whole run (non-causal, hence without lag) so the
picture does not jitter when the car turns on the spot. ``"overview"`` is an orthographic
top-down map that fits the whole reference path, the trace, the ghost and the scenario's
marks into the part of the frame that no panel of the 2-D layer covers (the text panel and
events at the top, the legend and scale bar at the bottom, the inset and the strip chart
in a column at the right), so the panels never hide what the map shows.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.ndimage import gaussian_filter1d

from carsim.render.gl import mujoco
from carsim.render.scene import CarShape

# Chase camera: distance [m], elevation and azimuth offset from the car's heading [deg],
# Gaussian smoothing of target and heading [s of video time].
CHASE_DISTANCE = 5.0
CHASE_ELEVATION = -28.0
CHASE_AZIMUTH_OFFSET = -35.0
CHASE_SMOOTHING = 0.6
#: Height of the chase camera's target above the floor [m].
CHASE_TARGET_HEIGHT = 0.25
#: Headlight diffuse intensity per camera (the scene's 0.6 overexposes a top-down view).
HEADLIGHT_DIFFUSE = {"chase": 0.3, "overview": 0.05}
#: Overview camera: margin around the scene's bounding box, as a fraction of its size.
OVERVIEW_MARGIN = 0.06
#: Distance of the overview camera above its target [m] (orthographic: only the clip range).
OVERVIEW_DISTANCE = 50.0


class CameraRig:
    """Where a camera looks at every simulation time of one run.

    Parameters
    ----------
    name : {"chase", "overview"}
    width, height : int
        Frame size [px].
    speedup : float
        Simulation seconds per video second (the chase smoothing is in video time).
    t : ndarray, shape (N,)
        Logged times [s].
    xy, yaw : ndarray, shape (N, 2) and (N,)
        Rear-axle position [m] and unwrapped heading [rad] of the MuJoCo car.
    extra : sequence of ndarray, shape (M, 2)
        Other points the overview must show (the reference, the ghost's path) [m].
    shape : CarShape
        The car (its reach around the rear axle, its wheelbase).
    reserve_right : int
        Width [px] of a column at the right edge that the overview's map leaves free (for
        the inset and the strip chart); ignored when ``free`` is given.
    free : (left, top, right, bottom), optional
        The part of the frame [px] the overview fits its map into, away from every panel
        of the 2-D layer (:meth:`carsim.render.overlay.Overlay.free_rect`).
    """

    def __init__(self, name: str, width: int, height: int, speedup: float, t: np.ndarray,
                 xy: np.ndarray, yaw: np.ndarray, extra: Sequence[np.ndarray],
                 shape: CarShape, reserve_right: int = 0,
                 free: tuple[int, int, int, int] | None = None) -> None:
        self.name = name
        self.width, self.height = width, height
        #: Metres per pixel of the overview (0 for the chase camera, whose scale varies).
        self.m_per_px = 0.0
        #: Height of the overview's orthographic view [m].
        self.ortho_extent = 0.0
        self.ortho_center = np.zeros(2)
        if name == "overview":
            if free is None:
                free = (0, 0, max(width - reserve_right, width // 2), height)
            left, top, right, bottom = free
            map_w, map_h = max(right - left, width // 4), max(bottom - top, height // 4)
            allp = np.concatenate([*extra, xy])
            reach = float(np.max(np.abs(shape.body_pos[:2])) + np.max(shape.body_half))
            lo, hi = allp.min(axis=0) - reach, allp.max(axis=0) + reach
            size = hi - lo
            m_per_px = max(size[0] / map_w, size[1] / map_h) * (1.0 + 2.0 * OVERVIEW_MARGIN)
            self.ortho_extent = float(max(m_per_px * height, 2.0))
            self.m_per_px = self.ortho_extent / height
            # The map's centre at the centre of the free part (image right = world +x,
            # image down = world -y).
            fx, fy = 0.5 * (left + right), 0.5 * (top + bottom)
            self.ortho_center = 0.5 * (lo + hi) + self.m_per_px * np.array(
                [0.5 * width - fx, fy - 0.5 * height])
            return
        # Chase: smooth the car's centre and heading on a uniform grid of simulation time.
        span = float(t[-1] - t[0])
        n = max(2, min(20000, math.ceil(span / (0.02 * speedup)) + 1))
        grid = np.linspace(t[0], t[-1], n) if span > 0 else t[:1].repeat(2)
        heading = np.interp(grid, t, yaw)
        half = 0.5 * shape.wheelbase
        centre = np.column_stack([np.interp(grid, t, xy[:, i]) for i in range(2)])
        centre += half * np.column_stack([np.cos(heading), np.sin(heading)])
        if span > 0:
            sigma = CHASE_SMOOTHING * speedup / (grid[1] - grid[0])
            heading = gaussian_filter1d(heading, sigma, mode="nearest")
            centre = gaussian_filter1d(centre, sigma, axis=0, mode="nearest")
        self._grid, self._yaw, self._centre = grid, heading, centre

    def configure(self, model: mujoco.MjModel) -> None:
        """Field of view and headlight of the private model for this camera."""
        vis = model.vis
        if self.name == "overview":
            vis.global_.fovy = self.ortho_extent
        # The scene lights sum to more than 1 on up-facing surfaces (headlight 0.6 + sun 0.7
        # + ambient 0.3), which washes colours out from above; tone the headlight down.
        vis.headlight.diffuse[:] = np.minimum(vis.headlight.diffuse, HEADLIGHT_DIFFUSE[
            self.name])

    def project(self, xy: np.ndarray) -> np.ndarray:
        """Pixel coordinates (column, row) of world points ``xy`` (M, 2) [m] in the overview
        (orthographic, straight down: image right = +x, image up = +y)."""
        xy = np.asarray(xy, dtype=float)
        col = 0.5 * self.width + (xy[:, 0] - self.ortho_center[0]) / self.m_per_px
        row = 0.5 * self.height - (xy[:, 1] - self.ortho_center[1]) / self.m_per_px
        return np.column_stack([col, row])

    def pixel_sizes(self, fovy_deg: float) -> tuple[float, float]:
        """(metres per pixel at the car, pixels per radian of camera rotation).

        ``fovy_deg`` is the model's vertical field of view [deg]; the overview cannot
        rotate (0 pixels per radian).
        """
        if self.name == "overview":
            return self.m_per_px, 0.0
        fovy = math.radians(fovy_deg)
        return 2.0 * CHASE_DISTANCE * math.tan(0.5 * fovy) / self.height, self.height / fovy

    def place(self, cam: mujoco.MjvCamera, tq: float) -> None:
        """Point ``cam`` (a free camera) as at simulation time ``tq`` [s]."""
        if self.name == "overview":
            cam.orthographic = 1
            cam.lookat[:] = (*self.ortho_center, 0.0)
            cam.distance = OVERVIEW_DISTANCE
            cam.azimuth = 90.0
            cam.elevation = -90.0
            return
        grid = self._grid
        yaw = float(np.interp(tq, grid, self._yaw))
        cx = float(np.interp(tq, grid, self._centre[:, 0]))
        cy = float(np.interp(tq, grid, self._centre[:, 1]))
        cam.orthographic = 0
        cam.lookat[:] = (cx, cy, CHASE_TARGET_HEIGHT)
        cam.distance = CHASE_DISTANCE
        cam.azimuth = math.degrees(yaw) + CHASE_AZIMUTH_OFFSET
        cam.elevation = CHASE_ELEVATION
