"""Where a sweep's metric first leaves a tolerance along one coordinate: the onset.

Along a coordinate that orders the runs (the lateral acceleration ``a_y / (mu g)`` of a speed
sweep), per combination of the other axes, the onset is bracketed by the last run within the
tolerance before the first run beyond it. A run without the metric (one of the compared
plants failed: its car slid off, the controller hit its steering limit) counts as beyond;
a run where another plant failed does not. The bracket is as fine as the sweep's grid.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Onset:
    """The onset of one group of runs.

    Attributes
    ----------
    group : tuple of (str, object)
        The values of the grouping axes.
    within : float or None
        Largest coordinate of a run within the tolerance below every run beyond it; None if
        the first run is already beyond.
    beyond : float or None
        Smallest coordinate of a run beyond the tolerance (or without the metric); None if
        every run is within.
    runs : int
        Runs in the group.
    """

    group: tuple[tuple[str, Any], ...]
    within: float | None
    beyond: float | None
    runs: int

    def describe(self, unit: str = "μg") -> str:
        """``"0.42–0.47 μg"``, ``"beyond 0.95 μg"`` (never left), ``"below 0.01 μg"``."""
        if self.beyond is None:
            return f"not within the sweep: within up to {_g(self.within)} {unit}"
        if self.within is None:
            return f"below {_g(self.beyond)} {unit} (the first run is beyond)"
        return f"{_g(self.within)}–{_g(self.beyond)} {unit}"


def _g(v: float | None) -> str:
    return "?" if v is None else f"{v:.3g}"


def _number(v: object) -> float | None:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        return None
    return float(v)


def onsets(rows: Sequence[Mapping[str, Any]], metric: str, tolerance: float,
           coordinate: str = "ay_over_mu_g", by: Sequence[str] = ()) -> list[Onset]:
    """The onset of ``metric > tolerance`` along ``coordinate``, per group of ``by`` axes.

    Parameters
    ----------
    rows : sequence of dict
        Sweep rows (the store's), each with ``status``, ``coordinate``, the ``by`` keys
        and, when it ran, ``metric``.
    metric : str
        Row key of the metric (e.g. ``kinematic_vs_single_track_max_trajectory_distance``).
    tolerance : float
        Upper bound of the metric, in its unit.
    coordinate : str
        Row key that orders the runs.
    by : sequence of str
        Row keys of the axes that make groups (e.g. ``car.preset``).

    Returns
    -------
    list of Onset
        One per group, in the order the groups first appear.
    """
    groups: dict[tuple[tuple[str, Any], ...], list[tuple[float, bool]]] = {}
    for r in rows:
        x = _number(r.get(coordinate))
        if x is None:
            continue
        value = _number(r.get(metric))
        beyond = value is None or value > tolerance
        key = tuple((k, r.get(k)) for k in by)
        groups.setdefault(key, []).append((x, beyond))
    out = []
    for key, points in groups.items():
        points.sort()
        first = next((i for i, (_, b) in enumerate(points) if b), None)
        if first is None:
            out.append(Onset(key, points[-1][0], None, len(points)))
            continue
        within = points[first - 1][0] if first > 0 else None
        out.append(Onset(key, within, points[first][0], len(points)))
    return out
