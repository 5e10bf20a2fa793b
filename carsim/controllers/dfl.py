"""The paper's controller (:class:`carsim.controller.DFLController`) behind the protocol.

A scenario with ``[controller] kind = "dfl"`` (the default) runs the
:class:`~carsim.controller.DFLController` itself, which the compiled loops recognise;
:class:`DFL` is the same law seen through :class:`carsim.controllers.Controller`, for code
that drives controllers generically: it returns the law's own command profile, so a run
through it is bit-identical to the DFL's (``tests/test_controllers_protocol.py``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from carsim.controller import DFLController
from carsim.controllers.base import ScenarioView
from carsim.plant import Command, Measurement


@dataclass
class DFL:
    """Dynamic feedback linearization, Props. 3-4 of the paper (no parameters here: the
    scenario's ``gains``, ``policy`` and ``w_source`` are its parameters)."""

    law: DFLController | None = field(init=False, default=None, repr=False)
    _period: float = field(init=False, default=0.0, repr=False)

    def reset(self, scenario: ScenarioView, first: Measurement) -> None:
        """Build the law for ``scenario`` (a :class:`carsim.Scenario`) and reset it."""
        self.law = DFLController(scenario.params, scenario.gains,  # type: ignore[attr-defined]
                                 scenario.reference, scenario.policy,  # type: ignore[attr-defined]
                                 scenario.w_source)  # type: ignore[attr-defined]
        self._period = scenario.control_period
        self.law.reset(first, scenario.u1, scenario.p1)  # type: ignore[attr-defined]

    @property
    def events(self) -> list:  # type: ignore[type-arg]
        """The law's policy events (parked, coasting)."""
        return self.law.events if self.law is not None else []

    def update(self, measurement: Measurement) -> Command:
        """The law's command profile for the period."""
        assert self.law is not None, "reset first"
        return self.law.update(measurement, self._period)

    def signals(self) -> dict[str, float]:
        """None beyond the compensator state, which every log holds (u1, p1, w, mu1, mu2)."""
        return {}
