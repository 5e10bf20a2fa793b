"""Options of the MuJoCo plant (:class:`PhysicsConfig`) and where its model files live."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco

from carsim.errors import ConfigurationError, check_finite
from carsim.timing import control_steps

#: The MJCF ships inside the package (``carsim/models/``; ``models/`` at the repository root
#: links to it, for ``python -m mujoco.viewer --mjcf models/scene.xml``).
MODELS_DIR = Path(__file__).resolve().parent.parent / "models"
DEFAULT_SCENE = MODELS_DIR / "scene.xml"

#: Wheels in the order used everywhere in the plant (rear first).
WHEELS = ("rear_left", "rear_right", "front_left", "front_right")

STEERING_MODES = ("servo", "linkage")
WHEEL_SHAPES = ("sphere", "ellipsoid", "cylinder")
RADIUS_MODES = ("contact", "geometric")
INTEGRATORS = {"Euler": mujoco.mjtIntegrator.mjINT_EULER,
               "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
               "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}
CONES = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL,
         "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}

@dataclass(frozen=True, slots=True)
class PhysicsConfig:
    """Options of :class:`MujocoPlant`. ``None`` fields keep the value in the MJCF.

    Attributes
    ----------
    model_path : str or Path, optional
        Scene MJCF; default :data:`DEFAULT_SCENE` (``carsim/models/scene.xml``).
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
        tied to it by quartic joint equalities (built on the fly, for comparison; driven by
        :class:`~carsim.physics.linkage.LinkagePlant`).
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
        if self.integrator is not None and self.integrator not in INTEGRATORS:
            raise ConfigurationError(
                f"integrator {self.integrator!r} is not one of {tuple(INTEGRATORS)}")
        if self.cone is not None and self.cone not in CONES:
            raise ConfigurationError(f"cone {self.cone!r} is not one of {tuple(CONES)}")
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
        return float(load_spec(self.resolved_model_path()).option.timestep)

    def steps_per_period(self, period: float) -> int:
        """Physics steps per control period; :class:`ConfigurationError` if not integral.

        The check a scenario can run before building the plant (see :func:`control_steps`).
        """
        return control_steps(period, self.physics_timestep())


def load_spec(path: Path) -> mujoco.MjSpec:
    """Parse the MJCF scene ``path``; :class:`ConfigurationError` if missing or malformed."""
    if not path.is_file():
        raise ConfigurationError(f"MJCF scene {str(path)!r} does not exist")
    try:
        return mujoco.MjSpec.from_file(str(path))
    except ValueError as err:
        raise ConfigurationError(f"MuJoCo cannot parse {str(path)!r}: {err}") from None
