"""Render and encoder options, and the checks every entry point runs before any work.

Quality and encoder defaults, and why
-------------------------------------
:data:`DEFAULT_QUALITY`: **4x MSAA, no floor reflection, no sky, no shadows; x264
``veryfast``, CRF 20, yuv420p.** Anti-aliasing is what keeps thin paths, dashes and wheel
edges from crawling when the camera moves; it costs 2x and is kept. The floor reflection
(``reflectance`` 0.1) is barely visible from above and renders the scene twice; the sky is
never in view (see :class:`RenderQuality`) yet costs 1.5x; shadows (the scene's light has
``castshadow="false"``) would cost 4-6x. ``veryfast`` runs faster than the renderer, in its
own process, so it overlaps rendering, and gives the smallest files of the presets tried at
the same CRF (``ultrafast`` has no B-frames nor CABAC: 5x the size); CRF 20 shows no banding
or blocking on the checker floor. The measurements behind these figures are in
``benchmarks/README.md`` (``python benchmarks/render_speed.py``).

Everything is overridable through :class:`RenderQuality`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from carsim.errors import ConfigurationError
from carsim.trajectory import Trajectory

#: Camera names :func:`carsim.render.render_video` accepts.
CAMERAS = ("chase", "overview")

CameraName = Literal["chase", "overview"]

#: Largest frame side [px]: 4096 is the smallest GL_MAX_RENDERBUFFER_SIZE of current drivers,
#: and a 4096 x 4096 frame already takes 0.5 s per frame on the CPU renderer.
MAX_FRAME_SIDE = 4096
#: Smallest frame side [px]: below this the overlay cannot be read.
MIN_FRAME_SIDE = 64
#: Start and end of the ghost's time span may differ from the physics run's by this [s].
SPAN_TOL = 1e-6
#: x264 presets accepted by :class:`RenderQuality`.
X264_PRESETS = ("ultrafast", "superfast", "veryfast", "faster", "fast", "medium", "slow",
                "slower", "veryslow")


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


def check_size(width: object, height: object) -> tuple[int, int]:
    """Frame size [px] as ints: even, in ``MIN_FRAME_SIDE..MAX_FRAME_SIDE``."""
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


def check_positive(name: str, value: object, unit: str) -> float:
    """``value`` as a float, if it is a finite number > 0."""
    ok = (isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
          and math.isfinite(float(value)) and float(value) > 0)
    if not ok:
        raise ConfigurationError(f"{name} = {value!r} {unit} must be a finite number > 0")
    return float(value)  # type: ignore[arg-type]


def check_camera(camera: object) -> str:
    """``camera`` if it is one of :data:`CAMERAS`."""
    if camera not in CAMERAS:
        raise ConfigurationError(
            f"unknown camera {camera!r}; allowed: {', '.join(repr(c) for c in CAMERAS)}"
        )
    return str(camera)


def check_physics(physics: Trajectory, nq: int, model_path: object) -> np.ndarray:
    """The run's ``qpos``, shape (N, nq), after checking it fits the model and its times."""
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


def check_ghost(ghost: Trajectory | None, physics: Trajectory) -> None:
    """A ghost must be a Trajectory over the physics run's time span, with finite states."""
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
    :func:`carsim.render.render_video` would raise."""
    check_size(width, height)
    check_positive("fps", fps, "frame/s")
    check_positive("speedup", speedup, "")
    check_camera(camera)


def frame_times(t_start: float, t_end: float, fps: float, speedup: float = 1.0) -> np.ndarray:
    """Simulation times of the video frames [s], shape (n,).

    Frame ``i`` shows ``t_start + i * speedup / fps``; the last frame is the last such time
    not after ``t_end`` (so a run of length ``T`` gives ``floor(T fps / speedup) + 1``
    frames, the final state included).
    """
    fps = check_positive("fps", fps, "frame/s")
    speedup = check_positive("speedup", speedup, "")
    dt = speedup / fps
    n = math.floor((t_end - t_start) / dt + 1e-9) + 1
    return t_start + dt * np.arange(max(n, 1))
