"""The MuJoCo car behind the :class:`~carsim.plant.Plant` contract (two-knuckle-servo steering).

:class:`MujocoPlant` resolves the model's components by name, settles the car
(:mod:`carsim.physics.calibration`), and per control period runs the per-step loop
(:meth:`MujocoPlant._run`), the failure checks (:mod:`carsim.physics.checks`) and the
sensor model (latency ring, heading unwrap; the noise is :mod:`carsim.sensing`'s, the one
every plant's measurement can go through). The ``"linkage"`` steering variant is
the subclass :class:`~carsim.physics.linkage.LinkagePlant`; it overrides the steering hooks
(``_bind_steering``, ``_place_steering``, ``_read_block``, ``_psi_of``, ``_sensor_psi``,
``_true_psi``) and sets ``_linkage`` (:attr:`StepViews.linkage`), which the per-step loop
branches on; it registers itself in :data:`STEERING_VARIANTS`.
The per-step loop is the plain Python reference of the compiled loop
(:mod:`carsim.fast.plant`, tested bit for bit against it); both take the actuator targets
from :mod:`carsim.physics.steps`.

The module is a little over 500 lines: the per-step loop, the per-period checks and the
sensor model share the plant's cached views and counters, and moving them behind another
object would add attribute hops to the hot path.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from carsim import ackermann
from carsim.ackermann import bicycle_angle
from carsim.errors import ConfigurationError, SimulationError, check_finite
from carsim.kinematics import CarParams, CarState
from carsim.mujoco_gl import mujoco
from carsim.physics.calibration import settle
from carsim.physics.car_spec import read_back
from carsim.physics.checks import (
    ContactWatch,
    check_pose,
    check_steering_servo,
    warning_text,
)
from carsim.physics.config import WHEELS, PhysicsConfig
from carsim.physics.model import build_model, find
from carsim.physics.steps import drive_target, linkage_targets, servo_targets
from carsim.physics.tyres import make_tyres
from carsim.plant import Command, Measurement
from carsim.sensing import Sensor
from carsim.timing import control_steps

_TWO_PI = 2.0 * math.pi
_FAST_CARSTATE = getattr(CarState, "__slots__", None) == ("x", "y", "theta", "psi")
#: Sensors declared consecutively, read as one block per period: x, y, z, heading axis
#: (3), the two knuckle angles, the chassis z axis (3). Offsets into the block: 6 and 7
#: hold the knuckles (in the linkage variant, 6 holds the steering column), 10 is the
#: vertical component of the chassis z axis.
_BLOCK = ("rear_axle_pos", "rear_axle_xaxis", "front_left_steer_pos", "front_right_steer_pos",
          "rear_axle_zaxis")
_BLOCK_OFFSETS = (0, 3, 6, 7, 8)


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


#: The subclass of each steering variant but the servo one, by ``PhysicsConfig.steering``.
#: Each variant's module registers itself (:mod:`carsim.physics` imports them all), so
#: that this module imports none of its subclasses.
STEERING_VARIANTS: dict[str, type[MujocoPlant]] = {}


class StepViews(NamedTuple):
    """What the per-step loop reads: cached MuJoCo views, indices and constants.

    Attributes
    ----------
    model, data : MjModel, MjData
    ctrl : ndarray
        ``data.ctrl``.
    inv_drive_radius : float
        [1/m].
    half_track_ratio : float
        ``c`` of the Ackermann map.
    steer_feedforward, drive_feedforward, drive_lead : float
        Servo ``kv / kp``, drive feed-forward and lead [s].
    drive, left, right : int
        Actuator ids (``left`` = ``right`` = the column servo in the linkage variant).
    steer_limit : float
        The car's ``M`` [rad].
    tyres : int
        Number of tyres (the contact count of all wheels down).
    linkage : bool
        The steering-column variant.
    """

    model: mujoco.MjModel
    data: mujoco.MjData
    ctrl: np.ndarray
    inv_drive_radius: float
    half_track_ratio: float
    steer_feedforward: float
    drive_feedforward: float
    drive_lead: float
    drive: int
    left: int
    right: int
    steer_limit: float
    tyres: int
    linkage: bool


def _wrap(a: float) -> float:
    """Angle in [-pi, pi) [rad]."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class MujocoPlant:
    """The MuJoCo car as a :class:`~carsim.plant.Plant`.

    ``MujocoPlant(config)`` with ``config.steering == "linkage"`` builds a
    :class:`~carsim.physics.linkage.LinkagePlant`.

    Parameters
    ----------
    config : PhysicsConfig, optional
        Model file, physical parameters, overrides, noise, latency, checks.
    params : CarParams, optional
        Wheelbase and steering limit to build the car to (the controller's); None keeps the
        model file's.

    Attributes
    ----------
    params : CarParams
        Wheelbase ``L`` (rear-axle site to front-axle site) and steering limit ``M`` read
        back from the compiled model (:meth:`geometry` has the rest).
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
    contact_radii : tuple of 4 float
        Measured hub height above each wheel's contact point [m].
    drive_radius : float
        Radius converting speed to differential rate (mean of the rear wheels') [m].
    drive_inertia : float
        Inertia of the car reflected to the differential [kg m^2].
    """

    _steer_acts: tuple[int, ...]
    #: The steering-column variant (set by :class:`~carsim.physics.linkage.LinkagePlant`).
    _linkage: bool = False

    def __new__(cls, config: PhysicsConfig | None = None,
                params: CarParams | None = None) -> MujocoPlant:
        if cls is MujocoPlant and config is not None:
            variant = STEERING_VARIANTS.get(config.steering)
            if variant is not None:
                return super().__new__(variant)
        return super().__new__(cls)

    def __init__(self, config: PhysicsConfig | None = None,
                 params: CarParams | None = None) -> None:
        self.config = config if config is not None else PhysicsConfig()
        cfg = self.config
        m = self.model = build_model(cfg, params)
        d = self.data = mujoco.MjData(m)
        self.timestep = float(m.opt.timestep)
        self._latency_steps = (control_steps(cfg.latency, self.timestep, "latency")
                               if cfg.latency > 0.0 else 0)

        self._key = find(m, "key", "home").id
        chassis = find(m, "body", "chassis")
        self._chassis = chassis.id
        root = int(chassis.jntadr[0])
        if root < 0 or m.joint(root).type[0] != mujoco.mjtJoint.mjJNT_FREE:
            raise ConfigurationError("body 'chassis' must have a free joint")
        self._qroot, self._vroot = int(m.joint(root).qposadr[0]), int(m.joint(root).dofadr[0])
        rear, front = find(m, "site", "rear_axle"), find(m, "site", "front_axle")
        if rear.bodyid[0] != self._chassis or np.any(rear.pos != 0.0):
            raise ConfigurationError("site 'rear_axle' must sit at the chassis body origin")
        L = float(front.pos[0] - rear.pos[0])
        kl, kr = find(m, "body", "front_left_knuckle"), find(m, "body", "front_right_knuckle")
        self.track = float(kl.pos[1] - kr.pos[1])
        jl, jr = find(m, "joint", "front_left_steer"), find(m, "joint", "front_right_steer")
        self._qk = (int(jl.qposadr[0]), int(jr.qposadr[0]))
        self._vk = (int(jl.dofadr[0]), int(jr.dofadr[0]))
        self._c = ackermann.half_track_ratio(L, self.track)
        M, self._steer_acts = self._bind_steering(L)
        self.params = CarParams(L=L, M=M)

        self._tyres = tuple(int(find(m, "geom", f"{w}_tyre").id) for w in WHEELS)
        tyre_set = frozenset(self._tyres)
        self._vspin = tuple(int(find(m, "joint", f"{w}_spin").dofadr[0]) for w in WHEELS)
        self._wheel_bodies = tuple(int(find(m, "body", f"{w}_wheel").id) for w in WHEELS)
        self._chassis_geoms = frozenset(
            g for g in range(m.ngeom)
            if m.body_rootid[m.geom_bodyid[g]] == self._chassis and g not in tyre_set
            and (m.geom_contype[g] or m.geom_conaffinity[g]))
        self.wheel_radius = float(m.geom_size[self._tyres[0]][0])

        self._drive = int(find(m, "actuator", "drive").id)
        a0 = m.actuator(self._steer_acts[0])
        kp, kv = float(a0.gainprm[0]), -float(a0.biasprm[2])
        self._ff = kv / kp if (cfg.steer_feedforward and kp > 0.0) else 0.0

        adr = {name: int(find(m, "sensor", name).adr[0]) for name in _BLOCK}
        a = adr["rear_axle_pos"]
        if any(adr[name] != a + off for name, off in zip(_BLOCK, _BLOCK_OFFSETS, strict=True)):
            raise ConfigurationError(
                "sensors " + ", ".join(_BLOCK) + " must be declared consecutively"
                " (the measurement block)")
        self._blk = (a, a + 11)
        sensor = {name: int(find(m, "sensor", name).adr[0]) for name in
                  ("rear_axle_vel", "front_axle_vel", "rear_axle_gyro", "differential_rate",
                   "drive_force")}
        names = {m.sensor(i).name for i in range(m.nsensor)}
        self._s_loads = tuple(int(m.sensor(f"{w}_load").adr[0]) for w in WHEELS
                              if f"{w}_load" in names)
        self._diag_idx = (sensor["rear_axle_vel"], sensor["front_axle_vel"],
                          sensor["rear_axle_gyro"], sensor["differential_rate"],
                          sensor["drive_force"], self._blk[0], self._blk[1])

        # Cached views: the per-step path touches only these.
        self._sd = d.sensordata
        self._qpos = d.qpos
        self._ctrl = d.ctrl
        self._warn = d.warning.number
        self._warn_zero = bytes(self._warn.nbytes)
        self._period_steps: dict[float, int] = {}
        self._cos_tilt = math.cos(cfg.tilt_limit)
        self._contacts = ContactWatch(m, d, self._tyres, self._chassis_geoms,
                                      cfg.airborne_limit)
        # The sensor model's noise (carsim.sensing); its delay is the ring of _run.
        self._sensor = Sensor(cfg.sensor)

        self._tau_cache: dict[int, list[float]] = {}
        cal = self.calibration = settle(
            m, d, cfg, key=self._key, qroot=self._qroot, vroot=self._vroot, tyres=self._tyres,
            wheel_bodies=self._wheel_bodies, vspin=self._vspin, drive=self._drive,
            wheel_radius=self.wheel_radius)
        self.rolling_radii = cal.rolling_radii
        self.contact_radii = cal.contact_radii
        self.drive_radius = cal.drive_radius
        self.drive_inertia = cal.drive_inertia
        self._inv_r = 1.0 / self.drive_radius
        # Magic-formula tyres (None: MuJoCo's contact tyres), applied in _run before mj_step2.
        self.tyres = make_tyres(m, d, cfg, self._wheel_bodies, self._vspin, self._s_loads,
                                cal.contact_radii)
        self._tff, self._lead = cal.drive_ff, cal.drive_lead
        self._fast = StepViews(m, d, self._ctrl, self._inv_r, self._c, self._ff, self._tff,
                               self._lead, self._drive, self._steer_acts[0],
                               self._steer_acts[-1], self.params.M, len(self._tyres),
                               self._linkage)
        self._cmd_speed = 0.0
        self._cmd_psi = 0.0
        self.reset(CarState(0.0, 0.0, 0.0, 0.0), 0.0)

    # ------------------------------------------------------------------ steering hooks

    def _bind_steering(self, L: float) -> tuple[float, tuple[int, ...]]:
        """The steering limit ``M`` [rad] and the steering actuator ids (wheelbase ``L`` [m])."""
        m = self.model
        acts = (int(find(m, "actuator", "steer_left").id),
                int(find(m, "actuator", "steer_right").id))
        for act, dof in zip(acts, self._vk, strict=True):
            check_steering_servo(m, self.data, self._key, act, dof)
        inner = float(m.joint("front_left_steer").range[1])
        return ackermann.bicycle_from_left(inner, L, self.track), acts

    def _place_steering(self, psi: float) -> None:
        """Knuckle positions and servo targets of a reset at steering ``psi`` [rad]."""
        d = self.data
        dl, dr = ackermann.knuckle_angles(psi, self.params.L, self.track)
        d.qpos[self._qk[0]], d.qpos[self._qk[1]] = dl, dr
        d.ctrl[self._steer_acts[0]], d.ctrl[self._steer_acts[1]] = dl, dr

    def _read_block(self) -> list[float]:
        """The measurement sensor block now, as floats (see ``_BLOCK``)."""
        return self._sd[self._blk[0]:self._blk[1]].tolist()

    def _psi_of(self, blk: Sequence[float]) -> float:
        """Bicycle steering angle [rad] of a measurement block."""
        return bicycle_angle(blk[6], blk[7], self._c)

    def _sensor_psi(self, sd: Sequence[float]) -> float:
        """Bicycle steering angle [rad] from the whole ``sensordata`` (as a list)."""
        a = self._blk[0]
        return bicycle_angle(sd[a + 6], sd[a + 7], self._c)

    def _true_psi(self, q: np.ndarray) -> float:
        """Bicycle steering angle [rad] from ``qpos`` (ground truth)."""
        return bicycle_angle(q[self._qk[0]].item(), q[self._qk[1]].item(), self._c)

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
        m, d, cal = self.model, self.data, self.calibration
        mujoco.mj_resetDataKeyframe(m, d, self._key)
        d.qpos[:] = cal.q_settled
        qr, vr = self._qroot, self._vroot
        d.qpos[qr:qr + 3] = (state.x, state.y, cal.z_settled)
        qyaw = np.array([math.cos(0.5 * state.theta), 0.0, 0.0, math.sin(0.5 * state.theta)])
        quat = np.empty(4)
        mujoco.mju_mulQuat(quat, qyaw, cal.tilt_quat)
        d.qpos[qr + 3:qr + 7] = quat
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
        self._place_steering(state.psi)
        d.time = 0.0
        mujoco.mj_forward(m, d)

        if self.tyres is not None:
            self.tyres.reset()
        self._nstep = 0
        self._contacts.reset()
        self._airborne = False
        self._sensor.reset(self.config.seed)  # read here: carsim.threads reuses plants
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
        return _car_state(x, y, theta, self._true_psi(q))

    @property
    def ideal_sensors(self) -> bool:
        """The measurement is the true state (no noise, no latency)."""
        return not self._sensor.noisy and not self._latency_steps

    def qpos(self) -> np.ndarray:
        """Copy of the model's generalized positions, shape (nq,), logged for rendering."""
        return self.data.qpos.copy()

    def geometry(self) -> dict[str, dict[str, float | str]]:
        """The car as compiled, read back from the model: ``{name: {"value", "unit"}}``
        (:func:`carsim.physics.car_spec.read_back` lists the keys)."""
        return read_back(self.model, self.params, self._steer_acts[0], self.drive_radius)

    def diagnostics(self) -> dict[str, float]:
        """Ground-truth signals at the current instant [SI units].

        Keys
        ----
        speed, lateral_slip : forward and lateral velocity of the rear-axle site [m/s]
            (lateral = violation of the rear constraint (1)): the velocity sensors hold the
            velocity that moved the car over the last step, in the chassis frame at its
            end; the sideways motion over the step is seen in the frame at its midpoint,
            half a step's rotation earlier: ``lateral_slip = v_y + h r v_x / 2``
            (``tests/test_tyres_timing.py`` checks it against the car's own poses);
        front_slip : velocity of the front-axle midpoint across the bicycle wheel [m/s];
        yaw_rate : [rad/s]; psi, psi_cmd, steer_error : achieved / commanded steering [rad];
        speed_cmd : commanded u1 [m/s]; wheel_speed : mean rear wheel rate x r_eff [m/s];
        drive_slip : wheel_speed - speed [m/s]; drive_torque : total drive torque [N m];
        tilt : chassis tilt [rad]; min_wheel_load : smallest tyre normal force [N]
        (acceleration-stage sensors: value of the last step).
        """
        sd = self._sd.tolist()
        iv, ifv, ig, idiff, idrive, a, _ = self._diag_idx
        vx, vy = sd[iv], sd[iv + 1]
        fvx, fvy = sd[ifv], sd[ifv + 1]
        psi = self._sensor_psi(sd)
        wheel = sd[idiff] * self.drive_radius
        zz = sd[a + 10]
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
            "lateral_slip": vy + 0.5 * self.timestep * sd[ig + 2] * vx,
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

    def _run(self, command: Command, n: int) -> None:
        """The per-step loop: ``n`` physics steps of ``command``'s profile, with the checks.

        At every step the actuator targets of :mod:`carsim.physics.steps` (two knuckle
        servos, or the steering column of the linkage variant), then ``mj_step2`` +
        ``mj_step1`` (the sensors are those of the new state), the contact check when the
        contact count is unusual and, with latency, the measurement block into the ring.
        """
        v = self._fast
        m, d, ctrl = v.model, v.data, v.ctrl
        step1, step2 = mujoco.mj_step1, mujoco.mj_step2
        inv_r, c, ff, pmax, nw = (v.inv_drive_radius, v.half_track_ratio,
                                  v.steer_feedforward, v.steer_limit, v.tyres)
        ia, il, ir, linkage = v.drive, v.left, v.right, v.linkage
        d0, d1, d2 = drive_target(command.u1, command.p1, command.mu1, v.drive_lead,
                                  v.drive_feedforward)
        w, mu2, M = command.w, command.mu2, command.M
        ring = self._ring if self._latency_steps else None
        air = self._airborne
        tyres = self.tyres
        for k, tau in enumerate(self._taus(n)):
            if linkage:
                ctrl[ia], ctrl[il] = linkage_targets(tau, d0, d1, d2, inv_r, M, w, mu2, ff,
                                                     pmax)
            else:
                ctrl[ia], ctrl[il], ctrl[ir] = servo_targets(tau, d0, d1, d2, inv_r, M, w,
                                                             mu2, ff, pmax, c)
            if tyres is not None:
                tyres.apply()
            step2(m, d)
            step1(m, d)
            if d.ncon != nw or air:
                air = self._check_contacts(k)
            if ring is not None:
                ring[(self._nstep + k + 1) % len(ring)] = self._read_block()
        self._airborne = air

    def _taus(self, n: int) -> list[float]:
        """Step midpoints ``(k + 1/2) dt``, k < n, of a period [s] (cached per length)."""
        taus = self._tau_cache.get(n)
        if taus is None:
            taus = self._tau_cache[n] = [(k + 0.5) * self.timestep for k in range(n)]
        return taus

    def _check_contacts(self, k: int) -> bool:
        """Slow path when the contact count is unusual (step ``k`` of the period)."""
        return self._contacts.check((self._nstep + k + 1) * self.timestep)

    # ------------------------------------------------------------------ per period

    def _finish(self, command: Command, n: int) -> Measurement:
        """Checks and measurement at the end of an ``n``-step period (sensors up to date)."""
        nstep = self._nstep = self._nstep + n
        self._last_cmd = command
        self._last_n = n
        if self._warn.tobytes() != self._warn_zero:
            raise SimulationError(
                nstep * self.timestep,
                f"MuJoCo reported {warning_text(self.data)} during the period"
                f" ({(nstep - n) * self.timestep:g}, {nstep * self.timestep:g}] s")
        blk = self._read_block()
        if not math.isfinite(sum(blk)) or blk[10] < self._cos_tilt:
            check_pose(nstep * self.timestep, blk, self._cos_tilt, self.config.tilt_limit)
        h = self._heading
        h = self._heading = h + ((math.atan2(blk[4], blk[3]) - h + math.pi) % _TWO_PI
                                 - math.pi)
        k = self._latency_steps
        if k:
            s = nstep - k
            if s <= 0:
                return self._measure(self._ring[0].tolist(), 0)
            return self._measure(self._ring[s % (k + 1)].tolist(), s)
        if self._sensor.noisy:
            return self._measure(blk, nstep)
        # Fast path of _measure (no noise, no latency): the measured heading is the heading.
        self._meas_theta = h
        return Measurement(nstep * self.timestep, blk[0], blk[1], h, self._psi_of(blk))

    def _measure(self, blk: Sequence[float], step: int) -> Measurement:
        """The sensor model (:mod:`carsim.sensing`) on a block of sensor values seen at
        physics step ``step``: the heading unwrapped, then the noise."""
        self._meas_theta += _wrap(math.atan2(blk[4], blk[3]) - self._meas_theta)
        x, y, theta, psi = self._sensor.measure(blk[0], blk[1], self._meas_theta,
                                               self._psi_of(blk))
        return Measurement(step * self.timestep, x, y, theta, psi)
