"""Sweeps on threads over the compiled loop equal serial runs bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from carsim import threads
from carsim.batch import RunFailure, iter_batch, run_batch
from carsim.errors import ConfigurationError
from carsim.experiment import run_scenario
from carsim.physics import PhysicsConfig
from carsim.scenario import Scenario, get_scenario
from carsim.trajectory import Trajectory

_ARRAYS = ("t", "state", "measured", "compensator", "inputs", "reference", "qpos")


def _same(a: Trajectory, b: Trajectory) -> bool:
    return (all(np.array_equal(getattr(a, k), getattr(b, k)) for k in _ARRAYS)
            and a.signals.keys() == b.signals.keys()
            and all(np.array_equal(a.signals[k], b.signals[k]) for k in a.signals)
            and a.events == b.events)


def _sweep() -> list[Scenario]:
    """Two car configurations (timestep, latency), several noise seeds and offsets."""
    base = get_scenario("lane_change").with_(horizon=0.6)
    out = []
    for i in range(6):
        phys = PhysicsConfig(timestep=0.001 if i % 2 else 0.002,
                              noise_std=(1e-3, 1e-3, 1e-3, 0.0), seed=i)
        out.append(base.with_(name=f"lc{i}", physics=phys, u1=base.u1 + 0.05 * i))
    return out


def test_threads_equal_serial_runs() -> None:
    scs = _sweep()
    got = run_batch(scs, "physics", workers=2, backend="threads")
    for sc, res in zip(scs, got, strict=True):
        want = run_scenario(sc, "physics")
        assert res.loops["physics"] == "compiled"
        assert _same(want.runs["physics"], res.runs["physics"]), sc.name


def test_a_thread_reuses_its_plant_per_configuration() -> None:
    a, b = _sweep()[:2]
    pa = threads.cached_physics_plant(a)
    assert threads.cached_physics_plant(a.with_(physics=PhysicsConfig(
        timestep=a.physics.timestep, noise_std=a.physics.noise_std, seed=99))) is pa
    assert pa.config.seed == 99
    assert threads.cached_physics_plant(b) is not pa


def test_a_failing_run_comes_back_as_a_failure() -> None:
    def run(sc: Scenario) -> str:
        if sc.name == "lc1":
            raise ConfigurationError("no")
        return sc.name

    out = dict(iter_batch(_sweep()[:3], workers=2, backend="threads", run=run))
    assert out[0] == "lc0" and out[2] == "lc2"
    assert isinstance(out[1], RunFailure) and isinstance(out[1].error, ConfigurationError)


def test_an_unknown_backend_is_refused() -> None:
    with pytest.raises(ConfigurationError, match="backend"):
        iter_batch(_sweep(), backend="fibres")  # type: ignore[call-overload]
