"""The controller protocol: the DFL through it, the [controller] table, sweeps, a user's class."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from carsim.controllers import ControllerSpec, Drive, PythonController
from carsim.controllers.dfl import DFL
from carsim.errors import ConfigurationError
from carsim.experiment import make_physics_plant, run_scenario
from carsim.kinematic_plant import KinematicPlant
from carsim.plant import Measurement
from carsim.scenario import get_scenario
from carsim.scenario_file import scenario_from_toml
from carsim.simulate import run_sampled
from carsim.sweep.canon import scenario_json
from carsim.sweep.resolve import points as sweep_points
from carsim.sweep.spec import parse_sweep

SHORT = 3.0


def _lane(**changes):
    return get_scenario("lane_change").with_(horizon=SHORT, **changes)


def _same(a, b):
    for name in ("state", "measured", "compensator", "inputs"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    assert a.signals.keys() == b.signals.keys()
    for k in a.signals:
        assert np.array_equal(a.signals[k], b.signals[k], equal_nan=True), k


@pytest.mark.parametrize("plant", ["kinematic", "physics"])
def test_the_dfl_through_the_protocol_is_bit_identical_to_the_dfl(plant):
    sc = _lane()
    make = (lambda: KinematicPlant(sc.params)) if plant == "kinematic" else (
        lambda: make_physics_plant(sc))
    args = (sc.initial, sc.u1, sc.p1, sc.horizon, sc.control_period, "run")
    direct = run_sampled(sc.controller(), make(), *args)
    through = run_sampled(PythonController(DFL(), sc, sc.policy.steering_margin), make(),
                          *args)
    _same(direct, through)


def test_the_default_controller_still_runs_in_the_compiled_loops():
    result = run_scenario(_lane(), plant=["kinematic", "physics"])
    assert result.loops == {"kinematic-sampled": "compiled", "physics": "compiled"}


def test_a_python_controller_runs_on_the_compiled_mujoco_plant():
    result = run_scenario(_lane(control=ControllerSpec("pure_pursuit")),
                          plant=["kinematic", "physics"])
    assert result.loops == {"kinematic-sampled": "python", "physics": "compiled plant"}


def test_the_controller_table_is_validated_at_load():
    base = 'base = "lane_change"\n[controller]\n'
    sc = scenario_from_toml(base + 'kind = "stanley"\nk = 2\n', "s.toml")
    assert sc.control == ControllerSpec("stanley", (("k", 2),))
    for body, named in [('kind = "stanly"', "use a built-in controller"),
                        ('kind = "stanley"\nkk = 1', "unknown key(s) kk; allowed keys: kind, k,"),
                        ('kind = "nowhere.mod:C"', "cannot import 'nowhere.mod'"),
                        ('kind = "carsim.units:nothing"', "has no attribute 'nothing'"),
                        ('kind = "pure_pursuit"\nlookahead = 0',
                         "lookahead and window must be > 0"),
                        ('gains = 1', "kind = 'dfl' takes no parameters")]:
        with pytest.raises(ConfigurationError) as info:
            scenario_from_toml(base + body + "\n", "s.toml")
        assert named in str(info.value), str(info.value)


def test_the_default_controller_leaves_run_keys_unchanged_and_another_changes_them():
    sc = get_scenario("lane_change")
    assert '"control"' not in scenario_json(sc)
    assert '"control"' in scenario_json(sc.with_(control=ControllerSpec("lqr")))


def test_controller_parameters_are_sweep_axes():
    spec = parse_sweep({"base": "lane_change",
                        "set": {"horizon": 2.0, "controller.kind": "pure_pursuit"},
                        "axes": {"controller.lookahead": [1.0, 2.5]}})
    pts = sweep_points(spec)
    assert [p.scenario.control for p in pts] == [
        ControllerSpec("pure_pursuit", (("lookahead", 1.0),)),
        ControllerSpec("pure_pursuit", (("lookahead", 2.5),))]


#: Steering of the user's controller below: a constant, recorded as its own signal [rad].
USER_STEERING = 0.05
USER_CONTROLLER = '''
from carsim.controllers import Drive


class Constant:
    """Drives at the scenario's initial speed with a constant steering angle."""

    def __init__(self, steering: float = 0.0) -> None:
        self.steering = steering

    def reset(self, scenario, first):
        self.speed = scenario.u1
        self.calls = 0

    def update(self, measurement):
        self.calls += 1
        return Drive(self.speed, self.steering)

    def signals(self):
        return {"calls": float(self.calls), "target": self.steering}
'''


def test_a_user_controller_outside_the_package_runs_through_both_plants(tmp_path, monkeypatch):
    (tmp_path / "my_controllers.py").write_text(textwrap.dedent(USER_CONTROLLER))
    monkeypatch.syspath_prepend(str(tmp_path))
    toml = tmp_path / "mine.toml"
    toml.write_text(f'base = "lane_change"\nhorizon = {SHORT}\n[controller]\n'
                    f'kind = "my_controllers:Constant"\nsteering = {USER_STEERING}\n')
    from carsim.scenario_file import load_scenario_file

    result = run_scenario(load_scenario_file(toml), plant=["kinematic", "physics"])
    for label in ("kinematic-sampled", "physics"):
        cols = result.runs[label].columns()
        n = len(cols["t"])
        assert np.array_equal(cols["ctrl_calls"], np.arange(1, n + 1, dtype=float))
        assert np.all(cols["ctrl_target"] == USER_STEERING)
    # The ideal car takes the commanded steering exactly, reached at the end of period 1.
    assert result.runs["kinematic-sampled"].psi[-1] == pytest.approx(USER_STEERING, abs=1e-12)


def test_a_drive_reaches_its_targets_at_the_end_of_the_period():
    sc = _lane(control=ControllerSpec("pure_pursuit"))
    ctl = PythonController(_Fixed(Drive(1.5, 0.2)), sc, sc.policy.steering_margin)
    ctl.reset(Measurement(0.0, 0.0, 0.0, 0.0, 0.0), 0.8)
    T = sc.control_period
    cmd = ctl.update(Measurement(0.0, 0.0, 0.0, 0.0, 0.0), T)
    assert (cmd.speed(0.0), cmd.steering(0.0)) == (0.8, 0.0)
    assert cmd.speed(T) == pytest.approx(1.5, rel=1e-15)
    assert cmd.steering(T) == pytest.approx(0.2, rel=1e-14)


class _Fixed:
    def __init__(self, drive: Drive) -> None:
        self.drive = drive

    def reset(self, scenario, first) -> None:
        pass

    def update(self, measurement) -> Drive:
        return self.drive
