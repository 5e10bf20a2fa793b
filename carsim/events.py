"""Events of a run: changes of controller mode that the report and the video show.

The lowest layer that several others share (controller, trajectories, plots, render), so
that none of them depends on another only for this type.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

EventKind = Literal["parked", "coast_start", "coast_end"]


@dataclass(frozen=True, slots=True)
class PolicyEvent:
    """A change of controller mode, for the run's report.

    Attributes
    ----------
    t : float
        Time of the change [s].
    kind : {"parked", "coast_start", "coast_end"}
        What happened.
    detail : str
        Why, in words, with the numbers that decided it.
    """

    t: float
    kind: EventKind
    detail: str
