"""carsim.fast.loop: the compiled closed loop equals the Python loop bit for bit.

The Python loop (carsim.simulate.run_sampled on MujocoPlant and DFLController) is the
reference; every log the report uses is compared with np.array_equal, events by equality.
Every built-in scenario at both control rates, through run_scenario, is in
tests/test_fast_dispatch.py.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

pytest.importorskip("numba")

from log_diff import differences  # noqa: E402

from carsim.controller import SingularityPolicy  # noqa: E402
from carsim.errors import ConfigurationError, ControllerSingularityError  # noqa: E402
from carsim.experiment import make_physics_plant  # noqa: E402
from carsim.fast import dispatch, guard, loop  # noqa: E402
from carsim.fast import plant as fplant  # noqa: E402
from carsim.fast.reference import reference_arrays, reference_log  # noqa: E402
from carsim.kinematics import CarParams  # noqa: E402
from carsim.physics import LinkagePlant, MujocoPlant, PhysicsConfig  # noqa: E402
from carsim.plant import Command  # noqa: E402
from carsim.references import ParkingReference, ShuttleReference  # noqa: E402
from carsim.scenario import SCENARIOS, Scenario, get_scenario  # noqa: E402
from carsim.simulate import run_sampled  # noqa: E402
from carsim.timing import time_grid  # noqa: E402
from carsim.trajectory import Trajectory  # noqa: E402

_differences = differences


def _both(sc: Scenario, plant: MujocoPlant | None = None) -> tuple[Trajectory, Trajectory]:
    """The Python and the compiled run of ``sc`` on ``plant`` (default: the scenario's)."""
    plant = plant if plant is not None else make_physics_plant(sc)
    args = (sc.initial, sc.u1, sc.p1, sc.horizon, sc.control_period, "physics")
    ref = run_sampled(sc.controller(), plant, *args)
    controller = sc.controller()
    assert loop.unsupported_reason(controller, plant, sc.control_period) is None
    fast = loop.run_sampled_fast(controller, plant, *args)
    return ref, fast


def test_supported_and_unsupported_pairs() -> None:
    sc = get_scenario("lane_change")
    plant = MujocoPlant(PhysicsConfig(timestep=sc.physics.timestep))
    assert loop.unsupported_reason(sc.controller(), plant) is None
    assert "not the MuJoCo plant" in loop.unsupported_reason(sc.controller(), object())
    for name in SCENARIOS:
        assert reference_arrays(get_scenario(name).reference) is not None, name
    # The plant's structure is checked once per plant: a fresh plant, as if carsim.physics
    # had renamed a field the compiled loop reads (through carsim.physics.loop_view).
    renamed = MujocoPlant(PhysicsConfig(timestep=sc.physics.timestep))
    del renamed._lead
    why = loop.unsupported_reason(sc.controller(), renamed)
    assert "cannot read the plant" in why and "'_lead'" in why
    assert loop.unsupported_reason(sc.controller(), renamed) == why  # cached
    assert loop.unsupported_reason(sc.controller(), plant) is None


def _linkage(sc: Scenario, **physics: object) -> Scenario:
    """``sc`` on the linkage steering variant (and further ``PhysicsConfig`` fields)."""
    return sc.with_(physics=dataclasses.replace(sc.physics, steering="linkage", **physics))


class _OwnLinkage(LinkagePlant):
    """A plant type the compiled loop does not know (it could override a steering hook)."""


def test_linkage_variant_is_compiled() -> None:
    sc = _linkage(get_scenario("lane_change"))
    linkage = make_physics_plant(sc)
    assert type(linkage) is LinkagePlant
    assert loop.unsupported_reason(sc.controller(), linkage, sc.control_period) is None
    own = _OwnLinkage(sc.physics, sc.params)
    assert "_OwnLinkage" in loop.unsupported_reason(sc.controller(), own)


@pytest.mark.parametrize("period", [0.01, 0.001])
@pytest.mark.parametrize("name", ["lane_change", "parking"])
@pytest.mark.slow
def test_linkage_variant_bit_identical(name: str, period: float) -> None:
    sc = _linkage(get_scenario(name).with_(horizon=3.0, control_period=period))
    ref, fast = _both(sc)
    assert not _differences(ref, fast)


@pytest.mark.parametrize(("period", "latency"), [(0.01, 0.0), (0.01, 0.025), (0.001, 0.004)])
@pytest.mark.slow
def test_linkage_noise_and_latency_bit_identical(period: float, latency: float) -> None:
    sc = _linkage(get_scenario("figure_eight").with_(horizon=4.0, control_period=period),
                  noise_std=(2e-3, 2e-3, 1e-3, 1e-3), latency=latency, seed=5)
    ref, fast = _both(sc)
    assert not _differences(ref, fast)


def test_linkage_steering_clamp_bit_identical() -> None:
    """A plant built to a smaller steering limit than the controller's: targets clamped."""
    sc = _linkage(get_scenario("parking").with_(horizon=3.0))
    small = CarParams(L=sc.params.L, M=0.8)
    plant = MujocoPlant(sc.physics, small)
    ref, fast = _both(sc, plant)
    assert np.abs(ref.signals["psi_cmd"]).max() == plant.params.M  # the clamp was reached
    assert not _differences(ref, fast)


def test_servo_profile_is_the_linkage_loop_ctrl() -> None:
    """servo_profile on the linkage variant: the column target the per-step loop applies."""
    sc = _linkage(get_scenario("parking").with_(horizon=0.5))
    plant = make_physics_plant(sc)
    rec = run_sampled(sc.controller(), plant, sc.initial, sc.u1, sc.p1, sc.horizon,
                      sc.control_period, "physics")
    cmds = np.hstack([rec.compensator, rec.inputs])[:-1]
    n = plant.steps_per_period(sc.control_period)
    prof = np.empty((len(cmds) * n, 3))
    fplant.servo_profile(loop.plant_arrays(plant).pc, cmds, sc.params.M, n, prof)
    plant.reset(sc.initial, sc.u1)
    col = plant._steer_acts[0]
    for j, (u1, p1, w, mu1, mu2) in enumerate(cmds.tolist()):
        plant.advance(Command(0.0, u1, p1, mu1, w, mu2, sc.params.M), sc.control_period)
        last = prof[(j + 1) * n - 1]  # the targets of the period's last step
        assert (plant.data.ctrl[plant._drive], plant.data.ctrl[col]) == (last[0], last[1])
        assert last[2] == last[1]


class _OwnParking(ParkingReference):
    """A reference type the compiled loop does not know (it could override ``sample``)."""


def test_fallback_is_announced_and_equal() -> None:
    sc = get_scenario("parking").with_(horizon=0.5)
    sc = sc.with_(reference=_OwnParking(x0=1.0, y0=10.0, r1=0.15, r2=0.20))
    args = (sc.initial, sc.u1, sc.p1, sc.horizon, sc.control_period, "physics")
    plant = make_physics_plant(sc)
    ref = run_sampled(sc.controller(), plant, *args)
    notes: list[str] = []
    got, how = dispatch.run_sampled_auto(sc.controller(), plant, *args, note=notes.append)
    assert how == "python" and len(notes) == 1 and "_OwnParking" in notes[0]
    assert not _differences(ref, got)
    # The compiled driver itself runs only what it supports: the choice is dispatch's.
    with pytest.raises(ValueError, match="_OwnParking"):
        loop.run_sampled_fast(sc.controller(), plant, *args)


@pytest.mark.slow
def test_servo_period_equals_run_servo() -> None:
    """The per-step servo loop alone, on a recorded command sequence (ctrl and qpos)."""
    sc = get_scenario("lane_change").with_(horizon=6.0)
    plant = make_physics_plant(sc)
    rec = run_sampled(sc.controller(), plant, sc.initial, sc.u1, sc.p1, sc.horizon,
                      sc.control_period, "physics")
    M = sc.params.M
    cmds = [Command(t, u1, p1, mu1, w, mu2, M) for t, (u1, p1, w), (mu1, mu2)
            in zip(rec.t.tolist(), rec.compensator.tolist(), rec.inputs.tolist(),
                   strict=True)]
    py, cc = make_physics_plant(sc), make_physics_plant(sc)
    py.reset(sc.initial, sc.u1)
    cc.reset(sc.initial, sc.u1)
    arr = loop.plant_arrays(cc)
    b = arr.binding
    ps, ring, normals = loop.plant_state(cc, arr, len(cmds))
    n = cc.steps_per_period(sc.control_period)
    for cmd in cmds[:-1]:
        mp = py.advance(cmd, sc.control_period)
        with guard.installed():  # the compiled physics step runs only under the guard
            st = fplant.servo_period(b.model_ptr, b.data_ptr, b.ctrl, b.ncon, b.contacts,
                                     b.con_stride, b.con_geom, arr.tyres, arr.chassis,
                                     arr.pc, ps[0], b.sensordata, ring, cmd.u1, cmd.p1,
                                     cmd.mu1, cmd.w, cmd.mu2, cmd.M, n, arr.tc, b.qvel,
                                     b.xaxis, b.xpos, b.xipos, b.xfrc_applied, b.cvel,
                                     b.subtree_com)
        assert st == fplant.OK
        st, x, y, th, psi = fplant.finish(b.sensordata, b.warnings, arr.pc, ps[0], ring,
                                          normals, cmd.u1, cmd.p1, cmd.mu1, cmd.w, cmd.mu2,
                                          cmd.M, n)
        assert st == fplant.OK
        assert np.array_equal(py.data.ctrl, cc.data.ctrl)
        assert (mp.x, mp.y, mp.theta, mp.psi) == (x, y, th, psi)
    assert np.array_equal(py.data.qpos, cc.data.qpos)
    assert np.array_equal(py.data.qvel, cc.data.qvel)
    assert np.array_equal(rec.qpos[-1], cc.data.qpos)


@pytest.mark.slow
@pytest.mark.parametrize(("period", "latency"), [(0.01, 0.0), (0.01, 0.025), (0.001, 0.004)])
def test_noise_and_latency_bit_identical(period: float, latency: float) -> None:
    sc = get_scenario("figure_eight").with_(
        horizon=8.0, control_period=period,
        physics=PhysicsConfig(noise_std=(2e-3, 2e-3, 1e-3, 1e-3), latency=latency, seed=5))
    ref, fast = _both(sc)
    assert not _differences(ref, fast)


@pytest.mark.slow
def test_parking_to_the_goal_records_the_same_event() -> None:
    """Past the paper's 100 s the car parks at its steering limit: event text included."""
    sc = get_scenario("parking").with_(horizon=140.0)
    ref, fast = _both(sc)
    assert [e.kind for e in ref.events] == ["parked"]
    assert not _differences(ref, fast)


@pytest.mark.slow
def test_singular_controller_raises_the_python_error() -> None:
    ref = ShuttleReference(omega=0.5, amplitude=1.0)
    s0 = ref.sample(0.0)
    sc = get_scenario("shuttle").with_(
        reference=ref, horizon=5.0, u1=math.hypot(s0.vx, s0.vy),
        policy=SingularityPolicy(min_speed=0.02), physics=PhysicsConfig())
    plant = make_physics_plant(sc)
    args = (sc.initial, sc.u1, sc.p1, sc.horizon, sc.control_period, "physics")
    with pytest.raises(ControllerSingularityError) as want:
        run_sampled(sc.controller(), plant, *args)
    with pytest.raises(ControllerSingularityError) as got:
        loop.run_sampled_fast(sc.controller(), plant, *args)
    assert str(got.value) == str(want.value)


@pytest.mark.parametrize("period", [0.01, 0.001])
def test_reference_log_is_sample_array_bit_for_bit(period: float) -> None:
    for name in ("waypoints", "parking", "lane_change"):
        sc = get_scenario(name)
        ref = sc.controller().reference
        t = time_grid(sc.horizon, period)
        assert reference_log(ref, t).tobytes() == ref.sample_array(t).tobytes(), name


def test_reference_log_outside_the_spline_raises_the_sample_array_error() -> None:
    ref = get_scenario("waypoints").controller().reference
    t = np.array([0.0, ref.t_range[1] + 1.0])
    with pytest.raises(ConfigurationError, match="outside the range"):
        reference_log(ref, t)


def test_compiled_run_does_not_pay_mujoco_timers() -> None:
    """MuJoCo's profiling timers are off inside the compiled loop, on again after it."""
    import mujoco

    sc = get_scenario("lane_change").with_(horizon=0.2)
    plant = make_physics_plant(sc)
    args = (sc.initial, sc.u1, sc.p1, sc.horizon, sc.control_period, "physics")
    step = mujoco.mjtTimer.mjTIMER_STEP
    run_sampled(sc.controller(), plant, *args)
    assert plant.data.timer[step].duration > 0.0  # the Python loop's steps are timed
    loop.run_sampled_fast(sc.controller(), plant, *args)
    timer = plant.data.timer[step]  # reset zeroed it; the compiled steps count, untimed
    assert timer.number == round(sc.horizon / plant.timestep) and timer.duration == 0.0
    mujoco.mj_step(plant.model, plant.data)
    assert plant.data.timer[step].duration > 0.0
