"""Options of the MuJoCo car (:class:`PhysicsConfig`) and where its model files live.

:class:`PhysicsConfig` is the one physics-options type: a scenario holds one
(``Scenario.physics``, the ``[physics]`` table of a scenario file) and
:class:`~carsim.physics.MujocoPlant` is built from it and the scenario's
:class:`~carsim.kinematics.CarParams` (wheelbase ``L``, steering limit ``M``). This module
does not import ``mujoco`` (a scenario can be built and run on the kinematic plant without
it); :mod:`carsim.physics.model` maps the names below to MuJoCo enums.

The physical parameters (:data:`PHYSICAL`) are ``None`` by default: the shipped model's value
(:data:`SHIPPED`), and then the compiled model is exactly ``carsim/models/scene.xml``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

from carsim.errors import ConfigurationError, check_finite
from carsim.sensing import DEFAULT_SENSING, SensorConfig, check_sensing
from carsim.timing import control_steps

if TYPE_CHECKING:
    import mujoco

    from carsim.kinematics import CarParams

#: The MJCF ships inside the package (``carsim/models/``; ``models/`` at the repository root
#: links to it, for ``python -m mujoco.viewer --mjcf models/scene.xml``).
MODELS_DIR = Path(__file__).resolve().parent.parent / "models"
DEFAULT_SCENE = MODELS_DIR / "scene.xml"

#: Wheels in the order used everywhere in the plant (rear first).
WHEELS = ("rear_left", "rear_right", "front_left", "front_right")

STEERING_MODES = ("servo", "linkage")
WHEEL_SHAPES = ("sphere", "ellipsoid", "cylinder")
RADIUS_MODES = ("contact", "geometric")
INTEGRATOR_NAMES = ("Euler", "implicit", "implicitfast")
CONE_NAMES = ("pyramidal", "elliptic")
#: Tyre force models: MuJoCo's friction contact (the shipped car), or the magic formula of
#: :mod:`carsim.vehicle.tyres` applied per step by :mod:`carsim.physics.tyres`.
TYRE_MODELS = ("contact", "magic_formula")
#: Relaxation length of the magic-formula tyres when unset, as a fraction of the wheel
#: radius (:attr:`PhysicsConfig.tyre_relaxation`).
RELAXATION_PER_RADIUS = 0.1

#: Physics timestep of the shipped model [s] (``<option timestep>`` of car.xml).
SHIPPED_TIMESTEP = 1e-3
#: Finest physics timestep a scenario may ask for [s]: 1000x finer than the default; a finer
#: one runs for days and leads the step count out of the float range (1e-320 overflowed).
MIN_TIMESTEP = 1e-6
#: Coarsest physics timestep [s]: the contact model is unstable long before this.
MAX_TIMESTEP = 0.1


class Bound(NamedTuple):
    """The allowed range of a physical parameter, for validation and documentation.

    ``lo < value`` when ``lo_open`` else ``lo <= value``; ``value < hi`` when ``hi_open``
    else ``value <= hi``.
    """

    unit: str
    lo: float
    hi: float
    lo_open: bool
    what: str
    hi_open: bool = False

    def text(self) -> str:
        """The range as an interval, e.g. ``(0, 5]``."""
        return (f"{'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}"
                f"{')' if self.hi_open else ']'}")

    def contains(self, value: float) -> bool:
        return ((value > self.lo if self.lo_open else value >= self.lo)
                and (value < self.hi if self.hi_open else value <= self.hi))


#: Ranges of the car's parameters (``[car]`` table, validated by the MuJoCo car build; the
#: controller's own bounds are :class:`~carsim.kinematics.CarParams`'). L: a car between a
#: toy and a bus; M: the inner wheel must stay short of 90 degrees (checked with the track).
CAR_BOUNDS: dict[str, Bound] = {
    "L": Bound("m", 0.1, 20.0, False, "wheelbase, rear-axle to front-axle midpoint"),
    "M": Bound("rad", 0.0, math.pi / 2, True, "steering limit of the bicycle angle psi",
               hi_open=True),
}

#: Physical parameters of the MuJoCo car that a scenario may set (``[physics]`` table), with
#: their units and allowed ranges. ``None`` keeps the shipped model's value.
PHYSICAL: dict[str, Bound] = {
    "track": Bound("m", 0.1, 3.0, False,
                   "front and rear track (distance between the left and right wheel centres)"),
    "wheel_radius": Bound("m", 0.02, 1.0, False,
                          "tyre radius of all four wheels (hub height above the floor)"),
    "chassis_mass": Bound("kg", 0.5, 5000.0, False,
                          "mass of the chassis body (wheels and knuckles not included)"),
    "com_height": Bound("m", 0.01, 2.0, False,
                        "height of the chassis centre of mass above the floor"),
    "friction": Bound("-", 0.01, 5.0, False,
                      "sliding friction coefficient of every tyre-floor contact"),
    "contact_timeconst": Bound("s", 0.0, 1.0, True,
                               "tyre contact stiffness as a time constant (solref[0]),"
                               " at least 2 timesteps"),
    "steer_kp": Bound("N m/rad", 0.0, 1e5, True, "steering (knuckle) servo stiffness"),
    "steer_kv": Bound("N m s/rad", 0.0, 1e3, False, "steering (knuckle) servo damping"),
    "drive_kv": Bound("N m s/rad", 0.0, 1e4, True,
                      "drive velocity-servo gain on the mean rear-wheel speed"),
    "drive_torque_limit": Bound("N m", 0.0, 1e4, True,
                                "largest total drive torque over both rear wheels"),
}

#: Further body parameters of the MuJoCo car, ``None`` (the default) keeping what
#: :mod:`carsim.physics.car_spec` builds; for building the car to a vehicle preset (a
#: CommonRoad car: its centre of mass, yaw inertia, wheel inertia and top speed).
BODY: dict[str, Bound] = {
    "chassis_com_x": Bound("m", -20.0, 20.0, False,
                           "chassis centre of mass ahead of the rear axle"),
    "chassis_yaw_inertia": Bound("kg m^2", 0.0, 1e5, True,
                                 "chassis yaw moment of inertia about its centre of mass"),
    "wheel_mass": Bound("kg", 0.0, 500.0, True,
                        "mass of each wheel; the knuckles' masses and all their inertias"
                        " scale with it"),
    "wheel_spin_inertia": Bound("kg m^2", 0.0, 100.0, True,
                                "whole spin inertia of each wheel about its axle (its spin"
                                " joint's armature set to 0)"),
    "drive_speed_limit": Bound("m/s", 0.0, 100.0, True,
                               "largest ground speed the drive servo may command"),
}

#: The shipped model's values of :data:`PHYSICAL` and of ``L``, ``M`` (tests/test_car_params.py
#: checks them against car.xml).
SHIPPED: dict[str, float] = {
    "L": 1.0, "M": math.pi / 3, "track": 0.6, "wheel_radius": 0.15, "chassis_mass": 20.0,
    "com_height": 0.2, "friction": 1.0, "contact_timeconst": 0.002, "steer_kp": 300.0,
    "steer_kv": 6.0, "drive_kv": 30.0, "drive_torque_limit": 40.0,
}


def check_bound(key: str, value: float, bound: Bound) -> None:
    """Raise :class:`ConfigurationError` naming ``key``, its unit and range if out of range."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigurationError(
            f"{key} must be a number ({bound.what}, {bound.unit}, in {bound.text()}), got"
            f" {type(value).__name__} {value!r}")
    if not (math.isfinite(value) and bound.contains(value)):
        raise ConfigurationError(
            f"{key} = {value!r} {bound.unit} is out of range: the {bound.what} must lie in"
            f" {bound.text()} {bound.unit}"
        )


@dataclass(frozen=True, slots=True)
class PhysicsConfig:
    """Options of the MuJoCo car. ``None`` fields keep the value in the MJCF.

    The car's wheelbase and steering limit are not options: they are the scenario's
    :class:`~carsim.kinematics.CarParams`, shared with the controller (see
    :func:`carsim.physics.build_model`).

    Attributes
    ----------
    model_path : str or Path, optional
        Scene MJCF (kept as a string); default :data:`DEFAULT_SCENE` (``carsim/models/scene.xml``).
    timestep : float
        Physics timestep [s] in [:data:`MIN_TIMESTEP`, :data:`MAX_TIMESTEP`], default 0.001
        (the shipped model's); always applied, also to a ``model_path`` scene. A scenario's
        control period must be a multiple of it.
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
        Seed of the noise generator, in 0 .. :data:`carsim.sensing.MAX_SEED` (re-seeded at every
        :meth:`MujocoPlant.reset`, so a run is reproducible bit for bit).
    sensing : "shared" or "physics_only"
        Which sampled runs measure through this sensor model (noise, latency, seed;
        :mod:`carsim.sensing`): ``"shared"`` (default) every one — the sampled ideal run and
        the single-track car see the MuJoCo car's noise draw for draw and its latency, so
        that the distances between them measure physics only; ``"physics_only"`` the MuJoCo
        car alone. The continuous-time ideal run is noise-free either way.
    rolling_radius : "contact", "geometric" or float
        Wheel radius used to convert speed to wheel angular speed: ``"contact"`` measures
        each wheel's effective radius (hub height above its contact point) in the settled
        pose, ``"geometric"`` uses the tyre geom size, a float [m] forces a value.
    steering : "servo" or "linkage"
        ``"servo"`` (the shipped model): one position servo per knuckle, fed exact Ackermann
        angles. ``"linkage"``: a steering-column joint ``steer`` with one servo, the knuckles
        tied to it by quartic joint equalities (built on the fly, for comparison; driven by
        :class:`~carsim.physics.linkage.LinkagePlant`).
    steer_feedforward : bool
        Add the velocity feed-forward ``(kv / kp) d(target)/dt`` to the steering servo
        targets.
    drive_feedforward : bool
        Add the acceleration feed-forward ``(J / kv) du1/dt`` to the drive servo target
        (``J``: the car's inertia reflected to the differential, from the mass matrix);
        removes the speed lag ``J / kv`` of the velocity servo while accelerating.
    track, wheel_radius, chassis_mass, com_height : float, optional
        Car body: track [m], tyre radius [m], chassis mass [kg], chassis centre-of-mass
        height above the floor [m] (:data:`PHYSICAL` gives the ranges, :data:`SHIPPED` the
        defaults; what each one moves is listed in :func:`carsim.physics.build_model`).
    steer_kp, steer_kv : float, optional
        Steering servo stiffness [N m/rad] and damping [N m s/rad] overrides.
    drive_kv : float, optional
        Drive velocity-servo gain override [N m s/rad].
    drive_torque_limit : float, optional
        Drive torque limit (total over both rear wheels) override [N m].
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
        Tyre sliding friction coefficient override [-]. The tyres have contact priority
        over the floor, so this is the coefficient of every tyre-floor contact (the floor's
        own friction never enters one).
    chassis_com_x, chassis_yaw_inertia, wheel_mass, wheel_spin_inertia, drive_speed_limit : \
float, optional
        Chassis centre of mass ahead of the rear axle [m], chassis yaw inertia about its
        centre of mass [kg m^2], each wheel's mass [kg] (knuckles scaled alike), each
        wheel's spin inertia [kg m^2], the drive's speed range [m/s] (:data:`BODY`); unset,
        what the build gives (the file's fraction of the wheelbase, the rescaled box, the
        file's 0.8 kg, the rescaled disc, the file's 6 m/s).
    tyre : "contact" or "magic_formula"
        ``"contact"`` (the shipped car): the tyres' tangential forces are MuJoCo's friction
        constraint. ``"magic_formula"``: the tyre contacts keep only their normal force
        (condim 1) and every physics step applies the combined-slip magic formula of
        :mod:`carsim.vehicle.tyres` at each contact patch (:mod:`carsim.physics.tyres`).
    tyre_preset : str
        Vehicle preset (:data:`carsim.vehicle.presets.PRESETS`) whose tyre coefficients the
        magic-formula tyres use, default ``"paper"``; ``friction``, when set, replaces its
        friction ``p_dy1`` (and scales ``p_dx1`` alike).
    tyre_relaxation : float, optional
        Relaxation length of the magic-formula tyres' slips [m]; default
        :data:`RELAXATION_PER_RADIUS` times the wheel radius.
    contact_timeconst : float, optional
        Tyre contact time constant override (``solref[0]``, damping ratio kept) [s]; at
        least twice the timestep (MuJoCo would clamp it silently). Not together with
        ``contact_solref``.
    settle_time : float
        Duration of the settling run at construction [s].
    airborne_limit : float
        Longest time a wheel may be out of contact before the run is stopped [s].
    tilt_limit : float
        Largest chassis tilt (angle of its z axis from vertical) [rad].
    """

    model_path: str | Path | None = None
    timestep: float = SHIPPED_TIMESTEP
    integrator: str | None = None
    noise_std: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    latency: float = 0.0
    seed: int = 0
    sensing: str = DEFAULT_SENSING
    rolling_radius: str | float = "contact"
    steering: str = "servo"
    steer_feedforward: bool = True
    drive_feedforward: bool = True
    track: float | None = None
    wheel_radius: float | None = None
    chassis_mass: float | None = None
    com_height: float | None = None
    steer_kp: float | None = None
    steer_kv: float | None = None
    drive_kv: float | None = None
    drive_torque_limit: float | None = None
    wheel_shape: str | None = None
    tyre_width: float = 0.03
    contact_solref: tuple[float, float] | None = None
    contact_solimp: tuple[float, float, float, float, float] | None = None
    cone: str | None = None
    impratio: float | None = None
    noslip_iterations: int | None = None
    friction: float | None = None
    contact_timeconst: float | None = None
    chassis_com_x: float | None = None
    chassis_yaw_inertia: float | None = None
    wheel_mass: float | None = None
    wheel_spin_inertia: float | None = None
    drive_speed_limit: float | None = None
    tyre: str = "contact"
    tyre_preset: str = "paper"
    tyre_relaxation: float | None = None
    settle_time: float = 0.3
    airborne_limit: float = 0.1
    tilt_limit: float = math.pi / 4

    def __post_init__(self) -> None:
        if isinstance(self.model_path, Path):  # a plain string in JSON records
            object.__setattr__(self, "model_path", str(self.model_path))
        check_finite("PhysicsConfig", timestep=self.timestep, latency=self.latency,
                     settle_time=self.settle_time, airborne_limit=self.airborne_limit,
                     tilt_limit=self.tilt_limit, tyre_width=self.tyre_width)
        if self.latency < 0.0:
            raise ConfigurationError(f"latency {self.latency!r} s must be >= 0")
        if not MIN_TIMESTEP <= self.timestep <= MAX_TIMESTEP:
            raise ConfigurationError(
                f"physics timestep {self.timestep!r} s must lie in [{MIN_TIMESTEP:g},"
                f" {MAX_TIMESTEP:g}] s (the default is 0.001 s)")
        SensorConfig(self.noise_std, self.latency, self.seed)  # checks noise_std and seed
        for table in (PHYSICAL, BODY):
            for key, bound in table.items():
                value = getattr(self, key)
                if value is not None:
                    check_bound(f"physics.{key}", value, bound)
        tc = self.contact_timeconst
        if tc is not None and tc < 2.0 * self.timestep:
            raise ConfigurationError(
                f"physics.contact_timeconst = {tc!r} s is below twice the timestep"
                f" ({2.0 * self.timestep:g} s), where MuJoCo clamps it; use at least"
                f" {2.0 * self.timestep:g} s or a smaller timestep")
        if tc is not None and self.contact_solref is not None:
            raise ConfigurationError(
                "physics.contact_timeconst and contact_solref both set the tyre contact time"
                " constant; give one of them")
        self._check_tyre()
        check_sensing(self.sensing)
        if self.steering not in STEERING_MODES:
            raise ConfigurationError(
                f"steering {self.steering!r} is not one of {STEERING_MODES}")
        if self.wheel_shape is not None and self.wheel_shape not in WHEEL_SHAPES:
            raise ConfigurationError(
                f"wheel_shape {self.wheel_shape!r} is not one of {WHEEL_SHAPES}")
        if isinstance(self.rolling_radius, str):
            if self.rolling_radius not in RADIUS_MODES:
                raise ConfigurationError(
                    f"rolling_radius {self.rolling_radius!r} is not one of {RADIUS_MODES}"
                    " or a radius in metres")
        elif not (math.isfinite(self.rolling_radius) and self.rolling_radius > 0.0):
            raise ConfigurationError(
                f"rolling_radius {self.rolling_radius!r} m must be positive")
        if self.integrator is not None and self.integrator not in INTEGRATOR_NAMES:
            raise ConfigurationError(
                f"integrator {self.integrator!r} is not one of {INTEGRATOR_NAMES}")
        if self.cone is not None and self.cone not in CONE_NAMES:
            raise ConfigurationError(f"cone {self.cone!r} is not one of {CONE_NAMES}")
        if self.contact_solref is not None and len(self.contact_solref) != 2:
            raise ConfigurationError("contact_solref needs 2 values (timeconst, dampratio)")
        if self.contact_solimp is not None and len(self.contact_solimp) != 5:
            raise ConfigurationError("contact_solimp needs 5 values (dmin dmax width mid power)")
        if not 0.0 < self.tilt_limit < math.pi:
            raise ConfigurationError(f"tilt_limit {self.tilt_limit!r} rad must be in (0, pi)")
        if self.airborne_limit <= 0.0 or self.settle_time < 0.0:
            raise ConfigurationError("airborne_limit must be > 0 and settle_time >= 0")

    @property
    def sensor(self) -> SensorConfig:
        """The sensor model of ``noise_std``, ``latency`` and ``seed`` (:mod:`carsim.sensing`)."""
        return SensorConfig(self.noise_std, self.latency, self.seed)

    def _check_tyre(self) -> None:
        from carsim.vehicle.presets import PRESETS

        if self.tyre not in TYRE_MODELS:
            raise ConfigurationError(
                f"physics.tyre = {self.tyre!r} is not one of {', '.join(TYRE_MODELS)}")
        if self.tyre_preset not in PRESETS:
            raise ConfigurationError(
                f"physics.tyre_preset = {self.tyre_preset!r} is not a vehicle preset; known:"
                f" {', '.join(PRESETS)}")
        if self.tyre_relaxation is not None:
            check_bound("physics.tyre_relaxation", self.tyre_relaxation, Bound(
                "m", 0.0, 10.0, True, "relaxation length of the magic-formula tyres"))

    def resolved_model_path(self) -> Path:
        """The scene file this configuration loads."""
        return Path(self.model_path) if self.model_path is not None else DEFAULT_SCENE

    def physics_timestep(self) -> float:
        """The timestep this configuration runs at [s]."""
        return float(self.timestep)

    def steps_per_period(self, period: float) -> int:
        """Physics steps per control period; :class:`ConfigurationError` if not integral.

        The check a scenario can run before building the plant (see :func:`control_steps`).
        """
        return control_steps(period, self.physics_timestep())

    def check_car(self, params: CarParams) -> None:
        """Check that the MuJoCo car can be built to ``params`` (before any MuJoCo work).

        ``L`` and ``M`` within :data:`CAR_BOUNDS`, and the inner front wheel short of 90
        degrees at full lock: ``W tan(M) < 2 L`` with this configuration's track ``W``
        (the shipped 0.6 m when unset; a ``model_path`` scene's own track is checked when
        it is built).

        Raises
        ------
        ConfigurationError
            Naming the key, its unit and the allowed range.
        """
        check_bound("car.L", params.L, CAR_BOUNDS["L"])
        check_bound("car.M", params.M, CAR_BOUNDS["M"])
        if self.model_path is None or self.track is not None:
            track = self.track if self.track is not None else SHIPPED["track"]
            check_ackermann(params.L, params.M, track)


def check_ackermann(L: float, M: float, track: float) -> None:
    """Raise unless steering to ``M`` [rad] keeps the inner wheel short of 90 degrees.

    The inner wheel's angle ``atan(tan M / (1 - (W / 2L) tan M))`` exists for
    ``W tan(M) < 2 L``; at 89 degrees the car turns about a point inside its own track.
    """
    limit = math.atan(2.0 * L / track)
    if not limit > M:
        raise ConfigurationError(
            f"car.M = {M!r} rad is beyond what the Ackermann steering of a car with"
            f" car.L = {L!r} m and physics.track = {track!r} m allows: the inner wheel would"
            f" reach 90 degrees at atan(2 L / W) = {limit:.6g} rad; lower car.M, lower"
            " physics.track or lengthen car.L")


def load_spec(path: Path) -> mujoco.MjSpec:
    """Parse the MJCF scene ``path``; :class:`ConfigurationError` if missing or malformed."""
    from carsim.mujoco_gl import mujoco

    if not path.is_file():
        raise ConfigurationError(f"MJCF scene {str(path)!r} does not exist")
    try:
        return mujoco.MjSpec.from_file(str(path))
    except ValueError as err:
        raise ConfigurationError(f"MuJoCo cannot parse {str(path)!r}: {err}") from None
