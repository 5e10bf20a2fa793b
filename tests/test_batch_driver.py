"""Workers of a batch do not outlive a driver killed outright."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from batch_helpers import PID_DIR_ENV

#: Longest wait for the workers to start, and then to exit after the driver died [s]: the
#: workers poll their driver every carsim.batch.DRIVER_POLL = 1 s.
WAIT = 60.0

DRIVER = """
import sys
sys.path.insert(0, {tests!r})
from batch_helpers import pid_then_wait
from carsim.batch import BatchPool, iter_batch
from carsim.scenario import get_scenario
pool = BatchPool(2)
sc = get_scenario("lane_change")
list(iter_batch([sc.with_(name="a"), sc.with_(name="b")], pool=pool, run=pid_then_wait))
"""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie (exited, not yet reaped by its parent) counts as gone.
    stat = Path(f"/proc/{pid}/stat")
    return not (stat.exists() and stat.read_text().split(") ", 1)[1].startswith("Z"))


@pytest.mark.slow
@pytest.mark.skipif(sys.platform != "linux", reason="reads /proc")
def test_workers_exit_when_their_driver_is_killed(tmp_path: Path) -> None:
    env = dict(os.environ, **{PID_DIR_ENV: str(tmp_path)})
    code = DRIVER.format(tests=str(Path(__file__).parent))
    driver = subprocess.Popen([sys.executable, "-c", code], env=env)
    try:
        deadline = time.monotonic() + WAIT
        while len(list(tmp_path.iterdir())) < 2 and time.monotonic() < deadline:
            time.sleep(0.1)
        workers = [int(p.name) for p in tmp_path.iterdir()]
        assert len(workers) == 2, "the workers did not start"
        assert all(_alive(w) for w in workers)
    finally:
        driver.send_signal(signal.SIGKILL)
        driver.wait()
    deadline = time.monotonic() + WAIT
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not [w for w in workers if _alive(w)]
