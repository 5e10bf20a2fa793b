"""Limits checked before a run starts: memory, video length, the OpenGL backend.

A run keeps its whole log in memory (the report needs all of it), so its size is known
from the scenario before the first step: samples x bytes per sample for each plant, plus
the video's frames. :func:`check_budget` refuses a run whose estimate exceeds the limit
(:data:`DEFAULT_MEMORY_LIMIT`, or ``CARSIM_MEMORY_LIMIT_MB`` in the environment) with an
error naming both, instead of growing until the kernel kills it. The per-sample figures
are upper bounds measured by ``benchmarks/memory_per_sample.py``, declared per run in
:data:`carsim.roster.ROSTER` (``RunKind.bytes_per_sample``): the Python tuples of the loop,
the arrays built from them, the CSV columns and the plots' copies.
"""

from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass

from carsim.errors import ConfigurationError
from carsim.roster import ROSTER, PlantChoice, parse_plants

#: Memory of the process before any run (interpreter, numpy, scipy, mujoco, matplotlib);
#: the benchmark's short runs peak at 140-180 MB.
BASE_BYTES = 300 * 1024**2
#: Memory per video frame [bytes] while rendering (frame times, trace, interpolation).
BYTES_PER_FRAME = 200
#: Size on disk per CSV value [bytes] (``repr`` of a float and a comma).
CSV_BYTES_PER_VALUE = 22
#: CSV columns per sample, an upper bound over the plants.
CSV_COLUMNS = 30
#: Size on disk of the plots [bytes].
PLOT_BYTES = 3 * 1024**2
#: Size on disk per video frame at 640x480 [bytes]; scaled by the pixel count.
VIDEO_BYTES_PER_FRAME = 40_000
#: Default memory limit [bytes]; ``CARSIM_MEMORY_LIMIT_MB`` overrides it.
DEFAULT_MEMORY_LIMIT = 4 * 1024**3
#: Environment variable of the memory limit [MB].
MEMORY_LIMIT_ENV = "CARSIM_MEMORY_LIMIT_MB"
#: Most video frames: at the renderer's ~60 frame/s, about half an hour of rendering.
MAX_VIDEO_FRAMES = 100_000
#: Highest video frame rate [frame/s].
MAX_FPS = 240

#: Values of MUJOCO_GL that mujoco accepts on Linux (it raises at import on any other).
GL_BACKENDS = ("egl", "osmesa", "glfw", "glx", "enable", "enabled", "on", "true", "1", "")
GL_DISABLED = ("disable", "disabled", "off", "false", "0")


@dataclass(frozen=True)
class Budget:
    """What a run will hold and write, estimated before it starts.

    Attributes
    ----------
    samples : int
        Logged samples per run.
    runs : tuple of str
        Run labels.
    frames : int
        Video frames (0 without a video).
    memory_bytes : int
        Estimated peak memory [bytes].
    disk_bytes : int
        Estimated size of the report folder [bytes].
    """

    samples: int
    runs: tuple[str, ...]
    frames: int
    memory_bytes: int
    disk_bytes: int


def memory_limit() -> int:
    """The memory limit [bytes]: ``CARSIM_MEMORY_LIMIT_MB`` if set, else the default."""
    text = os.environ.get(MEMORY_LIMIT_ENV)
    if text is None or not text.strip():
        return DEFAULT_MEMORY_LIMIT
    try:
        mb = float(text)
    except ValueError:
        mb = math.nan
    if not (math.isfinite(mb) and mb > 0):
        raise ConfigurationError(f"{MEMORY_LIMIT_ENV}={text!r} must be a number of MB > 0")
    return int(mb * 1024**2)


def video_frames(horizon: float, fps: float, speedup: float) -> int:
    """Number of frames of a video of a run of length ``horizon`` [s] (see frame_times)."""
    n = horizon * fps / speedup
    if not math.isfinite(n) or n > 10 * MAX_VIDEO_FRAMES:
        return 10 * MAX_VIDEO_FRAMES + 1  # far past the limit: the exact count is moot
    return math.floor(n + 1e-9) + 1


def estimate(horizon: float, control_period: float, plant: PlantChoice, frames: int = 0,
             pixels: int = 640 * 480) -> Budget:
    """Estimate memory and disk use of a run (no simulation).

    Parameters
    ----------
    horizon, control_period : float
        Length of the run and control period [s].
    plant : str or sequence of str
        Which plants run (:func:`carsim.roster.parse_plants`).
    frames : int
        Video frames (0: no video).
    pixels : int
        Pixels per video frame.
    """
    samples = round(horizon / control_period) + 1
    kinds = ROSTER.runs(parse_plants(plant))
    runs = tuple(r.label for r in kinds)
    memory = BASE_BYTES + samples * sum(r.bytes_per_sample for r in kinds)
    memory += frames * BYTES_PER_FRAME
    disk = float(samples * len(runs) * CSV_COLUMNS * CSV_BYTES_PER_VALUE + PLOT_BYTES)
    disk += frames * VIDEO_BYTES_PER_FRAME * max(1.0, pixels / (640 * 480))
    return Budget(samples, runs, frames, int(memory), int(disk))


def check_budget(budget: Budget, what: str) -> None:
    """Refuse a run whose estimate exceeds the memory limit or the frame limit.

    Raises
    ------
    ConfigurationError
        Naming the estimate, the limit and what to change.
    """
    if budget.frames > MAX_VIDEO_FRAMES:
        raise ConfigurationError(
            f"{what}: the video would have {budget.frames:,} frames; at most"
            f" {MAX_VIDEO_FRAMES:,}. Raise --speedup, lower --fps or pass --no-video")
    limit = memory_limit()
    if budget.memory_bytes > limit:
        raise ConfigurationError(
            f"{what}: the run would hold about {budget.memory_bytes / 1024**3:.3g} GB"
            f" ({budget.samples:,} samples x {len(budget.runs)} run(s)), above the limit of"
            f" {limit / 1024**3:.3g} GB. Shorten the horizon, lengthen the control period,"
            f" run one plant (--plant), or raise the limit with {MEMORY_LIMIT_ENV}")


def prepare_gl(video: bool) -> None:
    """Make the OpenGL backend fit the run: checked when a video is asked for, else unused.

    Without a video, an invalid ``MUJOCO_GL`` (which makes ``import mujoco`` itself fail) is
    replaced by ``disable`` for this process, since nothing will render. With a video, an
    invalid value, a disabled backend or a backend that cannot make an off-screen context
    is reported now, before the simulation.

    Raises
    ------
    ConfigurationError or RenderUnavailableError
        When a video is asked for and cannot be rendered.
    """
    env = os.environ.get("MUJOCO_GL", "").strip().lower()
    if not video:
        if env not in GL_BACKENDS + GL_DISABLED and "mujoco" not in sys.modules:
            os.environ["MUJOCO_GL"] = "disable"
        return
    if env not in GL_BACKENDS:
        raise ConfigurationError(
            f"MUJOCO_GL={os.environ.get('MUJOCO_GL')!r} cannot render a video; use egl"
            " (headless, the default), osmesa or glfw (needs a display), or pass --no-video")
    from carsim.render.gl import check_gl_context  # imports mujoco: after MUJOCO_GL is set

    check_gl_context()
