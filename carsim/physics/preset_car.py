"""The MuJoCo car built to a vehicle preset (:mod:`carsim.vehicle.presets`), with its tyres.

:func:`preset_car` gives the :class:`~carsim.kinematics.CarParams` and
:class:`PhysicsConfig` whose compiled car has the preset's wheelbase, steering limit, track,
wheel radius, total mass, centre of mass (ahead of the rear axle and its height), yaw inertia
about the centre of mass and wheel spin inertia (``I_y_w`` of an axle shared by its two
wheels), with magic-formula tyres of the preset's coefficients, a drive servo scaled to its
mass (within its explicit-stability bound), steering servos with the shipped car's
bandwidth on its steered inertia, and the default relaxation length lengthened (by 25 %
steps) until the explicit tyre step is stable with margin. The wheels
and knuckles keep the shipped car's share of the mass (3.8 of 23.8 kg; the presets give no
unsprung masses). The centre-of-mass height is the chassis's (the preset's ``h_cg``,
CommonRoad's ``h_s``).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from carsim.errors import ConfigurationError
from carsim.kinematics import CarParams
from carsim.mujoco_gl import mujoco
from carsim.physics.config import RELAXATION_PER_RADIUS, PhysicsConfig
from carsim.physics.model import build_model
from carsim.physics.tyres import spin_margin
from carsim.vehicle.params import VehicleParams
from carsim.vehicle.single_track import G

#: Drive servo of a preset car: gain per kilogram of car [N m s/rad/kg] (a speed time
#: constant near 0.1 s) and torque limit per kilogram [N m/kg] (about 0.9 g at R_w = 0.35 m);
#: the explicit-stability bound ``h kv / (2 I_wheel) < 2`` is checked by the MuJoCo plant's
#: users through a stable run.
DRIVE_KV_PER_KG, DRIVE_TORQUE_PER_KG = 1.0, 3.0
#: Drive gain limit per wheel spin inertia and timestep [-]: the explicit servo on a free
#: wheel is stable below ``4 I / h`` (car.xml's bound); half of it.
DRIVE_KV_PER_INERTIA = 2.0
#: Stability margin of the explicit tyre step a preset car's relaxation length must give
#: at twice a wheel's static load (:func:`carsim.physics.tyres.spin_margin`); above its
#: :data:`~carsim.physics.tyres.MIN_MARGIN` with room for the rounding of the search.
RELAXATION_MARGIN = 1.25


def _composite(model: mujoco.MjModel) -> tuple[float, float, float]:
    """Total mass [kg], CoM ahead of the rear axle [m] and yaw inertia about it [kg m^2]."""
    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    ch = model.body("chassis").id
    bodies = [b for b in range(model.nbody) if model.body_rootid[b] == ch]
    mass = float(sum(model.body_mass[b] for b in bodies))
    origin = d.xpos[ch]
    xs = np.array([d.xipos[b] - origin for b in bodies])
    ms = np.array([model.body_mass[b] for b in bodies])
    com = (ms[:, None] * xs).sum(axis=0) / mass
    iz = 0.0
    for b, x, mb in zip(bodies, xs, ms, strict=True):
        rot = d.ximat[b].reshape(3, 3)
        inertia = rot @ np.diag(model.body_inertia[b]) @ rot.T
        iz += float(inertia[2, 2]) + float(mb) * float((x[0] - com[0]) ** 2 + (x[1] - com[1]) ** 2)
    return mass, float(com[0]), iz


def preset_car(p: VehicleParams, **overrides: Any) -> tuple[CarParams, PhysicsConfig]:
    """``(CarParams, PhysicsConfig)`` of the MuJoCo car built to preset ``p``.

    ``overrides`` are further :class:`PhysicsConfig` fields (e.g. ``tyre="contact"``,
    ``track``), applied before the mass properties are matched.

    Raises
    ------
    ConfigurationError
        If the preset is out of the MuJoCo car's bounds.
    """
    params = CarParams(L=p.L, M=p.delta_max)
    shipped = build_model(PhysicsConfig())
    wheel_mass = float(shipped.body_mass[shipped.body("rear_left_wheel").id]) * p.m / float(
        np.sum(shipped.body_mass))
    spin = 0.5 * p.I_y_w
    h = PhysicsConfig().timestep
    base: dict[str, Any] = dict(
        wheel_mass=wheel_mass, track=p.track, wheel_radius=p.R_w, com_height=p.h_cg,
        wheel_spin_inertia=spin, tyre="magic_formula", tyre_preset=p.name,
        drive_kv=min(DRIVE_KV_PER_KG * p.m, DRIVE_KV_PER_INERTIA * spin / h),
        drive_torque_limit=DRIVE_TORQUE_PER_KG * p.m, drive_speed_limit=p.v_max,
        tyre_relaxation=_relaxation(p, h))
    base.update(overrides)
    first = PhysicsConfig(**{**base, "tyre": "contact"})
    mass0, _, _ = _composite(build_model(first, params))
    built0 = build_model(first, params)
    wheels = mass0 - float(built0.body_mass[built0.body("chassis").id])
    chassis_mass = p.m - wheels
    # chassis CoM such that the whole car's is l_r ahead of the rear axle
    probe = dataclasses.replace(first, chassis_mass=chassis_mass, chassis_com_x=0.0)
    m1, x1, _ = _composite(build_model(probe, params))
    com_x = (p.l_r * m1 - x1 * m1) / chassis_mass
    probe = dataclasses.replace(probe, chassis_com_x=com_x)
    built = build_model(probe, params)
    ch_inertia = float(built.body_inertia[built.body("chassis").id][2])
    _, _, iz = _composite(build_model(probe, params))
    yaw = ch_inertia + (p.I_z - iz)
    if not yaw > 0.0:
        raise ConfigurationError(
            f"preset {p.name!r}: yaw inertia {p.I_z:g} kg m^2 is below what the wheels alone"
            " give the MuJoCo car")
    config = dataclasses.replace(probe, chassis_yaw_inertia=yaw, tyre=base["tyre"])
    # steering servos: the shipped car's bandwidth and damping on this car's steered inertia
    k = _steer_inertia(build_model(config, params)) / _steer_inertia(shipped)
    kp, kv = _steer_gains(shipped)
    config = dataclasses.replace(config, steer_kp=kp * k, steer_kv=kv * k)
    return params, config


def _relaxation(p: VehicleParams, h: float) -> float:
    """The default relaxation length, or the shortest with :data:`RELAXATION_MARGIN` [m]."""
    sigma = RELAXATION_PER_RADIUS * p.R_w
    weight = p.m * G

    def margin(s: float) -> float:
        return spin_margin(h, s, p.R_w, 0.5 * p.I_y_w, p.tyre.p_kx1, weight)

    while margin(sigma) < RELAXATION_MARGIN:
        sigma *= 1.25
    return sigma


def _steer_inertia(model: mujoco.MjModel) -> float:
    """Inertia about the front-left steering axis: knuckle, wheel and armature [kg m^2]."""
    j = model.joint("front_left_steer")
    kn = model.body("front_left_knuckle").id
    wh = model.body("front_left_wheel").id
    return (float(model.body_inertia[kn][2]) + float(model.body_inertia[wh][2])
            + float(model.dof_armature[int(j.dofadr[0])]))


def _steer_gains(model: mujoco.MjModel) -> tuple[float, float]:
    """``(kp, kv)`` of the left steering servo [N m/rad, N m s/rad]."""
    a = model.actuator("steer_left").id
    return float(model.actuator_gainprm[a][0]), -float(model.actuator_biasprm[a][2])


__all__ = ["preset_car"]
