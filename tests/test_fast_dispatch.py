"""run_scenario's physics run: the compiled loop where it can, the Python loop otherwise.

The Python loop (``CARSIM_LOOP=python``) is the reference: every log of the run the report
uses is compared bit for bit (np.array_equal; events by equality), for every built-in
scenario at 100 Hz (full horizon) and 1 kHz (the first :data:`KHZ_HORIZON` seconds, to keep
the slow tier's time sane), and the failure path (typed error, partial log) is the same.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from carsim.controller import SingularityPolicy
from carsim.errors import ControllerSingularityError
from carsim.experiment import RunFailedError, make_physics_plant, run_scenario
from carsim.fast import dispatch
from carsim.physics import MujocoPlant, PhysicsConfig
from carsim.references import ShuttleReference
from carsim.scenario import SCENARIOS, Scenario, get_scenario
from carsim.trajectory import Trajectory

#: Horizon of the 1 kHz comparisons [s]: the Python loop runs a 1 kHz control at ~0.25x
#: the physics limit, so full horizons (782 s of simulated time) would cost minutes.
KHZ_HORIZON = 30.0

_ARRAYS = ("t", "state", "measured", "compensator", "inputs", "reference", "qpos")


def _equal(a: np.ndarray | None, b: np.ndarray | None) -> bool:
    if a is None or b is None:
        return a is b
    return np.array_equal(a, b, equal_nan=True)


def differences(a: Trajectory, b: Trajectory) -> list[str]:
    """Names of the logs that are not bit-identical between ``a`` and ``b``.

    ``nan`` equals ``nan``: a failed run logs ``nan`` commands at its failing instant.
    """
    bad = [k for k in _ARRAYS if not _equal(getattr(a, k), getattr(b, k))]
    if list(a.signals) != list(b.signals):
        bad.append("signal names")
    bad += [f"signal {k}" for k in a.signals
            if k in b.signals
            and not _equal(a.signals[k], b.signals[k])]
    if a.events != b.events:
        bad.append("events")
    return bad


def _physics(sc: Scenario, loop: str, monkeypatch: pytest.MonkeyPatch,
             **kw: object) -> tuple[Trajectory, str]:
    with monkeypatch.context() as m:
        m.setenv(dispatch.LOOP_ENV, loop)
        res = run_scenario(sc, "physics", **kw)  # type: ignore[arg-type]
    return res.runs["physics"], res.loops["physics"]


class _PlantVariant(MujocoPlant):
    """A plant type the compiled loop does not know (it could override any method)."""


def _variant(sc: Scenario) -> MujocoPlant:
    plant = make_physics_plant(sc)
    plant.__class__ = _PlantVariant
    return plant


def test_short_runs_are_compiled_and_equal(monkeypatch: pytest.MonkeyPatch) -> None:
    for period in (0.01, 0.001):
        sc = get_scenario("lane_change").with_(horizon=0.5, control_period=period)
        ref, how_ref = _physics(sc, "python", monkeypatch)
        fast, how = _physics(sc, "auto", monkeypatch)
        assert (how_ref, how) == ("python", "compiled")
        assert not differences(ref, fast)


def test_an_unsupported_plant_runs_python_with_a_note(monkeypatch: pytest.MonkeyPatch,
                                                      capsys: pytest.CaptureFixture) -> None:
    sc = get_scenario("lane_change").with_(horizon=0.3)
    dispatch._said.clear()
    got, how = _physics(sc, "auto", monkeypatch, physics_factory=_variant)
    err = capsys.readouterr().err.strip().splitlines()
    assert how == "python"
    assert err == ["carsim: the physics run uses the Python loop:"
                   " plant _PlantVariant is not the MuJoCo plant"]
    ref, _ = _physics(sc, "python", monkeypatch)
    assert not differences(ref, got)


def test_progress_is_reported_by_the_compiled_loop(monkeypatch: pytest.MonkeyPatch) -> None:
    sc = get_scenario("lane_change").with_(horizon=1.0)
    seen: list[float] = []
    chunked, how = _physics(sc, "auto", monkeypatch,
                            progress=lambda label: lambda t, h: seen.append(t))
    assert how == "compiled"
    assert len(seen) >= 50 and seen == sorted(seen) and seen[-1] == pytest.approx(1.0)
    ref, _ = _physics(sc, "python", monkeypatch)  # a run made of ~100 calls: the same logs
    assert not differences(ref, chunked)


@pytest.mark.slow
@pytest.mark.parametrize("period", [0.01, 0.001])
@pytest.mark.parametrize("name", list(SCENARIOS))
def test_builtin_scenarios_bit_identical(name: str, period: float,
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    sc = get_scenario(name).with_(control_period=period)
    if period < 0.01:
        sc = sc.with_(horizon=min(sc.horizon, KHZ_HORIZON))
    ref, _ = _physics(sc, "python", monkeypatch)
    fast, how = _physics(sc, "auto", monkeypatch)
    assert how == "compiled"
    assert not differences(ref, fast)


def _singular_shuttle() -> Scenario:
    ref = ShuttleReference(omega=0.5, amplitude=1.0)
    s0 = ref.sample(0.0)
    return get_scenario("shuttle").with_(
        reference=ref, horizon=5.0, u1=math.hypot(s0.vx, s0.vy),
        policy=SingularityPolicy(min_speed=0.02), physics=PhysicsConfig())


@pytest.mark.slow
def test_a_singular_run_fails_the_same_way(monkeypatch: pytest.MonkeyPatch) -> None:
    sc = _singular_shuttle()
    out = {}
    for loop in ("python", "auto"):
        with monkeypatch.context() as m:
            m.setenv(dispatch.LOOP_ENV, loop)
            with pytest.raises(ControllerSingularityError) as bare:
                run_scenario(sc, "physics")
            with pytest.raises(RunFailedError) as kept:
                run_scenario(sc, "physics", keep_partial=True)
        out[loop] = (str(bare.value), str(kept.value), kept.value.result.runs["physics"],
                     kept.value.result.failure.error)
    (msg_p, kept_p, log_p, err_p), (msg_f, kept_f, log_f, err_f) = out["python"], out["auto"]
    assert msg_f == msg_p and kept_f == kept_p
    assert type(err_f) is type(err_p) and err_f.t == err_p.t
    assert len(log_p.t) > 1 and math.isnan(log_p.inputs[-1, 0])
    assert not differences(log_p, log_f)


def _fallback_run(prelude: str) -> subprocess.CompletedProcess[str]:
    """A short physics run in a fresh interpreter after ``prelude``; prints the loop used."""
    code = (prelude
            + "from carsim.experiment import run_scenario\n"
            "from carsim.scenario import get_scenario\n"
            "r = run_scenario(get_scenario('lane_change').with_(horizon=0.2), 'physics')\n"
            "print(r.loops['physics'])\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=300, check=True)
    assert p.stdout.strip() == "python"
    assert len(p.stderr.strip().splitlines()) == 1, p.stderr
    return p


@pytest.mark.slow
def test_without_numba_the_python_loop_runs_with_a_note() -> None:
    p = _fallback_run("import sys; sys.modules['numba'] = None\n")
    assert "the compiled loop cannot be loaded" in p.stderr and "numba" in p.stderr


@pytest.mark.slow
def test_a_compiled_loop_that_fails_to_load_falls_back_with_its_reason() -> None:
    """Not only a missing numba: any error building the compiled loop (here the guard's JIT)."""
    p = _fallback_run("import llvmlite.binding as b\n"
                      "def refuse(*a, **k):\n"
                      "    raise RuntimeError('no JIT on this platform')\n"
                      "b.create_mcjit_compiler = refuse\n")
    assert "cannot be loaded: RuntimeError: no JIT on this platform" in p.stderr, p.stderr
