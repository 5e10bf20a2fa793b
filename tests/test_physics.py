"""The MuJoCo plant: timing contract, reset, measurements, failure detection, and open-loop
agreement with the ideal kinematic model (2)."""

from __future__ import annotations

import math
from dataclasses import replace

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from carsim import ackermann
from carsim.errors import ConfigurationError, SimulationError
from carsim.kinematics import CarState
from carsim.physics import (
    MODELS_DIR,
    WHEELS,
    LinkagePlant,
    MujocoPlant,
    PhysicsConfig,
    control_steps,
)
from carsim.plant import Command, Measurement

M = math.pi / 3
#: Reset places the rear-axle site exactly; only quaternion rounding remains [m, rad].
POSE_ATOL = 1e-9
#: Lateral slip and speed change 5 ms after a moving reset, as a multiple of the steady
#: contact creep v*omega*tau_c/2 (tau_c = 2 ms contact time constant; 2.8e-5 m/s at
#: psi = 0.3, v = 0.3): reset starts the car rolling exactly, and the contact solver's
#: steady creep appears in the first step; nothing larger may (zero when going straight).
START_SLIP_FACTOR = 1.5
#: Contact time constant of the tyres [s] (models/car.xml).
TAU_C = 0.002
#: Wheel spin right after reset matches ground speed / rolling radius [rad/s].
SPIN_ATOL = 1e-9
#: Fast per-step path vs the plain mj_step twin over 2 s [m, rad]: same physics, only the
#: floating-point order of the control arithmetic differs.
TWIN_ATOL = 1e-9
#: Open loop, 20 s at psi = 0.3 rad, v = 0.3 m/s: measured drift 2.4e-4 m; 1 mm keeps a
#: 10x margin below the 1 cm closed-loop targets.
DRIFT_CONST_TOL = 1e-3
#: Open loop, 20 s slalom (speed and steering both varying): measured 0.9 mm.
DRIFT_SLALOM_TOL = 3e-3
#: Lateral slip speed at psi = 1.0 rad, v = 0.3 m/s [m/s]: theory v*omega*tau_c/2 = 1.4e-4.
SLIP_LIMIT_TOL = 3e-4
#: Achieved / commanded speed over a constant-speed run: kv = 30 servo, tiny drag torque.
SPEED_RATIO_TOL = 1e-5
#: Steering error while steering at 0.3 rad/s [rad]: the servo target is the step midpoint,
#: so the measured angle leads the command by half a step (1.5e-4 rad), no lag left.
STEER_TRACK_TOL = 1e-3
#: Measured |psi| beyond the limit when commanded past it (soft joint limit) [rad].
STEER_LIMIT_ATOL = 2e-3
#: Random command profiles through the plant: duration [s], seed, period [s].
RANDOM_SECONDS, RANDOM_SEED, RANDOM_PERIOD = 10.0, 2024, 0.02


@pytest.fixture(scope="module")
def plant() -> MujocoPlant:
    return MujocoPlant()


def const_cmd(t: float, v: float, psi: float) -> Command:
    return Command(t, v, 0.0, 0.0, math.atanh(psi / M), 0.0, M)


def drive(plant: MujocoPlant, cmd_at, seconds: float, period: float = 0.01):
    """Run ``cmd_at(t) -> Command`` for ``seconds``; return measurements and diagnostics."""
    meas, diags = [], []
    for k in range(round(seconds / period)):
        meas.append(plant.advance(cmd_at(k * period), period))
        diags.append(plant.diagnostics())
    return meas, diags


# --------------------------------------------------------------------- timing contract


def test_control_steps_accepts_multiples() -> None:
    assert control_steps(0.01, 0.001) == 10
    assert control_steps(0.001, 0.001) == 1
    assert control_steps(0.3, 0.001) == 300  # 0.3 / 0.001 = 299.99999999999994


@pytest.mark.parametrize(("period", "hint"), [(0.0125, "use 0.012 or 0.013"),
                                              (0.0005, "use 0.001 or 0.002")])
def test_bad_control_period_is_a_clear_error(plant: MujocoPlant, period: float,
                                             hint: str) -> None:
    plant.reset(CarState(0.0, 0.0, 0.0, 0.0), 0.3)
    with pytest.raises(ConfigurationError, match="not an integer multiple") as err:
        plant.advance(const_cmd(0.0, 0.3, 0.0), period)
    assert hint in str(err.value)
    assert "0.001 s" in str(err.value)


def test_config_period_helper() -> None:
    assert PhysicsConfig().steps_per_period(0.01) == 10
    assert PhysicsConfig(timestep=0.002).steps_per_period(0.01) == 5
    with pytest.raises(ConfigurationError, match="use 0.012 or 0.013"):
        PhysicsConfig().steps_per_period(0.0125)


@pytest.mark.parametrize("period", [0.0, -0.01, math.nan])
def test_nonpositive_period_rejected(period: float) -> None:
    with pytest.raises(ConfigurationError):
        control_steps(period, 0.001)


def test_config_validation() -> None:
    with pytest.raises(ConfigurationError, match="noise_std"):
        PhysicsConfig(noise_std=(0.0, -1.0, 0.0, 0.0))
    with pytest.raises(ConfigurationError, match="steering"):
        PhysicsConfig(steering="rack")
    with pytest.raises(ConfigurationError, match="rolling_radius"):
        PhysicsConfig(rolling_radius="guess")
    with pytest.raises(ConfigurationError, match="not an integer multiple"):
        MujocoPlant(PhysicsConfig(latency=0.0015))
    with pytest.raises(ConfigurationError, match="does not exist"):
        MujocoPlant(PhysicsConfig(model_path="/nonexistent/scene.xml"))


# --------------------------------------------------------------------- model facts


def test_params_from_model(plant: MujocoPlant) -> None:
    assert pytest.approx(1.0, abs=1e-12) == plant.params.L
    assert pytest.approx(M, abs=1e-12) == plant.params.M
    assert plant.track == pytest.approx(0.6)
    # Calibrated rolling radii: hub height above the contact point, a hair under 0.15 m.
    for r in plant.rolling_radii:
        assert 0.15 - 1e-5 < r < 0.15


# --------------------------------------------------------------------- reset


@pytest.mark.parametrize(("x", "y", "theta", "psi", "v"), [
    (0.0, 0.0, 0.0, 0.0, 0.0),
    (2.0, 3.0, 0.0, 0.0, 0.5),
    (1.0, 10.0, 0.7, 0.3, 0.3),
    (-4.0, 2.5, -2.9, -1.0, 0.4),
    (0.5, -1.0, 7.0, 0.6, -0.3),  # unwrapped heading, reversing
])
def test_reset_places_car_exactly_without_slip(plant: MujocoPlant, x: float, y: float,
                                               theta: float, psi: float, v: float) -> None:
    meas = plant.reset(CarState(x, y, theta, psi), v)
    d = plant.data
    site = d.site("rear_axle").xpos
    assert (meas.t, meas.x, meas.y) == (0.0, pytest.approx(x, abs=POSE_ATOL),
                                        pytest.approx(y, abs=POSE_ATOL))
    assert tuple(site[:2]) == pytest.approx((x, y), abs=POSE_ATOL)
    assert meas.theta == pytest.approx(theta, abs=POSE_ATOL)
    assert meas.psi == pytest.approx(psi, abs=POSE_ATOL)
    truth = plant.true_state()
    assert (truth.x, truth.y, truth.theta, truth.psi) == pytest.approx((x, y, theta, psi),
                                                                        abs=POSE_ATOL)
    # Every wheel touches the floor and carries load; no wheel is airborne.
    tyres = {plant.model.geom(f"{w}_tyre").id for w in WHEELS}
    assert {int(g) for c in d.contact[:d.ncon] for g in c.geom} >= tyres
    # Wheels spin at their own ground speed.
    ground = ackermann.wheel_ground_speeds(v, psi, 1.0, 0.6)
    for w, g, r in zip(WHEELS, ground, plant.rolling_radii, strict=True):
        assert d.joint(f"{w}_spin").qvel[0] == pytest.approx(g / r, abs=SPIN_ATOL)
    # A few ms later: speed as requested, no lateral slip, steering held.
    plant.advance(const_cmd(0.0, v, psi), 0.005)
    dg = plant.diagnostics()
    creep = abs(v * v * math.tan(psi)) * TAU_C / 2.0
    assert abs(dg["speed"] - v) <= START_SLIP_FACTOR * creep + 1e-9
    assert abs(dg["lateral_slip"]) <= START_SLIP_FACTOR * creep + 1e-9
    assert dg["psi"] == pytest.approx(psi, abs=1e-6)
    assert dg["yaw_rate"] == pytest.approx(v * math.tan(psi), rel=1e-3, abs=1e-9)


def test_reset_rejects_steering_beyond_limit(plant: MujocoPlant) -> None:
    with pytest.raises(ConfigurationError, match="exceeds the limit"):
        plant.reset(CarState(0.0, 0.0, 0.0, 1.1), 0.3)


# --------------------------------------------------------------------- measurements


def test_heading_is_unwrapped_over_several_turns(plant: MujocoPlant) -> None:
    """About two full turns at psi = 1.0: theta keeps growing past 2 pi without jumps."""
    plant.reset(CarState(0.0, 0.0, 3.0, 1.0), 0.8)
    meas, _ = drive(plant, lambda t: const_cmd(t, 0.8, 1.0), 10.0, period=0.05)
    theta = np.array([m.theta for m in meas])
    assert np.all(np.diff(theta) > 0.0)
    expected = 3.0 + 0.8 * math.tan(1.0) * 10.0  # 15.5 rad
    assert theta[-1] == pytest.approx(expected, abs=0.01)
    assert plant.true_state().theta == pytest.approx(theta[-1], abs=1e-9)


def test_measurement_matches_ground_truth_without_noise(plant: MujocoPlant) -> None:
    plant.reset(CarState(1.0, 2.0, 0.5, 0.2), 0.4)
    cmd = Command(0.0, 0.4, 0.05, -0.01, math.atanh(0.2 / M), 0.2, M)
    meas = plant.advance(cmd, 0.5)
    truth = plant.true_state()
    assert (meas.x, meas.y, meas.theta, meas.psi) == pytest.approx(
        (truth.x, truth.y, truth.theta, truth.psi), abs=1e-9)
    assert meas.t == pytest.approx(0.5, abs=1e-12)


def _plain_advance(p: MujocoPlant, command: Command, duration: float) -> Measurement:
    """:meth:`MujocoPlant.advance` written plainly: ``mj_step`` + ``mj_forward``, the
    :class:`Command` profile and :mod:`carsim.ackermann`'s knuckle angles and rates."""
    n = p.steps_per_period(duration)
    m, d = p.model, p.data
    pmax = p.params.M
    for k in range(n):
        tau = (k + 0.5) * p.timestep
        td = tau - p._lead
        accel = command.p1 + command.mu1 * td
        d.ctrl[p._drive] = (command.speed(td) + p._tff * accel) / p.drive_radius
        psi = command.steering(tau)
        rate = command.steering_rate(tau)
        if abs(psi) > pmax:
            psi, rate = math.copysign(pmax, psi), 0.0
        if isinstance(p, LinkagePlant):
            d.ctrl[p._steer_acts[0]] = psi + p._ff * rate
        else:
            L, track = p.params.L, p.track
            dl, dr = ackermann.knuckle_angles(psi, L, track)
            rl, rr = ackermann.knuckle_rates(psi, rate, L, track)
            d.ctrl[p._steer_acts[0]] = dl + p._ff * rl
            d.ctrl[p._steer_acts[1]] = dr + p._ff * rr
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    return p._finish(command, n)


@pytest.mark.parametrize("steering", ["servo", "linkage"])
def test_fast_path_equals_plain_twin(steering: str) -> None:
    """advance (split step, carsim.physics.steps) == the plain loop above (mj_step, Command)."""
    results = []
    for fast in (True, False):
        p = MujocoPlant(PhysicsConfig(steering=steering))
        p.reset(CarState(0.0, 0.0, 0.0, 0.1), 0.3)
        out = []
        for k in range(100):
            t = 0.02 * k
            cmd = Command(t, 0.3 + 0.1 * math.sin(t), 0.1 * math.cos(t), -0.1 * math.sin(t),
                          math.atanh(0.5 * math.sin(2 * t) / M), 0.3 * math.cos(2 * t), M)
            m = p.advance(cmd, 0.02) if fast else _plain_advance(p, cmd, 0.02)
            out.append((m.x, m.y, m.theta, m.psi))
        results.append(np.array(out))
    np.testing.assert_allclose(results[0], results[1], rtol=0.0, atol=TWIN_ATOL)


def _log(config: PhysicsConfig, seconds: float = 1.0) -> np.ndarray:
    p = MujocoPlant(config)
    rows = [list(vars_of(p.reset(CarState(0.0, 0.0, 0.0, 0.2), 0.3)))]
    for k in range(round(seconds / 0.01)):
        cmd = Command(0.01 * k, 0.3, 0.0, 0.0, math.atanh(0.2 / M), 0.1, M)
        rows.append(list(vars_of(p.advance(cmd, 0.01))))
    return np.array(rows)


def vars_of(m) -> tuple[float, ...]:
    return (m.t, m.x, m.y, m.theta, m.psi)


def test_same_seed_gives_bit_identical_logs() -> None:
    cfg = PhysicsConfig(noise_std=(0.01, 0.01, 0.002, 0.001), latency=0.005, seed=7)
    a, b = _log(cfg), _log(cfg)
    np.testing.assert_array_equal(a, b)
    c = _log(replace(cfg, seed=8))
    assert not np.array_equal(a[:, 1:], c[:, 1:])


def test_noise_statistics() -> None:
    std = (0.02, 0.01, 0.005, 0.002)
    noisy, clean = _log(PhysicsConfig(noise_std=std, seed=3), 3.0), _log(PhysicsConfig(), 3.0)
    err = (noisy - clean)[:, 1:]
    np.testing.assert_allclose(err.std(axis=0), std, rtol=0.2)
    np.testing.assert_allclose(err.mean(axis=0), 0.0, atol=0.3 * max(std))


def test_latency_delays_measurements() -> None:
    """With 30 ms latency the measurement at t holds the noise-free values of t - 30 ms."""
    delayed = _log(PhysicsConfig(latency=0.03))
    clean = _log(PhysicsConfig())
    # Sample k (t = 0.01 k) of the delayed log equals sample k - 3 of the clean one.
    np.testing.assert_allclose(delayed[3:, 1:], clean[:-3, 1:], rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(delayed[3:, 0], clean[:-3, 0], atol=1e-12)
    # Before the first sample is old enough, the reset state is held.
    np.testing.assert_allclose(delayed[:3, 1:], np.repeat(clean[:1, 1:], 3, axis=0), atol=0.0)


def test_diagnostics_are_finite_and_named(plant: MujocoPlant) -> None:
    plant.reset(CarState(0.0, 0.0, 0.0, 0.3), 0.3)
    plant.advance(const_cmd(0.0, 0.3, 0.3), 0.1)
    dg = plant.diagnostics()
    for key in ("speed", "lateral_slip", "front_slip", "yaw_rate", "psi", "psi_cmd",
                "steer_error", "speed_cmd", "wheel_speed", "drive_slip", "drive_torque",
                "tilt", "min_wheel_load"):
        assert math.isfinite(dg[key]), key
    assert dg["speed_cmd"] == 0.3 and dg["psi_cmd"] == pytest.approx(0.3)
    assert dg["min_wheel_load"] > 40.0  # ~57 N per rear wheel, ~60 N per front wheel


def test_steering_command_beyond_limit_is_clamped(plant: MujocoPlant) -> None:
    plant.reset(CarState(0.0, 0.0, 0.0, 0.9), 0.3)
    big = 1.5  # a controller configured with a larger M than the car has
    cmd = Command(0.0, 0.3, 0.0, 0.0, 3.0, 0.0, big)
    _, diags = drive(plant, lambda t: replace(cmd, t=t), 1.0)
    worst = max(abs(d["psi"]) for d in diags)
    assert worst <= M + STEER_LIMIT_ATOL
    assert worst > M - 1e-3
    assert diags[-1]["psi_cmd"] == pytest.approx(M)


def test_random_command_profiles_run_clean() -> None:
    """10 s of seeded random profiles (jerk, steering rate, over-limit M) through advance:
    no SimulationError (no MuJoCo warning), measured |psi| <= pi/3."""
    rng = np.random.default_rng(RANDOM_SEED)
    p = MujocoPlant()
    p.reset(CarState(0.0, 0.0, 0.0, 0.0), 0.5)
    u1, p1, w = 0.5, 0.0, 0.0
    worst = 0.0
    for k in range(round(RANDOM_SECONDS / RANDOM_PERIOD)):
        mu1, mu2 = rng.normal(0.0, 2.0), rng.normal(0.0, 10.0)
        cmd = Command(k * RANDOM_PERIOD, u1, p1, mu1, w, mu2, rng.choice([M, 1.4]))
        meas = p.advance(cmd, RANDOM_PERIOD)
        worst = max(worst, abs(meas.psi))
        u1 = float(np.clip(cmd.speed(RANDOM_PERIOD), -1.5, 1.5))
        p1 = float(np.clip(p1 + mu1 * RANDOM_PERIOD, -1.0, 1.0))
        w = float(np.clip(w + mu2 * RANDOM_PERIOD, -4.0, 4.0))
    assert worst <= M + STEER_LIMIT_ATOL


# --------------------------------------------------------------------- failure detection


def test_nan_state_raises() -> None:
    p = MujocoPlant()
    p.reset(CarState(0.0, 0.0, 0.0, 0.0), 0.3)
    p.data.qvel[0] = math.nan
    with pytest.raises(SimulationError, match="BADQVEL|non-finite"):
        p.advance(const_cmd(0.0, 0.3, 0.0), 0.01)


def test_flipped_car_raises() -> None:
    p = MujocoPlant()
    p.reset(CarState(0.0, 0.0, 0.0, 0.0), 0.0)
    qr = p.model.jnt_qposadr[p.model.body("chassis").jntadr[0]]
    p.data.qpos[qr + 2] = 0.5
    p.data.qpos[qr + 3:qr + 7] = (0.0, 1.0, 0.0, 0.0)  # upside down
    mujoco.mj_forward(p.model, p.data)
    with pytest.raises(SimulationError, match="tilt|chassis|out of contact") as err:
        for k in range(100):
            p.advance(const_cmd(0.01 * k, 0.0, 0.0), 0.01)
    assert err.value.t <= 1.0


def test_airborne_wheel_raises_with_its_name() -> None:
    p = MujocoPlant(PhysicsConfig(airborne_limit=0.1))
    p.reset(CarState(0.0, 0.0, 0.0, 0.0), 0.0)
    qr = p.model.jnt_qposadr[p.model.body("chassis").jntadr[0]]
    p.data.qpos[qr + 2] += 1.0  # dropped from 1 m: ~0.45 s of free fall
    mujoco.mj_forward(p.model, p.data)
    with pytest.raises(SimulationError, match=r"wheel (rear|front)_(left|right) has been out of"
                                              r" contact") as err:
        for k in range(100):
            p.advance(const_cmd(0.01 * k, 0.0, 0.0), 0.01)
    assert err.value.t == pytest.approx(0.1, abs=0.005)


# --------------------------------------------------------------------- open-loop agreement


def _ideal(tg: np.ndarray, speed, psi_of_t, q0=(0.0, 0.0, 0.0)) -> np.ndarray:
    def rhs(t: float, q: np.ndarray) -> list[float]:
        u = speed(t)
        return [math.cos(q[2]) * u, math.sin(q[2]) * u, math.tan(psi_of_t(t)) * u]

    sol = solve_ivp(rhs, (tg[0], tg[-1]), list(q0), method="DOP853", t_eval=tg, rtol=1e-10,
                    atol=1e-12, max_step=0.01)
    return sol.y.T


@pytest.mark.slow
@pytest.mark.parametrize("psi", [0.3, -1.0])
def test_open_loop_constant_steering_agrees_with_model2(plant: MujocoPlant, psi: float) -> None:
    v, seconds, period = 0.3, 20.0, 0.01
    plant.reset(CarState(0.0, 0.0, 0.0, psi), v)
    meas, diags = drive(plant, lambda t: const_cmd(t, v, psi), seconds, period)
    tg = np.arange(1, len(meas) + 1) * period
    ideal = _ideal(np.r_[0.0, tg], lambda t: v, lambda t: psi)[1:]
    phys = np.array([(m.x, m.y) for m in meas])
    drift = np.hypot(*(phys - ideal[:, :2]).T).max()
    assert drift <= DRIFT_CONST_TOL
    assert max(abs(d["lateral_slip"]) for d in diags) <= SLIP_LIMIT_TOL
    ratio = np.mean([d["speed"] for d in diags]) / v
    assert ratio == pytest.approx(1.0, abs=SPEED_RATIO_TOL)


@pytest.mark.slow
def test_open_loop_slalom_agrees_with_model2(plant: MujocoPlant) -> None:
    """Speed 0.3 + 0.1 sin(0.2 t), steering 0.6 sin(0.5 t): all inputs vary."""
    period, n = 0.01, 2000
    tg = np.arange(n + 1) * period
    wg = np.arctanh(0.6 * np.sin(0.5 * tg) / M)

    def speed(t: float) -> float:
        k = min(int(t / period), n - 1)
        tau = t - tg[k]
        return (0.3 + 0.1 * math.sin(0.2 * tg[k]) + 0.02 * math.cos(0.2 * tg[k]) * tau
                - 0.002 * math.sin(0.2 * tg[k]) * tau * tau)

    def cmd_at(t: float) -> Command:
        k = round(t / period)
        return Command(t, speed(t), 0.02 * math.cos(0.2 * t), -0.004 * math.sin(0.2 * t),
                       float(wg[k]), float((wg[k + 1] - wg[k]) / period), M)

    plant.reset(CarState(0.0, 0.0, 0.0, 0.0), 0.3)
    meas, diags = drive(plant, cmd_at, n * period, period)
    ideal = _ideal(tg, speed, lambda t: M * math.tanh(float(np.interp(t, tg, wg))))[1:]
    phys = np.array([(m.x, m.y) for m in meas])
    assert np.hypot(*(phys - ideal[:, :2]).T).max() <= DRIFT_SLALOM_TOL
    assert max(abs(d["steer_error"]) for d in diags) <= STEER_TRACK_TOL


def test_linkage_variant_runs() -> None:
    """The comparison variant (steering column + quartic equalities) builds and drives."""
    p = MujocoPlant(PhysicsConfig(steering="linkage"))
    assert type(p) is LinkagePlant
    meas = p.reset(CarState(0.0, 0.0, 0.0, 0.3), 0.3)
    assert meas.psi == pytest.approx(0.3, abs=POSE_ATOL)
    assert p.true_state().psi == pytest.approx(0.3, abs=POSE_ATOL)
    _, diags = drive(p, lambda t: const_cmd(t, 0.3, 0.3), 1.0)
    assert diags[-1]["psi"] == pytest.approx(0.3, abs=1e-3)


def test_plant_class_follows_the_steering_option() -> None:
    assert type(MujocoPlant()) is MujocoPlant
    assert type(LinkagePlant()) is LinkagePlant
    with pytest.raises(ConfigurationError, match="steering='linkage'"):
        LinkagePlant(PhysicsConfig(steering="servo"))


@pytest.mark.parametrize(("dl", "dr"), [(0.0, 0.0), (0.3, 0.25), (-1.3, -0.8), (1.2, 0.7)])
def test_inverse_ackermann_helper_is_the_exact_inverse(dl: float, dr: float) -> None:
    """The per-period helper with a precomputed c is bit-equal to the validated form."""
    c = ackermann.half_track_ratio(1.0, 0.6)
    assert (ackermann.bicycle_angle(dl, dr, c)
            == ackermann.bicycle_from_knuckles(dl, dr, 1.0, 0.6))
    psi = 0.4
    assert ackermann.bicycle_angle(*ackermann.knuckle_angles(psi, 1.0, 0.6), c) == (
        pytest.approx(psi, abs=1e-15))


def _scene_with(tmp_path, *edits: tuple[str, str]) -> PhysicsConfig:
    """A copy of the shipped scene whose car.xml has each ``old`` replaced by ``new``."""
    car = (MODELS_DIR / "car.xml").read_text()
    for old, new in edits:
        assert old in car
        car = car.replace(old, new)
    (tmp_path / "car.xml").write_text(car)
    (tmp_path / "scene.xml").write_text((MODELS_DIR / "scene.xml").read_text())
    return PhysicsConfig(model_path=tmp_path / "scene.xml")


def test_missing_sensor_is_a_clear_error(tmp_path) -> None:
    cfg = _scene_with(tmp_path, ('name="drive_force"', 'name="motor_force"'))
    with pytest.raises(ConfigurationError, match="no sensor named 'drive_force'") as err:
        MujocoPlant(cfg)
    assert "motor_force" in str(err.value) and "rear_axle_pos" in str(err.value)


def test_missing_site_is_a_clear_error(tmp_path) -> None:
    cfg = _scene_with(tmp_path, ('site name="front_axle"', 'site name="nose"'),
                      ('site="front_axle"', 'site="nose"'))
    with pytest.raises(ConfigurationError, match="no site named 'front_axle'") as err:
        MujocoPlant(cfg)
    assert "'nose'" in str(err.value)


def test_uncompilable_model_is_a_clear_error(tmp_path) -> None:
    cfg = _scene_with(tmp_path, ('site="front_axle"', 'site="nose"'))  # sensor of no site
    with pytest.raises(ConfigurationError, match="cannot compile .*nose"):
        MujocoPlant(cfg)
    (tmp_path / "scene.xml").write_text("<mujoco><worldbody>")
    with pytest.raises(ConfigurationError, match="cannot parse"):
        MujocoPlant(cfg)
