"""Options of the single-track plant that a scenario chooses (its ``[single_track]`` table)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from carsim.errors import ConfigurationError
from carsim.vehicle.params import VehicleParams
from carsim.vehicle.single_track import MODES, check_mode

#: The single-track models: linear tyres (ST) or magic-formula tyres with wheel spin (STD).
MODELS = ("st", "std")


@dataclass(frozen=True, slots=True)
class SingleTrackConfig:
    """How the single-track car of a scenario is simulated.

    Attributes
    ----------
    model : {"st", "std"}
        CommonRoad's ST (linear tyres, load transfer) or STD (magic-formula tyres, combined
        slip, wheel spin).
    mode : {"carsim", "commonroad"}
        Low-speed and reversing treatment (:mod:`carsim.vehicle.single_track`): carsim's
        smooth blend to the kinematic model, or CommonRoad's switch.
    steer_gain, speed_gain : float
        Gains [1/s] of the plant's steering and speed correction terms
        (:mod:`carsim.vehicle.plant`).
    """

    model: str = "st"
    mode: str = "carsim"
    steer_gain: float = 50.0
    speed_gain: float = 50.0

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ConfigurationError(
                f"[single_track] model = {self.model!r}; choose one of {', '.join(MODELS)}")
        if self.mode not in MODES:
            raise ConfigurationError(
                f"[single_track] mode = {self.mode!r}; choose one of {', '.join(MODES)}")
        check_mode(self.mode)
        for name in ("steer_gain", "speed_gain"):
            g = getattr(self, name)
            if isinstance(g, bool) or not isinstance(g, int | float) or not (
                    math.isfinite(g) and g >= 0):
                raise ConfigurationError(
                    f"[single_track] {name} = {g!r} 1/s must be a finite number >= 0")
            object.__setattr__(self, name, float(g))


#: The numeric fields of :class:`~carsim.vehicle.params.VehicleParams` a scenario's ``[car]``
#: table may set (the tyre coefficients come with the preset).
VEHICLE_KEYS: tuple[str, ...] = tuple(
    f.name for f in fields(VehicleParams) if f.name not in ("name", "tyre", "source"))
