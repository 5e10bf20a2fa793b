"""What two logged runs differ in, array by array (the bit-for-bit tests of the loops)."""

from __future__ import annotations

import numpy as np

from carsim.trajectory import Trajectory

#: The logged arrays a run has besides its named signals.
ARRAYS = ("t", "state", "measured", "compensator", "inputs", "reference", "qpos")


def differences(a: Trajectory, b: Trajectory) -> list[str]:
    """Names of the arrays, signals and events in which ``a`` and ``b`` are not equal."""
    bad = [k for k in ARRAYS if not np.array_equal(getattr(a, k), getattr(b, k))]
    if list(a.signals) != list(b.signals):
        bad.append("signal names")
    bad += [f"signal {k}" for k in a.signals
            if k in b.signals and not np.array_equal(a.signals[k], b.signals[k])]
    if a.events != b.events:
        bad.append("events")
    return bad
