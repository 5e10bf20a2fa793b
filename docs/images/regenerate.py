"""Regenerate the pictures the top-level README shows: ``python docs/images/regenerate.py``.

Runs the paper's parking, the paper's circle and the shuttle through both plants and
writes, beside this script, the paper's panels (``parking_panels.png``), the difference
panels (``parking_difference.png``) and video frames
(640 x 480, as the video has them, with the goal and waypoints the scenario has):

* ``parking_chase.png`` (t = 8 s) and ``parking_overview.png`` (t = 100 s, the end);
* ``circle_overview.png`` and ``circle_chase.png`` (t = 150 s);
* ``shuttle_chase.png`` (t = 30.5 s, just after the car starts to coast: the banner);
* ``waypoints_overview.png`` (t = 52 s, the end: the path through every waypoint, no panel
  over it).
"""

from pathlib import Path

from carsim.experiment import run_scenario
from carsim.plots import difference_panels, paper_panels, save_figure
from carsim.render import reference_marks, save_still
from carsim.scenario import get_scenario

HERE = Path(__file__).resolve().parent

#: (scenario, [(file name, camera, t [s]), ...]).
FRAMES = (
    ("parking", [("parking_chase.png", "chase", 8.0),
                 ("parking_overview.png", "overview", 100.0)]),
    ("circle", [("circle_overview.png", "overview", 150.0),
                ("circle_chase.png", "chase", 150.0)]),
    ("shuttle", [("shuttle_chase.png", "chase", 30.5)]),
    ("waypoints", [("waypoints_overview.png", "overview", 52.0)]),
)


def main() -> None:
    for name, frames in FRAMES:
        sc = get_scenario(name)
        result = run_scenario(sc, "both")
        if name == "parking":
            runs = [result.runs[k]
                    for k in ("kinematic-continuous", "kinematic-sampled", "physics")]
            save_figure(paper_panels(runs, "parking: paper Sim. 4.1, ideal model and MuJoCo car",
                                     **reference_marks(sc.reference)),
                        HERE / "parking_panels.png", dpi=100)
            save_figure(difference_panels(result.runs["physics"], result.runs["kinematic-sampled"],
                                          "parking: physics minus kinematic"
                                          " (same sampled-data loop)"),
                        HERE / "parking_difference.png", dpi=100)
        for file_name, camera, t in frames:
            save_still(result.runs["physics"], HERE / file_name, t=t,
                       ghost=result.runs["kinematic-sampled"], camera=camera,
                       **reference_marks(sc.reference))
    print(f"wrote {', '.join(p.name for p in sorted(HERE.glob('*.png')))}")


if __name__ == "__main__":
    main()
