"""Right-hand sides of CommonRoad's single-track models ST and STD, with their input limits.

States at the centre of mass, in CommonRoad's order:

* ST, shape (7,): ``x, y`` [m], steering angle ``delta`` [rad], speed ``v`` [m/s] (signed,
  along the velocity at the CoM), yaw ``psi`` [rad], yaw rate ``psi_dot`` [rad/s], sideslip
  ``beta`` [rad] (velocity direction minus heading);
* STD, shape (9,): the same, then the front and rear wheel spin ``omega_f, omega_r`` [rad/s].

Inputs, shape (2,): steering rate [rad/s] and longitudinal acceleration [m/s^2], both passed
through :func:`steering_constraints` and :func:`acceleration_constraints` inside the RHS, as
CommonRoad does.

Two modes:

``"commonroad"``
    CommonRoad's equations exactly (commonroad-vehicle-models 3.0: ``vehicle_dynamics_st``,
    ``vehicle_dynamics_std``), operation for operation; tests/test_single_track.py checks
    the agreement.
``"carsim"`` (default)
    The same equations wherever CommonRoad's are meant for (forward motion above the
    low-speed band: identical to the last bit), and on purpose different in four places:

    1. *Low speed.* CommonRoad's ST switches from the dynamic to the kinematic equations
       at ``|v| = 0.1`` m/s, a jump of the RHS that an adaptive integrator must resolve and
       that the paper's creeping runs cross again and again. Here the two are blended with
       a C1 smoothstep weight of ``|v|`` over :data:`ST_BLEND` (centred on CommonRoad's
       switch): purely kinematic below 0.05 m/s, purely dynamic above 0.15 m/s. STD keeps
       CommonRoad's tanh blend (:func:`std_weight`), on ``|v|``, brought to exactly 0 at
       ``v = 0`` by a smoothstep below ``v_min = 0.1`` m/s (identical above), so that the
       tyre forces, which turn round with the direction of travel, have no weight there.
    2. *Reversing.* CommonRoad's dynamic equations assume ``v > 0``: for ``v < 0`` their ST
       yaw damping changes sign (the car is unstable backing up), their STD clamps the
       wheel speeds and spins to >= 0, and their engine power limit acts only forwards.
       Here a tyre rolling backwards is the same tyre turned half a turn about the vertical,
       rolling forwards: its slip angle and longitudinal slip are CommonRoad's expressions
       in that frame and its forces turn back with it (ST: ``1/v -> 1/|v|`` in the yaw and
       sideslip damping and a sign on the steering and sideslip terms; STD: slips from
       ``-u``, ``-omega``, forces negated). The wheels may spin backwards, the engine's
       power limit and the engine/brake torque split follow the direction of travel.
    3. *Kinematic sideslip rate.* CommonRoad's kinematic branch writes
       ``d beta/dt = l_r delta_dot / (L cos^2 delta (1 + (tan^2 delta l_r / L)^2))``: the
       square of ``tan`` is squared again, so the state ``beta`` drifts from the kinematic
       ``atan(l_r tan(delta) / L)`` as soon as the steering moves. Here the exact derivative
       (``tan delta l_r / L`` squared once).
    4. *Kinematic yaw acceleration* uses the kinematic sideslip, not the state's, so that the
       states ``psi_dot`` and ``beta`` stay on the kinematic car's values while the model is
       kinematic and hand over consistent values to the dynamic equations.

Forward above the low-speed bands both modes give the same numbers to the last bit: ST at
``v >= 0.15`` m/s; STD where CommonRoad's tanh weight is 1 in floating point
(``v > v_s + 19.1 v_b``, about 1.16 m/s) with wheel speeds ``>= 0.1`` m/s and spins ``>= 0``.
Below that CommonRoad's STD still mixes in its kinematic terms, and there differences 3 and 4
show.

Known limitation of the ST model itself (both modes): its tyre slip angles and forces are
linearised in the steering angle and sideslip (``alpha_f = delta - beta - l_f psi_dot / v``,
no ``cos delta`` on the front force), so at low speed its yaw rate is ``v delta / L``, not the
kinematic ``v cos(beta_ks) tan(delta) / L`` (on the paper car 1.8 % less at 0.3 rad, 14 % at
0.86 rad). STD uses the exact geometry and reduces to the kinematic car.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

from carsim.errors import ConfigurationError
from carsim.vehicle import tyres
from carsim.vehicle.params import VehicleParams

Mode = Literal["carsim", "commonroad"]
MODES: tuple[Mode, ...] = ("carsim", "commonroad")

#: Gravity [m/s^2], CommonRoad's value.
G = 9.81
#: CommonRoad's ST switch to the kinematic model [m/s].
ST_SWITCH = 0.1
#: carsim's ST blend band on |v| [m/s]: kinematic below, dynamic above, smoothstep between.
ST_BLEND = (0.05, 0.15)
#: CommonRoad's STD blend: centre v_s and width v_b of the tanh weight, and v_min below which
#: slip angles are zero and slips are taken against v_min [m/s].
STD_V_S, STD_V_B, STD_V_MIN = 0.2, 0.05, 0.1
#: CommonRoad's STD kinematic wheel-spin relaxation time [s].
STD_WHEEL_RELAX = 0.02

ST_STATES = ("x", "y", "delta", "v", "psi", "psi_dot", "beta")
STD_STATES = (*ST_STATES, "omega_f", "omega_r")


def check_mode(mode: str) -> Mode:
    """Return ``mode`` if it is a known mode, else raise :class:`ConfigurationError`."""
    if mode not in MODES:
        raise ConfigurationError(f"single-track mode {mode!r} unknown; use one of {MODES}")
    return mode  # type: ignore[return-value]


def steering_constraints(delta: float, delta_rate: float, p: VehicleParams) -> float:
    """CommonRoad's steering limits: the admissible steering rate [rad/s].

    Zero when ``delta`` [rad] sits at a limit and the rate pushes beyond it, else
    ``delta_rate`` [rad/s] clipped to ``[delta_rate_min, delta_rate_max]``.
    """
    if (delta <= p.delta_min and delta_rate <= 0) or (delta >= p.delta_max and delta_rate >= 0):
        return 0.0
    if delta_rate <= p.delta_rate_min:
        return p.delta_rate_min
    if delta_rate >= p.delta_rate_max:
        return p.delta_rate_max
    return delta_rate


def acceleration_constraints(v: float, a: float, p: VehicleParams,
                             mode: Mode = "carsim") -> float:
    """CommonRoad's acceleration limits: the admissible longitudinal acceleration [m/s^2].

    Zero beyond the speed limits; ``|a| <= a_max``; above ``v_switch`` the engine's power
    bounds the acceleration in the direction of travel by ``a_max v_switch / |v|``
    (CommonRoad: only ``a > 0``, at ``v > v_switch``; carsim also backing up).
    """
    speed = abs(v) if mode == "carsim" else v
    pos_limit = p.a_max * p.v_switch / speed if speed > p.v_switch else p.a_max
    if (v <= p.v_min and a <= 0) or (v >= p.v_max and a >= 0):
        return 0.0
    if mode == "carsim" and v < 0:
        return -pos_limit if a <= -pos_limit else (p.a_max if a >= p.a_max else a)
    if a <= -p.a_max:
        return -p.a_max
    if a >= pos_limit:
        return pos_limit
    return a


def kinematic_sideslip(delta: float, p: VehicleParams) -> float:
    """Sideslip at the CoM of the kinematic car, ``atan(l_r tan(delta) / L)`` [rad]."""
    return math.atan(math.tan(delta) * p.l_r / (p.l_f + p.l_r))


def smoothstep(s: float) -> float:
    """C1 ramp: 0 for ``s <= 0``, 1 for ``s >= 1``, ``3 s^2 - 2 s^3`` between."""
    if s <= 0.0:
        return 0.0
    if s >= 1.0:
        return 1.0
    return s * s * (3.0 - 2.0 * s)


def _kinematic(x: Sequence[float], u0: float, u1: float, p: VehicleParams,
               mode: Mode) -> tuple[list[float], float, float]:
    """KS at the CoM, and the kinematic ``d psi_dot/dt``, ``d beta/dt`` (CommonRoad's or exact)."""
    lwb = p.l_f + p.l_r
    delta, v = x[2], x[3]
    beta_ks = math.atan(math.tan(delta) * p.l_r / lwb)
    f = [v * math.cos(beta_ks + x[4]), v * math.sin(beta_ks + x[4]), u0, u1,
         v * math.cos(beta_ks) * math.tan(delta) / lwb]
    if mode == "commonroad":
        d_beta = (p.l_r * u0) / (lwb * math.cos(delta) ** 2
                                 * (1 + (math.tan(delta) ** 2 * p.l_r / lwb) ** 2))
        beta = x[6]
    else:
        d_beta = (p.l_r * u0) / (lwb * math.cos(delta) ** 2
                                 * (1 + (math.tan(delta) * p.l_r / lwb) ** 2))
        beta = beta_ks
    dd_psi = 1 / lwb * (u1 * math.cos(beta) * math.tan(delta)
                        - v * math.sin(beta) * d_beta * math.tan(delta)
                        + v * math.cos(beta) * u0 / math.cos(delta) ** 2)
    return f, dd_psi, d_beta


def _st_dynamic(x: Sequence[float], u0: float, u1: float, p: VehicleParams,
                mode: Mode) -> list[float]:
    """CommonRoad's linear-tyre ST equations (carsim: valid backing up too)."""
    mu, C_Sf, C_Sr = p.mu, p.C_Sf, p.C_Sr
    lf, lr, h, m, Iz = p.l_f, p.l_r, p.h_cg, p.m, p.I_z
    g = G
    v = x[3]
    if mode == "carsim":
        va, vv, sgn = abs(v), v * abs(v), (1.0 if v >= 0 else -1.0)
    else:
        va, vv, sgn = v, v ** 2, 1.0
    return [
        v * math.cos(x[6] + x[4]),
        v * math.sin(x[6] + x[4]),
        u0,
        u1,
        x[5],
        -mu * m / (va * Iz * (lr + lf)) * (
            lf ** 2 * C_Sf * (g * lr - u1 * h) + lr ** 2 * C_Sr * (g * lf + u1 * h)) * x[5]
        + sgn * (mu * m / (Iz * (lr + lf)) * (lr * C_Sr * (g * lf + u1 * h)
                                             - lf * C_Sf * (g * lr - u1 * h)) * x[6])
        + sgn * (mu * m / (Iz * (lr + lf)) * lf * C_Sf * (g * lr - u1 * h) * x[2]),
        (mu / (vv * (lr + lf)) * (C_Sr * (g * lf + u1 * h) * lr - C_Sf * (g * lr - u1 * h) * lf)
         - 1) * x[5]
        - mu / (va * (lr + lf)) * (C_Sr * (g * lf + u1 * h) + C_Sf * (g * lr - u1 * h)) * x[6]
        + mu / (va * (lr + lf)) * (C_Sf * (g * lr - u1 * h)) * x[2],
    ]


def st_weight(v: float, mode: Mode = "carsim") -> float:
    """Weight of the dynamic ST equations at speed ``v`` [m/s]: 0 kinematic, 1 dynamic."""
    if mode == "commonroad":
        return 0.0 if abs(v) < ST_SWITCH else 1.0
    lo, hi = ST_BLEND
    return smoothstep((abs(v) - lo) / (hi - lo))


def st_rhs(x: Sequence[float], u: Sequence[float], p: VehicleParams,
           mode: Mode = "carsim") -> list[float]:
    """ST: linear tyres, load transfer from the longitudinal acceleration.

    Parameters
    ----------
    x : sequence of float, shape (7,)
        ``x, y, delta, v, psi, psi_dot, beta`` (see the module docstring).
    u : sequence of float, shape (2,)
        Steering rate [rad/s], longitudinal acceleration [m/s^2] (limited here).
    p : VehicleParams
    mode : {"carsim", "commonroad"}

    Returns
    -------
    list of float, shape (7,)
        Time derivative of ``x``.
    """
    u0 = steering_constraints(x[2], u[0], p)
    u1 = acceleration_constraints(x[3], u[1], p, mode)
    w = st_weight(x[3], mode)
    if w == 1.0:
        return _st_dynamic(x, u0, u1, p, mode)
    f, dd_psi, d_beta = _kinematic(x, u0, u1, p, mode)
    f.append(dd_psi)
    f.append(d_beta)
    if w == 0.0:
        return f
    dyn = _st_dynamic(x, u0, u1, p, mode)
    return [w * a + (1.0 - w) * b for a, b in zip(dyn, f, strict=True)]


def std_weight(v: float, mode: Mode = "carsim") -> float:
    """Weight of the dynamic STD equations at speed ``v`` [m/s]: CommonRoad's
    ``(tanh((v - v_s) / v_b) + 1) / 2``; carsim's on ``|v|`` and brought to exactly 0 at
    ``v = 0`` by a smoothstep over ``|v| < v_min`` (identical above ``v_min``)."""
    if mode == "commonroad":
        return 0.5 * (math.tanh((v - STD_V_S) / STD_V_B) + 1)
    speed = abs(v)
    return 0.5 * (math.tanh((speed - STD_V_S) / STD_V_B) + 1) * smoothstep(speed / STD_V_MIN)


def std_rhs(x: Sequence[float], u: Sequence[float], p: VehicleParams,
            mode: Mode = "carsim") -> list[float]:
    """STD: magic-formula tyres with combined slip, front and rear wheel spin.

    Parameters
    ----------
    x : sequence of float, shape (9,)
        ST's states, then ``omega_f, omega_r`` [rad/s]. Not modified (CommonRoad's function
        clamps the wheel spins of its argument in place).
    u : sequence of float, shape (2,)
        Steering rate [rad/s], longitudinal acceleration [m/s^2] (limited here).
    p : VehicleParams
    mode : {"carsim", "commonroad"}

    Returns
    -------
    list of float, shape (9,)
        Time derivative of ``x``.
    """
    g = G
    lf, lr, m, Iz = p.l_f, p.l_r, p.m, p.I_z
    v_min = STD_V_MIN
    u0 = steering_constraints(x[2], u[0], p)
    u1 = acceleration_constraints(x[3], u[1], p, mode)
    delta, v, r, beta = x[2], x[3], x[5], x[6]
    omega_f, omega_r = x[7], x[8]
    carsim = mode == "carsim"
    speed = abs(v) if carsim else v
    # carsim backing up: each tyre is the same tyre turned half a turn about the vertical,
    # rolling forwards; its slips are CommonRoad's in that frame, its forces turn back
    d = 1.0 if (v >= 0 or not carsim) else -1.0

    if speed > v_min:
        alpha_f = math.atan((v * math.sin(beta) + r * lf) / (v * math.cos(beta))) - delta
        alpha_r = math.atan((v * math.sin(beta) - r * lr) / (v * math.cos(beta)))
    else:
        alpha_f = alpha_r = 0.0

    F_zf = m * (-u1 * p.h_cg + g * lr) / (lr + lf)
    F_zr = m * (u1 * p.h_cg + g * lf) / (lr + lf)

    u_wf = (v * math.cos(beta) * math.cos(delta)
            + (v * math.sin(beta) + lf * r) * math.sin(delta))
    u_wr = v * math.cos(beta)
    s_f = 1 - p.R_w * (d * omega_f) / max(max(0, d * u_wf), v_min)
    s_r = 1 - p.R_w * (d * omega_r) / max(max(0, d * u_wr), v_min)
    if not carsim:
        u_wf, u_wr = max(0, u_wf), max(0, u_wr)

    tp = p.tyre
    F0_xf = tyres.longitudinal(s_f, 0, F_zf, tp)
    F0_xr = tyres.longitudinal(s_r, 0, F_zr, tp)
    F0_yf, mu_yf = tyres.lateral(alpha_f, 0, F_zf, tp)
    F0_yr, mu_yr = tyres.lateral(alpha_r, 0, F_zr, tp)
    F_xf = d * tyres.longitudinal_combined(s_f, alpha_f, F0_xf, tp)
    F_xr = d * tyres.longitudinal_combined(s_r, alpha_r, F0_xr, tp)
    F_yf = d * tyres.lateral_combined(s_f, alpha_f, 0, mu_yf, F_zf, F0_yf, tp)
    F_yr = d * tyres.lateral_combined(s_r, alpha_r, 0, mu_yr, F_zr, F0_yr, tp)

    if d * u1 > 0:  # engine in the direction of travel, else brake
        T_B, T_E = 0.0, m * p.R_w * u1
    else:
        T_B, T_E = m * p.R_w * u1, 0.0

    d_v = 1 / m * (-F_yf * math.sin(delta - beta) + F_yr * math.sin(beta)
                   + F_xr * math.cos(beta) + F_xf * math.cos(delta - beta))
    dd_psi = 1 / Iz * (F_yf * math.cos(delta) * lf - F_yr * lr + F_xf * math.sin(delta) * lf)
    if speed > v_min:
        d_beta = -r + 1 / (m * v) * (F_yf * math.cos(delta - beta) + F_yr * math.cos(beta)
                                     - F_xr * math.sin(beta) + F_xf * math.sin(delta - beta))
    else:
        d_beta = 0.0

    d_omega_f = 1 / p.I_y_w * (-p.R_w * F_xf + p.T_sb * T_B + p.T_se * T_E)
    d_omega_r = 1 / p.I_y_w * (-p.R_w * F_xr + (1 - p.T_sb) * T_B + (1 - p.T_se) * T_E)
    if not carsim:  # negative wheel spin forbidden
        if omega_f < 0:
            d_omega_f = 0
        if omega_r < 0:
            d_omega_r = 0
        omega_f, omega_r = max(0, omega_f), max(0, omega_r)

    f_ks, dd_psi_ks, d_beta_ks = _kinematic(x, u0, u1, p, mode)
    d_omega_f_ks = (1 / STD_WHEEL_RELAX) * (u_wf / p.R_w - omega_f)
    d_omega_r_ks = (1 / STD_WHEEL_RELAX) * (u_wr / p.R_w - omega_r)

    w_std = std_weight(v, mode)
    w_ks = 1 - w_std
    return [
        v * math.cos(beta + x[4]),
        v * math.sin(beta + x[4]),
        u0,
        w_std * d_v + w_ks * f_ks[3],
        w_std * r + w_ks * f_ks[4],
        w_std * dd_psi + w_ks * dd_psi_ks,
        w_std * d_beta + w_ks * d_beta_ks,
        w_std * d_omega_f + w_ks * d_omega_f_ks,
        w_std * d_omega_r + w_ks * d_omega_r_ks,
    ]


def lateral_acceleration(x: Sequence[float], f: Sequence[float]) -> float:
    """Acceleration of the CoM normal to its velocity, ``v (psi_dot + beta_dot)`` [m/s^2].

    ``x`` a state and ``f`` its derivative (ST or STD); positive to the left.
    """
    return x[3] * (f[4] + f[6])
