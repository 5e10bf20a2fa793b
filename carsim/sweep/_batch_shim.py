"""Temporary stand-in for ``carsim.batch.iter_batch`` (same signature), over a process pool.

TODO: delete this module once ``carsim.batch.iter_batch`` exists; :mod:`carsim.sweep.execute`
imports that one first and falls back to this shim only while it is missing.

Yields ``(index, outcome)`` as runs complete; ``outcome`` is ``run(scenario)`` or a
:class:`~carsim.batch.RunFailure` when the run raised or its worker died. At most
``2 * workers`` runs are in flight, so an interruption loses no more than those.
"""

from __future__ import annotations

import multiprocessing
import traceback
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from carsim.batch import RunFailure, available_cores
from carsim.experiment import run_scenario
from carsim.scenario import Scenario

_PRELOAD = ["carsim.experiment", "carsim.physics", "carsim.sweep.runrow"]


def _context() -> multiprocessing.context.BaseContext:
    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(_PRELOAD)
        return ctx
    return multiprocessing.get_context("spawn")


def _call(run: Callable[[Scenario], Any], sc: Scenario) -> tuple[bool, Any]:
    try:
        return True, run(sc)
    except Exception as exc:
        return False, (exc, "".join(traceback.format_exception(exc)))


def iter_batch(scenarios: Sequence[Scenario], plant: str = "both", *,
               workers: int | None = None, pool: Any = None,
               run: Callable[[Scenario], Any] | None = None,
               ) -> Iterator[tuple[int, Any]]:
    """Run every scenario, yielding ``(index, outcome)`` in completion order."""
    scs = list(scenarios)
    fn = run if run is not None else (lambda sc: run_scenario(sc, plant))  # noqa: E731
    n = min(workers or available_cores(), max(1, len(scs)))
    if n <= 1 or run is None:
        for i, sc in enumerate(scs):
            ok, out = _call(fn, sc)
            yield i, out if ok else RunFailure(i, sc, out[0], out[1])
        return
    ex = ProcessPoolExecutor(n, mp_context=_context())
    futures: dict[Future, int] = {}
    todo = iter(range(len(scs)))
    try:
        broken: list[int] = []

        def fill() -> None:
            while len(futures) < 2 * n and not broken:
                i = next(todo, None)
                if i is None:
                    return
                try:
                    futures[ex.submit(_call, fn, scs[i])] = i
                except BrokenProcessPool:  # a worker died: the rest runs in this process
                    broken.append(i)

        fill()
        while futures:
            done, _ = wait(futures, return_when=FIRST_COMPLETED)
            for fut in done:
                i = futures.pop(fut)
                try:
                    ok, out = fut.result()
                except Exception as exc:  # the worker died
                    ok, out = False, (exc, "".join(traceback.format_exception(exc)))
                yield i, out if ok else RunFailure(i, scs[i], out[0], out[1])
            fill()
        for i in [*broken, *todo]:
            ok, out = _call(fn, scs[i])
            yield i, out if ok else RunFailure(i, scs[i], out[0], out[1])
    finally:
        ex.shutdown(wait=False, cancel_futures=True)
