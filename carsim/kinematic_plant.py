"""The ideal kinematic model (2) as a plant of the sampled-data closed loop."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from carsim.errors import ConfigurationError, SimulationError
from carsim.kinematics import CarParams, CarState
from carsim.plant import Command, Measurement
from carsim.sensing import DelayLine, Sensor, SensorConfig

#: Largest RK4 substep [s]. The kinematic model is smooth and slow (time constants of
#: seconds): on the paper's runs one 10 ms step per period differs from 0.1 ms substeps by
#: at most 6e-12 m (parking) and 2.5e-10 m (circle, 400 s); tests/test_closed_loop.py
#: keeps the fine reference beside this fast path.
MAX_SUBSTEP = 1e-2

#: The plant's state ``(x, y, theta, psi)`` [m, m, rad, rad].
Q = tuple[float, float, float, float]


def integrate(q: Q, command: Command, duration: float, inv_L: float) -> Q:
    """Model (2) under ``command``'s profile from ``q`` over ``duration`` [s].

    Classical RK4 on a uniform substep no longer than :data:`MAX_SUBSTEP`; ``inv_L`` is
    ``1 / L`` [1/m]. The steering is the profile's at ``duration``.
    """
    n = max(1, math.ceil(duration / MAX_SUBSTEP - 1e-9))
    h = duration / n
    x, y, th, _ = q
    cos, sin, tan = math.cos, math.sin, math.tan
    speed, steering = command.speed, command.steering
    tau = 0.0
    for _ in range(n):
        u_a, p_a = speed(tau), steering(tau)
        u_m, p_m = speed(tau + 0.5 * h), steering(tau + 0.5 * h)
        u_b, p_b = speed(tau + h), steering(tau + h)
        k1t = tan(p_a) * u_a * inv_L
        th2 = th + 0.5 * h * k1t
        k2t = tan(p_m) * u_m * inv_L
        th3 = th + 0.5 * h * k2t
        k3t = k2t  # theta' does not depend on theta
        th4 = th + h * k3t
        k4t = tan(p_b) * u_b * inv_L
        x += h / 6.0 * (cos(th) * u_a + 2.0 * cos(th2) * u_m + 2.0 * cos(th3) * u_m
                        + cos(th4) * u_b)
        y += h / 6.0 * (sin(th) * u_a + 2.0 * sin(th2) * u_m + 2.0 * sin(th3) * u_m
                        + sin(th4) * u_b)
        th += h / 6.0 * (k1t + 2.0 * k2t + 2.0 * k3t + k4t)
        tau += h
    return x, y, th, steering(duration)


@dataclass
class KinematicPlant:
    """Model (2) with ideal actuators: the car follows the command profile exactly.

    Over a period the steering is the commanded ``psi(tau) = M tanh(w + mu2 tau)`` and the
    speed the commanded ``u1(tau)``; ``(x, y, theta)`` is integrated by :func:`integrate`.

    Parameters
    ----------
    params : CarParams
        Wheelbase and steering limit.
    sensor : SensorConfig, optional
        The sensor model its measurements go through (:mod:`carsim.sensing`; the MuJoCo
        car's, for the sampled ideal run of a scenario with ``physics.sensing = "shared"``).
        None or an ideal one: the measurement is the state. With latency the state at the
        delayed instant is integrated from the start of the period that holds it.
    """

    params: CarParams
    sensor: SensorConfig | None = None
    _q: list[float] = field(init=False, default_factory=lambda: [0.0, 0.0, 0.0, 0.0])
    _t: float = field(init=False, default=0.0)
    _speed: float = field(init=False, default=0.0)

    def __post_init__(self) -> None:
        cfg = self.sensor
        self._sensor = Sensor(cfg) if cfg is not None and not cfg.ideal else None
        self._delay: DelayLine[Q] | None = (
            DelayLine(cfg.latency) if cfg is not None and cfg.latency > 0.0 else None)

    def reset(self, state: CarState, speed: float) -> Measurement:
        if not abs(state.psi) < self.params.M:
            raise ConfigurationError(
                f"initial steering psi = {state.psi:.6g} rad must satisfy |psi| < M ="
                f" {self.params.M:.6g}"
            )
        self._q = [state.x, state.y, state.theta, state.psi]
        self._t = 0.0
        self._speed = speed
        if self._sensor is not None:
            self._sensor.reset()
        if self._delay is not None:
            self._delay.reset(0.0, (state.x, state.y, state.theta, state.psi))
        return self._measure()

    def advance(self, command: Command, duration: float) -> Measurement:
        x0, y0, th0, psi0 = self._q
        x, y, th, psi = integrate((x0, y0, th0, psi0), command, duration, 1.0 / self.params.L)
        self._q = [x, y, th, psi]
        self._speed = command.speed(duration)
        self._t = command.t + duration
        if not math.isfinite(x + y + th):  # any inf or nan makes the sum non-finite
            raise SimulationError(self._t, f"kinematic state became non-finite: {self._q}")
        if self._delay is not None:
            self._delay.push(command.t, duration, (x0, y0, th0, psi0), command,
                             (x, y, th, psi))
        return self._measure()

    def true_state(self) -> CarState:
        return CarState(*self._q)

    def diagnostics(self) -> dict[str, float]:
        return {"speed": self._speed}

    def restore(self, q: tuple[float, float, float, float], speed: float, t: float) -> None:
        """Leave the plant as an :meth:`advance` ending at ``t`` [s] would.

        For loops that integrate the model themselves (:mod:`carsim.fast.kinematic`, which
        runs only plants with ideal sensors): ``q = (x, y, theta, psi)`` [m, m, rad, rad]
        and ``speed`` [m/s] at ``t``.
        """
        self._q = [q[0], q[1], q[2], q[3]]
        self._speed = speed
        self._t = t

    @property
    def ideal_sensors(self) -> bool:
        """The measurement is the true state (no sensor model, or an ideal one)."""
        return self._sensor is None

    def _delayed(self, q: Q, command: object, tau: float) -> Q:
        assert isinstance(command, Command)
        return integrate(q, command, tau, 1.0 / self.params.L)

    def _measure(self) -> Measurement:
        sensor = self._sensor
        if sensor is None:
            x, y, th, psi = self._q
            return Measurement(self._t, x, y, th, psi)
        t = self._t
        x, y, th, psi = self._q
        if self._delay is not None:
            t, (x, y, th, psi) = self._delay.at(t, self._delayed)
        x, y, th, psi = sensor.measure(x, y, th, psi)
        return Measurement(t, x, y, th, psi)
