"""CommonRoad's magic-formula tyre: pure and combined slip, no turn slip, all scalings 1.

The same formulas, parameter names and sign conventions as ``vehiclemodels.utils.tire_model``
(commonroad-vehicle-models 3.0), so that a force computed here equals theirs to rounding;
tests/test_single_track.py checks it. Scalar functions on floats (``math``), cheap enough to
call per integrator stage or per physics step; every argument may be any real number.

One source for Python and compiled code: the ``*_c`` functions take the coefficients as a
tuple of floats (:func:`coefficients`: :class:`TyreParams`' fields in :data:`COEFFICIENTS`'
order, indexed by the constants ``P_CX1`` ... ``R_VY6``), so that :mod:`carsim.fast` compiles
these very functions with numba; the functions taking a :class:`TyreParams` call them.

:func:`forces_c`, the MuJoCo car's per-step tyre (zero camber), is the same formula with two
rearrangements that cut its libm calls from 26 to 20 and two divisions: the pure-slip
stiffness factors ``B = K / (C D)`` at zero camber, in which the load cancels, are folded
per preset (:func:`zero_camber`), and ``cos(atan(x))`` is ``1 / sqrt(1 + x^2)``
(:func:`_cos_atan`). Its forces are within :data:`FORCES_ULP` ``* eps * mu F_z`` of
CommonRoad's (tests/test_tyres_formula.py), not bit for bit; the other functions stay
CommonRoad's expression for expression, bit for bit (the single-track STD plant uses them).

Sign conventions (CommonRoad's):

* longitudinal slip ``kappa`` enters as ``s = 1 - R_w omega / u`` (positive when braking) and
  is negated inside :func:`longitudinal`, so that ``F_x > 0`` drives the car forward;
* slip angle ``alpha = atan(v_y / v_x) - delta`` [rad]; with ``p_ky1 < 0`` the lateral force
  opposes it.
"""

from __future__ import annotations

import math
from dataclasses import fields

from carsim.vehicle.params import TyreParams

#: The coefficients' order in a :data:`Coefficients` tuple (all of :class:`TyreParams`).
COEFFICIENTS = ('p_cx1', 'p_dx1', 'p_dx3', 'p_ex1', 'p_kx1', 'p_hx1', 'p_vx1', 'r_bx1', 'r_bx2',
                'r_cx1', 'r_ex1', 'r_hx1', 'p_cy1', 'p_dy1', 'p_dy3', 'p_ey1', 'p_ky1', 'p_hy1',
                'p_hy3', 'p_vy1', 'p_vy3', 'r_by1', 'r_by2', 'r_by3', 'r_cy1', 'r_ey1', 'r_hy1',
                'r_vy1', 'r_vy3', 'r_vy4', 'r_vy5', 'r_vy6')
if tuple(f.name for f in fields(TyreParams)) != COEFFICIENTS:  # pragma: no cover
    raise ImportError("carsim.vehicle.tyres.COEFFICIENTS does not list TyreParams' fields in"
                      " order; update it and the index constants with the dataclass")
(P_CX1, P_DX1, P_DX3, P_EX1, P_KX1, P_HX1, P_VX1, R_BX1, R_BX2, R_CX1, R_EX1, R_HX1, P_CY1,
 P_DY1, P_DY3, P_EY1, P_KY1, P_HY1, P_HY3, P_VY1, P_VY3, R_BY1, R_BY2, R_BY3, R_CY1, R_EY1,
 R_HY1, R_VY1, R_VY3, R_VY4, R_VY5, R_VY6) = range(len(COEFFICIENTS))

#: :class:`TyreParams` as a tuple of floats in :data:`COEFFICIENTS`' order.
Coefficients = tuple[float, ...]

#: Indices of the per-preset constants :func:`zero_camber` appends to a coefficient tuple:
#: the pure-slip stiffness factors ``B_x = p_kx1 / (p_cx1 p_dx1)``, ``B_y = p_ky1 / (p_cy1
#: p_dy1)`` at zero camber (CommonRoad's ``K / (C D)``, the load cancelled).
B_X0, B_Y0 = len(COEFFICIENTS), len(COEFFICIENTS) + 1
#: :func:`forces_c` differs from the composition of CommonRoad's four functions by at most
#: this many units of ``eps * mu * F_z`` (the folded ``B`` and ``1 / sqrt(1 + x^2)`` round
#: differently; the largest found, over 5 presets, |slips| up to 1.5 and loads to 8 kN, is
#: 3.5; about two thirds of the forces are bit-equal).
FORCES_ULP = 8.0

#: Coefficient tuples of recent parameter objects, by identity (a tuple is built per object).
_CACHE: dict[int, tuple[TyreParams, Coefficients, Coefficients]] = {}
_CACHE_SIZE = 64


def _cached(p: TyreParams) -> tuple[TyreParams, Coefficients, Coefficients]:
    hit = _CACHE.get(id(p))
    if hit is not None and hit[0] is p:
        return hit
    c = tuple(float(getattr(p, name)) for name in COEFFICIENTS)
    if len(_CACHE) >= _CACHE_SIZE:
        _CACHE.clear()
    entry = _CACHE[id(p)] = (p, c, zero_camber(c))
    return entry


def coefficients(p: TyreParams) -> Coefficients:
    """``p``'s fields as floats in :data:`COEFFICIENTS`' order."""
    return _cached(p)[1]


def forces_constants(p: TyreParams) -> Coefficients:
    """:func:`zero_camber` of ``p``'s :func:`coefficients`: :func:`forces_c`' argument."""
    return _cached(p)[2]


def zero_camber(c: Coefficients) -> Coefficients:
    """``c`` followed by the zero-camber constants at :data:`B_X0` and :data:`B_Y0` (the
    argument of :func:`forces_c`): computed once per preset, handed to both loops."""
    if len(c) != len(COEFFICIENTS):
        raise ValueError(f"zero_camber takes the {len(COEFFICIENTS)} coefficients of"
                         f" coefficients(p), got {len(c)} values")
    return (*c, c[P_KX1] / (c[P_CX1] * c[P_DX1]), c[P_KY1] / (c[P_CY1] * c[P_DY1]))


def _sign(x: float) -> float:
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


def _shape(x: float, E: float) -> float:
    """``atan(x - E (x - atan(x)))``, the magic formula's inner term at ``x = B * slip``."""
    return math.atan(x - E * (x - math.atan(x)))


def _cos_atan(x: float) -> float:
    """``cos(atan(x))`` as ``1 / sqrt(1 + x^2)``: two libm calls fewer, and within 2 ulp of
    the exact value where ``cos(atan(x))`` itself is off by up to about ``|x|`` ulp (the
    rounding of ``atan`` near ``pi / 2``; 18 ulp apart at ``|x| <= 20``, the range of the
    formula's ``r_bx2 kappa`` etc.); ``1 / |x|`` where ``x^2`` would overflow."""
    return 1.0 / math.sqrt(1.0 + x * x) if abs(x) < 1e150 else 1.0 / abs(x)


def longitudinal_c(kappa: float, gamma: float, F_z: float, c: Coefficients) -> float:
    """Pure-slip longitudinal force ``F0_x`` [N].

    Parameters
    ----------
    kappa : float
        Longitudinal slip in CommonRoad's braking convention ``1 - R_w omega / u`` [-].
    gamma : float
        Camber angle [rad].
    F_z : float
        Normal load [N].
    c : Coefficients
        :func:`coefficients` of the tyre.
    """
    kappa = -kappa
    S_hx = c[P_HX1]
    S_vx = F_z * c[P_VX1]
    kappa_x = kappa + S_hx
    mu_x = c[P_DX1] * (1 - c[P_DX3] * gamma ** 2)
    C_x = c[P_CX1]
    D_x = mu_x * F_z
    E_x = c[P_EX1]
    K_x = F_z * c[P_KX1]
    B_x = K_x / (C_x * D_x)
    # S_vx inside the sine, as CommonRoad writes it (the handbook adds it outside)
    return D_x * math.sin(C_x * _shape(B_x * kappa_x, E_x) + S_vx)


def lateral_c(alpha: float, gamma: float, F_z: float, c: Coefficients) -> tuple[float, float]:
    """Pure-slip lateral force ``F0_y`` [N] and the lateral friction ``mu_y`` [-].

    Parameters
    ----------
    alpha : float
        Slip angle [rad].
    gamma : float
        Camber angle [rad].
    F_z : float
        Normal load [N].
    c : Coefficients
        :func:`coefficients` of the tyre.
    """
    S_hy = _sign(gamma) * (c[P_HY1] + c[P_HY3] * math.fabs(gamma))
    S_vy = _sign(gamma) * F_z * (c[P_VY1] + c[P_VY3] * math.fabs(gamma))
    alpha_y = alpha + S_hy
    mu_y = c[P_DY1] * (1 - c[P_DY3] * gamma ** 2)
    C_y = c[P_CY1]
    D_y = mu_y * F_z
    E_y = c[P_EY1]
    K_y = F_z * c[P_KY1]
    B_y = K_y / (C_y * D_y)
    F_y = D_y * math.sin(C_y * _shape(B_y * alpha_y, E_y)) + S_vy
    return F_y, mu_y


def longitudinal_combined_c(kappa: float, alpha: float, F0_x: float, c: Coefficients) -> float:
    """Longitudinal force under combined slip [N], from the pure-slip ``F0_x`` [N].

    ``kappa`` [-] and ``alpha`` [rad] as in :func:`longitudinal` and :func:`lateral`.
    """
    S_hxalpha = c[R_HX1]
    alpha_s = alpha + S_hxalpha
    B_xalpha = c[R_BX1] * math.cos(math.atan(c[R_BX2] * kappa))
    C_xalpha = c[R_CX1]
    E_xalpha = c[R_EX1]
    D_xalpha = F0_x / math.cos(C_xalpha * _shape(B_xalpha * S_hxalpha, E_xalpha))
    return D_xalpha * math.cos(C_xalpha * _shape(B_xalpha * alpha_s, E_xalpha))


def lateral_combined_c(kappa: float, alpha: float, gamma: float, mu_y: float, F_z: float,
                     F0_y: float, c: Coefficients) -> float:
    """Lateral force under combined slip [N], from the pure-slip ``F0_y`` [N] and ``mu_y``.

    ``kappa`` [-], ``alpha`` and ``gamma`` [rad], ``F_z`` [N] as in :func:`lateral`.
    """
    S_hykappa = c[R_HY1]
    kappa_s = kappa + S_hykappa
    B_ykappa = c[R_BY1] * math.cos(math.atan(c[R_BY2] * (alpha - c[R_BY3])))
    C_ykappa = c[R_CY1]
    E_ykappa = c[R_EY1]
    D_ykappa = F0_y / math.cos(C_ykappa * _shape(B_ykappa * S_hykappa, E_ykappa))
    D_vykappa = mu_y * F_z * (c[R_VY1] + c[R_VY3] * gamma) * math.cos(math.atan(c[R_VY4] * alpha))
    S_vykappa = D_vykappa * math.sin(c[R_VY5] * math.atan(c[R_VY6] * kappa))
    return D_ykappa * math.cos(C_ykappa * _shape(B_ykappa * kappa_s, E_ykappa)) + S_vykappa


def forces_c(kappa: float, alpha: float, F_z: float, z: Coefficients) -> tuple[float, float]:
    """Combined-slip forces ``(F_x, F_y)`` [N] of one tyre at zero camber, as CommonRoad's STD
    (within :data:`FORCES_ULP`; see the module's docstring).

    ``kappa`` [-] in the braking convention, ``alpha`` [rad], ``F_z`` [N]; ``z`` the
    :func:`zero_camber` constants of the tyre. At ``F_z = 0`` the forces are zero (CommonRoad's
    ``0 / 0`` gives NaN there).
    """
    c = z
    # pure slip: longitudinal_c and lateral_c at gamma = 0 (mu = p_d1 exactly there)
    D_x = c[P_DX1] * F_z
    F0_x = D_x * math.sin(c[P_CX1] * _shape(c[B_X0] * (-kappa + c[P_HX1]), c[P_EX1])
                          + F_z * c[P_VX1])
    mu_y = c[P_DY1]
    D_y = mu_y * F_z
    F0_y = D_y * math.sin(c[P_CY1] * _shape(c[B_Y0] * alpha, c[P_EY1]))
    # longitudinal_combined_c
    S_h, C, E = c[R_HX1], c[R_CX1], c[R_EX1]
    B = c[R_BX1] * _cos_atan(c[R_BX2] * kappa)
    F_x = F0_x / math.cos(C * _shape(B * S_h, E)) * math.cos(C * _shape(B * (alpha + S_h), E))
    # lateral_combined_c at gamma = 0
    S_h, C, E = c[R_HY1], c[R_CY1], c[R_EY1]
    B = c[R_BY1] * _cos_atan(c[R_BY2] * (alpha - c[R_BY3]))
    D_v = mu_y * F_z * c[R_VY1] * _cos_atan(c[R_VY4] * alpha)
    F_y = (F0_y / math.cos(C * _shape(B * S_h, E)) * math.cos(C * _shape(B * (kappa + S_h), E))
           + D_v * math.sin(c[R_VY5] * math.atan(c[R_VY6] * kappa)))
    return F_x, F_y


def longitudinal(kappa: float, gamma: float, F_z: float, p: TyreParams) -> float:
    """:func:`longitudinal_c` of ``p`` [N]."""
    return longitudinal_c(kappa, gamma, F_z, coefficients(p))


def lateral(alpha: float, gamma: float, F_z: float, p: TyreParams) -> tuple[float, float]:
    """:func:`lateral_c` of ``p``: ``F0_y`` [N] and ``mu_y`` [-]."""
    return lateral_c(alpha, gamma, F_z, coefficients(p))


def longitudinal_combined(kappa: float, alpha: float, F0_x: float, p: TyreParams) -> float:
    """:func:`longitudinal_combined_c` of ``p`` [N]."""
    return longitudinal_combined_c(kappa, alpha, F0_x, coefficients(p))


def lateral_combined(kappa: float, alpha: float, gamma: float, mu_y: float, F_z: float,
                     F0_y: float, p: TyreParams) -> float:
    """:func:`lateral_combined_c` of ``p`` [N]."""
    return lateral_combined_c(kappa, alpha, gamma, mu_y, F_z, F0_y, coefficients(p))


def forces(kappa: float, alpha: float, F_z: float, p: TyreParams) -> tuple[float, float]:
    """:func:`forces_c` of ``p``: ``(F_x, F_y)`` [N]."""
    return forces_c(kappa, alpha, F_z, forces_constants(p))
