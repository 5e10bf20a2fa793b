"""Test session setup: select MuJoCo's headless EGL backend before anything imports mujoco.

``MUJOCO_GL`` is read when ``mujoco`` is first imported; a test module that imports mujoco
before carsim would otherwise get the default (windowed) backend.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
