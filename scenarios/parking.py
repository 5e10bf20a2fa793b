"""Scenario 'parking': paper Sim. 4.1: point-to-point parking from (1, 10) to the origin, 100 s.

Runs both plants, writes the report (metrics, CSVs, plots) and the video into
renders/parking/. Options: `python scenarios/parking.py --help`.
"""

from carsim.cli import scenario_main

if __name__ == "__main__":
    raise SystemExit(scenario_main("parking"))
