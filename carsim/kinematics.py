"""The paper's kinematic car: model (2), its reparametrization (11), the steering map.

Everything here works on plain Python floats (hot path of the closed loop) and has no
dependency on MuJoCo.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from carsim.errors import ConfigurationError, check_finite


@dataclass(frozen=True, slots=True)
class CarParams:
    """Geometry of the ideal car.

    Attributes
    ----------
    L : float
        Wheelbase: distance from the rear-axle midpoint to the front-axle midpoint [m].
    M : float
        Steering limit, ``|psi| < M`` with ``0 < M < pi/2`` [rad].
    """

    L: float = 1.0
    M: float = math.pi / 3

    def __post_init__(self) -> None:
        check_finite("CarParams", L=self.L, M=self.M)
        if self.L <= 0.0:
            raise ConfigurationError(
                f"wheelbase L = {self.L!r} m must be positive; the paper uses L = 1.0"
            )
        if not 0.0 < self.M < math.pi / 2:
            raise ConfigurationError(
                f"steering limit M = {self.M!r} rad must lie in (0, pi/2) = (0, {math.pi / 2:.6f});"
                " the paper uses M = pi/3"
            )


@dataclass(frozen=True, slots=True)
class CarState:
    """Configuration ``q = (x, y, theta, psi)`` of model (2).

    Attributes
    ----------
    x, y : float
        Rear-axle midpoint in the world frame [m].
    theta : float
        Heading of the body axis from the world x axis [rad], not wrapped.
    psi : float
        Bicycle-equivalent steering angle relative to the body [rad].
    """

    x: float
    y: float
    theta: float
    psi: float

    def __post_init__(self) -> None:
        check_finite("CarState", x=self.x, y=self.y, theta=self.theta, psi=self.psi)


def steering_from_w(w: float, M: float) -> float:
    """Steering angle ``psi = M tanh(w)`` [rad] of the unconstrained coordinate ``w``."""
    return M * math.tanh(w)


def w_from_steering(psi: float, M: float) -> float:
    """Inverse steering map ``w = artanh(psi / M)``.

    Raises
    ------
    ConfigurationError
        If ``psi`` is not strictly inside ``(-M, M)``, where no finite ``w`` exists.
    """
    if not math.isfinite(psi):
        raise ConfigurationError(f"steering angle psi = {psi!r} is not a finite number")
    if not -M < psi < M:
        raise ConfigurationError(
            f"steering angle psi = {psi:.6g} rad is outside the open interval (-M, M) ="
            f" ({-M:.6g}, {M:.6g}); psi = M tanh(w) reaches the limit only as w -> inf."
            " Start with |psi| strictly below M."
        )
    return math.atanh(psi / M)


def eta1(w: float, params: CarParams) -> float:
    """Yaw rate per unit speed ``eta1(w) = tan(M tanh w) / L`` [1/m] of model (11)."""
    return math.tan(params.M * math.tanh(w)) / params.L


def beta(w: float, params: CarParams) -> float:
    """Derivative ``d eta1 / dw = M sec^2(M tanh w) sech^2(w) / L`` [1/m]."""
    c = math.cos(params.M * math.tanh(w))
    sech = 1.0 / math.cosh(w)
    return params.M * sech * sech / (c * c * params.L)


def model2_rhs(q: tuple[float, float, float, float], u1: float, u2: float,
               params: CarParams) -> tuple[float, float, float, float]:
    """Right-hand side of the kinematic model (2).

    Parameters
    ----------
    q : (x, y, theta, psi)
        Configuration [m, m, rad, rad].
    u1 : float
        Rear-axle speed [m/s].
    u2 : float
        Steering rate [rad/s].

    Returns
    -------
    (x_dot, y_dot, theta_dot, psi_dot)
    """
    _, _, th, psi = q
    return (math.cos(th) * u1, math.sin(th) * u1, math.tan(psi) * u1 / params.L, u2)


def model11_rhs(s: tuple[float, float, float, float], u1: float, mu2: float,
                params: CarParams) -> tuple[float, float, float, float]:
    """Right-hand side of the reparametrized model (11), state ``(x, y, theta, w)``."""
    _, _, th, w = s
    return (math.cos(th) * u1, math.sin(th) * u1, eta1(w, params) * u1, mu2)
