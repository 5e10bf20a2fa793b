"""Pictures and summary of a sweep, from hand-made rows (no simulation)."""

from __future__ import annotations

import json

import matplotlib.image as mpimg

from carsim.scenario import get_scenario
from carsim.sweep.canon import scenario_json
from carsim.sweep.execute import run_local
from carsim.sweep.pictures import draw_all
from carsim.sweep.spec import parse_sweep
from carsim.sweep.summary import write_summary

SPEC = parse_sweep({"base": "circle", "axes": {"speed_scale": [1.0, 2.0, 3.0, 4.0]}})
TOL = json.dumps({"tolerances": {"max_trajectory_distance": 0.02}})


def rows():
    # (a_y / mu g, distance [m] or None for a failed run, measured/predicted slip)
    table = [(0.1, 0.001, 1.0), (0.3, 0.01, 1.1), (0.6, 0.05, 3.0), (0.9, None, None)]
    out = []
    for i, (ay, d, q) in enumerate(table):
        out.append({"key": str(i), "idx": i, "name": f"s#{i}", "scenario_json": TOL,
                    "params_json": json.dumps({"speed_scale": i + 1.0}), "speed_scale": i + 1.0,
                    "status": "failed" if d is None else "ok", "ay_over_mu_g": ay,
                    "max_trajectory_distance": d, "slip_ratio": q,
                    "creep_pred_rms": None if q is None else 1e-4 * (i + 1),
                    "steering_max_abs": 0.2, "error_class": "SimulationError" if d is None
                    else None, "error_cause": "diverged" if d is None else None,
                    "error_plant": "physics" if d is None else None, "error_time": 1.5})
    return out


def test_summary_states_the_envelope_failures_and_creep_in_numbers(tmp_path):
    text = write_summary(SPEC, rows(), tmp_path).read_text()
    assert "Max distance physics–kinematic ≤ 2 cm in 2 of 4 runs" in text
    assert "while a_y ≤ 0.3 μg; the first run beyond it has a_y = 0.6 μg" in text
    assert "1 × SimulationError (diverged) in the physics run, at t = 1.5–1.5 s" in text
    assert "median 1.1000, range 1.0000–3.0000 over 3 runs; 2 of them within a factor 2" in text
    assert "stops following it in 1 runs" in text


def test_one_axis_picture_is_written(tmp_path):
    (path,) = draw_all(SPEC, rows(), tmp_path)
    assert path.name == "sweep_1d.png"
    h, w = mpimg.imread(path).shape[:2]
    assert h > 200 and w > 200


def test_local_backend_runs_in_this_process_with_one_worker():
    sc = get_scenario("lane_change").with_(horizon=0.05)
    out = list(run_local([sc, sc.with_(u1=0.7)], _echo, "kinematic", workers=1))
    assert sorted(i for i, _ in out) == [0, 1]
    assert all(r["text"] == scenario_json(s) for (_, r), s in zip(
        sorted(out, key=lambda p: p[0]), [sc, sc.with_(u1=0.7)], strict=True))


def _echo(sc):
    return {"text": scenario_json(sc)}
