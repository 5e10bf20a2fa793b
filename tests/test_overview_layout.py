"""The overview's panels never cover the scene: every mark projected outside every panel.

For each built-in scenario, a car that follows its reference (from its start pose, with the
events a run can have) is laid out as the video lays it out; the path, the start, the
cars' reach around them, the goal and the waypoints are projected analytically (the
orthographic top-down camera) and checked against the rectangles of the text panel, the
event list and banner, the legend, the scale bar, the inset and the strip chart. No frame
is drawn: only the renderer's GL context is made.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from carsim.events import PolicyEvent
from carsim.render import RenderUnavailableError, TrajectoryRenderer, reference_marks
from carsim.render.scene import DEFAULT_MODEL_PATH
from carsim.scenario import SCENARIOS, get_scenario
from carsim.trajectory import Trajectory

#: every built-in scenario projected at three frame sizes: seconds, not the quick tier
pytestmark = pytest.mark.slow

#: Samples of the reference along a run (enough that no bend is skipped between two).
SAMPLES = 2000
#: Frame sizes laid out: the video's default and a small and a wide one.
SIZES = ((640, 480), (480, 360), (1280, 720))


def _home_qpos() -> tuple[np.ndarray, dict[str, int]]:
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(DEFAULT_MODEL_PATH))
    data = mujoco.MjData(model)
    if model.nkey:
        mujoco.mj_resetDataKeyframe(model, data, 0)
    return data.qpos.copy(), {model.joint(j).name: int(model.jnt_qposadr[j])
                              for j in range(model.njnt)}


def follower(name: str) -> tuple[Trajectory, dict[str, object]]:
    """A run of scenario ``name`` whose car drives on its reference after its start pose,
    with two events (the top band holds the event list), and the reference's marks."""
    sc = get_scenario(name)
    t = np.linspace(0.0, sc.horizon, SAMPLES)
    ref = sc.reference.sample_array(t)
    xy = ref[:, 0, :].copy()
    xy[0] = (sc.initial.x, sc.initial.y)  # the start pose is on the map too
    theta = np.unwrap(np.arctan2(ref[:, 1, 1], ref[:, 1, 0]))
    state = np.column_stack([xy, theta, np.zeros_like(t)])
    home, adr = _home_qpos()
    qpos = np.tile(home, (t.size, 1))
    root = adr["root"]
    qpos[:, root], qpos[:, root + 1] = xy[:, 0], xy[:, 1]
    qpos[:, root + 3], qpos[:, root + 6] = np.cos(theta / 2), np.sin(theta / 2)
    events = (PolicyEvent(0.3 * sc.horizon, "coast_start", "|u1| small: steering frozen"),
              PolicyEvent(0.6 * sc.horizon, "parked", "within 1 cm of the goal"))
    run = Trajectory("physics", t, state, state.copy(),
                     np.zeros((t.size, 3)), np.zeros((t.size, 2)), ref, sc.params.M,
                     sc.control_period, events=events, qpos=qpos)
    return run, reference_marks(sc.reference)


def _inside(p: np.ndarray, box: tuple[int, int, int, int], r: float) -> np.ndarray:
    x0, y0, x1, y1 = box
    return ((p[:, 0] + r > x0) & (p[:, 0] - r < x1) & (p[:, 1] + r > y0) & (p[:, 1] - r < y1))


@pytest.mark.render
@pytest.mark.parametrize("name", list(SCENARIOS))
def test_no_scene_mark_lies_under_a_panel_of_the_overview(name: str) -> None:
    physics, marks = follower(name)
    ghost = dataclasses.replace(physics, label="kinematic-sampled", qpos=None)
    points = [physics.state[:, :2]]
    if marks["goal"] is not None:
        points.append(np.asarray(marks["goal"], dtype=float)[None])
    if marks["waypoints"] is not None:
        points.append(np.asarray(marks["waypoints"], dtype=float))
    world = np.concatenate(points)
    for width, height in SIZES:
        try:
            with TrajectoryRenderer(physics, ghost=ghost, camera="overview", width=width,
                                    height=height, **marks) as r:
                boxes = r.panel_boxes()
                pixels = r.rig.project(world)
                reach = float(np.max(np.abs(r.shape.body_pos[:2]) + r.shape.body_half[:2]))
                radius = reach / r.rig.m_per_px  # the car's footprint around its axle [px]
        except RenderUnavailableError as err:
            pytest.skip(f"no off-screen GL context: {err}")
        assert len(boxes) >= 6  # panel, legend, events, banner, scale bar, inset, chart
        assert np.all((pixels >= 0) & (pixels <= (width, height))), f"{name}: off the frame"
        for box in boxes:
            covered = _inside(pixels, box, radius)
            assert not covered.any(), (
                f"{name} at {width}x{height}: {covered.sum()} marks under the panel {box},"
                f" e.g. world {world[covered][0]} at pixel {pixels[covered][0]}")


def test_the_projection_puts_world_x_right_and_y_up() -> None:
    import mujoco

    from carsim.render.camera import CameraRig
    from carsim.render.scene import CarShape

    shape = CarShape.from_model(mujoco.MjModel.from_xml_path(str(DEFAULT_MODEL_PATH)))
    t = np.array([0.0, 1.0])
    xy = np.array([[0.0, 0.0], [4.0, 2.0]])
    rig = CameraRig("overview", 640, 480, 1.0, t, xy, np.zeros(2), [], shape,
                    free=(100, 50, 500, 400))
    p = rig.project(xy)
    assert p[1, 0] > p[0, 0] and p[1, 1] < p[0, 1]
    assert math.isclose(0.5 * (p[0, 0] + p[1, 0]), 300.0, abs_tol=1e-9)  # centred in free
    assert math.isclose(0.5 * (p[0, 1] + p[1, 1]), 225.0, abs_tol=1e-9)


def test_a_video_ends_a_few_seconds_after_the_car_comes_to_rest() -> None:
    from carsim.render.video import TAIL_SECONDS, video_end

    run, _ = follower("parking")
    t = run.t
    # the car stops at 40 s and stands still to the end (100 s): 3 s of video later, at 4x
    stop = np.minimum(t, 40.0)
    xy = np.column_stack([stop, 0.0 * t])
    parked = dataclasses.replace(run, state=np.column_stack([xy, run.state[:, 2:]]),
                                 events=())
    end = video_end(parked, 4.0)
    assert end is not None and abs(end - (40.0 + 4.0 * TAIL_SECONDS)) <= t[1] - t[0]
    assert video_end(parked, 4.0, math.inf) is None  # the whole run, on request
    assert video_end(parked, 1.0, 2.0) == pytest.approx(end - 4.0 * TAIL_SECONDS + 2.0)
    # a car moving to the end: the whole run, unless asked to end after its last event
    moving = dataclasses.replace(parked, state=np.column_stack([t, 0.0 * t,
                                                                 run.state[:, 2:]]))
    assert video_end(moving, 4.0) is None
    with_event = dataclasses.replace(moving, events=run.events[:1])
    assert video_end(with_event, 4.0, 1.0) == pytest.approx(run.events[0].t + 4.0)


def test_a_shortened_video_says_so_on_the_frame() -> None:
    from carsim.render.overlay import panel_rows

    rows = dict(panel_rows(10.0, 0.01, 0.001, 0.2, 4.0, (43.0, 100.0)))
    assert rows["video ends"] == "43 of 100 s"
    assert "video ends" not in dict(panel_rows(10.0, 0.01, 0.001, 0.2, 4.0))
