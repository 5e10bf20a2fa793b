"""The single-track car as a plant of the roster: scenario keys, metrics, report."""

from __future__ import annotations

import math

import pytest

from carsim.errors import ConfigurationError
from carsim.experiment import run_scenario
from carsim.metric_names import metric_names
from carsim.report import write_report
from carsim.scenario import get_scenario
from carsim.scenario_file import scenario_from_dict
from carsim.vehicle.presets import preset

#: A short lane change: the single-track car at walking pace is the kinematic car to well
#: under a millimetre (its slip angles are ~0.01 rad at 0.04 m/s^2).
HORIZON = 4.0
#: Distance between the kinematic and single-track paper cars at walking pace [m]: slip at
#: a_y << 0.1 mu g moves the car by far less than the 2 cm tolerance of the envelope.
WALKING_PACE_AGREEMENT = 1e-3


@pytest.mark.slow
def test_single_track_metrics_are_what_a_run_reports() -> None:
    sc = get_scenario("lane_change").with_(horizon=HORIZON)
    result = run_scenario(sc, "kinematic,single_track")
    assert set(result.metrics) == metric_names(("kinematic", "single_track"), has_goal=False)
    assert result.loops["single_track"] == "python"
    assert result.value("kinematic_vs_single_track_max_trajectory_distance") \
        < WALKING_PACE_AGREEMENT
    assert result.value("single_track_steering_rate_limited_time") == 0.0  # paper car: ideal


def test_a_preset_sets_the_wheelbase_the_limit_and_the_vehicle() -> None:
    sc = scenario_from_dict({"base": "circle", "car": {"preset": "f1tenth"}}, "f.toml")
    car = preset("f1tenth")
    assert sc.vehicle == car
    assert car.l_f + car.l_r == sc.params.L and car.delta_max == sc.params.M
    lighter = scenario_from_dict({"base": "circle", "car": {"preset": "f1tenth", "m": 3.0,
                                                            "M": 0.3}}, "f.toml")
    assert lighter.vehicle is not None and lighter.vehicle.m == 3.0
    assert lighter.params.M == 0.3


@pytest.mark.parametrize("car, says", [
    ({"preset": "f1tenth", "L": 0.4}, "set l_f and l_r instead of L"),
    ({"preset": "f1tenth", "M": 1.0}, "exceeds the steering limit"),
    ({"preset": "tractor"}, "unknown vehicle preset 'tractor'"),
    ({"preset": "f1tenth", "m": -1.0}, "m = -1.0 must be positive"),
    ({"mass": 3.0}, "unknown key 'mass'"),
])
def test_bad_car_tables_are_refused(car: dict, says: str) -> None:
    with pytest.raises(ConfigurationError, match=says):
        scenario_from_dict({"base": "circle", "car": car}, "f.toml")


def test_single_track_options_are_validated() -> None:
    sc = scenario_from_dict({"base": "lane_change", "single_track": {"model": "std"}}, "s.toml")
    assert sc.single_track.model == "std"
    with pytest.raises(ConfigurationError, match="model = 'dugoff'"):
        scenario_from_dict({"base": "lane_change", "single_track": {"model": "dugoff"}}, "s")
    with pytest.raises(ConfigurationError, match="steer_gain"):
        scenario_from_dict({"base": "lane_change", "single_track": {"steer_gain": -1}}, "s")


@pytest.mark.slow
def test_the_single_track_run_has_its_report(tmp_path) -> None:
    sc = get_scenario("lane_change").with_(horizon=HORIZON)
    result = run_scenario(sc, ["kinematic", "single_track"])
    write_report(result, tmp_path / "r")
    names = {p.name for p in (tmp_path / "r").iterdir()}
    assert {"single_track.csv", "difference_kinematic_vs_single_track.png"} <= names
    assert math.isfinite(result.value("single_track_sideslip_max"))


@pytest.mark.slow
def test_a_preset_builds_the_mujoco_car_to_it_and_the_cache_keys_on_it() -> None:
    """``[car] preset`` builds the MuJoCo car to the preset (its mass, here); a cached
    plant is not shared between two vehicles of one wheelbase."""
    from carsim.experiment import physics_config
    from carsim.physics import MujocoPlant
    from carsim.threads import cached_physics_plant

    sc = scenario_from_dict({"base": "circle", "car": {"preset": "f1tenth"},
                             "scale_to_car": True}, "f.toml")
    plant = MujocoPlant(physics_config(sc), sc.params)
    m = plant.model
    chassis = m.body("chassis").id
    total = sum(float(m.body_mass[b]) for b in range(m.nbody) if m.body_rootid[b] == chassis)
    assert total == pytest.approx(preset("f1tenth").m, rel=1e-9)
    assert physics_config(get_scenario("circle")) == get_scenario("circle").physics
    heavier = scenario_from_dict({"base": "circle", "car": {"preset": "f1tenth", "m": 5.0},
                                  "scale_to_car": True}, "f.toml")
    assert cached_physics_plant(sc) is not cached_physics_plant(heavier)
    assert cached_physics_plant(sc) is cached_physics_plant(sc)
