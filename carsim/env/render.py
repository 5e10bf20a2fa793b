"""Frames of the environment: the MuJoCo car model at the true pose, off-screen (EGL)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from carsim.kinematics import CarState
from carsim.plant import Plant
from carsim.render.gl import mujoco, open_renderer, require_mujoco
from carsim.render.qpos import qpos_from_states
from carsim.render.scene import DEFAULT_MODEL_PATH, add_geom

#: The chase camera's distance in wheelbases, its elevation [deg] and the height it looks
#: at [m].
CAMERA_WHEELBASES = 5.0
CAMERA_ELEVATION = -30.0
LOOKAT_HEIGHT = 0.1
#: Radius of a preview ball [m] and its colour (RGBA).
PREVIEW_BALL_RADIUS = 0.05
PREVIEW_RGBA = (1.0, 1.0, 1.0, 1.0)


class EnvRenderer:
    """Draws the car of ``plant``: the MuJoCo plant's own model and data, or, for a plant
    without them (kinematic, single-track), the shipped car model posed at the true state.

    Parameters
    ----------
    plant : Plant
        The environment's plant.
    width, height : int
        Frame size [px].
    """

    def __init__(self, plant: Plant, width: int, height: int) -> None:
        require_mujoco()
        model: Any = getattr(plant, "model", None)
        data: Any = getattr(plant, "data", None)
        self._posed = model is None or data is None
        if self._posed:
            model = mujoco.MjModel.from_xml_path(str(DEFAULT_MODEL_PATH))
            data = mujoco.MjData(model)
        self._model: Any = model
        self._data: Any = data
        self._renderer: Any = open_renderer(model, width, height)
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FREE

    def frame(self, truth: CarState, preview: np.ndarray, wheelbase: float) -> np.ndarray:
        """The car at ``truth`` with the preview positions ``preview`` [m], shape (K, 2);
        (H, W, 3) uint8."""
        if self._posed:
            state = np.array([[truth.x, truth.y, truth.theta, truth.psi]])
            self._data.qpos[:] = qpos_from_states(state)[0]
            mujoco.mj_kinematics(self._model, self._data)
        cam = self._cam
        cam.lookat[:] = (truth.x, truth.y, LOOKAT_HEIGHT)
        cam.distance = CAMERA_WHEELBASES * wheelbase
        cam.azimuth = math.degrees(truth.theta)
        cam.elevation = CAMERA_ELEVATION
        self._renderer.update_scene(self._data, camera=cam)
        r = PREVIEW_BALL_RADIUS
        for px, py in preview.tolist():
            add_geom(self._renderer.scene, mujoco.mjtGeom.mjGEOM_SPHERE, (r, r, r),
                     np.array([px, py, r]), np.eye(3), PREVIEW_RGBA)
        return np.array(self._renderer.render(), dtype=np.uint8)

    def close(self) -> None:
        """Free the GL context (a second call does nothing)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
