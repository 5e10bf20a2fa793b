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
