"""The command profile of one physics step: the actuator targets, plain Python floats.

The one source of these formulas: :meth:`carsim.physics.MujocoPlant._run` (the Python
per-step loop) calls them, and :mod:`carsim.fast.plant` compiles these very functions with
numba (``numba.njit(drive_target)`` etc.), so that the Python loop and the compiled loop
apply the same targets bit for bit (tests/test_fast_plant.py). They are checked against the
readable forms (:class:`carsim.plant.Command`'s profile, :mod:`carsim.ackermann`'s knuckle
angles and rates) in tests/test_physics.py. Plain floats and :mod:`math` only: numba
compiles nothing else, and it lowers these ``math`` calls to the libm calls CPython makes.
"""

from __future__ import annotations

import math


def drive_target(u1: float, p1: float, mu1: float, lead: float,
                 tff: float) -> tuple[float, float, float]:
    """Coefficients ``(c0, c1, c2)`` of the drive target ``c0 + tau (c1 + c2 tau)``.

    The target is ``u1(tau - lead) + tff u1'(tau - lead)`` of the command's speed profile
    ``u1 + tau (p1 + mu1 tau / 2)`` (``u1`` [m/s], ``p1`` [m/s^2], ``mu1`` [m/s^3]; ``lead``
    and ``tff`` [s] the drive calibration): still a quadratic in ``tau`` [m/s, m/s^2, m/s^3].
    """
    hj = 0.5 * mu1
    return (u1 - lead * (p1 - hj * lead) + tff * (p1 - 2.0 * hj * lead),
            p1 - 2.0 * hj * lead + tff * 2.0 * hj, hj)


def servo_targets(tau: float, d0: float, d1: float, d2: float, inv_r: float, M: float,
                  w: float, mu2: float, ff: float, pmax: float,
                  c: float) -> tuple[float, float, float]:
    """Drive, left and right knuckle servo targets at ``tau`` [s] into the period.

    ``d0, d1, d2`` from :func:`drive_target`, ``inv_r`` the inverse drive radius [1/m]; the
    steering profile ``M tanh(w + mu2 tau)`` [rad] and its rate times the servo
    feed-forward ``ff`` = kv/kp [s], clamped to ``pmax`` [rad] when the command's ``M``
    exceeds it; ``c`` the half-track ratio of the Ackermann map. Returns the differential
    rate [rad/s] and the two knuckle targets (angle plus ``ff`` times its rate) [rad].
    """
    Mmu2 = M * mu2
    Minv_mu2 = mu2 / M if M != 0.0 else 0.0
    drive = (d0 + tau * (d1 + d2 * tau)) * inv_r
    psi = M * math.tanh(w + mu2 * tau)
    rate = (Mmu2 - psi * psi * Minv_mu2) * ff  # (kv/kp) dpsi/dt
    if pmax < M and (psi > pmax or psi < -pmax):
        psi = pmax if psi > 0.0 else -pmax
        rate = 0.0
    t = math.tan(psi)
    a = 1.0 - c * t
    b = 1.0 + c * t
    s = (1.0 + t * t) * rate
    return drive, math.atan(t / a) + s / (a * a + t * t), math.atan(t / b) + s / (b * b + t * t)


def linkage_targets(tau: float, d0: float, d1: float, d2: float, inv_r: float, M: float,
                    w: float, mu2: float, ff: float, pmax: float) -> tuple[float, float]:
    """Drive and steering-column targets at ``tau`` [s] into the period (linkage variant).

    As :func:`servo_targets` without the Ackermann map; unlike it, the clamp to ``pmax`` is
    tested at every step whatever the command's ``M``.
    """
    Mmu2 = M * mu2
    Minv_mu2 = mu2 / M if M != 0.0 else 0.0
    drive = (d0 + tau * (d1 + d2 * tau)) * inv_r
    psi = M * math.tanh(w + mu2 * tau)
    rate = (Mmu2 - psi * psi * Minv_mu2) * ff
    if psi > pmax or psi < -pmax:
        psi = pmax if psi > 0.0 else -pmax
        rate = 0.0
    return drive, psi + rate


__all__ = ["drive_target", "linkage_targets", "servo_targets"]
