"""Parallel batches: bit-for-bit equal to serial runs, input order, failures named.

No timing assertions here: the speed-up is measured by ``benchmarks/batch_speed.py``.
The run functions below are module-level so that worker processes can unpickle them.
"""

from __future__ import annotations

import os
import pickle
import time
from dataclasses import replace
from functools import partial
from pathlib import Path

import numpy as np
import pytest

from carsim.batch import BatchError, BatchPool, RunFailure, iter_batch, run_batch
from carsim.cli import UsageError
from carsim.controller import SingularityPolicy
from carsim.errors import (
    CarsimError,
    ConfigurationError,
    ControllerSingularityError,
    RunError,
    SimulationError,
)
from carsim.experiment import RunFailedError, RunResult, run_scenario
from carsim.kinematics import CarState
from carsim.outputs import DestinationBusyError, OutputError
from carsim.references import LaneChangeReference, ShuttleReference
from carsim.render import RenderUnavailableError
from carsim.scenario import Scenario, get_scenario
from carsim.sweep.resolve import points as sweep_points
from carsim.sweep.spec import parse_sweep

#: Seconds each run of the early-close test takes, so that it is still going when closed.
SLOW_RUN = 0.3


class _NoUnpickleError(Exception):
    """Pickles, but does not unpickle (``cls(*args)`` misses an argument)."""

    def __init__(self, name: str, code: int) -> None:
        super().__init__(f"{name} failed with code {code}")


def _name(sc: Scenario) -> str:
    return sc.name


def _name_unless_fail(sc: Scenario) -> str:
    if "fail" in sc.name:
        raise SimulationError(1.5, f"{sc.name} made to fail")
    return sc.name


def _raise_no_unpickle(sc: Scenario) -> str:
    raise _NoUnpickleError(sc.name, 3)


def _return_unpicklable(sc: Scenario) -> object:
    return lambda: sc


def _exit_if_crash(sc: Scenario) -> str:
    if sc.name == "crash":
        os._exit(3)  # as a native crash would: no exception, the process is gone
    return sc.name


def _touch_slowly(directory: str, sc: Scenario) -> str:
    Path(directory, sc.name).touch()
    time.sleep(SLOW_RUN)
    return sc.name


def _final_physics_state(sc: Scenario) -> bytes:
    """A compact outcome, as a sweep would keep: the final physics state's bytes."""
    return run_scenario(sc, "physics").runs["physics"].state[-1].tobytes()


def _named(*names: str) -> list[Scenario]:
    base = get_scenario("lane_change")
    return [base.with_(name=n) for n in names]


def _subclasses(cls: type) -> set[type]:
    return {c for sub in cls.__subclasses__() for c in {sub, *_subclasses(sub)}}


def _small_batch() -> list[Scenario]:
    """4 short runs of different lengths (the pool reorders them longest first)."""
    lane = get_scenario("lane_change")
    noisy = replace(lane.physics, noise_std=(0.002, 0.002, 0.001, 0.001), seed=7)
    return [
        lane.with_(name="lane_3s", horizon=3.0),
        get_scenario("figure_eight").with_(name="eight_5s", horizon=5.0),
        lane.with_(name="lane_noisy_4s", horizon=4.0, physics=noisy),
        get_scenario("shuttle").with_(name="shuttle_3s", horizon=3.0),
    ]


def _failing() -> Scenario:
    """A fast shuttle that reaches u1 = 0 at t ~ 1.5 s under the 'raise' policy."""
    return get_scenario("shuttle").with_(
        name="reverses_without_coasting",
        reference=ShuttleReference(amplitude=0.5, omega=1.0),
        initial=CarState(0.0, 0.0, 0.0, 0.0), u1=0.5, horizon=3.0,
        policy=SingularityPolicy(min_speed=0.02, on_zero_speed="raise"))


def _assert_same(a: RunResult, b: RunResult) -> None:
    assert a.scenario == b.scenario
    assert list(a.runs) == list(b.runs)
    for label, ra in a.runs.items():
        rb = b.runs[label]
        for attr in ("t", "state", "measured", "compensator", "inputs", "reference"):
            np.testing.assert_array_equal(getattr(ra, attr), getattr(rb, attr),
                                          err_msg=f"{a.scenario.name} {label} {attr}")
        assert (ra.qpos is None) == (rb.qpos is None)
        if ra.qpos is not None:
            np.testing.assert_array_equal(ra.qpos, rb.qpos)
        assert list(ra.signals) == list(rb.signals)
        for name, sig in ra.signals.items():
            np.testing.assert_array_equal(sig, rb.signals[name], err_msg=name)
        assert ra.events == rb.events
    assert list(a.metrics) == list(b.metrics)
    for name, m in a.metrics.items():
        assert m.value == b.metrics[name].value or (np.isnan(m.value)
                                                    and np.isnan(b.metrics[name].value)), name


@pytest.fixture(scope="module")
def batch() -> list[Scenario]:
    return _small_batch()


@pytest.fixture(scope="module")
def serial(batch: list[Scenario]) -> list[RunResult]:
    return [run_scenario(sc, "both") for sc in batch]


@pytest.fixture(scope="module")
def pool():
    with BatchPool(2) as p:
        yield p


@pytest.mark.slow
def test_scenarios_and_results_pickle(batch: list[Scenario], serial: list[RunResult]) -> None:
    for sc in batch:
        assert pickle.loads(pickle.dumps(sc)) == sc
    _assert_same(pickle.loads(pickle.dumps(serial[0])), serial[0])


@pytest.mark.slow
def test_parallel_batch_equals_serial_bit_for_bit(batch, serial) -> None:
    results = run_batch(batch, "both", workers=2)
    assert [r.scenario.name for r in results] == [sc.name for sc in batch]
    for a, b in zip(serial, results, strict=True):
        _assert_same(a, b)


@pytest.mark.slow
def test_reused_pool_and_in_process_batch_equal_serial(batch, serial, pool) -> None:
    for results in (run_batch(batch, pool=pool), run_batch(batch, pool=pool),
                    run_batch(batch[:2], workers=1)):
        assert [r.scenario.name for r in results] == [sc.name for sc in batch[:len(results)]]
        for a, b in zip(serial, results, strict=False):
            _assert_same(a, b)
    streamed = dict(iter_batch(batch, pool=pool))
    assert sorted(streamed) == list(range(len(batch)))
    for i, result in streamed.items():
        assert isinstance(result, RunResult)
        _assert_same(serial[i], result)


@pytest.mark.slow
def test_single_plant_choice(batch, pool) -> None:
    (r,) = run_batch(batch[:1], "kinematic", pool=pool)
    assert set(r.runs) == {"kinematic-continuous", "kinematic-sampled"}


@pytest.mark.slow
def test_failing_scenario_is_named_and_keeps_its_error(batch, pool) -> None:
    scs = [batch[0], _failing(), batch[3]]
    with pytest.raises(BatchError, match="reverses_without_coasting") as info:
        run_batch(scs, pool=pool)
    err = info.value
    assert "#1" in str(err) and "ControllerSingularityError" in str(err)
    assert [f.index for f in err.failures] == [1]
    cause = err.__cause__
    assert isinstance(cause, ControllerSingularityError)
    assert cause.cause == "speed" and 1.0 < cause.t < 2.0
    assert "Traceback" in err.failures[0].traceback
    # The pool is still usable afterwards.
    (again,) = run_batch(batch[:1], pool=pool)
    assert again.scenario.name == batch[0].name


@pytest.mark.slow
def test_failing_scenario_in_process_is_named_too(batch) -> None:
    with pytest.raises(BatchError, match="#0 'reverses_without_coasting'") as info:
        run_batch([_failing(), batch[0]], workers=1)
    assert info.value.cancelled == [1]
    assert isinstance(info.value.__cause__, ControllerSingularityError)


@pytest.mark.slow
def test_errors_return_puts_the_failure_in_place(batch, serial, pool) -> None:
    out = run_batch([batch[0], _failing(), batch[3]], errors="return", pool=pool)
    assert isinstance(out[1], RunFailure) and out[1].index == 1
    assert isinstance(out[1].error, ControllerSingularityError)
    assert "reverses_without_coasting" in out[1].describe()
    assert isinstance(out[0], RunResult) and isinstance(out[2], RunResult)
    _assert_same(serial[0], out[0])
    _assert_same(serial[3], out[2])


@pytest.mark.slow
def test_unpicklable_scenario_is_refused_with_its_name(batch) -> None:
    class LocalReference(LaneChangeReference):  # local classes do not pickle
        pass

    bad = batch[0].with_(name="local_ref", reference=LocalReference(
        speed=1.0, offset=3.0, t_change=20.0, duration=8.0))
    with pytest.raises(ConfigurationError, match="local_ref"):
        run_batch([batch[0], bad], workers=2)


def test_bad_arguments() -> None:
    sc = get_scenario("lane_change")
    with pytest.raises(ConfigurationError, match="plant"):
        run_batch([sc], plant="mujoco")  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="workers"):
        run_batch([sc], workers=0)
    with pytest.raises(ConfigurationError, match="Scenario"):
        run_batch(["lane_change"])  # type: ignore[list-item]
    assert run_batch([]) == []


def _points(doc: dict) -> list[Scenario]:
    """The scenarios of a sweep document: the one grid of scenarios (carsim.sweep)."""
    spec = parse_sweep({"name": "grid", "base": "lane_change", **doc})
    return [p.scenario for p in sweep_points(spec)]


def test_grid_product_order_names_and_values() -> None:
    base = get_scenario("lane_change").with_(horizon=5.0)
    scs = _points({"set": {"horizon": 5.0},
                   "axes": {"physics.seed": [1, 2], "control_period": [0.01, 0.005]},
                   "start_poses": {"x": [0.1], "y": [-0.2], "theta": [0.0, 0.05],
                                   "relative": True}})
    assert len(scs) == 8
    assert len({sc.name for sc in scs}) == 8
    assert scs[0].name == "grid#0"
    assert [sc.physics.seed for sc in scs] == [1, 1, 1, 1, 2, 2, 2, 2]
    assert [sc.control_period for sc in scs[:4]] == [0.01, 0.01, 0.005, 0.005]
    last = scs[-1]
    assert last.initial == CarState(base.initial.x + 0.1, base.initial.y - 0.2,
                                    base.initial.theta + 0.05, base.initial.psi)
    assert last.horizon == base.horizon and last.reference == base.reference
    # Physics options by key.
    (lat,) = _points({"axes": {"physics.latency": [0.002]}})
    assert lat.physics.latency == 0.002 and lat.name == "grid#0"
    (same,) = _points({"axes": {"horizon": [base.horizon]}, "set": {}})
    assert same.with_(name=base.name) == base


def test_grid_errors_name_the_problem() -> None:
    with pytest.raises(ConfigurationError, match="unknown key 'wheelbase'"):
        _points({"axes": {"wheelbase": [1.0]}})
    with pytest.raises(ConfigurationError, match="no values"):
        _points({"axes": {"physics.seed": []}})
    point = r"point #0 \(control_period=0.0015\)"
    with pytest.raises(ConfigurationError, match=point):
        _points({"axes": {"control_period": [0.0015]}})  # not a multiple of the 1 ms step


@pytest.mark.slow
def test_progress_reports_every_run(batch, pool) -> None:
    seen: list[tuple[int, int, str]] = []
    run_batch(batch, "kinematic", pool=pool,
              progress=lambda done, total, sc: seen.append((done, total, sc.name)))
    assert [d for d, _, _ in seen] == [1, 2, 3, 4]
    assert {t for _, t, _ in seen} == {4}
    assert sorted(n for _, _, n in seen) == sorted(sc.name for sc in batch)


def _failed_run_error() -> RunFailedError:
    """A real failed run: parking from theta0 = 0.3 rad goes singular within 2 s."""
    sc = get_scenario("parking").with_(initial=CarState(1.0, 10.0, 0.3, 0.0), horizon=5.0)
    with pytest.raises(RunFailedError) as info:
        run_scenario(sc, "kinematic", keep_partial=True)
    return info.value


def test_every_error_a_run_can_raise_pickles(batch) -> None:
    failure = RunFailure(1, batch[0], SimulationError(1.0, "diverged"), "Traceback ...")
    errors = [CarsimError("plain"), ConfigurationError("bad value"),
              ControllerSingularityError(1.5, {"x": 1.0, "u1": 0.0}, "speed", "u1 -> 0"),
              SimulationError(2.0, "diverged"), RunError(0.5, "a toy cause", {"x": 0.0}),
              RenderUnavailableError("no EGL"),
              BatchError([failure], 3, [2]), OutputError("refused"),
              DestinationBusyError("held by pid 1"), UsageError("bad option"),
              _failed_run_error()]
    # A new carsim error class must be added here (and pickle) for this test to pass.
    assert {type(e) for e in errors} == {CarsimError} | _subclasses(CarsimError)
    for err in errors:
        back = pickle.loads(pickle.dumps(err))
        assert type(back) is type(err) and str(back) == str(err) and back.args == err.args
        assert {k: repr(v) for k, v in vars(back).items()} == {
            k: repr(v) for k, v in vars(err).items()}
    with pytest.raises(TypeError):  # what the worker guards against
        pickle.loads(pickle.dumps(_NoUnpickleError("x", 1)))


def test_iter_batch_in_process_streams_outcomes_in_order() -> None:
    scs = _named("a", "b_fail", "c")
    out = list(iter_batch(scs, workers=1, run=_name_unless_fail))
    assert [i for i, _ in out] == [0, 1, 2]
    assert out[0][1] == "a" and out[2][1] == "c"
    failure = out[1][1]
    assert isinstance(failure, RunFailure) and failure.index == 1
    assert isinstance(failure.error, SimulationError) and failure.error.t == 1.5
    assert "b_fail" in failure.describe() and "Traceback" in failure.traceback


@pytest.mark.slow
def test_iter_batch_custom_run_in_workers_equals_in_process(batch, pool) -> None:
    scs = batch[:3]
    streamed = dict(iter_batch(scs, pool=pool, run=_final_physics_state))
    assert streamed == dict(iter_batch(scs, workers=1, run=_final_physics_state))
    assert sorted(streamed) == [0, 1, 2] and all(isinstance(v, bytes) for v in streamed.values())
    with pytest.raises(ConfigurationError, match="run function"):
        iter_batch(scs, pool=pool, run=lambda sc: sc.name)


@pytest.mark.slow
def test_errors_that_do_not_travel_back_do_not_hang_the_pool(pool) -> None:
    scs = _named("a", "b")
    out = dict(iter_batch(scs, pool=pool, run=_raise_no_unpickle))
    for i, failure in out.items():
        assert isinstance(failure, RunFailure) and type(failure.error) is CarsimError
        assert "_NoUnpickleError" in str(failure.error) and scs[i].name in str(failure.error)
        assert "does not pickle" in str(failure.error)
    out = dict(iter_batch(scs, pool=pool, run=_return_unpicklable))
    assert all(isinstance(f, RunFailure) for f in out.values())
    assert dict(iter_batch(scs, pool=pool, run=_name)) == {0: "a", 1: "b"}


@pytest.mark.slow
def test_dead_worker_is_reported_for_its_run() -> None:
    scs = _named("a", "crash", "b", "c")
    with BatchPool(2) as own:
        out = dict(iter_batch(scs, pool=own, run=_exit_if_crash))
        assert sorted(out) == [0, 1, 2, 3]
        assert {i: v for i, v in out.items() if i != 1} == {0: "a", 2: "b", 3: "c"}
        failure = out[1]
        assert isinstance(failure, RunFailure) and failure.scenario.name == "crash"
        assert "worker process died" in str(failure.error)
        assert dict(iter_batch(scs[:2], pool=own, run=_name)) == {0: "a", 1: "crash"}


@pytest.mark.slow
def test_closing_early_cancels_pending_runs(tmp_path, pool) -> None:
    scs = _named(*(f"s{i}" for i in range(8)))
    run = partial(_touch_slowly, str(tmp_path))
    for i, name in iter_batch(scs, pool=pool, run=run):
        assert name == scs[i].name
        break
    time.sleep(2 * SLOW_RUN)  # runs still in a worker finish there
    started = {p.name for p in tmp_path.iterdir()}
    assert 1 <= len(started) <= pool.workers  # one run per worker at a time: none queued
    # The pool is still usable, and a generator closed before its first run starts no pool.
    assert dict(iter_batch(scs[:2], pool=pool, run=_name)) == {0: "s0", 1: "s1"}
    iter_batch(scs, workers=2, run=run).close()
    assert {p.name for p in tmp_path.iterdir()} == started


def test_a_worker_keeps_the_plants_of_its_last_cars() -> None:
    from carsim import batch as batch_module

    batch_module._worker_plants.clear()
    lane = get_scenario("lane_change")
    first = batch_module.worker_physics_plant(lane)
    again = batch_module.worker_physics_plant(lane.with_(physics=replace(lane.physics, seed=7)))
    assert again is first and again.config.seed == 7  # the seed is read at reset
    cars = [lane.with_(physics=replace(lane.physics, latency=0.01 * k))
            for k in range(1, batch_module.WORKER_PLANTS + 1)]
    for sc in cars:
        assert batch_module.worker_physics_plant(sc) is not first
    assert len(batch_module._worker_plants) == batch_module.WORKER_PLANTS
    assert batch_module.worker_physics_plant(lane) is not first  # the oldest was dropped
    batch_module._worker_plants.clear()
