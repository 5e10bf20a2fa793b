"""The arithmetic of the tracking law (26)-(27), in plain floats: its one source.

:class:`carsim.controller.DFLController` (the Python controller) calls these functions and
:mod:`carsim.fast.kernels` compiles these very functions with numba for the compiled
controller (:mod:`carsim.fast.control`), so that both evaluate the same operations in the
same order (tests/test_fast_kernels.py: compiled == interpreted bit for bit, and equal to
the readable forms of :mod:`carsim.kinematics` and :mod:`carsim.flatness`).

They take the values the law needs several times -- ``c = cos theta``, ``s = sin theta``,
``tw = tanh w``, ``e = eta1(w)`` -- so that each is evaluated once. Plain floats and
:mod:`math` only: numba compiles nothing else.
"""

from __future__ import annotations

import math


def eta1_t(tw: float, L: float, M: float) -> float:
    """``eta1 = tan(M tanh w) / L`` [1/m] from ``tw = tanh w`` (:func:`carsim.kinematics.eta1`)."""
    return math.tan(M * tw) / L


def beta_t(w: float, tw: float, L: float, M: float) -> float:
    """``beta = M sech^2(w) / (cos^2(M tanh w) L)`` [1/m] from ``w`` and ``tw = tanh w``."""
    c = math.cos(M * tw)
    sech = 1.0 / math.cosh(w)
    return M * sech * sech / (c * c * L)


def z_coordinates_cs(c: float, s: float, e: float, u1: float,
                     p1: float) -> tuple[float, float, float, float]:
    """``(x', x'', y', y'')`` of coordinates (20) (:func:`carsim.flatness.z_coordinates`)."""
    u1sq = u1 * u1
    return (c * u1, -s * e * u1sq + c * p1, s * u1, c * e * u1sq + s * p1)


def drift_terms_cs(c: float, s: float, e: float, u1: float, p1: float) -> tuple[float, float]:
    """``a(x)`` of eq. (23) [m/s^3] (:func:`carsim.flatness.drift_terms`)."""
    e2u3 = e * e * u1 * u1 * u1
    cross = 3.0 * e * u1 * p1
    return (-c * e2u3 - s * cross, -s * e2u3 + c * cross)


def demanded_terms(xd1: float, xd2: float, yd1: float, yd2: float, a1: float, a2: float,
                   x: float, y: float, rx: float, ry: float, vx: float, vy: float, ax: float,
                   ay: float, jx: float, jy: float, kx2: float, kx1: float, kx0: float,
                   ky2: float, ky1: float, ky0: float) -> tuple[float, float]:
    """``v - a(x)`` of eqs. (23), (26) [m/s^3]: the jerk demanded beyond the drift.

    ``xd1, xd2, yd1, yd2`` from :func:`z_coordinates_cs`, ``a1, a2`` from
    :func:`drift_terms_cs`, ``x, y`` [m] the pose, ``(rx, ry), (vx, vy), (ax, ay),
    (jx, jy)`` the reference's position and first three derivatives, ``k*`` the gains of
    the x and y error dynamics. (Each function here calls none of the others: numba
    compiles them one by one.)
    """
    v1 = jx - kx2 * (xd2 - ax) - kx1 * (xd1 - vx) - kx0 * (x - rx)
    v2 = jy - ky2 * (yd2 - ay) - ky1 * (yd1 - vy) - ky0 * (y - ry)
    return v1 - a1, v2 - a2


def tracking_inputs_cs(c: float, s: float, bw: float, u1: float, b1: float,
                       b2: float) -> tuple[float, float]:
    """``mu = rho^-1 (b1, b2)`` of eq. (27), ``bw = beta(w)``; ``rho`` of eq. (24)."""
    bu2 = bw * u1 * u1
    r11, r12, r21, r22 = c, -s * bu2, s, c * bu2
    det = r11 * r22 - r12 * r21
    return (r22 * b1 - r12 * b2) / det, (r11 * b2 - r21 * b1) / det


def coast_inputs_cs(c: float, s: float, b1: float, b2: float) -> tuple[float, float]:
    """Coasting inputs: steering frozen, jerk = demanded jerk projected on the heading."""
    return c * b1 + s * b2, 0.0


__all__ = ["beta_t", "coast_inputs_cs", "demanded_terms", "drift_terms_cs", "eta1_t",
           "tracking_inputs_cs", "z_coordinates_cs"]
