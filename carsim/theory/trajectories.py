"""Prop. 3 along trajectories: a high-accuracy integrator of the extended system returning a
callable trajectory, and central finite-difference time derivatives along it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from carsim.errors import ConfigurationError, SimulationError
from carsim.flatness import extended_rhs, third_derivatives, z_coordinates
from carsim.kinematics import CarParams
from carsim.theory.fields import I_P1, I_TH, I_U1, I_W, FloatArray

#: Relative tolerance of the reference integration of the extended system: far below the
#: finite-difference errors it is compared with (about 1e-7).
RTOL_IVP = 1e-11
#: Absolute tolerance of the reference integration of the extended system.
ATOL_IVP = 1e-12


# --------------------------------------------------------------------------------------------
# Prop. 3 along trajectories: reference integration and time derivatives
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ExtendedTrajectory:
    """Dense solution of the extended system under given inputs ``mu1(t), mu2(t)``.

    Call it with a time (or an array of times) to get the state ``(x, y, theta, w, u1, p1)``:
    shape (6,) for a scalar time, (6, n) for n times.

    Attributes
    ----------
    t0, t1 : float
        Time interval covered [s].
    mu1, mu2 : callable float -> float
        The inputs [m/s^3, 1/s].
    params : CarParams
    sol : scipy OdeSolution
        The dense output.
    """

    t0: float
    t1: float
    mu1: Callable[[float], float]
    mu2: Callable[[float], float]
    params: CarParams
    sol: Callable[[float | FloatArray], FloatArray]

    def __call__(self, t: float | FloatArray) -> FloatArray:
        t_arr = np.asarray(t, dtype=float)
        if np.any(t_arr < self.t0) or np.any(t_arr > self.t1):
            raise ConfigurationError(
                f"time {t!r} outside the integrated interval [{self.t0}, {self.t1}] s"
            )
        return np.asarray(self.sol(t_arr))


def simulate_extended(s0: FloatArray, mu1: Callable[[float], float],
                      mu2: Callable[[float], float], t_span: tuple[float, float],
                      params: CarParams, rtol: float = RTOL_IVP,
                      atol: float = ATOL_IVP) -> ExtendedTrajectory:
    """Integrate :func:`carsim.flatness.extended_rhs` with ``solve_ivp`` (DOP853, dense output).

    Parameters
    ----------
    s0 : array_like, shape (6,)
        Initial extended state ``(x, y, theta, w, u1, p1)`` [m, m, rad, 1, m/s, m/s^2].
    mu1, mu2 : callable float -> float
        Smooth inputs: jerk of the drive [m/s^3] and rate of ``w`` [1/s].
    t_span : (float, float)
        Start and end time [s].
    params : CarParams
    rtol, atol : float
        Integrator tolerances (default 1e-11, 1e-12).

    Returns
    -------
    ExtendedTrajectory

    Raises
    ------
    SimulationError
        If the integrator fails.
    """
    s0 = np.asarray(s0, dtype=float)
    if s0.shape != (6,):
        raise ConfigurationError(f"extended state must have shape (6,), got {s0.shape}")

    def rhs(t: float, s: FloatArray) -> list[float]:
        return list(extended_rhs(tuple(s), mu1(t), mu2(t), params))

    res = solve_ivp(rhs, t_span, s0, method="DOP853", rtol=rtol, atol=atol, dense_output=True)
    if not res.success:
        raise SimulationError(float(res.t[-1]), f"solve_ivp failed: {res.message}")
    return ExtendedTrajectory(float(t_span[0]), float(t_span[1]), mu1, mu2, params, res.sol)


def central_diff(fun: Callable[[float], FloatArray | float], t: float, h: float,
                 order: int = 1) -> FloatArray:
    """Central finite-difference time derivative of ``fun`` at ``t``.

    Parameters
    ----------
    fun : callable float -> float or ndarray
    t : float
        Time [s].
    h : float
        Step [s]. Truncation ``O(h^2)``; round-off ``O(eps_fun / h^order)``, where
        ``eps_fun`` is the accuracy of ``fun`` (the integrator tolerance along a trajectory).
    order : {1, 2}
        First derivative ``(f(t+h) - f(t-h)) / 2h`` or second
        ``(f(t+h) - 2 f(t) + f(t-h)) / h^2``.

    Returns
    -------
    ndarray (or 0-d array for scalar ``fun``)
    """
    fp = np.asarray(fun(t + h), dtype=float)
    fm = np.asarray(fun(t - h), dtype=float)
    if order == 1:
        return (fp - fm) / (2.0 * h)
    if order == 2:
        return (fp - 2.0 * np.asarray(fun(t), dtype=float) + fm) / (h * h)
    raise ConfigurationError(f"central_diff supports order 1 or 2, got {order!r}")


def flatness_fd_residuals(traj: ExtendedTrajectory, times: FloatArray, h_pos: float = 1e-4,
                          h_pos2: float = 2e-3, h_acc: float = 1e-4) -> dict[str, FloatArray]:
    """Analytic Prop. 3 formulas minus finite differences along a trajectory.

    Compares, at each time in ``times`` (each at least ``max(h)`` inside the interval):

    * ``z2, z5`` (:func:`carsim.flatness.z_coordinates`) with the first central difference of
      ``x(t), y(t)`` (step ``h_pos``), keys ``"z2"``, ``"z5"`` [m/s];
    * ``z3, z6`` with the second central difference of ``x(t), y(t)`` (step ``h_pos2``; a
      larger step because round-off grows as ``eps / h^2``), keys ``"z3"``, ``"z6"``
      [m/s^2], and with the first difference of ``z2(s(t)), z5(s(t))`` (step ``h_acc``),
      keys ``"z3_from_z2"``, ``"z6_from_z5"``;
    * the third derivatives (19) (:func:`carsim.flatness.third_derivatives`, with the actual
      inputs ``mu(t)``) with the first central difference of ``z3(s(t)), z6(s(t))`` (step
      ``h_acc``), keys ``"x3"``, ``"y3"`` [m/s^3].

    Parameters
    ----------
    traj : ExtendedTrajectory
    times : array_like, shape (n,)
        Sample times [s].
    h_pos, h_pos2, h_acc : float
        FD steps [s].

    Returns
    -------
    dict[str, ndarray shape (n,)]
        Signed residuals ``analytic - finite difference``.
    """
    p = traj.params

    def z(t: float) -> FloatArray:
        _, _, th, w, u1, p1 = traj(t)
        return np.array(z_coordinates(th, w, u1, p1, p))

    def pos(t: float) -> FloatArray:
        return traj(t)[:2]

    keys = ("z2", "z5", "z3", "z6", "z3_from_z2", "z6_from_z5", "x3", "y3")
    out: dict[str, list[float]] = {k: [] for k in keys}
    for t in np.asarray(times, dtype=float):
        s = traj(t)
        zt = z(t)  # (z2, z3, z5, z6)
        d1 = central_diff(pos, t, h_pos, 1)
        d2 = central_diff(pos, t, h_pos2, 2)
        dz = central_diff(z, t, h_acc, 1)
        x3, y3 = third_derivatives(s[I_TH], s[I_W], s[I_U1], s[I_P1], traj.mu1(t), traj.mu2(t), p)
        out["z2"].append(zt[0] - d1[0])
        out["z5"].append(zt[2] - d1[1])
        out["z3"].append(zt[1] - d2[0])
        out["z6"].append(zt[3] - d2[1])
        out["z3_from_z2"].append(zt[1] - dz[0])
        out["z6_from_z5"].append(zt[3] - dz[2])
        out["x3"].append(x3 - dz[1])
        out["y3"].append(y3 - dz[3])
    return {k: np.asarray(v) for k, v in out.items()}
