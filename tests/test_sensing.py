"""The sensor model shared by the sampled plants (carsim.sensing, physics.sensing)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from carsim.cli import run_banner
from carsim.errors import ConfigurationError
from carsim.experiment import make_kinematic_plant, run_scenario
from carsim.kinematic_plant import KinematicPlant
from carsim.kinematics import CarParams, CarState
from carsim.plant import Command
from carsim.report import metrics_document
from carsim.scenario import Scenario, get_scenario
from carsim.scenario_file import scenario_from_dict
from carsim.sensing import DelayLine, Sensor, SensorConfig
from carsim.simulate import run_sampled
from carsim.sweep import canon
from carsim.trajectory import Trajectory

NOISE = (0.002, 0.003, 0.001, 0.0005)
SEED = 11
#: The noise read back as measurement minus true state: adding it to coordinates of a few
#: metres and subtracting again rounds at ~1e-15; the MuJoCo car's sensors and its qpos
#: (true state) agree to ~1e-15 as well.
READBACK = 1e-12
#: The kinematic plant's RK4 (substeps of <= 10 ms) against scipy's DOP853 at 1e-12: the
#: state at an instant inside a period, integrated from the period's start [m, rad].
RK4_AGREEMENT = 1e-9


def lane(horizon: float = 1.0, **physics: object) -> Scenario:
    sc = get_scenario("lane_change")
    return sc.with_(horizon=horizon, physics=replace(sc.physics, **physics))


def noise_of(traj: Trajectory, lag: int = 0) -> np.ndarray:
    """Measurement minus the true state ``lag`` instants earlier (the initial one before)."""
    idx = np.maximum(np.arange(len(traj.t)) - lag, 0)
    return traj.measured - traj.state[idx]


def sampled(sc: Scenario) -> Trajectory:
    """The sampled ideal run of ``sc`` as run_scenario builds it (Python loop)."""
    return run_sampled(sc.controller(), make_kinematic_plant(sc), sc.initial, sc.u1, sc.p1,
                       sc.horizon, sc.control_period, "kinematic-sampled")


def expected_noise(n: int, seed: int = SEED) -> np.ndarray:
    """The draws numpy's generator gives: one row of four standard normals per instant."""
    return np.random.default_rng(seed).standard_normal((n, 4)) * np.array(NOISE)


def test_sensor_draws_four_normals_per_measurement_from_the_seed() -> None:
    s = Sensor(SensorConfig(NOISE, 0.0, SEED))
    got = [np.subtract(s.measure(1.0, 2.0, 3.0, 0.1), (1.0, 2.0, 3.0, 0.1)) for _ in range(3)]
    np.testing.assert_allclose(got, expected_noise(3), rtol=0, atol=READBACK)
    s.reset()
    np.testing.assert_array_equal(s.draw(3), np.random.default_rng(SEED).standard_normal((3, 4)))


@pytest.mark.parametrize("bad", [
    {"noise_std": (0.1, 0.1, -1.0, 0.0)}, {"noise_std": (0.1,)}, {"latency": -0.01},
    {"latency": math.inf}, {"seed": -1}, {"seed": True}])
def test_sensor_config_refuses_bad_values(bad: dict[str, object]) -> None:
    with pytest.raises(ConfigurationError):
        SensorConfig(**bad)  # type: ignore[arg-type]


def test_delay_line_holds_the_reset_state_then_the_delayed_one() -> None:
    line: DelayLine[float] = DelayLine(0.015)
    line.reset(0.0, 0.0)

    def integrate(start: float, command: object, tau: float) -> float:
        return start + tau  # a state that is its own time

    assert line.at(0.0, integrate) == (0.0, 0.0)
    line.push(0.0, 0.01, 0.0, None, 0.01)
    assert line.at(0.01, integrate) == (0.0, 0.0)  # latency not yet elapsed
    line.push(0.01, 0.01, 0.01, None, 0.02)
    t, state = line.at(0.02, integrate)
    assert t == pytest.approx(0.005) and state == pytest.approx(0.005)
    line.push(0.02, 0.01, 0.02, None, 0.03)
    line.push(0.03, 0.01, 0.03, None, 0.04)
    t, state = line.at(0.04, integrate)
    assert t == pytest.approx(0.025) and state == pytest.approx(0.025)


def test_physics_sensing_is_a_validated_scenario_key() -> None:
    sc = scenario_from_dict({"base": "lane_change", "physics": {"sensing": "physics_only"}})
    assert sc.physics.sensing == "physics_only"
    with pytest.raises(ConfigurationError, match="physics.sensing = 'both'.*'shared'"):
        scenario_from_dict({"base": "lane_change", "physics": {"sensing": "both"}})
    with pytest.raises(ConfigurationError, match="'sensing' must be 'shared' or"):
        scenario_from_dict({"base": "lane_change", "physics": {"sensing": 1}})


def test_run_keys_hold_sensing_only_where_it_changes_a_run() -> None:
    plain = lane()
    assert '"sensing"' not in canon.scenario_json(plain)
    assert '"sensing"' in canon.scenario_json(plain.with_(
        physics=replace(plain.physics, sensing="physics_only")))
    for noisy in (lane(noise_std=NOISE), lane(latency=0.02)):
        assert '"sensing":"shared"' in canon.scenario_json(noisy)


def test_sensing_is_a_sweep_axis() -> None:
    from carsim.sweep.resolve import points
    from carsim.sweep.spec import parse_sweep

    spec = parse_sweep({"base": "lane_change", "set": {"horizon": 1.0, "physics.latency": 0.02},
                        "axes": {"physics.sensing": ["shared", "physics_only"]}})
    shared, only = (p.scenario for p in points(spec))
    assert (shared.physics.sensing, only.physics.sensing) == ("shared", "physics_only")
    assert canon.scenario_json(shared) != canon.scenario_json(only)


def test_the_banner_says_which_runs_get_the_sensor_model() -> None:
    banner = run_banner(lane(noise_std=NOISE, latency=0.02, seed=SEED), "both")
    assert "sensing: noise std (x, y, theta, psi) = (0.002, 0.003, 0.001, 0.0005), latency" \
        " 0.02 s, seed 11; applied to every sampled run" in banner
    only = run_banner(lane(noise_std=NOISE, sensing="physics_only"), "both")
    assert "applied to the MuJoCo car only" in only
    assert "sensing:" not in run_banner(lane(), "both")


def test_kinematic_plant_measures_noise_then_the_state_a_latency_earlier() -> None:
    """Latency two periods: the measurement at t_k is the state logged at t_{k-2}, bit for
    bit, plus the seed's noise."""
    traj = sampled(lane(horizon=1.0, noise_std=NOISE, latency=0.02, seed=SEED))
    np.testing.assert_allclose(noise_of(traj, lag=2), expected_noise(len(traj.t)), rtol=0,
                               atol=READBACK)
    clean = sampled(lane(horizon=1.0, latency=0.02))
    np.testing.assert_array_equal(clean.measured[2:], clean.state[:-2])
    np.testing.assert_array_equal(clean.measured[:3], np.tile(clean.state[0], (3, 1)))


def test_kinematic_latency_inside_a_period_is_the_state_at_the_delayed_instant() -> None:
    """Latency 15 ms at a 10 ms period: the measurement at t_k is the car at t_k - 15 ms,
    checked against scipy integrating the logged commands."""
    sc = lane(horizon=1.0, latency=0.015)
    traj = sampled(sc)
    L, T = sc.params.L, sc.control_period

    def rhs(tau: float, q: np.ndarray, cmd: Command) -> list[float]:
        u, psi = cmd.speed(tau), cmd.steering(tau)
        return [u * math.cos(q[2]), u * math.sin(q[2]), u * math.tan(psi) / L]

    for k in (2, 7, 50, len(traj.t) - 1):
        j = k - 2  # the period [t_j, t_j + T) holds t_k - 15 ms
        (u1, p1, w), (mu1, mu2) = traj.compensator[j], traj.inputs[j]
        cmd = Command(float(traj.t[j]), u1, p1, mu1, w, mu2, sc.params.M)
        sol = solve_ivp(rhs, (0.0, 0.5 * T), traj.state[j, :3], args=(cmd,), method="DOP853",
                        rtol=1e-12, atol=1e-12)
        want = [*sol.y[:, -1], cmd.steering(0.5 * T)]
        np.testing.assert_allclose(traj.measured[k], want, rtol=0, atol=RK4_AGREEMENT)


@pytest.mark.slow
def test_physics_only_keeps_the_ideal_run_noise_free_and_compiled() -> None:
    sc = lane(noise_std=NOISE, latency=0.02, sensing="physics_only")
    result = run_scenario(sc, "kinematic")
    traj = result.runs["kinematic-sampled"]
    np.testing.assert_array_equal(traj.measured, traj.state)
    assert result.sensed == ()
    assert result.loops["kinematic-sampled"] == "compiled"


def test_a_plant_without_a_sensor_model_is_unchanged() -> None:
    plain, ideal = KinematicPlant(CarParams()), KinematicPlant(CarParams(), SensorConfig())
    cmd = Command(0.0, 0.5, 0.1, 0.0, 0.2, 0.3, CarParams().M)
    for p in (plain, ideal):
        p.reset(CarState(0.0, 0.0, 0.1, 0.0), 0.5)
    assert plain.advance(cmd, 0.01) == ideal.advance(cmd, 0.01)
    assert ideal.ideal_sensors


@pytest.mark.slow
def test_the_ideal_run_and_the_car_see_the_same_noise_draw_for_draw() -> None:
    """Noise and latency (3 periods) on the lane change: the sampled ideal run's and the
    MuJoCo car's measurements minus their true states a latency earlier are the same draws;
    the car-to-car distance is physics only (far below the noise)."""
    sc = lane(horizon=3.0, noise_std=NOISE, latency=0.03, seed=SEED)
    result = run_scenario(sc, "kinematic,physics")
    kin, car = result.runs["kinematic-sampled"], result.runs["physics"]
    want = expected_noise(len(kin.t))
    np.testing.assert_allclose(noise_of(kin, lag=3), want, rtol=0, atol=READBACK)
    np.testing.assert_allclose(noise_of(car, lag=3), want, rtol=0, atol=READBACK)
    assert result.sensed == ("kinematic-sampled", "physics")
    assert result.loops == {"kinematic-sampled": "python", "physics": "compiled"}
    doc = metrics_document(result)
    assert doc["sensing"] == {
        "mode": "shared", "noise_std": list(NOISE), "latency": 0.03, "seed": SEED,
        "sensor_model": ["kinematic-sampled", "physics"], "true_state": ["kinematic-continuous"]}


@pytest.mark.slow
def test_the_single_track_car_sees_the_same_noise_and_latency() -> None:
    sc = lane(horizon=1.0, noise_std=NOISE, latency=0.02, seed=SEED)
    traj = run_scenario(sc, "single_track").runs["single_track"]
    np.testing.assert_allclose(noise_of(traj, lag=2), expected_noise(len(traj.t)), rtol=0,
                               atol=READBACK)
