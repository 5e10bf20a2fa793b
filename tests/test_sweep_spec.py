"""Sweep files: validation with named errors, expansion, and the time-scaled reference."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from carsim.controller import check_reference
from carsim.errors import ConfigurationError
from carsim.references import CircleReference, ParkingReference
from carsim.sweep.canon import run_key, scenario_json
from carsim.sweep.resolve import points as sweep_points
from carsim.sweep.spec import parse_sweep
from carsim.sweep.timescale import TimeScaledReference, lateral_acceleration

#: Relative agreement of a time-scaled circle with the circle at the scaled rate: the
#: phases ``(s omega) t`` and ``omega (s t)`` round differently in the last bits.
REL_SCALED = 1e-12

LANE = {"base": "lane_change", "set": {"horizon": 2.0}}


def doc(**extra):
    d = dict(LANE)
    d.update(extra)
    return d


@pytest.mark.parametrize(("bad", "named"), [
    ({"axes": {"horizon": [1.0]}, "colour": 1}, "unknown key 'colour'"),
    ({"axes": {}}, "no axes"),
    ({"axes": {"u1": []}}, "axis 'u1': has no values"),
    ({"axes": {"u1": 0.5}}, "single value"),
    ({"axes": {"u1": {"linspace": [0, 1]}}}, "linspace needs [start, stop, count]"),
    ({"axes": {"u1": {"logspace": [0, 1, 3]}}}, "logspace runs from a to b > 0"),
    ({"axes": {"u1": {"range": [0.1, 1.0]}}}, "a grid needs values"),
    ({"axes": {"u1": [0.5]}, "samples": 4}, "samples = 4 goes with mode"),
    ({"axes": {"u1": [0.5]}, "mode": "lhs"}, "needs samples = N"),
    ({"axes": {"u1": [0.5]}, "mode": "sobol"}, "mode = 'sobol'"),
    ({"axes": {"horizon": [1.0, 2.0]}}, "both fixed under [set] and swept"),
    ({"axes": {"u1": {"values": [1], "step": 2}}}, "unknown key(s) 'step'"),
    ({"axes": {"speed_scale": [0.0, 1.0]}}, "speed_scale 0.0 must be > 0"),
    ({"axes": {"initial.x": [0.0]}, "start_poses": {"x": [0.0, 1.0]}}, "swept twice"),
    ({"axes": {"u1": [0.5]}, "plant": "car"}, "unknown plant 'car'"),
])
def test_invalid_sweep_files_are_named(bad, named):
    with pytest.raises(ConfigurationError) as err:
        parse_sweep(doc(**bad))
    assert named in str(err.value)


def test_a_point_that_is_no_valid_scenario_is_named_before_running():
    spec = parse_sweep(doc(axes={"control_period": [0.01, 0.0105]}))
    with pytest.raises(ConfigurationError) as err:
        sweep_points(spec)
    assert "point #1 (control_period=0.0105)" in str(err.value)
    spec = parse_sweep(doc(axes={"horizon": [2.0, 2.005]}, set={}))
    with pytest.raises(ConfigurationError, match=r"point #1 \(horizon=2.005\).*integer multiple"):
        sweep_points(spec)
    spec = parse_sweep(doc(axes={"physics.colour": [1, 2]}))
    with pytest.raises(ConfigurationError, match="unknown key 'colour'"):
        sweep_points(spec)
    # a horizon shorter than the circle's 100 s steady window needs its own window
    spec = parse_sweep({"base": "circle", "axes": {"horizon": [10.0, 20.0]}})
    with pytest.raises(ConfigurationError, match=r"point #0 \(horizon=10\).*set steady_window"):
        sweep_points(spec)


def test_unknown_base_is_named():
    with pytest.raises(ConfigurationError, match="neither a built-in scenario"):
        parse_sweep({"base": "no_such", "axes": {"u1": [0.1]}})


def test_duplicate_points_are_named():
    spec = parse_sweep(doc(axes={"u1": [0.5, 0.5]}))
    with pytest.raises(ConfigurationError, match=r"points #0 \(u1=0.5\) and #1 \(u1=0.5\)"):
        sweep_points(spec)


def test_grid_expansion_resolves_every_key_through_the_loader():
    spec = parse_sweep(doc(axes={
        "physics.latency": {"linspace": [0.0, 0.02, 3]},
        "reference.offset": [1.0, 2.0],
        "physics.noise_std": {"values": [0.0, 0.01], "vector": [1, 1, 0.5, 0]},
    }))
    pts = sweep_points(spec)
    assert len(pts) == 3 * 2 * 2
    last = pts[-1].scenario
    assert last.physics.latency == 0.02
    assert last.reference.offset == 2.0
    assert last.reference.speed == 1.0  # the rest of the base reference is kept
    assert last.physics.noise_std == (0.01, 0.01, 0.005, 0.0)
    assert last.horizon == 2.0
    assert pts[-1].coords == {"physics.latency": 0.02, "reference.offset": 2.0,
                              "physics.noise_std": 0.01}


def test_random_and_lhs_are_seeded_and_lhs_is_stratified():
    axes = {"u1": {"range": [0.2, 1.0]}, "physics.latency": [0.0, 0.01]}
    a = parse_sweep(doc(axes=axes, mode="lhs", samples=10, seed=3)).coordinates()
    b = parse_sweep(doc(axes=axes, mode="lhs", samples=10, seed=3)).coordinates()
    c = parse_sweep(doc(axes=axes, mode="lhs", samples=10, seed=4)).coordinates()
    assert a == b != c
    strata = sorted(int((p["u1"] - 0.2) / 0.8 * 10) for p in a)
    assert strata == list(range(10))  # one sample in each tenth of the range
    assert sorted({p["physics.latency"] for p in a}) == [0.0, 0.01]
    r = parse_sweep(doc(axes={"u1": {"range": [0.1, 10.0], "log": True}}, mode="random",
                        samples=50)).coordinates()
    assert all(0.1 <= p["u1"] <= 10.0 for p in r)


def test_start_poses_relative_to_the_base_pose():
    spec = parse_sweep({"base": "parking", "set": {"horizon": 1.0},
                        "start_poses": {"x": [-1.0, 1.0], "theta": [0.0, 0.1],
                                        "relative": True}})
    pts = sweep_points(spec)
    assert spec.start_pose and len(pts) == 4
    assert {(p.scenario.initial.x, p.scenario.initial.theta) for p in pts} == {
        (0.0, 0.0), (0.0, 0.1), (2.0, 0.0), (2.0, 0.1)}


def test_speed_scale_replays_the_reference_faster():
    spec = parse_sweep({"base": "circle", "set": {"horizon": 10.0, "steady_window": 2.5},
                        "scale_horizon": True,
                        "axes": {"speed_scale": [1.0, 2.0, 3.0]}})
    one, two, three = (p.scenario for p in sweep_points(spec))
    assert three.horizon == 3.33  # 10 s / 3, in whole control periods
    assert one.reference == CircleReference()  # s = 1 keeps the base exactly
    assert isinstance(two.reference, TimeScaledReference)
    assert two.horizon == 5.0 and two.u1 == 2 * one.u1
    assert two.steady_window == 1.25  # the steady window shrinks with the horizon
    check_reference(two.reference)


def test_time_scaled_reference_is_the_base_at_scaled_time():
    base = CircleReference(R=3.0, omega=0.1, phase=0.2)
    s = 2.5
    scaled = TimeScaledReference(base, s)
    fast = CircleReference(R=3.0, omega=0.1 * s, phase=0.2)
    t = np.linspace(0.0, 20.0, 41)
    np.testing.assert_allclose(scaled.sample_array(t), fast.sample_array(t),
                               rtol=REL_SCALED, atol=1e-13)
    one = scaled.sample(3.0)
    assert one.t == 3.0
    np.testing.assert_allclose(scaled.sample_array([3.0])[0, 2], [one.ax, one.ay],
                               rtol=REL_SCALED)
    a_y = lateral_acceleration(scaled, t)
    np.testing.assert_allclose(a_y, 3.0 * (0.1 * s) ** 2, rtol=1e-9)
    park = TimeScaledReference(ParkingReference(x0=1.0, y0=10.0), 4.0)
    assert park.goal == (0.0, 0.0)
    assert pickle.loads(pickle.dumps(park)) == park
    with pytest.raises(ConfigurationError, match="speed_scale"):
        TimeScaledReference(base, -1.0)


def test_run_keys_ignore_labels_and_follow_scenario_and_versions():
    spec = parse_sweep(doc(axes={"u1": [0.5, 0.6]}))
    a, b = (p.scenario for p in sweep_points(spec))
    v = {"carsim": "1", "mujoco": "2"}
    assert run_key(scenario_json(a), "both", v) == run_key(
        scenario_json(a.with_(name="other")), "both", v)
    assert run_key(scenario_json(a), "both", v) != run_key(scenario_json(b), "both", v)
    assert run_key(scenario_json(a), "both", v) != run_key(scenario_json(a), "physics", v)
    assert run_key(scenario_json(a), "both", v) != run_key(
        scenario_json(a), "both", v | {"mujoco": "3"})
    assert math.isfinite(a.u1)


#: Run keys of two built-in scenarios (plant choice "both", fixed versions) as the code
#: before the plant roster computed them: stores written then must resume, not re-run.
KEYS_BEFORE_THE_ROSTER = {"lane_change": "d0001407bd5186c8a1472a2f5bad3071",
                          "parking": "cd78917e40b73f7f42e0462628f64504"}


@pytest.mark.parametrize("name", sorted(KEYS_BEFORE_THE_ROSTER))
def test_run_keys_of_existing_stores_survive_new_scenario_fields(name):
    from carsim.scenario import get_scenario
    from carsim.sweep import canon

    text = canon.scenario_json(get_scenario(name))
    versions = {"carsim": "0.1.0", "mujoco": "4.1.0"}
    assert canon.run_key(text, "both", versions) == KEYS_BEFORE_THE_ROSTER[name]


def test_the_added_physics_fields_are_the_physics_configs_newest():
    """A new PhysicsConfig field must be added to canon._ADDED_PHYSICS with its default (or
    every stored run key changes): the canonical form of a default scenario has exactly the
    fields the stores before the roster knew."""
    import dataclasses

    from carsim.physics.config import PhysicsConfig
    from carsim.sweep import canon

    # PhysicsConfig's fields before the roster (carsim 078627f).
    before = {"model_path", "timestep", "integrator", "noise_std", "latency", "seed",
              "rolling_radius", "steering", "steer_feedforward", "drive_feedforward", "track",
              "wheel_radius", "chassis_mass", "com_height", "steer_kp", "steer_kv", "drive_kv",
              "drive_torque_limit", "wheel_shape", "tyre_width", "contact_solref",
              "contact_solimp", "cone", "impratio", "noslip_iterations", "friction",
              "contact_timeconst", "settle_time", "airborne_limit", "tilt_limit"}
    every = {f.name for f in dataclasses.fields(PhysicsConfig)}
    assert every - before == set(canon._ADDED_PHYSICS)
