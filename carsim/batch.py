"""Many scenario runs at once: a process pool over all cores, and grids of scenarios.

:func:`run_batch` runs :func:`carsim.experiment.run_scenario` for every scenario of a list
on all cores (this process and worker processes) and returns the results **in input
order, bit for bit equal** to running them one by one (each run is a pure function of its
scenario: the MuJoCo plant, the controller and the noise generator are created and seeded
inside the run; only ``RunResult.wall_time`` differs). :func:`grid` makes the lists.

How it works
------------
* Worker processes come from a ``concurrent.futures.ProcessPoolExecutor`` with the
  ``"forkserver"`` start method (``"spawn"`` where there is no forkserver). The fork server
  imports ``carsim`` and ``mujoco`` once; each worker is forked from it already warm, so a
  pool costs milliseconds after the first one in a process. Plain ``fork`` is not used: it
  copies whatever threads and GL contexts the caller holds.
* What travels to a worker is the pickled :class:`~carsim.scenario.Scenario` (checked up
  front, so an unpicklable scenario fails at once with its name); MuJoCo models never
  cross a process boundary: each run builds its own plant.
* The calling process works too: ``workers=N`` means N runs at a time, in this process
  and ``N - 1`` worker processes. Workers take the runs longest first (by simulated physics
  steps, so that a long run does not start last and leave the other cores idle), one at a
  time each: a done-callback hands a worker its next run when it is free, so no run waits
  in a worker's queue. This process takes the shortest runs; it is busy from the first
  millisecond, while the workers start up (the first pool of a process waits for the
  fork server's imports, ~0.5 s). Results are put back in input order. A scenario that
  crashes the interpreter (a native crash) can take this process down with it, as a
  serial run would.
* Pass a :class:`BatchPool` to reuse one set of workers across several batches.

Errors
------
A run that raises (a :class:`~carsim.errors.CarsimError` or anything else) never hangs the
pool: the worker catches it and sends it back. With ``errors="raise"`` (the default) the
batch stops scheduling new runs, waits for the runs already going, and raises
:class:`BatchError` naming every failed scenario (index, name, exception type and message),
chained (``__cause__``) to the original exception of the first failed scenario in input
order. With ``errors="return"`` every scenario is run and a failed one gets a
:class:`RunFailure` in its place in the returned list. A worker process that dies (a crash
in native code, out of memory) is reported the same way for the run it had; runs not yet
handed out then run in this process, and the next batch starts a fresh pool.
"""

from __future__ import annotations

import itertools
import multiprocessing
import os
import pickle
import threading
import traceback
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, fields, replace
from typing import Literal, overload

from carsim.errors import CarsimError, ConfigurationError
from carsim.experiment import (
    PLANT_CHOICES,
    PlantChoice,
    RunResult,
    make_physics_plant,
    run_scenario,
)
from carsim.kinematics import CarState
from carsim.plant import Plant
from carsim.scenario import PhysicsOptions, Scenario

ErrorMode = Literal["raise", "return"]
#: Called in the parent after each run: (runs finished, total, the scenario just finished).
BatchProgress = Callable[[int, int, Scenario], None]

#: Modules the fork server imports once, so that workers start warm.
_PRELOAD = ["carsim.experiment", "carsim.physics", "carsim.batch"]


def available_cores() -> int:
    """Number of CPU cores this process may run on (affinity-aware), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not on Linux
        return max(1, os.cpu_count() or 1)


def _context() -> multiprocessing.context.BaseContext:
    """The multiprocessing context of the pools: forkserver (preloaded) or spawn."""
    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("forkserver")
        # Only takes effect if the fork server of this process is not running yet.
        ctx.set_forkserver_preload(_PRELOAD)
        return ctx
    return multiprocessing.get_context("spawn")


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class RunFailure:
    """A scenario of a batch whose run raised, in place of its :class:`RunResult`.

    Attributes
    ----------
    index : int
        Position of the scenario in the batch.
    scenario : Scenario
        What was run.
    error : BaseException
        The exception the run raised (rebuilt in the parent with its type, message and
        attributes, e.g. ``SimulationError.t``).
    traceback : str
        The formatted traceback from the worker.
    """

    index: int
    scenario: Scenario
    error: BaseException
    traceback: str

    def describe(self) -> str:
        """One line: ``#index 'name': ExceptionType: message``."""
        return f"#{self.index} {self.scenario.name!r}: {type(self.error).__name__}: {self.error}"


class BatchError(CarsimError):
    """One or more runs of a batch failed.

    Attributes
    ----------
    failures : list of RunFailure
        The failed runs, by input index.
    cancelled : list of int
        Indices of the scenarios that were not run because the batch stopped.
    """

    def __init__(self, failures: Sequence[RunFailure], total: int,
                 cancelled: Sequence[int] = ()) -> None:
        self.failures = sorted(failures, key=lambda f: f.index)
        self.cancelled = sorted(cancelled)
        lines = [f"{len(self.failures)} of {total} scenario run(s) failed:"]
        lines += [f"  {f.describe()}" for f in self.failures]
        if self.cancelled:
            lines.append(f"  ({len(self.cancelled)} not run: the batch stopped at the first"
                         " failure; use errors='return' to run them all)")
        super().__init__("\n".join(lines))

    def __reduce__(self):  # picklable, like every carsim error should be
        return (_rebuild_batch_error, (self.failures, self.args, self.cancelled))


def _rebuild_batch_error(failures: list[RunFailure], args: tuple, cancelled: list[int],
                         ) -> BatchError:
    err = BatchError.__new__(BatchError)
    err.args, err.failures, err.cancelled = args, failures, cancelled
    return err


# --------------------------------------------------------------------------- worker side


@dataclass(frozen=True)
class _Shipped:
    """An exception taken apart in the worker so that it survives pickling.

    Carsim's errors have custom ``__init__`` signatures (``SimulationError(t, what)``), so
    the default exception pickling (``cls(*args)``) fails when the parent unpickles them;
    here the type, ``args`` and ``__dict__`` travel and are put back without calling
    ``__init__``.
    """

    blob: bytes | None  # pickle of (type, args, __dict__), None if that did not pickle
    type_name: str
    message: str
    traceback: str

    @classmethod
    def of(cls, exc: BaseException) -> _Shipped:
        tb = "".join(traceback.format_exception(exc))
        try:
            blob = pickle.dumps((type(exc), exc.args, dict(vars(exc))))
        except Exception:
            blob = None
        return cls(blob, f"{type(exc).__module__}.{type(exc).__qualname__}", str(exc), tb)

    def rebuild(self) -> BaseException:
        if self.blob is not None:
            try:
                typ, args, state = pickle.loads(self.blob)
                exc = typ.__new__(typ, *args)
                exc.args = args
                exc.__dict__.update(state)
                return exc
            except Exception:
                pass
        return CarsimError(f"{self.type_name}: {self.message}")


def _ready() -> int:
    """Worker entry that does nothing: its return says the worker is up."""
    return os.getpid()


def _run_one(index: int, blob: bytes, plant: PlantChoice,
             physics_factory: Callable[[Scenario], Plant],
             ) -> tuple[int, RunResult | _Shipped]:
    """Worker entry: unpickle the scenario, run it, return the result or the error."""
    try:
        scenario = pickle.loads(blob)
    except Exception as exc:
        err = ConfigurationError(
            f"the worker could not unpickle the scenario ({type(exc).__name__}: {exc}); its"
            " classes must be importable (defined in a module, not in a script's __main__)")
        err.__cause__ = exc
        return index, _Shipped.of(err)
    try:
        return index, run_scenario(scenario, plant, physics_factory=physics_factory)
    except Exception as exc:
        return index, _Shipped.of(exc)


# --------------------------------------------------------------------------- pools


class BatchPool:
    """A reusable set of worker processes for :func:`run_batch`.

    Parameters
    ----------
    workers : int, optional
        Runs at a time, counting the calling process (which runs scenarios too): the pool
        has ``workers - 1`` processes (at least 1). Default: the available cores.

    Examples
    --------
    >>> with BatchPool(2) as pool:                                  # doctest: +SKIP
    ...     first = run_batch(scenarios, pool=pool)
    ...     second = run_batch(more_scenarios, pool=pool)
    """

    def __init__(self, workers: int | None = None) -> None:
        self.workers = _check_workers(workers)
        #: Worker processes: one fewer than ``workers`` (the calling process runs too).
        self.processes = max(1, self.workers - 1)
        self._executor: ProcessPoolExecutor | None = None

    @property
    def executor(self) -> ProcessPoolExecutor:
        """The process pool, started on first use (and again after it broke)."""
        if self._executor is None:
            self._executor = ProcessPoolExecutor(self.processes, mp_context=_context())
        return self._executor

    def discard(self) -> None:
        """Forget a broken executor; the next use starts a fresh one."""
        if self._executor is not None:
            self._executor.shutdown(wait=False, cancel_futures=True)
            self._executor = None

    def close(self, wait: bool = True) -> None:
        """Stop the workers (by default waits for them to exit)."""
        if self._executor is not None:
            self._executor.shutdown(wait=wait, cancel_futures=True)
            self._executor = None

    def __enter__(self) -> BatchPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _check_workers(workers: int | None) -> int:
    if workers is None:
        return available_cores()
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigurationError(f"workers={workers!r}: must be a positive integer or None")
    return workers


def _cost(sc: Scenario) -> float:
    """Rough cost of a run, to submit the longest first: physics steps plus control steps."""
    return sc.horizon / sc.physics.timestep + 3.0 * sc.horizon / sc.control_period


# --------------------------------------------------------------------------- run_batch


@overload
def run_batch(scenarios: Sequence[Scenario], plant: PlantChoice = ...,
              workers: int | None = ..., *, errors: Literal["raise"] = ...,
              pool: BatchPool | None = ..., progress: BatchProgress | None = ...,
              physics_factory: Callable[[Scenario], Plant] = ...) -> list[RunResult]: ...


@overload
def run_batch(scenarios: Sequence[Scenario], plant: PlantChoice = ...,
              workers: int | None = ..., *, errors: Literal["return"],
              pool: BatchPool | None = ..., progress: BatchProgress | None = ...,
              physics_factory: Callable[[Scenario], Plant] = ...,
              ) -> list[RunResult | RunFailure]: ...


def run_batch(scenarios: Sequence[Scenario], plant: PlantChoice = "both",
              workers: int | None = None, *, errors: ErrorMode = "raise",
              pool: BatchPool | None = None, progress: BatchProgress | None = None,
              physics_factory: Callable[[Scenario], Plant] = make_physics_plant,
              ) -> list[RunResult] | list[RunResult | RunFailure]:
    """Run every scenario through :func:`~carsim.experiment.run_scenario`, in parallel.

    Parameters
    ----------
    scenarios : sequence of Scenario
        What to run; each must pickle (built-in references and gains do).
    plant : {"kinematic", "physics", "both"}
        Which plants each scenario goes through (as in ``run_scenario``).
    workers : int, optional
        Runs at a time, counting this process (which runs scenarios too, next to
        ``workers - 1`` worker processes); default: the available cores, at most one per
        scenario. ``1`` runs everything in this process (no pool). Ignored if ``pool``
        is given.
    errors : {"raise", "return"}
        What a failed run does: ``"raise"`` stops the batch and raises
        :class:`BatchError`; ``"return"`` puts a :class:`RunFailure` in its place.
    pool : BatchPool, optional
        Workers to reuse; by default a pool is started for this call and stopped after.
    progress : callable(done, total, scenario), optional
        Called in this process as each run finishes (in completion order).
    physics_factory : callable(Scenario) -> Plant
        Builds the physics plant, as in ``run_scenario``; must be picklable (a
        module-level function) when running in worker processes.

    Returns
    -------
    list of RunResult (or RunFailure with ``errors="return"``)
        In the order of ``scenarios``, equal bit for bit to running them one by one
        (except ``wall_time``).

    Raises
    ------
    BatchError
        With ``errors="raise"``, if any run failed; names every failed scenario.
    ConfigurationError
        On bad arguments, or a scenario that does not pickle (named).
    """
    scs = list(scenarios)
    if plant not in PLANT_CHOICES:
        raise ConfigurationError(f"plant={plant!r}; choose one of {', '.join(PLANT_CHOICES)}")
    if errors not in ("raise", "return"):
        raise ConfigurationError(f"errors={errors!r}; choose 'raise' or 'return'")
    for i, sc in enumerate(scs):
        if not isinstance(sc, Scenario):
            raise ConfigurationError(f"scenarios[{i}] is a {type(sc).__name__}, not a Scenario")
    n_workers = pool.workers if pool is not None else min(_check_workers(workers), len(scs))
    if not scs:
        return []
    if n_workers <= 1:
        return _run_serial(scs, plant, errors, progress, physics_factory)

    blobs = []
    for i, sc in enumerate(scs):
        try:
            blobs.append(pickle.dumps(sc))
        except Exception as exc:
            raise ConfigurationError(
                f"scenario #{i} {sc.name!r} cannot be sent to a worker process ({exc}); use a"
                " picklable reference (module-level classes, no lambdas) or workers=1"
            ) from exc
    own = pool is None
    bp = pool if pool is not None else BatchPool(n_workers)
    try:
        return _run_pooled(scs, blobs, plant, errors, progress, physics_factory, bp)
    finally:
        if own:  # every run is finished; let a worker that is still starting exit
            threading.Thread(target=bp.close, name="carsim-batch-close", daemon=True).start()


def _run_serial(scs: list[Scenario], plant: PlantChoice, errors: ErrorMode,
                progress: BatchProgress | None,
                physics_factory: Callable[[Scenario], Plant],
                ) -> list[RunResult] | list[RunResult | RunFailure]:
    out: list[RunResult | RunFailure] = []
    for i, sc in enumerate(scs):
        try:
            out.append(run_scenario(sc, plant, physics_factory=physics_factory))
        except Exception as exc:
            failure = RunFailure(i, sc, exc, "".join(traceback.format_exception(exc)))
            if errors == "raise":
                raise BatchError([failure], len(scs), range(i + 1, len(scs))) from exc
            out.append(failure)
        if progress is not None:
            progress(i + 1, len(scs), sc)
    return out


def _run_pooled(scs: list[Scenario], blobs: list[bytes], plant: PlantChoice,
                errors: ErrorMode, progress: BatchProgress | None,
                physics_factory: Callable[[Scenario], Plant], bp: BatchPool,
                ) -> list[RunResult] | list[RunResult | RunFailure]:
    """Workers take runs longest first, one at a time each; this process shortest first.

    A run goes to a worker only once the worker is up (a first no-op call returned) and
    free (a done-callback hands out the next one), so no run waits in a worker's queue
    while this process could run it instead, not even while the workers start.
    """
    total = len(scs)
    results: list[RunResult | RunFailure | None] = [None] * total
    failures: list[RunFailure] = []
    todo = deque(sorted(range(total), key=lambda i: -_cost(scs[i])))  # longest first
    lock = threading.Lock()
    futures: dict[Future, int] = {}
    harvested: set[Future] = set()
    state = {"done": 0, "stop": False}
    ex = bp.executor

    def submit_next(_: Future | None = None) -> None:
        with lock:
            if state["stop"] or not todo:
                return
            i = todo.popleft()
            try:
                fut = ex.submit(_run_one, i, blobs[i], plant, physics_factory)
            except Exception:  # the pool broke or shut down: this process runs it
                todo.appendleft(i)
                return
            futures[fut] = i
        fut.add_done_callback(submit_next)

    def record(i: int, res: RunResult | RunFailure) -> None:
        results[i] = res
        state["done"] += 1
        if isinstance(res, RunFailure):
            failures.append(res)
            if errors == "raise":
                with lock:
                    state["stop"] = True
        if progress is not None:
            progress(state["done"], total, scs[i])

    def harvest(fut: Future) -> None:
        harvested.add(fut)
        i = futures[fut]
        try:
            _, res = fut.result()
        except BrokenProcessPool as exc:
            bp.discard()
            res = _Shipped.of(CarsimError(
                f"a worker process died while running this scenario (a crash in native"
                f" code, or out of memory?): {exc}"))
        except Exception as exc:  # e.g. a result that does not unpickle
            res = _Shipped.of(exc)
        if isinstance(res, _Shipped):
            res = RunFailure(i, scs[i], res.rebuild(), res.traceback)
        record(i, res)

    def harvest_done(block: bool) -> bool:
        """Collect finished worker runs; False when none is left in flight."""
        with lock:
            live = [f for f in futures if f not in harvested]
        if not live:
            return False
        done = [f for f in live if f.done()]
        if not done and block:
            done = list(wait(live, return_when=FIRST_COMPLETED).done)
        for f in done:
            harvest(f)
        return True

    try:
        def start_workers() -> None:
            # The first submit blocks until the fork server has imported carsim (~0.5 s
            # cold), so it happens on this thread while the caller's thread already runs.
            try:
                for _ in range(bp.processes):
                    ex.submit(_ready).add_done_callback(submit_next)
            except Exception:
                pass  # the pool is broken or shut down: the calling process runs it all

        threading.Thread(target=start_workers, name="carsim-batch-start", daemon=True).start()
        while True:
            with lock:
                if state["stop"] or not todo:
                    break
                i = todo.pop()  # the shortest run left
            try:
                res: RunResult | RunFailure = run_scenario(
                    scs[i], plant, physics_factory=physics_factory)
            except Exception as exc:
                res = RunFailure(i, scs[i], exc, "".join(traceback.format_exception(exc)))
            record(i, res)
            harvest_done(block=False)
        while harvest_done(block=True):
            pass
        # Left over only if the pool broke (nothing can be submitted): run them here.
        while todo and not state["stop"]:
            i = todo.pop()
            try:
                res = run_scenario(scs[i], plant, physics_factory=physics_factory)
            except Exception as exc:
                res = RunFailure(i, scs[i], exc, "".join(traceback.format_exception(exc)))
            record(i, res)
    except BaseException:
        with lock:
            state["stop"] = True
        for f in list(futures):
            f.cancel()
        bp.discard()
        raise
    if failures and errors == "raise":
        cancelled = [i for i, r in enumerate(results) if r is None]
        first = min(failures, key=lambda f: f.index)
        raise BatchError(failures, total, cancelled) from first.error
    return results  # type: ignore[return-value]


# --------------------------------------------------------------------------- grids


_SCENARIO_FIELDS = {f.name for f in fields(Scenario)}
_PHYSICS_FIELDS = {f.name for f in fields(PhysicsOptions)}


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
        :class:`~carsim.scenario.PhysicsOptions` (e.g. ``latency=[0.0, 0.01]``).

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
                f"grid axis {key!r} is not a Scenario or PhysicsOptions field; choose from"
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
                changes["physics"] = replace(
                    changes.get("physics", scenario.physics), **physics)  # type: ignore[arg-type]
            out.append(scenario.with_(name=name, **changes))
        except (CarsimError, TypeError, ValueError) as exc:
            raise ConfigurationError(f"grid point {name}: {exc}") from exc
    return out


__all__ = ["BatchError", "BatchPool", "RunFailure", "available_cores", "grid", "run_batch"]
