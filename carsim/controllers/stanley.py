"""Stanley: heading error plus the arctangent of the front axle's cross-track error.

G. M. Hoffmann, C. J. Tomlin, M. Montemerlo and S. Thrun, "Autonomous Automobile
Trajectory Tracking for Off-Road Driving: Controller Design, Experimental Validation and
Racing", American Control Conference, 2007, eq. (1) with the softening constant of its
Sec. IV (S. Thrun et al., "Stanley: The Robot that Won the DARPA Grand Challenge", J. Field
Robotics 23(9), 2006):

    delta = psi(t) + atan(k e(t) / (k_soft + v(t)))

``psi`` the heading of the path at the point nearest the front axle relative to the car's,
``e`` the front axle's cross-track error (signed so that the term steers back onto the
path: ``e = -cross_track`` with ``cross_track`` > 0 left of the path), ``v`` the speed.
Here the path is the one the front axle traces when the rear axle follows the reference
(``L`` ahead along its heading), so that a car on the reference has ``e = 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

from carsim.controllers.base import Drive, ScenarioView
from carsim.controllers.path import PathTable, speed_command, wrap
from carsim.errors import ConfigurationError, check_finite
from carsim.plant import Measurement


@dataclass
class Stanley:
    """The Stanley law (Hoffmann et al. 2007) with the shared speed loop.

    Parameters
    ----------
    k : float
        Cross-track gain [1/s], > 0.
    k_soft : float
        Softening speed [m/s], > 0 (keeps the law finite at standstill).
    speed_gain : float
        Gain on the along-track error of the speed loop [1/s].
    window : float
        Time window of the nearest-point search [s] (see :class:`PurePursuit`).
    """

    #: Each parameter's dimension ``(a, b)``: m^a s^b (:meth:`ControllerSpec.scaled`).
    SCALING: ClassVar[dict[str, tuple[int, int]]] = {
        "k": (0, -1), "k_soft": (1, -1), "speed_gain": (0, -1), "window": (0, 1)}

    k: float = 1.0
    k_soft: float = 1.0
    speed_gain: float = 0.5
    window: float = 10.0
    _path: PathTable | None = field(init=False, default=None, repr=False)
    _scenario: ScenarioView | None = field(init=False, default=None, repr=False)
    _log: dict[str, float] = field(init=False, default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        check_finite("stanley", k=self.k, k_soft=self.k_soft, speed_gain=self.speed_gain,
                     window=self.window)
        if self.k <= 0 or self.k_soft <= 0 or self.window <= 0:
            raise ConfigurationError("stanley: k, k_soft and window must be > 0")

    def reset(self, scenario: ScenarioView, first: Measurement) -> None:
        """Tabulate the front axle's path over the horizon."""
        self._scenario = scenario
        self._path = PathTable.of_reference(scenario.reference, scenario.horizon,
                                            front=scenario.params.L)

    def update(self, m: Measurement) -> Drive:
        """Speed from the speed loop, steering from eq. (1)."""
        assert self._path is not None and self._scenario is not None, "reset first"
        sc = self._scenario
        L = sc.params.L
        ref = sc.reference.sample(m.t)
        speed = speed_command(ref, m.x, m.y, m.theta, self.speed_gain)
        fx, fy = m.x + L * math.cos(m.theta), m.y + L * math.sin(m.theta)
        near = self._path.nearest(fx, fy, m.t, self.window)
        heading_error = wrap(near.heading - m.theta)
        steering = heading_error + math.atan(-self.k * near.cross_track
                                             / (self.k_soft + speed))
        self._log = {"cross_track_error": near.cross_track, "heading_error": heading_error}
        return Drive(speed, steering)

    def signals(self) -> dict[str, float]:
        """Front-axle cross-track error [m] (left of the path > 0), heading error [rad]."""
        return self._log
