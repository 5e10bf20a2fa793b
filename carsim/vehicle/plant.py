"""The dynamic single-track car (CommonRoad's ST or STD) as a plant of the sampled-data loop.

The controller's command is a profile over the period (:mod:`carsim.plant`): the rear-axle
speed ``u1(tau)`` and the steering ``psi(tau) = M tanh(w + mu2 tau)`` of the paper's kinematic
car. The single-track car takes a steering rate and a longitudinal acceleration instead, so
the plant turns the profile into those two inputs, at every integrator stage:

* **Steering rate** ``psi'(tau) + k_delta (psi(tau) - delta)``: the commanded rate, plus a
  servo term that brings the steering back onto the command after a limit has held it off
  (zero while no limit binds, since then ``delta = psi``).
* **Acceleration** ``d/dt [u1 c(delta)] + k_v (u1 c(delta) - v)`` with
  ``c(delta) = 1 / cos(beta_ks(delta)) = sqrt(1 + (l_r tan(delta) / L)^2)``: the commanded
  rear-axle speed ``u1`` is mapped to the CoM speed ``v = u1 c(delta)`` that the kinematic
  car with the car's steering ``delta`` has (its rear axle then moves at ``u1``); the
  derivative uses the applied steering rate. With no slip the single-track car is thus the
  kinematic car; with slip its rear axle's body-longitudinal speed is ``v cos(beta)``, off
  ``u1`` by ``v (cos(beta) - cos(beta_ks))``.

Both then pass through the car's steering-rate, steering-angle and acceleration limits
(:func:`~carsim.vehicle.single_track.steering_constraints`,
:func:`~carsim.vehicle.single_track.acceleration_constraints`). The state is integrated by
scipy's ``solve_ivp`` over each period (continuous within it). The measurement is the
rear-axle midpoint ``(x - l_r cos psi, y - l_r sin psi)``, the heading ``psi`` and the
steering angle ``delta``, through the sensor model (:mod:`carsim.sensing`) when one is
given.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from carsim.errors import ConfigurationError, SimulationError
from carsim.kinematics import CarParams, CarState
from carsim.plant import Command, Measurement
from carsim.sensing import DelayLine, Sensor, SensorConfig
from carsim.vehicle.params import VehicleParams
from carsim.vehicle.single_track import (
    Mode,
    acceleration_constraints,
    check_mode,
    lateral_acceleration,
    st_rhs,
    std_rhs,
    steering_constraints,
)

Model = Literal["st", "std"]

#: Relative / absolute tolerance of the per-period integration: far below the 0.1 mm the
#: plant comparisons resolve, over 10^4 periods.
RTOL = 1e-9
ATOL = 1e-10
#: Integrator per model: ST is smooth and non-stiff at walking pace; STD's wheel spin is
#: stiff (slip stiffness over wheel inertia, ~1e4 /s on the paper car), so implicit.
METHODS: dict[str, str] = {"st": "DOP853", "std": "Radau"}
#: Largest mismatch of the wheelbase of the controller's CarParams and the vehicle's
#: l_f + l_r [m] (rounding of l_f, l_r from a CoM position).
WHEELBASE_TOLERANCE = 1e-12

#: Names of :meth:`SingleTrackPlant.diagnostics`, at the end of the last period:
#: ``speed`` the rear axle's body-longitudinal speed ``v cos(beta)`` [m/s] (the kinematic
#: plant's ``u1``); ``sideslip`` beta [rad]; ``yaw_rate`` [rad/s]; ``lateral_acceleration``
#: of the CoM normal to its path, ``v (psi_dot + beta_dot)`` [m/s^2]; ``steering_error`` the
#: commanded minus the car's steering angle [rad]. Over the last period, at the integrator's
#: accepted steps: ``steering_rate_limited``, ``steering_angle_limited``,
#: ``acceleration_limited`` (1.0 if that limit held the input at any of them, else 0.0) and
#: ``steering_rate_excess`` [rad/s], ``acceleration_excess`` [m/s^2] (largest amount cut).
DIAGNOSTICS = ("speed", "sideslip", "yaw_rate", "lateral_acceleration", "steering_error",
               "steering_rate_limited", "steering_angle_limited", "acceleration_limited",
               "steering_rate_excess", "acceleration_excess")


@dataclass
class SingleTrackPlant:
    """CommonRoad's ST or STD car driven by the controller's command profile.

    Parameters
    ----------
    params : CarParams
        The controller's wheelbase and steering limit: ``L`` must be the vehicle's
        ``l_f + l_r`` and ``M`` at most its steering limits.
    vehicle : VehicleParams
        The car (see :mod:`carsim.vehicle.presets`).
    model : {"st", "std"}
        Linear tyres (ST) or magic-formula tyres with wheel spin (STD).
    mode : {"carsim", "commonroad"}
        Low-speed and reversing treatment (:mod:`carsim.vehicle.single_track`).
    steer_gain, speed_gain : float
        ``k_delta``, ``k_v`` [1/s] of the correction terms (module docstring); 50 /s is the
        20 ms servo lag of the MuJoCo car's steering and drive.
    method : str, optional
        ``solve_ivp`` method; :data:`METHODS` by default.
    sensor : SensorConfig, optional
        The sensor model its measurements go through (:mod:`carsim.sensing`; the MuJoCo
        car's with ``physics.sensing = "shared"``). None or an ideal one: the measurement is
        the state. With latency the state at the delayed instant is integrated from the
        start of the period that holds it (same integrator and tolerances).
    """

    params: CarParams
    vehicle: VehicleParams
    model: Model = "st"
    mode: Mode = "carsim"
    steer_gain: float = 50.0
    speed_gain: float = 50.0
    method: str | None = None
    sensor: SensorConfig | None = None
    _x: list[float] = field(init=False, default_factory=list)
    _t: float = field(init=False, default=0.0)
    _diag: dict[str, float] = field(init=False, default_factory=dict)

    def __post_init__(self) -> None:
        check_mode(self.mode)
        if self.model not in METHODS:
            raise ConfigurationError(f"single-track model {self.model!r} unknown; use 'st' or"
                                     " 'std'")
        p = self.vehicle
        if abs(self.params.L - p.L) > WHEELBASE_TOLERANCE:
            raise ConfigurationError(
                f"wheelbase L = {self.params.L!r} m of the controller differs from the vehicle"
                f" {p.name!r}'s l_f + l_r = {p.L!r} m; use the vehicle's")
        steer_limit = min(-p.delta_min, p.delta_max)
        if steer_limit < self.params.M:
            raise ConfigurationError(
                f"steering limit M = {self.params.M!r} rad exceeds the vehicle {p.name!r}'s"
                f" limits [{p.delta_min!r}, {p.delta_max!r}] rad; lower M")
        for name in ("steer_gain", "speed_gain"):
            g = getattr(self, name)
            if not (isinstance(g, int | float) and math.isfinite(g) and g >= 0):
                raise ConfigurationError(f"{name} = {g!r} 1/s must be finite and >= 0")
        self._rhs = st_rhs if self.model == "st" else std_rhs
        self._method = self.method or METHODS[self.model]
        self._diag = dict.fromkeys(DIAGNOSTICS, 0.0)
        cfg = self.sensor
        self._sensor = Sensor(cfg) if cfg is not None and not cfg.ideal else None
        self._delay: DelayLine[list[float]] | None = (
            DelayLine(cfg.latency) if cfg is not None and cfg.latency > 0.0 else None)

    # -- the protocol -------------------------------------------------------------------

    def reset(self, state: CarState, speed: float) -> Measurement:
        if not abs(state.psi) < self.params.M:
            raise ConfigurationError(
                f"initial steering psi = {state.psi:.6g} rad must satisfy |psi| < M ="
                f" {self.params.M:.6g}")
        p = self.vehicle
        delta, th = state.psi, state.theta
        beta = math.atan(math.tan(delta) * p.l_r / p.L)
        v = speed / math.cos(beta)
        x = [state.x + p.l_r * math.cos(th), state.y + p.l_r * math.sin(th), delta, v, th,
             v * math.cos(beta) * math.tan(delta) / p.L, beta]
        if self.model == "std":
            u_wf = (v * math.cos(beta) * math.cos(delta)
                    + (v * math.sin(beta) + p.l_f * x[5]) * math.sin(delta))
            u_wr = v * math.cos(beta)
            if self.mode == "commonroad":
                u_wf, u_wr = max(0.0, u_wf), max(0.0, u_wr)
            x += [u_wf / p.R_w, u_wr / p.R_w]
        self._x = x
        self._t = 0.0
        self._diag = dict.fromkeys(DIAGNOSTICS, 0.0)
        self._update_diag(x, None, [])
        if self._sensor is not None:
            self._sensor.reset()
        if self._delay is not None:
            self._delay.reset(0.0, list(x))
        return self._measure()

    def advance(self, command: Command, duration: float) -> Measurement:
        sol = self._solve(self._x, command, duration)
        self._t = command.t + duration
        if not sol.success or not np.all(np.isfinite(sol.y[:, -1])):
            raise SimulationError(self._t, f"single-track integration failed: {sol.message}")
        start = self._x
        self._x = sol.y[:, -1].tolist()
        steps = list(zip(sol.t.tolist(), sol.y.T.tolist(), strict=True))
        self._update_diag(self._x, command, steps, duration)
        if self._delay is not None:
            self._delay.push(command.t, duration, start, command, self._x)
        return self._measure()

    def true_state(self) -> CarState:
        x, y, delta, _, psi = self._x[:5]
        lr = self.vehicle.l_r
        return CarState(x - lr * math.cos(psi), y - lr * math.sin(psi), psi, delta)

    def diagnostics(self) -> dict[str, float]:
        return dict(self._diag)

    # -- helpers ------------------------------------------------------------------------

    def _solve(self, x0: list[float], command: Command, duration: float) -> Any:
        """``solve_ivp``'s solution from ``x0`` over ``duration`` [s] of ``command``."""
        from scipy.integrate import solve_ivp  # scipy dominates carsim's import time

        def rhs(tau: float, x: np.ndarray) -> list[float]:
            xs = x.tolist()  # Python floats: math on them is faster than on numpy scalars
            return self._rhs(xs, self._inputs(command, tau, xs)[:2], self.vehicle, self.mode)

        return solve_ivp(rhs, (0.0, duration), x0, method=self._method, rtol=RTOL, atol=ATOL)

    def _delayed(self, x0: list[float], command: object, tau: float) -> list[float]:
        """The state ``tau`` [s] into a recorded period (for the delay line)."""
        assert isinstance(command, Command)
        sol = self._solve(x0, command, tau)
        if not sol.success:
            raise SimulationError(command.t + tau,
                                  f"single-track integration failed: {sol.message}")
        return list(sol.y[:, -1].tolist())

    @property
    def ideal_sensors(self) -> bool:
        """The measurement is the true state (no sensor model, or an ideal one)."""
        return self._sensor is None

    def state(self) -> list[float]:
        """The model's state at the CoM now, CommonRoad's order (a copy)."""
        return list(self._x)

    def _inputs(self, command: Command, tau: float,
                x: Sequence[float]) -> tuple[float, float, float, float]:
        """Applied steering rate and acceleration, then the requested ones, at ``tau``."""
        p = self.vehicle
        delta = x[2]
        raw_rate = command.steering_rate(tau) + self.steer_gain * (command.steering(tau) - delta)
        rate = steering_constraints(delta, raw_rate, p)
        k = p.l_r / p.L
        kt = k * math.tan(delta)
        c = math.sqrt(1.0 + kt * kt)
        dc = k * kt / (c * math.cos(delta) ** 2)
        u1 = command.speed(tau)
        raw_acc = ((command.p1 + command.mu1 * tau) * c + u1 * dc * rate
                   + self.speed_gain * (u1 * c - x[3]))
        acc = acceleration_constraints(x[3], raw_acc, p, self.mode)
        return rate, acc, raw_rate, raw_acc

    def _update_diag(self, x: list[float], command: Command | None,
                     steps: list[tuple[float, list[float]]], duration: float = 0.0) -> None:
        p = self.vehicle
        d = self._diag
        if command is not None:
            rate_hit = angle_hit = acc_hit = False
            rate_excess = acc_excess = 0.0
            for tau, xs in steps:
                rate, acc, raw_rate, raw_acc = self._inputs(command, tau, xs)
                if rate != raw_rate:
                    at_angle = ((xs[2] <= p.delta_min and raw_rate <= 0)
                                or (xs[2] >= p.delta_max and raw_rate >= 0))
                    angle_hit = angle_hit or at_angle
                    rate_hit = rate_hit or not at_angle
                    rate_excess = max(rate_excess, abs(raw_rate - rate))
                if acc != raw_acc:
                    acc_hit = True
                    acc_excess = max(acc_excess, abs(raw_acc - acc))
            d["steering_rate_limited"] = float(rate_hit)
            d["steering_angle_limited"] = float(angle_hit)
            d["acceleration_limited"] = float(acc_hit)
            d["steering_rate_excess"] = rate_excess
            d["acceleration_excess"] = acc_excess
            d["steering_error"] = command.steering(duration) - x[2]
            rate, acc = self._inputs(command, duration, x)[:2]
        else:
            rate, acc = 0.0, 0.0
        f = self._rhs(x, [rate, acc], p, self.mode)
        d["speed"] = x[3] * math.cos(x[6])
        d["sideslip"] = x[6]
        d["yaw_rate"] = x[5]
        d["lateral_acceleration"] = lateral_acceleration(x, f)

    def _rear_axle(self, x: Sequence[float]) -> tuple[float, float, float, float]:
        """``(x, y, theta, psi)`` of the rear-axle midpoint of state ``x``."""
        px, py, delta, _, psi = x[:5]
        lr = self.vehicle.l_r
        return px - lr * math.cos(psi), py - lr * math.sin(psi), psi, delta

    def _measure(self) -> Measurement:
        if self._sensor is None:
            s = self.true_state()
            return Measurement(self._t, s.x, s.y, s.theta, s.psi)
        t, x = self._t, self._x
        if self._delay is not None:
            t, x = self._delay.at(t, self._delayed)
        mx, my, mth, mpsi = self._sensor.measure(*self._rear_axle(x))
        return Measurement(t, mx, my, mth, mpsi)
