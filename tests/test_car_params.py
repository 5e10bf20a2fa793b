"""The scenario's car is the car that runs: the MuJoCo car built to [car] and [physics].

Checks that the compiled model is built to the requested wheelbase, steering limit and
physical parameters (read back from the model), that the defaults compile to exactly the
shipped MJCF, that both plants agree on a non-nominal car as they do on the nominal one,
that a plant which is not the controller's car is refused, and that out-of-range values are
clear errors.
"""

from __future__ import annotations

import math
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from carsim import ackermann
from carsim.controller import Gains
from carsim.errors import ConfigurationError
from carsim.experiment import run_scenario
from carsim.kinematics import CarParams, CarState
from carsim.physics import (
    DEFAULT_SCENE,
    PHYSICAL,
    SHIPPED,
    LinkagePlant,
    MujocoPlant,
    PhysicsConfig,
    build_model,
)
from carsim.references import CircleReference
from carsim.report import metrics_document
from carsim.scenario import Scenario, lane_change
from carsim.scenario_file import scenario_from_dict

#: Physics-vs-kinematic agreement bound of the built-in scenarios [m] (their
#: max_trajectory_distance tolerance), applied unchanged to the non-nominal cars.
AGREEMENT_BOUND = 0.02
#: Read-back of a requested value through the compiled model: float rounding only (sums
#: such as com_height = wheel_radius + offset, the Ackermann maps and their inverse).
READBACK_RTOL = 1e-12
#: The tight circle must steer beyond the shipped car's limit pi/3 by at least this [rad],
#: so that a car still limited to pi/3 could not follow it.
BEYOND_SHIPPED_LIMIT = 0.05
#: Settled hub height is the wheel radius less the static tyre penetration [m] (0.3 um on
#: the shipped car; a few um for a heavier car).
PENETRATION_MAX = 2e-5

_GAINS = Gains.from_poles((-0.5, -0.6, -0.7), (-0.5, -0.6, -0.7))


def _model_arrays(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    """Every array of a compiled model, and the options' scalars, by name."""
    out: dict[str, np.ndarray] = {}
    for name in dir(model):
        if name.startswith("_"):
            continue
        value = getattr(model, name, None)
        if isinstance(value, np.ndarray):
            out[name] = value
    for name in dir(model.opt):
        value = getattr(model.opt, name, None)
        if not name.startswith("_") and isinstance(value, int | float | np.ndarray):
            out[f"opt.{name}"] = np.asarray(value)
    return out


def _assert_same_model(a: mujoco.MjModel, b: mujoco.MjModel) -> None:
    arrays_a, arrays_b = _model_arrays(a), _model_arrays(b)
    assert arrays_a.keys() == arrays_b.keys()
    differ = [k for k in arrays_a if arrays_a[k].shape != arrays_b[k].shape
              or arrays_a[k].tobytes() != arrays_b[k].tobytes()]
    assert not differ, f"arrays that differ from the file's model: {differ}"


def _tight_circle(L: float, M: float, R: float, horizon: float) -> Scenario:
    """A circle of radius R [m] at 0.4 rad/s, started on it with the steering at 0.9 rad."""
    return Scenario(
        name="tight_circle", description="tight circle", reference=CircleReference(R, 0.4),
        gains=_GAINS, initial=CarState(R, 0.0, math.pi / 2, min(0.9, math.atan(L / R))),
        u1=0.4 * R, horizon=horizon, params=CarParams(L=L, M=M))


# -- the defaults are the shipped model ---------------------------------------------------

def test_default_car_compiles_to_the_file_model() -> None:
    shipped = mujoco.MjModel.from_xml_path(str(DEFAULT_SCENE))
    _assert_same_model(build_model(PhysicsConfig(), CarParams()), shipped)
    _assert_same_model(build_model(PhysicsConfig()), shipped)


def test_shipped_values_spelt_out_compile_to_the_file_model() -> None:
    # com_height is left out: 0.2 - 0.15 rounds to 1 ulp off the file's 0.05 m offset.
    given = {k: v for k, v in SHIPPED.items() if k in PHYSICAL and k != "com_height"}
    model = build_model(PhysicsConfig(**given), CarParams(SHIPPED["L"], SHIPPED["M"]))
    _assert_same_model(model, mujoco.MjModel.from_xml_path(str(DEFAULT_SCENE)))


def test_shipped_values_are_the_file_model() -> None:
    geometry = MujocoPlant().geometry()
    for key, value in SHIPPED.items():
        assert geometry[key]["value"] == pytest.approx(value, rel=READBACK_RTOL), key


# -- the compiled model is the requested car ----------------------------------------------

REQUEST = {"track": 0.7, "wheel_radius": 0.2, "chassis_mass": 30.0, "com_height": 0.3,
           "friction": 0.8, "contact_timeconst": 0.004, "steer_kp": 250.0, "steer_kv": 5.0,
           "drive_kv": 25.0, "drive_torque_limit": 30.0}


def test_read_back_geometry_equals_the_request() -> None:
    plant = MujocoPlant(PhysicsConfig(**REQUEST), CarParams(L=1.5, M=1.2))
    geometry = plant.geometry()
    for key, value in {"L": 1.5, "M": 1.2, **REQUEST}.items():
        assert geometry[key]["value"] == pytest.approx(value, rel=READBACK_RTOL), key
        assert geometry[key]["unit"] == (PHYSICAL[key].unit if key in PHYSICAL
                                         else {"L": "m", "M": "rad"}[key])
    assert plant.params.L == 1.5
    assert math.isclose(plant.params.M, 1.2, rel_tol=READBACK_RTOL)
    # The car rests on wheels of the new radius.
    assert 0.0 < 0.2 - plant.calibration.z_settled < PENETRATION_MAX


def test_model_is_built_to_wheelbase_and_steering_limit() -> None:
    L, M, W = 1.5, 1.2, 0.7
    m = build_model(PhysicsConfig(track=W), CarParams(L=L, M=M))
    assert m.site("front_axle").pos[0] == L
    for side, y in (("left", W / 2), ("right", -W / 2)):
        assert list(m.body(f"front_{side}_knuckle").pos) == [L, y, 0.0]
        assert list(m.body(f"rear_{side}_wheel").pos) == [0.0, y, 0.0]
    left_hi, right_hi = ackermann.knuckle_angles(M, L, W)
    left_lo, right_lo = ackermann.knuckle_angles(-M, L, W)
    for side, lo, hi in (("left", left_lo, left_hi), ("right", right_lo, right_hi)):
        assert list(m.joint(f"front_{side}_steer").range) == [lo, hi]
        assert list(m.actuator(f"steer_{side}").ctrlrange) == [lo, hi]
    # Either knuckle at its stop is the bicycle angle +-M.
    for inner_left, outer_right in ((left_hi, right_hi), (left_lo, right_lo)):
        assert ackermann.bicycle_from_left(inner_left, L, W) == pytest.approx(
            math.copysign(M, inner_left), rel=READBACK_RTOL)
        assert ackermann.bicycle_from_knuckles(inner_left, outer_right, L, W) == pytest.approx(
            math.copysign(M, inner_left), rel=READBACK_RTOL)
    # The chassis keeps its weight distribution: centre of mass mid-wheelbase.
    assert m.body("chassis").ipos[0] == pytest.approx(L / 2, rel=READBACK_RTOL)


def test_wheel_radius_keeps_the_drive_speed_range() -> None:
    shipped = build_model(PhysicsConfig())
    big = build_model(PhysicsConfig(wheel_radius=0.3))
    top = shipped.actuator("drive").ctrlrange[1] * 0.15
    assert big.actuator("drive").ctrlrange[1] * 0.3 == pytest.approx(top, rel=READBACK_RTOL)
    assert big.geom("rear_left_tyre").size[0] == 0.3
    assert big.body("rear_left_wheel").inertia[1] == pytest.approx(
        4.0 * shipped.body("rear_left_wheel").inertia[1], rel=READBACK_RTOL)


def test_linkage_variant_is_built_to_the_car() -> None:
    plant = LinkagePlant(PhysicsConfig(steering="linkage"), CarParams(L=1.5, M=1.2))
    assert plant.params.L == 1.5
    assert math.isclose(plant.params.M, 1.2, rel_tol=READBACK_RTOL)


# -- both plants agree on a non-nominal car -----------------------------------------------

@pytest.mark.slow
def test_long_narrow_steering_car_agrees_on_a_tight_circle() -> None:
    # Steady steering atan(1.5 / 0.75) = 1.107 rad: beyond the shipped car's pi/3.
    result = run_scenario(_tight_circle(L=1.5, M=1.2, R=0.75, horizon=12.0), "both")
    assert result.value("max_trajectory_distance") <= AGREEMENT_BOUND
    psi = np.abs(result.runs["physics"].psi)
    assert psi.max() > math.pi / 3 + BEYOND_SHIPPED_LIMIT
    assert result.physics_car is not None and result.physics_car["L"]["value"] == 1.5


@pytest.mark.slow
def test_quarter_pi_steering_car_agrees_on_a_tight_circle() -> None:
    sc = _tight_circle(L=1.0, M=math.pi / 4, R=1.05, horizon=12.0)
    result = run_scenario(sc, "both")
    assert result.value("max_trajectory_distance") <= AGREEMENT_BOUND
    assert result.physics_car is not None
    assert result.physics_car["M"]["value"] == pytest.approx(math.pi / 4, rel=READBACK_RTOL)


def test_lane_change_with_a_long_wheelbase_agrees() -> None:
    sc = scenario_from_dict({"base": "lane_change", "horizon": 3.0, "car": {"L": 2.0}})
    result = run_scenario(sc, "both")
    assert result.value("max_trajectory_distance") <= AGREEMENT_BOUND
    assert result.physics_car is not None and result.physics_car["L"]["value"] == 2.0


# -- the run refuses another car; metrics.json records the compiled one ---------------

def test_run_refuses_a_plant_that_is_not_the_controllers_car() -> None:
    sc = lane_change().with_(horizon=1.0, params=CarParams(L=1.5))
    with pytest.raises(ConfigurationError, match=r"different car.*L = 1\.0 m.*L = 1\.5 m"):
        run_scenario(sc, "physics", physics_factory=lambda s: MujocoPlant(s.physics))


def test_metrics_json_records_the_compiled_car_not_the_input() -> None:
    sc = scenario_from_dict({"base": "lane_change", "horizon": 0.5, "car": {"L": 1.5},
                             "physics": {"friction": 0.8}})

    def factory(s: Scenario) -> MujocoPlant:  # the same L and M, another tyre
        return MujocoPlant(PhysicsConfig(friction=0.5), s.params)

    doc = metrics_document(run_scenario(sc, "physics", physics_factory=factory))
    car = doc["physics_car"]
    assert car["L"] == {"value": 1.5, "unit": "m"}
    assert car["friction"] == {"value": 0.5, "unit": "-"}


# -- the scenario file's [car] and [physics] tables ---------------------------------------

def test_scenario_file_sets_the_physical_car() -> None:
    doc = {"base": "lane_change", "car": {"L": 1.5, "M": 1.2},
           "physics": {k: (int(v) if v.is_integer() else v) for k, v in REQUEST.items()}}
    sc = scenario_from_dict(doc)
    for key, value in REQUEST.items():
        assert getattr(sc.physics, key) == value and type(getattr(sc.physics, key)) is float
    assert sc.params == CarParams(L=1.5, M=1.2)


@pytest.mark.parametrize(("table", "key", "value", "message"), [
    ("physics", "friction", 0.0, r"physics\.friction = 0\.0 - is out of range.*\[0\.01, 5\]"),
    ("physics", "track", 5.0, r"physics\.track = 5\.0 m is out of range.*\[0\.1, 3\] m"),
    ("physics", "wheel_radius", 0.001, r"physics\.wheel_radius = 0\.001 m .*\[0\.02, 1\] m"),
    ("physics", "chassis_mass", -20, r"physics\.chassis_mass = -20\.0 kg .*\[0\.5, 5000\] kg"),
    ("physics", "com_height", 3.0, r"physics\.com_height = 3\.0 m .*\[0\.01, 2\] m"),
    ("physics", "steer_kp", 0, r"physics\.steer_kp = 0\.0 N m/rad .*\(0, 100000\] N m/rad"),
    ("physics", "steer_kv", -1, r"physics\.steer_kv = -1\.0 N m s/rad .*\[0, 1000\]"),
    ("physics", "drive_kv", 0, r"physics\.drive_kv = 0\.0 N m s/rad .*\(0, 10000\]"),
    ("physics", "drive_torque_limit", float("inf"), r"physics\.drive_torque_limit = inf N m"),
    ("physics", "contact_timeconst", 0.001, r"contact_timeconst = 0\.001 s is below twice the"
                                            r" timestep \(0\.002 s\)"),
    ("car", "L", 25.0, r"car\.L = 25\.0 m is out of range.*\[0\.1, 20\] m"),
    ("car", "M", 1.4, r"car\.M = 1\.4 rad is beyond .* inner wheel would reach 90 degrees"),
    ("physics", "track", 1.2, r"car\.M = 1\.04.* physics\.track = 1\.2 m"),
])
def test_out_of_range_values_are_clear_errors(table: str, key: str, value: float,
                                              message: str) -> None:
    with pytest.raises(ConfigurationError, match=message):
        scenario_from_dict({"base": "lane_change", table: {key: value}})


def test_wrong_types_and_unknown_keys_name_the_unit() -> None:
    with pytest.raises(ConfigurationError, match=r"'friction' must be a number .*-, in"):
        scenario_from_dict({"base": "lane_change", "physics": {"friction": "high"}})
    with pytest.raises(ConfigurationError, match="unknown key 'floor_friction'"):
        scenario_from_dict({"base": "lane_change", "physics": {"floor_friction": 0.5}})
    with pytest.raises(ConfigurationError, match="both set the tyre contact time constant"):
        PhysicsConfig(contact_timeconst=0.004, contact_solref=(0.002, 1.0))
    # The same from Python, where no schema checks the types first.
    with pytest.raises(ConfigurationError, match=r"physics\.track must be a number .*got bool"):
        PhysicsConfig(track=True)  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="noise_std must be four finite"):
        PhysicsConfig(noise_std=("a", 0.0, 0.0, 0.0))  # type: ignore[arg-type]


@pytest.mark.parametrize(("physics", "message"), [
    ({"steer_kv": 15.0}, r"physics\.steer_kv = 15 N m s/rad makes the steering servo unstable"
                         r".*h kv / I = 2\.1\d must be < 2; use steer_kv below 14\.0"),
    ({"steer_kp": 40000.0}, r"physics\.steer_kp = 40000 N m/rad makes the steering servo"
                            r" unstable.* must be < 4; use steer_kp below 1\.6\d\de\+04"),
])
def test_unstable_steering_servo_is_refused_before_the_run(physics: dict[str, float],
                                                           message: str) -> None:
    # Both ran to the end before, 3.3 cm and 7.7 cm off the kinematic car in a 5 s lane
    # change, with no MuJoCo warning: the knuckle servo oscillated.
    sc = scenario_from_dict({"base": "lane_change", "horizon": 5.0, "physics": physics})
    with pytest.raises(ConfigurationError, match=message):
        run_scenario(sc, "both", progress=lambda label: pytest.fail(f"{label} ran"))


def test_stable_servo_gains_near_the_bound_are_accepted() -> None:
    # h kv / I = 1.85 (< 2) and h^2 kp / I + 2 h kv / I = 2.99 (< 4).
    MujocoPlant(PhysicsConfig(steer_kv=13.0))
    MujocoPlant(PhysicsConfig(steer_kp=20000.0, steer_kv=0.5))


def test_floor_friction_never_enters_a_tyre_contact() -> None:
    # Why there is no floor-friction key: the tyres' contact priority makes theirs the
    # coefficient of every tyre-floor contact.
    m = build_model(PhysicsConfig(friction=0.7))
    m.geom_friction[m.geom("floor").id][0] = 0.1
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    mujoco.mj_forward(m, d)
    assert d.ncon == 4 and np.all(d.contact.friction[:4, 0] == 0.7)


@pytest.mark.slow
def test_scenarios_do_not_import_mujoco() -> None:
    # PhysicsConfig lives in every scenario; a kinematic-only run must not need mujoco.
    code = ("import sys, carsim.scenario_file, carsim.sweep.spec;"
            " sys.exit('mujoco' in sys.modules)")
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0
