"""Building the MuJoCo car to the scenario's parameters, as edits of the scene's MjSpec.

:func:`apply_car` changes only what differs from the model file, so that a car with the
file's parameters compiles to exactly the file's model (tests/test_car_params.py compares
the two). What each parameter moves:

``L`` (wheelbase, ``CarParams.L``)
    the ``front_axle`` site and the two knuckle bodies to ``x = L``; the chassis box and the
    heading marker keep their overhangs; the chassis centre of mass keeps its fraction of
    the wheelbase; the chassis inertia is rescaled as a uniform box of the new length.
``M`` (steering limit, ``CarParams.M``)
    the knuckle joint ranges and the steering servos' ctrlranges, to the exact Ackermann
    images of ``-M .. M`` (as car.xml documents for pi/3): either knuckle then limits the
    bicycle angle to exactly ``M``. Recomputed with ``L`` and the track whenever one of them
    changes.
``track``
    both axles' wheels (knuckles, rear wheels) to ``y = +-W/2``; the chassis box width and
    inertia scale with it.
``wheel_radius``
    the four tyres, rims and touch sites; the wheels' inertias (uniform discs of the rim's
    width); the chassis frame (the hubs) and the ``home`` keyframe rise by the change; the
    drive's ctrlrange scales so that its ground-speed range is kept.
``chassis_mass``
    the chassis mass; its inertia scales with it.
``com_height``
    the chassis centre of mass to that height above the floor (``wheel_radius`` + the
    offset above the hubs); by default it stays at the file's offset above the hubs.
"""

from __future__ import annotations

from typing import Any

from carsim import ackermann
from carsim.errors import ConfigurationError
from carsim.kinematics import CarParams
from carsim.mujoco_gl import mujoco
from carsim.physics.config import (
    CAR_BOUNDS,
    WHEELS,
    PhysicsConfig,
    check_ackermann,
    check_bound,
)

#: A requested steering limit within this of the file's [rad] keeps the file's ranges: car.xml
#: prints the Ackermann images of pi/3 to 16 digits, which read back through the inverse map
#: to within 2e-16 rad of pi/3.
STEER_LIMIT_TOL = 1e-12


def _get(spec: mujoco.MjSpec, kind: str, name: str) -> Any:
    obj = getattr(spec, kind)(name)
    if obj is None:
        names = {"geom": spec.geoms, "joint": spec.joints, "actuator": spec.actuators,
                 "body": spec.bodies, "site": spec.sites, "key": spec.keys}[kind]
        raise ConfigurationError(
            f"the model has no {kind} named {name!r}; {kind}s present:"
            f" {sorted(o.name for o in names if o.name)}")
    return obj


def file_car(spec: mujoco.MjSpec) -> tuple[float, float, float, float]:
    """``(L, M, track, wheel_radius)`` of the car in ``spec`` [m, rad, m, m]."""
    front, rear = _get(spec, "site", "front_axle"), _get(spec, "site", "rear_axle")
    kl = _get(spec, "body", "front_left_knuckle")
    kr = _get(spec, "body", "front_right_knuckle")
    L = float(front.pos[0] - rear.pos[0])
    track = float(kl.pos[1] - kr.pos[1])
    inner = float(_get(spec, "joint", "front_left_steer").range[1])
    M = ackermann.bicycle_from_left(inner, L, track)
    r = float(_get(spec, "geom", "front_left_tyre").size[0])
    return L, M, track, r


def apply_car(spec: mujoco.MjSpec, config: PhysicsConfig, params: CarParams | None) -> None:
    """Edit ``spec`` in place into the car of ``params`` and ``config`` (see the module doc).

    Raises
    ------
    ConfigurationError
        If ``L`` or ``M`` is out of :data:`~carsim.physics.config.CAR_BOUNDS`, or the
        Ackermann steering cannot reach ``M`` with this wheelbase and track.
    """
    L0, M0, W0, r0 = file_car(spec)
    if params is not None:
        check_bound("car.L", params.L, CAR_BOUNDS["L"])
        check_bound("car.M", params.M, CAR_BOUNDS["M"])
        L, M = float(params.L), float(params.M)
    else:
        L, M = L0, M0
    W = float(config.track) if config.track is not None else W0
    r = float(config.wheel_radius) if config.wheel_radius is not None else r0
    geometry = L != L0 or W != W0
    if geometry or abs(M - M0) > STEER_LIMIT_TOL:
        check_ackermann(L, M, W)
        _set_steering_limit(spec, L, M, W)
    if geometry:
        _move_axles(spec, L, W)
    if geometry or config.chassis_mass is not None or config.com_height is not None:
        _set_chassis(spec, config, L / L0, W / W0, L - L0, r)
    if r != r0:
        _set_wheel_radius(spec, r, r0)
    _set_body(spec, config, r)


def _set_body(spec: mujoco.MjSpec, config: PhysicsConfig, r: float) -> None:
    """The :data:`~carsim.physics.config.BODY` overrides, after everything else."""
    chassis = _get(spec, "body", "chassis")
    if config.chassis_com_x is not None:
        chassis.ipos = [float(config.chassis_com_x), *(float(v) for v in chassis.ipos[1:])]
        chassis.explicitinertial = True
    if config.chassis_yaw_inertia is not None:
        ix, iy, _ = (float(v) for v in chassis.inertia)
        iz = float(config.chassis_yaw_inertia)
        # pitch moved where needed into the triangle inequalities |iz - ix| <= iy <= iz + ix
        chassis.inertia = [ix, min(max(iy, abs(iz - ix)), iz + ix), iz]
        chassis.explicitinertial = True
    if config.wheel_mass is not None:
        k = float(config.wheel_mass) / float(_get(spec, "body", f"{WHEELS[0]}_wheel").mass)
        names = [f"{w}_wheel" for w in WHEELS] + ["front_left_knuckle", "front_right_knuckle"]
        for name in names:
            body = _get(spec, "body", name)
            body.mass = float(body.mass) * k
            body.inertia = [float(v) * k for v in body.inertia]
    if config.wheel_spin_inertia is not None:
        for w in WHEELS:
            body = _get(spec, "body", f"{w}_wheel")
            ip, _, iq = (float(v) for v in body.inertia)
            spin = float(config.wheel_spin_inertia)  # the other axes at least a thin disc's
            body.inertia = [max(ip, 0.5 * spin), spin, max(iq, 0.5 * spin)]
            # the whole spin inertia: no motor armature on top of it
            _get(spec, "joint", f"{w}_spin").armature = 0.0
    if config.drive_speed_limit is not None:
        top = float(config.drive_speed_limit) / r
        _get(spec, "actuator", "drive").ctrlrange = [-top, top]


def _set_steering_limit(spec: mujoco.MjSpec, L: float, M: float, W: float) -> None:
    """Knuckle ranges and servo ctrlranges: the Ackermann images of ``-M .. M``."""
    left_hi, right_hi = ackermann.knuckle_angles(M, L, W)
    left_lo, right_lo = ackermann.knuckle_angles(-M, L, W)
    for side, lo, hi in (("left", left_lo, left_hi), ("right", right_lo, right_hi)):
        _get(spec, "joint", f"front_{side}_steer").range = [lo, hi]
        _get(spec, "actuator", f"steer_{side}").ctrlrange = [lo, hi]


def _move_axles(spec: mujoco.MjSpec, L: float, W: float) -> None:
    """Front axle to ``x = L``, all wheels to ``y = +-W/2``; the box keeps its overhangs."""
    front = _get(spec, "site", "front_axle")
    dL = L - float(front.pos[0])
    front.pos = [L, float(front.pos[1]), float(front.pos[2])]
    for name, x, y in (("front_left_knuckle", L, 0.5 * W), ("front_right_knuckle", L, -0.5 * W)):
        body = _get(spec, "body", name)
        body.pos = [x, y, float(body.pos[2])]
    for name, y in (("rear_left_wheel", 0.5 * W), ("rear_right_wheel", -0.5 * W)):
        body = _get(spec, "body", name)
        body.pos = [float(body.pos[0]), y, float(body.pos[2])]
    marker = spec.geom("heading_marker")
    if marker is not None:
        marker.pos = [float(marker.pos[0]) + dL, float(marker.pos[1]), float(marker.pos[2])]


def _set_chassis(spec: mujoco.MjSpec, config: PhysicsConfig, kL: float, kW: float, dL: float,
                 r: float) -> None:
    """Chassis box, mass, centre of mass and inertia (a uniform box, rescaled from the file's).

    ``kL``, ``kW``: wheelbase and track ratios new / file [-]; ``dL``: wheelbase change [m];
    ``r``: the new wheel radius (hub height) [m].
    """
    chassis = _get(spec, "body", "chassis")
    box = _get(spec, "geom", "chassis_body")
    a0, b0, h = (2.0 * float(v) for v in box.size)
    a, b = a0 + dL, b0 * kW
    if dL != 0.0 or kW != 1.0:
        box.pos = [float(box.pos[0]) + 0.5 * dL, float(box.pos[1]), float(box.pos[2])]
        box.size = [0.5 * a, 0.5 * b, 0.5 * h]
    m0 = float(chassis.mass)
    m = float(config.chassis_mass) if config.chassis_mass is not None else m0
    ix, iy, iz = (float(v) for v in chassis.inertia)
    km = m / m0
    chassis.mass = m
    chassis.inertia = [ix * km * (b * b + h * h) / (b0 * b0 + h * h),
                       iy * km * (a * a + h * h) / (a0 * a0 + h * h),
                       iz * km * (a * a + b * b) / (a0 * a0 + b0 * b0)]
    x, y, z = (float(v) for v in chassis.ipos)
    if config.com_height is not None:
        z = float(config.com_height) - r
    chassis.ipos = [x * kL, y, z]
    chassis.explicitinertial = True


def _set_wheel_radius(spec: mujoco.MjSpec, r: float, r0: float) -> None:
    """Tyres, rims, touch sites, wheel inertias, hub height, keyframe, drive speed range."""
    for w in WHEELS:
        tyre = _get(spec, "geom", f"{w}_tyre")
        tyre.size = [r, *(float(v) for v in tyre.size[1:])]
        rim = spec.geom(f"{w}_rim")
        half_width = 0.0
        if rim is not None:
            rim.size = [r, *(float(v) for v in rim.size[1:])]
            half_width = float(rim.size[1])
        touch = spec.site(f"{w}_touch")
        if touch is not None:
            touch.size = [float(touch.size[0]) + (r - r0), *(float(v) for v in touch.size[1:])]
        body = _get(spec, "body", f"{w}_wheel")
        ip, ia, _ = (float(v) for v in body.inertia)
        h2 = (2.0 * half_width) ** 2
        kp = (3.0 * r * r + h2) / (3.0 * r0 * r0 + h2)
        body.inertia = [ip * kp, ia * (r / r0) ** 2, ip * kp]
    chassis = _get(spec, "body", "chassis")
    chassis.pos = [float(chassis.pos[0]), float(chassis.pos[1]), float(chassis.pos[2]) + r - r0]
    first = spec.joints[0] if spec.joints else None
    if first is None or first.type != mujoco.mjtJoint.mjJNT_FREE or first.parent.name != "chassis":
        raise ConfigurationError(
            "physics.wheel_radius needs the chassis free joint to be the model's first joint"
            " (its keyframe height is qpos[2])")
    key = _get(spec, "key", "home")
    q = list(key.qpos)
    q[2] += r - r0
    key.qpos = q
    drive = _get(spec, "actuator", "drive")
    lo, hi = (float(v) for v in drive.ctrlrange)
    drive.ctrlrange = [lo * r0 / r, hi * r0 / r]


def read_back(model: mujoco.MjModel, params: CarParams, steer_actuator: int,
              rolling_radius: float) -> dict[str, dict[str, float | str]]:
    """The car's parameters as compiled in ``model``: ``{name: {"value": v, "unit": u}}``.

    Parameters
    ----------
    model : mujoco.MjModel
    params : CarParams
        ``L`` and ``M`` as the plant read them from the model (sites, steering ranges).
    steer_actuator : int
        Id of a steering servo (a knuckle's, or the linkage variant's column).
    rolling_radius : float
        Calibrated rolling radius of the rear wheels [m].

    Returns
    -------
    dict
        ``L`` [m], ``M`` [rad], ``track`` [m] (front knuckle axes), ``wheel_radius`` [m]
        (front-left tyre geom), ``rolling_radius`` [m], ``chassis_mass`` and ``total_mass``
        [kg], ``com_height`` [m] (chassis centre of mass above the floor with the hubs at
        ``wheel_radius``), ``friction`` [-] and ``contact_timeconst`` [s] (front-left tyre),
        ``steer_kp`` [N m/rad], ``steer_kv`` [N m s/rad], ``drive_kv`` [N m s/rad],
        ``drive_torque_limit`` [N m] (0 when the drive is not force-limited), ``timestep``
        [s].
    """
    m = model
    tyre = m.geom("front_left_tyre").id
    ch = m.body("chassis").id
    track = float(m.body("front_left_knuckle").pos[1] - m.body("front_right_knuckle").pos[1])
    r = float(m.geom_size[tyre][0])
    steer = m.actuator(steer_actuator)
    drive = m.actuator("drive")
    limited = bool(m.actuator_forcelimited[drive.id])
    values = {
        "L": (params.L, "m"), "M": (params.M, "rad"), "track": (track, "m"),
        "wheel_radius": (r, "m"), "rolling_radius": (float(rolling_radius), "m"),
        "chassis_mass": (float(m.body_mass[ch]), "kg"),
        "total_mass": (float(m.body_subtreemass[ch]), "kg"),
        "com_height": (r + float(m.body_ipos[ch][2]), "m"),
        "friction": (float(m.geom_friction[tyre][0]), "-"),
        "contact_timeconst": (float(m.geom_solref[tyre][0]), "s"),
        "steer_kp": (float(steer.gainprm[0]), "N m/rad"),
        "steer_kv": (-float(steer.biasprm[2]), "N m s/rad"),
        "drive_kv": (float(drive.gainprm[0]), "N m s/rad"),
        "drive_torque_limit": (float(drive.forcerange[1]) if limited else 0.0, "N m"),
        "timestep": (float(m.opt.timestep), "s"),
    }
    return {k: {"value": v, "unit": u} for k, (v, u) in values.items()}
