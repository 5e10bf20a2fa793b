"""Prop. 3 of the paper: the extended system, its linearizing coordinates and terms.

Extended state ``(x, y, theta, w, u1, p1)``: model (11) with the dynamic compensator (17)
``u1' = p1, p1' = mu1``. Inputs ``(mu1, mu2)``. All functions take and return plain floats.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

from carsim.kinematics import CarParams, beta, eta1


def z_coordinates(theta: float, w: float, u1: float, p1: float,
                  params: CarParams) -> tuple[float, float, float, float]:
    """Velocities and accelerations of the flat outputs, coordinates (20).

    Returns
    -------
    (x_dot, x_ddot, y_dot, y_ddot) : tuple of float
        ``z2, z3, z5, z6`` [m/s, m/s^2, m/s, m/s^2]; ``z1 = x`` and ``z4 = y`` are the
        position itself.
    """
    c, s = math.cos(theta), math.sin(theta)
    e = eta1(w, params)
    u1sq = u1 * u1
    return (c * u1, -s * e * u1sq + c * p1, s * u1, c * e * u1sq + s * p1)


def drift_terms(theta: float, w: float, u1: float, p1: float,
                params: CarParams) -> tuple[float, float]:
    """Input-free part ``a(x)`` of the third derivatives, eq. (23) [m/s^3]."""
    c, s = math.cos(theta), math.sin(theta)
    e = eta1(w, params)
    e2u3 = e * e * u1 * u1 * u1
    cross = 3.0 * e * u1 * p1
    return (-c * e2u3 - s * cross, -s * e2u3 + c * cross)


def decoupling_matrix(theta: float, w: float, u1: float,
                      params: CarParams) -> tuple[float, float, float, float]:
    """Decoupling matrix ``rho(x)`` of eq. (24), row-major ``(r11, r12, r21, r22)``.

    ``det rho = beta(w) u1^2``: singular at ``u1 = 0`` and as ``|w| -> inf``.
    """
    c, s = math.cos(theta), math.sin(theta)
    bu2 = beta(w, params) * u1 * u1
    return (c, -s * bu2, s, c * bu2)


def third_derivatives(theta: float, w: float, u1: float, p1: float, mu1: float, mu2: float,
                      params: CarParams) -> tuple[float, float]:
    """Third time derivatives of the flat outputs, eq. (19) [m/s^3]."""
    a1, a2 = drift_terms(theta, w, u1, p1, params)
    r11, r12, r21, r22 = decoupling_matrix(theta, w, u1, params)
    return (a1 + r11 * mu1 + r12 * mu2, a2 + r21 * mu1 + r22 * mu2)


def extended_rhs(s: Sequence[float] | np.ndarray, mu1: float, mu2: float,
                 params: CarParams) -> tuple[float, float, float, float, float, float]:
    """Right-hand side of the extended system, state ``(x, y, theta, w, u1, p1)``."""
    _, _, th, w, u1, p1 = s
    return (math.cos(th) * u1, math.sin(th) * u1, eta1(w, params) * u1, mu2, p1, mu1)
