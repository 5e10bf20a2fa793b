"""The built-in baselines track the lane change on every plant, with report and sweep."""

from __future__ import annotations

import json

import numpy as np
import pytest

from carsim.controllers import ControllerSpec
from carsim.experiment import run_scenario
from carsim.report import write_report
from carsim.scenario import get_scenario
from carsim.sweep.resolve import points as sweep_points
from carsim.sweep.spec import parse_sweep

BASELINES = ("pure_pursuit", "stanley", "lqr")
#: Largest tracking error once the start's 1 m offset is gone (t >= SETTLED) [m]: pure
#: pursuit with its 1.5 m lookahead cuts the lane change's bends by 7.5 cm (measured), Stanley
#: and the LQR stay within 1 cm.
LANE_CHANGE_ERROR_TOL = 0.1
#: The start's offset is taken out in this time at the default gains [s].
SETTLED = 10.0
#: Error at the end of the lane change's straight run-out [m] (measured: below 4e-6 m).
FINAL_ERROR_TOL = 1e-4


@pytest.mark.slow
@pytest.mark.parametrize("kind", BASELINES)
def test_a_baseline_tracks_the_lane_change_on_the_ideal_and_the_mujoco_car(kind):
    sc = get_scenario("lane_change").with_(control=ControllerSpec(kind))
    result = run_scenario(sc, plant=["kinematic", "physics"])
    for label in ("kinematic-sampled", "physics"):
        traj = result.runs[label]
        settled = traj.error_norm[traj.t >= SETTLED]
        assert settled.max() < LANE_CHANGE_ERROR_TOL, (label, settled.max())
        assert traj.error_norm[-1] < FINAL_ERROR_TOL, (label, traj.error_norm[-1])


#: A short run through the single-track car: it starts and the car follows [s].
SHORT = 4.0


@pytest.mark.slow
@pytest.mark.parametrize("kind", BASELINES)
def test_a_baseline_runs_through_the_single_track_car_with_its_report(kind, tmp_path):
    sc = get_scenario("lane_change").with_(control=ControllerSpec(kind), horizon=SHORT)
    result = run_scenario(sc, plant=["kinematic", "single_track"])
    traj = result.runs["single_track"]
    assert np.all(np.isfinite(traj.state))
    assert traj.error_norm[-1] < traj.error_norm[0]  # the start's offset shrinks
    write_report(result, tmp_path / "report")
    doc = json.loads((tmp_path / "report" / "metrics.json").read_text())
    assert doc["scenario"]["controller"] == kind
    header = (tmp_path / "report" / "single_track.csv").read_text().splitlines()[0]
    assert "ctrl_" in header
    assert (tmp_path / "report" / "paper_panels.png").exists()


def test_a_baseline_sweep_resolves_each_point_with_its_controller():
    spec = parse_sweep({"base": "lane_change", "set": {"horizon": 2.0},
                        "axes": {"controller.kind": list(BASELINES)}})
    assert [p.scenario.control.kind for p in sweep_points(spec)] == list(BASELINES)
