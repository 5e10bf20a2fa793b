"""carsim's Python API: load a scenario, run it on a list of plants, read the result, sweep.

Every name here is also an attribute of the package (``carsim.run``, ``carsim.RunResult``,
...), imported on first use, so that ``import carsim`` itself stays cheap and imports
neither numpy nor mujoco. Example::

    import carsim

    sc = carsim.load_scenario("lane_change")          # a built-in name, or a .toml file
    result = carsim.run(sc, plant="kinematic", horizon=5.0)
    print(result.value("kinematic_steady_error"))     # metric values are SI (here m)
    print(result.runs["kinematic-sampled"].x[-1])     # the logged trajectories, by label

The functions are thin: they call what the command line calls
(:func:`carsim.scenario_file.resolve_scenario`, :func:`carsim.experiment.run_scenario`,
:func:`carsim.sweep.command.run_sweep`), so a run here gives the same logs and metrics as
``carsim run`` and a sweep the same rows as ``carsim sweep``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from carsim.errors import CarsimError, ConfigurationError, SimulationError
from carsim.scenario import SCENARIOS, Scenario
from carsim.scenario_file import resolve_scenario

if TYPE_CHECKING:
    from carsim.experiment import RunResult
    from carsim.sweep.spec import SweepSpec

__all__ = [
    "CarsimError",
    "ConfigurationError",
    "RunResult",
    "Scenario",
    "SimulationError",
    "SweepResult",
    "SweepSpec",
    "load_scenario",
    "load_sweep",
    "run",
    "run_sweep",
    "scenario_names",
]


def scenario_names() -> list[str]:
    """The names of the built-in scenarios, in the order ``carsim list`` prints them."""
    return list(SCENARIOS)


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A built-in scenario by name, or a scenario file (TOML) by path.

    Parameters
    ----------
    name_or_path : str or Path
        A name from :func:`scenario_names`, or the path of a ``.toml`` scenario file
        (``docs/scenarios.md`` describes the format).

    Returns
    -------
    Scenario
        Validated; change it with ``Scenario.with_(...)``.

    Raises
    ------
    ConfigurationError
        An unknown name (the message lists the known ones) or an invalid file (the message
        names the key and what is allowed).
    """
    if isinstance(name_or_path, Path):
        name_or_path = str(name_or_path)
    return resolve_scenario(name_or_path)


def run(scenario: Scenario | str | Path, plant: str | Sequence[str] | None = None, *,
        horizon: float | None = None, keep_partial: bool = False) -> RunResult:
    """Run a scenario through the chosen plants and compute its metrics.

    Parameters
    ----------
    scenario : Scenario, str or Path
        A scenario, or what :func:`load_scenario` accepts.
    plant : str or sequence of str, optional
        The plants (:func:`carsim.roster.parse_plants`): names of the roster
        (``"kinematic"``, ``"physics"``, ``"single_track"``), a list or a comma-separated
        text of them, or ``"both"``; default: the scenario's ``plant``, else ``"both"``.
    horizon : float, optional
        Length of the run [s], instead of the scenario's (like ``carsim run --horizon``;
        the steady-state window shrinks to the last quarter if it no longer fits).
    keep_partial : bool
        False: a run that fails raises its own typed error (a
        :class:`~carsim.errors.SimulationError`, a controller singularity). True: it raises
        :class:`carsim.experiment.RunFailedError`, whose ``result`` holds what was logged
        until the failure.

    Returns
    -------
    RunResult
        ``runs`` (trajectories by run label, :data:`carsim.roster.ROSTER`), ``metrics``
        (by name; ``value(name)`` reads one), ``status``, ``wall_time`` [s],
        ``physics_car``, ``loops``.

    Raises
    ------
    ConfigurationError
        Bad input (scenario, plant choice, horizon) or a run above the memory limit;
        nothing was simulated.
    """
    from carsim.experiment import run_scenario

    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if horizon is not None:
        sc = sc.with_(horizon=horizon)
    return run_scenario(sc, plant, keep_partial=keep_partial)


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep file (TOML; ``docs/sweeps.md`` describes the format).

    Every point is resolved into a valid scenario here, so a bad point is an error now,
    naming the point, not in the middle of the sweep.

    Raises
    ------
    ConfigurationError
        Unknown keys, empty axes, a point that is not a valid scenario, ...
    """
    from carsim.sweep.resolve import points as sweep_points
    from carsim.sweep.spec import load_sweep as load

    spec = load(path)
    sweep_points(spec)
    return spec


@dataclass(frozen=True)
class SweepResult:
    """What :func:`run_sweep` did and what is stored.

    Attributes
    ----------
    spec : SweepSpec
        The sweep.
    database : Path
        Its SQLite store (``sweep.sqlite``); a rerun skips the runs stored there.
    counts : dict[str, int]
        ``total`` points, ``stored`` before this call, ``ran`` now, ``failed`` (stored as
        failed rows), ``lost`` (a worker died: not stored, a rerun retries them).
    rows : list of dict
        The stored row of every point of this sweep, by point index: the swept parameters
        (named by their key), ``status``, every metric by name (SI units), and more
        (``docs/sweeps.md``).
    files : list of Path
        The pictures and ``summary.md`` written (empty with ``pictures=False``).
    """

    spec: SweepSpec
    database: Path
    counts: dict[str, int]
    rows: list[dict[str, Any]]
    files: list[Path]


def run_sweep(sweep: SweepSpec | str | Path, out: str | Path, *, backend: str = "processes",
              workers: int | None = None, pictures: bool = True) -> SweepResult:
    """Run every point of a sweep not yet stored in ``out``, then draw and summarise it.

    Parameters
    ----------
    sweep : SweepSpec, str or Path
        A sweep, or the path of a sweep file.
    out : str or Path
        Folder of the database, pictures and ``summary.md`` (created if missing).
    backend : {"processes", "threads", "ray"}
        As ``carsim sweep --backend``.
    workers : int, optional
        Runs at a time (local and threads; default: every core).
    pictures : bool
        Draw the pictures and write ``summary.md`` after the runs.

    Returns
    -------
    SweepResult
    """
    from carsim.sweep.command import run_sweep as run_points
    from carsim.sweep.command import stored_keys
    from carsim.sweep.execute import check_backend
    from carsim.sweep.store import SweepStore

    spec = sweep if not isinstance(sweep, str | Path) else load_sweep(sweep)
    backend = check_backend(backend)
    if workers is not None and workers < 1:
        raise ConfigurationError(f"workers={workers}: must be >= 1")
    out_dir = Path(out)
    counts = run_points(spec, out_dir, backend=backend, workers=workers)
    database = out_dir / "sweep.sqlite"
    with SweepStore(database) as store:
        keys, found = stored_keys(spec, store)
        rows = store.rows(keys)
    files: list[Path] = []
    if pictures:
        from carsim.sweep.pictures import draw_all
        from carsim.sweep.summary import write_summary

        files = draw_all(spec, rows, out_dir, found)
        files.append(write_summary(spec, rows, out_dir, files, found))
    return SweepResult(spec, database, counts, rows, files)


def __getattr__(name: str) -> Any:
    # RunResult and SweepSpec live in modules that import more than this one needs.
    if name == "RunResult":
        from carsim.experiment import RunResult

        return RunResult
    if name == "SweepSpec":
        from carsim.sweep.spec import SweepSpec

        return SweepSpec
    raise AttributeError(f"module 'carsim.api' has no attribute {name!r}")
