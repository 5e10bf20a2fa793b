"""Typed time series of one closed-loop run, and its CSV form."""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from carsim.atomic import atomic_path
from carsim.events import PolicyEvent

#: Decimals of the time column in CSV files (1 ns: far below any control period).
TIME_DIGITS = 9

#: Unit of every CSV column (SI), by name: the logged state and commands, then the plant
#: signals (the MuJoCo plant's diagnostics; the kinematic plant logs only ``speed``).
COLUMN_UNITS: dict[str, str] = {
    "t": "s", "x": "m", "y": "m", "theta": "rad", "psi": "rad",
    "u1": "m/s", "p1": "m/s^2", "w": "-", "psi_cmd": "rad", "u2": "rad/s",
    "mu1": "m/s^3", "mu2": "1/s", "x_ref": "m", "y_ref": "m", "vx_ref": "m/s", "vy_ref": "m/s",
    "e_x": "m", "e_y": "m", "e_norm": "m",
    "x_meas": "m", "y_meas": "m", "theta_meas": "rad", "psi_meas": "rad",
    "speed": "m/s", "lateral_slip": "m/s", "front_slip": "m/s", "yaw_rate": "rad/s",
    "speed_cmd": "m/s", "wheel_speed": "m/s", "drive_slip": "m/s", "drive_torque": "N m",
    "steer_error": "rad", "tilt": "rad", "min_wheel_load": "N",
}


@dataclass(frozen=True)
class Trajectory:
    """One run of the closed loop, logged at the control instants.

    Attributes
    ----------
    label : str
        Which plant and form: a run label of :data:`carsim.roster.ROSTER`.
    t : ndarray, shape (N,)
        Times [s].
    state : ndarray, shape (N, 4)
        True ``(x, y, theta, psi)`` [m, m, rad, rad]; theta unwrapped.
    measured : ndarray, shape (N, 4)
        What the controller received (equal to ``state`` for the ideal plant).
    compensator : ndarray, shape (N, 3)
        Controller state ``(u1, p1, w)`` at ``t`` [m/s, m/s^2, -].
    inputs : ndarray, shape (N, 2)
        ``(mu1, mu2)`` applied from ``t`` on [m/s^3, 1/s].
    reference : ndarray, shape (N, 4, 2)
        Reference position, velocity, acceleration, jerk × (x, y).
    M : float
        Steering limit [rad], to express ``u2 = M sech^2(w) mu2``.
    control_period : float or None
        Control period [s]; None for the continuous-time law.
    signals : dict[str, ndarray of shape (N,)]
        Plant diagnostics (ground truth), e.g. ``lateral_slip`` [m/s].
    events : tuple of PolicyEvent
        Singularity-policy events during the run.
    qpos : ndarray, shape (N, nq), optional
        The physics model's generalized positions at each instant (for rendering); None
        for the ideal plant.
    """

    label: str
    t: np.ndarray
    state: np.ndarray
    measured: np.ndarray
    compensator: np.ndarray
    inputs: np.ndarray
    reference: np.ndarray
    M: float
    control_period: float | None
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    events: tuple[PolicyEvent, ...] = ()
    qpos: np.ndarray | None = None

    @property
    def x(self) -> np.ndarray:
        return self.state[:, 0]

    @property
    def y(self) -> np.ndarray:
        return self.state[:, 1]

    @property
    def theta(self) -> np.ndarray:
        return self.state[:, 2]

    @property
    def psi(self) -> np.ndarray:
        return self.state[:, 3]

    @property
    def u1(self) -> np.ndarray:
        """Commanded drive speed (compensator state) [m/s], shape (N,)."""
        return self.compensator[:, 0]

    @property
    def u2(self) -> np.ndarray:
        """Commanded steering rate ``M sech^2(w) mu2`` [rad/s], shape (N,)."""
        sech = 1.0 / np.cosh(self.compensator[:, 2])
        return self.M * sech * sech * self.inputs[:, 1]

    @property
    def psi_command(self) -> np.ndarray:
        """Commanded steering ``M tanh(w)`` [rad], shape (N,)."""
        return self.M * np.tanh(self.compensator[:, 2])

    @property
    def error(self) -> np.ndarray:
        """True tracking error ``(x - x_d, y - y_d)`` [m], shape (N, 2)."""
        return self.state[:, :2] - self.reference[:, 0, :]

    @property
    def error_norm(self) -> np.ndarray:
        """Distance to the reference point [m], shape (N,)."""
        return np.hypot(self.error[:, 0], self.error[:, 1])

    def columns(self) -> dict[str, np.ndarray]:
        """Every logged signal as named columns (CSV order)."""
        cols = {
            "t": self.t, "x": self.x, "y": self.y, "theta": self.theta, "psi": self.psi,
            "u1": self.u1, "p1": self.compensator[:, 1], "w": self.compensator[:, 2],
            "psi_cmd": self.psi_command, "u2": self.u2,
            "mu1": self.inputs[:, 0], "mu2": self.inputs[:, 1],
            "x_ref": self.reference[:, 0, 0], "y_ref": self.reference[:, 0, 1],
            "vx_ref": self.reference[:, 1, 0], "vy_ref": self.reference[:, 1, 1],
            "e_x": self.error[:, 0], "e_y": self.error[:, 1], "e_norm": self.error_norm,
            "x_meas": self.measured[:, 0], "y_meas": self.measured[:, 1],
            "theta_meas": self.measured[:, 2], "psi_meas": self.measured[:, 3],
        }
        cols.update(self.signals)
        return cols

    def write_csv(self, path: str | os.PathLike[str]) -> Path:
        """Write :meth:`columns` to ``path`` atomically (temporary file, then rename).

        Every value is written in its shortest exact form (``repr``), so it reads back bit
        for bit, except the time column: the grid ``k * T`` carries float noise
        (``99.99000000000001``), so times are written rounded to :data:`TIME_DIGITS`
        decimals (1 ns), which gives the intended instants (``99.99``).
        """
        path = Path(path)
        cols = self.columns()
        names = list(cols)
        data = np.column_stack([np.asarray(cols[n], dtype=float) for n in names])
        data[:, names.index("t")] = np.round(data[:, names.index("t")], TIME_DIGITS)
        with atomic_path(path) as tmp, tmp.open("w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(names)
            writer.writerows([repr(v) for v in row] for row in data.tolist())
        return path
