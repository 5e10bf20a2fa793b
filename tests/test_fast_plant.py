"""carsim.fast.plant: the compiled plant functions on hand-made inputs.

Their agreement with MujocoPlant over whole runs is tested in test_fast_loop.py; here the
contact hook's rules are checked directly (MujocoPlant._check_contacts semantics).
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba")

from carsim.fast import plant as fplant  # noqa: E402

STRIDE, GEOM = 4, 1  # a fake contact record of 4 ints, geoms at offsets 1 and 2
TYRES = np.array([10, 11, 12, 13])
CHASSIS = np.zeros(20, dtype=np.bool_)
CHASSIS[5] = True


def _contacts(pairs: list[tuple[int, int]]) -> np.ndarray:
    out = np.full(STRIDE * max(1, len(pairs)), -7, dtype=np.int32)
    for i, (a, b) in enumerate(pairs):
        out[i * STRIDE + GEOM], out[i * STRIDE + GEOM + 1] = a, b
    return out


def test_airborne_wheel_is_counted_then_stops_the_run() -> None:
    air = np.zeros(4, dtype=np.int64)
    three = _contacts([(0, 10), (0, 11), (12, 0)])  # wheel 13 (front right) in the air
    for k in range(1, 4):
        st, any_air = fplant.check_contacts(3, three, STRIDE, GEOM, TYRES, CHASSIS, air, 3)
        assert st == fplant.OK and any_air
        assert air.tolist() == [0, 0, 0, k]
    st, _ = fplant.check_contacts(3, three, STRIDE, GEOM, TYRES, CHASSIS, air, 3)
    assert st == fplant.ERR_CONTACT  # 4 steps > airborne limit of 3
    four = _contacts([(0, 10), (0, 11), (12, 0), (13, 0)])
    st, any_air = fplant.check_contacts(4, four, STRIDE, GEOM, TYRES, CHASSIS, air, 3)
    assert st == fplant.OK and not any_air and air.tolist() == [0, 0, 0, 0]


def test_chassis_contact_stops_the_run() -> None:
    air = np.zeros(4, dtype=np.int64)
    hit = _contacts([(0, 10), (0, 11), (12, 0), (13, 0), (0, 5)])
    st, _ = fplant.check_contacts(5, hit, STRIDE, GEOM, TYRES, CHASSIS, air, 3)
    assert st == fplant.ERR_CONTACT


def test_the_compiled_targets_are_the_python_plants_functions() -> None:
    """One source: the compiled per-step targets are numba builds of carsim.physics.steps."""
    from carsim import ackermann
    from carsim.physics import steps

    assert fplant.drive_target.py_func is steps.drive_target
    assert fplant.servo_targets.py_func is steps.servo_targets
    assert fplant.linkage_targets.py_func is steps.linkage_targets
    assert fplant.bicycle_angle.py_func is ackermann.bicycle_angle


def test_compiled_targets_equal_the_interpreted_ones_bit_for_bit() -> None:
    """numba's build of each target function gives the interpreter's bits (libm, no FMA)."""
    rng = np.random.default_rng(4)
    for _ in range(2000):
        tau, d0, d1, d2 = rng.uniform(0.0, 0.01), *rng.normal(0.0, 1.0, 3)
        M, w, mu2 = rng.uniform(0.3, 1.0), rng.normal(0.0, 1.5), rng.normal(0.0, 3.0)
        ff, c = rng.uniform(0.0, 0.05), rng.uniform(0.1, 0.5)
        pmax = M * rng.choice([0.8, 1.0, 1.2])
        args = (tau, d0, d1, d2, 7.5, M, w, mu2, ff, pmax)
        assert fplant.servo_targets(*args, c) == fplant.servo_targets.py_func(*args, c)
        assert fplant.linkage_targets(*args) == fplant.linkage_targets.py_func(*args)
        u1, p1, mu1, lead, tff = rng.normal(0.0, 1.0, 5)
        assert (fplant.drive_target(u1, p1, mu1, lead, tff)
                == fplant.drive_target.py_func(u1, p1, mu1, lead, tff))
        dl, dr = rng.uniform(-0.8, 0.8, 2)
        assert fplant.bicycle_angle(dl, dr, c) == fplant.bicycle_angle.py_func(dl, dr, c)


def test_a_constants_record_gets_every_field_with_its_type() -> None:
    """make_record: the one place the records' fields are filled (no index table to drift)."""
    from carsim.fast.control import ControllerConstants

    values = dict(L=1, M=1.0, min_speed=1e-6, goal_tol=1e-3, margin=1e-6, gx=0, gy=0.0,
                  has_goal=0, raise_when_slow=1, measured_w=False)
    cc = fplant.make_record(ControllerConstants, **values)
    assert type(cc.L) is float and type(cc.gx) is float and cc.has_goal is False
    assert cc.raise_when_slow is True
    with pytest.raises(TypeError, match="no value for field 'measured_w'"):
        fplant.make_record(ControllerConstants, **{k: v for k, v in values.items()
                                                   if k != "measured_w"})
    with pytest.raises(TypeError, match="unknown fields"):
        fplant.make_record(ControllerConstants, **values, extra=1.0)
