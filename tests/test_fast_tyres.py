"""The compiled loop with magic-formula tyres: bit for bit the Python loop's.

The tyre formulas and the per-wheel step are one source (carsim.vehicle.tyres ``*_c``,
carsim.physics.tyres.wheel_step) compiled by carsim.fast.plant; the logs of whole runs
(``CARSIM_LOOP=python`` against the compiled loop) are compared with np.array_equal.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from carsim.experiment import run_scenario
from carsim.fast import dispatch
from carsim.fast import plant as fplant
from carsim.physics import tyres as ptyres
from carsim.scenario import Scenario, get_scenario
from carsim.scenario_file import scenario_from_dict
from carsim.trajectory import Trajectory
from carsim.vehicle import tyres as vtyres
from carsim.vehicle.presets import preset
from tests.test_fast_dispatch import differences


def _mf(sc: Scenario, horizon: float) -> Scenario:
    return sc.with_(horizon=horizon,
                    physics=dataclasses.replace(sc.physics, tyre="magic_formula"))


def _both(sc: Scenario, monkeypatch: pytest.MonkeyPatch) -> tuple[Trajectory, Trajectory]:
    out = []
    for loop, expected in (("python", "python"), ("auto", "compiled")):
        with monkeypatch.context() as m:
            m.setenv(dispatch.LOOP_ENV, loop)
            res = run_scenario(sc, "physics")
        assert res.loops["physics"] == expected
        out.append(res.runs["physics"])
    return out[0], out[1]


def test_formulas_compiled_equal_python() -> None:
    rng = np.random.default_rng(3)
    for name in ("paper", "f1tenth", "bmw_320i"):
        c = vtyres.forces_constants(preset(name).tyre)
        for _ in range(2000):
            kappa, alpha = rng.standard_normal(2) * 10.0 ** rng.integers(-6, 1, 2)
            fz = float(rng.uniform(0.0, 5000.0))
            got = fplant.forces_c(kappa, alpha, fz, c)
            assert got == vtyres.forces_c(kappa, alpha, fz, c)
            assert got == vtyres.forces(kappa, alpha, fz, preset(name).tyre)


def test_wheel_step_compiled_equals_python() -> None:
    rng = np.random.default_rng(4)
    c = vtyres.forces_constants(preset("paper").tyre)
    for _ in range(2000):
        w = rng.standard_normal(16) * 10.0 ** rng.integers(-9, 2, 16)
        args = [float(x) for x in w]
        args[5], args[6] = math.cos(args[5]), math.sin(args[5])  # a unit spin axis
        args[12] = abs(args[12]) * 100.0 if rng.random() < 0.9 else 0.0  # fz
        assert fplant.wheel_step(*args, c) == ptyres.wheel_step(*args, c)


@pytest.mark.parametrize(("name", "horizon"), [("lane_change", 2.0), ("parking", 4.0),
                                               ("shuttle", 4.0)])
@pytest.mark.slow
def test_paper_car_runs_bit_identical(name: str, horizon: float,
                                      monkeypatch: pytest.MonkeyPatch) -> None:
    ref, fast = _both(_mf(get_scenario(name), horizon), monkeypatch)
    assert not differences(ref, fast)


def test_the_tyre_state_is_handed_back(monkeypatch: pytest.MonkeyPatch) -> None:
    """After a compiled run the Python plant holds the compiled step's slips and record."""
    from carsim.experiment import make_physics_plant

    sc = _mf(get_scenario("lane_change"), 1.0)
    states = []
    for loop in ("python", "auto"):
        with monkeypatch.context() as m:
            m.setenv(dispatch.LOOP_ENV, loop)
            plant = make_physics_plant(sc)
            run_scenario(sc, "physics", physics_factory=lambda _sc, p=plant: p)
        assert plant.tyres is not None
        states.append((plant.tyres.state, plant.tyres.last))
    assert np.array_equal(states[0][0], states[1][0])
    assert np.array_equal(states[0][1], states[1][1])
    assert np.any(states[0][0] != 0.0)


@pytest.mark.slow
def test_f1tenth_circle_bit_identical(monkeypatch: pytest.MonkeyPatch) -> None:
    sc = scenario_from_dict({"base": "circle", "car": {"preset": "f1tenth"},
                             "scale_to_car": True, "physics": {"tyre": "magic_formula"}},
                            "circle on f1tenth")
    ref, fast = _both(sc.with_(horizon=3.0), monkeypatch)
    assert not differences(ref, fast)


def test_threads_equal_python_runs(monkeypatch: pytest.MonkeyPatch) -> None:
    """A sweep of magic-formula runs on threads (compiled) against the Python loop, serial."""
    from carsim.batch import run_batch
    from carsim.physics import PhysicsConfig

    base = get_scenario("lane_change").with_(horizon=0.6)
    scs = [base.with_(name=f"mf{i}", u1=base.u1 + 0.05 * i,
                      physics=PhysicsConfig(tyre="magic_formula",
                                            timestep=0.001 if i % 2 else 0.0005,
                                            friction=0.8 if i < 2 else None))
           for i in range(4)]
    got = run_batch(scs, "physics", workers=2, backend="threads")
    with monkeypatch.context() as m:
        m.setenv(dispatch.LOOP_ENV, "python")
        want = [run_scenario(sc, "physics") for sc in scs]
    for sc, res, ref in zip(scs, got, want, strict=True):
        assert res.loops["physics"] == "compiled" and ref.loops["physics"] == "python"
        assert not differences(ref.runs["physics"], res.runs["physics"]), sc.name


def test_body_velocity_is_mujocos() -> None:
    """The compiled wheel velocity equals mj_objectVelocity's, bit for bit, along a run."""
    import mujoco

    from carsim.experiment import make_physics_plant
    from carsim.plant import Command

    sc = _mf(get_scenario("lane_change"), 1.0)
    plant = make_physics_plant(sc)
    plant.reset(sc.initial, sc.u1)
    m, d = plant.model, plant.data
    assert plant.tyres is not None
    bodies = plant.tyres.constants().bodies
    vel = np.zeros(6)
    M = plant.params.M
    for k in range(200):
        plant.advance(Command(0.01 * k, 1.0, 0.0, 0.0, 0.3 * math.sin(0.05 * k), 0.0, M), 0.01)
        for b in bodies:
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, b, vel, 0)
            got = fplant.body_velocity(d.cvel, d.subtree_com, d.xpos, b,
                                       int(m.body_rootid[b]))
            assert got == (vel[0], vel[1], vel[3], vel[4])
