"""Scenario 'shuttle': reverse manoeuvre: drive forward, stop, back up (u1 = 0 crossed, coast).

Runs both plants, writes the report (metrics, CSVs, plots) and the video into
renders/shuttle/. Options: `python scenarios/shuttle.py --help`.
"""

from carsim.cli import scenario_main

if __name__ == "__main__":
    raise SystemExit(scenario_main("shuttle"))
