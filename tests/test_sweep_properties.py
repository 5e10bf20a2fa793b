"""Property: any sweep document ends in a sweep whose every point is checked to start, or a
one-line CarsimError, never another exception or a hang.

Parse, resolve and check only (what ``carsim sweep`` does before its first run): nothing
is simulated. Derandomized: every run of the suite tries the same examples (1500: 541
checked to their last point, 959 refused, ~18 s). Counts are
drawn from small ones and from the huge ones that used to allocate before being refused,
so that every accepted document has few points (each case stays bounded).
"""

from __future__ import annotations

import math
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from carsim.errors import CarsimError
from carsim.sweep.command import runs_physics
from carsim.sweep.resolve import check_points
from carsim.sweep.resolve import points as sweep_points
from carsim.sweep.spec import MODES, PLOTS, ROW_NUMBERS, parse_sweep

#: Documents tried (derandomized).
EXAMPLES = 1500
#: Longest time one document may take to be refused or checked [s]; the slowest accepted
#: ones resolve a few dozen points and build a few MuJoCo cars.
CASE_SECONDS = 20.0
SETTINGS = {"derandomize": True, "deadline": None, "database": None,
            "suppress_health_check": [HealthCheck.too_slow, HealthCheck.data_too_large]}

EDGE_NUMBERS = [0, 1, 2, 3, -1, 0.0, -0.0, 1.0, 0.5, 1e-9, 1e6, 1e300, math.inf, math.nan,
                2**63 - 1, 10**9, True]
numbers = st.one_of(st.sampled_from(EDGE_NUMBERS), st.floats(min_value=-10, max_value=10))
scalars = st.one_of(numbers, st.sampled_from(["", "a", "lane_change", "circle", "a/b", "x.y"]))
#: Keys a sweep may sweep or set (valid, misspelt, nested too deep, labels).
KEYS = ["u1", "horizon", "control_period", "physics.latency", "physics.steer_kv",
        "physics.noise_std", "initial.x", "initial.theta", "speed_scale", "gains.k1",
        "reference.R", "physics", "physics.colour", "a.b.c", "name", "description", "base"]
counts = st.sampled_from([0, 1, 2, 3, -1, 2.5, 10**9, 2**63 - 1, True])
value_forms = st.one_of(
    st.lists(scalars, max_size=4),
    st.fixed_dictionaries({"linspace": st.tuples(numbers, numbers, counts).map(list)}),
    st.fixed_dictionaries({"logspace": st.tuples(numbers, numbers, counts).map(list)}),
    st.fixed_dictionaries({"range": st.tuples(numbers, numbers).map(list)},
                          optional={"log": st.booleans()}),
    st.fixed_dictionaries({"values": st.lists(scalars, max_size=3)},
                          optional={"vector": st.lists(numbers, max_size=4)}),
    scalars,
)
axes = st.dictionaries(st.sampled_from(KEYS), value_forms, max_size=3)
nested_axes = st.dictionaries(st.sampled_from(["physics", "initial"]),
                              st.dictionaries(st.sampled_from(["latency", "x", "steer_kv"]),
                                              value_forms, max_size=2), max_size=1)
fixed = st.dictionaries(st.sampled_from(KEYS), scalars, max_size=3)
metric_names = st.lists(st.sampled_from(["max_trajectory_distance", "wall_time",
                                         ROW_NUMBERS[0], "typo", "max_trajectory_distnce"]),
                        max_size=3)
#: Plausible axes (most documents should get as far as their points).
good_axes = st.dictionaries(
    st.sampled_from(["u1", "physics.latency", "control_period", "horizon", "speed_scale",
                     "initial.x", "physics.steer_kv", "physics.friction"]),
    st.lists(st.sampled_from([0.5, 1.0, 2.0, 0.01, 0.02, 0.0, 6.0, 15.0]), min_size=1,
             max_size=3, unique=True), min_size=1, max_size=2)
plausible = st.fixed_dictionaries({
    "base": st.sampled_from(["lane_change", "parking"]),
    "plant": st.sampled_from(["kinematic", "physics", "both"]),
    "set": st.just({"horizon": 2.0}), "axes": good_axes})
#: Hostile values for any top-level key, one or two of them laid over a plausible document.
HOSTILE = {
    "name": st.sampled_from(["s", "", "a/b", ".h", "x" * 300]),
    "description": st.sampled_from(["", "d", "x" * 3000]),
    "base": st.sampled_from(["lane_change", "circle", "nope", "bases/x.toml"]),
    "plant": st.sampled_from(["kinematic", "both", "car"]),
    "mode": st.sampled_from([*MODES, "sobol"]),
    "samples": counts, "seed": st.sampled_from([0, 1, -1, 2**63 - 1, 1.5]),
    "scale_horizon": st.booleans(), "converge_tol": numbers, "metrics": metric_names,
    "plot": st.sampled_from([*PLOTS, "bars"]),
    "set": fixed, "axes": st.one_of(axes, nested_axes),
    "start_poses": st.fixed_dictionaries({}, optional={
        "x": value_forms, "theta": value_forms, "relative": st.sampled_from([True, 1])}),
    "zz": scalars,
}
overlays = st.lists(st.one_of([st.tuples(st.just(k), v) for k, v in HOSTILE.items()]),
                    max_size=2).map(dict)
documents = st.tuples(plausible, overlays).map(lambda t: {**t[0], **t[1]})

@pytest.mark.slow
@settings(max_examples=EXAMPLES, **SETTINGS)
@given(documents)
def test_any_sweep_document_is_checked_or_refused_in_one_line(doc):
    t0 = time.perf_counter()
    try:
        spec = parse_sweep(doc)
        points = sweep_points(spec)
        check_points(spec, points, runs_physics(spec))
    except CarsimError as exc:
        text = str(exc)
        assert text and "\n" not in text and "Traceback" not in text
    else:
        assert len(points) == (spec.samples or math.prod(len(a.values or ())
                                                          for a in spec.axes))
    assert time.perf_counter() - t0 < CASE_SECONDS
