"""Canonical JSON of resolved scenarios and parameters, and the run keys made from it.

Two scenarios that run the same way give the same text: dataclasses become objects with
their type and fields (keys sorted), tuples and arrays become lists, floats keep every bit
(``repr`` round-trips). ``name`` and ``description`` are left out: they label a run, they
do not change it, so renaming a sweep does not invalidate its stored rows; so is ``plants``
(the run key holds the plant choice itself).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from typing import Any

import numpy as np

from carsim.controllers import ControllerSpec
from carsim.scenario import Scenario
from carsim.sensing import DEFAULT_SENSING
from carsim.vehicle.options import SingleTrackConfig

#: Scenario fields that do not change what a run computes (``plants`` is a default of the
#: plant choice, which the run key holds on its own).
_LABELS = ("name", "description", "plants")
#: Scenario fields added after sweep stores existed, with their defaults.
_ADDED: dict[str, Any] = {"vehicle": None, "single_track": SingleTrackConfig(),
                          "control": ControllerSpec()}
#: The same for the fields of the scenario's PhysicsConfig.
_ADDED_PHYSICS: dict[str, Any] = {
    "chassis_com_x": None, "chassis_yaw_inertia": None, "wheel_mass": None,
    "wheel_spin_inertia": None, "drive_speed_limit": None, "tyre": "contact",
    "tyre_preset": "paper", "tyre_relaxation": None, "sensing": DEFAULT_SENSING}
#: Added physics fields left out at their default only on a point without noise and
#: latency. ``sensing``: there the sampled runs measure the true state whatever it says, so
#: such stores' rows keep their keys; on a noisy or delayed point its default gives the
#: sampled ideal run the car's sensor model, another run than the one stored before.
_ADDED_IF_IDEAL_SENSORS = frozenset({"sensing"})


def to_plain(obj: Any) -> Any:
    """``obj`` as JSON-ready data (dataclasses tagged with their type)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        out: dict[str, Any] = {"__type__": f"{type(obj).__module__}.{type(obj).__qualname__}"}
        for f in dataclasses.fields(obj):
            out[f.name] = to_plain(getattr(obj, f.name))
        return out
    if isinstance(obj, dict):
        return {str(k): to_plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_plain(obj.tolist())
    if isinstance(obj, np.generic):
        return to_plain(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return repr(obj)  # JSON has no inf/nan; the text keeps it distinct
    return obj


def dumps(obj: Any) -> str:
    """Canonical JSON text: sorted keys, no spaces, exact floats."""
    return json.dumps(to_plain(obj), sort_keys=True, separators=(",", ":"),
                      allow_nan=False)


def scenario_json(sc: Scenario) -> str:
    """Canonical JSON of everything in ``sc`` that affects its run.

    Fields added to :class:`Scenario` and its ``PhysicsConfig`` after stores existed
    (:data:`_ADDED`, :data:`_ADDED_PHYSICS`) are left out while they hold their default, so
    that those stores' rows keep their keys (those of :data:`_ADDED_IF_IDEAL_SENSORS` only
    on a point without noise and latency, where they change nothing).
    """
    plain = to_plain(sc)
    for key in _LABELS:
        plain.pop(key, None)
    for key, default in _ADDED.items():
        if getattr(sc, key) == default:
            plain.pop(key, None)
    ideal = sc.physics.sensor.ideal
    for key, default in _ADDED_PHYSICS.items():
        if getattr(sc.physics, key) == default and (ideal or key not in _ADDED_IF_IDEAL_SENSORS):
            plain["physics"].pop(key, None)
    return json.dumps(plain, sort_keys=True, separators=(",", ":"), allow_nan=False)


def run_key(scenario_text: str, plant: str, versions: dict[str, str]) -> str:
    """Key of a stored run: SHA-256 of the resolved scenario, the plants and the versions."""
    h = hashlib.sha256()
    h.update(scenario_text.encode())
    h.update(b"\0" + plant.encode())
    for name in sorted(versions):
        h.update(f"\0{name}={versions[name]}".encode())
    return h.hexdigest()[:32]


def _numbers_as_floats(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _numbers_as_floats(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_numbers_as_floats(v) for v in obj]
    if isinstance(obj, bool) or not isinstance(obj, int | float):
        return obj
    return float(obj) + 0.0  # -0.0 + 0.0 is 0.0


def same_run_text(scenario_text: str) -> str:
    """A scenario's canonical text with every number as a float and -0.0 as 0.0.

    Two scenarios with the same such text run the same way (``1`` and ``1.0``, ``0.0`` and
    ``-0.0`` are one value to the plants) but may differ in :func:`scenario_json`: what
    duplicate points are detected by.
    """
    return json.dumps(_numbers_as_floats(json.loads(scenario_text)), sort_keys=True,
                      separators=(",", ":"))
