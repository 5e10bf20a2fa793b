"""Scenario 'waypoints': quintic spline through 7 waypoints at about 0.5 m/s.

Runs both plants, writes the report (metrics, CSVs, plots) and the video into
renders/waypoints/. Options: `python scenarios/waypoints.py --help`.
"""

from carsim.cli import scenario_main

if __name__ == "__main__":
    raise SystemExit(scenario_main("waypoints"))
