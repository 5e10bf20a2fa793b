"""Watch a run live in MuJoCo's passive viewer (``carsim run NAME --viewer``).

:class:`ViewedPlant` wraps the MuJoCo plant: after every control period it hands the
simulator state to the viewer window and waits so that the run plays at ``speedup`` times
real time. It only reads the simulation, so the run's logs are the same as without it.
The reference path is drawn into the viewer's scene.

The viewer needs a display; :func:`viewer_unavailable` says why there is none, so that the
command line can say so in one line before anything runs.
"""

from __future__ import annotations

import importlib
import os
import sys
import threading
import time
from typing import Any

import numpy as np

from carsim.kinematics import CarParams, CarState
from carsim.plant import Command, Measurement

#: Longest wait for the viewer window to close [s].
CLOSE_TIMEOUT = 5.0
#: Most reference segments drawn (the viewer's user scene holds a limited number of geoms).
MAX_SEGMENTS = 400
#: Height of the drawn reference above the floor [m] (above the floor's grid, below the car).
REFERENCE_Z = 0.01
#: Colour of the reference path (RGBA), the dashed white of the videos.
REFERENCE_RGBA = (1.0, 1.0, 1.0, 0.9)


def viewer_unavailable() -> str | None:
    """Why the passive viewer cannot open here (no display, no GUI support), or None."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                 or os.environ.get("WAYLAND_DISPLAY")):
        return "no display here (DISPLAY and WAYLAND_DISPLAY are not set)"
    try:
        import carsim.mujoco_gl  # noqa: F401  (sets MUJOCO_GL before mujoco is imported)

        importlib.import_module("mujoco.viewer")
    except Exception as exc:  # an import error of the GUI toolkit, whatever its type
        return f"mujoco.viewer cannot be imported ({type(exc).__name__}: {exc})"
    return None


class ViewedPlant:
    """A MuJoCo plant shown live in a passive viewer window.

    Parameters
    ----------
    plant : MujocoPlant
        The plant to drive (its ``model`` and ``data`` are shown).
    reference_xy : ndarray, shape (N, 2)
        Reference path to draw [m].
    speedup : float
        Playback speed relative to real time (> 0).
    """

    def __init__(self, plant: Any, reference_xy: np.ndarray, speedup: float = 1.0) -> None:
        self._plant = plant
        self.params: CarParams = plant.params
        self._reference = np.asarray(reference_xy, dtype=float)
        self._speedup = float(speedup)
        self._handle: Any = None
        self._threads: list[threading.Thread] = []
        self._wall0 = 0.0

    def _open(self) -> None:
        from carsim.mujoco_gl import mujoco

        importlib.import_module("mujoco.viewer")

        before = set(threading.enumerate())
        self._handle = mujoco.viewer.launch_passive(self._plant.model, self._plant.data)
        # The window lives in a daemon thread: close() must wait for it to tear down its GL
        # context, or the interpreter's exit crashes under it.
        self._threads = [t for t in threading.enumerate() if t not in before]
        scn = self._handle.user_scn
        pts = self._reference
        step = max(1, len(pts) // MAX_SEGMENTS)
        pts = pts[::step]
        with self._handle.lock():
            scn.ngeom = 0
            for a, b in zip(pts[:-1], pts[1:], strict=True):
                if scn.ngeom >= scn.maxgeom:
                    break
                g = scn.geoms[scn.ngeom]
                mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3),
                                    np.zeros(9), np.array(REFERENCE_RGBA, dtype=np.float32))
                mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_LINE, 2.0,
                                     np.array([a[0], a[1], REFERENCE_Z]),
                                     np.array([b[0], b[1], REFERENCE_Z]))
                scn.ngeom += 1

    def _show(self) -> None:
        handle = self._handle
        if handle is None or not handle.is_running():
            return  # the window was closed: the run goes on without it
        handle.sync()
        target = self._plant.data.time / self._speedup
        lag = target - (time.perf_counter() - self._wall0)
        if lag > 0.0:
            time.sleep(lag)

    def reset(self, state: CarState, speed: float) -> Measurement:
        meas = self._plant.reset(state, speed)
        if self._handle is None:
            self._open()
        self._wall0 = time.perf_counter()
        self._show()
        return meas  # type: ignore[no-any-return]

    def advance(self, command: Command, duration: float) -> Measurement:
        meas = self._plant.advance(command, duration)
        self._show()
        return meas  # type: ignore[no-any-return]

    def true_state(self) -> CarState:
        return self._plant.true_state()  # type: ignore[no-any-return]

    def diagnostics(self) -> dict[str, float]:
        return self._plant.diagnostics()  # type: ignore[no-any-return]

    def qpos(self) -> np.ndarray:
        return self._plant.qpos()  # type: ignore[no-any-return]

    def geometry(self) -> dict[str, dict[str, float | str]]:
        """The shown car as compiled (recorded in metrics.json)."""
        return self._plant.geometry()  # type: ignore[no-any-return]

    def close(self) -> None:
        """Close the window (if the user has not already)."""
        if self._handle is not None:
            self._handle.close()
            self._handle = None
            for thread in self._threads:
                thread.join(timeout=CLOSE_TIMEOUT)
