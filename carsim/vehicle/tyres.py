"""CommonRoad's magic-formula tyre: pure and combined slip, no turn slip, all scalings 1.

The same formulas, parameter names and sign conventions as ``vehiclemodels.utils.tire_model``
(commonroad-vehicle-models 3.0), so that a force computed here equals theirs to rounding;
tests/test_single_track.py checks it. Scalar functions on floats (``math``), cheap enough to
call per integrator stage or per physics step; every argument may be any real number.

Sign conventions (CommonRoad's):

* longitudinal slip ``kappa`` enters as ``s = 1 - R_w omega / u`` (positive when braking) and
  is negated inside :func:`longitudinal`, so that ``F_x > 0`` drives the car forward;
* slip angle ``alpha = atan(v_y / v_x) - delta`` [rad]; with ``p_ky1 < 0`` the lateral force
  opposes it.
"""

from __future__ import annotations

import math

from carsim.vehicle.params import TyreParams


def _sign(x: float) -> float:
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


def longitudinal(kappa: float, gamma: float, F_z: float, p: TyreParams) -> float:
    """Pure-slip longitudinal force ``F0_x`` [N].

    Parameters
    ----------
    kappa : float
        Longitudinal slip in CommonRoad's braking convention ``1 - R_w omega / u`` [-].
    gamma : float
        Camber angle [rad].
    F_z : float
        Normal load [N].
    p : TyreParams
    """
    kappa = -kappa
    S_hx = p.p_hx1
    S_vx = F_z * p.p_vx1
    kappa_x = kappa + S_hx
    mu_x = p.p_dx1 * (1 - p.p_dx3 * gamma ** 2)
    C_x = p.p_cx1
    D_x = mu_x * F_z
    E_x = p.p_ex1
    K_x = F_z * p.p_kx1
    B_x = K_x / (C_x * D_x)
    # S_vx inside the sine, as CommonRoad writes it (the handbook adds it outside)
    return D_x * math.sin(C_x * math.atan(B_x * kappa_x - E_x * (B_x * kappa_x
                                                                  - math.atan(B_x * kappa_x)))
                          + S_vx)


def lateral(alpha: float, gamma: float, F_z: float, p: TyreParams) -> tuple[float, float]:
    """Pure-slip lateral force ``F0_y`` [N] and the lateral friction ``mu_y`` [-].

    Parameters
    ----------
    alpha : float
        Slip angle [rad].
    gamma : float
        Camber angle [rad].
    F_z : float
        Normal load [N].
    p : TyreParams
    """
    S_hy = _sign(gamma) * (p.p_hy1 + p.p_hy3 * math.fabs(gamma))
    S_vy = _sign(gamma) * F_z * (p.p_vy1 + p.p_vy3 * math.fabs(gamma))
    alpha_y = alpha + S_hy
    mu_y = p.p_dy1 * (1 - p.p_dy3 * gamma ** 2)
    C_y = p.p_cy1
    D_y = mu_y * F_z
    E_y = p.p_ey1
    K_y = F_z * p.p_ky1
    B_y = K_y / (C_y * D_y)
    F_y = D_y * math.sin(C_y * math.atan(B_y * alpha_y - E_y * (B_y * alpha_y
                                                                - math.atan(B_y * alpha_y)))) + S_vy
    return F_y, mu_y


def longitudinal_combined(kappa: float, alpha: float, F0_x: float, p: TyreParams) -> float:
    """Longitudinal force under combined slip [N], from the pure-slip ``F0_x`` [N].

    ``kappa`` [-] and ``alpha`` [rad] as in :func:`longitudinal` and :func:`lateral`.
    """
    S_hxalpha = p.r_hx1
    alpha_s = alpha + S_hxalpha
    B_xalpha = p.r_bx1 * math.cos(math.atan(p.r_bx2 * kappa))
    C_xalpha = p.r_cx1
    E_xalpha = p.r_ex1
    D_xalpha = F0_x / (math.cos(C_xalpha * math.atan(
        B_xalpha * S_hxalpha
        - E_xalpha * (B_xalpha * S_hxalpha - math.atan(B_xalpha * S_hxalpha)))))
    return D_xalpha * math.cos(C_xalpha * math.atan(
        B_xalpha * alpha_s - E_xalpha * (B_xalpha * alpha_s - math.atan(B_xalpha * alpha_s))))


def lateral_combined(kappa: float, alpha: float, gamma: float, mu_y: float, F_z: float,
                     F0_y: float, p: TyreParams) -> float:
    """Lateral force under combined slip [N], from the pure-slip ``F0_y`` [N] and ``mu_y``.

    ``kappa`` [-], ``alpha`` and ``gamma`` [rad], ``F_z`` [N] as in :func:`lateral`.
    """
    S_hykappa = p.r_hy1
    kappa_s = kappa + S_hykappa
    B_ykappa = p.r_by1 * math.cos(math.atan(p.r_by2 * (alpha - p.r_by3)))
    C_ykappa = p.r_cy1
    E_ykappa = p.r_ey1
    D_ykappa = F0_y / (math.cos(C_ykappa * math.atan(
        B_ykappa * S_hykappa
        - E_ykappa * (B_ykappa * S_hykappa - math.atan(B_ykappa * S_hykappa)))))
    D_vykappa = mu_y * F_z * (p.r_vy1 + p.r_vy3 * gamma) * math.cos(math.atan(p.r_vy4 * alpha))
    S_vykappa = D_vykappa * math.sin(p.r_vy5 * math.atan(p.r_vy6 * kappa))
    return D_ykappa * math.cos(C_ykappa * math.atan(
        B_ykappa * kappa_s - E_ykappa * (B_ykappa * kappa_s - math.atan(B_ykappa * kappa_s)))
    ) + S_vykappa


def forces(kappa: float, alpha: float, F_z: float, p: TyreParams) -> tuple[float, float]:
    """Combined-slip forces ``(F_x, F_y)`` [N] of one tyre at zero camber, as CommonRoad's STD.

    ``kappa`` [-] in the braking convention, ``alpha`` [rad], ``F_z`` [N].
    """
    F0_x = longitudinal(kappa, 0.0, F_z, p)
    F0_y, mu_y = lateral(alpha, 0.0, F_z, p)
    return (longitudinal_combined(kappa, alpha, F0_x, p),
            lateral_combined(kappa, alpha, 0.0, mu_y, F_z, F0_y, p))
