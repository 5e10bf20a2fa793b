"""Scenario 'lane_change': lane change: 3 m sideways at 1 m/s, centred at t = 20 s.

Runs both plants, writes the report (metrics, CSVs, plots) and the video into
renders/lane_change/. Options: `python scenarios/lane_change.py --help`.
"""

from carsim.cli import scenario_main

if __name__ == "__main__":
    raise SystemExit(scenario_main("lane_change"))
