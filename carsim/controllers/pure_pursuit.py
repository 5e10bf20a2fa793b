"""Pure pursuit: steer along the circular arc to a goal point one lookahead ahead on the path.

R. C. Coulter, "Implementation of the Pure Pursuit Path Tracking Algorithm", Carnegie
Mellon University, Robotics Institute, CMU-RI-TR-92-01, 1992: the goal point is the path
point one lookahead distance ``l`` ahead; in the vehicle frame (x forward, y left) at
``(x_g, y_g)`` with ``x_g^2 + y_g^2 = l^2`` the arc through it has curvature
``gamma = 2 y_g / l^2``, and the bicycle's steering angle for it is ``atan(L gamma)``.
Here the goal point is taken ``l`` of arc length beyond the path point nearest the rear
axle (the usual implementation), and ``l`` is the distance to it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

from carsim.controllers.base import Drive, ScenarioView
from carsim.controllers.path import PathTable, speed_command
from carsim.errors import ConfigurationError, check_finite
from carsim.plant import Measurement


@dataclass
class PurePursuit:
    """Pure pursuit (Coulter 1992) with the shared speed loop (:mod:`carsim.controllers.path`).

    Parameters
    ----------
    lookahead : float
        Lookahead distance at standstill [m], > 0.
    lookahead_time : float
        Lookahead added per unit of speed, ``l = lookahead + lookahead_time |v|`` [s].
    speed_gain : float
        Gain on the along-track error of the speed loop [1/s].
    window : float
        The nearest path point is searched among the reference's points within this
        time of the current one [s] (a path that comes back on itself is not confused).
    """

    #: Each parameter's dimension ``(a, b)``: m^a s^b (:meth:`ControllerSpec.scaled`).
    SCALING: ClassVar[dict[str, tuple[int, int]]] = {
        "lookahead": (1, 0), "lookahead_time": (0, 1), "speed_gain": (0, -1), "window": (0, 1)}

    lookahead: float = 1.5
    lookahead_time: float = 0.0
    speed_gain: float = 0.5
    window: float = 10.0
    _path: PathTable | None = field(init=False, default=None, repr=False)
    _scenario: ScenarioView | None = field(init=False, default=None, repr=False)
    _log: dict[str, float] = field(init=False, default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        check_finite("pure_pursuit", lookahead=self.lookahead,
                     lookahead_time=self.lookahead_time, speed_gain=self.speed_gain,
                     window=self.window)
        if self.lookahead <= 0 or self.lookahead_time < 0 or self.window <= 0:
            raise ConfigurationError("pure_pursuit: lookahead and window must be > 0,"
                                     " lookahead_time >= 0")

    def reset(self, scenario: ScenarioView, first: Measurement) -> None:
        """Tabulate the reference's path over the horizon."""
        self._scenario = scenario
        self._path = PathTable.of_reference(scenario.reference, scenario.horizon)

    def update(self, m: Measurement) -> Drive:
        """Speed from the speed loop, steering towards the goal point."""
        assert self._path is not None and self._scenario is not None, "reset first"
        sc = self._scenario
        ref = sc.reference.sample(m.t)
        speed = speed_command(ref, m.x, m.y, m.theta, self.speed_gain)
        near = self._path.nearest(m.x, m.y, m.t, self.window)
        ell = self.lookahead + self.lookahead_time * speed
        gx, gy = self._path.at_arc(near.arc + ell)
        dx, dy = gx - m.x, gy - m.y
        c, s = math.cos(m.theta), math.sin(m.theta)
        y_g = -s * dx + c * dy
        l2 = max(dx * dx + dy * dy, 1e-12)
        curvature = 2.0 * y_g / l2
        steering = math.atan(sc.params.L * curvature)
        self._log = {"cross_track_error": near.cross_track, "curvature": curvature}
        return Drive(speed, steering)

    def signals(self) -> dict[str, float]:
        """Cross-track error [m] (left of the path > 0) and the arc's curvature [1/m]."""
        return self._log
