"""Vehicle presets: every shipped value against its source; validation of overrides."""

from __future__ import annotations

import dataclasses
import math

import pytest

from carsim.errors import ConfigurationError
from carsim.vehicle import PRESETS, TyreParams, VehicleParams, preset
from carsim.vehicle.presets import COMMONROAD_TYRE

vehiclemodels = pytest.importorskip("vehiclemodels")
from vehiclemodels.vehicle_parameters import setup_vehicle_parameters  # noqa: E402

#: carsim preset -> CommonRoad vehicle id.
COMMONROAD_IDS = {"ford_escort": 1, "bmw_320i": 2, "vw_vanagon": 3}

#: carsim field -> how CommonRoad's parameter object gives it.
COMMONROAD_FIELDS = {
    "m": lambda p: p.m,
    "I_z": lambda p: p.I_z,
    "l_f": lambda p: p.a,
    "l_r": lambda p: p.b,
    "h_cg": lambda p: p.h_s,  # what their ST and STD use
    "mu": lambda p: p.tire.p_dy1,
    "C_Sf": lambda p: -p.tire.p_ky1 / p.tire.p_dy1,
    "C_Sr": lambda p: -p.tire.p_ky1 / p.tire.p_dy1,
    "delta_min": lambda p: p.steering.min,
    "delta_max": lambda p: p.steering.max,
    "delta_rate_min": lambda p: p.steering.v_min,
    "delta_rate_max": lambda p: p.steering.v_max,
    "v_switch": lambda p: p.longitudinal.v_switch,
    "a_max": lambda p: p.longitudinal.a_max,
    "v_min": lambda p: p.longitudinal.v_min,
    "v_max": lambda p: p.longitudinal.v_max,
    "R_w": lambda p: p.R_w,
    "I_y_w": lambda p: p.I_y_w,
    "T_sb": lambda p: p.T_sb,
    "T_se": lambda p: p.T_se,
    "track": lambda p: p.T_f,
}


@pytest.mark.parametrize("name", sorted(COMMONROAD_IDS))
def test_commonroad_presets_equal_the_package(name: str) -> None:
    ours = preset(name)
    theirs = setup_vehicle_parameters(vehicle_id=COMMONROAD_IDS[name])
    expected_fields = {f.name for f in dataclasses.fields(VehicleParams)} - {
        "name", "tyre", "source"}
    assert set(COMMONROAD_FIELDS) == expected_fields
    for key, get in COMMONROAD_FIELDS.items():
        assert getattr(ours, key) == get(theirs), key
    for f in dataclasses.fields(TyreParams):
        assert getattr(ours.tyre, f.name) == getattr(theirs.tire, f.name), f.name


def test_f1tenth_preset_is_the_gym_car() -> None:
    # values of the issue (the F1TENTH gym's F110Env defaults)
    gym = {"m": 3.74, "I_z": 0.04712, "l_f": 0.15875, "l_r": 0.17145, "h_cg": 0.074,
           "mu": 1.0489, "C_Sf": 4.718, "C_Sr": 5.4562, "delta_min": -0.4189,
           "delta_max": 0.4189, "delta_rate_min": -3.2, "delta_rate_max": 3.2,
           "v_switch": 7.319, "a_max": 9.51, "v_min": -5.0, "v_max": 20.0}
    p = preset("f1tenth")
    for key, value in gym.items():
        assert getattr(p, key) == value, key
    # its STD tyre: CommonRoad's, with the mean of the gym's cornering stiffnesses
    assert -p.tyre.p_ky1 / p.tyre.p_dy1 == pytest.approx((4.718 + 5.4562) / 2, rel=1e-15)
    assert dataclasses.replace(p.tyre, p_ky1=COMMONROAD_TYRE.p_ky1) == COMMONROAD_TYRE


#: The paper car's inertia and CoM come from the compiled model at its settled keyframe: the
#: hubs sit 0.3 um below 0.15 m, which moves the CoM height by less than this [m].
PAPER_COM_TOLERANCE = 1e-6


def test_paper_preset_is_the_shipped_mujoco_car() -> None:
    mujoco = pytest.importorskip("mujoco")
    np = pytest.importorskip("numpy")
    from carsim.physics import DEFAULT_SCENE, SHIPPED

    m = mujoco.MjModel.from_xml_path(str(DEFAULT_SCENE))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    ch = m.body("chassis").id
    com = d.subtree_com[ch]
    rear = d.site("rear_axle").xpos
    front = d.site("front_axle").xpos
    iz = 0.0
    for b in range(1, m.nbody):
        a = b
        while a not in (0, ch):
            a = m.body_parentid[a]
        if a == ch:
            rot = d.ximat[b].reshape(3, 3)
            inertia = rot @ np.diag(m.body_inertia[b]) @ rot.T
            r = d.xipos[b] - com
            iz += inertia[2, 2] + m.body_mass[b] * (r[0] ** 2 + r[1] ** 2)
    p = preset("paper")
    assert p.m == pytest.approx(float(m.body_subtreemass[ch]), rel=1e-15)
    assert p.l_r == pytest.approx(float(com[0] - rear[0]), abs=1e-12)
    assert p.l_f == pytest.approx(float(front[0] - com[0]), abs=1e-12)
    assert p.h_cg == pytest.approx(float(com[2]), abs=PAPER_COM_TOLERANCE)
    assert p.I_z == pytest.approx(iz, rel=1e-9)
    assert SHIPPED["L"] == p.L
    assert p.delta_max == -p.delta_min == SHIPPED["M"]
    assert p.R_w == SHIPPED["wheel_radius"]
    assert p.track == SHIPPED["track"]
    assert p.mu == p.tyre.p_dy1 == p.tyre.p_dx1 == SHIPPED["friction"]
    assert p.C_Sf == p.C_Sr == -COMMONROAD_TYRE.p_ky1
    assert p.a_max == pytest.approx(SHIPPED["drive_torque_limit"] / (p.m * p.R_w), rel=1e-15)


def test_every_preset_names_its_source() -> None:
    for name, p in PRESETS.items():
        assert p.name == name
        assert p.source


def test_presets_are_overridable_value_by_value() -> None:
    p = dataclasses.replace(preset("bmw_320i"), m=1500.0, delta_rate_max=1.0)
    assert p.m == 1500.0 and p.delta_rate_max == 1.0
    assert p.I_z == preset("bmw_320i").I_z
    tyre = dataclasses.replace(p.tyre, p_dy1=0.6)
    assert dataclasses.replace(p, tyre=tyre).tyre.p_dy1 == 0.6


@pytest.mark.parametrize(("changes", "needle"), [
    ({"m": 0.0}, "m = 0.0 must be positive"),
    ({"m": -3.0}, "m = -3.0 must be positive"),
    ({"I_z": 0.0}, "I_z"),
    ({"l_f": 0.0}, "l_f = 0.0 must be positive"),
    ({"l_r": -0.1}, "l_r"),
    ({"h_cg": 0.0}, "h_cg"),
    ({"mu": 0.0}, "mu"),
    ({"C_Sr": -1.0}, "C_Sr"),
    ({"R_w": 0.0}, "R_w"),
    ({"a_max": 0.0}, "a_max"),
    ({"delta_rate_min": 0.5}, "delta_rate_min = 0.5 must be negative"),
    ({"v_min": 1.0}, "v_min"),
    ({"delta_max": 1.6}, "steering limits"),
    ({"delta_min": 0.1}, "steering limits"),
    ({"T_sb": 1.5}, "T_sb = 1.5 is a front share"),
    ({"m": math.nan}, "finite"),
    ({"l_f": math.inf}, "finite"),
    ({"a_max": math.nan}, "a_max"),
    ({"tyre": 3}, "tyre must be a TyreParams"),
])
def test_bad_values_give_a_one_line_configuration_error(changes: dict[str, object],
                                                        needle: str) -> None:
    with pytest.raises(ConfigurationError) as info:
        dataclasses.replace(preset("f1tenth"), **changes)
    message = str(info.value)
    assert needle in message
    assert "\n" not in message
    assert "'f1tenth'" in message or "tyre" in needle


@pytest.mark.parametrize(("changes", "needle"), [
    ({"p_ky1": 21.92}, "p_ky1 = 21.92 must be negative"),
    ({"p_dy1": 0.0}, "p_dy1 = 0.0 must be positive"),
    ({"p_cx1": math.nan}, "finite"),
])
def test_bad_tyre_values_give_a_one_line_configuration_error(changes: dict[str, float],
                                                             needle: str) -> None:
    with pytest.raises(ConfigurationError) as info:
        dataclasses.replace(COMMONROAD_TYRE, **changes)
    assert needle in str(info.value)
    assert "\n" not in str(info.value)


def test_unknown_preset_lists_the_known_ones() -> None:
    with pytest.raises(ConfigurationError, match="unknown vehicle preset 'mini'; known: paper"):
        preset("mini")
