"""``python -m carsim.sweep FILE ...``: the ``carsim sweep`` command on its own."""

from carsim.sweep.command import main

raise SystemExit(main())
