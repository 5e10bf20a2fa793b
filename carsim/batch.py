"""Many scenario runs at once on a process pool, streamed or collected in input order.

``iter_batch(scenarios, plant=None, *, workers=None, pool=None, run=None)`` yields
``(index, outcome)`` as each run finishes: the scenario's input position and what
``run(scenario)`` returned (default: :func:`carsim.experiment.run_scenario` with
``plant``), or a :class:`RunFailure` if it raised, so that a caller can store each result
the moment it exists. ``run`` is a picklable module-level callable (or a
``functools.partial`` of one) with a picklable result, e.g. a few numbers instead of a
whole ``RunResult`` (trajectories are large to send between processes). Closing the
iterator early (``break``, an exception, ``KeyboardInterrupt``) submits nothing more; runs
already in a worker finish there, their results dropped; a :class:`BatchPool` passed in
stays usable. :func:`run_batch` collects the outcomes in input order. Results are **bit for
bit equal** to serial runs: a run is a pure function of its scenario (plant, controller and
noise generator are made and seeded inside it); only ``RunResult.wall_time`` differs.

How it works
------------
* A ``concurrent.futures.ProcessPoolExecutor`` with the ``"forkserver"`` start method
  (``"spawn"`` where there is none): the fork server imports ``carsim`` and ``mujoco`` once
  and each worker is forked from it warm, so a pool costs milliseconds after the first one
  of a process. Plain ``fork`` is not used: it copies the caller's threads and GL contexts.
* The run function and the scenarios are pickled up front (one that does not pickle fails
  at once, named); MuJoCo models never cross a process boundary.
* A worker keeps the MuJoCo plants it built (:func:`worker_physics_plant`: the last
  :data:`WORKER_PLANTS` car configurations) and resets one for the next run of the same
  car instead of building its model again, as a sweep's workers do; the logs are those
  of a fresh plant (tests/test_batch.py).
* Runs are submitted longest first (so that a long run does not start last and leave a
  core idle), one per worker at a time: closing leaves no queue behind, and a dying worker
  is told apart from the runs beside it. ``workers=1`` runs in this process, in order.
* A run's exception comes back with the worker's traceback. One that would not survive
  the trip (it would break the pool) is replaced by a :class:`~carsim.errors.CarsimError`
  naming it. A worker that dies (a native crash, out of memory) breaks the pool: the runs
  in flight run again one at a time in a fresh pool, and the one that kills its worker
  alone gets a :class:`RunFailure`.
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import threading
import time
import traceback
from collections import OrderedDict, deque
from collections.abc import Callable, Generator, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from functools import partial
from typing import Any, Literal, TypeVar, overload

from carsim.errors import CarsimError, ConfigurationError
from carsim.experiment import RunResult, make_physics_plant, run_scenario
from carsim.plant import Plant
from carsim.roster import PlantChoice, parse_plants
from carsim.scenario import Scenario

R = TypeVar("R")
ErrorMode = Literal["raise", "return"]
Backend = Literal["processes", "threads"]
BACKENDS: tuple[str, ...] = ("processes", "threads")
#: Called by :func:`run_batch` after each run: (runs finished, total, the scenario just run).
BatchProgress = Callable[[int, int, Scenario], None]

#: Modules the fork server imports once, so that workers start warm (``scipy.integrate``,
#: which carsim imports lazily, costs a fresh process more than a short run: ~1 s).
#: carsim.fast.loop brings numba and the cached compiled loop (~1-2 s per fresh process;
#: skipped by the fork server if numba is missing).
_PRELOAD = ["carsim.experiment", "carsim.physics.plant", "carsim.physics.linkage",
            "carsim.batch", "scipy.integrate", "carsim.fast.loop", "carsim.fast.kinematic"]


#: Car configurations whose MuJoCo plant a worker process keeps (the least recently used
#: is dropped): a batch over many cars must not hold a model for each.
WORKER_PLANTS = 4
_worker_plants: OrderedDict[object, Plant] = OrderedDict()


def worker_physics_plant(scenario: Scenario) -> Plant:
    """The scenario's MuJoCo plant, built once per process and car configuration, reused.

    The ``physics_factory`` of the process backend's runs, keyed as
    :func:`carsim.threads.cached_physics_plant` keys its per-thread plants
    (:func:`carsim.threads.plant_key`); at most :data:`WORKER_PLANTS` are kept. An
    unhashable configuration gets a fresh plant.
    """
    from carsim.threads import plant_key, reseeded

    key = plant_key(scenario)
    if key is None:
        return make_physics_plant(scenario)
    plant = _worker_plants.pop(key, None)
    if plant is None:
        plant = make_physics_plant(scenario)
    _worker_plants[key] = plant
    while len(_worker_plants) > WORKER_PLANTS:
        _worker_plants.popitem(last=False)
    return reseeded(plant, scenario)


#: How often a worker checks that the driver that started it is still alive [s].
DRIVER_POLL = 1.0


def _watch_driver(driver: int) -> None:
    """Worker initializer: exit the worker once the driver process ``driver`` is gone.

    A driver killed outright (SIGKILL) cannot shut its pool down; its workers would stay,
    each holding a MuJoCo model and numba's compiled loop. A daemon thread polls the driver.
    """
    def watch() -> None:
        while True:
            time.sleep(DRIVER_POLL)
            try:
                os.kill(driver, 0)
            except ProcessLookupError:
                os._exit(1)
            except PermissionError:  # alive, owned by another user: not our driver's case
                continue

    threading.Thread(target=watch, name="carsim-driver-watch", daemon=True).start()


def available_cores() -> int:
    """Number of CPU cores this process may run on (affinity-aware), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not on Linux
        return max(1, os.cpu_count() or 1)


def _context() -> multiprocessing.context.BaseContext:
    """The multiprocessing context of the pools: forkserver (preloaded) or spawn."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(_PRELOAD)  # only if this process's fork server is not running
    return ctx


@dataclass(frozen=True)
class RunFailure:
    """A run that raised, in place of its outcome.

    Attributes
    ----------
    index : int
        Position of the scenario in the batch.
    scenario : Scenario
        What was run.
    error : BaseException
        What the run raised, rebuilt here with its type, message and attributes.
    traceback : str
        The formatted traceback, the worker's included.
    """

    index: int
    scenario: Scenario
    error: BaseException
    traceback: str

    def describe(self) -> str:
        """One line: ``#index 'name': ExceptionType: message``."""
        return f"#{self.index} {self.scenario.name!r}: {type(self.error).__name__}: {self.error}"


#: What :func:`iter_batch` returns: a generator of (input index, outcome or RunFailure).
Batch = Generator[tuple[int, R | RunFailure], None, None]


def _failure(index: int, scenario: Scenario, exc: BaseException) -> RunFailure:
    return RunFailure(index, scenario, exc, "".join(traceback.format_exception(exc)))


class BatchError(CarsimError):
    """A run of a batch failed.

    Attributes
    ----------
    failures : list of RunFailure
        The failed runs, by index.
    total : int
        Runs in the batch.
    cancelled : list of int
        Indices whose results were not collected because the batch stopped.
    """

    def __init__(self, failures: Sequence[RunFailure], total: int,
                 cancelled: Sequence[int] = ()) -> None:
        self.failures = sorted(failures, key=lambda f: f.index)
        self.total = total
        self.cancelled = sorted(cancelled)
        lines = [f"{len(self.failures)} of {total} scenario run(s) failed:"]
        lines += [f"  {f.describe()}" for f in self.failures]
        if self.cancelled:
            lines.append(f"  ({len(self.cancelled)} not collected: the batch stopped at the"
                         " first failure; use errors='return' to run them all)")
        super().__init__("\n".join(lines))

    def __reduce__(self) -> tuple[object, ...]:  # picklable across processes
        return (type(self), (self.failures, self.total, self.cancelled))


def _call(run_blob: bytes, scenario_blob: bytes) -> object:
    """Worker entry: unpickle the run and the scenario, run, raise only what unpickles."""
    try:
        run, scenario = pickle.loads(run_blob), pickle.loads(scenario_blob)
    except Exception as exc:
        raise ConfigurationError(
            f"the worker could not unpickle the run ({type(exc).__name__}: {exc}); its classes"
            " and functions must be importable (defined in a module, not in a script's"
            " __main__)") from exc
    try:
        return run(scenario)
    except Exception as exc:
        try:
            pickle.loads(pickle.dumps(exc))
        except Exception:
            kind = f"{type(exc).__module__}.{type(exc).__qualname__}"
            raise CarsimError(f"{kind}: {exc} (rebuilt as a CarsimError: the exception does"
                              " not pickle)") from exc
        raise


class BatchPool:
    """Reusable worker processes for :func:`iter_batch` and :func:`run_batch`: ``workers``
    runs at a time (default: the available cores), started on first use."""

    def __init__(self, workers: int | None = None) -> None:
        self.workers = _check_workers(workers)
        self._executor: ProcessPoolExecutor | None = None

    @property
    def executor(self) -> ProcessPoolExecutor:
        """The process pool, started on first use (and again after it was closed)."""
        if self._executor is None:
            self._executor = ProcessPoolExecutor(self.workers, mp_context=_context(),
                                                 initializer=_watch_driver,
                                                 initargs=(os.getpid(),))
        return self._executor

    def close(self, wait: bool = True) -> None:
        """Stop the workers (by default waits for them to exit); a later use starts anew."""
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


def _dumps(obj: object, what: str) -> bytes:
    try:
        return pickle.dumps(obj)
    except Exception as exc:
        raise ConfigurationError(
            f"{what} cannot be sent to a worker process ({exc}); use module-level classes and"
            " functions (no lambdas or local classes), or workers=1") from exc


@overload
def iter_batch(scenarios: Iterable[Scenario], plant: PlantChoice | None = ..., *,
               workers: int | None = ..., pool: BatchPool | None = ..., run: None = ...,
               backend: Backend = ...) -> Batch[RunResult]: ...


@overload
def iter_batch(scenarios: Iterable[Scenario], plant: PlantChoice | None = ..., *,
               workers: int | None = ..., pool: BatchPool | None = ...,
               run: Callable[[Scenario], R], backend: Backend = ...) -> Batch[R]: ...


def iter_batch(scenarios: Iterable[Scenario], plant: PlantChoice | None = None, *,
               workers: int | None = None, pool: BatchPool | None = None,
               run: Callable[[Scenario], Any] | None = None,
               backend: Backend = "processes") -> Batch[Any]:
    """Run every scenario in parallel; yield ``(index, outcome)`` as each run finishes.

    Parameters
    ----------
    scenarios : iterable of Scenario
        What to run; each must pickle (built-in references and gains do).
    plant : str or sequence of str, optional
        Plants of the default run, ``run_scenario(scenario, plant)``
        (:func:`carsim.roster.parse_plants`); None: each scenario's own choice.
    workers : int, optional
        Worker processes (default: the available cores, at most one per scenario); ``1``
        runs in this process. Ignored if ``pool`` is given.
    pool : BatchPool, optional
        Workers to reuse; by default a pool is started for this call and shut down after.
    run : callable(Scenario) -> object, optional
        Instead of ``run_scenario``: a picklable module-level callable (any callable with
        ``backend="threads"``).
    backend : {"processes", "threads"}
        ``"threads"``: ``workers`` threads in this process over the compiled loop, which
        releases the GIL (:mod:`carsim.threads`; one MuJoCo model per thread and car
        configuration, reused); best for sweeps of the MuJoCo car alone. ``pool`` is ignored.

    Raises
    ------
    ConfigurationError
        At the call, on bad arguments or a scenario or ``run`` that does not pickle (named).
    """
    scs = list(scenarios)
    if plant is not None:
        plant = parse_plants(plant, "plant")
    for i, sc in enumerate(scs):
        if not isinstance(sc, Scenario):
            raise ConfigurationError(f"scenarios[{i}] is a {type(sc).__name__}, not a Scenario")
    if backend not in BACKENDS:
        raise ConfigurationError(f"backend={backend!r}; choose one of {', '.join(BACKENDS)}")
    if backend == "threads":
        from carsim.threads import cached_physics_plant, iter_threads

        fn = run if run is not None else partial(run_scenario, plant=plant,
                                                 physics_factory=cached_physics_plant)
        n = max(1, min(_check_workers(workers), len(scs)))
        return iter_threads(scs, fn, n, _cost, _failure)
    fn = run if run is not None else partial(run_scenario, plant=plant,
                                             physics_factory=worker_physics_plant)
    n = min(_check_workers(workers), len(scs)) if pool is None else pool.workers
    if pool is None and n <= 1:
        return _in_process(scs, fn)
    run_blob = _dumps(fn, f"the run function {fn!r}")
    blobs = [_dumps(sc, f"scenario #{i} {sc.name!r}") for i, sc in enumerate(scs)]
    return _pooled(scs, run_blob, blobs, pool if pool is not None else BatchPool(n),
                   own=pool is None)


def _in_process(scs: list[Scenario], fn: Callable[[Scenario], Any]) -> Batch[Any]:
    for i, sc in enumerate(scs):
        try:
            out = fn(sc)
        except Exception as exc:
            out = _failure(i, sc, exc)
        yield i, out


def _harvest(futures: Iterable[Future[Any]], running: dict[Future[Any], int],
             scs: list[Scenario]) -> tuple[list[tuple[int, Any]], list[int]]:
    """Outcomes of finished runs, and the indices of those whose worker died."""
    outcomes, died = [], []
    for fut in futures:
        i = running.pop(fut)
        try:
            outcomes.append((i, fut.result()))
        except BrokenProcessPool:
            died.append(i)
        except Exception as exc:
            outcomes.append((i, _failure(i, scs[i], exc)))
    return outcomes, died


def _pooled(scs: list[Scenario], run_blob: bytes, blobs: list[bytes], bp: BatchPool,
            own: bool) -> Batch[Any]:
    todo = deque(sorted(range(len(scs)), key=lambda i: -_cost(scs[i])))  # longest first
    suspects: deque[int] = deque()  # in flight when a worker died: rerun one at a time
    running: dict[Future[Any], int] = {}
    try:
        while todo or suspects or running:
            queue, limit = (suspects, 1) if suspects else (todo, bp.workers)
            while queue and len(running) < limit:
                i = queue.popleft()
                try:
                    running[bp.executor.submit(_call, run_blob, blobs[i])] = i
                except BrokenProcessPool:  # broke since the last wait
                    queue.appendleft(i)
                    if not running:  # a worker died idle: start a fresh pool
                        bp.close(wait=False)
                    break
            outcomes, died = _harvest(wait(running, return_when=FIRST_COMPLETED).done,
                                      running, scs)
            if died:  # every run in flight fails with BrokenProcessPool: collect them all
                more, also = _harvest(wait(running).done, running, scs)
                outcomes, died = outcomes + more, died + also
                bp.close(wait=False)
                if len(died) == 1:
                    outcomes.append((died[0], _failure(died[0], scs[died[0]], CarsimError(
                        "a worker process died while running this scenario (a crash in"
                        " native code, or out of memory?)"))))
                else:
                    suspects.extend(sorted(died))
            yield from outcomes
    finally:
        for fut in running:
            fut.cancel()
        if own:  # in the background: a worker still starting needs the pool to exist, and
            # the caller need not wait for runs still in flight
            threading.Thread(target=bp.close, name="carsim-batch-close", daemon=True).start()


@overload
def run_batch(scenarios: Sequence[Scenario], plant: PlantChoice | None = ...,
              workers: int | None = ..., *, errors: Literal["raise"] = ...,
              pool: BatchPool | None = ..., progress: BatchProgress | None = ...,
              backend: Backend = ...) -> list[RunResult]: ...


@overload
def run_batch(scenarios: Sequence[Scenario], plant: PlantChoice | None = ...,
              workers: int | None = ..., *, errors: Literal["return"],
              pool: BatchPool | None = ..., progress: BatchProgress | None = ...,
              backend: Backend = ...) -> list[RunResult | RunFailure]: ...


def run_batch(scenarios: Sequence[Scenario], plant: PlantChoice | None = None,
              workers: int | None = None, *, errors: ErrorMode = "raise",
              pool: BatchPool | None = None, progress: BatchProgress | None = None,
              backend: Backend = "processes") -> list[RunResult] | list[RunResult | RunFailure]:
    """Run every scenario through :func:`~carsim.experiment.run_scenario`, in parallel.

    Parameters
    ----------
    scenarios, plant, workers, pool, backend
        As in :func:`iter_batch`.
    errors : {"raise", "return"}
        ``"raise"``: the first failed run stops the batch with a :class:`BatchError`
        (chained to the run's exception); ``"return"``: a :class:`RunFailure` in its place.
    progress : callable(done, total, scenario), optional
        Called in this process as each run finishes (in completion order).

    Returns
    -------
    list of RunResult (or RunFailure with ``errors="return"``)
        In the order of ``scenarios``.
    """
    if errors not in ("raise", "return"):
        raise ConfigurationError(f"errors={errors!r}; choose 'raise' or 'return'")
    scs = list(scenarios)
    out: list[RunResult | RunFailure | None] = [None] * len(scs)
    it = iter_batch(scs, plant, workers=workers, pool=pool, backend=backend)
    try:
        for done, (i, outcome) in enumerate(it, start=1):
            out[i] = outcome
            if progress is not None:
                progress(done, len(scs), scs[i])
            if isinstance(outcome, RunFailure) and errors == "raise":
                cancelled = [j for j, o in enumerate(out) if o is None]
                raise BatchError([outcome], len(scs), cancelled) from outcome.error
    finally:
        it.close()
    return out  # type: ignore[return-value]


__all__ = ["BACKENDS", "BatchError", "BatchPool", "RunFailure", "available_cores", "iter_batch",
           "run_batch", "worker_physics_plant"]
