"""Regenerate the pictures the top-level README shows: ``python renders/samples/regenerate.py``.

Runs the paper's parking through both plants and writes, beside this script, the paper's
panels (``parking_panels.png``) and two video frames (``parking_chase.png`` at t = 8 s,
``circle_overview.png`` at the end of the paper's circle).
"""

from pathlib import Path

from carsim.experiment import run_scenario
from carsim.plots import paper_panels, save_figure
from carsim.render import save_still
from carsim.scenario import get_scenario

HERE = Path(__file__).resolve().parent


def main() -> None:
    parking = run_scenario(get_scenario("parking"), "both")
    runs = [parking.runs[k] for k in ("kinematic-continuous", "kinematic-sampled", "physics")]
    save_figure(paper_panels(runs, "parking: paper Sim. 4.1, ideal model and MuJoCo car"),
                HERE / "parking_panels.png", dpi=110)
    save_still(parking.runs["physics"], HERE / "parking_chase.png", t=8.0,
               ghost=parking.runs["kinematic-sampled"], camera="chase")
    circle = run_scenario(get_scenario("circle"), "both")
    save_still(circle.runs["physics"], HERE / "circle_overview.png", t=150.0,
               ghost=circle.runs["kinematic-sampled"], camera="overview")
    print(f"wrote {', '.join(p.name for p in sorted(HERE.glob('*.png')))}")


if __name__ == "__main__":
    main()
