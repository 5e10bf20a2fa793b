"""Scenario 'figure_eight': figure-eight (lemniscate) of half-width 6 m, one lap in 126 s.

Runs both plants, writes the report (metrics, CSVs, plots) and the video into
renders/figure_eight/. Options: `python scenarios/figure_eight.py --help`.
"""

from carsim.cli import scenario_main

if __name__ == "__main__":
    raise SystemExit(scenario_main("figure_eight"))
