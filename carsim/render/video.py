"""Frames to files: the MP4 video (x264 in its own process) and PNG stills, both atomic."""

from __future__ import annotations

import contextlib
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from carsim.atomic import atomic_path
from carsim.console import Progress
from carsim.errors import ConfigurationError
from carsim.render.gl import mujoco
from carsim.render.options import (
    DEFAULT_QUALITY,
    CameraName,
    RenderQuality,
    check_camera,
    check_positive,
    check_size,
    frame_times,
)
from carsim.render.renderer import TrajectoryRenderer, render_frame
from carsim.render.scene import DEFAULT_MODEL_PATH
from carsim.trajectory import Trajectory

#: ``progress`` of :func:`render_video`: a bar switch, or a callback (frames done, total).
ProgressArg = bool | Callable[[int, int], None] | None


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
        did not change (e.g. a parked car), see
        :data:`~carsim.render.renderer.REUSE_PIXELS`.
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


class _Abort(BaseException):
    """Thrown into the encoder generator so that imageio-ffmpeg kills ffmpeg at once."""


def _check_out_path(out_path: str | os.PathLike[str]) -> Path:
    path = Path(out_path)
    if path.suffix.lower() != ".mp4":
        raise ConfigurationError(f"video path {path} must end in .mp4 (H.264 in MP4)")
    if not path.parent.is_dir():
        raise ConfigurationError(f"directory {path.parent} of the video does not exist")
    return path


def _progress_mode(progress: ProgressArg) -> str:
    """:class:`~carsim.console.Progress` mode of a ``progress`` argument."""
    if callable(progress):
        return "off"  # the caller reports
    return "auto" if progress is None else ("bar" if progress else "off")


#: Seconds of video a video goes on after the run's last event, or after the car has come
#: to rest (the end of the parking run, where the car then stands still).
TAIL_SECONDS = 3.0
#: The car is at rest once it stays this close to its final position [m]: the parking car
#: closes its last 5 cm over 45 s at under 5 mm/s, a creep no one sees at video speed.
REST_DISTANCE = 0.05


def rest_time(physics: Trajectory) -> float | None:
    """Time [s] from which the car stays within :data:`REST_DISTANCE` of where it ends,
    None if it is still moving at the end of the run."""
    xy = np.asarray(physics.state[:, :2], dtype=float)
    t = np.asarray(physics.t, dtype=float)
    moving = np.flatnonzero(np.hypot(*(xy - xy[-1]).T) > REST_DISTANCE)
    k = int(moving[-1]) + 1 if moving.size else 0
    return float(t[k]) if k < len(t) - 1 else None


def video_end(physics: Trajectory, speedup: float,
              after: float | None = None) -> float | None:
    """Simulation time [s] at which the video of ``physics`` ends, None for the run's end.

    ``after`` seconds of video after the later of the run's last event and the car coming
    to rest (:func:`rest_time`); ``math.inf`` renders the whole run. When None:
    :data:`TAIL_SECONDS` after that for a run that ends at rest (the parking), else the
    whole run.
    """
    if after is not None and after != math.inf:
        check_positive("end_after", after, "s of video")
    rest = rest_time(physics)
    if after is None:
        if rest is None:
            return None
        after = TAIL_SECONDS
    if not math.isfinite(after):
        return None
    marks = [float(e.t) for e in physics.events] + ([rest] if rest is not None else [])
    if not marks:
        return None
    end = max(marks) + after * speedup
    return end if end < float(physics.t[-1]) else None


def render_video(physics: Trajectory, out_path: str | os.PathLike[str], *,
                 ghost: Trajectory | None = None,
                 model_path: str | os.PathLike[str] = DEFAULT_MODEL_PATH, fps: float = 30.0,
                 speedup: float = 1.0, width: int = 640, height: int = 480,
                 camera: CameraName = "chase", overlay: bool = True,
                 progress: ProgressArg = None, quality: RenderQuality = DEFAULT_QUALITY,
                 title: str | None = None, spec: mujoco.MjSpec | None = None,
                 goal: object = None, waypoints: object = None,
                 end_after: float | None = None) -> VideoInfo:
    """Render a MuJoCo run to an MP4 video (H.264, yuv420p), written atomically.

    Parameters
    ----------
    physics : Trajectory
        MuJoCo-plant run with ``qpos`` (N, nq) logged.
    out_path : path-like
        Destination ``*.mp4``; replaced only once the video is complete.
    ghost : Trajectory, optional
        Ideal kinematic run on the same time span, drawn as a magenta wireframe car and,
        magnified, in the deviation inset.
    model_path : path-like
        Scene the run was simulated in (default: the MuJoCo plant's scene).
    fps : float
        Video frame rate [frame/s].
    speedup : float
        Simulation seconds per video second (the 400 s circle at 10 gives a 40 s video).
    width, height : int
        Frame size [px]; even. The model's off-screen buffer is enlarged when needed.
    camera : {"chase", "overview"}
        Chase camera behind the car, or a top-down map of the whole run.
    overlay : bool
        Time, errors, speed, legend, scale bar, events, deviation inset, strip chart.
    progress : bool, callable or None
        Progress on stderr (:class:`carsim.console.Progress`): ``None`` a bar on a
        terminal and a plain line every few seconds otherwise; ``True`` / ``False`` a bar
        always / never; a callable ``f(frames_done, frames_total)`` is called after every
        frame instead (an exception it raises aborts the render cleanly).
    quality : RenderQuality
        Anti-aliasing, reflections, shadows, x264 preset and CRF.
    title : str, optional
        First line of the overlay.
    spec : mujoco.MjSpec, optional
        Model built in code, rendered instead of ``model_path`` (copied).
    goal : (x, y), optional
        The reference's resting point [m] (``reference.goal``), drawn as a gold ring.
    waypoints : array_like, shape (M, 2), optional
        The reference's waypoints [m] (``WaypointReference.points``).
        :func:`carsim.render.reference_marks` gives both from a reference.
    end_after : float, optional
        End the video this many seconds of video after the run's last event or the car
        coming to rest, whichever is later (:func:`video_end`; the panel says so);
        ``math.inf`` renders the whole run. Default: the whole run, unless the car comes to
        rest before its end (the parking), which ends :data:`TAIL_SECONDS` after that.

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
    fps = check_positive("fps", fps, "frame/s")
    speedup = check_positive("speedup", speedup, "")
    check_size(width, height)
    check_camera(camera)
    path = _check_out_path(out_path)
    import imageio_ffmpeg

    callback = progress if callable(progress) else None
    end = video_end(physics, speedup, end_after)
    with TrajectoryRenderer(physics, ghost=ghost, model_path=model_path, width=width,
                            height=height, camera=camera, overlay=overlay, speedup=speedup,
                            quality=quality, title=title, spec=spec, goal=goal,
                            waypoints=waypoints, video_end=end) as renderer:
        t0, t1 = renderer.t_span
        times = frame_times(t0, t1 if end is None else min(t1, end), fps, speedup)
        n = len(times)
        bar = Progress(f"video {path.name}", n, "frames", mode=_progress_mode(progress))
        render_s = encode_s = 0.0
        with atomic_path(path) as tmp:
            writer = None
            try:
                writer = imageio_ffmpeg.write_frames(
                    str(tmp), (renderer.width, renderer.height), fps=fps, codec="libx264",
                    pix_fmt_in="rgb24", pix_fmt_out="yuv420p", quality=None,
                    macro_block_size=2, ffmpeg_log_level="error",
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
                    if callback is not None:
                        callback(i + 1, n)
                    bar.update(i + 1)
                t1 = time.perf_counter()
                writer.close()
                writer = None
                encode_s += time.perf_counter() - t1
                if tmp.stat().st_size == 0:
                    raise RuntimeError(f"ffmpeg wrote an empty file {tmp}")
            except BaseException:
                bar.close()
                if writer is not None:
                    # The original error matters more than the encoder's.
                    with contextlib.suppress(_Abort, StopIteration, Exception):
                        writer.throw(_Abort())
                raise
        drawn = renderer.drawn
    return VideoInfo(path=path, frames=n, drawn_frames=drawn, fps=fps,
                     width=int(width), height=int(height), duration=n / fps,
                     sim_span=(float(times[0]), float(times[-1])),
                     speedup=speedup, camera=str(camera), render_seconds=render_s,
                     encode_wait=encode_s, wall_time=time.perf_counter() - wall0)


def save_still(physics: Trajectory, out_path: str | os.PathLike[str], t: float | None = None,
               **kwargs: object) -> Path:
    """Write one frame as a PNG, atomically; ``t`` defaults to the end of the run.

    Keyword arguments are those of :func:`~carsim.render.render_frame`.
    """
    from PIL import Image

    path = Path(out_path)
    if not path.parent.is_dir():
        raise ConfigurationError(f"directory {path.parent} of the still does not exist")
    tq = float(physics.t[-1]) if t is None else float(t)
    img = render_frame(physics, tq, **kwargs)  # type: ignore[arg-type]
    with atomic_path(path) as tmp:
        Image.fromarray(img).save(tmp, format="PNG")
    return path
