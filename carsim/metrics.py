"""Tracking metrics of one run, and the agreement between the physics and kinematic runs."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from carsim.physics.config import SHIPPED, PhysicsConfig
from carsim.trajectory import Trajectory


class Scenario(Protocol):
    """What the plants' metrics read of a scenario (:class:`carsim.scenario.Scenario`)."""

    @property
    def physics(self) -> PhysicsConfig: ...


@dataclass(frozen=True, slots=True)
class Metric:
    """One named number of a report.

    Attributes
    ----------
    name : str
        Identifier, e.g. ``"physics_steady_error"``.
    value : float
        The number, in ``unit``.
    unit : str
        SI unit (``"m"``, ``"m/s"``, ``"rad"``, ``"-"``).
    description : str
        What it measures, in one line.
    """

    name: str
    value: float
    unit: str
    description: str

    def as_dict(self) -> dict[str, object]:
        return {"value": self.value, "unit": self.unit, "description": self.description}


def _window(traj: Trajectory, seconds: float) -> np.ndarray:
    """Boolean mask of the last ``seconds`` of the run, shape (N,)."""
    return traj.t >= traj.t[-1] - seconds - 1e-9


def tracking_metrics(traj: Trajectory, prefix: str, steady_window: float,
                     goal: tuple[float, float] | None) -> list[Metric]:
    """RMS, max, final and steady-state tracking error of one run (and goal distance)."""
    e = traj.error_norm
    win = _window(traj, steady_window)
    out = [
        Metric(f"{prefix}_rms_error", float(np.sqrt(np.mean(e * e))), "m",
               "RMS distance to the reference point over the run"),
        Metric(f"{prefix}_max_error", float(e.max()), "m",
               "largest distance to the reference point"),
        Metric(f"{prefix}_final_error", float(e[-1]), "m",
               "distance to the reference point at the end"),
        Metric(f"{prefix}_steady_error", float(e[win].max()), "m",
               f"largest distance to the reference point over the last {steady_window:g} s"),
    ]
    if goal is not None:
        out.append(Metric(f"{prefix}_final_goal_distance",
                          float(math.hypot(traj.x[-1] - goal[0], traj.y[-1] - goal[1])), "m",
                          f"distance from the goal {goal} at the end"))
    return out


def agreement_metrics(physics: Trajectory, kinematic: Trajectory, prefix: str = "",
                      names: tuple[str, str] = ("phys", "kin")) -> list[Metric]:
    """How far one run is from another of the same sampled-data loop.

    Parameters
    ----------
    physics, kinematic : Trajectory
        The two runs, on the same time grid (``physics - kinematic`` is measured).
    prefix : str
        Metric-name prefix (``carsim.roster.pair_prefix``; empty for the kinematic–MuJoCo
        pair).
    names : (str, str)
        Short names of the two runs in the descriptions.
    """
    if not np.array_equal(physics.t, kinematic.t):
        raise ValueError("agreement_metrics needs two runs on the same time grid")
    p, k = names
    de = np.abs(physics.error_norm - kinematic.error_norm)
    dist = np.hypot(physics.x - kinematic.x, physics.y - kinematic.y)
    dtheta = np.abs(physics.theta - kinematic.theta)
    return [
        Metric(f"{prefix}max_error_difference", float(de.max()), "m",
               f"max over time of | |e_{p}(t)| - |e_{k}(t)| |, tracking-error magnitudes"),
        Metric(f"{prefix}max_trajectory_distance", float(dist.max()), "m",
               f"max over time of the distance between the two cars (= |e_{p} - e_{k}|)"),
        Metric(f"{prefix}final_trajectory_distance", float(dist[-1]), "m",
               "distance between the two cars at the end"),
        Metric(f"{prefix}max_heading_difference", float(dtheta.max()), "rad",
               f"max over time of |theta_{p} - theta_{k}|"),
    ]


#: Below this speed [m/s] the car's path curvature is undefined; creep prediction is 0 there.
_MIN_SPEED = 1e-6


def contact_of(sc: Scenario) -> tuple[float, float]:
    """(mu, tau_c [s]) the physics car runs with: the scenario's if it sets them, else the
    shipped model's (``carsim.physics.config.SHIPPED``, checked against car.xml)."""
    mu0, tau0 = SHIPPED["friction"], SHIPPED["contact_timeconst"]
    mu, tau = sc.physics.friction, sc.physics.contact_timeconst
    return (float(mu) if mu is not None else mu0, float(tau) if tau is not None else tau0)


def creep_prediction(a_c: np.ndarray, tau_c: float, h: float) -> np.ndarray:
    """Sideways creep speed [m/s] of a point-contact tyre at centripetal acceleration
    ``a_c`` [m/s^2]: ``a_c (tau_c - h) / 2`` for contact time constant ``tau_c`` and physics
    step ``h`` [s].

    The soft friction constraint lets the contact slide at ``a_c tau_c / 2``, read in the
    frame at the end of each step; the car's own motion, seen in the frame at the middle of
    the step (as ``lateral_slip`` is logged), is half a step's rotation less:
    ``a_c h / 2`` (measured on the car's poses, ``tests/test_tyres_timing.py``).
    """
    return 0.5 * (tau_c - h) * a_c


def creep_metrics(physics: Trajectory, tau_c: float, h: float) -> list[Metric]:
    """The error budget: the point contacts' creep predicted (:func:`creep_prediction`,
    from the car's own turn rate) against the measured lateral slip."""
    s = physics.signals
    if "lateral_slip" not in s or len(physics.t) < 3:
        return []
    speed = s.get("speed", physics.u1)
    a_c = np.abs(speed * np.gradient(physics.theta, physics.t))
    a_c[np.abs(speed) < _MIN_SPEED] = 0.0
    pred = creep_prediction(a_c, tau_c, h)
    slip = np.abs(s["lateral_slip"])
    pred_rms = float(np.sqrt(np.mean(pred * pred)))
    slip_rms = float(np.sqrt(np.mean(slip * slip)))
    return [
        Metric("creep_pred_max", float(pred.max()), "m/s",
               "largest predicted creep a_c (tau_c - h) / 2 of the point contacts"),
        Metric("creep_pred_rms", pred_rms, "m/s", "RMS of the predicted creep"),
        Metric("car_lat_accel_max", float(a_c.max()), "m/s^2",
               "largest centripetal acceleration of the car from its own turn rate"),
        Metric("slip_ratio", slip_rms / pred_rms if pred_rms > 0 else math.nan, "-",
               "RMS measured lateral slip over RMS predicted creep (nan: no turn)"),
    ]


def physics_metrics(physics: Trajectory, scenario: Scenario | None = None) -> list[Metric]:
    """Slip and actuator tracking of the physics run (ground truth from the plant), and,
    given its scenario and point-contact tyres, the creep budget (:func:`creep_metrics`)."""
    out: list[Metric] = []
    s = physics.signals
    if "lateral_slip" in s:
        slip = s["lateral_slip"]
        out += [
            Metric("lateral_slip_rms", float(np.sqrt(np.mean(slip * slip))), "m/s",
                   "RMS sideways speed of the rear-axle midpoint (constraint (1) violated)"),
            Metric("lateral_slip_max", float(np.abs(slip).max()), "m/s",
                   "largest sideways speed of the rear-axle midpoint"),
        ]
    dpsi = physics.psi_command - physics.psi
    out += [
        Metric("steering_error_rms", float(np.sqrt(np.mean(dpsi * dpsi))), "rad",
               "RMS of commanded minus achieved steering angle"),
        Metric("steering_error_max", float(np.abs(dpsi).max()), "rad",
               "largest |commanded - achieved steering angle|"),
        Metric("steering_max_abs", float(np.abs(physics.psi).max()), "rad",
               "largest |achieved steering angle| (limit pi/3 = 1.0472)"),
    ]
    if "speed" in s:
        dv = physics.u1 - s["speed"]
        out += [
            Metric("speed_error_rms", float(np.sqrt(np.mean(dv * dv))), "m/s",
                   "RMS of commanded minus achieved rear-axle speed"),
            Metric("speed_error_max", float(np.abs(dv).max()), "m/s",
                   "largest |commanded - achieved rear-axle speed|"),
        ]
    if scenario is not None and scenario.physics.tyre == "contact":
        out += creep_metrics(physics, contact_of(scenario)[1], scenario.physics.timestep)
    return out


def sampling_metrics(sampled: Trajectory, continuous: Trajectory) -> list[Metric]:
    """The effect of sampling alone: sampled vs continuous-time ideal loop."""
    dist = np.hypot(sampled.x - continuous.x, sampled.y - continuous.y)
    return [
        Metric("sampling_max_distance", float(dist.max()), "m",
               "max distance between sampled-data and continuous-time ideal runs"),
        Metric("sampling_final_distance", float(dist[-1]), "m",
               "distance between sampled-data and continuous-time ideal runs at the end"),
    ]


@dataclass(frozen=True, slots=True)
class Check:
    """One tolerance check of ``carsim validate``."""

    scenario: str
    metric: str
    value: float
    tolerance: float
    unit: str

    @property
    def passed(self) -> bool:
        return math.isfinite(self.value) and self.value <= self.tolerance


def check_tolerances(scenario: str, metrics: dict[str, Metric],
                     tolerances: dict[str, float]) -> list[Check]:
    """Compare metrics with their upper bounds; a missing metric fails with value NaN."""
    out = []
    for name, tol in tolerances.items():
        m = metrics.get(name)
        out.append(Check(scenario, name, m.value if m else math.nan, tol,
                         m.unit if m else "?"))
    return out


def sampling_metrics_of(continuous: Trajectory, sampled: Trajectory) -> list[Metric]:
    """:func:`sampling_metrics`, with the kinematic plant's runs in their roster order."""
    return sampling_metrics(sampled, continuous)


#: What the single-track plant's limit flags are called in its metrics, by signal.
_LIMITS = {"steering_rate_limited": "steering-rate", "steering_angle_limited": "steering-angle",
           "acceleration_limited": "acceleration"}


def single_track_metrics(traj: Trajectory, scenario: Scenario | None = None) -> list[Metric]:
    """Sideslip, lateral acceleration and the limits that bound, of the single-track run.

    A limit flag of the plant is 1 for a control period in which that limit held the
    input; its metric is the time [s] over which it did (0 when it never binds).
    """
    s = traj.signals
    period = float(traj.t[1] - traj.t[0]) if len(traj.t) > 1 else 0.0
    out: list[Metric] = []
    if "sideslip" in s:
        out.append(Metric("single_track_sideslip_max", float(np.abs(s["sideslip"]).max()),
                          "rad", "largest |sideslip angle beta| at the centre of mass"))
    if "lateral_acceleration" in s:
        out.append(Metric("single_track_lateral_acceleration_max",
                          float(np.abs(s["lateral_acceleration"]).max()), "m/s^2",
                          "largest |lateral acceleration| of the centre of mass"))
    for signal, what in _LIMITS.items():
        if signal in s:
            out.append(Metric(f"single_track_{signal}_time",
                              float(np.count_nonzero(s[signal]) * period), "s",
                              f"time over which the car's {what} limit held the command"))
    if "steering_rate_excess" in s:
        out.append(Metric("single_track_steering_rate_excess_max",
                          float(np.abs(s["steering_rate_excess"]).max()), "rad/s",
                          "largest steering rate asked beyond the car's limit"))
    return out
