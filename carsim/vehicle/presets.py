"""Published car parameter sets, shipped as literals with their sources.

* ``ford_escort``, ``bmw_320i``, ``vw_vanagon``: CommonRoad's vehicles 1, 2, 3
  (``commonroad-vehicle-models`` 3.0, ``parameters/parameters_vehicle{1,2,3}.yaml`` and
  ``parameters_tire.yaml``; Althoff and Würsching, "CommonRoad: Vehicle Models", 2020,
  Tab. 6-7). ``h_cg`` holds their ``h_s`` (what their ST and STD use), ``mu = p_dy1`` and
  ``C_Sf = C_Sr = -p_ky1 / p_dy1`` (how their ST derives them); tests/test_vehicle_params.py
  checks every value against the installed package.
* ``f1tenth``: the F1TENTH 1/10-scale car as the F1TENTH gym simulates it
  (f1tenth_gym, ``F110Env`` default ``params``: mass, inertia, axle distances, CoM height,
  mu, C_Sf, C_Sr, steering and speed limits, ``v_switch``, ``a_max``, width). The gym has no
  wheel or magic-formula data: ``R_w``, ``I_y_w``, ``T_sb``, ``T_se`` are carsim's estimates
  for a Traxxas 4WD chassis (stated below), and its tyre is CommonRoad's coefficient set with
  the cornering stiffness ``p_ky1 = -mu (C_Sf + C_Sr) / 2``, the mean of the gym's axles.
* ``paper``: the shipped MuJoCo car (carsim/models/car.xml, carsim/models/README.md): 23.8 kg,
  CoM 0.5126 m ahead of the rear axle at 0.1920 m height, I_z about the CoM from the compiled
  model (tests/test_vehicle_params.py recomputes all three with MuJoCo), L = 1 m, steering
  limit M = pi/3 and no steering-rate limit (the kinematic model's ideal actuator), speed and
  acceleration limits from the drive (40 rad/s x 0.15 m; 40 N m / (23.8 kg x 0.15 m)). Its
  tyres are not specified anywhere: it takes CommonRoad's passenger-car coefficients (the
  magic formula is normalised by load, so the per-load cornering stiffness 21.92 /rad carries
  over) with the friction set to the MuJoCo tyres' mu = 1.0.
"""

from __future__ import annotations

import dataclasses
import math

from carsim.errors import ConfigurationError
from carsim.vehicle.params import TyreParams, VehicleParams

#: CommonRoad's ``parameters_tire.yaml`` (the same tyre for vehicles 1-3).
COMMONROAD_TYRE = TyreParams(
    p_cx1=1.6411, p_dx1=1.1739, p_dx3=0.0, p_ex1=0.46403, p_kx1=22.303, p_hx1=0.0012297,
    p_vx1=-8.8098e-06, r_bx1=13.276, r_bx2=-13.778, r_cx1=1.2568, r_ex1=0.65225,
    r_hx1=0.0050722,
    p_cy1=1.3507, p_dy1=1.0489, p_dy3=-2.8821, p_ey1=-0.0074722, p_ky1=-21.92,
    p_hy1=0.0026747, p_hy3=0.031415, p_vy1=0.037318, p_vy3=-0.32931, r_by1=7.1433,
    r_by2=9.1916, r_by3=-0.027856, r_cy1=1.0719, r_ey1=-0.27572, r_hy1=5.7448e-06,
    r_vy1=-0.027825, r_vy3=-0.27568, r_vy4=12.12, r_vy5=1.9, r_vy6=-10.704,
)

_CR_MU = COMMONROAD_TYRE.p_dy1
_CR_CS = -COMMONROAD_TYRE.p_ky1 / COMMONROAD_TYRE.p_dy1
_CR_SOURCE = ("CommonRoad vehicle models 3.0, parameters_vehicle{}.yaml and"
              " parameters_tire.yaml (Althoff and Würsching 2020)")


def _commonroad(name: str, vid: int, *, m: float, I_z: float, a: float, b: float,
                h_s: float, steer: float, v_max: float, v_min: float, v_switch: float,
                T_sb: float, T_se: float, T_f: float) -> VehicleParams:
    return VehicleParams(
        name=name, m=m, I_z=I_z, l_f=a, l_r=b, h_cg=h_s, mu=_CR_MU, C_Sf=_CR_CS, C_Sr=_CR_CS,
        delta_min=-steer, delta_max=steer, delta_rate_min=-0.4, delta_rate_max=0.4,
        v_switch=v_switch, a_max=11.5, v_min=v_min, v_max=v_max, R_w=0.344, I_y_w=1.7,
        T_sb=T_sb, T_se=T_se, tyre=COMMONROAD_TYRE, track=T_f, source=_CR_SOURCE.format(vid))


FORD_ESCORT = _commonroad(
    "ford_escort", 1, m=1225.8878467253344, I_z=1538.8533713561394, a=0.88392, b=1.50876,
    h_s=0.59436, steer=0.91, v_max=45.8, v_min=-13.9, v_switch=4.755, T_sb=0.76, T_se=1.0,
    T_f=1.389888)

BMW_320I = _commonroad(
    "bmw_320i", 2, m=1093.2952334674046, I_z=1791.5995300122856, a=1.1561957064,
    b=1.4227170936, h_s=0.61373004, steer=1.066, v_max=50.8, v_min=-13.9, v_switch=7.319,
    T_sb=0.66, T_se=0.0, T_f=1.38684)

VW_VANAGON = _commonroad(
    "vw_vanagon", 3, m=1478.8979637767998, I_z=2473.1176915564442, a=1.1507916024,
    b=1.3211363976000001, h_s=0.804490644, steer=1.023, v_max=41.7, v_min=-11.2,
    v_switch=7.824, T_sb=0.64, T_se=0.0, T_f=1.574292)

_F1TENTH_MU, _F1TENTH_CSF, _F1TENTH_CSR = 1.0489, 4.718, 5.4562

F1TENTH = VehicleParams(
    name="f1tenth", m=3.74, I_z=0.04712, l_f=0.15875, l_r=0.17145, h_cg=0.074,
    mu=_F1TENTH_MU, C_Sf=_F1TENTH_CSF, C_Sr=_F1TENTH_CSR,
    delta_min=-0.4189, delta_max=0.4189, delta_rate_min=-3.2, delta_rate_max=3.2,
    v_switch=7.319, a_max=9.51, v_min=-5.0, v_max=20.0,
    # carsim's estimates (not in the gym): 50 mm wheel radius, two 0.1 kg wheels per axle as
    # discs (2 x 0.1 x 0.05^2 / 2), 4WD with an even engine and brake split.
    R_w=0.05, I_y_w=2.5e-4, T_sb=0.5, T_se=0.5,
    tyre=dataclasses.replace(COMMONROAD_TYRE,
                             p_ky1=-_F1TENTH_MU * (_F1TENTH_CSF + _F1TENTH_CSR) / 2),
    track=0.31,  # the gym's car width: its only lateral dimension
    source="F1TENTH gym (f1tenth_gym F110Env default params); wheel, drive and tyre values"
           " estimated by carsim (see carsim.vehicle.presets)")

_PAPER_MASS = 23.8  # chassis 20, four wheels 0.8, two knuckles 0.3 [kg]
_PAPER_TYRE = dataclasses.replace(COMMONROAD_TYRE, p_dx1=1.0, p_dy1=1.0)

PAPER = VehicleParams(
    name="paper", m=_PAPER_MASS,
    I_z=4.447778487394958,  # composite yaw inertia of the compiled car.xml about its CoM
    # first moment about the rear axle: chassis 20 kg at 0.5 m, front wheels and knuckles
    # 2.2 kg at 1 m; heights: chassis CoM 0.2 m, wheels and knuckles at the hubs, 0.15 m
    l_f=1.0 - 12.2 / _PAPER_MASS, l_r=12.2 / _PAPER_MASS, h_cg=(20 * 0.2 + 3.8 * 0.15) / 23.8,
    mu=_PAPER_TYRE.p_dy1, C_Sf=-_PAPER_TYRE.p_ky1 / _PAPER_TYRE.p_dy1,
    C_Sr=-_PAPER_TYRE.p_ky1 / _PAPER_TYRE.p_dy1,
    delta_min=-math.pi / 3, delta_max=math.pi / 3,
    delta_rate_min=-math.inf, delta_rate_max=math.inf,
    v_switch=6.0, a_max=40.0 / (_PAPER_MASS * 0.15), v_min=-6.0, v_max=6.0,
    R_w=0.15, I_y_w=2 * 0.009,  # two wheel discs per axle; motor armature left out
    T_sb=0.0, T_se=0.0,  # rear drive brakes and drives
    tyre=_PAPER_TYRE, track=0.6,
    source="carsim's shipped MuJoCo car (carsim/models/README.md); tyre: CommonRoad's"
           " coefficients with mu = 1.0")

PRESETS: dict[str, VehicleParams] = {
    p.name: p for p in (PAPER, F1TENTH, FORD_ESCORT, BMW_320I, VW_VANAGON)
}


def preset(name: str) -> VehicleParams:
    """The preset ``name``; override values with ``dataclasses.replace(preset(name), ...)``."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ConfigurationError(
            f"unknown vehicle preset {name!r}; known: {', '.join(PRESETS)}") from None
