"""Pictures and summary of a sweep, from hand-made rows (no simulation)."""

from __future__ import annotations

import json

import matplotlib.image as mpimg
import numpy as np
import pytest

from carsim.errors import ConfigurationError
from carsim.scenario import get_scenario
from carsim.sweep.canon import scenario_json
from carsim.sweep.execute import run_local
from carsim.sweep.pictures import boundary_edges, draw_all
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
    assert "Max distance, MuJoCo car vs ideal model ≤ 2 cm in 2 of 4 runs (1 run failed" in text
    assert "while a_y ≤ 0.3 μ·g; the first run beyond it has a_y = 0.6 μ·g" in text
    assert "1 × SimulationError (diverged) in the physics run, at t = 1.5–1.5 s" in text
    assert "median 1.1000, range 1.0000–3.0000 over 3 runs; 2 of them within a factor 2" in text
    assert "stops following it in 1 run (" in text


def test_the_summary_opens_with_the_finding_in_units(tmp_path):
    text = write_summary(SPEC, rows(), tmp_path).read_text()
    head = text.splitlines()[2]
    assert head.startswith("**1 of 4 runs failed (1 × SimulationError), all at high lateral"
                           " acceleration: every run from a_y = 0.9 μ·g on, none below.")
    assert ("Lateral acceleration a_y / (μ g) sets the envelope: the MuJoCo car leaves the ideal"
            " model by more than 2 cm between a_y = 0.3 μ·g (last run within) and 0.6 μ·g"
            " (first run beyond).**") in head


def test_the_slowest_run_beyond_tolerance_is_not_an_envelope_of_zero(tmp_path):
    out = [dict(r, max_trajectory_distance=0.5, status="check_failed") for r in rows()[:3]]
    text = write_summary(SPEC, out, tmp_path).read_text()
    assert "Beyond 2 cm already at the lowest lateral acceleration tried, a_y = 0.1 μ·g" in text
    assert "sets no envelope here" in text.splitlines()[2]
    assert "a_y ≤ 0" not in text and "a_y = 0 μ·g" not in text


def _grid_rows():
    """latency x noise: latency >= 0.2 s fails every run, noise changes nothing."""
    spec = parse_sweep({"base": "lane_change", "axes": {
        "physics.latency": [0.0, 0.1, 0.2, 0.4], "physics.noise_std": [0.0, 0.01]}})
    out = []
    for i, (lat, noise) in enumerate((a, b) for a in (0.0, 0.1, 0.2, 0.4) for b in (0.0, 0.01)):
        failed = lat >= 0.2
        out.append({"key": str(i), "idx": i, "name": f"g#{i}", "scenario_json": TOL,
                    "params_json": json.dumps({"physics.latency": lat,
                                               "physics.noise_std": noise}),
                    "physics.latency": lat, "physics.noise_std": noise,
                    "status": "failed" if failed else "ok",
                    "max_trajectory_distance": None if failed else 0.001 + 0.1 * lat,
                    "error_class": "ControllerSingularityError" if failed else None,
                    "error_cause": "steering_limit" if failed else None,
                    "error_plant": "physics" if failed else None, "error_time": 3.0})
    return spec, out


def test_failures_are_put_on_the_axis_that_causes_them(tmp_path):
    spec, out = _grid_rows()
    head = write_summary(spec, out, tmp_path).read_text().splitlines()[2]
    assert ("4 of 8 runs failed (4 × ControllerSingularityError), caused by measurement"
            " latency: failed in every run with measurement latency ≥ 200 ms and in none with"
            " measurement latency ≤ 100 ms (the other axes change the share of failures by at"
            " most 0 %). Every run that ended stays within 2 cm of the ideal model (largest"
            " 1.1 cm).**") in head
    assert "no value keeps every run within tolerance" not in head


def test_the_heat_map_draws_its_tolerance_along_cell_edges(tmp_path):
    spec, out = _grid_rows()
    (path,) = draw_all(spec, out, tmp_path)
    assert path.name == "sweep_2d.png"
    assert boundary_edges(np.array([[0.001, 0.011], [0.03, np.nan]]), 0.02) == [
        ((-0.5, 0.5), (0.5, 0.5)), ((0.5, 0.5), (1.5, 0.5))]


def test_one_axis_picture_is_written(tmp_path):
    (path,) = draw_all(SPEC, rows(), tmp_path)
    assert path.name == "sweep_1d.png"
    h, w = mpimg.imread(path).shape[:2]
    assert h > 200 and w > 200


@pytest.mark.slow
def test_speed_with_other_axes_lines_picture_and_envelope_per_combination(tmp_path):
    spec = parse_sweep({"base": "circle", "plot": "lines", "axes": {
        "speed_scale": [1.0, 2.0, 3.0, 4.0], "physics.friction": [0.5, 1.0]}})
    two = []
    for mu in (0.5, 1.0):
        for r in rows():
            r = dict(r, key=f"{mu}-{r['key']}", ay_over_mu_g=r["ay_over_mu_g"] / mu)
            r["physics.friction"] = mu
            two.append(r)
    text = write_summary(spec, two, tmp_path).read_text()
    assert ("  - tyre friction μ = 0.5: max distance ≤ 2 cm while a_y ≤ 0.6 μ·g; the first run"
            " beyond it has a_y = 1.2 μ·g.\n  - tyre friction μ = 1: max distance ≤ 2 cm"
            " while a_y ≤ 0.3 μ·g; the first run beyond it has a_y = 0.6 μ·g.") in text
    paths = draw_all(spec, two, tmp_path)
    assert [p.name for p in paths] == ["sweep_2d.png", "sweep_lines.png"]
    img = mpimg.imread(paths[1])
    assert img.shape[0] > 200 and img.shape[1] > 200 and img.std() > 0.01  # not blank


def test_an_unknown_plot_kind_names_the_choices():
    with pytest.raises(ConfigurationError, match="plot = 'bars'; choose one of panels,"
                                                 " overlay, lines"):
        parse_sweep({"base": "circle", "plot": "bars", "axes": {"u1": [0.5, 0.6]}})


def test_local_backend_runs_in_this_process_with_one_worker():
    sc = get_scenario("lane_change").with_(horizon=0.05)
    out = list(run_local([sc, sc.with_(u1=0.7)], _echo, "kinematic", workers=1))
    assert sorted(i for i, _ in out) == [0, 1]
    assert all(r["text"] == scenario_json(s) for (_, r), s in zip(
        sorted(out, key=lambda p: p[0]), [sc, sc.with_(u1=0.7)], strict=True))


def _echo(sc):
    return {"text": scenario_json(sc)}


def test_a_heat_map_cell_near_its_tolerance_shows_its_side():
    from carsim.sweep.pictures import _cell_text

    assert _cell_text(0.998, 1.0) == "0.998"  # inside, never printed as "1"
    assert _cell_text(1.003, 1.0) == "1.003"
    assert _cell_text(0.0095, 1.0) == "0.0095" and _cell_text(160.0) == "160"
