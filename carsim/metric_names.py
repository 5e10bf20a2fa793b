"""Which metrics a run reports, by plant choice: what a tolerance may name.

The names come from :data:`carsim.roster.ROSTER` (each plant declares its runs' prefixes and
its own metrics), so that a scenario can reject a misspelt tolerance, or one on a metric
its plants never produce, before anything runs. ``tests/test_limits.py`` checks these names
against the metrics of real runs.
"""

from __future__ import annotations

from carsim import roster
from carsim.errors import ConfigurationError


def metric_names(plant: roster.PlantChoice, has_goal: bool) -> frozenset[str]:
    """Names of the metrics a run through ``plant`` reports.

    Parameters
    ----------
    plant : str or sequence of str
        The plant choice (:func:`carsim.roster.parse_plants`).
    has_goal : bool
        Whether the reference has a goal point (adds ``*_final_goal_distance``).
    """
    return roster.metric_names(roster.parse_plants(plant), has_goal)


def every_metric_name(has_goal: bool = True) -> frozenset[str]:
    """Names of the metrics a run through every registered plant reports."""
    return roster.metric_names(roster.ROSTER.names(), has_goal)


def check_tolerance_names(where: str, tolerances: dict[str, float], has_goal: bool,
                          plant: roster.PlantChoice | None = None) -> None:
    """Raise :class:`ConfigurationError` for a tolerance no run through ``plant`` reports.

    ``plant`` None: every registered plant (only misspelt names are refused).

    A name no plant choice knows is misspelt (the message lists the known names); a name
    that only another plant choice reports says which plants to add.
    """
    every = every_metric_name(has_goal)
    chosen = roster.parse_plants(plant if plant is not None else roster.ROSTER.names())
    here = roster.metric_names(chosen, has_goal)
    for name in tolerances:
        if name not in every:
            goal_note = (" (final_goal_distance needs a reference with a goal, e.g. parking)"
                         if name.endswith(roster.GOAL_METRIC) else "")
            raise ConfigurationError(
                f"{where}: unknown tolerance '{name}'{goal_note}; known metrics:"
                f" {', '.join(sorted(every))}")
        if name not in here:
            hint = _plants_for(name, has_goal)
            raise ConfigurationError(
                f"{where}: the check on '{name}' needs a metric that a run through plant"
                f" '{roster.plant_key(chosen)}' does not report; run with --plant {hint},"
                " or remove the tolerance")


def _plants_for(name: str, has_goal: bool) -> str:
    """The smallest plant choice (canonical text) that reports metric ``name``."""
    names = roster.ROSTER.names()
    for choice in [(n,) for n in names] + [(a, b) for i, a in enumerate(names)
                                          for b in names[i + 1:]]:
        if name in roster.metric_names(choice, has_goal):
            return roster.plant_key(choice)
    return roster.plant_key(names)
