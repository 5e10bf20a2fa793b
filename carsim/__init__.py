"""carsim: validate a dynamic-feedback-linearizing car controller in ideal kinematics and MuJoCo.

The Python API (:mod:`carsim.api`, also reachable from here)::

    import carsim

    sc = carsim.load_scenario("lane_change")            # a built-in name or a .toml file
    result = carsim.run(sc, plant="both")                 # RunResult: runs, metrics, status
    print(result.value("max_trajectory_distance"))        # [m]
    sweep = carsim.run_sweep("sweeps/control_rate.toml", "out/control_rate")

Importing carsim has no side effect and imports neither numpy nor mujoco: the API's names
are imported on first use. carsim asks mujoco for the headless EGL backend (``MUJOCO_GL``)
only when it first imports mujoco itself (:mod:`carsim.mujoco_gl`).
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

from carsim.version import __version__

if TYPE_CHECKING:
    from carsim.api import (
        CarsimError,
        ConfigurationError,
        RunResult,
        Scenario,
        SimulationError,
        SweepResult,
        SweepSpec,
        load_scenario,
        load_sweep,
        run,
        run_sweep,
        scenario_names,
    )

__all__ = [
    "CarsimError",
    "ConfigurationError",
    "RunResult",
    "Scenario",
    "SimulationError",
    "SweepResult",
    "SweepSpec",
    "__version__",
    "load_scenario",
    "load_sweep",
    "run",
    "run_sweep",
    "scenario_names",
]


def __getattr__(name: str) -> Any:
    if name in __all__:
        value = getattr(import_module("carsim.api"), name)
        globals()[name] = value  # later look-ups skip this function
        return value
    raise AttributeError(f"module 'carsim' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
