"""Property: any scenario document or ``carsim run`` option set ends in a valid scenario (or
run plan) or a CarsimError subclass, never another exception.

Parse and validate only: nothing is simulated; 3000 examples take about 8 s of CPU, most of
it hypothesis generating them (~3 ms per document), so the document and option properties
are in the slow tier and the text property in the fast one. Derandomized: every run of the
suite tries the same examples.
"""

import functools
import json
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import carsim.scenario_file
from carsim import cli
from carsim.errors import CarsimError
from carsim.references import REFERENCES
from carsim.scenario import SCENARIOS, Scenario, get_scenario
from carsim.scenario_file import _TABLES, _TOP, scenario_from_dict, scenario_from_toml

#: Examples per property (derandomized, so the same ones every run).
DOCUMENT_EXAMPLES = 1500
TEXT_EXAMPLES = 500
OPTION_EXAMPLES = 1000
SETTINGS = {"derandomize": True, "deadline": None, "database": None,
            "suppress_health_check": [HealthCheck.too_slow, HealthCheck.data_too_large]}



@pytest.fixture(autouse=True, scope="module")
def _built_in_scenarios_built_once():
    """Build each built-in scenario once (waypoints takes ~30 ms: its spline is timed by
    arc length); scenarios are frozen, so sharing them changes nothing."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(carsim.scenario_file, "get_scenario", functools.cache(get_scenario))
        yield


#: Numbers that broke or nearly broke the loader, and the bounds around them.
EDGE_FLOATS = [0.0, -0.0, 1e-320, 5e-324, 1e-12, 1e-6, 1e-3, 0.01, 0.3, 1.0, 2.0, 40.0, 1e6,
               1e88, 1e308, -1.0, math.inf, -math.inf, math.nan]
EDGE_INTS = [0, 1, -1, 3, 4, 2**63 - 1, -(2**63), 2**64, 10**30]

#: Parameter names the references take (so generated reference tables reach their maths).
REFERENCE_KEYS = ["R", "omega", "cx", "cy", "phase", "x0", "y0", "x_goal", "y_goal", "r1",
                  "r2", "a", "speed", "offset", "t_change", "duration", "points", "times",
                  "start", "end", "t0", "heading", "distance", "pause", "kind"]

numbers = st.one_of(st.sampled_from(EDGE_FLOATS + EDGE_INTS), st.floats(),
                    st.integers(min_value=-(2**70), max_value=2**70))
scalars = st.one_of(numbers, st.sampled_from([True, False, "", "\u00e9", "a/b", ".."] +
                                             list(SCENARIOS) + list(REFERENCES) +
                                             ["natural", "clamped", "coast", "raise",
                                              "measured", "integrator"]))
#: Keys that no schema has (stray keys must be refused).
STRAY_KEYS = ["zz", "", "x y", "\u00e9", "kind", "L", "typo"]
values = st.one_of(scalars, st.lists(scalars, max_size=6),
                   st.lists(st.lists(numbers, max_size=3), max_size=8),
                   st.fixed_dictionaries({}, optional={"a": scalars, "kind": scalars}),
                   st.text(max_size=8))
points = st.lists(st.lists(numbers, min_size=2, max_size=2), min_size=0, max_size=9)


def _table(keys: list[str]) -> st.SearchStrategy[dict]:
    """A table of some of ``keys`` (any values), now and then with a stray key."""
    return st.fixed_dictionaries({}, optional={k: values for k in keys + ["zz"]})


reference_tables = st.tuples(_table(REFERENCE_KEYS), st.sampled_from(list(REFERENCES)),
                             points).map(lambda t: {**t[0], "kind": t[1], "points": t[2]}
                                         if t[0].get("kind") is None else t[0])
tables = {name: _table(list(schema)) for name, schema in _TABLES.items()}
tables["reference"] = reference_tables
tables["tolerances"] = st.dictionaries(
    st.sampled_from(["physics_steady_error", "max_trajectory_distance",
                     "physics_final_goal_distance", "kinematic_rms_error", "typo_metric"]),
    numbers, max_size=3)
top_scalars = [k for k in _TOP if k not in tables]


@st.composite
def documents(draw: st.DrawFn) -> dict:
    """A scenario document: mostly known keys with any values, now and then a stray key."""
    doc = draw(st.fixed_dictionaries({}, optional={k: values for k in top_scalars}))
    if draw(st.booleans()):
        doc["base"] = draw(st.sampled_from(list(SCENARIOS)))
    for name in draw(st.lists(st.sampled_from(list(tables)), max_size=4, unique=True)):
        doc[name] = draw(tables[name])
    if draw(st.integers(0, 9)) == 0:
        doc[draw(st.sampled_from(STRAY_KEYS))] = draw(values)
    return doc


def toml_value(v: object) -> str:
    """``v`` as a TOML value (inline tables for dicts)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if v != v else ("inf" if v == math.inf else
                                     "-inf" if v == -math.inf else repr(v))
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    assert isinstance(v, dict)
    return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(x)}" for k, x in v.items()) + "}"


def toml_document(doc: dict) -> str:
    return "".join(f"{json.dumps(k)} = {toml_value(v)}\n" for k, v in doc.items())


def _ends_well(fn, *args) -> object:  # noqa: ANN001
    """``fn(*args)``, or None if it raised a CarsimError (anything else propagates)."""
    try:
        return fn(*args)
    except CarsimError as exc:
        assert str(exc).strip(), "a carsim error says what is wrong"
        return None


@pytest.mark.slow
@settings(max_examples=DOCUMENT_EXAMPLES, **SETTINGS)
@given(documents())
def test_any_document_is_a_scenario_or_a_carsim_error(doc: dict) -> None:
    text = toml_document(doc)
    result = _ends_well(scenario_from_toml, text, "generated.toml")
    assert result is None or isinstance(result, Scenario)
    parsed = _ends_well(scenario_from_dict, doc, "generated")  # the API, without TOML
    assert parsed is None or isinstance(parsed, Scenario)


@settings(max_examples=TEXT_EXAMPLES, **SETTINGS)
@given(st.one_of(st.text(max_size=200),
                 st.lists(st.sampled_from(['base = "lane_change"', "[physics]", "[reference]",
                                           'kind = "circle"', "R = 1e308", "seed = -1",
                                           "horizon = 0.5", "x = [[[[[]]]]]", "=", "[[a]]",
                                           "[tolerances]", "max_trajectory_distance = nan",
                                           'name = "../x"', "latency = 1e-320"]),
                          max_size=8).map("\n".join)))
@pytest.mark.slow
def test_any_text_is_a_scenario_or_a_carsim_error(text: str) -> None:
    result = _ends_well(scenario_from_toml, text, "generated.toml")
    assert result is None or isinstance(result, Scenario)


option_values = st.one_of(st.sampled_from(["0", "-1", "1", "30", "240", "241", "1e-9", "1e6",
                                           "nan", "inf", "-inf", "0.5", "2.0", "1e308",
                                           "640x480", "1x1", "0x0", "99999x2", "axb", "",
                                           "kinematic", "physics", "both", "chase",
                                           "overview", "-h"]),
                          st.text(max_size=10),
                          st.floats().map(repr), st.integers(-(2**70), 2**70).map(str))
valued = st.sampled_from(["--seed", "--horizon", "--fps", "--speedup", "--camera", "--size",
                          "--plant", "--out"])
flags = st.sampled_from(["--video", "--no-video", "--force"])


@st.composite
def option_sets(draw: st.DrawFn) -> list[str]:
    """``carsim run`` arguments: a scenario name and options, well formed or not."""
    name = draw(st.one_of(st.sampled_from(list(SCENARIOS)), st.text(max_size=10)))
    argv = [f"--scenario-name-placeholder={name}"]
    for _ in range(draw(st.integers(0, 6))):
        if draw(st.integers(0, 3)):
            option = draw(valued)
            value = draw(option_values)
            if option == "--out":
                value = "renders/generated"  # plan_run does not write; keep it harmless
            argv.append(f"{option}={value}")  # = form: a value never reads as an option
        else:
            argv.append(draw(flags))
    argv[0] = name if not name.startswith("-") else f"./{name}"
    if "--video" not in argv and draw(st.integers(0, 3)):
        argv.append("--no-video")  # most sets need no renderer import; some do
    return argv


@pytest.mark.slow
@settings(max_examples=OPTION_EXAMPLES, **SETTINGS)
@given(option_sets())
def test_any_option_set_is_a_plan_or_a_carsim_error(argv: list[str]) -> None:
    plan = _ends_well(cli.plan_command, argv)
    assert plan is None or isinstance(plan, cli.RunPlan)
    if plan is not None:
        assert plan.fps <= 240 and plan.speedup > 0 and plan.budget.memory_bytes > 0
