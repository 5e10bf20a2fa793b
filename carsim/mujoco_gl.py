"""``mujoco``, imported with carsim's default OpenGL backend.

mujoco reads ``MUJOCO_GL`` once, when it is first imported, and picks its OpenGL backend
from it. carsim renders off-screen on machines without a display, so it asks for EGL
unless the user has chosen a backend. Every carsim module takes ``mujoco`` from here
(``from carsim.mujoco_gl import mujoco``): the default is set at the moment carsim first
imports mujoco, never by ``import carsim``. A program that imports mujoco itself before
carsim keeps mujoco's own choice (the render error then says so).
"""

import os

#: The backend asked for when ``MUJOCO_GL`` is unset: EGL renders without a display.
DEFAULT_MUJOCO_GL = "egl"

os.environ.setdefault("MUJOCO_GL", DEFAULT_MUJOCO_GL)

import mujoco  # noqa: E402  (after MUJOCO_GL is set: mujoco reads it at import)

__all__ = ["DEFAULT_MUJOCO_GL", "mujoco"]
