"""A toy third plant: the sampled kinematic model with a pure delay of one control period.

The one module a new plant needs (its :class:`~carsim.plant.Plant`), beside one
:class:`~carsim.roster.PlantKind` entry (:data:`DELAYED`), which ``tests/test_roster.py``
registers to show that the experiment, report, CSV, plots, metrics, sweeps and CLI all
take a plant from the roster alone.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from carsim.kinematic_plant import KinematicPlant
from carsim.kinematics import CarParams, CarState
from carsim.plant import Command, Measurement
from carsim.roster import PlantKind, RunKind
from carsim.scenario import Scenario


@dataclass
class DelayedPlant:
    """:class:`KinematicPlant` applying each command one control period late.

    Over the first period, before any command has arrived, it applies that first command
    (so the delay starts with the second period).
    """

    params: CarParams
    _inner: KinematicPlant = field(init=False)
    _pending: Command | None = field(init=False, default=None)

    def __post_init__(self) -> None:
        self._inner = KinematicPlant(self.params)

    def reset(self, state: CarState, speed: float) -> Measurement:
        self._pending = None
        return self._inner.reset(state, speed)

    def advance(self, command: Command, duration: float) -> Measurement:
        applied = self._pending if self._pending is not None else command
        self._pending = command
        return self._inner.advance(applied, duration)

    def true_state(self) -> CarState:
        return self._inner.true_state()

    def diagnostics(self) -> dict[str, float]:
        return self._inner.diagnostics()


def make_delayed_plant(scenario: Scenario) -> DelayedPlant:
    """The roster factory: the delayed car of the scenario."""
    return DelayedPlant(scenario.params)


#: The roster entry of the toy plant.
DELAYED = PlantKind(
    name="delayed",
    title="delayed ideal model",
    runs=(RunKind("delayed", "delayed", "delayed.csv",
                  {"color": "#9467bd", "lw": 1.2, "ls": "-.", "label": "ideal model, delayed"},
                  bytes_per_sample=1_000),),
    factory=make_delayed_plant,
)
