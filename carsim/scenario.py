"""Scenarios: everything a closed-loop run needs, and the registry of built-in ones."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

from carsim.controller import (
    PAPER_CIRCLE_GAINS,
    PAPER_PARKING_GAINS,
    DFLController,
    Gains,
    SingularityPolicy,
    WSource,
    check_reference,
)
from carsim.controllers import DFL_KIND, ControllerSpec, PythonController
from carsim.errors import ConfigurationError, check_finite
from carsim.kinematics import CarParams, CarState, w_from_steering
from carsim.metric_names import check_tolerance_names
from carsim.outputs import check_report_name
from carsim.physics.config import PhysicsConfig
from carsim.references import (
    CircleReference,
    FigureEightReference,
    LaneChangeReference,
    ParkingReference,
    Reference,
    ShuttleReference,
    WaypointReference,
)
from carsim.roster import parse_plants
from carsim.timing import control_steps
from carsim.vehicle.options import SingleTrackConfig
from carsim.vehicle.params import VehicleParams

#: Longest description [characters]: it is a one-line title (10 MB hung matplotlib).
MAX_DESCRIPTION_LENGTH = 300
#: Most control periods in one run: far above any memory budget, so the check of
#: :mod:`carsim.preflight` speaks first; this one only keeps the count finite.
MAX_PERIODS = 10**9


def fitted_steady_window(window: float | None, horizon: float) -> float | None:
    """A base scenario's steady window for a new ``horizon`` [s]: kept if it fits, else None.

    None means the default window (the last quarter of the horizon).
    """
    if window is not None and isinstance(horizon, int | float) and window > horizon:
        return None
    return window


#: How far a vehicle's l_f + l_r may differ from the scenario's wheelbase [m]: rounding of
#: the axle distances of a published preset.
VEHICLE_L_TOL = 1e-12

@dataclass(frozen=True)
class Scenario:
    """One closed-loop experiment, run the same way through every plant.

    Attributes
    ----------
    name, description : str
        Identifier and one-line description.
    reference : Reference
        Desired trajectory of the rear-axle midpoint.
    gains : Gains
        Hurwitz coefficients of the error dynamics.
    initial : CarState
        Initial configuration ``(x, y, theta, psi)``.
    u1, p1 : float
        Initial compensator state: speed [m/s] (nonzero) and acceleration [m/s^2].
    horizon : float
        Length of the run [s].
    control_period : float
        Sampled-data control period [s].
    params : CarParams
        Wheelbase and steering limit, shared by the controller and both plants (the
        MuJoCo car is built to them).
    policy : SingularityPolicy
        Behaviour where the decoupling matrix is singular.
    w_source : {"integrator", "measured"}
        Where the controller's steering coordinate comes from (see DFLController).
    physics : PhysicsConfig
        MuJoCo car: physical parameters and plant options.
    tolerances : dict[str, float]
        Upper bounds on metrics that ``carsim validate`` checks, by metric name.
    steady_window : float or None
        Length of the final window over which the steady-state error is taken [s]; None
        means the last quarter of the horizon.
    plants : tuple of str or None
        The plants a run goes through when the caller names none (scenario files'
        ``plant = [...]``; :func:`carsim.roster.parse_plants`); None: ``both``.
    vehicle : VehicleParams or None
        The car of the dynamic plants (``[car] preset``; :mod:`carsim.vehicle.presets`);
        None: the ``paper`` preset (the shipped MuJoCo car). Its wheelbase is ``params.L``.
    single_track : SingleTrackConfig
        How the single-track plant is simulated (``[single_track]``).
    control : ControllerSpec
        The controller the runs use (``[controller]``; :mod:`carsim.controllers`): by
        default ``dfl``, the paper's law with ``gains``, ``policy`` and ``w_source``.
    """

    name: str
    description: str
    reference: Reference
    gains: Gains
    initial: CarState
    u1: float
    horizon: float
    p1: float = 0.0
    control_period: float = 0.01
    params: CarParams = field(default_factory=CarParams)
    policy: SingularityPolicy = field(default_factory=SingularityPolicy)
    w_source: WSource = "integrator"
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    tolerances: dict[str, float] = field(default_factory=dict)
    steady_window: float | None = None
    plants: tuple[str, ...] | None = None
    vehicle: VehicleParams | None = None
    single_track: SingleTrackConfig = field(default_factory=SingleTrackConfig)
    control: ControllerSpec = field(default_factory=ControllerSpec)

    @property
    def steady_seconds(self) -> float:
        """Length of the steady-state window [s]."""
        return self.horizon / 4 if self.steady_window is None else self.steady_window

    def __post_init__(self) -> None:
        check_report_name(self.name)
        if not isinstance(self.description, str):
            raise ConfigurationError(f"scenario {self.name!r}: description must be a string")
        if len(self.description) > MAX_DESCRIPTION_LENGTH:
            raise ConfigurationError(
                f"scenario {self.name!r}: description is {len(self.description)} characters"
                f" long; at most {MAX_DESCRIPTION_LENGTH} (it is the plots' title)")
        if self.plants is not None:
            object.__setattr__(self, "plants",
                               parse_plants(self.plants, f"scenario {self.name!r}: plant"))
        if self.vehicle is not None and abs(self.vehicle.L - self.params.L) > VEHICLE_L_TOL:
            raise ConfigurationError(
                f"scenario {self.name!r}: the vehicle {self.vehicle.name!r} has wheelbase"
                f" l_f + l_r = {self.vehicle.L!r} m but [car] L = {self.params.L!r} m; set l_f"
                " and l_r (not L) to change a preset's wheelbase")
        if not isinstance(self.control, ControllerSpec):
            raise ConfigurationError(
                f"scenario {self.name!r}: control must be a carsim.controllers.ControllerSpec,"
                f" got {type(self.control).__name__}")
        check_reference(self.reference)
        check_finite(f"scenario {self.name!r}", u1=self.u1, p1=self.p1, horizon=self.horizon,
                     control_period=self.control_period)
        w_from_steering(self.initial.psi, self.params.M)
        if abs(self.u1) < self.policy.min_speed:
            raise ConfigurationError(
                f"scenario {self.name!r}: initial speed u1(0) = {self.u1} m/s makes the"
                " decoupling matrix singular (det rho = beta*u1^2 = 0). Start moving: set a"
                " nonzero u1, e.g. 0.1 m/s (negative to start backing up)."
            )
        if self.steady_window is not None and not 0 < self.steady_window <= self.horizon:
            raise ConfigurationError(
                f"scenario {self.name!r}: steady_window {self.steady_window} s must lie in"
                f" (0, horizon = {self.horizon}]"
            )
        if self.horizon <= 0 or self.control_period <= 0:
            raise ConfigurationError(
                f"scenario {self.name!r}: horizon and control_period must be > 0"
            )
        t0, t1 = self.reference.t_range
        if t0 > 0.0 or t1 < self.horizon:
            raise ConfigurationError(
                f"scenario {self.name!r}: reference is defined on [{t0}, {t1}] s but the run"
                f" needs [0, {self.horizon}] s; shorten the horizon or extend the reference"
            )
        if self.control_period > self.horizon:
            raise ConfigurationError(
                f"scenario {self.name!r}: control period {self.control_period:g} s is longer"
                f" than the horizon {self.horizon:g} s")
        if self.horizon / self.control_period > MAX_PERIODS:
            raise ConfigurationError(
                f"scenario {self.name!r}: horizon / control period ="
                f" {self.horizon / self.control_period:.3g} periods; at most {MAX_PERIODS:g}")
        if self.physics.latency >= self.horizon:
            raise ConfigurationError(
                f"scenario {self.name!r}: latency {self.physics.latency:g} s must be shorter"
                f" than the horizon {self.horizon:g} s")
        try:
            control_steps(self.control_period, self.physics.timestep)
            if self.physics.latency > 0:
                control_steps(self.physics.latency, self.physics.timestep, what="latency")
            self.physics.check_car(self.params)
        except ConfigurationError as exc:
            raise ConfigurationError(f"scenario {self.name!r}: {exc}") from None
        if not isinstance(self.tolerances, dict):
            raise ConfigurationError(f"scenario {self.name!r}: tolerances must be a dict")
        check_tolerance_names(f"scenario {self.name!r}", self.tolerances,
                              self.reference.goal is not None)

    def controller(self) -> DFLController | PythonController:
        """A fresh controller for this scenario, as the closed loops drive it.

        The paper's law (``control.kind == "dfl"``) is the :class:`DFLController` itself,
        which the compiled loops run; any other kind is built from ``control`` and wrapped
        in a :class:`~carsim.controllers.PythonController`.
        """
        if self.control.kind == DFL_KIND:
            return DFLController(self.params, self.gains, self.reference, self.policy,
                                 self.w_source)
        return PythonController(self.control.build(), self, self.policy.steering_margin)

    def with_(self, **changes: Any) -> Scenario:
        """A copy with some fields changed (validated again).

        A new, shorter ``horizon`` drops a ``steady_window`` that no longer fits (back to
        the default, the last quarter), unless ``steady_window`` is changed too.
        """
        if "steady_window" not in changes:
            horizon = changes.get("horizon", self.horizon)
            changes["steady_window"] = fitted_steady_window(self.steady_window, horizon)
        return replace(self, **changes)


# -- built-in scenarios -----------------------------------------------------------------

def paper_parking() -> Scenario:
    """Simulation 4.1 of the paper, parameters (30)."""
    return Scenario(
        name="parking",
        description="paper Sim. 4.1: point-to-point parking from (1, 10) to the origin, 100 s",
        reference=ParkingReference(x0=1.0, y0=10.0, x_goal=0.0, y_goal=0.0, r1=0.15, r2=0.20),
        gains=PAPER_PARKING_GAINS,
        initial=CarState(1.0, 10.0, 0.0, 0.0), u1=0.4, p1=0.0, horizon=100.0,
        policy=SingularityPolicy(goal_tolerance=0.01),
        tolerances={"physics_final_goal_distance": 0.01, "max_error_difference": 0.02,
                    "max_trajectory_distance": 0.02},
    )


def paper_circle() -> Scenario:
    """Simulation 4.2 of the paper, parameters (32)."""
    return Scenario(
        name="circle",
        description="paper Sim. 4.2: circle R = 15 m at 0.017 rad/s from (2, 3), 400 s",
        reference=CircleReference(R=15.0, omega=0.017),
        gains=PAPER_CIRCLE_GAINS,
        initial=CarState(2.0, 3.0, 0.0, 0.0), u1=0.5, p1=0.0, horizon=400.0,
        steady_window=100.0,
        tolerances={"physics_steady_error": 0.01, "max_error_difference": 0.02,
                    "max_trajectory_distance": 0.02},
    )


_FAST_GAINS = Gains.from_poles((-0.5, -0.6, -0.7), (-0.5, -0.6, -0.7))


def figure_eight() -> Scenario:
    """A lemniscate at walking pace, with a start off the path."""
    ref = FigureEightReference(a=6.0, omega=0.05)
    s0 = ref.sample(0.0)
    return Scenario(
        name="figure_eight",
        description="figure-eight (lemniscate) of half-width 6 m, one lap in 126 s",
        reference=ref, gains=_FAST_GAINS,
        initial=CarState(s0.x - 0.5, s0.y - 0.5, math.atan2(s0.vy, s0.vx), 0.0),
        u1=0.3, horizon=130.0,
        tolerances={"physics_steady_error": 0.02, "max_trajectory_distance": 0.02},
    )


def lane_change() -> Scenario:
    """A 3 m lane change at 1 m/s."""
    return Scenario(
        name="lane_change",
        description="lane change: 3 m sideways at 1 m/s, centred at t = 20 s",
        reference=LaneChangeReference(speed=1.0, offset=3.0, t_change=20.0, duration=8.0),
        gains=_FAST_GAINS,
        initial=CarState(-1.0, 0.3, 0.0, 0.0), u1=0.8, horizon=40.0,
        tolerances={"physics_steady_error": 0.02, "max_trajectory_distance": 0.02},
    )


def waypoints() -> Scenario:
    """A quintic spline through user waypoints."""
    pts = [(0.0, 0.0), (4.0, 1.0), (8.0, 4.0), (10.0, 8.0), (8.0, 12.0), (4.0, 13.0),
           (0.0, 12.0)]
    ref = WaypointReference.from_waypoints(pts, speed=0.5)
    return Scenario(
        name="waypoints",
        description="quintic spline through 7 waypoints at about 0.5 m/s",
        reference=ref, gains=_FAST_GAINS,
        initial=CarState(-0.3, 0.2, 0.2, 0.0), u1=0.4,
        horizon=float(math.floor(ref.t_range[1])),
        tolerances={"physics_steady_error": 0.02, "max_trajectory_distance": 0.02},
    )


def shuttle() -> Scenario:
    """Forward, stop, reverse: crosses u1 = 0 on purpose, under the coasting policy."""
    ref = ShuttleReference()
    s0 = ref.sample(0.0)
    return Scenario(
        name="shuttle",
        description="reverse manoeuvre: drive forward, stop, back up (u1 = 0 crossed, coast)",
        reference=ref, gains=_FAST_GAINS,
        initial=CarState(s0.x, s0.y + 0.2, math.atan2(s0.vy, s0.vx), 0.0),
        u1=math.hypot(s0.vx, s0.vy), horizon=60.0,
        policy=SingularityPolicy(min_speed=0.02, on_zero_speed="coast"),
        tolerances={"max_trajectory_distance": 0.02},
    )


SCENARIOS: dict[str, Callable[[], Scenario]] = {
    "parking": paper_parking,
    "circle": paper_circle,
    "figure_eight": figure_eight,
    "lane_change": lane_change,
    "waypoints": waypoints,
    "shuttle": shuttle,
}


def get_scenario(name: str) -> Scenario:
    """The built-in scenario ``name``; the error lists the known ones."""
    try:
        return SCENARIOS[name]()
    except KeyError:
        raise ConfigurationError(
            f"unknown scenario {name!r}; known: {', '.join(SCENARIOS)}"
        ) from None
