"""Building the MuJoCo model of a car (:class:`~carsim.kinematics.CarParams` and a
:class:`PhysicsConfig`), and named access to it.

:func:`build_spec` loads the scene as a :class:`mujoco.MjSpec`, builds the car to the
requested wheelbase, steering limit, track, wheel radius, chassis mass and centre of mass
(:mod:`carsim.physics.car_spec`), applies the configuration's overrides (options, tyre
geometry and contact, servo gains, drive torque limit) and, for the ``"linkage"`` steering
variant, replaces the two knuckle servos by a steering column tied to the knuckles by
quartic joint equalities; :func:`build_model` compiles it. :func:`find` is MuJoCo's named
access (``model.body(name)``) with a :class:`ConfigurationError` that lists the names present
when one is missing.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from carsim import ackermann
from carsim.errors import ConfigurationError
from carsim.kinematics import CarParams
from carsim.mujoco_gl import mujoco
from carsim.physics.car_spec import apply_car
from carsim.physics.config import WHEELS, PhysicsConfig, load_spec

INTEGRATORS = {"Euler": mujoco.mjtIntegrator.mjINT_EULER,
               "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
               "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}
CONES = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL,
         "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}

#: Mass [kg] and inertia [kg m^2] of the steering column of the "linkage" variant.
_RACK_MASS, _RACK_INERTIA = 0.2, 1e-3
#: Extra knuckle range [rad] in the linkage variant (the quartic overshoots exact Ackermann).
_LINKAGE_RANGE_MARGIN = 0.05

#: Count attribute of :class:`mujoco.MjModel` for each kind :func:`find` looks up.
_COUNTS = {"body": "nbody", "joint": "njnt", "geom": "ngeom", "site": "nsite",
           "sensor": "nsensor", "actuator": "nu", "key": "nkey", "equality": "neq"}


def find(model: mujoco.MjModel, kind: str, name: str) -> Any:
    """``model.<kind>(name)``: the named view of one component of a compiled model.

    Parameters
    ----------
    model : mujoco.MjModel
    kind : str
        ``"body"``, ``"joint"``, ``"geom"``, ``"site"``, ``"sensor"``, ``"actuator"``,
        ``"key"`` or ``"equality"``.
    name : str

    Raises
    ------
    ConfigurationError
        If the model has no such component (MuJoCo raises ``KeyError``); the message lists
        the names of that kind present.
    """
    access = getattr(model, kind)
    try:
        return access(name)
    except KeyError:
        present = sorted(n for n in (access(i).name for i in range(getattr(model, _COUNTS[kind])))
                         if n)
        raise ConfigurationError(
            f"the model has no {kind} named {name!r}; {kind} names present: {present}"
        ) from None


def _require(obj: Any, kind: str, name: str, spec: mujoco.MjSpec) -> Any:
    """``obj`` if the spec lookup found it; else a ConfigurationError listing the names present."""
    if obj is None:
        names = {"geom": spec.geoms, "joint": spec.joints, "actuator": spec.actuators,
                 "body": spec.bodies, "site": spec.sites}[kind]
        raise ConfigurationError(
            f"the model has no {kind} named {name!r}; {kind}s present:"
            f" {sorted(o.name for o in names if o.name)}"
        )
    return obj


def build_spec(config: PhysicsConfig, params: CarParams | None = None) -> mujoco.MjSpec:
    """The scene as a :class:`mujoco.MjSpec`, built to ``params`` and ``config``.

    Parameters
    ----------
    config : PhysicsConfig
        Scene file, physical parameters and overrides.
    params : CarParams, optional
        Wheelbase ``L`` [m] and steering limit ``M`` [rad] the car is built to (what the
        controller assumes); None keeps the model file's.

    Returns
    -------
    mujoco.MjSpec
        Uncompiled; with every parameter at the file's value it compiles to exactly the
        file's model. Also what a renderer needs to draw this car.

    Raises
    ------
    ConfigurationError
        A missing or malformed file, a missing component, or a car that cannot be built
        (the message names the key, its unit and the allowed range).
    """
    path = config.resolved_model_path()
    spec = load_spec(path)
    if spec.option.integrator == mujoco.mjtIntegrator.mjINT_RK4 and config.integrator is None:
        raise ConfigurationError(
            f"{path}: integrator RK4 cannot be split into mj_step1/mj_step2; use Euler")
    if spec.option.timestep != config.timestep:
        spec.option.timestep = config.timestep
    if config.integrator is not None:
        spec.option.integrator = INTEGRATORS[config.integrator]
    if config.cone is not None:
        spec.option.cone = CONES[config.cone]
    if config.impratio is not None:
        spec.option.impratio = config.impratio
    if config.noslip_iterations is not None:
        spec.option.noslip_iterations = int(config.noslip_iterations)
    apply_car(spec, config, params)
    for wheel in WHEELS:
        geom = _require(spec.geom(f"{wheel}_tyre"), "geom", f"{wheel}_tyre", spec)
        r = float(geom.size[0])
        if config.wheel_shape == "sphere":
            geom.type = mujoco.mjtGeom.mjGEOM_SPHERE
            geom.size = [r, 0.0, 0.0]
        elif config.wheel_shape == "ellipsoid":
            geom.type = mujoco.mjtGeom.mjGEOM_ELLIPSOID
            geom.size = [r, config.tyre_width, r]
        elif config.wheel_shape == "cylinder":
            geom.type = mujoco.mjtGeom.mjGEOM_CYLINDER
            geom.size = [r, config.tyre_width, 0.0]
            geom.quat = [math.sqrt(0.5), -math.sqrt(0.5), 0.0, 0.0]  # axis z -> y
        if config.contact_solref is not None:
            geom.solref = list(config.contact_solref)
        if config.contact_timeconst is not None:
            geom.solref = [config.contact_timeconst, float(geom.solref[1])]
        if config.contact_solimp is not None:
            geom.solimp = list(config.contact_solimp)
        if config.friction is not None:
            f = list(geom.friction)
            geom.friction = [config.friction, f[1], f[2]]
        if config.tyre != "contact":  # normal force only: carsim.physics.tyres applies the rest
            geom.condim = 1
    for side in ("left", "right"):
        act = _require(spec.actuator(f"steer_{side}"), "actuator", f"steer_{side}", spec)
        _set_position_gains(act, config.steer_kp, config.steer_kv)
    drive = _require(spec.actuator("drive"), "actuator", "drive", spec)
    if config.drive_kv is not None:
        drive.gainprm[0] = config.drive_kv
        drive.biasprm[2] = -config.drive_kv
    if config.drive_torque_limit is not None:
        drive.forcerange = [-config.drive_torque_limit, config.drive_torque_limit]
        drive.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    if config.steering == "linkage":
        _add_linkage(spec, config)
    return spec


def build_model(config: PhysicsConfig, params: CarParams | None = None) -> mujoco.MjModel:
    """:func:`build_spec`, compiled.

    Returns
    -------
    mujoco.MjModel
        The compiled model; identical to loading the file when every parameter is the
        file's (``params`` None or equal to the file's ``L``, ``M``; no override set).
    """
    spec = build_spec(config, params)
    try:
        return spec.compile()
    except ValueError as err:
        raise ConfigurationError(
            f"MuJoCo cannot compile {str(config.resolved_model_path())!r}: {err}") from None


def _set_position_gains(act: Any, kp: float | None, kv: float | None) -> None:
    if kp is not None:
        act.gainprm[0] = kp
        act.biasprm[1] = -kp
    if kv is not None:
        act.biasprm[2] = -kv


def _add_linkage(spec: mujoco.MjSpec, config: PhysicsConfig) -> None:
    """Replace the two knuckle servos by a steering column and two quartic equalities."""
    chassis = _require(spec.body("chassis"), "body", "chassis", spec)
    kl = _require(spec.body("front_left_knuckle"), "body", "front_left_knuckle", spec)
    kr = _require(spec.body("front_right_knuckle"), "body", "front_right_knuckle", spec)
    L = float(kl.pos[0])
    track = float(kl.pos[1] - kr.pos[1])
    jl = _require(spec.joint("front_left_steer"), "joint", "front_left_steer", spec)
    inner = float(jl.range[1])
    M = ackermann.bicycle_from_left(inner, L, track)
    old = _require(spec.actuator("steer_left"), "actuator", "steer_left", spec)
    kp, kv = float(old.gainprm[0]), -float(old.biasprm[2])
    frc = list(old.forcerange)
    for sensor in list(spec.sensors):
        if sensor.objname in ("steer_left", "steer_right"):
            spec.delete(sensor)
    for side in ("left", "right"):
        spec.delete(spec.actuator(f"steer_{side}"))
        j = spec.joint(f"front_{side}_steer")
        lo, hi = float(j.range[0]), float(j.range[1])
        j.range = [lo - _LINKAGE_RANGE_MARGIN, hi + _LINKAGE_RANGE_MARGIN]
    rack = chassis.add_body(name="steering_rack", pos=[L, 0.0, 0.0])
    rack.mass = _RACK_MASS
    rack.inertia = [_RACK_INERTIA] * 3
    rack.explicitinertial = True
    rack.add_joint(name="steer", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0.0, 0.0, 1.0],
                   range=[-M, M], limited=mujoco.mjtLimited.mjLIMITED_TRUE, armature=0.002)
    coef, _ = ackermann.fit_linkage_polycoef(M, L, track)
    for side, c in (("left", coef), ("right", ackermann.polycoef_mirror(coef))):
        data = np.zeros(mujoco.mjNEQDATA)
        data[:5] = c
        spec.add_equality(name=f"front_{side}_linkage", type=mujoco.mjtEq.mjEQ_JOINT,
                          objtype=mujoco.mjtObj.mjOBJ_JOINT, name1=f"front_{side}_steer",
                          name2="steer", data=data, solref=[0.002, 1.0],
                          solimp=[0.99, 0.999, 0.001, 0.5, 2.0])
    act = spec.add_actuator(name="steer", target="steer",
                            trntype=mujoco.mjtTrn.mjTRN_JOINT)
    act.set_to_position(kp=kp, kv=kv)
    act.ctrlrange = [-M, M]
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.forcerange = frc
    act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    spec.add_sensor(name="steer_pos", type=mujoco.mjtSensor.mjSENS_JOINTPOS,
                    objtype=mujoco.mjtObj.mjOBJ_JOINT, objname="steer")
    for key in spec.keys:
        key.qpos = list(key.qpos) + [0.0]
        if len(key.ctrl):
            key.ctrl = list(key.ctrl)[:1] + [0.0]
