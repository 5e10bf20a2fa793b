"""Rescaled references on the compiled loops, bit for bit with the Python loop.

The sweeps' ``speed_scale`` (:class:`carsim.sweep.timescale.TimeScaledReference`) and a
scenario scaled to another car (:class:`carsim.references.scaled.ScaledReference`), alone
and nested, around every built-in reference kind: the compiled kernel's sample equals the
wrapper's ``sample`` (==), and the compiled kinematic and physics runs log the Python
loop's arrays (``np.array_equal``, :func:`test_fast_dispatch.differences`).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from test_fast_dispatch import differences

from carsim.errors import CarsimError
from carsim.experiment import make_physics_plant
from carsim.fast import dispatch, kernels
from carsim.fast.reference import reference_arrays, reference_log
from carsim.kinematic_plant import KinematicPlant
from carsim.plant import Plant
from carsim.references import REFERENCES, Reference
from carsim.references.scaled import ScaledReference
from carsim.scaling import scale_geometry
from carsim.scenario import SCENARIOS, Scenario, get_scenario
from carsim.simulate import run_sampled as python_loop
from carsim.simulate import take_partial
from carsim.sweep.resolve import time_scaled
from carsim.sweep.timescale import TimeScaledReference
from carsim.trajectory import Trajectory

#: Horizon of the runs of the fast tier [s]: enough periods for every term of the law
#: (reference, compensator, policy) to have been exercised, cheap on the Python loop.
SHORT_HORIZON = 3.0
#: Horizon of the slow tier's runs [s].
LONG_HORIZON = 20.0

#: Rescalings of a reference: (id, wrap).
WRAPPINGS: list[tuple[str, Callable[[Reference], Reference]]] = [
    ("time0.5", lambda r: TimeScaledReference(r, 0.5)),
    ("time3", lambda r: TimeScaledReference(r, 3.0)),
    ("time10", lambda r: TimeScaledReference(r, 10.0)),
    ("scaled0.7x1.3", lambda r: ScaledReference(r, 0.7, 1.3)),
    ("scaled1.6", lambda r: ScaledReference(r, 1.6)),
    ("scaled(time)", lambda r: ScaledReference(TimeScaledReference(r, 2.5), 0.9, 1.1)),
    ("time(scaled)", lambda r: TimeScaledReference(ScaledReference(r, 0.4, 3.0), 0.77)),
    ("time(time)", lambda r: TimeScaledReference(TimeScaledReference(r, 1.7), 0.3)),
]

#: Rescaled scenarios as the sweeps and the car scaling build them: (id, build).
SCENARIO_SCALINGS: list[tuple[str, Callable[[Scenario], Scenario]]] = [
    ("speed0.5", lambda sc: time_scaled(sc, 0.5, False)),
    ("speed2", lambda sc: time_scaled(sc, 2.0, False)),
    ("car0.8", lambda sc: scale_geometry(sc, 0.8)),
    ("car1.5,speed1.25", lambda sc: time_scaled(scale_geometry(sc, 1.5), 1.25, False)),
    ("speed1.5,car0.7", lambda sc: scale_geometry(time_scaled(sc, 1.5, False), 0.7)),
]


def _sample_times(ref: Reference) -> list[float]:
    t0, t1 = ref.t_range
    lo, hi = (0.0, 200.0) if math.isinf(t0) else (t0, t1)
    return np.concatenate([np.linspace(lo, hi, 501), [lo, hi]]).tolist()


@pytest.mark.parametrize("wrap", [w for _, w in WRAPPINGS], ids=[i for i, _ in WRAPPINGS])
@pytest.mark.parametrize("kind", list(REFERENCES))
def test_rescaled_sample_equals_python(kind: str, wrap: Callable[[Reference],
                                                                  Reference]) -> None:
    ref = wrap(REFERENCES[kind].example())
    arrays = reference_arrays(ref)
    assert arrays is not None
    for t in _sample_times(ref):
        s = ref.sample(t)
        want = (s.x, s.y, s.vx, s.vy, s.ax, s.ay, s.jx, s.jy)
        assert kernels.ref_sample(*arrays, t) == want, t
    t = np.array(_sample_times(ref))
    assert np.array_equal(reference_log(ref, t), ref.sample_array(t))


def test_the_wrap_rows_are_outermost_first() -> None:
    ref = ScaledReference(TimeScaledReference(REFERENCES["circle"].example(), 2.0), 0.5, 3.0)
    wrap = reference_arrays(ref)[4]  # type: ignore[index]
    assert wrap.tolist() == [[3.0, 0.5, 1.5, 4.5, 13.5], [2.0, 1.0, 2.0, 4.0, 8.0]]
    bare = reference_arrays(REFERENCES["circle"].example())[4]  # type: ignore[index]
    assert bare.shape == (0, 5)


class _OwnTimeScaled(TimeScaledReference):
    """A rescaling type the compiled loop does not know (it could override ``sample``)."""


def test_a_rescaling_subclass_or_unknown_base_is_refused() -> None:
    circle = REFERENCES["circle"].example()
    assert reference_arrays(_OwnTimeScaled(circle, 2.0)) is None
    assert reference_arrays(TimeScaledReference(_OwnTimeScaled(circle, 2.0), 2.0)) is None
    assert reference_arrays(ScaledReference(_OwnTimeScaled(circle, 2.0), 2.0)) is None


def _outcome(run: Callable[[], Trajectory]) -> tuple[Trajectory | None, str | None]:
    """``(log, error)`` of a run: its log, or the partial log and the error it raised."""
    try:
        return run(), None
    except CarsimError as exc:
        return take_partial(exc), f"{type(exc).__name__}: {exc}"


def _check(name: str, scale: Callable[[Scenario], Scenario], horizon: float,
           physics: bool) -> None:
    """The Python and compiled loops on the rescaled scenario: the same logs (a run that
    fails, e.g. the parking manoeuvre at half speed reaching the steering limit, with the
    same error and partial log)."""
    base = get_scenario(name)
    sc = scale(base.with_(horizon=min(base.horizon, horizon)))
    assert type(sc.reference) in (TimeScaledReference, ScaledReference)
    args = (sc.initial, sc.u1, sc.p1, sc.horizon, sc.control_period, "run")

    def plant() -> Plant:
        return make_physics_plant(sc) if physics else KinematicPlant(sc.params)

    notes: list[str] = []
    hows: list[str] = []

    def auto() -> Trajectory:
        traj, how = dispatch.run_sampled_auto(sc.controller(), plant(), *args,
                                              note=notes.append)
        hows.append(how)
        return traj

    want, err_want = _outcome(lambda: python_loop(sc.controller(), plant(), *args))
    got, err_got = _outcome(auto)
    assert notes == [] and hows in ([], ["compiled"])  # no note: the compiled loop ran
    assert err_got == err_want
    assert want is not None and got is not None and len(want.t) > 1
    assert not differences(want, got)


@pytest.mark.parametrize("scale", [s for _, s in SCENARIO_SCALINGS],
                         ids=[i for i, _ in SCENARIO_SCALINGS])
@pytest.mark.parametrize("name", list(SCENARIOS))
def test_rescaled_kinematic_runs_bit_identical(name: str,
                                               scale: Callable[[Scenario], Scenario]) -> None:
    _check(name, scale, SHORT_HORIZON, physics=False)


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_a_speed_scaled_physics_run_bit_identical(name: str) -> None:
    _check(name, SCENARIO_SCALINGS[1][1], SHORT_HORIZON, physics=True)


@pytest.mark.slow
@pytest.mark.parametrize("scale", [s for _, s in SCENARIO_SCALINGS],
                         ids=[i for i, _ in SCENARIO_SCALINGS])
@pytest.mark.parametrize("name", list(SCENARIOS))
def test_rescaled_physics_runs_bit_identical(name: str,
                                             scale: Callable[[Scenario], Scenario]) -> None:
    _check(name, scale, LONG_HORIZON, physics=True)
