"""Ackermann steering geometry: bicycle-equivalent angle <-> the two front knuckle angles.

A car with wheelbase ``L`` and front track ``W`` turning about an instantaneous centre on the
rear-axle line, at signed distance ``R = L / tan(psi)`` to the left of the rear-axle midpoint,
rolls without scrub when each front wheel's axis passes through that centre:

    tan(delta_left)  = L / (R - W/2) = tan(psi) / (1 - c tan(psi))
    tan(delta_right) = L / (R + W/2) = tan(psi) / (1 + c tan(psi)),      c = W / (2 L)

``psi`` is the paper's steering angle (front-axle midpoint); ``delta > 0`` turns left. The
maps are strictly increasing bijections for ``|psi| < atan(1 / c)``, so a knuckle's joint
range is the image of the bicycle range, and the bicycle angle is recovered exactly from
either knuckle (:func:`bicycle_from_left`, :func:`bicycle_from_right`).

All functions take and return plain floats (hot path) unless stated otherwise.
"""

from __future__ import annotations

import math

import numpy as np

from carsim.errors import ConfigurationError


def half_track_ratio(L: float, track: float) -> float:
    """``c = W / (2 L)`` [-] of the Ackermann formulas; validates the geometry."""
    if not (L > 0.0 and track > 0.0 and math.isfinite(L) and math.isfinite(track)):
        raise ConfigurationError(
            f"Ackermann geometry needs a positive finite wheelbase and track, got L = {L!r} m,"
            f" W = {track!r} m"
        )
    return 0.5 * track / L


def knuckle_angles(psi: float, L: float, track: float) -> tuple[float, float]:
    """Exact Ackermann knuckle angles of the bicycle steering angle ``psi``.

    Parameters
    ----------
    psi : float
        Bicycle-equivalent steering angle [rad], ``|psi| < atan(2 L / W)``.
    L, track : float
        Wheelbase and front track [m].

    Returns
    -------
    (delta_left, delta_right) : tuple of float
        Knuckle angles about the vertical, positive to the left [rad].
    """
    c = half_track_ratio(L, track)
    t = math.tan(psi)
    if abs(c * t) >= 1.0:
        raise ConfigurationError(
            f"psi = {psi:.6g} rad puts the turning centre inside the front track"
            f" (|tan psi| >= 2L/W = {1.0 / c:.6g}); no Ackermann angle exists"
        )
    return math.atan(t / (1.0 - c * t)), math.atan(t / (1.0 + c * t))


def knuckle_rates(psi: float, psi_rate: float, L: float,
                  track: float) -> tuple[float, float]:
    """Time derivatives of :func:`knuckle_angles` [rad/s] for a steering rate [rad/s].

    ``d delta / d psi = sec^2(psi) / ((1 -+ c tan psi)^2 + tan^2 psi)``.
    """
    c = half_track_ratio(L, track)
    t = math.tan(psi)
    s = (1.0 + t * t) * psi_rate
    dl, dr = 1.0 - c * t, 1.0 + c * t
    return s / (dl * dl + t * t), s / (dr * dr + t * t)


def bicycle_from_left(delta_left: float, L: float, track: float) -> float:
    """Bicycle angle [rad] whose Ackermann left-knuckle angle is ``delta_left`` [rad]."""
    c = half_track_ratio(L, track)
    td = math.tan(delta_left)
    return math.atan(td / (1.0 + c * td))


def bicycle_from_right(delta_right: float, L: float, track: float) -> float:
    """Bicycle angle [rad] whose Ackermann right-knuckle angle is ``delta_right`` [rad]."""
    c = half_track_ratio(L, track)
    td = math.tan(delta_right)
    return math.atan(td / (1.0 - c * td))


def bicycle_from_knuckles(delta_left: float, delta_right: float, L: float,
                          track: float) -> float:
    """Bicycle angle [rad] of a measured knuckle pair: mean of the two exact inverses.

    With exact Ackermann both inverses agree; the mean halves independent sensor noise and
    is the effective (equal-cornering-stiffness) steering angle of a slightly toed pair.
    """
    return bicycle_angle(delta_left, delta_right, half_track_ratio(L, track))


def bicycle_angle(delta_left: float, delta_right: float, c: float) -> float:
    """:func:`bicycle_from_knuckles` for a precomputed ``c = half_track_ratio(L, W)`` [-].

    The per-period form (the MuJoCo plant's measurement, ground truth and diagnostics): no
    validation, same floating-point operations as :func:`bicycle_from_left` and
    :func:`bicycle_from_right`.
    """
    tl, tr = math.tan(delta_left), math.tan(delta_right)
    return 0.5 * (math.atan(tl / (1.0 + c * tl)) + math.atan(tr / (1.0 - c * tr)))


def wheel_ground_speeds(speed: float, psi: float, L: float,
                        track: float) -> tuple[float, float, float, float]:
    """Speed of each wheel centre along its own rolling direction, rigid no-slip motion [m/s].

    Parameters
    ----------
    speed : float
        Rear-axle midpoint speed ``u1`` [m/s].
    psi : float
        Bicycle steering angle [rad]; yaw rate ``speed tan(psi) / L``.
    L, track : float
        Wheelbase and track (front and rear equal) [m].

    Returns
    -------
    (rear_left, rear_right, front_left, front_right) : tuple of float
        Signed speeds [m/s]; divide by a rolling radius to get the wheel spin rates.
    """
    h = 0.5 * track
    r = speed * math.tan(psi) / L  # yaw rate [rad/s]
    rl, rr = speed - r * h, speed + r * h
    dl, dr = knuckle_angles(psi, L, track)
    # Front wheel centre velocity in the body frame: (speed -+ r h, r L); project on heading.
    fl = (speed - r * h) * math.cos(dl) + r * L * math.sin(dl)
    fr = (speed + r * h) * math.cos(dr) + r * L * math.sin(dr)
    return rl, rr, fl, fr


def fit_linkage_polycoef(M: float, L: float, track: float,
                         samples: int = 4001) -> tuple[np.ndarray, float]:
    """Quartic ``delta_left = sum a_k psi^k`` for a MuJoCo joint equality (linkage variant).

    The fit fixes ``a0 = 0, a1 = 1, a2 = c`` (exact to second order about straight ahead,
    where the paper's circle runs) and places ``a3, a4`` by a minimax (Lawson) iteration over
    ``|psi| <= M``. The right knuckle uses the mirror image ``delta_right(psi) =
    -delta_left(-psi)``, i.e. coefficients ``(0, a1, -a2, a3, -a4)``.

    Returns
    -------
    coef : ndarray, shape (5,)
        ``(a0, a1, a2, a3, a4)`` of the left knuckle [rad^(1-k)].
    worst : float
        Largest ``|poly(psi) - delta_left(psi)|`` over the range [rad].
    """
    c = half_track_ratio(L, track)
    psi = np.linspace(-M, M, samples)
    t = np.tan(psi)
    target = np.arctan(t / (1.0 - c * t)) - psi - c * psi**2
    basis = np.column_stack([psi**3, psi**4])
    weight = np.ones_like(psi)
    coef34: np.ndarray = np.zeros(2)
    for _ in range(200):
        sw = np.sqrt(weight)
        coef34 = np.linalg.lstsq(basis * sw[:, None], target * sw, rcond=None)[0]
        resid = np.abs(basis @ coef34 - target)
        weight = weight * resid + 1e-300
        weight /= weight.sum()
    coef = np.array([0.0, 1.0, c, coef34[0], coef34[1]])
    worst = float(np.max(np.abs(basis @ coef34 - target)))
    return coef, worst


def polycoef_mirror(coef: np.ndarray) -> np.ndarray:
    """Coefficients of ``-p(-psi)``: the right knuckle's of a left-knuckle polynomial."""
    return np.array([-coef[0], coef[1], -coef[2], coef[3], -coef[4]])
