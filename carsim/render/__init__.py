"""Off-screen rendering of a run to an MP4 video: MuJoCo car, ideal car, paths, overlay.

What a frame shows
------------------
* the **MuJoCo car**, solid, posed from the logged generalized positions
  ``Trajectory.qpos`` (interpolated between control instants, :mod:`carsim.render.qpos`);
* the **ideal kinematic car** as magenta wire boxes (body and four wheels, the front ones
  turned to the Ackermann angles of ``psi``) at the pose ``(x, y, theta, psi)`` of the
  ``ghost`` trajectory at the same instant; the two agree to the millimetre, so a solid
  or translucent ghost would hide or tint the car (:mod:`carsim.render.scene`);
* the **reference path** as a dashed white ribbon on the floor and a white disc at the
  current desired point; the **trace** the MuJoCo car's rear axle has driven so far, a
  solid orange ribbon; the scenario's **goal** and **waypoints** as gold rings;
* the 2-D layer (:mod:`carsim.render.overlay`): time, tracking error, distance to the
  ideal car and speed in units that fit them; the events (parked, coasting) as a banner
  when they happen and a list afterwards; a legend; a scale bar in the top-down view;
* the **deviation inset** (:mod:`carsim.render.inset`), top right: a top-down view
  centred on the MuJoCo car, heading up, with the ideal car's offset drawn magnified by
  a printed factor, and a scale bar of the offset's true length;
* the **strip chart** (:mod:`carsim.render.chart`) under it: both cars' tracking errors
  and the distance between them over the run so far, on a log length axis.

Frames are sampled from simulation time, not one per physics step: frame ``i`` shows
``t_i = t_0 + i * speedup / fps``; the last frame shows the end of the run.

Modules
-------
========================  ==========================================================
:mod:`~.options`          option checks, :class:`RenderQuality`, :func:`frame_times`
:mod:`~.gl`               the guarded ``import mujoco``, the off-screen GL context
:mod:`~.qpos`             qpos interpolation, :func:`qpos_from_states`
:mod:`~.scene`            car shape, ribbon meshes of the paths, the wireframe ghost
:mod:`~.marks`            goal and waypoint rings; :func:`reference_marks`
:mod:`~.camera`           chase and overview cameras
:mod:`~.overlay`          the PIL text panel, legend, scale bar and events
:mod:`~.inset`            the deviation inset (magnified offset of the ideal car)
:mod:`~.chart`            the strip chart of the errors and the cars' distance
:mod:`~.renderer`         :class:`TrajectoryRenderer`, :func:`render_frame`
:mod:`~.video`            :func:`render_video` (x264), :func:`save_still` (PNG)
========================  ==========================================================
"""

from carsim.render.gl import RenderUnavailableError
from carsim.render.marks import reference_marks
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
    "reference_marks",
    "render_frame",
    "render_video",
    "save_still",
]
