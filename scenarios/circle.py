"""Scenario 'circle': paper Sim. 4.2: circle R = 15 m at 0.017 rad/s from (2, 3), 400 s.

Runs both plants, writes the report (metrics, CSVs, plots) and the video into
renders/circle/. Options: `python scenarios/circle.py --help`.
"""

from carsim.cli import scenario_main

if __name__ == "__main__":
    raise SystemExit(scenario_main("circle"))
