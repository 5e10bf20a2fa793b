"""``carsim compare``: report folders side by side; anything else refused."""

import json
from pathlib import Path

import pytest

from carsim.cli import main
from carsim.compare import compare, read_report
from carsim.errors import ConfigurationError
from carsim.experiment import run_scenario
from carsim.overrides import parse_overrides, resolve_with_overrides
from carsim.report import write_report

#: four runs and their reports behind one fixture: the slow tier
pytestmark = pytest.mark.slow

#: A short lane change [s]: the kinematic plant runs it in well under a second.
HORIZON = 2.0


def _report(folder: Path, *options: str) -> Path:
    sc = resolve_with_overrides("lane_change", parse_overrides([f"horizon={HORIZON}",
                                                                *options]))
    write_report(run_scenario(sc.with_(tolerances={}), "kinematic"), folder)
    return folder


@pytest.fixture(scope="module")
def two_cars(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("reports")
    return _report(root / "paper_car"), _report(root / "short_car", "car.L=0.8")


def test_the_table_is_the_reports_metrics_and_their_differences(two_cars, tmp_path) -> None:
    a, b = two_cars
    doc, out = compare([a, b], tmp_path / "cmp")
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [
        "compare.json", "compare.md", "compare.png"]
    ma = json.loads((a / "metrics.json").read_text())["metrics"]
    mb = json.loads((b / "metrics.json").read_text())["metrics"]
    assert set(doc["metrics"]) == set(ma) | set(mb)
    row = doc["metrics"]["kinematic_max_error"]
    va, vb = ma["kinematic_max_error"]["value"], mb["kinematic_max_error"]["value"]
    assert va != vb  # the precondition: two cars, two results
    assert row["values"] == {"paper_car": va, "short_car": vb}
    assert row["differences"] == {"short_car": vb - va} and row["unit"] == "m"
    assert json.loads((out / "compare.json").read_text()) == doc
    assert "params.L" in doc["scenario_differences"]
    md = (out / "compare.md").read_text()
    assert "| kinematic_max_error | m |" in md and "![" in md
    assert (out / "compare.png").stat().st_size > 20_000


def test_the_command_prints_the_table_and_writes_the_folder(two_cars, tmp_path,
                                                            capsys) -> None:
    out = tmp_path / "c"
    assert main(["compare", *map(str, two_cars), "--out", str(out), "--no-picture"]) == 0
    text = capsys.readouterr().out
    assert "short_car - paper_car" in text and "kinematic_max_error" in text
    assert "scenario keys that differ: " in text and "params.L" in text
    assert not (out / "compare.png").exists() and (out / "compare.md").is_file()
    # A second comparison replaces the first (carsim wrote it).
    assert main(["compare", *map(str, two_cars), "--out", str(out), "--no-picture"]) == 0


def test_folders_that_are_not_reports_are_refused(two_cars, tmp_path, capsys) -> None:
    a, _ = two_cars
    plain = tmp_path / "plain"
    plain.mkdir()
    (plain / "metrics.json").write_text("{}")
    for other, message in ((plain, "is not a carsim report"),
                           (tmp_path / "missing", "does not exist")):
        assert main(["compare", str(a), str(other), "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()  # nothing written


def test_a_carsim_folder_without_metrics_is_refused(two_cars, tmp_path) -> None:
    a, b = two_cars
    _, out = compare([a, b], tmp_path / "cmp", picture=False)
    with pytest.raises(ConfigurationError, match="no metrics.json"):
        read_report(out)  # a comparison folder carries the marker, but it is no report


@pytest.mark.parametrize("case", ["one", "twice", "out_is_input", "out_holds_input"])
def test_bad_arguments_are_refused(two_cars, tmp_path, case: str) -> None:
    a, b = two_cars
    paths, out, message = {"one": ([a], tmp_path / "o", "at least two"),
                           "twice": ([a, a], tmp_path / "o", "given twice"),
                           "out_is_input": ([a, b], b, "is or holds the compared"),
                           "out_holds_input": ([a, b], a.parent, "is or holds the compared"),
                           }[case]
    with pytest.raises(ConfigurationError, match=message):
        compare(paths, out)
