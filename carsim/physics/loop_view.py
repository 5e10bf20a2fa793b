"""What a compiled closed loop needs of a :class:`MujocoPlant`: its constants and its run state.

:mod:`carsim.fast` transcribes the plant's per-step and per-period code over arrays. It reads
the plant only through this module: :func:`loop_constants` (indices, gains and limits, fixed
once the plant is built), :func:`loop_state` / :func:`restore_loop_state` (the counters and
filters a run advances, read after :meth:`MujocoPlant.reset` and written back after the
run, so that the plant object ends as the Python loop would leave it) and
:func:`draw_noise`. The private fields these read live in :mod:`carsim.physics.plant`,
:mod:`~carsim.physics.linkage` and :mod:`~carsim.physics.calibration`: a change there
is seen here, in the same package, by the type checker and the tests, not in
:mod:`carsim.fast`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from carsim.physics.plant import MujocoPlant
from carsim.plant import Command


@dataclass(frozen=True)
class LoopConstants:
    """The fixed quantities of a plant's per-step and per-period code.

    Sensor entries are ``sensordata`` addresses, joints ``qpos`` addresses, actuators and
    geoms ids.

    Attributes
    ----------
    timestep : float
        Physics timestep [s].
    inv_drive_radius : float
        1 / drive radius [1/m] (speed to differential rate).
    drive_radius : float
        [m].
    half_track_ratio : float
        ``track / (2 L)`` of the Ackermann map.
    steer_feedforward : float
        Servo velocity feed-forward ``kv / kp`` [s] (0 when off).
    drive_feedforward, drive_lead : float
        Drive target feed-forward and lead [s] (calibration).
    steer_limit : float
        The car's steering limit ``M`` [rad].
    cos_tilt_limit : float
        Cosine of the tilt limit.
    noise_std : tuple of 4 float
        Measurement noise of x, y [m], theta, psi [rad].
    noisy : bool
        Any noise at all.
    latency_steps : int
        Measurement latency [physics steps].
    drive_actuator : int
    steer_actuators : tuple of int
        (left, right) knuckle servos, or (column,) for the linkage variant.
    tyres : tuple of 4 int
        Tyre geoms, order :data:`carsim.physics.WHEELS`.
    chassis_geoms : tuple of int
        Geoms whose contact means the chassis touches something.
    airborne_steps : int
        Steps a wheel may be airborne before the run fails.
    root_qpos : int
        The chassis free joint.
    knuckle_qpos : tuple of 2 int
        Left and right knuckle joints.
    block : int
        First entry of the 11-value measurement block (see ``carsim.physics.plant``).
    rear_velocity, front_velocity, gyro, differential_rate, drive_force : int
        Diagnostic sensors.
    wheel_loads : tuple of int
        Wheel load sensors (none, or one per wheel).
    linkage : bool
        The steering-column variant.
    column_qpos, column_sensor : int
        The steering column's joint and ``jointpos`` sensor (linkage only, else -1).
    """

    timestep: float
    inv_drive_radius: float
    drive_radius: float
    half_track_ratio: float
    steer_feedforward: float
    drive_feedforward: float
    drive_lead: float
    steer_limit: float
    cos_tilt_limit: float
    noise_std: tuple[float, float, float, float]
    noisy: bool
    latency_steps: int
    drive_actuator: int
    steer_actuators: tuple[int, ...]
    tyres: tuple[int, ...]
    chassis_geoms: tuple[int, ...]
    airborne_steps: int
    root_qpos: int
    knuckle_qpos: tuple[int, int]
    block: int
    rear_velocity: int
    front_velocity: int
    gyro: int
    differential_rate: int
    drive_force: int
    wheel_loads: tuple[int, ...]
    linkage: bool
    column_qpos: int
    column_sensor: int


@dataclass
class LoopState:
    """What a run advances in a plant, between :meth:`MujocoPlant.reset` and its end.

    Attributes
    ----------
    step : int
        Physics steps since the reset.
    heading : float
        Unwrapped heading of the sensors [rad].
    measured_heading : float
        Unwrapped heading of the sensor model (noise and latency included) [rad].
    commanded_speed, commanded_steering : float
        The last command's speed [m/s] and (clamped) steering angle [rad] at the end of its
        period, as the diagnostics report them.
    airborne : bool
        A wheel was airborne at the last step.
    air_steps : list of 4 int
        Consecutive airborne steps per wheel.
    latency_ring : ndarray, shape (latency_steps + 1, 11), or None
        The measurement blocks of the last steps (latency only).
    last_command : Command or None
        The command of the last period, and ``last_steps`` its length [steps].
    last_steps : int
    """

    step: int
    heading: float
    measured_heading: float
    commanded_speed: float
    commanded_steering: float
    airborne: bool
    air_steps: list[int]
    latency_ring: np.ndarray | None
    last_command: Command | None
    last_steps: int


def loop_constants(plant: MujocoPlant) -> LoopConstants:
    """The :class:`LoopConstants` of ``plant``."""
    p = plant
    iv, ifv, ig, idiff, idrive, _, _ = p._diag_idx
    linkage = p.config.steering == "linkage"
    noise = p._sensor.noise_std
    return LoopConstants(
        timestep=p.timestep, inv_drive_radius=p._inv_r, drive_radius=p.drive_radius,
        half_track_ratio=p._c, steer_feedforward=p._ff, drive_feedforward=p._tff,
        drive_lead=p._lead, steer_limit=p.params.M, cos_tilt_limit=p._cos_tilt,
        noise_std=(noise[0], noise[1], noise[2], noise[3]), noisy=p._sensor.noisy,
        latency_steps=p._latency_steps, drive_actuator=p._drive,
        steer_actuators=tuple(p._steer_acts), tyres=tuple(p._tyres),
        chassis_geoms=tuple(sorted(p._chassis_geoms)),
        airborne_steps=p._contacts.limit_steps, root_qpos=p._qroot,
        knuckle_qpos=(p._qk[0], p._qk[1]), block=p._blk[0], rear_velocity=iv,
        front_velocity=ifv, gyro=ig, differential_rate=idiff, drive_force=idrive,
        wheel_loads=tuple(p._s_loads), linkage=linkage,
        column_qpos=int(getattr(p, "_qsteer", -1)) if linkage else -1,
        column_sensor=int(getattr(p, "_s_steer", -1)) if linkage else -1)


def loop_state(plant: MujocoPlant) -> LoopState:
    """The run state of ``plant`` now (copies: changing it does not change the plant)."""
    p = plant
    return LoopState(
        step=p._nstep, heading=p._heading, measured_heading=p._meas_theta,
        commanded_speed=p._cmd_speed, commanded_steering=p._cmd_psi, airborne=p._airborne,
        air_steps=list(p._contacts.air),
        latency_ring=p._ring.copy() if p._latency_steps else None,
        last_command=p._last_cmd, last_steps=p._last_n)


def restore_loop_state(plant: MujocoPlant, state: LoopState) -> None:
    """Write a run's final :class:`LoopState` back into ``plant``."""
    p = plant
    p._nstep = state.step
    p._heading = state.heading
    p._meas_theta = state.measured_heading
    p._cmd_speed, p._cmd_psi = state.commanded_speed, state.commanded_steering
    p._airborne = state.airborne
    p._contacts.air = list(state.air_steps)
    if p._latency_steps and state.latency_ring is not None:
        p._ring = state.latency_ring
    p._last_cmd = state.last_command
    p._last_n = state.last_steps


def draw_noise(plant: MujocoPlant, count: int) -> np.ndarray:
    """The next ``count`` draws of the plant's noise generator, shape (count, 4).

    The same stream as ``count`` measurements taking 4 standard normals each.
    """
    return plant._sensor.draw(count)


__all__ = ["LoopConstants", "LoopState", "draw_noise", "loop_constants", "loop_state",
           "restore_loop_state"]
