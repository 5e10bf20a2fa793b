"""Off-screen rendering of a run to an MP4 video: MuJoCo car, ideal ghost, paths, overlay.

What a frame shows
------------------
* the **MuJoCo car**, posed from the logged generalized positions ``Trajectory.qpos``
  (interpolated between control instants, :mod:`carsim.render.qpos`);
* a **translucent green ghost** of the ideal kinematic car at the pose ``(x, y, theta, psi)``
  of the ``ghost`` trajectory at the same instant: a box the size of the model's chassis
  with the rear-axle midpoint at ``(x, y)``, four wheels, the front ones turned to the
  Ackermann angles of ``psi``;
* the **reference path** as a dashed white ribbon on the floor (drawn over the trace) and
  a white disc at the current desired point;
* the **trace** the MuJoCo car's rear axle has driven so far, a solid orange ribbon;
* a small **overlay**: simulation time, tracking error [cm], speed [m/s] and a legend.

Frames are sampled from simulation time, not one per physics step: frame ``i`` shows
``t_i = t_0 + i * speedup / fps``; the last frame shows the end of the run.

Modules
-------
========================  ==========================================================
:mod:`~.options`          option checks, :class:`RenderQuality`, :func:`frame_times`
:mod:`~.gl`               the guarded ``import mujoco``, the off-screen GL context
:mod:`~.qpos`             qpos interpolation, :func:`qpos_from_states`
:mod:`~.scene`            car shape, ribbon meshes of the paths, the ghost
:mod:`~.camera`           chase and overview cameras
:mod:`~.overlay`          the PIL text panel and legend
:mod:`~.renderer`         :class:`TrajectoryRenderer`, :func:`render_frame`
:mod:`~.video`            :func:`render_video` (x264), :func:`save_still` (PNG)
========================  ==========================================================
"""

from carsim.render.gl import RenderUnavailableError
from carsim.render.options import (
    CAMERAS,
    DEFAULT_QUALITY,
    MAX_FRAME_SIDE,
    MIN_FRAME_SIDE,
    X264_PRESETS,
    CameraName,
    RenderQuality,
    check_video_options,
    frame_times,
)
from carsim.render.qpos import Interp as _Interp  # noqa: F401  (tests import it from here)
from carsim.render.qpos import interpolate_qpos, qpos_from_states
from carsim.render.renderer import REUSE_PIXELS, TrajectoryRenderer, render_frame
from carsim.render.scene import DEFAULT_MODEL_PATH
from carsim.render.video import ProgressArg, VideoInfo, render_video, save_still

__all__ = [
    "CAMERAS",
    "DEFAULT_MODEL_PATH",
    "DEFAULT_QUALITY",
    "MAX_FRAME_SIDE",
    "MIN_FRAME_SIDE",
    "REUSE_PIXELS",
    "X264_PRESETS",
    "CameraName",
    "ProgressArg",
    "RenderQuality",
    "RenderUnavailableError",
    "TrajectoryRenderer",
    "VideoInfo",
    "check_video_options",
    "frame_times",
    "interpolate_qpos",
    "qpos_from_states",
    "render_frame",
    "render_video",
    "save_still",
]
