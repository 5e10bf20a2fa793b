"""Kinematic LQR on the tracking-error model of the unicycle about the reference.

Errors in the frame of the reference at time t (Y. Kanayama, Y. Kimura, F. Miyazaki and
T. Noguchi, "A stable tracking control method for an autonomous mobile robot", ICRA 1990):

    e_x = cos(th_r) (x - x_r) + sin(th_r) (y - y_r)        (along the reference)
    e_y = -sin(th_r) (x - x_r) + cos(th_r) (y - y_r)       (to its left)
    e_th = theta - th_r

linearised about the reference's speed ``v_r`` and yaw rate ``w_r`` with inputs
``(v - v_r, w - w_r)`` (F. Kuehne, W. F. Lages and J. M. Gomes da Silva Jr., "Model
predictive control of a mobile robot using linearization", Proc. Mechatronics and
Robotics, 2004, eq. (6)):

    d/dt [e_x, e_y, e_th] = [[0, w_r, 0], [-w_r, 0, v_r], [0, 0, 0]] e + [[1, 0], [0, 0], [0, 1]] du

discretised with a zero-order hold over the control period (``scipy.linalg.expm``), the
infinite-horizon discrete LQR gain from ``scipy.linalg.solve_discrete_are``; the car's
yaw rate ``w = v tan(psi) / L`` gives the steering ``psi = atan(L w / v)``. The gain is
scheduled on ``(v_r, w_r)``, rounded to :data:`SCHEDULE_STEP` (a table, not a DARE per
call; the steps are parameters, scaled with the car like the speeds and rates they round).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from carsim.controllers.base import Drive, ScenarioView
from carsim.controllers.path import ref_heading, ref_yaw_rate, wrap
from carsim.errors import ConfigurationError, check_finite
from carsim.plant import Measurement

#: Default rounding of the scheduling variables v_r [m/s] and w_r [rad/s]: one DARE solve
#: per 0.01 of either (about 180 on the lane change, one on the circle), not one per call.
SCHEDULE_STEP = 1e-2
#: Speed below which the steering holds the reference's (``atan(L w / v)`` is singular) [m/s].
MIN_SPEED = 1e-3


def discrete_error_model(v_r: float, w_r: float, period: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A_d, B_d)``: the error model's zero-order-hold discretisation, shapes (3, 3), (3, 2)."""
    from scipy.linalg import expm  # only here: scipy dominates carsim's import time

    a = np.array([[0.0, w_r, 0.0], [-w_r, 0.0, v_r], [0.0, 0.0, 0.0]])
    b = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
    big = np.zeros((5, 5))
    big[:3, :3], big[:3, 3:] = a, b
    e = expm(big * period)
    return e[:3, :3], e[:3, 3:]


def lqr_gain(v_r: float, w_r: float, period: float, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The discrete LQR gain K, shape (2, 3): ``du = -K e`` minimises sum e'Qe + du'R du."""
    from scipy.linalg import solve_discrete_are

    a, b = discrete_error_model(v_r, w_r, period)
    p = solve_discrete_are(a, b, q, r)
    return np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)  # type: ignore[no-any-return]


@dataclass
class KinematicLQR:
    """LQR on the linearised kinematic error model, gain-scheduled on the reference.

    Parameters
    ----------
    q_along, q_lateral, q_heading : float
        State weights on e_x [1/m^2], e_y [1/m^2], e_th [1/rad^2], >= 0.
    r_speed, r_yaw_rate : float
        Input weights on the speed [s^2/m^2] and yaw-rate [s^2/rad^2] corrections, > 0.
    speed_step, yaw_rate_step : float
        Rounding of the scheduling variables ``v_r`` [m/s] and ``w_r`` [rad/s], > 0.
    """

    #: Each parameter's dimension ``(a, b)``: m^a s^b (:meth:`ControllerSpec.scaled`).
    SCALING: ClassVar[dict[str, tuple[int, int]]] = {
        "q_along": (-2, 0), "q_lateral": (-2, 0), "r_speed": (-2, 2), "r_yaw_rate": (0, 2),
        "speed_step": (1, -1), "yaw_rate_step": (0, -1)}

    q_along: float = 1.0
    q_lateral: float = 1.0
    q_heading: float = 1.0
    r_speed: float = 1.0
    r_yaw_rate: float = 1.0
    speed_step: float = SCHEDULE_STEP
    yaw_rate_step: float = SCHEDULE_STEP
    _scenario: ScenarioView | None = field(init=False, default=None, repr=False)
    _gains: dict[tuple[int, int], np.ndarray] = field(init=False, default_factory=dict,
                                                      repr=False)
    _log: dict[str, float] = field(init=False, default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        check_finite("lqr", q_along=self.q_along, q_lateral=self.q_lateral,
                     q_heading=self.q_heading, r_speed=self.r_speed, r_yaw_rate=self.r_yaw_rate,
                     speed_step=self.speed_step, yaw_rate_step=self.yaw_rate_step)
        if min(self.q_along, self.q_lateral, self.q_heading) < 0 or min(
                self.r_speed, self.r_yaw_rate) <= 0:
            raise ConfigurationError("lqr: the q weights must be >= 0 and the r weights > 0")
        if min(self.speed_step, self.yaw_rate_step) <= 0:
            raise ConfigurationError("lqr: speed_step and yaw_rate_step must be > 0")

    def reset(self, scenario: ScenarioView, first: Measurement) -> None:
        """Keep the scenario; the gain table starts empty."""
        self._scenario = scenario
        self._gains = {}

    def gain(self, v_r: float, w_r: float) -> np.ndarray:
        """The scheduled gain at ``(v_r, w_r)``, shape (2, 3)."""
        assert self._scenario is not None, "reset first"
        dv, dw = self.speed_step, self.yaw_rate_step
        key = (round(v_r / dv), round(w_r / dw))
        k = self._gains.get(key)
        if k is None:
            q = np.diag([self.q_along, self.q_lateral, self.q_heading])
            r = np.diag([self.r_speed, self.r_yaw_rate])
            k = self._gains[key] = lqr_gain(key[0] * dv, key[1] * dw,
                                            self._scenario.control_period, q, r)
        return k

    def update(self, m: Measurement) -> Drive:
        """Speed and steering from ``(v_r, w_r) - K e``."""
        assert self._scenario is not None, "reset first"
        sc = self._scenario
        ref = sc.reference.sample(m.t)
        th_r = ref_heading(ref)
        v_r, w_r = math.hypot(ref.vx, ref.vy), ref_yaw_rate(ref)
        c, s = math.cos(th_r), math.sin(th_r)
        dx, dy = m.x - ref.x, m.y - ref.y
        e = (c * dx + s * dy, -s * dx + c * dy, wrap(m.theta - th_r))
        k = self.gain(v_r, w_r)
        dv = -(k[0, 0] * e[0] + k[0, 1] * e[1] + k[0, 2] * e[2])
        dw = -(k[1, 0] * e[0] + k[1, 1] * e[1] + k[1, 2] * e[2])
        speed, yaw_rate = v_r + float(dv), w_r + float(dw)
        L = sc.params.L
        steering = (math.atan(L * yaw_rate / speed) if abs(speed) > MIN_SPEED
                    else math.atan(L * w_r / max(v_r, MIN_SPEED)))
        self._log = {"e_along": e[0], "e_lateral": e[1], "e_heading": e[2]}
        return Drive(speed, steering)

    def signals(self) -> dict[str, float]:
        """Errors in the reference frame: along [m], lateral [m], heading [rad]."""
        return self._log
