"""The plant roster: a third plant is one module plus one roster entry.

The toy plant (``tests/toy_delayed_plant.py``: the sampled kinematic model with one control
period of pure delay) is registered here and nowhere else; the experiment, the report, its
CSV and plots, the metric names, the tolerances of a scenario file, a sweep and the CLI all
take it from the roster.
"""

from __future__ import annotations

import ast
import csv
import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from toy_delayed_plant import DELAYED

from carsim import roster
from carsim.cli import main as cli_main
from carsim.errors import ConfigurationError
from carsim.experiment import run_scenario
from carsim.metric_names import metric_names
from carsim.report import write_report
from carsim.roster import ROSTER, parse_plants, plant_key
from carsim.scenario import get_scenario
from carsim.scenario_file import scenario_from_dict
from carsim.sweep.command import run_sweep
from carsim.sweep.pictures import draw_all
from carsim.sweep.spec import parse_sweep
from carsim.sweep.store import SweepStore
from carsim.sweep.summary import write_summary

ROOT = Path(__file__).resolve().parent.parent
#: A short run: the delay shows within a couple of seconds of the lane change.
HORIZON = 3.0


@pytest.fixture()
def delayed() -> Iterator[None]:
    roster.register(DELAYED)
    try:
        yield
    finally:
        ROSTER.remove(DELAYED.name)


def short(name: str = "lane_change"):
    return get_scenario(name).with_(horizon=HORIZON)


def test_plant_choices_parse_to_roster_order() -> None:
    assert parse_plants("both") == ("kinematic", "physics")
    assert parse_plants("physics,kinematic") == ("kinematic", "physics")
    assert parse_plants(["physics"]) == ("physics",)
    assert parse_plants(["both"]) == ("kinematic", "physics")
    assert plant_key(("kinematic", "physics")) == "both"  # old sweep keys stay valid
    assert plant_key(("kinematic",)) == "kinematic"


@pytest.mark.parametrize("bad, says", [
    ("rocket", "unknown plant 'rocket'"),
    ("kinematic,,physics", "empty plant name"),
    ("", "empty plant name"),
    ([], "empty plant name"),
    ("both,kinematic", "chosen twice"),
    ([1], "is not a plant name"),
    (3, "give a plant name or a list"),
])
def test_bad_plant_choices_are_refused_in_one_line(bad: object, says: str) -> None:
    with pytest.raises(ConfigurationError, match=says) as err:
        parse_plants(bad, "--plant")  # type: ignore[arg-type]
    assert "\n" not in str(err.value) and "kinematic, physics" in str(err.value)


@pytest.mark.slow
def test_a_registered_plant_runs_with_metrics_for_every_pair(delayed) -> None:
    result = run_scenario(short(), "kinematic,delayed")
    assert list(result.runs) == ["kinematic-continuous", "kinematic-sampled", "delayed"]
    assert set(result.metrics) == metric_names(("kinematic", "delayed"), has_goal=False)
    gap = result.value("kinematic_vs_delayed_max_trajectory_distance")
    # A period of delay moves the car measurably (a lane change at 1 m/s, 10 ms late).
    assert gap > 1e-5
    a, b = result.runs["kinematic-sampled"], result.runs["delayed"]
    assert gap == pytest.approx(float(np.hypot(a.x - b.x, a.y - b.y).max()), rel=0, abs=0)
    assert result.loops["delayed"] == "python"  # not compiled: the roster says so


def test_the_kinematic_physics_pair_keeps_its_names(delayed) -> None:
    names = metric_names(("kinematic", "physics", "delayed"), has_goal=True)
    assert {"max_trajectory_distance", "max_error_difference", "final_trajectory_distance",
            "max_heading_difference"} <= names
    assert {"kinematic_vs_delayed_max_trajectory_distance",
            "physics_vs_delayed_max_trajectory_distance", "delayed_final_goal_distance"} <= names
    assert not any(n.startswith("kinematic_vs_physics") for n in names)


@pytest.mark.slow
def test_a_registered_plant_has_its_report(delayed, tmp_path) -> None:
    result = run_scenario(short(), ["kinematic", "delayed"])
    write_report(result, tmp_path / "out")
    out = tmp_path / "out"
    files = {p.name for p in out.iterdir()}
    assert {"delayed.csv", "kinematic.csv", "continuous.csv", "paper_panels.png",
            "difference_kinematic_vs_delayed.png", "metrics.json"} <= files
    assert "difference.png" not in files  # no MuJoCo car in this run
    with (out / "delayed.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(result.runs["delayed"].t)
    assert float(rows[-1]["x"]) == result.runs["delayed"].x[-1]
    doc = json.loads((out / "metrics.json").read_text())
    assert "kinematic_vs_delayed_final_trajectory_distance" in doc["metrics"]
    assert "delayed.csv" in doc["csv_columns"]


@pytest.mark.slow
def test_a_scenario_file_names_the_plants_and_their_tolerances(delayed) -> None:
    sc = scenario_from_dict({"base": "lane_change", "horizon": HORIZON,
                             "plant": ["kinematic", "delayed"],
                             "tolerances": {"kinematic_vs_delayed_max_trajectory_distance":
                                            0.5}}, "toy.toml")
    assert sc.plants == ("kinematic", "delayed")
    result = run_scenario(sc)  # the scenario's plants by default
    assert "delayed" in result.runs and "physics" not in result.runs
    with pytest.raises(ConfigurationError, match="unknown plant 'rocket'"):
        scenario_from_dict({"base": "lane_change", "plant": "rocket"}, "toy.toml")


@pytest.mark.slow
def test_the_cli_runs_a_registered_plant(delayed, tmp_path, capsys) -> None:
    out = tmp_path / "cli"
    rc = cli_main(["run", "lane_change", "--plant", "kinematic,delayed", "--horizon",
                   str(HORIZON), "--no-video", "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    assert (out / "delayed.csv").is_file()
    assert "plant(s): kinematic, delayed" in capsys.readouterr().out


@pytest.mark.slow
def test_a_sweep_over_a_registered_plant(delayed, tmp_path) -> None:
    spec = parse_sweep({"name": "toy", "base": "lane_change", "plant": ["kinematic", "delayed"],
                        "set": {"horizon": HORIZON}, "axes": {"u1": [0.8, 1.0]},
                        "metrics": ["kinematic_vs_delayed_max_trajectory_distance"]})
    assert spec.plant == "kinematic,delayed"
    counts = run_sweep(spec, tmp_path, backend="threads", workers=1)
    assert counts["ran"] == 2 and counts["failed"] == 0
    with SweepStore(tmp_path / "sweep.sqlite") as store:
        rows = store.rows()
    assert all(r["outcome_delayed"] in ("converged", "not_converged") for r in rows)
    assert all(r["kinematic_vs_delayed_max_trajectory_distance"] > 0 for r in rows)
    pictures = draw_all(spec, rows, tmp_path)
    assert pictures and all(p.is_file() for p in pictures)
    assert "kinematic,delayed" in write_summary(spec, rows, tmp_path, pictures).read_text()


@pytest.mark.slow
def test_no_plant_label_literal_outside_the_roster() -> None:
    """Only the roster names the built-in plants and runs; other modules iterate it.

    Docstrings may name them; code may not, except the name of a scenario table that
    configures a plant (``[physics]``, ``PlantKind.config_table``) where scenario documents
    are read and written.
    """
    labels = {r.label for r in ROSTER.runs()} | set(ROSTER.names()) | set(roster.ALIASES)
    tables = {p.config_table for p in ROSTER if p.config_table}
    table_readers = {"carsim/scenario_file.py", "carsim/report.py",
                     "carsim/sweep/spec.py", "carsim/sweep/canon.py"}
    keywords = {"which"}  # matplotlib's grid(which="both") is not a plant choice
    offenders = []
    for path in sorted((ROOT / "carsim").rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        if rel == "carsim/roster.py":
            continue
        tree = ast.parse(path.read_text())
        docstrings = {id(node.body[0].value) for node in ast.walk(tree)
                      if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef
                                    | ast.AsyncFunctionDef)
                      and node.body and isinstance(node.body[0], ast.Expr)
                      and isinstance(node.body[0].value, ast.Constant)}
        keyword_values = {id(node.value) for node in ast.walk(tree)
                          if isinstance(node, ast.keyword) and node.arg in keywords}
        for node in ast.walk(tree):
            if id(node) in keyword_values:
                continue
            if (isinstance(node, ast.Constant) and isinstance(node.value, str)
                    and node.value in labels and id(node) not in docstrings
                    and not (node.value in tables and rel in table_readers)):
                offenders.append(f"{rel}:{node.lineno}: {node.value!r}")
    assert offenders == []
