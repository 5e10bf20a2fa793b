"""The MuJoCo plant: the car of ``models/scene.xml`` behind the :class:`~carsim.plant.Plant`
contract.

The plant turns a command profile into actuator controls at every physics step, steps MuJoCo,
and returns measurements read from the model's **sensors** (never ``qpos``):

* ``x, y``   -- ``framepos`` of the site ``rear_axle`` (the rear-axle midpoint);
* ``theta``  -- ``atan2`` of the site's ``framexaxis``, unwrapped continuously over the run;
* ``psi``    -- the bicycle-equivalent steering angle, recovered from the two knuckle
  ``jointpos`` sensors by the exact inverse Ackermann map (or, in the ``"linkage"``
  variant, read from the steering-column joint sensor).

Control mapping per physics step ``k`` of a period (``tau`` = midpoint of the step, the
value whose zero-order hold best matches the continuous profile over the step):

* ``drive``  ctrl = ``command.speed(tau) / r_eff`` -- commanded mean rear-wheel angular speed;
* ``steer_left`` / ``steer_right`` ctrl = exact Ackermann angles of
  ``command.steering(tau)`` plus the servo's velocity feed-forward ``(kv / kp) d delta/dt``
  (removes the ramp lag ``kv / kp`` of a PD position servo).

The step is split as ``mj_step2`` then ``mj_step1``: after it the position/velocity-stage
sensors describe the state at the *end* of the step (a plain ``mj_step`` leaves them one
step stale), at no extra cost.

Failure detection (raises :class:`~carsim.errors.SimulationError` with time and cause):
MuJoCo warnings (non-finite state, contact buffer full, ...), non-finite measurements, a
wheel out of contact with the floor longer than :attr:`PhysicsConfig.airborne_limit`, the
chassis touching the floor, chassis tilt above :attr:`PhysicsConfig.tilt_limit`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from carsim import ackermann
from carsim.errors import ConfigurationError, SimulationError, check_finite
from carsim.kinematics import CarParams, CarState
from carsim.plant import Command, Measurement
from carsim.timing import control_steps

#: The MJCF ships inside the package (``carsim/models/``; ``models/`` at the repository root
#: links to it, for ``python -m mujoco.viewer --mjcf models/scene.xml``).
MODELS_DIR = Path(__file__).resolve().parent / "models"
DEFAULT_SCENE = MODELS_DIR / "scene.xml"

#: Wheels in the order used everywhere in this module (rear first).
WHEELS = ("rear_left", "rear_right", "front_left", "front_right")

_STEERING_MODES = ("servo", "linkage")
_WHEEL_SHAPES = ("sphere", "ellipsoid", "cylinder")
_RADIUS_MODES = ("contact", "geometric")
_INTEGRATORS = {"Euler": mujoco.mjtIntegrator.mjINT_EULER,
                "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
                "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}
_CONES = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL,
          "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}
#: Mass [kg] and inertia [kg m^2] of the steering column of the "linkage" variant.
_RACK_MASS, _RACK_INERTIA = 0.2, 1e-3
#: Extra knuckle range [rad] in the linkage variant (the quartic overshoots exact Ackermann).
_LINKAGE_RANGE_MARGIN = 0.05


@dataclass(frozen=True, slots=True)
class PhysicsConfig:
    """Options of :class:`MujocoPlant`. ``None`` fields keep the value in the MJCF.

    Attributes
    ----------
    model_path : str or Path, optional
        Scene MJCF; default ``models/scene.xml`` of this repository.
    timestep : float, optional
        Physics timestep override [s].
    integrator : "Euler", "implicit" or "implicitfast", optional
        Integrator override (RK4 cannot be split into ``mj_step1``/``mj_step2``).
    noise_std : (float, float, float, float)
        Standard deviations of additive Gaussian measurement noise on
        ``(x, y, theta, psi)`` [m, m, rad, rad].
    latency : float
        Measurement latency [s], an integer multiple of the timestep: the measurement
        returned at time ``t`` holds the sensor values of ``t - latency`` (its ``t`` field
        says so).
    seed : int
        Seed of the noise generator (re-seeded at every :meth:`MujocoPlant.reset`, so a run
        is reproducible bit for bit).
    rolling_radius : "contact", "geometric" or float
        Wheel radius used to convert speed to wheel angular speed: ``"contact"`` measures
        each wheel's effective radius (hub height above its contact point) in the settled
        pose, ``"geometric"`` uses the tyre geom size, a float [m] forces a value.
    steering : "servo" or "linkage"
        ``"servo"`` (the shipped model): one position servo per knuckle, fed exact Ackermann
        angles. ``"linkage"``: a steering-column joint ``steer`` with one servo, the knuckles
        tied to it by quartic joint equalities (built on the fly, for comparison).
    steer_feedforward : bool
        Add the velocity feed-forward ``(kv / kp) d(target)/dt`` to the steering servo
        targets.
    drive_feedforward : bool
        Add the acceleration feed-forward ``(J / kv) du1/dt`` to the drive servo target
        (``J``: the car's inertia reflected to the differential, from the mass matrix);
        removes the speed lag ``J / kv`` of the velocity servo while accelerating.
    steer_kp, steer_kv : float, optional
        Steering servo stiffness [N m/rad] and damping [N m s/rad] overrides.
    drive_kv : float, optional
        Drive velocity-servo gain override [N m s/rad].
    wheel_shape : "sphere", "ellipsoid" or "cylinder", optional
        Tyre collision geometry override (ablation).
    tyre_width : float
        Half width of the ellipsoid/cylinder tyre variants [m].
    contact_solref, contact_solimp : tuple of float, optional
        Tyre contact ``solref`` (2 values) / ``solimp`` (5 values) overrides.
    cone : "pyramidal" or "elliptic", optional
        Friction cone override.
    impratio : float, optional
        Frictional-to-normal impedance ratio override.
    noslip_iterations : int, optional
        Noslip solver iterations override.
    friction : float, optional
        Tyre sliding friction coefficient override [-].
    settle_time : float
        Duration of the settling run at construction [s].
    airborne_limit : float
        Longest time a wheel may be out of contact before the run is stopped [s].
    tilt_limit : float
        Largest chassis tilt (angle of its z axis from vertical) [rad].
    """

    model_path: str | Path | None = None
    timestep: float | None = None
    integrator: str | None = None
    noise_std: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    latency: float = 0.0
    seed: int = 0
    rolling_radius: str | float = "contact"
    steering: str = "servo"
    steer_feedforward: bool = True
    drive_feedforward: bool = True
    steer_kp: float | None = None
    steer_kv: float | None = None
    drive_kv: float | None = None
    wheel_shape: str | None = None
    tyre_width: float = 0.03
    contact_solref: tuple[float, float] | None = None
    contact_solimp: tuple[float, float, float, float, float] | None = None
    cone: str | None = None
    impratio: float | None = None
    noslip_iterations: int | None = None
    friction: float | None = None
    settle_time: float = 0.3
    airborne_limit: float = 0.1
    tilt_limit: float = math.pi / 4

    def __post_init__(self) -> None:
        if len(self.noise_std) != 4 or any(not (math.isfinite(s) and s >= 0.0)
                                          for s in self.noise_std):
            raise ConfigurationError(
                f"noise_std must be four finite non-negative standard deviations (x, y, theta,"
                f" psi), got {self.noise_std!r}"
            )
        check_finite("PhysicsConfig", latency=self.latency, settle_time=self.settle_time,
                     airborne_limit=self.airborne_limit, tilt_limit=self.tilt_limit,
                     tyre_width=self.tyre_width)
        if self.latency < 0.0:
            raise ConfigurationError(f"latency {self.latency!r} s must be >= 0")
        if self.timestep is not None and not (math.isfinite(self.timestep)
                                              and self.timestep > 0.0):
            raise ConfigurationError(f"timestep {self.timestep!r} s must be positive")
        if self.steering not in _STEERING_MODES:
            raise ConfigurationError(
                f"steering {self.steering!r} is not one of {_STEERING_MODES}")
        if self.wheel_shape is not None and self.wheel_shape not in _WHEEL_SHAPES:
            raise ConfigurationError(
                f"wheel_shape {self.wheel_shape!r} is not one of {_WHEEL_SHAPES}")
        if isinstance(self.rolling_radius, str):
            if self.rolling_radius not in _RADIUS_MODES:
                raise ConfigurationError(
                    f"rolling_radius {self.rolling_radius!r} is not one of {_RADIUS_MODES}"
                    " or a radius in metres")
        elif not (math.isfinite(self.rolling_radius) and self.rolling_radius > 0.0):
            raise ConfigurationError(
                f"rolling_radius {self.rolling_radius!r} m must be positive")
        if self.integrator is not None and self.integrator not in _INTEGRATORS:
            raise ConfigurationError(
                f"integrator {self.integrator!r} is not one of {tuple(_INTEGRATORS)}")
        if self.cone is not None and self.cone not in _CONES:
            raise ConfigurationError(f"cone {self.cone!r} is not one of {tuple(_CONES)}")
        if self.contact_solref is not None and len(self.contact_solref) != 2:
            raise ConfigurationError("contact_solref needs 2 values (timeconst, dampratio)")
        if self.contact_solimp is not None and len(self.contact_solimp) != 5:
            raise ConfigurationError("contact_solimp needs 5 values (dmin dmax width mid power)")
        if not 0.0 < self.tilt_limit < math.pi:
            raise ConfigurationError(f"tilt_limit {self.tilt_limit!r} rad must be in (0, pi)")
        if self.airborne_limit <= 0.0 or self.settle_time < 0.0:
            raise ConfigurationError("airborne_limit must be > 0 and settle_time >= 0")

    def resolved_model_path(self) -> Path:
        """The scene file this configuration loads."""
        return Path(self.model_path) if self.model_path is not None else DEFAULT_SCENE

    def physics_timestep(self) -> float:
        """The timestep this configuration runs at [s]: the override, else the MJCF's."""
        if self.timestep is not None:
            return float(self.timestep)
        path = self.resolved_model_path()
        if not path.is_file():
            raise ConfigurationError(f"MJCF scene {str(path)!r} does not exist")
        return float(mujoco.MjSpec.from_file(str(path)).option.timestep)

    def steps_per_period(self, period: float) -> int:
        """Physics steps per control period; :class:`ConfigurationError` if not integral.

        The check a scenario can run before building the plant (see :func:`control_steps`).
        """
        return control_steps(period, self.physics_timestep())


# --------------------------------------------------------------------------- model building


def _require(obj: object, kind: str, name: str, spec: mujoco.MjSpec) -> object:
    if obj is None:
        names = {"geom": spec.geoms, "joint": spec.joints, "actuator": spec.actuators,
                 "body": spec.bodies, "site": spec.sites}[kind]
        raise ConfigurationError(
            f"the model has no {kind} named {name!r}; {kind}s present:"
            f" {sorted(o.name for o in names if o.name)}"
        )
    return obj


def build_model(config: PhysicsConfig) -> mujoco.MjModel:
    """Load the scene and apply the configuration's overrides (via :class:`mujoco.MjSpec`).

    Returns
    -------
    mujoco.MjModel
        The compiled model; identical to loading the file when no override is set.
    """
    path = config.resolved_model_path()
    if not path.is_file():
        raise ConfigurationError(f"MJCF scene {str(path)!r} does not exist")
    spec = mujoco.MjSpec.from_file(str(path))
    if spec.option.integrator == mujoco.mjtIntegrator.mjINT_RK4 and config.integrator is None:
        raise ConfigurationError(
            f"{path}: integrator RK4 cannot be split into mj_step1/mj_step2; use Euler")
    if config.timestep is not None:
        spec.option.timestep = config.timestep
    if config.integrator is not None:
        spec.option.integrator = _INTEGRATORS[config.integrator]
    if config.cone is not None:
        spec.option.cone = _CONES[config.cone]
    if config.impratio is not None:
        spec.option.impratio = config.impratio
    if config.noslip_iterations is not None:
        spec.option.noslip_iterations = int(config.noslip_iterations)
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
        if config.contact_solimp is not None:
            geom.solimp = list(config.contact_solimp)
        if config.friction is not None:
            f = list(geom.friction)
            geom.friction = [config.friction, f[1], f[2]]
    for side in ("left", "right"):
        act = _require(spec.actuator(f"steer_{side}"), "actuator", f"steer_{side}", spec)
        _set_position_gains(act, config.steer_kp, config.steer_kv)
    drive = _require(spec.actuator("drive"), "actuator", "drive", spec)
    if config.drive_kv is not None:
        drive.gainprm[0] = config.drive_kv
        drive.biasprm[2] = -config.drive_kv
    if config.steering == "linkage":
        _add_linkage(spec, config)
    return spec.compile()


def _set_position_gains(act: object, kp: float | None, kv: float | None) -> None:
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
    jl = spec.joint("front_left_steer")
    inner = float(jl.range[1])
    M = ackermann.bicycle_from_left(inner, L, track)
    old = spec.actuator("steer_left")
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


# --------------------------------------------------------------------------- the plant


_TWO_PI = 2.0 * math.pi
_FAST_CARSTATE = getattr(CarState, "__slots__", None) == ("x", "y", "theta", "psi")


def _car_state(x: float, y: float, theta: float, psi: float) -> CarState:
    """``CarState(x, y, theta, psi)``, skipping its validation when the values are finite.

    ``true_state`` is called at every control instant for logging; the validated
    constructor costs half a physics step. Falls back to it whenever the values are not
    all finite (so it raises as usual) or ``CarState`` grows other fields.
    """
    if _FAST_CARSTATE and math.isfinite(x + y + theta + psi):
        obj = object.__new__(CarState)
        setattr_ = object.__setattr__
        setattr_(obj, "x", x)
        setattr_(obj, "y", y)
        setattr_(obj, "theta", theta)
        setattr_(obj, "psi", psi)
        return obj
    return CarState(x, y, theta, psi)


def _wrap(a: float) -> float:
    """Angle in [-pi, pi) [rad]."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class MujocoPlant:
    """The MuJoCo car as a :class:`~carsim.plant.Plant`.

    Parameters
    ----------
    config : PhysicsConfig, optional
        Model file, overrides, noise, latency, checks.

    Attributes
    ----------
    params : CarParams
        Wheelbase ``L`` (rear-axle site to front-axle site) and steering limit ``M`` read
        from the model.
    config : PhysicsConfig
    model : mujoco.MjModel
    data : mujoco.MjData
        Exposed for rendering and tests; :meth:`advance` assumes nobody else steps it.
    track : float
        Front track [m] (distance between the knuckle axes).
    wheel_radius : float
        Geometric tyre radius [m].
    rolling_radii : tuple of 4 float
        Effective rolling radius of each wheel, order :data:`WHEELS` [m].
    drive_radius : float
        Radius converting speed to differential rate (mean of the rear wheels') [m].
    """

    def __init__(self, config: PhysicsConfig | None = None) -> None:
        self.config = config if config is not None else PhysicsConfig()
        cfg = self.config
        m = self.model = build_model(cfg)
        d = self.data = mujoco.MjData(m)
        self.timestep = float(m.opt.timestep)
        self._linkage = cfg.steering == "linkage"
        self._latency_steps = (control_steps(cfg.latency, self.timestep, "latency")
                               if cfg.latency > 0.0 else 0)

        def need(kind: str, name: str) -> int:
            enum = {"body": mujoco.mjtObj.mjOBJ_BODY, "joint": mujoco.mjtObj.mjOBJ_JOINT,
                    "geom": mujoco.mjtObj.mjOBJ_GEOM, "site": mujoco.mjtObj.mjOBJ_SITE,
                    "sensor": mujoco.mjtObj.mjOBJ_SENSOR,
                    "actuator": mujoco.mjtObj.mjOBJ_ACTUATOR,
                    "key": mujoco.mjtObj.mjOBJ_KEY}[kind]
            i = mujoco.mj_name2id(m, enum, name)
            if i < 0:
                raise ConfigurationError(f"the model has no {kind} named {name!r}")
            return i

        self._key = need("key", "home")
        self._chassis = need("body", "chassis")
        root = m.body_jntadr[self._chassis]
        if root < 0 or m.jnt_type[root] != mujoco.mjtJoint.mjJNT_FREE:
            raise ConfigurationError("body 'chassis' must have a free joint")
        self._qroot, self._vroot = int(m.jnt_qposadr[root]), int(m.jnt_dofadr[root])
        rear, front = need("site", "rear_axle"), need("site", "front_axle")
        if m.site_bodyid[rear] != self._chassis or np.any(m.site_pos[rear] != 0.0):
            raise ConfigurationError("site 'rear_axle' must sit at the chassis body origin")
        L = float(m.site_pos[front][0] - m.site_pos[rear][0])
        kl, kr = need("body", "front_left_knuckle"), need("body", "front_right_knuckle")
        self.track = float(m.body_pos[kl][1] - m.body_pos[kr][1])
        jl, jr = need("joint", "front_left_steer"), need("joint", "front_right_steer")
        self._qk = (int(m.jnt_qposadr[jl]), int(m.jnt_qposadr[jr]))
        self._vk = (int(m.jnt_dofadr[jl]), int(m.jnt_dofadr[jr]))
        if self._linkage:
            js = need("joint", "steer")
            self._qsteer = int(m.jnt_qposadr[js])
            M = float(m.jnt_range[js][1])
        else:
            M = ackermann.bicycle_from_left(float(m.jnt_range[jl][1]), L, self.track)
        self.params = CarParams(L=L, M=M)
        self._c = ackermann.half_track_ratio(L, self.track)

        self._tyres = tuple(need("geom", f"{w}_tyre") for w in WHEELS)
        self._tyre_set = frozenset(self._tyres)
        spins = [need("joint", f"{w}_spin") for w in WHEELS]
        self._vspin = tuple(int(m.jnt_dofadr[j]) for j in spins)
        self._wheel_bodies = tuple(need("body", f"{w}_wheel") for w in WHEELS)
        self._chassis_geoms = frozenset(
            g for g in range(m.ngeom)
            if m.body_rootid[m.geom_bodyid[g]] == self._chassis and g not in self._tyre_set
            and (m.geom_contype[g] or m.geom_conaffinity[g]))
        self.wheel_radius = float(m.geom_size[self._tyres[0]][0])

        self._drive = need("actuator", "drive")
        if self._linkage:
            self._steer_acts: tuple[int, ...] = (need("actuator", "steer"),)
        else:
            self._steer_acts = (need("actuator", "steer_left"), need("actuator", "steer_right"))
        a0 = self._steer_acts[0]
        kp, kv = float(m.actuator_gainprm[a0][0]), -float(m.actuator_biasprm[a0][2])
        self._ff = kv / kp if (cfg.steer_feedforward and kp > 0.0) else 0.0

        sadr = {m.sensor(i).name: (int(m.sensor_adr[i]), int(m.sensor_dim[i]))
                for i in range(m.nsensor)}
        order = ["rear_axle_pos", "rear_axle_xaxis", "front_left_steer_pos",
                 "front_right_steer_pos"]
        for name in order + ["rear_axle_vel", "front_axle_vel", "rear_axle_gyro",
                             "rear_axle_zaxis", "differential_rate", "drive_force"]:
            if name not in sadr:
                raise ConfigurationError(
                    f"the model has no sensor named {name!r}; sensors present: {sorted(sadr)}")
        a = sadr["rear_axle_pos"][0]
        if (sadr["rear_axle_xaxis"][0] != a + 3 or sadr["front_left_steer_pos"][0] != a + 6
                or sadr["front_right_steer_pos"][0] != a + 7
                or sadr["rear_axle_zaxis"][0] != a + 8):
            raise ConfigurationError(
                "sensors rear_axle_pos, rear_axle_xaxis, front_left_steer_pos,"
                " front_right_steer_pos, rear_axle_zaxis must be declared consecutively"
                " (the measurement block)")
        self._blk = (a, a + 11)
        self._s_steer = sadr["steer_pos"][0] if self._linkage else -1
        self._s_vel = sadr["rear_axle_vel"][0]
        self._s_fvel = sadr["front_axle_vel"][0]
        self._s_gyro = sadr["rear_axle_gyro"][0]
        self._s_diff = sadr["differential_rate"][0]
        self._s_drive = sadr["drive_force"][0]
        self._s_loads = tuple(sadr[f"{w}_load"][0] for w in WHEELS if f"{w}_load" in sadr)
        self._diag_idx = (self._s_vel, self._s_fvel, self._s_gyro, self._s_diff, self._s_drive,
                          self._blk[0], self._blk[1])

        # Cached views: the per-step path touches only these.
        self._sd = d.sensordata
        self._qpos = d.qpos
        self._ctrl = d.ctrl
        self._warn = d.warning.number
        self._warn_zero = bytes(self._warn.nbytes)
        self._period_steps: dict[float, int] = {}
        self._run = self._run_linkage if self._linkage else self._run_servo
        self._cos_tilt = math.cos(cfg.tilt_limit)
        self._air_steps = max(1, int(math.floor(cfg.airborne_limit / self.timestep + 1e-9)))
        self._noise = tuple(float(s) for s in cfg.noise_std)
        self._noisy = any(s > 0.0 for s in self._noise)

        self._tau_cache: dict[int, list[float]] = {}
        self._settle()
        self._fast = (m, d, self._ctrl, self._inv_r, self._c, self._ff, self._tff, self._drive,
                      self._steer_acts[0], self._steer_acts[-1], self.params.M,
                      len(self._tyres))
        self._cmd_speed = 0.0
        self._cmd_psi = 0.0
        self.reset(CarState(0.0, 0.0, 0.0, 0.0), 0.0)

    # ------------------------------------------------------------------ calibration

    def _settle(self) -> None:
        """Let the car come to rest from ``home``; store the pose and the rolling radii."""
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, self._key)
        d.ctrl[:] = 0.0
        n = int(round(self.config.settle_time / self.timestep))
        for _ in range(n):
            mujoco.mj_step(m, d)
        mujoco.mj_forward(m, d)
        if self._warn.any():
            raise SimulationError(d.time, f"settling the car produced {self._warning_text()}")
        self._q_settled = d.qpos.copy()
        q = self._q_settled[self._qroot + 3:self._qroot + 7]
        # Remove the yaw of the settled attitude; keep its tiny pitch/roll.
        yaw = math.atan2(2.0 * (q[0] * q[3] + q[1] * q[2]), 1.0 - 2.0 * (q[2] ** 2 + q[3] ** 2))
        qy = np.array([math.cos(-0.5 * yaw), 0.0, 0.0, math.sin(-0.5 * yaw)])
        tilt = np.empty(4)
        mujoco.mju_mulQuat(tilt, qy, q)
        self._tilt_quat = tilt / np.linalg.norm(tilt)
        self._z_settled = float(self._q_settled[self._qroot + 2])
        radii = []
        geoms = d.contact.geom[:d.ncon]
        for w, g, b in zip(WHEELS, self._tyres, self._wheel_bodies, strict=True):
            rows = [i for i in range(d.ncon) if g in geoms[i]]
            if not rows:
                raise SimulationError(d.time, f"after settling, wheel {w} does not touch the floor")
            contact_z = float(np.mean([d.contact.pos[i][2] for i in rows]))
            radii.append(float(d.xpos[b][2]) - contact_z)
        rr = self.config.rolling_radius
        if rr == "contact":
            self.rolling_radii = tuple(radii)
        elif rr == "geometric":
            self.rolling_radii = (self.wheel_radius,) * 4
        else:
            self.rolling_radii = (float(rr),) * 4
        self.contact_radii = tuple(radii)
        self.drive_radius = 0.5 * (self.rolling_radii[0] + self.rolling_radii[1])
        self._inv_r = 1.0 / self.drive_radius
        # Inertia reflected to the differential: 2 T / omega_m^2 for rigid rolling straight
        # ahead at mean wheel rate omega_m = 1 (chassis speed r, wheel i at r / r_i).
        qvel = np.zeros(m.nv)
        qvel[self._vroot] = self.drive_radius
        for v, r in zip(self._vspin, self.rolling_radii, strict=True):
            qvel[v] = self.drive_radius / r
        mq = np.empty(m.nv)
        mujoco.mj_mulM(m, d, mq, qvel)
        self.drive_inertia = float(qvel @ mq)
        kv = float(m.actuator_gainprm[self._drive][0])
        self._tff = (self.drive_inertia / kv
                     if (self.config.drive_feedforward and kv > 0.0) else 0.0)
        # With an explicit actuator (Euler), the velocity reached after step k is the servo
        # target of step k - 1, and it moves the car over step k: evaluate the drive profile
        # one step early so that the velocity used over step k is u1 at its midpoint.
        implicit = m.opt.integrator in (mujoco.mjtIntegrator.mjINT_IMPLICIT,
                                        mujoco.mjtIntegrator.mjINT_IMPLICITFAST)
        self._lead = 0.0 if implicit else self.timestep

    # ------------------------------------------------------------------ Plant protocol

    def steps_per_period(self, period: float) -> int:
        """Physics steps in ``period`` [s]; raises :class:`ConfigurationError` if not integral."""
        return control_steps(period, self.timestep)

    def reset(self, state: CarState, speed: float) -> Measurement:
        """Place the car at ``state`` rolling at ``speed`` without slip.

        The chassis gets the settled height and attitude, heading ``theta``, the rear-axle
        site at ``(x, y)``, linear velocity ``speed`` along the heading and yaw rate
        ``speed tan(psi) / L``; the knuckles get their Ackermann angles of ``psi``; every
        wheel spins at its own ground speed over its rolling radius; the servos' targets
        match. Time restarts at 0 and the noise generator is re-seeded.

        Returns
        -------
        Measurement
            The first measurement (at t = 0).
        """
        check_finite("reset", speed=speed)
        M, L = self.params.M, self.params.L
        if abs(state.psi) > M:
            raise ConfigurationError(
                f"initial steering psi = {state.psi:.6g} rad exceeds the limit M = {M:.6g} rad")
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, self._key)
        d.qpos[:] = self._q_settled
        qr, vr = self._qroot, self._vroot
        d.qpos[qr:qr + 3] = (state.x, state.y, self._z_settled)
        qyaw = np.array([math.cos(0.5 * state.theta), 0.0, 0.0, math.sin(0.5 * state.theta)])
        quat = np.empty(4)
        mujoco.mju_mulQuat(quat, qyaw, self._tilt_quat)
        d.qpos[qr + 3:qr + 7] = quat
        dl, dr = self._knuckle_targets(state.psi)
        d.qpos[self._qk[0]], d.qpos[self._qk[1]] = dl, dr
        if self._linkage:
            d.qpos[self._qsteer] = state.psi
        d.qvel[:] = 0.0
        d.qvel[vr:vr + 3] = (speed * math.cos(state.theta), speed * math.sin(state.theta), 0.0)
        yaw_rate = speed * math.tan(state.psi) / L
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, quat)
        d.qvel[vr + 3:vr + 6] = rot.reshape(3, 3).T @ np.array([0.0, 0.0, yaw_rate])
        ground = ackermann.wheel_ground_speeds(speed, state.psi, L, self.track)
        for v, g, r in zip(self._vspin, ground, self.rolling_radii, strict=True):
            d.qvel[v] = g / r
        d.ctrl[:] = 0.0
        d.ctrl[self._drive] = speed * self._inv_r
        if self._linkage:
            d.ctrl[self._steer_acts[0]] = state.psi
        else:
            d.ctrl[self._steer_acts[0]], d.ctrl[self._steer_acts[1]] = dl, dr
        d.time = 0.0
        mujoco.mj_forward(m, d)

        self._nstep = 0
        self._air = [0, 0, 0, 0]
        self._airborne = False
        self._rng = np.random.default_rng(self.config.seed)
        self._cmd_speed, self._cmd_psi = float(speed), float(state.psi)
        self._last_cmd: Command | None = None
        self._last_n = 0
        blk = self._read_block()
        self._heading = state.theta + _wrap(math.atan2(blk[4], blk[3]) - state.theta)
        self._meas_theta = self._heading
        k = self._latency_steps
        if k:
            self._ring = np.tile(np.array(blk), (k + 1, 1))
        return self._measure(blk, 0)

    def advance(self, command: Command, duration: float) -> Measurement:
        """Apply ``command`` for ``duration`` [s] (an integer number of physics steps).

        Raises
        ------
        ConfigurationError
            If ``duration`` is not an integer multiple of the physics timestep.
        SimulationError
            On a MuJoCo warning, a non-finite state, a wheel airborne longer than
            ``airborne_limit``, the chassis touching the floor, or tilt above ``tilt_limit``.
        """
        n = self._period_steps.get(duration)
        if n is None:
            n = self._period_steps[duration] = control_steps(duration, self.timestep)
        self._run(command, n)
        return self._finish(command, n)

    def true_state(self) -> CarState:
        """Ground truth from ``qpos``: rear-axle midpoint, unwrapped heading, bicycle psi."""
        q = self._qpos
        qr = self._qroot
        x, y, _, qw, qx, qy, qz = q[qr:qr + 7].tolist()
        yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        h = self._heading
        theta = h + ((yaw - h + math.pi) % _TWO_PI - math.pi)
        if self._linkage:
            psi = q[self._qsteer].item()
        else:
            c = self._c
            tl, tr = math.tan(q[self._qk[0]].item()), math.tan(q[self._qk[1]].item())
            psi = 0.5 * (math.atan(tl / (1.0 + c * tl)) + math.atan(tr / (1.0 - c * tr)))
        return _car_state(x, y, theta, psi)

    def qpos(self) -> np.ndarray:
        """Copy of the model's generalized positions, shape (nq,), logged for rendering."""
        return self.data.qpos.copy()

    def diagnostics(self) -> dict[str, float]:
        """Ground-truth signals at the current instant [SI units].

        Keys
        ----
        speed, lateral_slip : forward and lateral velocity of the rear-axle site in the
            chassis frame [m/s] (lateral = violation of the rear constraint (1));
        front_slip : velocity of the front-axle midpoint across the bicycle wheel [m/s];
        yaw_rate : [rad/s]; psi, psi_cmd, steer_error : achieved / commanded steering [rad];
        speed_cmd : commanded u1 [m/s]; wheel_speed : mean rear wheel rate x r_eff [m/s];
        drive_slip : wheel_speed - speed [m/s]; drive_torque : total drive torque [N m];
        tilt : chassis tilt [rad]; min_wheel_load : smallest tyre normal force [N]
        (acceleration-stage sensors: value of the last step).
        """
        sd = self._sd.tolist()
        iv, ifv, ig, idiff, idrive, a, b = self._diag_idx
        vx, vy = sd[iv], sd[iv + 1]
        fvx, fvy = sd[ifv], sd[ifv + 1]
        blk = sd[a:b]
        if self._linkage:
            psi = sd[self._s_steer]
        else:
            c = self._c
            tl, tr = math.tan(blk[6]), math.tan(blk[7])
            psi = 0.5 * (math.atan(tl / (1.0 + c * tl)) + math.atan(tr / (1.0 - c * tr)))
        wheel = sd[idiff] * self.drive_radius
        zz = blk[10]
        cmd = self._last_cmd
        if cmd is not None:
            tau = self._last_n * self.timestep
            self._cmd_speed = cmd.u1 + tau * (cmd.p1 + 0.5 * cmd.mu1 * tau)
            pc = cmd.M * math.tanh(cmd.w + cmd.mu2 * tau)
            pm = self.params.M
            self._cmd_psi = pm if pc > pm else (-pm if pc < -pm else pc)
            self._last_cmd = None
        psi_cmd = self._cmd_psi
        out = {
            "speed": vx,
            "lateral_slip": vy,
            "front_slip": fvy * math.cos(psi) - fvx * math.sin(psi),
            "yaw_rate": sd[ig + 2],
            "psi": psi,
            "psi_cmd": psi_cmd,
            "steer_error": psi - psi_cmd,
            "speed_cmd": self._cmd_speed,
            "wheel_speed": wheel,
            "drive_slip": wheel - vx,
            "drive_torque": sd[idrive],
            "tilt": math.acos(zz if -1.0 <= zz <= 1.0 else math.copysign(1.0, zz)),
        }
        loads = self._s_loads
        if len(loads) == 4:
            out["min_wheel_load"] = min(sd[loads[0]], sd[loads[1]], sd[loads[2]], sd[loads[3]])
        return out

    # ------------------------------------------------------------------ per-step paths

    def _drive_target(self, command: Command, tff: float) -> tuple[float, float, float]:
        """Coefficients ``(c0, c1, c2)`` of the drive target ``c0 + tau (c1 + c2 tau)``.

        The target is ``u1(tau - lead) + tff u1'(tau - lead)`` of the command's speed
        profile: still a quadratic in ``tau`` [m/s, m/s^2, m/s^3].
        """
        u1, p1, hj = command.u1, command.p1, 0.5 * command.mu1
        lead = self._lead
        return (u1 - lead * (p1 - hj * lead) + tff * (p1 - 2.0 * hj * lead),
                p1 - 2.0 * hj * lead + tff * 2.0 * hj, hj)

    def _run_servo(self, command: Command, n: int) -> None:
        """Per-step loop of the two-knuckle-servo steering (plain floats, cached views)."""
        m, d, ctrl, inv_r, c, ff, tff, ia, il, ir, pmax, nw = self._fast
        step1, step2 = mujoco.mj_step1, mujoco.mj_step2
        tanh, tan, atan = math.tanh, math.tan, math.atan
        u1, p1, hj = self._drive_target(command, tff)
        w, mu2, M = command.w, command.mu2, command.M
        big = command.M > self.params.M
        Mmu2 = M * mu2
        Minv_mu2 = mu2 / M if M != 0.0 else 0.0
        ring = self._ring if self._latency_steps else None
        air = self._airborne
        for k, tau in enumerate(self._taus(n)):
            ctrl[ia] = (u1 + tau * (p1 + hj * tau)) * inv_r
            psi = M * tanh(w + mu2 * tau)
            rate = (Mmu2 - psi * psi * Minv_mu2) * ff  # (kv/kp) dpsi/dt
            if big and (psi > pmax or psi < -pmax):
                psi = pmax if psi > 0.0 else -pmax
                rate = 0.0
            t = tan(psi)
            a = 1.0 - c * t
            b = 1.0 + c * t
            s = (1.0 + t * t) * rate
            ctrl[il] = atan(t / a) + s / (a * a + t * t)
            ctrl[ir] = atan(t / b) + s / (b * b + t * t)
            step2(m, d)
            step1(m, d)
            if d.ncon != nw or air:
                air = self._check_contacts(k)
            if ring is not None:
                ring[(self._nstep + k + 1) % len(ring)] = self._sd[self._blk[0]:self._blk[1]]
        self._airborne = air

    def _run_linkage(self, command: Command, n: int) -> None:
        """Per-step loop of the steering-column (linkage) variant."""
        m, d, ctrl, inv_r, _, ff, tff, ia, isteer, _, pmax, nw = self._fast
        step1, step2 = mujoco.mj_step1, mujoco.mj_step2
        tanh = math.tanh
        u1, p1, hj = self._drive_target(command, tff)
        w, mu2, M = command.w, command.mu2, command.M
        Mmu2 = M * mu2
        Minv_mu2 = mu2 / M if M != 0.0 else 0.0
        ring = self._ring if self._latency_steps else None
        air = self._airborne
        for k, tau in enumerate(self._taus(n)):
            ctrl[ia] = (u1 + tau * (p1 + hj * tau)) * inv_r
            psi = M * tanh(w + mu2 * tau)
            rate = (Mmu2 - psi * psi * Minv_mu2) * ff
            if psi > pmax or psi < -pmax:
                psi = pmax if psi > 0.0 else -pmax
                rate = 0.0
            ctrl[isteer] = psi + rate
            step2(m, d)
            step1(m, d)
            if d.ncon != nw or air:
                air = self._check_contacts(k)
            if ring is not None:
                row = self._sd[self._blk[0]:self._blk[1]].tolist()
                row[6] = self._sd[self._s_steer].item()
                ring[(self._nstep + k + 1) % len(ring)] = row
        self._airborne = air

    def _taus(self, n: int) -> list[float]:
        """Step midpoints ``(k + 1/2) dt``, k < n, of a period [s] (cached per length)."""
        taus = self._tau_cache.get(n)
        if taus is None:
            taus = self._tau_cache[n] = [(k + 0.5) * self.timestep for k in range(n)]
        return taus

    def advance_reference(self, command: Command, duration: float) -> Measurement:
        """Plain, slow twin of :meth:`advance` (``mj_step`` + ``mj_forward``), for tests.

        Uses the :class:`Command` methods and :mod:`carsim.ackermann` directly; the fast
        path must agree with it (tests/test_physics.py).
        """
        n = control_steps(duration, self.timestep)
        m, d = self.model, self.data
        L, track, pmax = self.params.L, self.track, self.params.M
        for k in range(n):
            tau = (k + 0.5) * self.timestep
            td = tau - self._lead
            accel = command.p1 + command.mu1 * td
            d.ctrl[self._drive] = (command.speed(td) + self._tff * accel) / self.drive_radius
            psi = command.steering(tau)
            rate = command.steering_rate(tau)
            if abs(psi) > pmax:
                psi, rate = math.copysign(pmax, psi), 0.0
            if self._linkage:
                d.ctrl[self._steer_acts[0]] = psi + self._ff * rate
            else:
                dl, dr = ackermann.knuckle_angles(psi, L, track)
                rl, rr = ackermann.knuckle_rates(psi, rate, L, track)
                d.ctrl[self._steer_acts[0]] = dl + self._ff * rl
                d.ctrl[self._steer_acts[1]] = dr + self._ff * rr
            mujoco.mj_step(m, d)
        mujoco.mj_forward(m, d)
        return self._finish(command, n)

    # ------------------------------------------------------------------ helpers

    def _finish(self, command: Command, n: int) -> Measurement:
        """Checks and measurement at the end of an ``n``-step period (sensors up to date)."""
        nstep = self._nstep = self._nstep + n
        self._last_cmd = command
        self._last_n = n
        if self._warn.tobytes() != self._warn_zero:
            raise SimulationError(
                nstep * self.timestep,
                f"MuJoCo reported {self._warning_text()} during the period"
                f" ({(nstep - n) * self.timestep:g}, {nstep * self.timestep:g}] s")
        a, b = self._blk
        blk = self._sd[a:b].tolist()
        if self._linkage:
            blk[6] = self._sd[self._s_steer].item()
        if not math.isfinite(sum(blk)) or blk[10] < self._cos_tilt:
            self._check_pose(nstep * self.timestep, blk)
        h = self._heading
        h = self._heading = h + ((math.atan2(blk[4], blk[3]) - h + math.pi) % _TWO_PI
                                 - math.pi)
        k = self._latency_steps
        if k:
            s = nstep - k
            if s <= 0:
                return self._measure(self._ring[0].tolist(), 0)
            return self._measure(self._ring[s % (k + 1)].tolist(), s)
        if self._noisy:
            return self._measure(blk, nstep)
        # Fast path of _measure (no noise, no latency): the measured heading is the heading.
        self._meas_theta = h
        if self._linkage:
            psi = blk[6]
        else:
            c = self._c
            tl, tr = math.tan(blk[6]), math.tan(blk[7])
            psi = 0.5 * (math.atan(tl / (1.0 + c * tl)) + math.atan(tr / (1.0 - c * tr)))
        return Measurement(nstep * self.timestep, blk[0], blk[1], h, psi)

    def _knuckle_targets(self, psi: float) -> tuple[float, float]:
        if self._linkage:
            coef, _ = ackermann.fit_linkage_polycoef(self.params.M, self.params.L, self.track)
            left = float(np.polyval(coef[::-1], psi))
            right = float(np.polyval(ackermann.polycoef_mirror(coef)[::-1], psi))
            return left, right
        return ackermann.knuckle_angles(psi, self.params.L, self.track)

    def _clamp_psi(self, psi: float) -> float:
        M = self.params.M
        return max(-M, min(M, psi))

    def _read_block(self) -> list[float]:
        blk = self._sd[self._blk[0]:self._blk[1]].tolist()
        if self._linkage:
            blk[6] = float(self._sd[self._s_steer])
        return blk

    def _psi_of(self, blk: Sequence[float]) -> float:
        if self._linkage:
            return blk[6]
        c = self._c
        tl, tr = math.tan(blk[6]), math.tan(blk[7])
        return 0.5 * (math.atan(tl / (1.0 + c * tl)) + math.atan(tr / (1.0 - c * tr)))

    def _measure(self, blk: Sequence[float], step: int) -> Measurement:
        x, y = blk[0], blk[1]
        self._meas_theta += _wrap(math.atan2(blk[4], blk[3]) - self._meas_theta)
        theta = self._meas_theta
        psi = self._psi_of(blk)
        if self._noisy:
            e = self._rng.standard_normal(4)
            sx, sy, st, sp = self._noise
            x += sx * float(e[0])
            y += sy * float(e[1])
            theta += st * float(e[2])
            psi += sp * float(e[3])
        return Measurement(step * self.timestep, x, y, theta, psi)

    def _check_pose(self, t: float, blk: Sequence[float]) -> None:
        if not all(math.isfinite(v) for v in blk):
            raise SimulationError(t, f"non-finite sensor values {blk}")
        zz = blk[10]
        if zz < self._cos_tilt:
            raise SimulationError(
                t, f"the car is tipping over: chassis tilt {math.degrees(math.acos(zz)):.1f} deg"
                f" exceeds tilt_limit {math.degrees(self.config.tilt_limit):.1f} deg")

    def _check_contacts(self, k: int) -> bool:
        """Slow path when the contact count is unusual: track airborne wheels, chassis hits."""
        d = self.data
        geoms = d.contact.geom[:d.ncon]
        present = set(geoms.ravel().tolist())
        t = (self._nstep + k + 1) * self.timestep
        hit = present & self._chassis_geoms
        if hit:
            names = sorted(self.model.geom(g).name for g in hit)
            raise SimulationError(t, f"the chassis touches the floor (geoms {names})")
        any_air = False
        for i, g in enumerate(self._tyres):
            if g in present:
                self._air[i] = 0
            else:
                self._air[i] += 1
                any_air = True
                if self._air[i] > self._air_steps:
                    raise SimulationError(
                        t, f"wheel {WHEELS[i]} has been out of contact with the floor for"
                        f" {self._air[i] * self.timestep:.3f} s (airborne_limit"
                        f" {self.config.airborne_limit:g} s)")
        return any_air

    def _warning_text(self) -> str:
        info = self.data.warning.lastinfo
        items = [f"{mujoco.mjtWarning(i).name} x{int(n)} (last info {int(info[i])})"
                 for i, n in enumerate(self._warn) if n]
        return ("warnings " + ", ".join(items)
                + " -- non-finite or huge state (info = DOF index), or a full contact /"
                " constraint buffer (info = size); MuJoCo has reset the state")


__all__ = ["DEFAULT_SCENE", "MODELS_DIR", "WHEELS", "MujocoPlant", "PhysicsConfig",
           "build_model", "control_steps"]
