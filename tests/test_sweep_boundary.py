"""Boundary search: the proposal logic on synthetic predicates (no simulation), and the
sweep file's keys."""

from __future__ import annotations

import itertools
import math
from fractions import Fraction

import pytest

from carsim.errors import ConfigurationError
from carsim.sweep.boundary import (
    Lattice,
    Predicate,
    brackets,
    corners,
    plan,
    predict,
    result_doc,
    search,
)
from carsim.sweep.spec import parse_sweep

#: A known boundary of the synthetic 1-D predicate (inside below it).
EDGE = 0.3719
#: Its resolution along the axis (bracket width at most this).
RESOLUTION = 1e-3


def labeller(lattice, inside):
    """An ``evaluate`` for :func:`search` from a function of the coordinates."""
    calls: list[list] = []

    def evaluate(batch):
        calls.append(batch)
        return {(g, p): inside(g, [lattice.value(j, x) for j, x in enumerate(p)])
                for _, g, p in batch}
    return evaluate, calls


def test_bisection_brackets_a_known_boundary_to_the_resolution():
    lat = Lattice(("a",), ((0.0, 0.5, 1.0),), (False,), (RESOLUTION,))
    evaluate, calls = labeller(lat, lambda g, x: x[0] <= EDGE)
    s = search(lat, 1, evaluate)
    assert s.complete and len(s.cells) == 1 and not s.hidden
    doc = result_doc(lat, s, Predicate("m", "below", 1.0), [{}])
    (_, inside_end, outside_end, hidden), = brackets(doc)
    assert inside_end <= EDGE < outside_end
    assert outside_end - inside_end <= RESOLUTION
    # 3 coarse points, then one midpoint per round: ceil(log2(0.5 / 1e-3)) = 9 halvings
    assert len(s.order) == 3 + math.ceil(math.log2(0.5 / RESOLUTION))
    assert [len(b) for b in calls] == [3] + [1] * 9


def test_a_log_axis_bisects_geometrically_to_a_ratio():
    lat = Lattice(("v",), ((1.0, 100.0),), (True,), (0.01,))
    evaluate, _ = labeller(lat, lambda g, x: x[0] <= 7.0)
    s = search(lat, 1, evaluate)
    (_, lo, hi, _), = brackets(result_doc(lat, s, Predicate("m", "below", 1.0), [{}]))
    assert lo <= 7.0 < hi and hi / lo - 1 <= 0.01
    assert lat.value(0, Fraction(1, 2)) == pytest.approx(10.0)


def test_each_group_is_bisected_on_its_own_and_a_boundless_group_says_so():
    lat = Lattice(("a",), ((0.0, 1.0),), (False,), (0.01,))
    edges = [0.2, 0.8, 2.0]  # the third group is inside everywhere
    evaluate, _ = labeller(lat, lambda g, x: x[0] <= edges[g])
    s = search(lat, 3, evaluate)
    doc = result_doc(lat, s, Predicate("m", "below", 1.0), [{"g": 0}, {"g": 1}, {"g": 2}])
    got = brackets(doc)
    assert [c["g"] for c, *_ in got] == [0, 1]
    for (_, lo, hi, _), edge in zip(got, edges, strict=False):
        assert lo <= edge < hi
    assert doc["groups"][2]["cells"] == [] and doc["groups"][2]["runs"] == 2


def disc(x: float, y: float) -> bool:
    return (x - 0.5) ** 2 + (y - 0.5) ** 2 <= 0.3 ** 2


def test_the_quadtree_outlines_a_disc_with_fewer_points_than_the_fine_grid():
    lat = Lattice(("x", "y"), ((0.0, 0.25, 0.5, 0.75, 1.0),) * 2, (False, False),
                  (1 / 32, 1 / 32))
    evaluate, _ = labeller(lat, lambda g, p: disc(*p))
    s = search(lat, 1, evaluate)
    assert s.complete and s.cells
    for f in s.cells:  # each straddles the circle, at the resolution across which it does
        (x0, x1), (y0, y1) = [(lat.value(j, lo), lat.value(j, hi)) for j, (lo, hi)
                              in enumerate(f.cell)]
        a, b, c, d = f.inside  # corners (x0, y0), (x0, y1), (x1, y0), (x1, y1)
        across_x, across_y = a != c or b != d, a != b or c != d
        assert across_x or across_y
        assert (not across_x or x1 - x0 <= 1 / 32) and (not across_y or y1 - y0 <= 1 / 32)
        assert len(set(f.inside)) == 2
    assert len(s.order) < 33 ** 2 / 3  # the fine grid at the resolution: 33 x 33 points


def test_a_coarse_cell_hiding_a_boundary_is_reported_and_refined():
    # Inside below the diagonal x + y = 0.5, and in a bump |y - 0.5| < 0.1, 0.45 < x < 0.8
    # that the right coarse cell (x 0.5-1, every corner outside) hides; the left cell's
    # refinement (across x and y) evaluates (0.5, 0.5) on their shared edge, inside: the
    # witness.
    def bump(g, p):
        x, y = p
        return x + y < 0.5 or (abs(y - 0.5) < 0.1 and 0.45 < x < 0.8)

    lat = Lattice(("x", "y"), ((0.0, 0.5, 1.0), (0.0, 1.0)), (False, False), (1 / 32, 1 / 32))
    evaluate, _ = labeller(lat, bump)
    s = search(lat, 1, evaluate)
    assert s.complete
    assert [(f.cell, f.inside) for f in s.hidden] == [
        (((Fraction(1), Fraction(2)), (Fraction(0), Fraction(1))), (False,) * 4)]
    right = [f for f in s.cells if f.coarse == s.hidden[0].cell]
    assert right, "the hidden cell is refined too"
    for f in right:
        xs = [lat.value(0, x) for x in f.cell[0]]
        assert xs[0] >= 0.45 - 1 / 32 and xs[1] <= 0.8 + 1 / 32


def test_the_plan_is_a_pure_function_of_the_labels():
    lat = Lattice(("x", "y"), ((0.0, 0.5, 1.0),) * 2, (False, False), (0.1, 0.1))
    evaluate, _ = labeller(lat, lambda g, p: disc(*p))
    s = search(lat, 1, evaluate)
    again = plan(lat, 1, dict(reversed(list(s.labels.items()))))
    assert not again.pending
    assert [f.cell for f in again.cells] == [f.cell for f in s.cells]


SWEEP = """
base = "lane_change"
plant = "kinematic"
mode = "boundary"
predicate = {metric = "max_trajectory_distance", below = 0.02}
[axes]
u1 = [0.5, 1.0]
"physics.latency" = {linspace = [0.0, 0.1, 3]}
[boundary]
axes = ["physics.latency"]
resolution = {"physics.latency" = 0.01}
"""


def test_a_boundary_sweep_file_parses_and_bad_keys_are_refused():
    import tomllib

    spec = parse_sweep(tomllib.loads(SWEEP))
    assert spec.search is not None and spec.search.axes == ("physics.latency",)
    assert spec.search.predicate == Predicate("max_trajectory_distance", "below", 0.02)
    for bad, says in (
            (SWEEP.replace('below = 0.02', 'under = 0.02'), "exactly one of below"),
            (SWEEP.replace('"physics.latency" = 0.01', 'u2 = 0.01'), "one width per"),
            (SWEEP.replace('axes = ["physics.latency"]', 'axes = ["speed"]'), "not swept"),
            (SWEEP.replace('mode = "boundary"', 'mode = "grid"'), "go with mode"),
            (SWEEP.replace('"physics.latency" = {linspace = [0.0, 0.1, 3]}',
                           '"physics.latency" = [0.1, 0.0]'), "must increase")):
        with pytest.raises(ConfigurationError, match=says):
            parse_sweep(tomllib.loads(bad))
    outcome = parse_sweep(tomllib.loads(SWEEP.replace(
        'predicate = {metric = "max_trajectory_distance", below = 0.02}',
        'predicate = {outcome = "kinematic", equals = "converged"}')))
    assert outcome.search is not None
    assert outcome.search.predicate.inside({"status": "ok", "outcome_kinematic": "converged"})
    assert not outcome.search.predicate.inside({"status": "failed",
                                                "outcome_kinematic": "singular"})


def test_predict_labels_points_as_the_finished_search_says():
    lat = Lattice(("a",), ((0.0, 0.5, 1.0),), (False,), (RESOLUTION,))
    evaluate, _ = labeller(lat, lambda g, x: x[0] <= EDGE)
    s = search(lat, 1, evaluate)
    assert predict(lat, s.labels, 0, [0.1]) is True
    assert predict(lat, s.labels, 0, [0.9]) is False
    assert predict(lat, s.labels, 0, [EDGE]) is None  # inside the boundary's bracket
    assert predict(lat, s.labels, 0, [1.5]) is None  # beyond the coarse grid


def test_the_builtin_boundary_sweeps_and_the_docs_example_load():
    import re
    import tomllib
    from pathlib import Path

    from carsim.sweep.builtin import SWEEPS_DIR, sweep_path
    from carsim.sweep.command import boundary_point, group_coords, lattice_of
    from carsim.sweep.spec import load_sweep

    for name, searched in (("speed_friction_boundary", ("speed_scale",)),
                           ("parking_roa_boundary",
                            ("initial.x", "initial.y", "initial.theta")),
                           ("parking_slice_boundary", ("initial.x", "initial.y"))):
        spec = load_sweep(sweep_path(name))
        assert spec.search is not None and spec.search.axes == searched
        lat, groups = lattice_of(spec), group_coords(spec)
        for cell in lat.coarse_cells()[:1] + lat.coarse_cells()[-1:]:  # the coarse grid resolves
            for i, p in enumerate(corners(cell)):
                assert boundary_point(spec, lat, groups, i, len(groups) - 1, p).scenario
    page = (Path(__file__).resolve().parent.parent / "docs" / "sweeps.md").read_text()
    (block,) = [b for b in re.findall(r"```toml\n(.*?)```", page, re.S)
                if 'mode = "boundary"' in b]
    spec = parse_sweep(tomllib.loads(block), SWEEPS_DIR / "example.toml")
    assert spec.search is not None and spec.search.resolution == {"speed_scale": 0.0486}


#: Inside (1) or not (0) at each of speed_friction's 41 speeds, per (mu, tau_c) in the
#: boundary sweep's combination order (mu outer): measured by the dense grid
#: (`carsim sweep speed_friction`, max_trajectory_distance <= 0.02 m; carsim 0.1.0,
#: mujoco 4.1.0). Every combination has one crossing.
SPEED_FRICTION_GRID = (
    "11111111111111111111111000000000000000000", "11111111111111111111111000000000000000000",
    "11111111111111111111111000000000000000000", "11111111111111100000000000000000000000000",
    "11111111111111111111111111111110000000000", "11111111111111111111111111111110000000000",
    "11111111111111111111111110000000000000000", "11111111111111100000000000000000000000000",
    "11111111111111111111111111111111111000000", "11111111111111111111111111111111111000000",
    "11111111111111111111111110000000000000000", "11111111111111100000000000000000000000000",
    "11111111111111111111111111111111111111000", "11111111111111111111111111111111111111000",
    "11111111111111111111111110000000000000000", "11111111111111100000000000000000000000000",
)
#: The issue's target: at least 10 times fewer runs than the grid's 656 (the docs' table).
SPEED_FRICTION_MAX_RUNS = 65


def grid_labeller(table):
    """An ``evaluate`` answering from a dense grid's labels: ``table[group][index]``."""
    def evaluate(batch):
        return {(g, p): table[g][int(p[0])] == "1" for _, g, p in batch}
    return evaluate


def builtin_lattice(name):
    from carsim.sweep.builtin import sweep_path
    from carsim.sweep.command import group_coords, lattice_of
    from carsim.sweep.spec import load_sweep

    spec = load_sweep(sweep_path(name))
    return spec, lattice_of(spec), group_coords(spec)


def test_the_warm_started_speed_friction_search_finds_the_grids_onsets_in_a_tenth_the_runs():
    spec, lat, groups = builtin_lattice("speed_friction_boundary")
    assert lat.warm_shape == (4, 4) and len(lat.values[0]) == 41
    s = search(lat, len(groups), grid_labeller(SPEED_FRICTION_GRID))
    assert s.complete and not s.hidden
    got = {f.group: (int(f.cell[0][0]), int(f.cell[0][1])) for f in s.cells}
    assert len(s.cells) == len(got) == 16
    for g, labels in enumerate(SPEED_FRICTION_GRID):
        onset = labels.index("0")  # the grid's first speed beyond 2 cm
        assert got[g] == (onset - 1, onset), groups[g]
    assert len(s.order) == len(set(s.order)) <= SPEED_FRICTION_MAX_RUNS
    assert len(s.order) * 10 <= 41 * 16
    g = 6  # every speed of a combination labelled as the grid does
    assert [predict(lat, s.labels, g, [v]) for v in lat.values[0]] == [
        c == "1" for c in SPEED_FRICTION_GRID[g]]


def onset_table(onsets, n, inside_below=True):
    hi, lo = ("1", "0") if inside_below else ("0", "1")
    return [hi * k + lo * (n - k) for k in onsets]


def warm_lattice(n, shape):
    return Lattice(("v",), (tuple(float(i) for i in range(n)),), (False,), (1.0,), (n - 1,),
                   shape)


def test_a_wrong_prediction_costs_runs_never_a_wrong_onset():
    import random

    rng = random.Random(7)
    n, shape = 33, (3, 4)
    onsets = [rng.randrange(1, n) for _ in range(12)]  # neighbours unrelated
    lat = warm_lattice(n, shape)
    s = search(lat, 12, grid_labeller(onset_table(onsets, n)))
    assert s.complete
    assert sorted((f.group, int(f.cell[0][0])) for f in s.cells) == [
        (g, k - 1) for g, k in enumerate(onsets)]
    smooth = search(lat, 12, grid_labeller(onset_table([20 + g % 4 for g in range(12)], n)))
    assert len(smooth.order) < len(s.order)  # good predictions are what the runs are saved by


def test_a_warm_start_handles_no_crossing_and_a_reversed_one():
    n = 17
    table = onset_table([5, 6, 7], n) + ["1" * n, "0" * n] + onset_table([9], n, False)
    lat = warm_lattice(n, (6,))
    s = search(lat, 6, grid_labeller(table))
    assert s.complete
    cells = {f.group: (int(f.cell[0][0]), f.inside) for f in s.cells}
    assert cells == {0: (4, (True, False)), 1: (5, (True, False)), 2: (6, (True, False)),
                     5: (8, (False, True))}


def test_a_warm_start_resumed_from_any_round_proposes_the_same_points():
    _, lat, groups = builtin_lattice("speed_friction_boundary")
    evaluate = grid_labeller(SPEED_FRICTION_GRID)
    full = search(lat, len(groups), evaluate)
    stop, rounds = 7, 0  # mid-search: the first combination solved, the next ones started

    def partial(batch):
        nonlocal rounds
        rounds += 1
        return evaluate(batch) if rounds <= stop else {}

    first = search(lat, len(groups), partial)
    assert not first.complete
    stored = dict(first.labels)
    resumed = search(lat, len(groups),
                     lambda b: {(g, p): stored[(g, p)] if (g, p) in stored
                                else evaluate([(0, g, p)])[(g, p)] for _, g, p in b})
    assert resumed.order == full.order
    assert resumed.cells == full.cells


def test_a_coarse_stride_searches_the_axis_own_values():
    lat = Lattice(("a",), ((0.0, 0.1, 0.25, 0.4, 0.7, 1.0, 1.3),), (False,), (0.3,), (3,))
    assert lat.coarse_positions(0) == [0, 3, 6]
    evaluate, calls = labeller(lat, lambda g, x: x[0] <= 0.55)
    s = search(lat, 1, evaluate)
    ((lo, hi),) = s.cells[0].cell
    assert (lat.value(0, lo), lat.value(0, hi)) == (0.4, 0.7)
    assert {lat.value(0, p[0]) for _, p in s.order} <= set(lat.values[0])


#: Whether the MuJoCo car converged from each of parking_roa's 8 x 8 x 8 start poses: bit
#: 511 - (64 i + 8 j + k) for x0, y0, theta0 indices i, j, k, measured by the dense grid
#: (`carsim sweep parking_roa`, outcome_physics == converged; carsim 0.1.0, mujoco 4.1.0).
PARKING_ROA_GRID = int(
    "fefefc7800000000fffffefefefefefefffefefefefefefcfefefefefefefcfcfefefefefefcfcfcfefefefe"
    "fcfcfcfcfefefefcfcfcfcfc", 16)
#: Its starts that converge (the docs' finding: 348 of 512 for the MuJoCo car).
PARKING_ROA_CONVERGED = 348
#: Its points with a neighbour (one step along one axis) of the other outcome: the lower
#: bound on the runs of any search that reproduces every label (docs/sweeps.md).
PARKING_ROA_ADJACENT = 201


def cube_labels(bits, n):
    return {(i, j, k): bool(bits >> (n ** 3 - 1 - (n * n * i + n * j + k)) & 1)
            for i, j, k in itertools.product(range(n), repeat=3)}


def adjacent(labels):
    """Points with a neighbour (one step along one axis) of the other label."""
    def neighbours(p):
        for a, d in itertools.product(range(len(p)), (-1, 1)):
            q = tuple(x + d if i == a else x for i, x in enumerate(p))
            if q in labels:
                yield q
    return {p for p, v in labels.items() if any(labels[q] != v for q in neighbours(p))}


def test_parking_roa_lower_bound_counted_from_the_dense_grids_labels():
    labels = cube_labels(PARKING_ROA_GRID, 8)
    assert sum(labels.values()) == PARKING_ROA_CONVERGED
    assert len(adjacent(labels)) == PARKING_ROA_ADJACENT


@pytest.mark.slow
def test_the_parking_roa_search_runs_grid_points_and_labels_none_wrongly():
    labels = cube_labels(PARKING_ROA_GRID, 8)
    _, lat, _ = builtin_lattice("parking_roa_boundary")
    s = search(lat, 1, lambda b: {(g, p): labels[tuple(int(x) for x in p)] for _, g, p in b})
    assert s.complete and not s.hidden
    evaluated = {tuple(int(x) for x in p) for _, p in s.order}
    assert evaluated <= set(labels)  # every run is a point of the grid
    for p, v in labels.items():
        if p not in evaluated:
            assert predict(lat, s.labels, 0, [lat.value(j, Fraction(x)) for j, x in
                                              enumerate(p)]) in (v, None), p



#: Whether the kinematic parking converged from each of parking_slice's 65 x 65 start
#: positions (theta0 = 0.3 rad): bit 4224 - (65 i + j) for x0, y0 indices i, j, measured by
#: the dense grid (`carsim sweep parking_slice`, outcome_kinematic == converged; carsim
#: 0.1.0).
PARKING_SLICE_GRID = int(
    "0000000000000000000000000000000000000000000000000000000000000000000000000000000000000000"
    "0000000000000000000000000000000000000000000000000000000000000000000000000000000000000000"
    "0000000000000000000000000000000000000000000000000000000000000000000000000000000000000000"
    "0000000000000000000000000000060000000000000003fe00000000000001fffe000000000000fffffe0000"
    "0000007fffffff000000003fffffffff8000001fffffffff8000000fffffffffc0000007ffffffffc0000003"
    "ffffffffc0000001ffffffffc0000000ffffffffc00000007fffffffc00000003fffffffc00000001fffffff"
    "c00000000fffffffc000000007ffffffc000000003ffffffc000000001ffffffc000000000ffffffc0000000"
    "007fffffc0000000003fffffc0000000001fffff80000000000fffff800000000007ffff800000000003ffff"
    "000000000001fffe000000000000fffe0000000000007ffc0000000000003ff00000000000001fc000000000"
    "0000080000000000000000000000000000000000000000000000000000000000000000000000000000000000"
    "0000000000000000000000000000000000000000000000000000000000000000000000000000000000000000"
    "0000000000000000000000000000000000000000000000000000000000000000000000000000000000000000"
    "0", 16)
#: Its starts that converge, and those with a neighbour of the other outcome (docs/sweeps.md).
PARKING_SLICE_CONVERGED, PARKING_SLICE_ADJACENT = 766, 158


def square_labels(bits, n):
    return {(i, j): bool(bits >> (n * n - 1 - (n * i + j)) & 1)
            for i, j in itertools.product(range(n), repeat=2)}


def test_parking_slice_lower_bound_counted_from_the_dense_grids_labels():
    labels = square_labels(PARKING_SLICE_GRID, 65)
    assert sum(labels.values()) == PARKING_SLICE_CONVERGED
    assert len(adjacent(labels)) == PARKING_SLICE_ADJACENT


@pytest.mark.slow
def test_the_fine_slice_search_takes_a_tenth_of_the_grids_runs_and_labels_none_wrongly():
    labels = square_labels(PARKING_SLICE_GRID, 65)
    _, lat, _ = builtin_lattice("parking_slice_boundary")
    s = search(lat, 1, lambda b: {(g, p): labels[tuple(int(x) for x in p)] for _, g, p in b})
    assert s.complete and not s.hidden
    evaluated = {tuple(int(x) for x in p) for _, p in s.order}
    assert evaluated <= set(labels) and len(evaluated) == len(s.order)
    assert len(s.order) * 10 <= len(labels)
    unlabelled = 0
    for p, v in labels.items():
        if p not in evaluated:
            got = predict(lat, s.labels, 0, [lat.value(j, Fraction(x)) for j, x in enumerate(p)])
            assert got in (v, None), p
            unlabelled += got is None
    assert unlabelled * 100 <= len(labels)  # the grid's labels known but for 1 % of them


def test_coarse_and_warm_start_keys_parse_and_bad_ones_are_refused():
    import tomllib

    grid = SWEEP.replace('"physics.latency" = {linspace = [0.0, 0.1, 3]}',
                         '"physics.latency" = {linspace = [0.0, 0.1, 11]}')
    good = grid.replace('resolution = {"physics.latency" = 0.01}',
                        'coarse = {"physics.latency" = 5}\nwarm_start = true')
    spec = parse_sweep(tomllib.loads(good))
    assert spec.search is not None and spec.search.coarse == {"physics.latency": 5}
    assert spec.search.warm_start and spec.search.resolution == {}
    for bad, says in (
            (good.replace("= 5", "= 0"), "whole number >= 1"),
            (good.replace("= 5", "= 2.5"), "whole number >= 1"),
            (grid.replace('resolution = {"physics.latency" = 0.01}',
                          'resolution = {"physics.latency" = 0.01}\nwarm_start = true'),
             "warm_start needs one searched axis given by coarse"),
            (good.replace("warm_start = true", 'resolution = {"physics.latency" = 0.01}'),
             "one width per"),
            (good.replace("warm_start = true", "warm_start = 1"), "true or false")):
        with pytest.raises(ConfigurationError, match=says):
            parse_sweep(tomllib.loads(bad))
