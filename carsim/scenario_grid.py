"""Grids of scenarios: variants of one scenario over the Cartesian product of field values."""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Sequence
from dataclasses import fields, replace
from typing import cast

from carsim.errors import CarsimError, ConfigurationError
from carsim.kinematics import CarState
from carsim.physics.config import PhysicsConfig
from carsim.scenario import Scenario

_SCENARIO_FIELDS = {f.name for f in fields(Scenario)}
_PHYSICS_FIELDS = {f.name for f in fields(PhysicsConfig)}


def _fmt(value: object) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, tuple | list):
        return "(" + ",".join(_fmt(v) for v in value) + ")"
    return str(value)


def grid(scenario: Scenario, *, initial_offsets: Iterable[Sequence[float]] | None = None,
         seeds: Iterable[int] | None = None, **axes: Iterable[object]) -> list[Scenario]:
    """Variants of ``scenario`` over the Cartesian product of the given values.

    Parameters
    ----------
    scenario : Scenario
        The base scenario.
    initial_offsets : iterable of (dx, dy[, dtheta[, dpsi]]), optional
        Offsets added to ``scenario.initial`` [m, m, rad, rad].
    seeds : iterable of int, optional
        Seeds of the physics measurement noise (``scenario.physics.seed``).
    **axes : iterable
        Other values to sweep, by field name of :class:`~carsim.scenario.Scenario`
        (e.g. ``control_period=[0.01, 0.005]``, ``u1=[0.3, 0.5]``) or of
        :class:`~carsim.physics.PhysicsConfig` (e.g. ``latency=[0.0, 0.01]``,
        ``friction=[0.5, 1.0]``).

    Returns
    -------
    list of Scenario
        One per combination, in ``itertools.product`` order of (initial_offsets, seeds,
        then ``axes`` in keyword order); each named ``base[key=value,...]`` after the
        axes given, so names are unique within the grid.

    Raises
    ------
    ConfigurationError
        On an unknown field, an empty axis, or a combination that is not a valid scenario
        (the message names the combination).
    """
    dims: list[tuple[str, list[object]]] = []
    if initial_offsets is not None:
        offs = [tuple(float(v) for v in o) for o in initial_offsets]
        for o in offs:
            if not 2 <= len(o) <= 4:
                raise ConfigurationError(
                    f"initial offset {o}: expected (dx, dy), (dx, dy, dtheta) or"
                    " (dx, dy, dtheta, dpsi)")
        dims.append(("offset", list(offs)))
    if seeds is not None:
        dims.append(("seed", list(seeds)))
    for key, values in axes.items():
        if key == "name" or key not in _SCENARIO_FIELDS | _PHYSICS_FIELDS:
            raise ConfigurationError(
                f"grid axis {key!r} is not a Scenario or PhysicsConfig field; choose from"
                f" {', '.join(sorted((_SCENARIO_FIELDS | _PHYSICS_FIELDS) - {'name'}))}")
        dims.append((key, list(values)))
    if "seed" in axes and seeds is not None:
        raise ConfigurationError("give the seeds either as seeds= or as seed=, not both")
    for key, values in dims:
        if not values:
            raise ConfigurationError(f"grid axis {key!r} has no values")

    out = []
    for combo in itertools.product(*(values for _, values in dims)):
        changes: dict[str, object] = {}
        physics: dict[str, object] = {}
        tags = []
        for (key, _), value in zip(dims, combo, strict=True):
            tags.append(f"{key}={_fmt(value)}")
            if key == "offset":
                o = tuple(value) + (0.0,) * (4 - len(value))  # type: ignore[arg-type]
                s = scenario.initial
                changes["initial"] = CarState(s.x + o[0], s.y + o[1], s.theta + o[2],
                                              s.psi + o[3])
            elif key in _PHYSICS_FIELDS:
                physics[key] = value
            else:
                changes[key] = value
        name = f"{scenario.name}[{','.join(tags)}]" if tags else scenario.name
        try:
            if physics:
                # A physics= axis value that is not PhysicsConfig fails in replace (TypeError).
                base = cast(PhysicsConfig, changes.get("physics", scenario.physics))
                changes["physics"] = replace(base, **physics)  # type: ignore[arg-type]
            out.append(scenario.with_(name=name, **changes))
        except (CarsimError, TypeError, ValueError) as exc:
            raise ConfigurationError(f"grid point {name}: {exc}") from exc
    return out


__all__ = ["grid"]
