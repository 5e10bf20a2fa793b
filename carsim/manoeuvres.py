"""Open-loop manoeuvres of the vehicle-dynamics field, for the MuJoCo car and the STD model.

Two input sequences (no path controller; the speed is held by each plant's own speed loop):

* :class:`SteadySteer`: steady-state circular driving by the fixed-steer method of ISO 4138
  (steering angle held, speed raised slowly): yaw rate and sideslip against the lateral
  acceleration, and the understeer gradient (:func:`understeer_gradient`).
* :class:`StepSteer`: ISO 7401's step steer at constant speed: a steering ramp, then the
  yaw-rate response time, peak response time and overshoot (:func:`step_metrics`).

:func:`drive_mujoco` runs one on a :class:`~carsim.physics.MujocoPlant` (its drive servo
holds the rear-axle speed, its steering servos the bicycle angle, as in every carsim run);
:func:`drive_std` integrates CommonRoad's STD right-hand side
(:func:`carsim.vehicle.single_track.std_rhs`) with the same steering and a speed loop on the
same rear-axle speed. Both return a :class:`ManoeuvreLog` of the same signals at the centre
of mass. The steering angle is the bicycle angle in both (the MuJoCo car's knuckles take its
exact Ackermann images).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np
from scipy.integrate import solve_ivp

from carsim.errors import ConfigurationError
from carsim.kinematics import CarState
from carsim.plant import Command
from carsim.vehicle.params import VehicleParams
from carsim.vehicle.single_track import G, std_rhs

if TYPE_CHECKING:
    from carsim.physics import MujocoPlant

#: Gain of the STD plant's speed loop on the rear-axle speed [1/s]: a time constant of
#: 0.1 s, against ramps of tens of seconds and a step steer at constant speed.
STD_SPEED_GAIN = 10.0
#: Largest step of the STD integration [s]: resolves the steering ramps of the step steer.
STD_MAX_STEP = 2e-3
#: Tolerances of the STD integration (LSODA): far below the differences being compared.
STD_RTOL, STD_ATOL = 1e-9, 1e-9
#: Start of the analysed part of a steady-state ramp [s]: each run starts from the kinematic
#: car's state and settles onto its tyres' slips within a fraction of a second.
SETTLE = 2.0
#: Length of the end of a step steer whose mean is the steady yaw rate [s].
STEADY_TAIL = 1.0
#: An overshoot below this [-] is none: the yaw rate rises monotonically (an overdamped
#: car) and its "peak" is the end of the run, so no peak response time exists.
NO_OVERSHOOT = 1e-4


class Manoeuvre(Protocol):
    """An input sequence: bicycle steering angle and rear-axle speed against time."""

    duration: float

    def steering(self, t: float) -> float: ...

    def speed(self, t: float) -> float: ...

    def acceleration(self, t: float) -> float: ...


@dataclass(frozen=True)
class SteadySteer:
    """ISO 4138 fixed steer: ``delta`` held, speed ramped linearly ``v_start -> v_end``.

    Attributes
    ----------
    delta : float
        Bicycle steering angle [rad].
    v_start, v_end : float
        Rear-axle speed at the start and the end [m/s].
    duration : float
        Length of the ramp [s].
    """

    delta: float
    v_start: float
    v_end: float
    duration: float

    def __post_init__(self) -> None:
        if not (self.duration > 0.0 and self.v_start > 0.0 and self.v_end > 0.0):
            raise ConfigurationError("SteadySteer: duration and speeds must be positive")

    def steering(self, t: float) -> float:
        return self.delta

    def speed(self, t: float) -> float:
        return self.v_start + (self.v_end - self.v_start) * min(max(t, 0.0), self.duration) \
            / self.duration

    def acceleration(self, t: float) -> float:
        return (self.v_end - self.v_start) / self.duration if 0.0 <= t < self.duration else 0.0


@dataclass(frozen=True)
class StepSteer:
    """ISO 7401 step steer: straight at ``speed``, then a linear steering ramp.

    Attributes
    ----------
    v : float
        Rear-axle speed, held [m/s].
    delta : float
        Final bicycle steering angle [rad].
    t_step : float
        Start of the steering ramp [s].
    ramp : float
        Duration of the steering ramp [s].
    duration : float
        Length of the run [s].
    """

    v: float
    delta: float
    t_step: float
    ramp: float
    duration: float

    def __post_init__(self) -> None:
        if not (self.ramp > 0.0 and self.v > 0.0
                and self.duration > self.t_step + self.ramp + STEADY_TAIL):
            raise ConfigurationError(
                "StepSteer: ramp and speed must be positive, the run longer than the ramp"
                f" plus {STEADY_TAIL:g} s")

    def steering(self, t: float) -> float:
        return self.delta * min(max((t - self.t_step) / self.ramp, 0.0), 1.0)

    def steering_rate(self, t: float) -> float:
        return self.delta / self.ramp if self.t_step <= t < self.t_step + self.ramp else 0.0

    def speed(self, t: float) -> float:
        return self.v

    def acceleration(self, t: float) -> float:
        return 0.0

    @property
    def t_half(self) -> float:
        """ISO 7401's time origin: 50 % of the steering input [s]."""
        return self.t_step + 0.5 * self.ramp


@dataclass
class ManoeuvreLog:
    """Signals of one manoeuvre at the centre of mass, shape (n,) each.

    Attributes
    ----------
    t : time [s]; delta : bicycle steering angle [rad]; v : speed of the CoM [m/s];
    yaw_rate : [rad/s]; beta : sideslip of the CoM [rad]; a_y : lateral acceleration
    ``v yaw_rate`` (its steady-state value) [m/s^2].
    """

    t: np.ndarray
    delta: np.ndarray
    v: np.ndarray
    yaw_rate: np.ndarray
    beta: np.ndarray
    a_y: np.ndarray


def _com_offset(plant: MujocoPlant) -> float:
    """Distance of the car's centre of mass ahead of the rear axle [m] (chassis frame)."""
    d = plant.data
    ch = plant._chassis
    rot = d.xmat[ch].reshape(3, 3)
    return float(rot.T.dot(d.subtree_com[ch] - d.xpos[ch])[0])


def drive_mujoco(plant: MujocoPlant, manoeuvre: Manoeuvre, period: float = 0.01) -> ManoeuvreLog:
    """Run ``manoeuvre`` on the MuJoCo car, one command per ``period`` [s].

    Within a period the steering follows ``M tanh(w + mu2 tau)`` through the next sample's
    angle and the speed the ramp's slope. The sideslip is the car's motion: the velocity
    sensors' sideways velocity seen in the mid-step frame (``+ h r v / 2``: semi-implicit
    Euler moves the car over a step with the new velocity, which the sensors give in the
    frame at the step's end; tests/test_tyres_timing.py).
    """
    M = plant.params.M
    n = int(round(manoeuvre.duration / period))
    psi0 = manoeuvre.steering(0.0)
    plant.reset(CarState(0.0, 0.0, 0.0, psi0), manoeuvre.speed(0.0))
    x_cg = _com_offset(plant)
    rows = np.empty((n + 1, 6))

    def record(k: int, t: float) -> None:
        dg = plant.diagnostics()
        r, vx = dg["yaw_rate"], dg["speed"]
        vy = dg["lateral_slip"] + r * x_cg  # lateral_slip: the mid-step frame's
        v = math.hypot(vx, vy)
        rows[k] = (t, dg["psi"], v, r, math.atan2(vy, vx), v * r)

    record(0, 0.0)
    for k in range(n):
        t = k * period
        w0 = math.atanh(manoeuvre.steering(t) / M)
        w1 = math.atanh(manoeuvre.steering(t + period) / M)
        plant.advance(Command(t, manoeuvre.speed(t), manoeuvre.acceleration(t), 0.0, w0,
                              (w1 - w0) / period, M), period)
        record(k + 1, t + period)
    return ManoeuvreLog(*rows.T.copy())


def drive_std(params: VehicleParams, manoeuvre: Manoeuvre,
              sample: float = 0.01) -> ManoeuvreLog:
    """Integrate the STD model through ``manoeuvre``, sampled every ``sample`` [s].

    Steering rate from the manoeuvre's ramps (a :class:`SteadySteer` holds its angle);
    acceleration ``dv/dt + STD_SPEED_GAIN (v_ref - v cos beta)`` on the rear-axle speed.
    Starts at the kinematic car's state at the first sample (wheels rolling freely).
    """
    delta0, v0 = manoeuvre.steering(0.0), manoeuvre.speed(0.0)
    L, lr = params.L, params.l_r
    beta0 = math.atan(lr * math.tan(delta0) / L)
    vc = v0 / math.cos(beta0)
    x0 = [0.0, 0.0, delta0, vc, 0.0, vc * math.cos(beta0) * math.tan(delta0) / L, beta0,
          vc * math.cos(beta0) / params.R_w, vc * math.cos(beta0) / params.R_w]
    rate = getattr(manoeuvre, "steering_rate", None)

    def f(t: float, x: np.ndarray) -> list[float]:
        dr = rate(t) if rate is not None else 0.0
        a = manoeuvre.acceleration(t) + STD_SPEED_GAIN * (
            manoeuvre.speed(t) - x[3] * math.cos(x[6]))
        return std_rhs(x.tolist(), (dr, a), params)

    n = int(round(manoeuvre.duration / sample))
    t_eval = np.arange(n + 1) * sample
    sol = solve_ivp(f, (0.0, t_eval[-1]), x0, method="LSODA", t_eval=t_eval,
                    rtol=STD_RTOL, atol=STD_ATOL, max_step=STD_MAX_STEP)
    if not sol.success:
        raise RuntimeError(f"STD integration failed: {sol.message}")
    x = sol.y
    return ManoeuvreLog(sol.t, x[2], x[3], x[5], x[6], x[3] * x[5])


@dataclass(frozen=True)
class SteadyRow:
    """One lateral acceleration of a steady-state table: a_y / (mu g) [-], a_y [m/s^2],
    speed [m/s], yaw rate [rad/s], sideslip [rad]."""

    level: float
    a_y: float
    v: float
    yaw_rate: float
    beta: float


def _settled(log: ManoeuvreLog) -> ManoeuvreLog:
    keep = log.t >= SETTLE
    return ManoeuvreLog(*(getattr(log, f)[keep] for f in
                          ("t", "delta", "v", "yaw_rate", "beta", "a_y")))


def steady_rows(log: ManoeuvreLog, mu: float, levels: tuple[float, ...]) -> list[SteadyRow]:
    """The log at each ``a_y = level mu g`` (interpolated on the rising part of ``a_y``,
    after :data:`SETTLE`)."""
    log = _settled(log)
    a = log.a_y
    top = int(np.argmax(a))
    rows = []
    for level in levels:
        target = level * mu * G
        if target > a[top]:
            rows.append(SteadyRow(level, target, math.nan, math.nan, math.nan))
            continue
        k = int(np.searchsorted(np.maximum.accumulate(a[:top + 1]), target))
        k = min(max(k, 1), top)
        s = (target - a[k - 1]) / (a[k] - a[k - 1])
        def at(y: np.ndarray, k: int = k, s: float = s) -> float:
            return float(y[k - 1] + s * (y[k] - y[k - 1]))
        rows.append(SteadyRow(level, target, at(log.v), at(log.yaw_rate), at(log.beta)))
    return rows


def understeer_gradient(log: ManoeuvreLog, L: float, a_max: float) -> float:
    """Understeer gradient ``K = d(delta - L/R)/d a_y`` at fixed steer [rad/(m/s^2)].

    Least-squares slope of ``-L yaw_rate / v`` (``delta`` is constant) against ``a_y`` over
    ``0 < a_y <= a_max`` after :data:`SETTLE` and before the largest ``a_y`` (a car that
    spins out at the end of the ramp comes back below ``a_max``); positive for an
    understeering car.
    """
    log = _settled(log)
    rising = np.arange(log.a_y.size) <= int(np.argmax(log.a_y))
    sel = (log.a_y > 0.0) & (log.a_y <= a_max) & rising
    if np.count_nonzero(sel) < 3:
        raise ConfigurationError("understeer_gradient: fewer than 3 samples below a_max")
    slope = np.polyfit(log.a_y[sel], -L * log.yaw_rate[sel] / log.v[sel], 1)[0]
    return float(slope)


@dataclass(frozen=True)
class StepMetrics:
    """ISO 7401's yaw-rate response to a step steer.

    Attributes
    ----------
    steady : float
        Steady yaw rate (mean of the last :data:`STEADY_TAIL` s) [rad/s].
    response_time : float
        From 50 % of the steering input to 90 % of ``steady`` [s].
    peak_time : float
        From 50 % of the steering input to the yaw-rate peak [s]; NaN when the response
        does not overshoot (:data:`NO_OVERSHOOT`).
    overshoot : float
        ``(peak - steady) / steady`` [-].
    """

    steady: float
    response_time: float
    peak_time: float
    overshoot: float


def step_metrics(log: ManoeuvreLog, manoeuvre: StepSteer) -> StepMetrics:
    """:class:`StepMetrics` of a :class:`StepSteer` log (yaw rate linearly interpolated)."""
    t, r = log.t, log.yaw_rate
    steady = float(np.mean(r[t >= t[-1] - STEADY_TAIL]))
    after = t >= manoeuvre.t_half
    k = int(np.argmax(after & (r >= 0.9 * steady)))
    s = (0.9 * steady - r[k - 1]) / (r[k] - r[k - 1])
    t90 = float(t[k - 1] + s * (t[k] - t[k - 1]))
    kp = int(np.argmax(np.where(after, r, -np.inf)))
    if 0 < kp < len(t) - 1:  # parabola through the peak sample and its neighbours
        y0, y1, y2 = r[kp - 1], r[kp], r[kp + 1]
        den = y0 - 2.0 * y1 + y2
        off = 0.5 * (y0 - y2) / den if den != 0.0 else 0.0
        t_peak = float(t[kp] + off * (t[kp + 1] - t[kp]))
        peak = float(y1 - 0.25 * (y0 - y2) * off)
    else:
        t_peak, peak = float(t[kp]), float(r[kp])
    overshoot = (peak - steady) / steady
    t_peak_rel = t_peak - manoeuvre.t_half if overshoot >= NO_OVERSHOOT else math.nan
    return StepMetrics(steady, t90 - manoeuvre.t_half, t_peak_rel, max(overshoot, 0.0))


__all__ = ["ManoeuvreLog", "SteadyRow", "SteadySteer", "StepMetrics", "StepSteer",
           "drive_mujoco", "drive_std", "steady_rows", "step_metrics", "understeer_gradient"]
