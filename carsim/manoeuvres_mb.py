"""The open-loop manoeuvres (:mod:`carsim.manoeuvres`) on CommonRoad's multi-body model MB.

:func:`drive_mb` integrates ``vehiclemodels.vehicle_dynamics_mb`` (commonroad-vehicle-models,
its 29 states: sprung mass with roll and pitch, front and rear unsprung masses with their own
roll and heave, four wheel spins, two compliant lateral joints) with CommonRoad's own
parameter set of the vehicle, the same inputs as :func:`~carsim.manoeuvres.drive_std`
(steering rate from the manoeuvre's ramps, plus a loop on its angle; acceleration from a
speed loop on the rear-axle speed) and returns a :class:`~carsim.manoeuvres.ManoeuvreLog`
at MB's reference point, the sprung mass's centre of gravity (``b`` ahead of the rear axle:
the presets' ``l_r``).

MB is a benchmark and test dependency, not one of carsim's: ``vehiclemodels`` is imported
when :func:`drive_mb` runs, with a one-line error if it is missing.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
from types import ModuleType
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from carsim.errors import ConfigurationError
from carsim.manoeuvres import STD_SPEED_GAIN, Manoeuvre, ManoeuvreLog

#: CommonRoad's vehicle ids of the carsim presets that MB has parameters for.
MB_VEHICLES = {"ford_escort": 1, "bmw_320i": 2, "vw_vanagon": 3}
#: Gain of MB's speed loop on the rear-axle speed [1/s]: the STD plant's, so that both
#: single-track-sized models are driven alike.
MB_SPEED_GAIN = STD_SPEED_GAIN
#: Gain of the steering loop on the manoeuvre's angle [1/s], added to the steering-rate
#: feed-forward: zero while MB follows the ramps, it brings the angle to the manoeuvre's
#: when MB's steering-rate limit has cut a ramp short (time constant 20 ms).
MB_STEER_GAIN = 50.0
#: Time MB runs at the manoeuvre's first inputs before ``t = 0`` [s]: ``init_mb`` starts the
#: suspension and the tyres away from their static deflections (heave and wheel-spin
#: transients of about 0.5 s); 6 s instead moves the BMW's step-steer response time by
#: 1e-4 s and its flat peak's time (overshoot 0.26 %) by 0.009 s.
MB_PRE_ROLL = 3.0
#: Largest step of the MB integration [s]: resolves the steering ramps of the step steer.
MB_MAX_STEP = 2e-3
#: Tolerances of the MB integration (LSODA): far below the differences being compared
#: (10x looser moves the BMW's steady yaw rates by < 1e-5 rad/s, its step-steer response
#: time by 2e-4 s, its flat peak's time by 0.012 s).
MB_RTOL, MB_ATOL = 1e-8, 1e-8
#: Indices into MB's state: front and rear unsprung heave and roll (the wheel loads).
_ZF, _PHIF, _ZR, _PHIR = 16, 13, 21, 18
#: Indices into MB's state: steering angle, longitudinal and lateral velocity of the sprung
#: mass in the body frame, yaw rate.
_DELTA, _VX, _VY, _R = 2, 3, 10, 5


def _vehiclemodels() -> tuple[ModuleType, ModuleType, ModuleType]:
    """``vehicle_dynamics_mb``, ``init_mb`` and ``vehicle_parameters`` of vehiclemodels."""
    try:
        return (importlib.import_module("vehiclemodels.vehicle_dynamics_mb"),
                importlib.import_module("vehiclemodels.init_mb"),
                importlib.import_module("vehiclemodels.vehicle_parameters"))
    except ModuleNotFoundError as exc:
        raise ModuleNotFoundError(
            "drive_mb needs CommonRoad's vehicle models: pip install commonroad-vehicle-models"
            " (or carsim[test])") from exc


def wheel_loads(x: np.ndarray, p: Any) -> tuple[float, float, float, float]:
    """MB's normal loads [N] of the left front, right front, left rear and right rear tyres
    at state ``x``, shape (29,): its tyre deflections times ``K_zt`` (negative when the
    wheel has left the ground, which MB does not model)."""
    out = []
    for z, phi, track in ((x[_ZF], x[_PHIF], p.T_f), (x[_ZR], x[_PHIR], p.T_r)):
        base = z + p.R_w * (math.cos(phi) - 1.0)
        out += [(base - 0.5 * track * math.sin(phi)) * p.K_zt,
                (base + 0.5 * track * math.sin(phi)) * p.K_zt]
    return out[0], out[1], out[2], out[3]


class _WheelLift:
    """Terminal event of solve_ivp: the least tyre load crosses zero downwards."""

    terminal = True
    direction = -1.0

    def __init__(self, p: Any) -> None:
        self.p = p

    def __call__(self, t: float, x: np.ndarray) -> float:
        return min(wheel_loads(x, self.p))


def mb_parameters(vehicle: str | int, rear_drive: bool = True) -> Any:
    """CommonRoad's MB parameter set of ``vehicle`` (a preset name of :data:`MB_VEHICLES` or
    CommonRoad's id), a ``vehiclemodels`` ``VehicleParameters``.

    ``rear_drive`` drives and brakes the rear wheels only (``T_sb = T_se = 0``), as the
    MuJoCo car does and benchmarks/tyre_validation.py's STD; else CommonRoad's split.
    """
    vid = MB_VEHICLES.get(vehicle) if isinstance(vehicle, str) else vehicle
    if vid not in MB_VEHICLES.values():
        raise ConfigurationError(
            f"drive_mb: no MB parameters for {vehicle!r}; use one of"
            f" {', '.join(MB_VEHICLES)} (or CommonRoad ids {sorted(MB_VEHICLES.values())})")
    _, _, vp = _vehiclemodels()
    p = vp.setup_vehicle_parameters(vehicle_id=vid)
    return dataclasses.replace(p, T_sb=0.0, T_se=0.0) if rear_drive else p


def drive_mb(vehicle: str | int, manoeuvre: Manoeuvre, sample: float = 0.01,
             rear_drive: bool = True, params: Any = None) -> ManoeuvreLog:
    """Integrate CommonRoad's MB through ``manoeuvre``, sampled every ``sample`` [s].

    Parameters
    ----------
    vehicle : str or int
        ``ford_escort``, ``bmw_320i`` or ``vw_vanagon`` (CommonRoad ids 1-3).
    manoeuvre : Manoeuvre
        The input sequence. The steering rate is its ``steering_rate(t)`` if it has one
        (else 0: a :class:`~carsim.manoeuvres.SteadySteer` holds its angle) plus
        :data:`MB_STEER_GAIN` times the angle's error; MB's own steering-rate and
        acceleration limits apply, as in CommonRoad (a faster ramp arrives late).
    sample : float
        Sampling period of the log [s].
    rear_drive : bool
        See :func:`mb_parameters`.
    params : vehiclemodels VehicleParameters, optional
        An MB parameter set to drive instead of ``vehicle``'s (e.g. :func:`mb_parameters`
        with fields replaced by ``dataclasses.replace``), used as it is.

    Returns
    -------
    ManoeuvreLog
        At the sprung mass's centre of gravity: ``v = hypot(v_x, v_y)``, ``beta =
        atan2(v_y, v_x)``, ``a_y = v yaw_rate``; shape (n + 1,) with ``n = duration /
        sample``, or shorter: the run ends when a wheel lifts off (a tyre load of
        :func:`wheel_loads` reaches zero). MB has no lift-off: its tyre would pull the
        wheel down with a negative load and its wheel-spin clamp make the right-hand side
        jump, which stalls the integration.

    Notes
    -----
    Starts from ``init_mb`` at the kinematic car's state of the first sample (yaw rate
    ``v tan(delta) / L``, sideslip ``atan(b tan(delta) / L)``) and runs :data:`MB_PRE_ROLL`
    seconds at the first inputs (steering held, speed held) before ``t = 0``. The speed
    loop: acceleration ``dv/dt + MB_SPEED_GAIN (v_ref - v_x)`` on ``v_x``, the rear axle's
    forward speed.
    """
    mb, init, _ = _vehiclemodels()
    p = mb_parameters(vehicle, rear_drive) if params is None else params
    delta0, v0 = manoeuvre.steering(0.0), manoeuvre.speed(0.0)
    L = p.a + p.b
    beta0 = math.atan(p.b * math.tan(delta0) / L)
    x0 = init.init_mb([0.0, 0.0, delta0, v0 / math.cos(beta0), 0.0,
                       v0 * math.tan(delta0) / L, beta0], p)
    rate = getattr(manoeuvre, "steering_rate", None)
    rhs = mb.vehicle_dynamics_mb

    def f(t: float, x: np.ndarray) -> list[float]:
        if t < 0.0:  # pre-roll at the first inputs
            dr = MB_STEER_GAIN * (delta0 - x[_DELTA])
            a = MB_SPEED_GAIN * (v0 - x[_VX])
        else:
            dr = (rate(t) if rate is not None else 0.0) + MB_STEER_GAIN * (
                manoeuvre.steering(t) - x[_DELTA])
            a = manoeuvre.acceleration(t) + MB_SPEED_GAIN * (manoeuvre.speed(t) - x[_VX])
        return rhs(x.tolist(), [dr, a], p)  # a list: MB clamps wheel spins in place

    n = int(round(manoeuvre.duration / sample))
    t_eval = np.arange(n + 1) * sample
    sol = solve_ivp(f, (-MB_PRE_ROLL, t_eval[-1]), x0, method="LSODA", t_eval=t_eval,
                    rtol=MB_RTOL, atol=MB_ATOL, max_step=MB_MAX_STEP, events=_WheelLift(p))
    if not sol.success:
        raise RuntimeError(f"MB integration failed: {sol.message}")
    x = sol.y
    v = np.hypot(x[_VX], x[_VY])
    return ManoeuvreLog(sol.t, x[_DELTA], v, x[_R], np.arctan2(x[_VY], x[_VX]), v * x[_R])


__all__ = ["MB_VEHICLES", "drive_mb", "mb_parameters", "wheel_loads"]
