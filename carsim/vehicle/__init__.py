"""Dynamic single-track vehicles: parameters and presets, magic-formula tyres, CommonRoad's
ST and STD models, and the :class:`SingleTrackPlant` of the sampled-data loop.

Modules: :mod:`~carsim.vehicle.params` (:class:`VehicleParams`, :class:`TyreParams`),
:mod:`~carsim.vehicle.presets` (published cars, :func:`preset`),
:mod:`~carsim.vehicle.tyres` (the magic formula), :mod:`~carsim.vehicle.single_track` (the
right-hand sides and input limits), :mod:`~carsim.vehicle.plant` (the plant).
"""

from carsim.vehicle.params import TyreParams, VehicleParams
from carsim.vehicle.presets import PRESETS, preset

__all__ = ["PRESETS", "TyreParams", "VehicleParams", "preset"]
