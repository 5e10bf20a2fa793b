"""Which metrics a run reports, by plant choice: what a tolerance may name.

Kept beside :mod:`carsim.metrics` (which computes them) so that a scenario can reject a
misspelt tolerance, or one on a metric its plants never produce, before anything runs.
``tests/test_limits.py`` checks this list against the metrics of real runs.
"""

from __future__ import annotations

from carsim.errors import ConfigurationError

_TRACKING = ("rms_error", "max_error", "final_error", "steady_error")
_GOAL = "final_goal_distance"
#: Metrics of the physics run alone (diagnostics of the MuJoCo plant).
PHYSICS_ONLY = ("lateral_slip_rms", "lateral_slip_max", "steering_error_rms",
                "steering_error_max", "steering_max_abs", "speed_error_rms", "speed_error_max")
#: Metrics comparing the physics and the kinematic sampled run (plant "both").
AGREEMENT = ("max_error_difference", "max_trajectory_distance", "final_trajectory_distance",
             "max_heading_difference")
#: Metrics comparing the sampled and the continuous kinematic runs.
SAMPLING = ("sampling_max_distance", "sampling_final_distance")


def metric_names(plant: str, has_goal: bool) -> frozenset[str]:
    """Names of the metrics a run through ``plant`` reports.

    Parameters
    ----------
    plant : {"kinematic", "physics", "both"}
        The plant choice.
    has_goal : bool
        Whether the reference has a goal point (adds ``*_final_goal_distance``).
    """
    tracking = _TRACKING + ((_GOAL,) if has_goal else ())
    names: list[str] = []
    if plant in ("kinematic", "both"):
        names += [f"{p}_{m}" for p in ("continuous", "kinematic") for m in tracking]
        names += SAMPLING
    if plant in ("physics", "both"):
        names += [f"physics_{m}" for m in tracking]
        names += PHYSICS_ONLY
    if plant == "both":
        names += AGREEMENT
    return frozenset(names)


def check_tolerance_names(where: str, tolerances: dict[str, float], has_goal: bool,
                          plant: str = "both") -> None:
    """Raise :class:`ConfigurationError` for a tolerance no run through ``plant`` reports.

    A name no plant choice knows is misspelt (the message lists the known names); a name
    that only another plant choice reports says which one to use.
    """
    every = metric_names("both", has_goal)
    here = metric_names(plant, has_goal)
    for name in tolerances:
        if name not in every:
            goal_note = (" (final_goal_distance needs a reference with a goal, e.g. parking)"
                         if name.endswith(_GOAL) else "")
            raise ConfigurationError(
                f"{where}: unknown tolerance '{name}'{goal_note}; known metrics:"
                f" {', '.join(sorted(every))}")
        if name not in here:
            needs = [p for p in ("physics", "kinematic") if name in metric_names(p, has_goal)]
            hint = f"--plant {needs[0]} or both" if needs else "--plant both"
            raise ConfigurationError(
                f"{where}: the check on '{name}' needs a metric that a run through plant"
                f" '{plant}' does not report; run with {hint}, or remove the tolerance")
