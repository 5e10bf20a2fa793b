"""Parameters of the single-track vehicle models: the car and its magic-formula tyre.

Names follow CommonRoad's vehicle models (Althoff and Würsching, "CommonRoad: Vehicle
Models", 2020, and the ``commonroad-vehicle-models`` package): the tyre coefficients keep
their names exactly (``p_cx1`` ...); the car's values are renamed for readability and each
docstring names CommonRoad's field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from carsim.errors import ConfigurationError, check_finite


@dataclass(frozen=True, slots=True)
class TyreParams:
    """Coefficients of CommonRoad's magic-formula tyre (ADAMS handbook subset, no turn slip).

    Every coefficient is dimensionless unless stated; CommonRoad's ``parameters_tire.yaml``
    describes each. Longitudinal: ``p_cx1`` shape, ``p_dx1`` friction, ``p_dx3`` friction's
    camber variation [1/rad^2], ``p_ex1`` curvature, ``p_kx1`` slip stiffness per load,
    ``p_hx1`` horizontal shift, ``p_vx1`` vertical shift per load; combined-slip reduction of
    Fx: ``r_bx1``, ``r_bx2``, ``r_cx1``, ``r_ex1``, ``r_hx1`` [rad]. Lateral: ``p_cy1``
    shape, ``p_dy1`` friction, ``p_dy3`` [1/rad^2], ``p_ey1`` curvature, ``p_ky1`` cornering
    stiffness per load [1/rad] (negative in CommonRoad's sign convention), ``p_hy1`` [rad],
    ``p_hy3`` horizontal shift and its camber variation, ``p_vy1``, ``p_vy3`` vertical shift
    per load and its camber variation; combined-slip reduction of Fy: ``r_by1``, ``r_by2``,
    ``r_by3`` [rad], ``r_cy1``, ``r_ey1``, ``r_hy1``, and the slip-induced side force
    ``r_vy1``, ``r_vy3``, ``r_vy4``, ``r_vy5``, ``r_vy6``.
    """

    p_cx1: float
    p_dx1: float
    p_dx3: float
    p_ex1: float
    p_kx1: float
    p_hx1: float
    p_vx1: float
    r_bx1: float
    r_bx2: float
    r_cx1: float
    r_ex1: float
    r_hx1: float
    p_cy1: float
    p_dy1: float
    p_dy3: float
    p_ey1: float
    p_ky1: float
    p_hy1: float
    p_hy3: float
    p_vy1: float
    p_vy3: float
    r_by1: float
    r_by2: float
    r_by3: float
    r_cy1: float
    r_ey1: float
    r_hy1: float
    r_vy1: float
    r_vy3: float
    r_vy4: float
    r_vy5: float
    r_vy6: float

    def __post_init__(self) -> None:
        check_finite("TyreParams", **{f.name: getattr(self, f.name) for f in fields(self)})
        for name in ("p_cx1", "p_dx1", "p_kx1", "p_cy1", "p_dy1"):
            if not getattr(self, name) > 0.0:
                raise ConfigurationError(
                    f"TyreParams: {name} = {getattr(self, name)!r} must be positive"
                    " (shape, friction and slip stiffness of the magic formula)")
        if not self.p_ky1 < 0.0:
            raise ConfigurationError(
                f"TyreParams: p_ky1 = {self.p_ky1!r} must be negative (CommonRoad's sign"
                " convention: lateral force opposes the slip angle), e.g. -21.92")


@dataclass(frozen=True, slots=True)
class VehicleParams:
    """Everything CommonRoad's single-track models ST and STD need, in SI units.

    Attributes
    ----------
    name : str
        Preset name or a label [-].
    m : float
        Total mass [kg] (CommonRoad ``m``).
    I_z : float
        Yaw moment of inertia about the centre of mass [kg m^2] (``I_z``).
    l_f, l_r : float
        Centre of mass to front / rear axle [m] (``a``, ``b``); wheelbase ``L = l_f + l_r``.
    h_cg : float
        Height of the centre of mass used for the load transfer [m]. CommonRoad's ST and STD
        use the sprung mass's ``h_s`` (not ``h_cg``), so the CommonRoad presets carry ``h_s``.
    mu : float
        Friction coefficient of the linear-tyre ST model [-] (CommonRoad: ``tire.p_dy1``).
    C_Sf, C_Sr : float
        Cornering stiffness coefficients of the ST model, front / rear, per unit load and unit
        friction [1/rad] (CommonRoad: ``-tire.p_ky1 / tire.p_dy1`` for both).
    delta_min, delta_max : float
        Steering angle limits [rad] (``steering.min``, ``steering.max``).
    delta_rate_min, delta_rate_max : float
        Steering rate limits [rad/s] (``steering.v_min``, ``steering.v_max``); infinite for
        an ideal actuator.
    v_switch : float
        Speed above which the engine's power limits the acceleration [m/s]
        (``longitudinal.v_switch``).
    a_max : float
        Largest absolute longitudinal acceleration [m/s^2] (``longitudinal.a_max``).
    v_min, v_max : float
        Speed limits [m/s] (``longitudinal.v_min``, ``longitudinal.v_max``); ``v_min < 0``
        allows reversing.
    R_w : float
        Effective wheel radius [m] (``R_w``).
    I_y_w : float
        Wheel spin inertia of one axle of the bicycle [kg m^2] (``I_y_w``).
    T_sb, T_se : float
        Front share of the brake / engine torque, in [0, 1] (``T_sb``, ``T_se``).
    tyre : TyreParams
        Magic-formula coefficients of the STD model (one set for both axles, as CommonRoad).
    track : float
        Track width [m] (CommonRoad ``T_f``); not used by the single-track models, kept for
        the four-wheeled MuJoCo car.
    source : str
        Where the values come from [-].
    """

    name: str
    m: float
    I_z: float
    l_f: float
    l_r: float
    h_cg: float
    mu: float
    C_Sf: float
    C_Sr: float
    delta_min: float
    delta_max: float
    delta_rate_min: float
    delta_rate_max: float
    v_switch: float
    a_max: float
    v_min: float
    v_max: float
    R_w: float
    I_y_w: float
    T_sb: float
    T_se: float
    tyre: TyreParams
    track: float
    source: str = field(default="", compare=False)

    @property
    def L(self) -> float:  # noqa: N802 (the paper's wheelbase L)
        """Wheelbase ``l_f + l_r`` [m]."""
        return self.l_f + self.l_r

    def __post_init__(self) -> None:
        owner = f"vehicle {self.name!r}"
        finite = ("m", "I_z", "l_f", "l_r", "h_cg", "mu", "C_Sf", "C_Sr", "delta_min",
                  "delta_max", "v_switch", "R_w", "I_y_w", "T_sb", "T_se", "track")
        check_finite(owner, **{k: getattr(self, k) for k in finite})
        for k in ("delta_rate_min", "delta_rate_max", "a_max", "v_min", "v_max"):
            value = getattr(self, k)
            if isinstance(value, bool) or not isinstance(value, int | float) or math.isnan(value):
                raise ConfigurationError(f"{owner}: {k} = {value!r} must be a number")
        for k in ("m", "I_z", "l_f", "l_r", "h_cg", "mu", "C_Sf", "C_Sr", "v_switch",
                  "a_max", "R_w", "I_y_w", "track", "delta_rate_max", "v_max"):
            if not getattr(self, k) > 0.0:
                raise ConfigurationError(
                    f"{owner}: {k} = {getattr(self, k)!r} must be positive")
        for k in ("delta_rate_min", "v_min"):
            if not getattr(self, k) < 0.0:
                raise ConfigurationError(
                    f"{owner}: {k} = {getattr(self, k)!r} must be negative")
        if not (self.delta_min < 0.0 < self.delta_max < math.pi / 2
                and -math.pi / 2 < self.delta_min):
            raise ConfigurationError(
                f"{owner}: steering limits [{self.delta_min!r}, {self.delta_max!r}] rad must"
                " satisfy -pi/2 < delta_min < 0 < delta_max < pi/2")
        for k in ("T_sb", "T_se"):
            if not 0.0 <= getattr(self, k) <= 1.0:
                raise ConfigurationError(
                    f"{owner}: {k} = {getattr(self, k)!r} is a front share, must lie in [0, 1]")
        if not isinstance(self.tyre, TyreParams):
            raise ConfigurationError(
                f"{owner}: tyre must be a TyreParams, got {type(self.tyre).__name__}")
