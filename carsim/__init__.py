"""carsim: validate a dynamic-feedback-linearizing car controller in ideal kinematics and MuJoCo.

Importing carsim selects MuJoCo's headless EGL backend unless the user chose another one
(``MUJOCO_GL`` is read when ``mujoco`` is first imported, so it must be set before).
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
