"""Off-screen rendering of a run to an MP4 video: MuJoCo car, ideal ghost, paths, overlay.

What a frame shows
------------------
* the **MuJoCo car**, posed from the logged generalized positions ``Trajectory.qpos``
  (interpolated between control instants, see below);
* a **translucent green ghost** of the ideal kinematic car at the pose ``(x, y, theta, psi)``
  of the ``ghost`` trajectory at the same instant: a box the size of the model's chassis
  with the rear-axle midpoint at ``(x, y)``, four wheels, the front ones turned to the
  Ackermann angles of ``psi``;
* the **reference path** as a dashed white ribbon on the floor (drawn over the trace) and
  a white disc at the current desired point;
* the **trace** the MuJoCo car's rear axle has driven so far, a solid orange ribbon;
* a small **overlay**: simulation time, tracking error [cm], speed [m/s] and a legend.

Frames are sampled from simulation time, not one per physics step: frame ``i`` shows
``t_i = t_0 + i * speedup / fps``; the last frame shows the end of the run. Between logged
instants, positions and hinge angles are interpolated linearly and quaternions by
normalized linear interpolation (on the shorter arc), so any control period works.

Cameras (built here as :class:`mujoco.MjvCamera`, independent of the cameras in the XML):
``"chase"`` follows the car from behind and above at a three-quarter angle; its target and
heading are Gaussian-smoothed over the whole run (non-causal, hence without lag) so the
picture does not jitter when the car turns on the spot. ``"overview"`` is an orthographic
top-down map that fits the whole reference path, the trace and the ghost.

How the paths are drawn, and why
--------------------------------
On the Mesa CPU renderer every scene geom costs a draw call of about 15 us (no MSAA) to
100 us (4x MSAA) however small it is, so a path of a thousand capsules or boxes costs
more than the whole rest of the frame (a capsule, with its 28 x 16 tessellation, costs
0.3 ms). The reference and the trace are therefore built once as triangle-mesh ribbons
and compiled into a private copy of the model (:class:`mujoco.MjSpec`; the XML on disk is
never changed). The reference is one mesh. The trace is cut into blocks of 512, 64 and 8
segments, one mesh each; a prefix of the trace is shown by making the right few blocks
visible (``geom_rgba`` alpha 1, all others 0, which :func:`mujoco.mjv_updateScene` skips),
so that at most 7 + 7 + 7 meshes and 8 custom boxes draw any trace of up to 4096 segments.
The ghost, the target disc and the trace's last few segments are custom scene geoms added
after ``update_scene`` (:func:`mujoco.mjv_initGeom`), well within ``scene.maxgeom``.

Quality and encoder defaults, and why
-------------------------------------
Measured with ``python benchmarks/render_speed.py`` on the 2-core machine (Mesa llvmpipe,
640 x 480, chase camera, the MuJoCo run of the 100 s parking; other jobs were running, so
read the ratios, which come from one run, more than the absolute rates):

==========================================  ===========  =================================
setting                                     frame/s      time per frame vs the default
==========================================  ===========  =================================
scene.xml's: 4x MSAA, reflection, sky       30           2.1x
  + shadows (the light made to cast)        10           6.5x
4x MSAA, sky                                42           1.5x
**4x MSAA (default)**                       64           1
no MSAA                                     127          0.5x (jagged ribbons and edges)
==========================================  ===========  =================================

x264 on these frames (CRF 20): ultrafast 563 frame/s at 1455 kbit/s, veryfast 346 frame/s
at 277 kbit/s, medium 172 frame/s at 344 kbit/s.

Defaults (:data:`DEFAULT_QUALITY`): **4x MSAA, no floor reflection, no sky, no shadows;
x264 ``veryfast``, CRF 20, yuv420p.** Anti-aliasing is what keeps thin paths, dashes and
wheel edges from crawling when the camera moves; it costs 2x and is kept. The floor
reflection (``reflectance`` 0.1) is barely visible from above and renders the scene twice;
the sky is never in view (see :class:`RenderQuality`) yet costs 1.5x; shadows (the scene's
light has ``castshadow="false"``) would cost 4-6x. ``veryfast`` runs faster than the
renderer, in its own process, so it overlaps rendering, and gives the smallest files of
the presets tried at the same CRF (``ultrafast`` has no B-frames nor CABAC: 5x the size);
CRF 20 shows no banding or blocking on the checker floor.

Two changes to the private model give the same picture (pixel differences at most 2/255)
for less work: planes are tessellated on a 5 m grid instead of scene.xml's 0.1 m
(:data:`PLANE_GRID`) and cylinders with 2 stacks instead of 16 (:data:`CYLINDER_STACKS`);
each saved about a third of the frame time. A frame whose scene has not moved by
:data:`REUSE_PIXELS` repeats the last picture.

Result: the 100 s parking video, 3001 frames at 30 frame/s (2017 drawn, the rest show the
car creeping towards the goal by less than 0.05 px per frame), takes 35 s of wall time; a
video that moves throughout renders at about 60 frame/s, 3000 frames in about 50 s.

Everything is overridable through :class:`RenderQuality`.
"""

from __future__ import annotations

import contextlib
import importlib.util
import math
import os
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from scipy.ndimage import gaussian_filter1d

from carsim.errors import CarsimError, ConfigurationError
from carsim.trajectory import Trajectory

try:  # carsim/__init__.py has set MUJOCO_GL before this import
    import mujoco
except Exception as _err:  # a broken GL backend can make `import mujoco` itself fail
    mujoco = None
    _MUJOCO_IMPORT_ERROR: BaseException | None = _err
else:
    _MUJOCO_IMPORT_ERROR = None

__all__ = [
    "CAMERAS",
    "check_video_options",
    "DEFAULT_MODEL_PATH",
    "DEFAULT_QUALITY",
    "RenderQuality",
    "RenderUnavailableError",
    "TrajectoryRenderer",
    "VideoInfo",
    "frame_times",
    "render_frame",
    "render_video",
    "qpos_from_states",
    "save_still",
]

#: The scene the MuJoCo plant simulates: car.xml on a floor, with a light.
DEFAULT_MODEL_PATH = Path(__file__).resolve().parent / "models" / "scene.xml"

#: Camera names :func:`render_video` accepts.
CAMERAS = ("chase", "overview")

CameraName = Literal["chase", "overview"]
ProgressArg = bool | Callable[[int, int], None] | None

#: Largest frame side [px]: 4096 is the smallest GL_MAX_RENDERBUFFER_SIZE of current drivers,
#: and a 4096 x 4096 frame already takes 0.5 s per frame on the CPU renderer.
MAX_FRAME_SIDE = 4096
#: Smallest frame side [px]: below this the overlay cannot be read.
MIN_FRAME_SIDE = 64
#: Start and end of the ghost's time span may differ from the physics run's by this [s].
SPAN_TOL = 1e-6
#: Largest number of trace segments (decimated uniformly in time above this).
TRACE_MAX_SEGMENTS = 4096
#: Block sizes of the trace meshes, largest first (see the module docstring).
TRACE_BLOCKS = (512, 64, 8)
#: Largest number of reference-path samples (arc-length resampling).
REFERENCE_MAX_POINTS = 6000
#: Smallest render-grid spacing of planes in the private model [m]. A plane's third size
#: is the spacing of the grid MuJoCo tessellates it into for lighting; scene.xml's 0.1 m
#: floor costs a third of each frame on the CPU renderer, and under directional lights
#: (the scene's) any spacing gives the same picture.
PLANE_GRID = 5.0
#: Tessellation of cylinders along their axis in the private model, when no sphere,
#: capsule or ellipsoid is visible (those need the stacks for their shape). A cylinder's
#: side is straight: scene.xml's 16 stacks only add triangles, about 30 % of the frame.
CYLINDER_STACKS = 2
#: A frame whose scene would move no point by more than this many pixels from the last
#: frame drawn (car, ghost, desired point, camera) repeats that frame instead of drawing it:
#: invisible, and a parked or creeping car (the end of the parking run) costs no rendering.
REUSE_PIXELS = 0.05
#: x264 presets accepted by :class:`RenderQuality`.
X264_PRESETS = ("ultrafast", "superfast", "veryfast", "faster", "fast", "medium", "slow",
                "slower", "veryslow")

# Colours, RGBA in [0, 1].
REFERENCE_RGBA = (0.95, 0.95, 0.95, 1.0)
TRACE_RGBA = (1.0, 0.45, 0.08, 1.0)
GHOST_BODY_RGBA = (0.30, 1.0, 0.45, 0.20)
GHOST_WHEEL_RGBA = (0.20, 0.85, 0.35, 0.45)

# Chase camera: distance [m], elevation and azimuth offset from the car's heading [deg],
# Gaussian smoothing of target and heading [s of video time].
CHASE_DISTANCE = 5.0
CHASE_ELEVATION = -28.0
CHASE_AZIMUTH_OFFSET = -35.0
CHASE_SMOOTHING = 0.6
#: Headlight diffuse intensity per camera (the scene's 0.6 overexposes a top-down view).
HEADLIGHT_DIFFUSE = {"chase": 0.3, "overview": 0.05}
#: Overview camera: margin around the scene's bounding box, as a fraction of its size.
OVERVIEW_MARGIN = 0.06

# Heights of the floor markings above the floor [m]: the thin dashed reference is drawn
# over the wider trace, so that both show where the car tracks well (as in the paper's plots).
_Z_TRACE = 0.006
_Z_REFERENCE = 0.012
_Z_DISC = 0.016


class RenderUnavailableError(CarsimError):
    """No off-screen OpenGL context could be made; the message says how to get one."""


@dataclass(frozen=True)
class RenderQuality:
    """Renderer and encoder settings.

    Attributes
    ----------
    msaa : int
        Multisample anti-aliasing samples of the off-screen buffer
        (``model.vis.quality.offsamples``); 0 disables it.
    reflections : bool
        Draw the floor's reflection (renders the scene twice).
    shadows : bool
        Shadow mapping; turns shadow casting on for every light of the (private copy of
        the) model, whose light does not cast shadows. About 5x slower on the CPU.
    skybox : bool
        Draw the sky. Neither camera sees it in the paper's workspace (the chase camera
        looks down at 28 degrees, the overview straight down), yet on the CPU renderer
        drawing it costs about a third of the frame.
    preset : str
        x264 preset, one of :data:`X264_PRESETS`.
    crf : int
        x264 constant rate factor, 0 (lossless) .. 51 (worst); 18-23 looks clean.
    """

    msaa: int = 4
    reflections: bool = False
    shadows: bool = False
    skybox: bool = False
    preset: str = "veryfast"
    crf: int = 20

    def __post_init__(self) -> None:
        if not isinstance(self.msaa, int) or self.msaa not in (0, 1, 2, 4, 8, 16):
            raise ConfigurationError(
                f"RenderQuality.msaa = {self.msaa!r}: use 0 (off), 2, 4, 8 or 16 samples"
            )
        if self.preset not in X264_PRESETS:
            raise ConfigurationError(
                f"unknown x264 preset {self.preset!r}; choose one of {', '.join(X264_PRESETS)}"
            )
        if not isinstance(self.crf, int) or not 0 <= self.crf <= 51:
            raise ConfigurationError(f"RenderQuality.crf = {self.crf!r} must be an int in 0..51")


#: The measured compromise (see the module docstring).
DEFAULT_QUALITY = RenderQuality()


@dataclass(frozen=True)
class VideoInfo:
    """What :func:`render_video` wrote, and how long it took.

    Attributes
    ----------
    path : Path
        The MP4 file (H.264, yuv420p).
    frames : int
        Number of frames.
    drawn_frames : int
        Frames drawn by OpenGL; the others repeat the previous picture because the scene
        did not change (e.g. a parked car), see :data:`REUSE_TOL`.
    fps : float
        Video frame rate [frame/s].
    width, height : int
        Frame size [px].
    duration : float
        Video length ``frames / fps`` [s].
    sim_span : tuple of float
        Simulation times of the first and the last frame [s].
    speedup : float
        Simulation seconds per video second.
    camera : str
        Camera name.
    render_seconds : float
        Wall time spent posing, rendering and reading back frames, overlay included [s].
    encode_wait : float
        Wall time the renderer waited for the encoder (pipe writes and final flush) [s];
        the encoder runs in its own process, so most of its work overlaps rendering.
    wall_time : float
        Total wall time, set-up included [s].
    """

    path: Path
    frames: int
    drawn_frames: int
    fps: float
    width: int
    height: int
    duration: float
    sim_span: tuple[float, float]
    speedup: float
    camera: str
    render_seconds: float
    encode_wait: float
    wall_time: float

    @property
    def render_fps(self) -> float:
        """Frames rendered per second of render time [frame/s]."""
        return self.frames / self.render_seconds if self.render_seconds > 0 else math.inf

    @property
    def throughput(self) -> float:
        """Frames written per second of total wall time [frame/s]."""
        return self.frames / self.wall_time if self.wall_time > 0 else math.inf


# --------------------------------------------------------------------------- validation


def _check_size(width: object, height: object) -> tuple[int, int]:
    for name, v in (("width", width), ("height", height)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            raise ConfigurationError(f"video {name} must be an integer number of pixels, got {v!r}")
    w, h = int(width), int(height)  # type: ignore[call-overload]
    for name, v in (("width", w), ("height", h)):
        if not MIN_FRAME_SIDE <= v <= MAX_FRAME_SIDE:
            raise ConfigurationError(
                f"video {name} = {v} px is outside {MIN_FRAME_SIDE}..{MAX_FRAME_SIDE} px;"
                " 640 x 480 (default), 1280 x 720 and 1920 x 1080 are typical"
            )
        if v % 2:
            raise ConfigurationError(
                f"video {name} = {v} px is odd; H.264 with yuv420p chroma subsampling needs"
                f" even sizes, use {v - 1} or {v + 1}"
            )
    return w, h


def _check_positive(name: str, value: object, unit: str) -> float:
    ok = (isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
          and math.isfinite(float(value)) and float(value) > 0)  # type: ignore[arg-type]
    if not ok:
        raise ConfigurationError(f"{name} = {value!r} {unit} must be a finite number > 0")
    return float(value)  # type: ignore[arg-type]


def _check_camera(camera: object) -> str:
    if camera not in CAMERAS:
        raise ConfigurationError(
            f"unknown camera {camera!r}; allowed: {', '.join(repr(c) for c in CAMERAS)}"
        )
    return str(camera)


def _check_physics(physics: Trajectory, nq: int, model_path: Path) -> np.ndarray:
    if not isinstance(physics, Trajectory):
        raise ConfigurationError(
            f"physics must be a carsim Trajectory, got {type(physics).__name__}"
        )
    if physics.qpos is None:
        raise ConfigurationError(
            f"trajectory {physics.label!r} has no qpos: only a run of the MuJoCo plant can be"
            " rendered as the car (the ideal kinematic plant logs none); pass the physics run"
            " as `physics` and the kinematic run as `ghost`"
        )
    t = np.asarray(physics.t, dtype=float)
    qpos = np.asarray(physics.qpos, dtype=float)
    if qpos.ndim != 2 or qpos.shape[0] != t.shape[0]:
        raise ConfigurationError(
            f"qpos has shape {qpos.shape}, expected (N, nq) with N = {t.shape[0]} samples of t"
        )
    if qpos.shape[1] != nq:
        raise ConfigurationError(
            f"qpos has {qpos.shape[1]} columns but the model {model_path} has nq = {nq};"
            " the run was logged with a different model"
        )
    if t.shape[0] < 1 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ConfigurationError("trajectory times t must be finite and strictly increasing")
    if not np.all(np.isfinite(qpos)):
        bad = int(np.argmax(~np.all(np.isfinite(qpos), axis=1)))
        raise ConfigurationError(f"qpos is not finite at t = {t[bad]:.6g} s (sample {bad})")
    return qpos


def _check_ghost(ghost: Trajectory | None, physics: Trajectory) -> None:
    if ghost is None:
        return
    if not isinstance(ghost, Trajectory):
        raise ConfigurationError(f"ghost must be a carsim Trajectory, got {type(ghost).__name__}")
    a0, a1 = float(physics.t[0]), float(physics.t[-1])
    b0, b1 = float(ghost.t[0]), float(ghost.t[-1])
    if abs(a0 - b0) > SPAN_TOL or abs(a1 - b1) > SPAN_TOL:
        raise ConfigurationError(
            f"ghost {ghost.label!r} spans [{b0:g}, {b1:g}] s but the physics run"
            f" {physics.label!r} spans [{a0:g}, {a1:g}] s; render two runs of the same"
            " scenario and horizon"
        )
    if not np.all(np.isfinite(ghost.state)):
        raise ConfigurationError(f"ghost {ghost.label!r} has non-finite states")


def check_video_options(width: object, height: object, fps: object, speedup: object,
                        camera: object) -> None:
    """Validate video options up front (before a long simulation), with the same errors
    :func:`render_video` would raise."""
    _check_size(width, height)
    _check_positive("fps", fps, "frame/s")
    _check_positive("speedup", speedup, "")
    _check_camera(camera)


def frame_times(t_start: float, t_end: float, fps: float, speedup: float = 1.0) -> np.ndarray:
    """Simulation times of the video frames [s], shape (n,).

    Frame ``i`` shows ``t_start + i * speedup / fps``; the last frame is the last such time
    not after ``t_end`` (so a run of length ``T`` gives ``floor(T fps / speedup) + 1``
    frames, the final state included).
    """
    fps = _check_positive("fps", fps, "frame/s")
    speedup = _check_positive("speedup", speedup, "")
    dt = speedup / fps
    n = math.floor((t_end - t_start) / dt + 1e-9) + 1
    return t_start + dt * np.arange(max(n, 1))


# --------------------------------------------------------------------------- interpolation


class _Interp:
    """Piecewise-linear interpolation of rows of a time series, clamped at the ends."""

    def __init__(self, t: np.ndarray) -> None:
        self.t = np.asarray(t, dtype=float)

    def weights(self, tq: float) -> tuple[int, float]:
        t = self.t
        if t.shape[0] == 1:
            return 0, 0.0
        k = int(np.searchsorted(t, tq, side="right")) - 1
        k = min(max(k, 0), t.shape[0] - 2)
        a = (tq - t[k]) / (t[k + 1] - t[k])
        return k, min(max(a, 0.0), 1.0)

    def rows(self, values: np.ndarray, tq: float) -> np.ndarray:
        k, a = self.weights(tq)
        if values.shape[0] == 1:
            return values[0].copy()
        return (1.0 - a) * values[k] + a * values[k + 1]


def _quaternion_slots(model: mujoco.MjModel) -> list[int]:
    """qpos addresses of the quaternions of free and ball joints."""
    slots = []
    for j in range(model.njnt):
        adr = int(model.jnt_qposadr[j])
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            slots.append(adr + 3)
        elif model.jnt_type[j] == mujoco.mjtJoint.mjJNT_BALL:
            slots.append(adr)
    return slots


def interpolate_qpos(interp: _Interp, qpos: np.ndarray, quat_slots: Sequence[int],
                     tq: float) -> np.ndarray:
    """Generalized positions at time ``tq``: linear, quaternions normalized-lerped.

    Parameters
    ----------
    interp : _Interp
        Interpolator over the logged times.
    qpos : ndarray, shape (N, nq)
        Logged generalized positions.
    quat_slots : sequence of int
        qpos addresses where a unit quaternion starts.
    tq : float
        Query time [s].

    Returns
    -------
    ndarray, shape (nq,)
    """
    k, a = interp.weights(tq)
    if qpos.shape[0] == 1:
        return qpos[0].copy()
    q0, q1 = qpos[k], qpos[k + 1]
    q = (1.0 - a) * q0 + a * q1
    for s in quat_slots:
        p0, p1 = q0[s:s + 4], q1[s:s + 4]
        if float(np.dot(p0, p1)) < 0.0:  # the shorter arc
            p1 = -p1
        mix = (1.0 - a) * p0 + a * p1
        norm = float(np.linalg.norm(mix))
        q[s:s + 4] = mix / norm if norm > 0 else p0
    return q


# --------------------------------------------------------------------------- geometry


def _yaw_matrix(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


_AXLE_TO_Z = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # z_geom -> y_body


@dataclass(frozen=True)
class _CarShape:
    """Dimensions of the car, read from the model (chassis frame: rear-axle midpoint)."""

    body_pos: np.ndarray          # (3,) centre of the body box [m]
    body_half: np.ndarray         # (3,) half sizes [m]
    wheels: np.ndarray            # (4, 3) centres: rear left, rear right, front left, front right
    wheel_radius: float
    wheel_half_width: float
    ride_height: float            # height of the chassis frame above the floor [m]
    wheelbase: float
    track: float

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> _CarShape:
        """Read the chassis box and the wheel positions by name; defaults where absent."""
        data = mujoco.MjData(model)
        if model.nkey > 0:
            mujoco.mj_resetDataKeyframe(model, data, 0)
        mujoco.mj_kinematics(model, data)

        def body(name: str) -> int:
            return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)

        def geom(name: str) -> int:
            return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)

        chassis = body("chassis")
        names = ("rear_left_wheel", "rear_right_wheel", "front_left_wheel", "front_right_wheel")
        ids = [body(n) for n in names]
        if chassis < 0 or min(ids) < 0:
            # Not our car model: a generic car of wheelbase 1 m.
            return cls(np.array([0.5, 0.0, 0.05]), np.array([0.65, 0.22, 0.06]),
                       np.array([[0, 0.3, 0], [0, -0.3, 0], [1, 0.3, 0], [1, -0.3, 0.0]]),
                       0.15, 0.03, 0.15, 1.0, 0.6)
        R = data.xmat[chassis].reshape(3, 3)
        origin = data.xpos[chassis]
        wheels = np.array([R.T @ (data.xpos[i] - origin) for i in ids])
        g = geom("chassis_body")
        if g >= 0:
            body_pos = R.T @ (data.geom_xpos[g] - origin)
            body_half = model.geom_size[g].copy()
        else:
            body_pos = np.array([0.5 * wheels[2, 0], 0.0, 0.05])
            body_half = np.array([0.6 * wheels[2, 0], 0.7 * abs(wheels[0, 1]), 0.06])
        rim = geom("rear_left_rim")
        radius, half_w = ((float(model.geom_size[rim, 0]), float(model.geom_size[rim, 1]))
                          if rim >= 0 else (0.15, 0.03))
        return cls(body_pos, body_half, wheels, radius, half_w, float(origin[2]),
                   float(wheels[2, 0] - wheels[0, 0]), float(wheels[2, 1] - wheels[3, 1]))

    def knuckles(self, psi: float) -> tuple[float, float]:
        """Ackermann angles (left, right) [rad] of the bicycle steering angle ``psi``."""
        c = 0.5 * self.track / self.wheelbase
        t = math.tan(psi)
        return math.atan2(t, 1.0 - c * t), math.atan2(t, 1.0 + c * t)


def _ribbon(points: np.ndarray, half_width: float, z: float) -> np.ndarray:
    """Left/right vertices of a flat ribbon along a polyline.

    Parameters
    ----------
    points : ndarray, shape (n, 2)
    half_width : float
        [m]
    z : float
        Height [m].

    Returns
    -------
    ndarray, shape (n, 2, 3)
        ``[:, 0]`` left edge, ``[:, 1]`` right edge.
    """
    n = points.shape[0]
    tangent = np.zeros((n, 2))
    if n >= 2:
        tangent[1:-1] = points[2:] - points[:-2]
        tangent[0] = points[1] - points[0]
        tangent[-1] = points[-1] - points[-2]
    length = np.hypot(tangent[:, 0], tangent[:, 1])
    ok = length > 1e-9
    tangent[ok] /= length[ok, None]
    # Where the path stands still (or reverses exactly), keep the last good direction.
    last = np.array([1.0, 0.0])
    if ok.any():
        last = tangent[int(np.argmax(ok))]
    for i in np.flatnonzero(~ok):
        tangent[i] = tangent[i - 1] if i > 0 else last
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    out = np.empty((n, 2, 3))
    out[:, 0, :2] = points + half_width * normal
    out[:, 1, :2] = points - half_width * normal
    out[:, :, 2] = z
    return out


def _ribbon_mesh(edges: np.ndarray, segments: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Vertices and faces (counter-clockwise seen from above) of chosen ribbon segments.

    Parameters
    ----------
    edges : ndarray, shape (n, 2, 3)
        From :func:`_ribbon`.
    segments : ndarray of int
        Indices ``k`` of the quads between samples ``k`` and ``k + 1``.

    Returns
    -------
    (vertices (m, 3), faces (f, 3)) or None if the segments have no area.
    """
    if segments.size == 0:
        return None
    used = np.unique(np.concatenate([segments, segments + 1]))
    index = np.full(edges.shape[0], -1)
    index[used] = np.arange(used.size)
    verts = edges[used].reshape(-1, 3)
    left0, right0 = 2 * index[segments], 2 * index[segments] + 1
    left1, right1 = 2 * index[segments + 1], 2 * index[segments + 1] + 1
    faces = np.concatenate([np.column_stack([right0, right1, left1]),
                            np.column_stack([right0, left1, left0])])
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    area = 0.5 * np.abs(np.cross(b - a, c - a)[:, 2])
    faces = faces[area > 1e-10]
    if faces.shape[0] == 0 or float(area.sum()) < 1e-8:
        return None
    return verts, faces


def _resample_by_arc_length(points: np.ndarray, step: float,
                            max_points: int) -> tuple[np.ndarray, np.ndarray]:
    """Points every ``step`` metres along a polyline (at most ``max_points``), and their s."""
    d = np.hypot(*np.diff(points, axis=0).T) if points.shape[0] > 1 else np.zeros(0)
    s = np.concatenate([[0.0], np.cumsum(d)])
    total = float(s[-1])
    if total <= 0.0:
        return points[:1].copy(), np.zeros(1)
    n = min(max_points, max(2, math.ceil(total / step) + 1))
    sq = np.linspace(0.0, total, n)
    keep = np.concatenate([[True], d > 0])
    x = np.interp(sq, s[keep], points[keep, 0])
    y = np.interp(sq, s[keep], points[keep, 1])
    return np.column_stack([x, y]), sq


def _trace_blocks(n_done: int, n_segments: int) -> tuple[list[tuple[int, int]], int]:
    """Decompose the first ``n_done`` trace segments into mesh blocks.

    Returns
    -------
    blocks : list of (level, index)
        Block ``index`` of size ``TRACE_BLOCKS[level]`` covers segments
        ``[index * size, (index + 1) * size)``.
    rest : int
        First segment not covered by a block (``n_done - rest < TRACE_BLOCKS[-1]``).
    """
    blocks: list[tuple[int, int]] = []
    start = 0
    for level, size in enumerate(TRACE_BLOCKS):
        if size > n_segments:
            continue
        while start + size <= n_done:
            blocks.append((level, start // size))
            start += size
    return blocks, start


def qpos_from_states(state: np.ndarray, *,
                     model_path: str | os.PathLike[str] = DEFAULT_MODEL_PATH) -> np.ndarray:
    """Generalized positions that pose the car model at kinematic states.

    For rendering a run of the ideal plant as the car, and for synthetic test runs: the
    chassis is put at the rear-axle pose ``(x, y, theta)`` at the model's ride height
    (``home`` keyframe), the knuckles at the Ackermann angles of ``psi``, and every wheel
    turned by the rear axle's travelled distance over the wheel radius.

    Parameters
    ----------
    state : ndarray, shape (N, 4)
        ``(x, y, theta, psi)`` [m, m, rad, rad].
    model_path : path-like
        The car's scene.

    Returns
    -------
    ndarray, shape (N, nq)
    """
    state = np.asarray(state, dtype=float)
    if state.ndim != 2 or state.shape[1] != 4 or not np.all(np.isfinite(state)):
        raise ConfigurationError(f"state must be finite, of shape (N, 4), got {state.shape}")
    model = mujoco.MjModel.from_xml_path(str(model_path))
    data = mujoco.MjData(model)
    if model.nkey > 0:
        mujoco.mj_resetDataKeyframe(model, data, 0)
    shape = _CarShape.from_model(model)
    root = next((j for j in range(model.njnt)
                 if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE), None)
    if root is None:
        raise ConfigurationError(f"the model {model_path} has no free joint to pose")
    q = np.tile(data.qpos, (state.shape[0], 1))
    adr = int(model.jnt_qposadr[root])
    x, y, th, psi = state.T
    q[:, adr], q[:, adr + 1] = x, y
    q[:, adr + 3], q[:, adr + 4:adr + 6], q[:, adr + 6] = np.cos(th / 2), 0.0, np.sin(th / 2)

    def joint(name: str) -> int | None:
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        return int(model.jnt_qposadr[j]) if j >= 0 else None

    steer = np.array([shape.knuckles(float(p)) for p in psi])
    for name, col in (("front_left_steer", 0), ("front_right_steer", 1)):
        a = joint(name)
        if a is not None:
            q[:, a] = steer[:, col]
    step = np.diff(state[:, :2], axis=0)
    forward = np.sign(step[:, 0] * np.cos(th[:-1]) + step[:, 1] * np.sin(th[:-1]))
    travel = np.concatenate([[0.0], np.cumsum(forward * np.hypot(step[:, 0], step[:, 1]))])
    for wheel in ("rear_left", "rear_right", "front_left", "front_right"):
        a = joint(f"{wheel}_spin")
        if a is not None:
            q[:, a] = travel / shape.wheel_radius
    return q


# --------------------------------------------------------------------------- overlay


def _font_path() -> str | None:
    """DejaVu Sans, which matplotlib ships; None if matplotlib is absent."""
    spec = importlib.util.find_spec("matplotlib")
    if spec is None or spec.origin is None:
        return None
    path = Path(spec.origin).parent / "mpl-data" / "fonts" / "ttf" / "DejaVuSans.ttf"
    return str(path) if path.is_file() else None


class _Overlay:
    """Text panel (time, error, speed) and a legend, drawn with PIL onto RGB frames."""

    def __init__(self, width: int, height: int, speedup: float, ghost: bool,
                 title: str | None) -> None:
        from PIL import Image, ImageDraw, ImageFont

        self._Image, self._ImageDraw = Image, ImageDraw
        scale = height / 480.0
        size = max(10, round(15 * scale))
        small = max(9, round(12.5 * scale))
        path = _font_path()
        if path is not None:
            self.font = ImageFont.truetype(path, size)
            self.small = ImageFont.truetype(path, small)
        else:  # Pillow's own font (scalable since Pillow 10.1)
            self.font = ImageFont.load_default(size)
            self.small = ImageFont.load_default(small)
        self.speedup = speedup
        self.title = title
        self.pad = round(8 * scale)
        self.line = round(size * 1.35)
        probe = ImageDraw.Draw(Image.new("RGB", (8, 8)))
        self.labels = ["t", "error", "speed"] + (["playback"] if speedup != 1.0 else [])
        label_w = max(probe.textlength(lab, font=self.font) for lab in self.labels)
        value_w = max(probe.textlength(v, font=self.font)
                      for v in ("8888.8 s", "888.8 cm", "-8.88 m/s", f"{speedup:g}x"))
        self.value_right = self.pad + round(label_w + value_w) + round(12 * scale)
        text_w = self.value_right - self.pad
        if title:
            text_w = max(text_w, round(probe.textlength(title, font=self.font)))
        rows = len(self.labels) + (1 if title else 0)
        self.panel = (self.pad, self.pad, self.pad + text_w + 2 * self.pad,
                      self.pad + rows * self.line + self.pad)
        self.panel_mask = self._rounded_mask(self.panel[2] - self.panel[0],
                                             self.panel[3] - self.panel[1], 0.55)
        self.legend, self.legend_alpha, self.legend_at = self._legend(width, height, ghost,
                                                                       scale)

    def _rounded_mask(self, w: int, h: int, alpha: float) -> np.ndarray:
        img = self._Image.new("L", (w, h), 0)
        self._ImageDraw.Draw(img).rounded_rectangle((0, 0, w - 1, h - 1), radius=self.pad,
                                                    fill=round(255 * alpha))
        return (np.asarray(img, dtype=np.float32) / 255.0)[..., None]

    def _legend(self, width: int, height: int, ghost: bool,
                scale: float) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
        """Pre-rendered legend strip (RGB and alpha) for the bottom-left corner."""
        Image, ImageDraw = self._Image, self._ImageDraw
        items: list[tuple[str, str]] = [("dash", "reference"), ("line", "MuJoCo car, trace")]
        if ghost:
            items.append(("box", "ideal kinematic car"))
        probe = ImageDraw.Draw(Image.new("RGB", (8, 8)))
        sw = round(26 * scale)
        gap = round(14 * scale)
        widths = [sw + round(6 * scale) + round(probe.textlength(t, font=self.small))
                  for _, t in items]
        w = sum(widths) + gap * (len(items) - 1) + 2 * self.pad
        h = round(self.small.size * 1.3) + 2 * round(0.6 * self.pad)
        w = min(w, width - 2 * self.pad)
        rgb = Image.new("RGB", (w, h), (0, 0, 0))
        alpha = Image.new("L", (w, h), 0)
        ImageDraw.Draw(alpha).rounded_rectangle((0, 0, w - 1, h - 1), radius=self.pad,
                                                fill=140)
        draw, adraw = ImageDraw.Draw(rgb), ImageDraw.Draw(alpha)
        x, cy = self.pad, h // 2
        lw = max(2, round(3 * scale))

        def col(rgba: tuple[float, ...]) -> tuple[int, int, int]:
            return tuple(round(255 * c) for c in rgba[:3])  # type: ignore[return-value]

        for (kind, text), iw in zip(items, widths, strict=True):
            if kind == "dash":
                for k in range(3):
                    x0 = x + k * sw // 3
                    box = (x0, cy - lw // 2, x0 + sw // 5, cy + lw // 2)
                    draw.rectangle(box, fill=col(REFERENCE_RGBA))
                    adraw.rectangle(box, fill=255)
            elif kind == "line":
                box = (x, cy - lw // 2, x + sw, cy + lw // 2)
                draw.rectangle(box, fill=col(TRACE_RGBA))
                adraw.rectangle(box, fill=255)
            else:
                box = (x, cy - round(5 * scale), x + sw, cy + round(5 * scale))
                draw.rectangle(box, fill=col(GHOST_BODY_RGBA), outline=col(GHOST_WHEEL_RGBA))
                adraw.rectangle(box, fill=200)
            tx = x + sw + round(6 * scale)
            draw.text((tx, cy), text, font=self.small, fill=(235, 235, 235), anchor="lm")
            adraw.text((tx, cy), text, font=self.small, fill=255, anchor="lm")
            x += iw + gap
        at = (self.pad, height - self.pad - h)
        return (np.asarray(rgb, dtype=np.float32),
                (np.asarray(alpha, dtype=np.float32) / 255.0)[..., None], at)

    def draw(self, frame: np.ndarray, t: float, error: float | None, speed: float) -> None:
        """Draw the overlay onto ``frame`` (H, W, 3) uint8, in place."""
        x0, y0, x1, y1 = self.panel
        region = frame[y0:y1, x0:x1].astype(np.float32)
        region *= 1.0 - self.panel_mask
        img = self._Image.fromarray(region.astype(np.uint8))
        draw = self._ImageDraw.Draw(img)
        values = [f"{t:.1f} s", "n/a" if error is None else f"{100.0 * error:.1f} cm",
                  f"{speed:.2f} m/s", f"{self.speedup:g}x"]
        row = 0
        if self.title:
            draw.text((self.pad, self.pad), self.title, font=self.font, fill=(255, 255, 255))
            row = 1
        for label, value in zip(self.labels, values, strict=False):
            y = self.pad + row * self.line
            draw.text((self.pad, y), label, font=self.font, fill=(190, 190, 190))
            draw.text((self.value_right, y), value, font=self.font, fill=(250, 250, 250),
                      anchor="ra")
            row += 1
        frame[y0:y1, x0:x1] = np.asarray(img)
        lx, ly = self.legend_at
        lh, lw = self.legend.shape[:2]
        sub = frame[ly:ly + lh, lx:lx + lw].astype(np.float32)
        frame[ly:ly + lh, lx:lx + lw] = (sub * (1.0 - self.legend_alpha)
                                         + self.legend * self.legend_alpha).astype(np.uint8)


# --------------------------------------------------------------------------- renderer


def _gl_backend() -> str:
    """The OpenGL backend mujoco actually loaded (it reads MUJOCO_GL once, at import)."""
    try:
        from mujoco.rendering.classic import gl_context

        return str(getattr(gl_context, "GLContext", None).__module__).rsplit(".", 1)[-1]
    except Exception:
        return "none"


def _unavailable_message(err: BaseException) -> str:
    env = os.environ.get("MUJOCO_GL", "(unset)")
    loaded = _gl_backend() if mujoco is not None else "none (import mujoco failed)"
    note = ""
    if mujoco is not None and env.lower() != loaded.lower():
        note = (f" mujoco was imported before MUJOCO_GL={env} took effect and uses {loaded!r};"
                " import carsim (or set MUJOCO_GL) before the first `import mujoco`.")
    detail = str(err).strip().splitlines()[0] if str(err).strip() else "no detail"
    return (
        f"cannot create an off-screen OpenGL context (MUJOCO_GL={env}, backend {loaded}:"
        f" {type(err).__name__}: {detail}).{note} On a headless Debian/Ubuntu"
        " machine install Mesa's EGL: `sudo apt-get install libegl1 libegl-mesa0"
        " libgl1-mesa-dri`. The environment variable MUJOCO_GL selects the backend (egl, the"
        " default here; osmesa needs libosmesa6; glfw needs a display) and must be set before"
        " mujoco is first imported. To run without video, pass --no-video."
    )


#: The message of the first failure to make a GL context in this process: a backend does
#: not recover, and a second attempt with GLFW and no display aborts the interpreter.
_GL_FAILURE: str | None = None


def _open_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """A :class:`mujoco.Renderer`, or :class:`RenderUnavailableError` saying how to get one."""
    global _GL_FAILURE
    if _GL_FAILURE is not None:
        raise RenderUnavailableError(_GL_FAILURE)
    backend = _gl_backend()
    if (backend == "glfw" and sys.platform.startswith("linux")
            and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))):
        _GL_FAILURE = _unavailable_message(RuntimeError("GLFW needs a display; DISPLAY is unset"))
        raise RenderUnavailableError(_GL_FAILURE)
    try:
        return mujoco.Renderer(model, height, width, max_geom=model.ngeom + 64)
    except Exception as err:
        _GL_FAILURE = _unavailable_message(err)
        raise RenderUnavailableError(_GL_FAILURE) from err


class TrajectoryRenderer:
    """Renders frames of one physics run (and optional ghost) at arbitrary times.

    Owns an off-screen GL context; use it as a context manager or call :meth:`close`.

    Parameters
    ----------
    physics : Trajectory
        A MuJoCo-plant run with ``qpos`` logged, shape (N, nq) of the model.
    ghost : Trajectory, optional
        The ideal kinematic run over the same time span, drawn as a translucent car.
    model_path : path-like
        The scene the run was simulated in.
    width, height : int
        Frame size [px], even, in ``MIN_FRAME_SIDE..MAX_FRAME_SIDE``.
    camera : {"chase", "overview"}
    overlay : bool
        Draw time, error, speed and a legend (needs Pillow; skipped with a warning if
        it cannot be imported).
    speedup : float
        Simulation seconds per video second (sets the chase camera's smoothing and the
        overlay's speed note).
    quality : RenderQuality
    title : str, optional
        First line of the overlay panel.
    spec : mujoco.MjSpec, optional
        A model built in code (e.g. a variant of the plant's) to render instead of
        ``model_path``; it is copied, never changed.
    reuse : bool
        Repeat the last picture when the scene has not moved by :data:`REUSE_PIXELS`
        (benchmarks turn this off to time every frame).

    Raises
    ------
    ConfigurationError
        For invalid inputs.
    RenderUnavailableError
        If no GL context can be made.
    """

    def __init__(self, physics: Trajectory, *, ghost: Trajectory | None = None,
                 model_path: str | os.PathLike[str] = DEFAULT_MODEL_PATH, width: int = 640,
                 height: int = 480, camera: CameraName = "chase", overlay: bool = True,
                 speedup: float = 1.0, quality: RenderQuality = DEFAULT_QUALITY,
                 title: str | None = None, spec: mujoco.MjSpec | None = None,
                 reuse: bool = True) -> None:
        self._renderer: mujoco.Renderer | None = None
        self.reuse = reuse
        if mujoco is None:
            assert _MUJOCO_IMPORT_ERROR is not None
            raise RenderUnavailableError(_unavailable_message(_MUJOCO_IMPORT_ERROR))
        self.width, self.height = _check_size(width, height)
        self.camera_name = _check_camera(camera)
        self.speedup = _check_positive("speedup", speedup, "")
        if not isinstance(quality, RenderQuality):
            raise ConfigurationError(f"quality must be a RenderQuality, got {quality!r}")
        self.quality = quality
        self.model_path = Path(model_path)
        if spec is None and not self.model_path.is_file():
            raise ConfigurationError(f"model file {self.model_path} does not exist")
        try:
            if spec is None:
                spec = mujoco.MjSpec.from_file(str(self.model_path))
            else:
                spec = spec.copy()  # the caller's spec stays as it was
                self.model_path = Path(f"<MjSpec {spec.modelname}>")
            base = spec.compile()
        except Exception as err:  # mujoco raises ValueError with the parser's message
            raise ConfigurationError(f"cannot load the model {self.model_path}: {err}") from err
        self.qpos = _check_physics(physics, base.nq, self.model_path)
        _check_ghost(ghost, physics)
        self.physics, self.ghost = physics, ghost
        self.t = np.asarray(physics.t, dtype=float)
        self._interp = _Interp(self.t)
        self._ghost_interp = _Interp(np.asarray(ghost.t, dtype=float)) if ghost else None
        self.shape = _CarShape.from_model(base)
        xy = np.asarray(physics.state[:, :2], dtype=float)
        ref = np.asarray(physics.reference[:, 0, :], dtype=float)
        self._xy, self._ref = xy, ref
        self._error = np.asarray(physics.error_norm, dtype=float)
        self._speed = self._signed_speed()
        self._setup_camera(ref, xy)
        self._build_markings(spec, ref, xy)
        for g in spec.geoms:
            if g.type == mujoco.mjtGeom.mjGEOM_PLANE and 0.0 < g.size[2] < PLANE_GRID:
                g.size = [g.size[0], g.size[1], PLANE_GRID]
        model = spec.compile()
        round_kinds = (mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_CAPSULE,
                       mujoco.mjtGeom.mjGEOM_ELLIPSOID)
        visible_round = any(model.geom_type[g] in round_kinds and model.geom_group[g] < 3
                            and model.geom_rgba[g, 3] > 0 for g in range(model.ngeom))
        if not visible_round:
            model.vis.quality.numstacks = min(int(model.vis.quality.numstacks), CYLINDER_STACKS)
        self.model = model
        self.data = mujoco.MjData(model)
        if model.nkey > 0:
            mujoco.mj_resetDataKeyframe(model, self.data, 0)
        self._quat_slots = _quaternion_slots(model)
        self._trace_ids = {key: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
                           for key, name in self._trace_names.items()}
        self._trace_all = np.array(sorted(self._trace_ids.values()), dtype=int)
        model.geom_rgba[self._trace_all, 3] = 0.0
        # Render settings on the private model: buffer size, anti-aliasing, free camera fov.
        vis = model.vis
        # An off-screen buffer of exactly the frame size (scene.xml asks for 1920 x 1080,
        # which with 4x MSAA is 66 MB of buffers for a 640 x 480 video).
        vis.global_.offwidth = self.width
        vis.global_.offheight = self.height
        vis.quality.offsamples = quality.msaa
        if quality.shadows:
            model.light_castshadow[:] = 1
        if self.camera_name == "overview":
            vis.global_.fovy = self._ortho_extent
        # The scene lights sum to more than 1 on up-facing surfaces (headlight 0.6 + sun 0.7
        # + ambient 0.3), which washes colours out from above; tone the headlight down.
        vis.headlight.diffuse[:] = np.minimum(vis.headlight.diffuse, HEADLIGHT_DIFFUSE[
            self.camera_name])
        self.overlay: _Overlay | None = None
        if overlay:
            try:
                self.overlay = _Overlay(self.width, self.height, self.speedup, ghost is not None,
                                        title)
            except ImportError:
                print("carsim.render: Pillow is not importable; frames have no overlay",
                      file=sys.stderr)
        self._renderer = _open_renderer(model, self.width, self.height)
        self._option = mujoco.MjvOption()
        self._option.sitegroup[:] = 0  # the axle sites sit inside the chassis: draw calls only
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        self._last_key: np.ndarray | None = None
        self._last_image = np.zeros((self.height, self.width, 3), dtype=np.uint8)
        self._key_scale = self._pixel_scales(model)
        #: Frames drawn by OpenGL so far (the others repeated an unchanged scene).
        self.drawn = 0

    # -- set-up --------------------------------------------------------------------

    def _pixel_scales(self, model: mujoco.MjModel) -> np.ndarray:
        """Pixels per unit of each entry of the frame key (see :data:`REUSE_PIXELS`).

        An upper bound of how far a change of each coordinate moves something on screen:
        lengths over the metres per pixel at the car; rotations times a lever arm (half
        the car's length for the body, the wheel radius for hinges); camera angles over the
        radians per pixel of the field of view.
        """
        sh = self.shape
        if self.camera_name == "overview":
            m_px = self._m_per_px
            rad_px = 0.0
        else:
            fovy = math.radians(float(model.vis.global_.fovy))
            m_px = 2.0 * CHASE_DISTANCE * math.tan(0.5 * fovy) / self.height
            rad_px = self.height / fovy
        body = float(np.max(np.abs(sh.body_pos[:2]) + sh.body_half[:2]))
        hinge = sh.wheel_radius
        q = np.empty(model.nq)
        for j in range(model.njnt):
            a = int(model.jnt_qposadr[j])
            kind = model.jnt_type[j]
            if kind == mujoco.mjtJoint.mjJNT_FREE:
                q[a:a + 3], q[a + 3:a + 7] = 1.0, 2.0 * body
            elif kind == mujoco.mjtJoint.mjJNT_BALL:
                q[a:a + 4] = 2.0 * body
            elif kind == mujoco.mjtJoint.mjJNT_HINGE:
                q[a] = hinge
            else:
                q[a] = 1.0
        ghost = [1.0, 1.0, body, hinge] if self.ghost is not None else []
        lengths = np.concatenate([q, [1.0, 1.0], ghost, [1.0, 1.0, 1.0]]) / m_px
        camera = np.array([rad_px, rad_px, 0.5 * self.height / CHASE_DISTANCE])
        return np.concatenate([lengths, camera])

    def _signed_speed(self) -> np.ndarray:
        """Speed of the rear axle along the heading [m/s], shape (N,)."""
        if self.t.shape[0] < 2:
            return np.zeros(self.t.shape[0])
        v = np.gradient(self._xy, self.t, axis=0)
        th = np.asarray(self.physics.state[:, 2], dtype=float)
        return v[:, 0] * np.cos(th) + v[:, 1] * np.sin(th)

    def _setup_camera(self, ref: np.ndarray, xy: np.ndarray) -> None:
        aspect = self.width / self.height
        if self.camera_name == "overview":
            pts = [ref, xy]
            if self.ghost is not None:
                pts.append(np.asarray(self.ghost.state[:, :2], dtype=float))
            allp = np.concatenate(pts)
            reach = float(np.max(np.abs(self.shape.body_pos[:2])) + np.max(self.shape.body_half))
            lo, hi = allp.min(axis=0) - reach, allp.max(axis=0) + reach
            size = hi - lo
            extent = max(size[1], size[0] / aspect) * (1.0 + 2.0 * OVERVIEW_MARGIN)
            self._ortho_center = 0.5 * (lo + hi)
            self._ortho_extent = float(max(extent, 2.0))
            self._m_per_px = self._ortho_extent / self.height
            return
        # Chase: smooth the car's centre and heading on a uniform grid of simulation time.
        self._m_per_px = 0.0
        span = float(self.t[-1] - self.t[0])
        n = max(2, min(20000, math.ceil(span / (0.02 * self.speedup)) + 1))
        grid = np.linspace(self.t[0], self.t[-1], n) if span > 0 else self.t[:1].repeat(2)
        # The true heading (unwrapped) and rear-axle position of the MuJoCo car.
        yaw = np.interp(grid, self.t, np.asarray(self.physics.state[:, 2], dtype=float))
        half = 0.5 * self.shape.wheelbase
        centre = np.column_stack([np.interp(grid, self.t, xy[:, i]) for i in range(2)])
        centre += half * np.column_stack([np.cos(yaw), np.sin(yaw)])
        if span > 0:
            sigma = CHASE_SMOOTHING * self.speedup / (grid[1] - grid[0])
            yaw = gaussian_filter1d(yaw, sigma, mode="nearest")
            centre = gaussian_filter1d(centre, sigma, axis=0, mode="nearest")
        self._chase_grid, self._chase_yaw, self._chase_centre = grid, yaw, centre

    def _build_markings(self, spec: mujoco.MjSpec, ref: np.ndarray, xy: np.ndarray) -> None:
        """Add the reference and trace ribbons to the private model, as mesh geoms."""
        mpp = self._m_per_px
        overview = self.camera_name == "overview"
        self._ref_half = max(0.02, 1.1 * mpp) if overview else 0.02
        self._trace_half = max(0.03, 1.5 * mpp) if overview else 0.03
        self._disc_radius = max(0.09, 4.0 * mpp) if overview else 0.09
        dash = max(0.30, 9.0 * mpp) if overview else 0.30
        gap = max(0.18, 6.0 * mpp) if overview else 0.18
        # Reference: dashed, resampled along its arc length.
        pts, s = _resample_by_arc_length(ref, min(0.05, dash / 4), REFERENCE_MAX_POINTS)
        self._trace_names: dict[tuple[int, int], str] = {}
        if pts.shape[0] >= 2:
            mid = 0.5 * (s[:-1] + s[1:])
            on = np.flatnonzero(np.mod(mid, dash + gap) < dash)
            mesh = _ribbon_mesh(_ribbon(pts, self._ref_half, _Z_REFERENCE), on)
            if mesh is not None:
                self._add_mesh(spec, "carsim_reference", mesh, REFERENCE_RGBA)
        # Trace: samples uniformly in time, cut into blocks.
        n_seg = min(TRACE_MAX_SEGMENTS, self.t.shape[0] - 1)
        self._trace_n = n_seg
        if n_seg < 1:
            self._trace_t = self.t[:1]
            self._trace_pts = xy[:1]
            return
        tt = np.linspace(self.t[0], self.t[-1], n_seg + 1)
        tp = np.column_stack([np.interp(tt, self.t, xy[:, 0]), np.interp(tt, self.t, xy[:, 1])])
        self._trace_t, self._trace_pts = tt, tp
        self._trace_edges = _ribbon(tp, self._trace_half, _Z_TRACE)
        for level, size in enumerate(TRACE_BLOCKS):
            if size > n_seg:
                continue
            for index in range(n_seg // size):
                mesh = _ribbon_mesh(self._trace_edges,
                                    np.arange(index * size, (index + 1) * size))
                if mesh is not None:
                    name = f"carsim_trace_{level}_{index}"
                    self._add_mesh(spec, name, mesh, TRACE_RGBA)
                    self._trace_names[(level, index)] = name

    @staticmethod
    def _add_mesh(spec: mujoco.MjSpec, name: str, mesh: tuple[np.ndarray, np.ndarray],
                  rgba: tuple[float, ...]) -> None:
        verts, faces = mesh
        m = spec.add_mesh()
        m.name = name
        m.uservert = verts.ravel().tolist()
        m.userface = faces.ravel().astype(int).tolist()
        m.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
        g = spec.worldbody.add_geom()
        g.name = name
        g.type = mujoco.mjtGeom.mjGEOM_MESH
        g.meshname = name
        g.contype = 0
        g.conaffinity = 0
        g.density = 0.0
        g.group = 1
        g.rgba = list(rgba)

    # -- per frame -----------------------------------------------------------------

    @property
    def t_span(self) -> tuple[float, float]:
        """First and last logged times [s]."""
        return float(self.t[0]), float(self.t[-1])

    def _place_camera(self, tq: float) -> None:
        cam = self._cam
        if self.camera_name == "overview":
            cam.orthographic = 1
            cam.lookat[:] = (*self._ortho_center, 0.0)
            cam.distance = 50.0
            cam.azimuth = 90.0
            cam.elevation = -90.0
            return
        grid = self._chase_grid
        yaw = float(np.interp(tq, grid, self._chase_yaw))
        cx = float(np.interp(tq, grid, self._chase_centre[:, 0]))
        cy = float(np.interp(tq, grid, self._chase_centre[:, 1]))
        cam.orthographic = 0
        cam.lookat[:] = (cx, cy, 0.25)
        cam.distance = CHASE_DISTANCE
        cam.azimuth = math.degrees(yaw) + CHASE_AZIMUTH_OFFSET
        cam.elevation = CHASE_ELEVATION

    def _show_trace(self, tq: float, current: np.ndarray) -> None:
        rgba = self.model.geom_rgba
        if self._trace_all.size:
            rgba[self._trace_all, 3] = 0.0
        if self._trace_n < 1:
            return
        tt = self._trace_t
        dt = (tt[-1] - tt[0]) / self._trace_n
        done = min(self._trace_n, max(0, math.floor((tq - tt[0]) / dt + 1e-9)))
        blocks, rest = _trace_blocks(done, self._trace_n)
        for key in blocks:
            gid = self._trace_ids.get(key, -1)
            if gid >= 0:
                rgba[gid, 3] = 1.0
        self._pending_segments = [(self._trace_pts[k], self._trace_pts[k + 1])
                                  for k in range(rest, done)]
        if done < self._trace_n:
            self._pending_segments.append((self._trace_pts[done], current))

    def _add_geom(self, scene: mujoco.MjvScene, kind: int, size: Sequence[float],
                  pos: np.ndarray, mat: np.ndarray, rgba: Sequence[float]) -> None:
        if scene.ngeom >= scene.maxgeom:
            raise RuntimeError(f"scene.maxgeom = {scene.maxgeom} exhausted")
        g = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(g, kind, np.asarray(size, dtype=float), np.asarray(pos, dtype=float),
                            np.asarray(mat, dtype=float).ravel(),
                            np.asarray(rgba, dtype=np.float32))
        g.category = mujoco.mjtCatBit.mjCAT_DECOR
        scene.ngeom += 1

    def _add_segments(self, scene: mujoco.MjvScene) -> None:
        for a, b in self._pending_segments:
            d = b - a
            length = float(math.hypot(d[0], d[1]))
            if length < 1e-6:
                continue
            yaw = math.atan2(d[1], d[0])
            mid = np.array([0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), _Z_TRACE - 0.002])
            self._add_geom(scene, mujoco.mjtGeom.mjGEOM_BOX,
                           (0.5 * length + 0.5 * self._trace_half, self._trace_half, 0.002),
                           mid, _yaw_matrix(yaw), TRACE_RGBA)

    def _add_ghost(self, scene: mujoco.MjvScene, state: np.ndarray) -> None:
        x, y, th, psi = state
        sh = self.shape
        R = _yaw_matrix(float(th))
        origin = np.array([x, y, sh.ride_height])
        inflate = 0.012  # a shell just outside the MuJoCo car where the two coincide
        self._add_geom(scene, mujoco.mjtGeom.mjGEOM_BOX, sh.body_half + inflate,
                       origin + R @ sh.body_pos, R, GHOST_BODY_RGBA)
        left, right = sh.knuckles(float(psi))
        for k, steer in enumerate((0.0, 0.0, left, right)):
            Rw = _yaw_matrix(float(th) + steer) @ _AXLE_TO_Z
            self._add_geom(scene, mujoco.mjtGeom.mjGEOM_CYLINDER,
                           (sh.wheel_radius + inflate, sh.wheel_half_width + inflate, 0.0),
                           origin + R @ sh.wheels[k], Rw, GHOST_WHEEL_RGBA)

    def frame(self, tq: float) -> np.ndarray:
        """The picture at simulation time ``tq`` [s] (clamped to the run), (H, W, 3) uint8."""
        if self._renderer is None:
            raise RuntimeError("TrajectoryRenderer is closed")
        tq = float(tq)
        qpos, target, ghost, key = self._pose(tq)
        last = self._last_key
        if self.reuse and last is not None and np.max(np.abs(key - last)) < REUSE_PIXELS:
            img = self._last_image.copy()
        else:
            img = self._draw(tq, qpos, target, ghost)
            self._last_key, self._last_image = key, img.copy()
            self.drawn += 1
        if self.overlay is not None:
            error = float(self._interp.rows(self._error[:, None], tq)[0])
            speed = float(self._interp.rows(self._speed[:, None], tq)[0])
            self.overlay.draw(img, tq, error if math.isfinite(error) else None, speed)
        return img

    def _pose(self, tq: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Car qpos, desired point, ghost state at ``tq``, and the frame key [px].

        Places the camera as a side effect.
        """
        qpos = interpolate_qpos(self._interp, self.qpos, self._quat_slots, tq)
        target = self._interp.rows(self._ref, tq)
        ghost = (self._ghost_interp.rows(np.asarray(self.ghost.state, dtype=float), tq)
                 if self.ghost is not None and self._ghost_interp is not None else np.zeros(0))
        self._place_camera(tq)
        cam = self._cam
        key = np.concatenate([qpos, target, ghost, cam.lookat,
                              np.radians([cam.azimuth, cam.elevation]), [cam.distance]])
        return qpos, target, ghost, key * self._key_scale

    def drawn_mask(self, times: np.ndarray) -> np.ndarray:
        """Which of the frames at ``times`` [s] :meth:`frame` would draw (not repeat).

        Cheap (no rendering); for progress estimates and benchmarks.
        """
        out = np.ones(len(times), dtype=bool)
        if not self.reuse:
            return out
        last = None
        for i, tq in enumerate(times):
            key = self._pose(float(tq))[3]
            if last is not None and np.max(np.abs(key - last)) < REUSE_PIXELS:
                out[i] = False
            else:
                last = key
        return out

    def _draw(self, tq: float, qpos: np.ndarray, target: np.ndarray,
              ghost: np.ndarray) -> np.ndarray:
        """Pose the car, add the markings and render (no overlay)."""
        model, data = self.model, self.data
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_camlight(model, data)
        self._show_trace(tq, self._interp.rows(self._xy, tq))
        r = self._renderer
        assert r is not None
        r.update_scene(data, self._cam, self._option)
        scene = r.scene
        scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = self.quality.reflections
        scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.quality.shadows
        scene.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = self.quality.skybox
        self._add_segments(scene)
        self._add_geom(scene, mujoco.mjtGeom.mjGEOM_CYLINDER, (self._disc_radius, 0.004, 0.0),
                       np.array([target[0], target[1], _Z_DISC]), np.eye(3), REFERENCE_RGBA)
        if ghost.size:
            self._add_ghost(scene, ghost)
        return r.render()

    def close(self) -> None:
        """Free the GL context."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> TrajectoryRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # at interpreter shutdown
            self.close()


# --------------------------------------------------------------------------- progress


class _Progress:
    """A ``\\r`` progress line on stderr, or a user callback, or nothing."""

    def __init__(self, progress: ProgressArg, total: int, label: str) -> None:
        self.total = total
        self.label = label
        self.callback: Callable[[int, int], None] | None = None
        self.bar = False
        if callable(progress):
            self.callback = progress
        elif progress is None:
            self.bar = bool(getattr(sys.stderr, "isatty", lambda: False)())
        else:
            self.bar = bool(progress)
        self.start = time.perf_counter()
        self._last = -1.0

    def __call__(self, done: int) -> None:
        if self.callback is not None:
            self.callback(done, self.total)
        if not self.bar:
            return
        now = time.perf_counter()
        if done < self.total and now - self._last < 0.2:
            return
        self._last = now
        elapsed = now - self.start
        rate = done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - done) / rate if rate > 0 else 0.0
        width = 28
        fill = round(width * done / self.total) if self.total else width
        sys.stderr.write(f"\r{self.label} [{'#' * fill}{'.' * (width - fill)}] {done}/{self.total}"
                         f" frames {rate:5.1f} fps, ETA {eta:4.0f} s ")
        if done >= self.total:
            sys.stderr.write("\n")
        sys.stderr.flush()

    def abort(self) -> None:
        if self.bar:
            sys.stderr.write("\n")
            sys.stderr.flush()


# --------------------------------------------------------------------------- video


class _Abort(BaseException):
    """Thrown into the encoder generator so that imageio-ffmpeg kills ffmpeg at once."""


def _publish(tmp: Path, path: Path) -> None:
    """Give the finished temporary file the usual permissions, then rename it into place."""
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(tmp, 0o666 & ~mask)  # mkstemp creates files readable by the owner only
    os.replace(tmp, path)


def _check_out_path(out_path: str | os.PathLike[str]) -> Path:
    path = Path(out_path)
    if path.suffix.lower() != ".mp4":
        raise ConfigurationError(f"video path {path} must end in .mp4 (H.264 in MP4)")
    if not path.parent.is_dir():
        raise ConfigurationError(f"directory {path.parent} of the video does not exist")
    return path


def render_video(physics: Trajectory, out_path: str | os.PathLike[str], *,
                 ghost: Trajectory | None = None,
                 model_path: str | os.PathLike[str] = DEFAULT_MODEL_PATH, fps: float = 30.0,
                 speedup: float = 1.0, width: int = 640, height: int = 480,
                 camera: CameraName = "chase", overlay: bool = True,
                 progress: ProgressArg = None, quality: RenderQuality = DEFAULT_QUALITY,
                 title: str | None = None, spec: mujoco.MjSpec | None = None) -> VideoInfo:
    """Render a MuJoCo run to an MP4 video (H.264, yuv420p), written atomically.

    Parameters
    ----------
    physics : Trajectory
        MuJoCo-plant run with ``qpos`` (N, nq) logged.
    out_path : path-like
        Destination ``*.mp4``; replaced only once the video is complete.
    ghost : Trajectory, optional
        Ideal kinematic run on the same time span, drawn as a translucent car.
    model_path : path-like
        Scene the run was simulated in (default ``models/scene.xml``).
    fps : float
        Video frame rate [frame/s].
    speedup : float
        Simulation seconds per video second (the 400 s circle at 10 gives a 40 s video).
    width, height : int
        Frame size [px]; even. The model's off-screen buffer is enlarged when needed.
    camera : {"chase", "overview"}
        Chase camera behind the car, or a top-down map of the whole run.
    overlay : bool
        Time, tracking error, speed and legend.
    progress : bool, callable or None
        ``None``: a progress line on stderr if it is a terminal; ``True``/``False``: always /
        never; a callable ``f(frames_done, frames_total)`` is called after every frame (an
        exception it raises aborts the render cleanly).
    quality : RenderQuality
        Anti-aliasing, reflections, shadows, x264 preset and CRF.
    title : str, optional
        First line of the overlay.
    spec : mujoco.MjSpec, optional
        Model built in code, rendered instead of ``model_path`` (copied).

    Returns
    -------
    VideoInfo

    Raises
    ------
    ConfigurationError
        Invalid inputs (before any file is created).
    RenderUnavailableError
        No off-screen GL context.
    """
    wall0 = time.perf_counter()
    fps = _check_positive("fps", fps, "frame/s")
    speedup = _check_positive("speedup", speedup, "")
    _check_size(width, height)
    _check_camera(camera)
    path = _check_out_path(out_path)
    import imageio_ffmpeg

    with TrajectoryRenderer(physics, ghost=ghost, model_path=model_path, width=width,
                            height=height, camera=camera, overlay=overlay, speedup=speedup,
                            quality=quality, title=title, spec=spec) as renderer:
        times = frame_times(*renderer.t_span, fps, speedup)
        bar = _Progress(progress, len(times), f"video {path.name}")
        fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.tmp-", suffix=".mp4",
                                        dir=path.parent)
        os.close(fd)
        tmp = Path(tmp_name)
        writer = None
        render_s = encode_s = 0.0
        try:
            writer = imageio_ffmpeg.write_frames(
                str(tmp), (renderer.width, renderer.height), fps=fps, codec="libx264",
                pix_fmt_in="rgb24", pix_fmt_out="yuv420p", quality=None, macro_block_size=2,
                ffmpeg_log_level="error",
                output_params=["-preset", quality.preset, "-crf", str(quality.crf),
                               "-movflags", "+faststart", "-f", "mp4"])
            writer.send(None)
            for i, tq in enumerate(times):
                t0 = time.perf_counter()
                img = renderer.frame(float(tq))
                t1 = time.perf_counter()
                writer.send(img)
                render_s += t1 - t0
                encode_s += time.perf_counter() - t1
                bar(i + 1)
            t1 = time.perf_counter()
            writer.close()
            writer = None
            encode_s += time.perf_counter() - t1
            if tmp.stat().st_size == 0:
                raise RuntimeError(f"ffmpeg wrote an empty file {tmp}")
            _publish(tmp, path)
            drawn = renderer.drawn
        except BaseException:
            bar.abort()
            if writer is not None:
                try:
                    writer.throw(_Abort())
                except (_Abort, StopIteration):
                    pass
                except Exception:  # the original error matters more than the encoder's
                    pass
            tmp.unlink(missing_ok=True)
            raise
    return VideoInfo(path=path, frames=len(times), drawn_frames=drawn, fps=fps,
                     width=int(width), height=int(height), duration=len(times) / fps,
                     sim_span=(float(times[0]), float(times[-1])),
                     speedup=speedup, camera=str(camera), render_seconds=render_s,
                     encode_wait=encode_s, wall_time=time.perf_counter() - wall0)


def render_frame(physics: Trajectory, t: float, *, ghost: Trajectory | None = None,
                 model_path: str | os.PathLike[str] = DEFAULT_MODEL_PATH, width: int = 640,
                 height: int = 480, camera: CameraName = "chase", overlay: bool = True,
                 speedup: float = 1.0, quality: RenderQuality = DEFAULT_QUALITY,
                 title: str | None = None, spec: mujoco.MjSpec | None = None) -> np.ndarray:
    """One frame at simulation time ``t`` [s], as in :func:`render_video`; (H, W, 3) uint8."""
    with TrajectoryRenderer(physics, ghost=ghost, model_path=model_path, width=width,
                            height=height, camera=camera, overlay=overlay, speedup=speedup,
                            quality=quality, title=title, spec=spec) as renderer:
        return renderer.frame(t)


def save_still(physics: Trajectory, out_path: str | os.PathLike[str], t: float | None = None,
               **kwargs: object) -> Path:
    """Write one frame as a PNG, atomically; ``t`` defaults to the end of the run.

    Keyword arguments are those of :func:`render_frame`.
    """
    from PIL import Image

    path = Path(out_path)
    if not path.parent.is_dir():
        raise ConfigurationError(f"directory {path.parent} of the still does not exist")
    tq = float(physics.t[-1]) if t is None else float(t)
    img = render_frame(physics, tq, **kwargs)  # type: ignore[arg-type]
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.tmp-", suffix=".png", dir=path.parent)
    os.close(fd)
    try:
        Image.fromarray(img).save(tmp, format="PNG")
        _publish(Path(tmp), path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path

