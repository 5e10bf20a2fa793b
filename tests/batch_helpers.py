"""Module-level run functions for batch tests that run in worker processes."""

from __future__ import annotations

import os
import time
from pathlib import Path

from carsim.scenario import Scenario

#: Environment variable naming the folder where :func:`pid_then_wait` leaves its worker's pid.
PID_DIR_ENV = "CARSIM_TEST_PID_DIR"


def pid_then_wait(sc: Scenario) -> int:
    """Write this worker's pid into ``$CARSIM_TEST_PID_DIR/<pid>``, then wait a minute."""
    Path(os.environ[PID_DIR_ENV], str(os.getpid())).write_text(sc.name)
    time.sleep(60.0)
    return os.getpid()
