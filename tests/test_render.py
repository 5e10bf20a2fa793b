"""Tests of carsim.render: headless frames and MP4 videos of a run.

Rendering tests check properties, not pixels (MuJoCo's own practice): frames are not blank,
the car moves in a fixed camera, the ghost and the car both show in their colours (also
where they coincide, as the real runs do), the inset and the scale bar are drawn, and the
file decodes as H.264/yuv420p with the expected frame count, size and rate. They skip, with
the reason, when no off-screen GL context can be made. Validation tests need no GL.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest

from carsim.errors import CarsimError, ConfigurationError
from carsim.render import (
    DEFAULT_MODEL_PATH,
    RenderQuality,
    RenderUnavailableError,
    TrajectoryRenderer,
    VideoInfo,
    frame_times,
    interpolate_qpos,
    qpos_from_states,
    render_video,
    save_still,
)
from carsim.render.qpos import Interp
from carsim.trajectory import Trajectory

#: Clip length [s] and rate [frame/s] of the encoded test video: short, still many frames.
CLIP_SECONDS = 2.0
CLIP_FPS = 30
#: Radius [m] and speed [m/s] of the synthetic circle: the car crosses ~1/3 of the view.
CIRCLE_RADIUS = 3.0
CIRCLE_SPEED = 1.0
#: Ghost offset from the physics car [m]: apart enough that both show.
GHOST_OFFSET = 0.5
#: A rendered frame of floor, car and paths has a pixel standard deviation far above this;
#: a blank (one-colour) frame has ~0.
MIN_PIXEL_STD = 10.0
#: Least number of pixels of a colour class for "visible" (the car covers thousands).
MIN_CLASS_PIXELS = 150
#: Least centroid displacement of the car [px] between the first and last frame in the
#: overview camera (the car travels 2 m at ~80 px/m).
MIN_CAR_SHIFT_PX = 40.0
#: Quaternions must come out of interpolation unit-norm to float precision.
QUAT_NORM_TOL = 1e-12


# --------------------------------------------------------------------------- fixtures


def _home_qpos() -> tuple[np.ndarray, dict[str, int]]:
    import mujoco  # after carsim (imported above) has chosen the EGL backend

    model = mujoco.MjModel.from_xml_path(str(DEFAULT_MODEL_PATH))
    data = mujoco.MjData(model)
    if model.nkey:
        mujoco.mj_resetDataKeyframe(model, data, 0)
    adr = {model.joint(j).name: int(model.jnt_qposadr[j]) for j in range(model.njnt)}
    return data.qpos.copy(), adr


def synthetic_run(duration: float = CLIP_SECONDS, dt: float = 0.02, offset: float = 0.0,
                  with_qpos: bool = True, label: str = "physics") -> Trajectory:
    """The car driving counter-clockwise on a circle, heading tangent, from (0, -R)."""
    t = np.arange(round(duration / dt) + 1) * dt
    radius = CIRCLE_RADIUS + offset
    phi = -0.5 * math.pi + CIRCLE_SPEED / CIRCLE_RADIUS * t
    x, y = radius * np.cos(phi), radius * np.sin(phi)
    theta = phi + 0.5 * math.pi
    psi = np.full_like(t, math.atan(1.0 / radius))
    state = np.column_stack([x, y, theta, psi])
    ref = np.zeros((t.size, 4, 2))
    ref[:, 0, 0] = CIRCLE_RADIUS * np.cos(phi + 0.1)
    ref[:, 0, 1] = CIRCLE_RADIUS * np.sin(phi + 0.1)
    qpos = None
    if with_qpos:
        home, adr = _home_qpos()
        qpos = np.tile(home, (t.size, 1))
        root = adr["root"]
        qpos[:, root], qpos[:, root + 1] = x, y
        qpos[:, root + 3], qpos[:, root + 6] = np.cos(theta / 2), np.sin(theta / 2)
        for wheel in ("rear_left", "rear_right", "front_left", "front_right"):
            qpos[:, adr[f"{wheel}_spin"]] = CIRCLE_SPEED * t / 0.15
    comp = np.column_stack([np.full_like(t, CIRCLE_SPEED), np.zeros_like(t), np.zeros_like(t)])
    return Trajectory(label, t, state, state.copy(), comp, np.zeros((t.size, 2)), ref,
                      math.pi / 3, dt, qpos=qpos)


@pytest.fixture(scope="module")
def physics() -> Trajectory:
    return synthetic_run()


@pytest.fixture(scope="module")
def ghost() -> Trajectory:
    return synthetic_run(offset=GHOST_OFFSET, with_qpos=False, label="kinematic-sampled")


@pytest.fixture(scope="module")
def overview(physics: Trajectory, ghost: Trajectory) -> Iterator[TrajectoryRenderer]:
    """A fixed top-down camera (no overlay, so the colour classes are the scene's)."""
    try:
        renderer = TrajectoryRenderer(physics, ghost=ghost, camera="overview", overlay=False)
    except RenderUnavailableError as err:
        pytest.skip(f"no off-screen GL context: {err}")
    with renderer:
        yield renderer


def car_pixels(img: np.ndarray) -> np.ndarray:
    """Mask of the MuJoCo car's blue chassis (rgba 0.2 0.35 0.7)."""
    r, g, b = (img[..., k].astype(int) for k in range(3))
    return (b > r + 70) & (b > g + 30)


def ghost_pixels(img: np.ndarray) -> np.ndarray:
    """Mask of the ideal car's magenta wire boxes (rgba 1 0.12 0.85)."""
    r, g, b = (img[..., k].astype(int) for k in range(3))
    return (r > 150) & (b > 110) & (g < r - 90) & (g < b - 60)


def gold_pixels(img: np.ndarray) -> np.ndarray:
    """Mask of the gold goal and waypoint rings (rgba 1 0.84 0; lit from above, yellow)."""
    r, g, b = (img[..., k].astype(int) for k in range(3))
    return (r > 180) & (g > 150) & (b < 100)


def cyan_pixels(img: np.ndarray) -> np.ndarray:
    """Mask of the cyan offset arrow and scale bar of the inset (rgba 0.25 0.9 1)."""
    r, g, b = (img[..., k].astype(int) for k in range(3))
    return (g > 150) & (b > 150) & (r < g - 80)


def trace_pixels(img: np.ndarray) -> np.ndarray:
    """Mask of the orange trace."""
    r, g, b = (img[..., k].astype(int) for k in range(3))
    return (r > 150) & (r > g + 60) & (g > b + 20)


def centroid(mask: np.ndarray) -> np.ndarray:
    ys, xs = np.nonzero(mask)
    return np.array([xs.mean(), ys.mean()])


# --------------------------------------------------------------------------- frames


@pytest.mark.slow
@pytest.mark.render
def test_frames_are_not_blank_and_show_car_and_ghost(overview: TrajectoryRenderer) -> None:
    img = overview.frame(1.0)
    assert img.shape == (480, 640, 3) and img.dtype == np.uint8
    assert img.std() > MIN_PIXEL_STD
    assert car_pixels(img).sum() > MIN_CLASS_PIXELS
    assert ghost_pixels(img).sum() > MIN_CLASS_PIXELS


@pytest.mark.render
def test_car_moves_in_a_fixed_camera(overview: TrajectoryRenderer) -> None:
    first, last = overview.frame(0.0), overview.frame(CLIP_SECONDS)
    shift = np.linalg.norm(centroid(car_pixels(last)) - centroid(car_pixels(first)))
    assert shift > MIN_CAR_SHIFT_PX
    # Counter-clockwise from (0, -R): the car moves right (+x) and up the image (+y).
    dx, dy = centroid(car_pixels(last)) - centroid(car_pixels(first))
    assert dx > 0 and dy < 0


@pytest.mark.render
def test_trace_grows_with_time(overview: TrajectoryRenderer) -> None:
    early = trace_pixels(overview.frame(0.0)).sum()
    late = trace_pixels(overview.frame(CLIP_SECONDS)).sum()
    assert early < MIN_CLASS_PIXELS < late


@pytest.mark.slow
@pytest.mark.render
def test_chase_camera_with_overlay(physics: Trajectory, ghost: Trajectory,
                                   tmp_path: Path) -> None:
    try:
        path = save_still(physics, tmp_path / "still.png", t=1.0, ghost=ghost, camera="chase")
    except RenderUnavailableError as err:
        pytest.skip(f"no off-screen GL context: {err}")
    import imageio.v3 as iio

    img = iio.imread(path)
    assert img.shape == (480, 640, 3)
    assert img.std() > MIN_PIXEL_STD
    assert car_pixels(img).sum() > MIN_CLASS_PIXELS
    assert [p.name for p in tmp_path.iterdir()] == ["still.png"]


@pytest.mark.slow
@pytest.mark.render
def test_frame_larger_than_the_models_buffer(physics: Trajectory) -> None:
    # scene.xml sets a 1920 x 1080 off-screen buffer; the renderer enlarges its own copy.
    try:
        with TrajectoryRenderer(physics, width=2048, height=1152, camera="overview",
                                overlay=False, quality=RenderQuality(msaa=0)) as r:
            img = r.frame(0.5)
    except RenderUnavailableError as err:
        pytest.skip(f"no off-screen GL context: {err}")
    assert img.shape == (1152, 2048, 3)
    assert car_pixels(img).sum() > MIN_CLASS_PIXELS


@pytest.mark.slow
@pytest.mark.render
def test_unchanged_scene_is_not_drawn_again(physics: Trajectory) -> None:
    n = physics.t.size
    parked = replace(physics, state=np.repeat(physics.state[:1], n, axis=0),
                     reference=np.repeat(physics.reference[:1], n, axis=0),
                     qpos=np.repeat(physics.qpos[:1], n, axis=0))
    try:
        with TrajectoryRenderer(parked, camera="chase", overlay=False) as still, \
                TrajectoryRenderer(physics, camera="chase", overlay=False) as moving:
            times = frame_times(0.0, CLIP_SECONDS, 10.0)
            a = [still.frame(t) for t in times]
            for t in times:
                moving.frame(t)
            assert still.drawn == 1 and np.array_equal(a[0], a[-1])
            assert moving.drawn == times.size == int(moving.drawn_mask(times).sum())
            assert int(still.drawn_mask(times).sum()) == 1
    except RenderUnavailableError as err:
        pytest.skip(f"no off-screen GL context: {err}")


# --------------------------------------------------------------------------- video


@pytest.mark.slow
@pytest.mark.render
def test_short_clip_encodes_as_h264_yuv420p(physics: Trajectory, ghost: Trajectory,
                                            tmp_path: Path) -> None:
    out = tmp_path / "clip.mp4"
    try:
        info = render_video(physics, out, ghost=ghost, fps=CLIP_FPS, progress=False)
    except RenderUnavailableError as err:
        pytest.skip(f"no off-screen GL context: {err}")
    expected = round(CLIP_SECONDS * CLIP_FPS) + 1  # the last frame shows the end of the run
    assert isinstance(info, VideoInfo)
    assert info.path == out and out.is_file()
    assert info.drawn_frames == expected  # the car moves all the time
    assert (info.frames, info.fps, info.width, info.height) == (expected, CLIP_FPS, 640, 480)
    assert info.sim_span == pytest.approx((0.0, CLIP_SECONDS))
    assert info.render_fps > 0 and info.wall_time > 0
    reader = imageio_ffmpeg.read_frames(str(out))
    meta = next(reader)
    assert meta["codec"] == "h264"
    assert meta["pix_fmt"].startswith("yuv420p")
    assert meta["size"] == (640, 480)
    assert meta["fps"] == pytest.approx(CLIP_FPS)
    frames = [np.frombuffer(f, np.uint8).reshape(480, 640, 3) for f in reader]
    assert len(frames) == expected
    assert min(f.std() for f in frames[:: expected // 4]) > MIN_PIXEL_STD
    assert [p.name for p in tmp_path.iterdir()] == ["clip.mp4"]


def test_speedup_samples_simulation_time(physics: Trajectory) -> None:
    t = frame_times(0.0, 400.0, fps=30, speedup=10.0)
    assert t.size == 1201 and t[1] == pytest.approx(1.0 / 3.0) and t[-1] == pytest.approx(400.0)
    assert frame_times(0.0, 100.0, fps=30).size == 3001
    assert frame_times(0.0, 0.0, fps=30).size == 1


class _StopError(Exception):
    pass


@pytest.mark.slow
@pytest.mark.render
@pytest.mark.parametrize("exc", [_StopError, KeyboardInterrupt])
def test_interrupted_render_leaves_no_file(physics: Trajectory, tmp_path: Path,
                                           exc: type[BaseException]) -> None:
    out = tmp_path / "video.mp4"
    previous = tmp_path / "kept.mp4"
    previous.write_bytes(b"an older video")

    def progress(done: int, total: int) -> None:
        if done == 5:
            raise exc("stop")

    for target in (out, previous):
        try:
            with pytest.raises(exc):
                render_video(physics, target, progress=progress, overlay=False)
        except RenderUnavailableError as err:
            pytest.skip(f"no off-screen GL context: {err}")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kept.mp4"]
    assert previous.read_bytes() == b"an older video"


#: Length [s] and rate [frame/s] of the clip of the progress tests: a few frames.
PROGRESS_SECONDS = 0.5
PROGRESS_FPS = 10


@pytest.mark.slow
@pytest.mark.render
@pytest.mark.parametrize("progress", [True, False, None, "callback"])
def test_progress_display(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                          progress: object) -> None:
    """True: a bar; False: nothing; None (stderr is no terminal here): one plain line at
    the end; a callable: called after every frame, nothing printed."""
    run = synthetic_run(duration=PROGRESS_SECONDS)
    n = round(PROGRESS_SECONDS * PROGRESS_FPS) + 1
    calls: list[tuple[int, int]] = []
    arg = (lambda done, total: calls.append((done, total))) if progress == "callback" \
        else progress
    try:
        render_video(run, tmp_path / "v.mp4", fps=PROGRESS_FPS, overlay=False,
                     progress=arg)  # type: ignore[arg-type]
    except RenderUnavailableError as err:
        pytest.skip(f"no off-screen GL context: {err}")
    err = capsys.readouterr().err
    if progress is True:
        assert err.startswith("\r[") and err.endswith("\n")
        assert f"video v.mp4 100.0%  {n}/{n} frames" in err.rsplit("\r", 1)[-1]
    elif progress is None:
        # auto, not a terminal: plain lines only, and none for work done in seconds
        # (the lines themselves: tests/test_console.py)
        assert "\r" not in err and "[" not in err and err == ""
    else:
        assert err == ""
    assert calls == ([(k, n) for k in range(1, n + 1)] if progress == "callback" else [])


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize(("change", "message"), [
    ({"fps": 0}, "fps = 0"),
    ({"fps": -30}, "must be a finite number > 0"),
    ({"speedup": 0.0}, "speedup = 0.0"),
    ({"speedup": math.nan}, "speedup"),
    ({"camera": "top"}, "allowed: 'chase', 'overview'"),
    ({"width": 641}, "odd"),
    ({"height": 479}, "odd"),
    ({"width": 100_000}, "outside 64..4096"),
    ({"width": 640.0}, "integer"),
])
def test_bad_options_are_configuration_errors(physics: Trajectory, tmp_path: Path,
                                              change: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigurationError, match=message):
        render_video(physics, tmp_path / "v.mp4", progress=False, **change)  # type: ignore[arg-type]
    assert list(tmp_path.iterdir()) == []


def test_bad_trajectories_are_configuration_errors(physics: Trajectory, ghost: Trajectory,
                                                   tmp_path: Path) -> None:
    out = tmp_path / "v.mp4"
    with pytest.raises(ConfigurationError, match="has no qpos"):
        render_video(ghost, out)
    assert physics.qpos is not None
    with pytest.raises(ConfigurationError, match="nq = 13"):
        render_video(replace(physics, qpos=physics.qpos[:, :7]), out)
    short = synthetic_run(duration=1.0, with_qpos=False, label="short")
    with pytest.raises(ConfigurationError, match="spans"):
        render_video(physics, out, ghost=short)
    with pytest.raises(ConfigurationError, match=r"\.mp4"):
        render_video(physics, tmp_path / "v.avi")
    with pytest.raises(ConfigurationError, match="does not exist"):
        render_video(physics, tmp_path / "missing" / "v.mp4")
    with pytest.raises(ConfigurationError, match="x264 preset"):
        RenderQuality(preset="warp")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_no_gl_context_gives_a_helpful_error() -> None:
    # An EGL vendor list that names no driver: libEGL loads, but no display can be made.
    code = textwrap.dedent("""
        import math, sys
        import numpy as np
        from carsim.render import RenderUnavailableError, render_frame
        from carsim.trajectory import Trajectory
        t = np.array([0.0, 1.0])
        q = np.zeros((2, 13)); q[:, 3] = 1.0; q[:, 2] = 0.15
        tr = Trajectory("physics", t, np.zeros((2, 4)), np.zeros((2, 4)), np.zeros((2, 3)),
                        np.zeros((2, 2)), np.zeros((2, 4, 2)), math.pi / 3, 1.0, qpos=q)
        try:
            render_frame(tr, 0.5)
        except RenderUnavailableError as err:
            print(err)
            sys.exit(3)
    """)
    env = dict(os.environ, MUJOCO_GL="egl", __EGL_VENDOR_LIBRARY_FILENAMES="/nonexistent.json",
               PYOPENGL_PLATFORM="egl")
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, timeout=60, cwd=Path(__file__).resolve().parent.parent)
    if proc.returncode == 0:
        pytest.skip("an EGL context was made even without a vendor library")
    assert proc.returncode == 3, proc.stderr
    for needle in ("libegl1 libegl-mesa0 libgl1-mesa-dri", "MUJOCO_GL", "--no-video"):
        assert needle in proc.stdout
    assert issubclass(RenderUnavailableError, CarsimError)


@pytest.mark.slow
def test_mujoco_imported_first_gives_a_helpful_error_not_a_crash() -> None:
    # mujoco imported before carsim, no display: mujoco picks GLFW, which cannot work here.
    # Both attempts must raise RenderUnavailableError (a second GLFW attempt used to abort).
    code = textwrap.dedent("""
        import math, sys
        import mujoco
        import numpy as np
        from carsim.render import RenderUnavailableError, render_frame
        from carsim.trajectory import Trajectory
        t = np.array([0.0, 1.0])
        q = np.zeros((2, 13)); q[:, 3] = 1.0; q[:, 2] = 0.15
        tr = Trajectory("physics", t, np.zeros((2, 4)), np.zeros((2, 4)), np.zeros((2, 3)),
                        np.zeros((2, 2)), np.zeros((2, 4, 2)), math.pi / 3, 1.0, qpos=q)
        for _ in range(2):
            try:
                render_frame(tr, 0.5)
            except RenderUnavailableError as err:
                message = str(err)
        print(message)
        sys.exit(3)
    """)
    env = {k: v for k, v in os.environ.items()
           if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY", "PYOPENGL_PLATFORM")}
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, timeout=60, cwd=Path(__file__).resolve().parent.parent)
    assert proc.returncode == 3, proc.stderr[-2000:]
    assert "before the first `import mujoco`" in proc.stdout


# --------------------------------------------------------------------------- interpolation


def test_quaternions_are_interpolated_on_the_short_arc() -> None:
    t = np.array([0.0, 1.0])
    qpos = np.zeros((2, 8))
    qpos[:, 3] = (1.0, -math.cos(0.5))   # yaw 0, then yaw 1 rad written with the sign flipped
    qpos[1, 6] = -math.sin(0.5)
    qpos[:, 7] = (0.0, 2.0)             # a hinge: linear
    q = interpolate_qpos(Interp(t), qpos, [3], 0.5)
    assert np.linalg.norm(q[3:7]) == pytest.approx(1.0, abs=QUAT_NORM_TOL)
    yaw = 2.0 * math.atan2(q[6], q[3])
    assert yaw == pytest.approx(0.5, abs=1e-12)
    assert q[7] == pytest.approx(1.0)
    assert np.array_equal(interpolate_qpos(Interp(t), qpos, [3], -5.0), qpos[0])


def test_qpos_from_states_poses_the_free_joint(ghost: Trajectory) -> None:
    q = qpos_from_states(ghost.state)
    assert q.shape == (ghost.t.size, 13)
    np.testing.assert_allclose(q[:, :2], ghost.state[:, :2])
    yaw = 2.0 * np.arctan2(q[:, 6], q[:, 3])
    np.testing.assert_allclose(np.unwrap(yaw), ghost.state[:, 2], atol=1e-12)


@pytest.mark.slow
@pytest.mark.render
def test_real_physics_run_renders(tmp_path: Path) -> None:
    """A 3 s closed-loop run of the MuJoCo plant, when the plant logs qpos."""
    from carsim.experiment import run_scenario
    from carsim.scenario import get_scenario

    result = run_scenario(get_scenario("parking").with_(horizon=3.0), "both")
    phys = result.runs["physics"]
    if phys.qpos is None:
        pytest.skip("the MuJoCo plant does not log qpos yet")
    try:
        with TrajectoryRenderer(phys, ghost=result.runs["kinematic-sampled"],
                                camera="overview", overlay=False) as r:
            img = r.frame(1.5)
    except RenderUnavailableError as err:
        pytest.skip(f"no off-screen GL context: {err}")
    # The two cars coincide to the millimetre: the solid car and the wire boxes both show.
    assert car_pixels(img).sum() > MIN_CLASS_PIXELS
    assert ghost_pixels(img).sum() > MIN_CLASS_PIXELS
    assert img.std() > MIN_PIXEL_STD


# --------------------------------------------------------------------------- trace meshes


def test_trace_blocks_cover_exactly_the_driven_prefix() -> None:
    from carsim.render.scene import TRACE_BLOCKS, trace_blocks

    for n_seg in (5, 8, 100, 4096):
        for n_done in sorted({0, 1, 7, 8, 9, 63, 64, 65, 511, 512, 1000, n_seg} & set(
                range(n_seg + 1))):
            blocks, rest = trace_blocks(n_done, n_seg)
            covered = [k for level, index in blocks
                       for k in range(index * TRACE_BLOCKS[level],
                                      (index + 1) * TRACE_BLOCKS[level])]
            assert covered == list(range(rest))  # in order, no gap, no overlap
            smallest = min((b for b in TRACE_BLOCKS if b <= n_seg), default=None)
            assert n_done - rest < (smallest if smallest is not None else n_done + 1)
            for level in range(1, len(TRACE_BLOCKS)):  # a full smaller level would be merged
                ratio = TRACE_BLOCKS[level - 1] // TRACE_BLOCKS[level]
                assert sum(1 for lv, _ in blocks if lv == level) < ratio



# --------------------------------------------------------------------------- the comparison

#: Offset [m] of the ghost in the inset tests: millimetres, like the real runs.
SMALL_OFFSET = 0.002


@pytest.mark.slow
@pytest.mark.render
@pytest.mark.parametrize("camera", ["overview", "chase"])
def test_coinciding_cars_are_both_visible(physics: Trajectory, camera: str) -> None:
    """The real case: the ideal car sits on the MuJoCo car; both colours must show."""
    same = replace(physics, label="kinematic-sampled", qpos=None)
    try:
        with TrajectoryRenderer(physics, ghost=same, camera=camera, overlay=False) as r:
            img = r.frame(1.0)
    except RenderUnavailableError as err:
        pytest.skip(f"no off-screen GL context: {err}")
    assert car_pixels(img).sum() > MIN_CLASS_PIXELS
    assert ghost_pixels(img).sum() > MIN_CLASS_PIXELS


@pytest.mark.slow
@pytest.mark.render
def test_inset_shows_both_cars_and_its_scale(physics: Trajectory) -> None:
    from carsim.render.inset import magnification_label

    ghost = synthetic_run(offset=SMALL_OFFSET, with_qpos=False, label="kinematic-sampled")
    try:
        with TrajectoryRenderer(physics, ghost=ghost, camera="overview") as r:
            img = r.frame(1.0)
            inset = r.inset
            assert inset is not None and r.overlay is not None
            pad, n = r.overlay.pad, r.inset_size
            box = img[pad:pad + n, r.width - pad - n:r.width - pad]
    except RenderUnavailableError as err:
        pytest.skip(f"no off-screen GL context: {err}")
    # A 2 mm sideways offset, magnified to about a third of the inset's half width.
    assert inset.label == magnification_label(inset.k)
    assert 0.1 * inset.half_width < SMALL_OFFSET * inset.k <= 0.35 * inset.half_width
    assert car_pixels(box).sum() > MIN_CLASS_PIXELS
    assert ghost_pixels(box).sum() > MIN_CLASS_PIXELS
    assert cyan_pixels(box).sum() > 40  # the offset arrow and the scale bar


def test_magnification_is_a_1_2_5_number_that_fits_the_largest_offset() -> None:
    from carsim.render.inset import magnification, magnification_label, nice_below

    assert [nice_below(x) for x in (160.4, 0.7, 2.0, 3.0, 1e-3)] == [100, 0.5, 2, 2, 1e-3]
    # The paper's parking: 2.4 mm largest distance, 0.1 degrees, a 1.1 m half-width view:
    # 0.35 * 1.1 / 2.4e-3 = 160 and 25 deg / 0.104 deg = 240, so x100.
    assert magnification(2.4e-3, 1.8e-3, 1.1) == 100
    assert magnification_label(100) == "ideal car offset \u00d7100"
    assert magnification(2.0, 0.0, 1.1) == 1  # metres apart: true size
    assert magnification(0.0, 0.0, 1.1) == 1e6  # identical runs: the largest factor


def test_overlay_units_fit_the_magnitude() -> None:
    from carsim.render.overlay import panel_rows

    rows = dict(panel_rows(100.0, 5.68e-4, 5.72e-6, 5.7e-5, 1.0))
    assert rows == {"t": "100.0 s", "error": "0.568 mm", "to ideal": "5.72 \u00b5m",
                    "speed": "0.057 mm/s"}
    rows = dict(panel_rows(8.0, 4.68, 1.44e-3, -0.735, 10.0))
    assert rows == {"t": "8.0 s", "error": "4.68 m", "to ideal": "1.44 mm",
                    "speed": "-0.735 m/s", "playback": "10x"}
    assert dict(panel_rows(1.0, 0.024, None, 0.3, 1.0))["error"] == "2.4 cm"
    assert "to ideal" not in dict(panel_rows(1.0, 0.024, None, 0.3, 1.0))
    assert dict(panel_rows(1.0, 2.0e-5, 0.0, 0.0, 1.0))["error"] == "0.02 mm"
    assert dict(panel_rows(1.0, 9.0e-3, 0.0, 0.0, 1.0))["error"] == "9 mm"


def test_scale_bar_length() -> None:
    from carsim.render.overlay import scale_bar

    # 0.18 * 640 px * 0.08 m/px = 9.2 m -> a 5 m bar of 62.5 px.
    assert scale_bar(0.08, 640) == (5.0, pytest.approx(62.5), "5 m")
    assert scale_bar(0.01, 640)[::2] == (1.0, "1 m")


@pytest.mark.slow
@pytest.mark.render
def test_overview_has_a_scale_bar_and_the_goal(physics: Trajectory, ghost: Trajectory) -> None:
    goal = (0.0, 0.0)  # the circle's centre, inside the view
    try:
        with TrajectoryRenderer(physics, ghost=ghost, camera="overview", goal=goal,
                                waypoints=[(3.0, 0.0), (-3.0, 0.0)]) as r:
            img = r.frame(1.0)
            ov = r.overlay
            assert ov is not None and ov.bar is not None
            _, bar_px, _ = ov.bar
            strip = img[ov.legend_top - 4 * ov.pad:ov.legend_top, ov.pad:ov.pad + 3 * ov.pad
                        + round(bar_px)]
        with TrajectoryRenderer(physics, camera="chase", overlay=True) as chase:
            assert chase.overlay is not None and chase.overlay.bar is None
    except RenderUnavailableError as err:
        pytest.skip(f"no off-screen GL context: {err}")
    white = np.all(strip > 240, axis=-1).sum(axis=1)
    assert white.max() >= 0.9 * bar_px  # one row of the bar, end to end
    assert gold_pixels(img).sum() > MIN_CLASS_PIXELS


def test_goal_and_waypoints_are_checked_and_taken_from_references() -> None:
    from carsim.references import ParkingReference, WaypointReference
    from carsim.render import reference_marks

    with pytest.raises(ConfigurationError, match="goal"):
        TrajectoryRenderer(synthetic_run(with_qpos=True), goal=(0.0, math.nan))
    with pytest.raises(ConfigurationError, match="waypoints"):
        TrajectoryRenderer(synthetic_run(with_qpos=True), waypoints=[1.0, 2.0])
    wp = WaypointReference.example()
    assert reference_marks(wp) == {"goal": wp.goal, "waypoints": wp.points}
    park = ParkingReference.example()
    assert reference_marks(park) == {"goal": park.goal, "waypoints": None}


def test_event_banner_shows_for_a_few_seconds_then_the_list_stays() -> None:
    from carsim.render.overlay import BANNER_SECONDS, FrameEvent, Overlay

    event = FrameEvent(10.0, "MuJoCo", "coast_start", "|u1| = 0.0199 m/s: steering frozen")
    ov = Overlay(640, 480, 2.0, True, None, events=[event])
    grey = np.full((480, 640, 3), 100, np.uint8)

    def banner_and_list(t: float) -> tuple[bool, bool]:
        img = grey.copy()
        ov.draw(img, t, 0.01, 0.001, 0.2)
        banner = img[ov.pad:ov.pad + ov.line, ov.panel[2] + ov.pad:ov.panel[2] + 200]
        below = img[ov.panel[3]:ov.panel[3] + 3 * ov.small_line, ov.panel[0]:ov.panel[2]]
        return bool(np.any(banner != 100)), bool(np.any(below != 100))

    assert banner_and_list(9.0) == (False, False)
    assert banner_and_list(10.5) == (True, True)
    assert banner_and_list(10.0 + 2.0 * BANNER_SECONDS + 1.0) == (False, True)  # 2x speed-up


def test_the_same_event_of_both_cars_is_shown_once() -> None:
    from carsim.render.overlay import FrameEvent, merge_events

    a = FrameEvent(29.82, "MuJoCo", "coast_start", "|u1| = 0.0199 m/s")
    b = FrameEvent(29.82, "ideal", "coast_start", "|u1| = 0.0199 m/s")
    c = FrameEvent(33.02, "MuJoCo", "coast_end", "|u1| = 0.02 m/s")
    assert [(e.t, e.car, e.kind) for e in merge_events([c, b, a])] == [
        (29.82, "ideal, MuJoCo", "coast_start"), (33.02, "MuJoCo", "coast_end")]


# --------------------------------------------------------------------------- 2-D layer caches


def test_cached_text_is_the_text_imagedraw_draws() -> None:
    """TextCache blends each string's mask as ImageDraw.text does: the same pixels, on the
    first (rasterising) call and on the cached ones, for every anchor and sub-pixel start."""
    from PIL import Image, ImageDraw

    from carsim.render.overlay import load_font
    from carsim.render.text import TextCache

    rng = np.random.default_rng(7)
    background = rng.integers(0, 256, (60, 200, 3), dtype=np.uint8)
    cache = TextCache()
    for font in (load_font(15), load_font(12)):
        for text, xy, anchor, fill in [("time", (8, 8), None, (190, 190, 190)),
                                       ("12.3 s", (150, 20), "ra", (250, 250, 250)),
                                       ("1 m", (100.5, 40), "md", (255, 255, 255)),
                                       ("goal \u00b5m", (3.25, 30.75), "lm", (235, 235, 235))]:
            want = Image.fromarray(background.copy())
            ImageDraw.Draw(want).text(xy, text, font=font, fill=fill, anchor=anchor)
            for _ in range(2):  # rasterised, then from the cache
                got = Image.fromarray(background.copy())
                cache.text(ImageDraw.Draw(got), xy, text, font, fill, anchor=anchor)
                assert np.array_equal(np.asarray(got), np.asarray(want)), (text, anchor)


def test_inset_reduces_only_its_shapes_blocks_with_the_same_pixels() -> None:
    """The deviation inset reduces only the supersampled blocks its shapes touch: every frame
    is the full reduction's pixel for pixel."""
    import mujoco

    from carsim.render.inset import SUPERSAMPLE, DeviationInset
    from carsim.render.overlay import load_font
    from carsim.render.scene import CarShape

    shape = CarShape.from_model(mujoco.MjModel.from_xml_path(str(DEFAULT_MODEL_PATH)))
    run = synthetic_run()
    phys = np.asarray(run.state, dtype=float)
    ghost = phys + np.array([0.004, -0.003, 0.01, 0.02]) * np.sin(run.t)[:, None]
    inset = DeviationInset(170, shape, (40, 90, 200), run.t, phys, ghost, load_font(12))

    def full(region: np.ndarray, img: object, box: list[float]) -> None:
        region[:] = np.asarray(img.reduce(SUPERSAMPLE))  # type: ignore[attr-defined]

    reference = DeviationInset(170, shape, (40, 90, 200), run.t, phys, ghost, load_font(12))
    reference._reduce = full  # type: ignore[method-assign]
    for k in range(0, run.t.shape[0] - 1, 20):
        got = np.zeros((180, 180, 3), dtype=np.uint8)
        want = got.copy()
        inset.draw(got, (5, 5), k, 0.3)
        reference.draw(want, (5, 5), k, 0.3)
        assert np.array_equal(got, want), k
