"""The reference kinds by name, and :func:`make_reference`, which builds one from parameters.

Kept apart from :mod:`carsim.references.base` because it names every concrete class.
"""

from __future__ import annotations

from dataclasses import MISSING, fields, is_dataclass
from typing import Any

from carsim.errors import ConfigurationError
from carsim.references.analytic import (
    CircleReference,
    FigureEightReference,
    LaneChangeReference,
    ParkingReference,
    ShuttleReference,
)
from carsim.references.base import Reference
from carsim.references.splines import WaypointReference

#: Reference kinds by name.
REFERENCES: dict[str, type[Reference]] = {
    cls.name: cls
    for cls in (ParkingReference, CircleReference, FigureEightReference, LaneChangeReference,
                WaypointReference, ShuttleReference)
}


def _check_keywords(what: str, params: dict[str, Any], allowed: list[str],
                    required: list[str]) -> None:
    unknown = [k for k in params if k not in allowed]
    missing = [k for k in required if k not in params]
    problems = []
    if unknown:
        problems.append(f"unknown parameter(s) {', '.join(unknown)}")
    if missing:
        problems.append(f"missing required parameter(s) {', '.join(missing)}")
    if problems:
        raise ConfigurationError(
            f"{what}: {'; '.join(problems)}. Accepted parameters: {', '.join(allowed)}"
            f" (required: {', '.join(required) or 'none'})"
        )


def make_reference(kind: str, **params: Any) -> Reference:
    """Build a reference by registry name.

    Parameters
    ----------
    kind : str
        One of the keys of :data:`REFERENCES`.
    **params
        Constructor parameters of that class. For ``"waypoints"`` either
        ``times, points[, start, end]`` or, when ``speed`` is given,
        ``points, speed[, start, end, t0]`` (see :meth:`WaypointReference.from_waypoints`).

    Raises
    ------
    ConfigurationError
        On an unknown kind (the message lists the known ones), on unknown or missing
        parameters (named in the message), or on invalid parameter values.
    """
    try:
        cls = REFERENCES[kind]
    except (KeyError, TypeError):
        raise ConfigurationError(
            f"unknown reference kind {kind!r}; known kinds: {', '.join(REFERENCES)}"
        ) from None
    if cls is WaypointReference and "speed" in params:
        _check_keywords(f"reference {kind!r} (timed by speed)", params,
                        ["points", "speed", "start", "end", "t0"], ["points", "speed"])
        return WaypointReference.from_waypoints(**params)
    assert is_dataclass(cls), "every registered reference kind is a dataclass"
    init = [f for f in fields(cls) if f.init]
    required = [f.name for f in init if f.default is MISSING and f.default_factory is MISSING]
    _check_keywords(f"reference {kind!r}", params, [f.name for f in init], required)
    return cls(**params)
