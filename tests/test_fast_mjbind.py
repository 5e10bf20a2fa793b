"""carsim.fast.mjbind: MuJoCo's C step functions and raw mjData views for numba."""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np
import pytest

numba = pytest.importorskip("numba")

from carsim.errors import ConfigurationError  # noqa: E402
from carsim.fast import mjbind  # noqa: E402
from carsim.physics import DEFAULT_SCENE  # noqa: E402


def test_library_is_the_bindings_library() -> None:
    assert mjbind.library_version() == mujoco.mj_version()


def test_bind_views_follow_mjdata(shipped_car: Callable[[], tuple]) -> None:
    m, d = shipped_car()
    b = mjbind.bind(m, d)
    assert b.ncon[0] == d.ncon > 0
    d.ncon = d.ncon - 1  # a write through the bindings shows in the raw view
    assert b.ncon[0] == d.ncon
    mujoco.mj_forward(m, d)
    s, g = b.con_stride, b.con_geom
    geoms = [[b.contacts[i * s + g], b.contacts[i * s + g + 1]] for i in range(d.ncon)]
    assert np.array_equal(geoms, d.contact.geom[:d.ncon])
    assert b.ctrl.ctypes.data == d.ctrl.ctypes.data


def test_bind_without_contacts_is_a_clear_error() -> None:
    m = mujoco.MjModel.from_xml_path(str(DEFAULT_SCENE))
    d = mujoco.MjData(m)
    with pytest.raises(ConfigurationError, match="at least one contact"):
        mjbind.bind(m, d)


@pytest.mark.slow
def test_compiled_steps_equal_python_steps(shipped_car: Callable[[], tuple]) -> None:
    @numba.njit
    def run(mp: int, dp: int, ctrl: np.ndarray, n: int) -> int:
        for k in range(n):
            ctrl[0] = 0.5 + 1e-3 * k
            mjbind.mj_step2(mp, dp)
            mjbind.mj_step1(mp, dp)
        return mjbind.mj_version()

    m, da = shipped_car()
    _, db = shipped_car()
    assert run(m._address, da._address, da.ctrl, 300) == mujoco.mj_version()
    for k in range(300):
        db.ctrl[0] = 0.5 + 1e-3 * k
        mujoco.mj_step2(m, db)
        mujoco.mj_step1(m, db)
    assert da.time == db.time > 0.0
    assert np.array_equal(da.qpos, db.qpos)
    assert np.array_equal(da.sensordata, db.sensordata)


def _step_timer(m: mujoco.MjModel, d: mujoco.MjData) -> float:
    """Duration MuJoCo's profiling timer credits to one ``mj_step``."""
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_step(m, d)
    return float(d.timer[mujoco.mjtTimer.mjTIMER_STEP].duration)


def test_timers_paused_stops_mujoco_timers_and_restores_them(
        shipped_car: Callable[[], tuple]) -> None:
    import threading

    m, d = shipped_car()
    assert _step_timer(m, d) > 0.0  # the bindings' timer callback is on
    with mjbind.timers_paused():
        assert _step_timer(m, d) == 0.0
        with mjbind.timers_paused():  # nested
            assert _step_timer(m, d) == 0.0
        assert _step_timer(m, d) == 0.0  # still off: the outer block is open

        # A block opened and closed on another thread leaves this one's in force.
        done = threading.Event()

        def other() -> None:
            with mjbind.timers_paused():
                pass
            done.set()

        threading.Thread(target=other).start()
        assert done.wait(10)
        assert _step_timer(m, d) == 0.0
    assert _step_timer(m, d) > 0.0


def test_timers_restored_after_an_exception(shipped_car: Callable[[], tuple]) -> None:
    m, d = shipped_car()
    with pytest.raises(RuntimeError), mjbind.timers_paused():
        raise RuntimeError("inside")
    assert _step_timer(m, d) > 0.0
