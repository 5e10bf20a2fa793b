"""Magic-formula tyres on the MuJoCo car (carsim.physics.tyres): options, the tyre curve
reproduced in MuJoCo's own motion, standstill, and the loop choice."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from carsim.errors import ConfigurationError
from carsim.kinematics import CarState
from carsim.physics import MujocoPlant, PhysicsConfig
from carsim.physics.tyres import tyre_params
from carsim.plant import Command
from carsim.scenario_file import scenario_from_toml
from carsim.vehicle.presets import preset
from carsim.vehicle.tyres import forces

#: Steady circle: the sum of the formula's forces at the slips read from MuJoCo's sensors
#: against the car's mass times its centripetal acceleration, relative to the latter. The
#: residue is the chassis roll and the one-step delay of the loads, both far below this.
CURVE_TOL = 2e-3
#: Straight-line acceleration: the same balance along the heading; the relaxed slip lags the
#: changing drive torque by sigma / u, a few per mille of the force at this ramp.
TRACTION_TOL = 1e-2
#: Closed loop (the paper's controller): the MuJoCo car with magic-formula tyres may leave
#: the kinematic sampled run by at most the built-in scenarios' own 2 cm agreement tolerance.
CLOSED_LOOP_TOL = 0.02


def _steady(plant: MujocoPlant, speed: float, psi: float, duration: float,
            accel: float = 0.0) -> None:
    M = plant.params.M
    w = math.atanh(psi / M)
    plant.reset(CarState(0.0, 0.0, 0.0, psi), speed)
    period = 0.05
    for k in range(int(round(duration / period))):
        t = k * period
        plant.advance(Command(t, speed + accel * t, accel, 0.0, w, 0.0, M), period)


def _sensor_forces(plant: MujocoPlant) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sum of the tyre formula's forces [N] (chassis frame, x and y) at the slips read from
    MuJoCo's sensors, the car's mass times its acceleration in a steady turn [N], and the
    slip angles [rad], shape (4,)."""
    m, d = plant.model, plant.data

    def s(name: str) -> np.ndarray:
        sen = m.sensor(name)
        return d.sensordata[sen.adr[0]:sen.adr[0] + sen.dim[0]]

    vx, vy, _ = s("rear_axle_vel")
    r = float(s("rear_axle_gyro")[2])
    L, W = plant.params.L, plant.track
    knuckles = {"front_left": float(s("front_left_steer_pos")[0]),
                "front_right": float(s("front_right_steer_pos")[0])}
    places = {"rear_left": (0.0, 0.5 * W), "rear_right": (0.0, -0.5 * W),
              "front_left": (L, 0.5 * W), "front_right": (L, -0.5 * W)}
    p = tyre_params(plant.config)
    total = np.zeros(2)
    alphas = np.zeros(4)
    for i, (wheel, (x, y)) in enumerate(places.items()):
        hx, hy = vx - r * y, vy + r * x
        delta = knuckles.get(wheel, 0.0)
        c, sn = math.cos(delta), math.sin(delta)
        u, v = hx * c + hy * sn, -hx * sn + hy * c
        spin = float(s(f"{wheel}_spin_vel")[0])
        radius = plant.contact_radii[i]
        kappa = (u - radius * spin) / abs(u)
        alpha = alphas[i] = math.atan(v / abs(u))
        fx, fy = forces(kappa, alpha, float(s(f"{wheel}_load")[0]), p)
        total += (fx * c - fy * sn, fx * sn + fy * c)
    mass = float(m.body_subtreemass[plant._chassis])
    x_cg = float(np.linalg.inv(d.xmat[plant._chassis].reshape(3, 3)).dot(
        d.subtree_com[plant._chassis] - d.xpos[plant._chassis])[0])
    vcx, vcy = vx, vy + r * x_cg
    return total, mass * np.array([-r * vcy, r * vcx]), alphas


def test_options_and_refusals() -> None:
    assert PhysicsConfig().tyre == "contact"
    with pytest.raises(ConfigurationError, match="physics.tyre = 'pacejka' is not one of"):
        PhysicsConfig(tyre="pacejka")
    with pytest.raises(ConfigurationError, match="not a vehicle preset"):
        PhysicsConfig(tyre="magic_formula", tyre_preset="tesla")
    with pytest.raises(ConfigurationError, match="tyre_relaxation"):
        PhysicsConfig(tyre="magic_formula", tyre_relaxation=-1.0)
    sc = scenario_from_toml('base = "parking"\n[physics]\ntyre = "magic_formula"\n'
                            'tyre_preset = "f1tenth"\ntyre_relaxation = 0.02\n')
    assert (sc.physics.tyre, sc.physics.tyre_preset, sc.physics.tyre_relaxation) == (
        "magic_formula", "f1tenth", 0.02)
    with pytest.raises(ConfigurationError, match="too short for the explicit tyre step"):
        MujocoPlant(PhysicsConfig(tyre="magic_formula", tyre_relaxation=1e-4))


def test_tyre_parameters_are_the_presets() -> None:
    assert tyre_params(PhysicsConfig(tyre="magic_formula")) == preset("paper").tyre
    p = tyre_params(PhysicsConfig(tyre="magic_formula", tyre_preset="bmw_320i", friction=0.5))
    q = preset("bmw_320i").tyre
    assert p.p_dy1 == 0.5 and p.p_dx1 == pytest.approx(q.p_dx1 * 0.5 / q.p_dy1, rel=1e-15)
    assert p.p_ky1 == q.p_ky1


def test_contact_tyres_are_untouched() -> None:
    contact = MujocoPlant(PhysicsConfig())
    mf = MujocoPlant(PhysicsConfig(tyre="magic_formula"))
    assert contact.tyres is None and mf.tyres is not None
    for plant, condim in ((contact, 3), (mf, 1)):
        assert [int(plant.model.geom_condim[g]) for g in plant._tyres] == [condim] * 4


@pytest.mark.parametrize(("speed", "psi"), [(2.0, 0.3), (4.0, 0.3), (5.0, 0.25)])
@pytest.mark.slow
def test_steady_circle_reproduces_the_tyre_curve(speed: float, psi: float) -> None:
    """The formula at the slips MuJoCo's sensors show = mass x centripetal acceleration."""
    plant = MujocoPlant(PhysicsConfig(tyre="magic_formula"))
    _steady(plant, speed, psi, 6.0)
    total, ma, alphas = _sensor_forces(plant)
    assert np.linalg.norm(total - ma) <= CURVE_TOL * np.linalg.norm(ma)
    # the slip angles the tyre model used are the ones the sensors show
    np.testing.assert_allclose(plant.tyres.last[:, 2], alphas, rtol=CURVE_TOL)
    assert np.all(alphas < 0.0)  # a left turn: every tyre slips outwards


def test_straight_acceleration_reproduces_the_traction_curve() -> None:
    plant = MujocoPlant(PhysicsConfig(tyre="magic_formula"))
    accel = 2.0
    _steady(plant, 1.0, 0.0, 1.0, accel=accel)
    total, _, _ = _sensor_forces(plant)
    mass = float(plant.model.body_subtreemass[plant._chassis])
    qacc = plant.data.qacc[plant._vroot]  # the last step's acceleration, world x
    assert total[0] == pytest.approx(mass * qacc, rel=TRACTION_TOL)
    assert qacc == pytest.approx(accel, rel=0.05)
    assert plant.tyres.last[0, 1] < 0.0  # driven rear wheel: negative slip (driving)


def test_runs_in_the_compiled_loop() -> None:
    from carsim.fast.loop import unsupported_reason
    from carsim.scenario import get_scenario

    sc = get_scenario("parking")
    plant = MujocoPlant(PhysicsConfig(tyre="magic_formula"), sc.params)
    ctrl = sc.controller()
    assert unsupported_reason(ctrl, plant, sc.control_period) is None


def test_reset_repeats_a_run_bit_for_bit() -> None:
    plant = MujocoPlant(PhysicsConfig(tyre="magic_formula"))
    _steady(plant, 3.0, 0.2, 1.0)
    first = plant.data.qpos.copy()
    _steady(plant, 3.0, 0.2, 1.0)
    assert np.array_equal(first, plant.data.qpos)


def test_holds_still_at_standstill() -> None:
    """Parked, the relaxed slips are springs: the car does not creep or oscillate."""
    plant = MujocoPlant(PhysicsConfig(tyre="magic_formula"))
    _steady(plant, 0.0, 0.0, 2.0)
    assert float(np.max(np.abs(plant.data.qvel))) < 1e-6


@pytest.mark.slow
@pytest.mark.parametrize("name", ["parking", "shuttle"])
def test_closed_loop_converges(name: str) -> None:
    from carsim.experiment import run_scenario
    from carsim.scenario import get_scenario

    sc = get_scenario(name)
    sc = dataclasses.replace(sc, physics=dataclasses.replace(sc.physics, tyre="magic_formula"))
    result = run_scenario(sc, "both")
    assert result.failure is None and result.loops["physics"] == "compiled"
    assert result.metrics["max_trajectory_distance"].value < CLOSED_LOOP_TOL
    for key, bound in sc.tolerances.items():
        assert result.metrics[key].value <= bound, key
