"""Scenario runs on threads over the compiled loop: ``iter_batch(..., backend="threads")``.

The compiled loop (:mod:`carsim.fast.loop`) releases the GIL for the whole run, so physics
runs on threads use the cores without worker processes: nothing is pickled, results need
not travel, and a MuJoCo model is built once per worker thread and car configuration
(:func:`cached_physics_plant`, one ``MjModel`` + ``MjData`` per thread) and reset for every
run. Results are bit for bit those of serial runs (tests/test_fast_threads.py): a run
starts from :meth:`MujocoPlant.reset`, which restores the whole ``mjData`` from the
keyframe and re-seeds the noise generator.

Only the compiled part runs in parallel: the kinematic runs, the Python fallback, metrics
and logging hold the GIL, so ``plant="physics"`` sweeps gain most; a batch that needs the
Python loop gains nothing from threads (use processes).
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Callable, Generator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from typing import Any

from carsim.plant import Plant
from carsim.scenario import Scenario

_local = threading.local()


def plant_key(scenario: Scenario) -> object | None:
    """The key under which a scenario's MuJoCo plant can be kept and reused: its car
    parameters, its vehicle and :class:`~carsim.physics.PhysicsConfig` without the noise
    seed (read only at :meth:`~carsim.physics.MujocoPlant.reset`); None if unhashable."""
    key = (dataclasses.replace(scenario.physics, seed=0), scenario.params, scenario.vehicle)
    try:
        hash(key)
    except TypeError:
        return None
    return key


def reseeded(plant: Plant, scenario: Scenario) -> Plant:
    """A kept plant given ``scenario``'s noise seed (its own configuration otherwise)."""
    kept = plant.config  # type: ignore[attr-defined]
    plant.config = dataclasses.replace(  # type: ignore[attr-defined]
        kept, seed=scenario.physics.seed)
    return plant


def cached_physics_plant(scenario: Scenario) -> Plant:
    """The scenario's MuJoCo plant, built once per thread and car configuration, then reused.

    A ``physics_factory`` for :func:`carsim.experiment.run_scenario`, keyed by
    :func:`plant_key`; an unhashable configuration gets a fresh plant.
    """
    from carsim.experiment import make_physics_plant

    key = plant_key(scenario)
    if key is None:
        return make_physics_plant(scenario)
    cache: dict[object, Plant] = _local.__dict__.setdefault("plants", {})
    plant = cache.get(key)
    if plant is None:
        plant = cache[key] = make_physics_plant(scenario)
    return reseeded(plant, scenario)


def iter_threads(scs: Sequence[Scenario], fn: Callable[[Scenario], Any], workers: int,
                 cost: Callable[[Scenario], float],
                 failure: Callable[[int, Scenario, BaseException], Any],
                 ) -> Generator[tuple[int, Any], None, None]:
    """``(index, fn(scenario) or failure(...))`` as each run finishes on ``workers`` threads.

    Runs start longest first (``cost``), one per thread at a time; closing the generator
    starts nothing more (runs in flight finish, their results dropped).
    """
    todo = sorted(range(len(scs)), key=lambda i: -cost(scs[i]))
    ex = ThreadPoolExecutor(workers, thread_name_prefix="carsim-run")
    running: dict[Future[Any], int] = {}
    try:
        while todo or running:
            while todo and len(running) < workers:
                i = todo.pop(0)
                running[ex.submit(fn, scs[i])] = i
            done = wait(running, return_when=FIRST_COMPLETED).done
            for fut in sorted(done, key=lambda f: running[f]):
                i = running.pop(fut)
                exc = fut.exception()
                yield i, (failure(i, scs[i], exc) if exc is not None else fut.result())
    finally:
        ex.shutdown(wait=False, cancel_futures=True)


__all__ = ["cached_physics_plant", "iter_threads"]
