"""Sweeps: the validity envelope of the ideal model, over any scenario key.

``carsim sweep NAME|FILE`` (or ``python -m carsim.sweep ...``) reads a sweep file (a
built-in one by name: :mod:`~carsim.sweep.builtin`; :mod:`~carsim.sweep.spec`; points
resolved and checked by :mod:`~carsim.sweep.resolve`), claims its output folder
(:mod:`~carsim.sweep.folder`), runs every point not yet stored through the local pool or
Ray (:mod:`~carsim.sweep.execute`, rows from :mod:`~carsim.sweep.runrow`), keeps one row per
run in SQLite (:mod:`~carsim.sweep.store`), and draws the pictures and ``summary.md``
(:mod:`~carsim.sweep.pictures`, :mod:`~carsim.sweep.summary`).
"""

from carsim.sweep.command import add_sweep_command
from carsim.sweep.spec import SweepSpec, load_sweep, parse_sweep
from carsim.sweep.timescale import TimeScaledReference

__all__ = ["SweepSpec", "TimeScaledReference", "add_sweep_command", "load_sweep",
           "parse_sweep"]
