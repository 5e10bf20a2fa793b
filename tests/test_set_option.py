"""``--set KEY=VALUE`` on ``carsim run``, ``validate`` and ``sweep``: one scenario loader."""

import json
from pathlib import Path

import pytest

from carsim.cli import build_parser, main, plan_command, run_banner, scenario_main
from carsim.errors import ConfigurationError
from carsim.overrides import parse_override, parse_overrides, resolve_with_overrides
from carsim.scenario import get_scenario
from carsim.scenario_file import resolve_scenario
from carsim.sweep.builtin import sweep_path
from carsim.sweep.command import load_with_overrides


@pytest.mark.parametrize(("text", "key", "value"), [
    ("physics.latency=0.02", "physics.latency", 0.02),
    ("physics.seed=7", "physics.seed", 7),
    ("physics.noise_std=[0.01, 0.01, 0, 0]", "physics.noise_std", [0.01, 0.01, 0, 0]),
    ("reference.kind=circle", "reference.kind", "circle"),
    ('name="my run"', "name", "my run"),
    ("scale_to_car=true", "scale_to_car", True),
])
def test_values_are_toml_values(text: str, key: str, value: object) -> None:
    o = parse_override(text)
    assert (o.key, o.value) == (key, value)
    assert type(o.value) is type(value)


@pytest.mark.parametrize("text", ["car.L", "=1", "car.L=", "a.b.c=1", "car.L=[1,",
                                  "car. L=1"])
def test_malformed_options_are_refused(text: str) -> None:
    with pytest.raises(ConfigurationError, match="--set"):
        parse_override(text)


def test_a_key_given_twice_is_refused() -> None:
    with pytest.raises(ConfigurationError, match="given twice"):
        parse_overrides(["car.L=0.8", "car.L=0.9"])


def test_overrides_reach_the_scenario_through_the_loader() -> None:
    overrides = parse_overrides(["physics.latency=0.02", "car.L=0.8", "horizon=5"])
    sc = resolve_with_overrides("lane_change", overrides)
    base = get_scenario("lane_change")
    assert sc.name == "lane_change"
    assert sc.physics.latency == 0.02 and sc.params.L == 0.8 and sc.horizon == 5.0
    assert sc.params.M == base.params.M and sc.reference == base.reference


def test_a_reference_parameter_edits_the_base_reference() -> None:
    sc = resolve_with_overrides("circle", parse_overrides(["reference.R=20"]))
    base = get_scenario("circle").reference
    assert sc.reference.R == 20.0  # type: ignore[attr-defined]
    assert sc.reference.omega == base.omega  # type: ignore[attr-defined]


def test_overrides_apply_to_a_scenario_file(tmp_path: Path) -> None:
    path = tmp_path / "mine.toml"
    path.write_text('base = "lane_change"\nhorizon = 12.0\n[physics]\nlatency = 0.01\n')
    sc = resolve_with_overrides(str(path), parse_overrides(["physics.latency=0.03"]))
    plain = resolve_scenario(str(path))
    assert (sc.name, sc.description) == (plain.name, plain.description)  # as without --set
    assert sc.horizon == 12.0 and sc.physics.latency == 0.03


@pytest.mark.parametrize(("option", "message"), [
    ("car.X=1", "unknown key 'X'"),
    ("car.L=abc", "key 'L' must be a number"),
    ("physics.seed=0.5", "key 'seed' must be an integer"),
    ("bogus=1", "unknown key 'bogus'"),
])
def test_bad_keys_and_values_get_the_loaders_one_line_error(capsys, option: str,
                                                            message: str) -> None:
    assert main(["run", "lane_change", "--no-video", "--set", option]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert f"--set {option}" in err  # names the override that is wrong


def test_a_scenario_script_takes_set(capsys) -> None:
    assert scenario_main("lane_change", ["--no-video", "--set", "car.X=1"]) == 2
    assert "unknown key 'X'" in capsys.readouterr().err


def test_validate_refuses_a_bad_override_before_running(capsys) -> None:
    assert main(["validate", "lane_change", "--set", "car.X=1"]) == 2
    assert "unknown key 'X'" in capsys.readouterr().err


def test_the_banner_and_the_plan_show_the_overrides() -> None:
    plan = plan_command(["lane_change", "--no-video", "--set", "physics.latency=0.02"])
    assert plan.scenario.physics.latency == 0.02
    args = build_parser().parse_args(["run", "lane_change", "--set", "physics.latency=0.02"])
    text = run_banner(plan.scenario, plan.plant, tuple(args.set))
    assert "--set: physics.latency = 0.02" in text and "latency 0.02 s" in text

@pytest.mark.slow

def test_metrics_json_records_the_overrides(tmp_path: Path) -> None:
    out = tmp_path / "r"
    assert main(["run", "lane_change", "--plant", "kinematic", "--no-video", "--horizon", "1",
                 "--set", "car.L=0.8", "--set", "u1=0.9", "--out", str(out)]) in (0, 1)
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["overrides"] == {"car.L": 0.8, "u1": 0.9}
    assert doc["scenario"]["params"]["L"] == 0.8 and doc["scenario"]["u1"] == 0.9


def test_a_sweep_gets_the_overrides_under_set() -> None:
    path = sweep_path("latency_noise")
    spec = load_with_overrides(path, parse_overrides(["horizon=10", "car.L=0.8"]))
    assert spec.fixed["horizon"] == 10.0 and spec.fixed["car.L"] == 0.8
    with pytest.raises(ConfigurationError, match="both fixed under"):
        load_with_overrides(path, parse_overrides(["physics.latency=0.01"]))


def test_a_sweep_override_replaces_a_set_table_entry(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text('base = "lane_change"\n[set.physics]\nlatency = 0.01\ntimestep = 0.001\n'
                    '[axes]\nu1 = [0.8, 0.9]\n')
    spec = load_with_overrides(path, parse_overrides(["physics.latency=0.05"]))
    assert spec.fixed == {"physics.timestep": 0.001, "physics.latency": 0.05}


def test_sweep_dry_run_takes_set(capsys) -> None:
    assert main(["sweep", "latency_noise", "--set", "car.X=1", "--dry-run"]) == 2
    assert "unknown key 'X'" in capsys.readouterr().err
