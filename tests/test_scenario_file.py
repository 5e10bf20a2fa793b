"""User scenario files (TOML): loading, and a clear error for each kind of mistake."""

from pathlib import Path

import pytest

from carsim.errors import ConfigurationError
from carsim.scenario import get_scenario
from carsim.scenario_file import load_scenario_file, resolve_scenario

FULL = """
name = "my_circle"
description = "a tighter circle"
horizon = 50.0
control_period = 0.02
u1 = 0.4
p1 = 0.0
w_source = "integrator"
steady_window = 10.0

[reference]
kind = "circle"
R = 10.0
omega = 0.03

[gains]
x_poles = [-0.3, -0.3, -0.3]
y_poles = [-0.3, -0.4, -0.5]

[initial]
x = 10.5
y = 0.0
theta = 1.5707963267948966
psi = 0.0

[car]
L = 1.0
M = 1.0471975511965976

[policy]
min_speed = 1e-5
on_zero_speed = "raise"

[physics]
timestep = 0.001
noise_std = [0.001, 0.001, 0.0, 0.0]
latency = 0.002
seed = 3

[tolerances]
physics_steady_error = 0.01
"""


def _write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_full_file_sets_every_parameter(tmp_path: Path) -> None:
    sc = load_scenario_file(_write(tmp_path, FULL))
    assert sc.name == "my_circle" and sc.horizon == 50.0 and sc.control_period == 0.02
    assert sc.reference.describe().startswith("circle") and sc.reference.R == 10.0
    assert sc.gains.x == pytest.approx((0.9, 0.27, 0.027))
    assert sc.initial.x == 10.5 and sc.policy.min_speed == 1e-5
    assert sc.physics.noise_std == (0.001, 0.001, 0.0, 0.0) and sc.physics.seed == 3
    assert sc.tolerances == {"physics_steady_error": 0.01} and sc.steady_seconds == 10.0


def test_base_scenario_is_overridden_key_by_key(tmp_path: Path) -> None:
    sc = load_scenario_file(_write(tmp_path, 'base = "circle"\nhorizon = 60.0\n'
                                             'steady_window = 15.0\n[initial]\nx = 2.5\n'))
    assert sc.horizon == 60.0 and sc.initial.x == 2.5 and sc.initial.y == 3.0
    assert sc.gains.x == (0.3, 0.03, 0.001) and sc.steady_window == 15.0


def test_a_base_steady_window_longer_than_the_new_horizon_is_refused(tmp_path: Path) -> None:
    # circle's steady window is the last 100 s: at 60 s it cannot be honoured, and silently
    # taking another window would turn a check into a FAIL nobody asked for
    with pytest.raises(ConfigurationError, match=r"steady window of base 'circle' \(100 s\)"
                       r".*set steady_window"):
        load_scenario_file(_write(tmp_path, 'base = "circle"\nhorizon = 60.0\n'))
    sc = load_scenario_file(_write(tmp_path, 'base = "circle"\nhorizon = 150.0\n'))
    assert sc.steady_window == 100.0  # it fits: kept


def test_tolerances_extend_the_base_checks(tmp_path: Path) -> None:
    sc = load_scenario_file(_write(tmp_path, 'base = "circle"\n[tolerances]\n'
                                             'max_trajectory_distance = 0.005\n'
                                             'lateral_slip_max = 0.001\n'))
    base = get_scenario("circle").tolerances
    assert set(sc.tolerances) == set(base) | {"lateral_slip_max"}
    assert sc.tolerances["max_trajectory_distance"] == 0.005  # tightened
    assert sc.tolerances["physics_steady_error"] == base["physics_steady_error"]  # kept


@pytest.mark.parametrize(("text", "match"), [
    ('base = "circle"\nhorizn = 3.0\n', r"unknown key 'horizn'; allowed keys: name"),
    ('base = "circle"\nhorizon = "long"\n', r"'horizon' must be a number"),
    ('base = "circle"\n[initial]\nx = true\n', r"'x' must be a number"),
    ('base = "circle"\n[initial]\nz = 1.0\n', r"\[initial\]: unknown key 'z'"),
    ('base = "circle"\n[gains]\nx = [1, 2]\n', r"'x' must be a list of 3 numbers"),
    ('base = "circle"\n[gains]\nx = [0.6, 0.11, -0.006]\n', "not Hurwitz"),
    ('base = "circle"\n[gains]\nx = [1, 1, 1]\nx_poles = [-1, -1, -1]\n', "not both"),
    ('base = "circle"\n[reference]\nkind = "spiral"\n', "unknown reference kind 'spiral'"),
    ('base = "circle"\n[reference]\nkind = "circle"\nradius = 3\n', "radius"),
    ('base = "circle"\n[reference]\nkind = "circle"\nR = -3.0\n', "R"),
    ('base = "circle"\n[car]\nM = 2.0\n', "steering limit"),
    ('base = "circle"\n[car]\nL = 0.0\n', "wheelbase"),
    ('base = "circle"\n[initial]\npsi = 1.2\n', "outside the open interval"),
    ('base = "circle"\nu1 = 0.0\n', r"u1\(0\) = 0.0 m/s makes the decoupling matrix singular"),
    ('base = "circle"\nu1 = nan\n', "finite"),
    ('base = "circle"\ncontrol_period = 0.0015\n', "not an integer multiple"),
    ('base = "circle"\n[physics]\nnoise_std = [0.1]\n', "list of 4 numbers"),
    ('base = "circle"\n[policy]\non_zero_speed = "pray"\n', "on_zero_speed"),
    ('base = "circle"\n[tolerances]\nphysics_steady_error = -1\n', ">= 0"),
    ('base = "cirkle"\n', "unknown scenario 'cirkle'; known: parking"),
    ('horizon = 3.0\n', "missing reference, gains, initial, u1"),
    ('horizon = [3.0\n', "not valid TOML"),
])
def test_bad_files_get_clear_errors(tmp_path: Path, text: str, match: str) -> None:
    with pytest.raises(ConfigurationError, match=match):
        load_scenario_file(_write(tmp_path, text))


def test_missing_file_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigurationError, match="does not exist"):
        resolve_scenario(str(tmp_path / "nope.toml"))


def test_waypoint_reference_from_file(tmp_path: Path) -> None:
    text = ('name = "wp"\nhorizon = 20.0\nu1 = 0.3\n'
            '[reference]\nkind = "waypoints"\nspeed = 0.5\n'
            'points = [[0, 0], [2, 0.5], [4, 2], [5, 4], [4, 6], [2, 7], [0, 7]]\n'
            '[gains]\nx_poles = [-0.5, -0.6, -0.7]\ny_poles = [-0.5, -0.6, -0.7]\n'
            '[initial]\nx = 0.0\ny = 0.0\ntheta = 0.2\npsi = 0.0\n')
    sc = load_scenario_file(_write(tmp_path, text))
    assert sc.reference.t_range[1] >= 20.0


def test_the_readme_example_file_is_valid(tmp_path: Path) -> None:
    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    block = readme.split("```toml\n", 1)[1].split("```", 1)[0]
    sc = load_scenario_file(_write(tmp_path, block, "readme_example.toml"))
    assert sc.name == "tight_circle" and sc.reference.R == 10.0
    assert sc.tolerances["max_trajectory_distance"] == 0.02
