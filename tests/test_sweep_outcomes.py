"""Each run of a plant has its own outcome in a sweep row: like is compared with like."""

import pytest

from carsim.kinematics import CarState
from carsim.roster import ROSTER
from carsim.scenario import get_scenario
from carsim.sweep.runrow import OUTCOMES, outcome_column, run_row
from carsim.sweep.vocabulary import OUTCOME_WORDS

#: The final goal distance under which a start converged in this test [m] (parking_roa's).
CONVERGE_TOL = 0.05


@pytest.mark.slow
def test_the_sampled_ideal_run_keeps_its_outcome_when_the_continuous_one_is_singular() -> None:
    # A start outside the built-in grid: only the continuous ideal loop presses the steering
    # against its limit (at 46.6 s); the sampled loop and the MuJoCo car park 2.3 cm away.
    sc = get_scenario("parking").with_(initial=CarState(0.0, 13.0, -0.3, 0.0), horizon=48.0)
    row = run_row(sc, "kinematic", CONVERGE_TOL)
    kinematic = ROSTER["kinematic"]
    continuous = next(r for r in kinematic.runs if not r.sampled)
    assert row["status"] == "failed" and row["error_plant"] == continuous.label
    assert row[outcome_column(kinematic, continuous)] == "singular"
    assert row[outcome_column(kinematic, kinematic.compared)] in ("converged", "not_converged")
    assert row["metrics"][f"{kinematic.compared.prefix}_final_goal_distance"] < 0.5


def test_every_outcome_has_its_words() -> None:
    assert tuple(OUTCOME_WORDS) == OUTCOMES
