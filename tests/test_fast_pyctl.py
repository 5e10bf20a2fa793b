"""carsim.fast.pyctl: a Python controller on the compiled MuJoCo plant, bit for bit.

The Python loop (carsim.simulate.run_sampled: MujocoPlant.advance stepping each physics
step in Python) is the reference; every log is compared with np.array_equal, events by
equality.
"""

from __future__ import annotations

import dataclasses

import pytest

pytest.importorskip("numba")

from log_diff import differences  # noqa: E402

from carsim.controllers import ControllerSpec  # noqa: E402
from carsim.experiment import make_physics_plant  # noqa: E402
from carsim.fast import dispatch, pyctl  # noqa: E402
from carsim.physics import LinkagePlant  # noqa: E402
from carsim.scenario import Scenario, get_scenario  # noqa: E402
from carsim.simulate import run_sampled, take_partial  # noqa: E402
from carsim.trajectory import Trajectory  # noqa: E402

_differences = differences


def _scenario(kind: str, horizon: float = 6.0, **physics: object) -> Scenario:
    sc = get_scenario("lane_change").with_(control=ControllerSpec(kind), horizon=horizon)
    if physics:
        sc = sc.with_(physics=dataclasses.replace(sc.physics, **physics))
    return sc


def _both(sc: Scenario) -> tuple[Trajectory, Trajectory]:
    """The Python-stepped and the compiled-stepped run of ``sc``."""
    args = (sc.initial, sc.u1, sc.p1, sc.horizon, sc.control_period, "physics")
    ref = run_sampled(sc.controller(), make_physics_plant(sc), *args)
    plant, controller = make_physics_plant(sc), sc.controller()
    assert pyctl.unsupported_reason(controller, plant, sc.control_period) is None
    return ref, pyctl.run_sampled_pyctl(controller, plant, *args)


@pytest.mark.parametrize("kind", ["pure_pursuit", "stanley", "lqr"])
@pytest.mark.slow
def test_lane_change_bit_identical(kind: str) -> None:
    ref, fast = _both(_scenario(kind))
    assert not _differences(ref, fast)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["pure_pursuit", "stanley"])
def test_linkage_variant_bit_identical(kind: str) -> None:
    sc = _scenario(kind, steering="linkage")
    assert type(make_physics_plant(sc)) is LinkagePlant
    ref, fast = _both(sc)
    assert not _differences(ref, fast)

@pytest.mark.slow

def test_noise_latency_and_tyres_bit_identical() -> None:
    sc = _scenario("pure_pursuit", horizon=4.0, noise_std=(2e-3, 2e-3, 1e-3, 1e-3),
                   latency=0.02, seed=3, tyre="magic_formula")
    ref, fast = _both(sc)
    assert not _differences(ref, fast)


def test_dispatch_runs_python_controllers_compiled() -> None:
    sc = _scenario("stanley", horizon=2.0)
    args = (sc.initial, sc.u1, sc.p1, sc.horizon, sc.control_period, "physics")
    notes: list[str] = []
    traj, loop = dispatch.run_sampled_auto(sc.controller(), make_physics_plant(sc), *args,
                                           note=notes.append)
    assert loop == dispatch.COMPILED_PLANT and not notes
    ref = run_sampled(sc.controller(), make_physics_plant(sc), *args)
    assert not _differences(ref, traj)


def test_refuses_dfl_and_other_plants() -> None:
    sc = get_scenario("lane_change")
    assert "compiled loop" in pyctl.unsupported_reason(sc.controller(), object())
    assert "not the MuJoCo plant" in pyctl.unsupported_reason(
        _scenario("stanley").controller(), object())


class _UpdateError(RuntimeError):
    """The error of a controller that fails at its ``at``-th update."""

@pytest.mark.slow

def test_a_controller_error_is_the_python_loops_with_its_partial_log() -> None:
    sc = _scenario("pure_pursuit", horizon=1.0)
    controller = sc.controller()
    update, reset = controller.update, controller.reset
    calls = [0]

    def counting_reset(*a: object) -> None:
        calls[0] = 0
        reset(*a)  # type: ignore[arg-type]

    def failing_update(m: object, period: float) -> object:
        calls[0] += 1
        if calls[0] == 40:
            raise _UpdateError("update 40")
        return update(m, period)  # type: ignore[arg-type]

    controller.reset, controller.update = counting_reset, failing_update  # type: ignore[method-assign]
    args = (sc.initial, sc.u1, sc.p1, sc.horizon, sc.control_period, "physics")
    with pytest.raises(_UpdateError) as exc:
        pyctl.run_sampled_pyctl(controller, make_physics_plant(sc), *args)
    partial = take_partial(exc.value)
    assert partial is not None and len(partial.t) == 40
