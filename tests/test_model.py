"""The MJCF car and scene: names, units, geometry, and a random-command soak test."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

import carsim
from carsim import ackermann
from carsim.errors import ConfigurationError
from carsim.physics import DEFAULT_SCENE, MODELS_DIR, WHEELS, PhysicsConfig, build_model, find

#: The paper's wheelbase and steering limit; the model must match them to rounding.
L_PAPER, M_PAPER = 1.0, math.pi / 3
#: Geometry read back from the compiled model is exact up to float rounding of the XML.
GEOM_ATOL = 1e-12
#: Joint ranges / ctrlranges are written with 15 significant digits in car.xml.
RANGE_ATOL = 1e-12
#: Measured steering may exceed the limit only by the soft joint-limit penetration
#: (solref 0.02 s default on the limit, a few 1e-4 rad under the servo's full torque).
STEER_LIMIT_ATOL = 2e-3
#: Random soak: duration [s], seed, and command change interval [s].
SOAK_SECONDS, SOAK_SEED, SOAK_HOLD = 10.0, 12345, 0.25

SCENE = DEFAULT_SCENE
CAR = MODELS_DIR / "car.xml"


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(SCENE))


def _names(model: mujoco.MjModel, kind: str, count: int) -> list[str]:
    return [getattr(model, kind)(i).name for i in range(count)]


def test_models_dir_is_the_package_folder() -> None:
    assert Path(carsim.__file__).resolve().parent / "models" == MODELS_DIR
    assert DEFAULT_SCENE == MODELS_DIR / "scene.xml"


def test_find_names_what_is_missing(model: mujoco.MjModel) -> None:
    assert find(model, "body", "chassis").id == model.body("chassis").id
    with pytest.raises(ConfigurationError, match="no joint named 'steer'") as err:
        find(model, "joint", "steer")
    assert "front_left_steer" in str(err.value)


def test_scene_and_car_load_unchanged() -> None:
    # Exactly what `python -m mujoco.viewer --mjcf models/scene.xml` does.
    assert Path(SCENE).is_file() and Path(CAR).is_file()
    mujoco.MjModel.from_xml_path(str(SCENE))
    mujoco.MjModel.from_xml_path(str(CAR))


@pytest.mark.parametrize(("kind", "count", "skip_first"), [
    ("body", "nbody", True),  # body 0 is the world
    ("joint", "njnt", False),
    ("geom", "ngeom", False),
    ("site", "nsite", False),
    ("actuator", "nu", False),
    ("sensor", "nsensor", False),
    ("tendon", "ntendon", False),
    ("camera", "ncam", False),
    ("light", "nlight", False),
])
def test_components_have_names(model: mujoco.MjModel, kind: str, count: str,
                               skip_first: bool) -> None:
    names = _names(model, kind, getattr(model, count))[1 if skip_first else 0:]
    unnamed = [i for i, n in enumerate(names) if not n]
    assert not unnamed, f"unnamed {kind}s at indices {unnamed}"
    assert len(set(names)) == len(names)


def test_linkage_variant_components_have_names() -> None:
    m = build_model(PhysicsConfig(steering="linkage"))
    for kind, count in (("equality", m.neq), ("actuator", m.nu), ("joint", m.njnt),
                        ("sensor", m.nsensor), ("body", m.nbody)):
        names = _names(m, kind, count)[1 if kind == "body" else 0:]
        assert all(names), f"unnamed {kind} in the linkage variant: {names}"


def test_required_components_exist(model: mujoco.MjModel) -> None:
    for w in WHEELS:
        model.body(f"{w}_wheel")
        model.joint(f"{w}_spin")
        model.geom(f"{w}_tyre")
        model.geom(f"{w}_rim")
        model.sensor(f"{w}_spin_vel")
    for name in ("rear_axle_pos", "rear_axle_xaxis", "rear_axle_vel", "front_axle_vel",
                 "rear_axle_gyro", "front_left_steer_pos", "front_right_steer_pos",
                 "differential_rate", "drive_force"):
        model.sensor(name)
    model.site("rear_axle")
    model.tendon("differential")
    model.key("home")
    for cam in ("chase", "overview"):
        model.camera(cam)


def test_options(model: mujoco.MjModel) -> None:
    assert model.opt.timestep == 1e-3
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert model.vis.global_.offwidth >= 1920 and model.vis.global_.offheight >= 1080


def test_steering_limits_are_pi_over_3_in_radians(model: mujoco.MjModel) -> None:
    """Joint ranges and ctrlranges of both knuckles are the Ackermann images of +-pi/3."""
    track = model.body("front_left_knuckle").pos[1] - model.body("front_right_knuckle").pos[1]
    for side, inv in (("left", ackermann.bicycle_from_left),
                      ("right", ackermann.bicycle_from_right)):
        jnt = model.joint(f"front_{side}_steer")
        act = model.actuator(f"steer_{side}")
        assert jnt.limited[0] and act.ctrllimited[0]
        for lo, hi in (jnt.range, act.ctrlrange):
            assert inv(lo, L_PAPER, track) == pytest.approx(-M_PAPER, abs=RANGE_ATOL)
            assert inv(hi, L_PAPER, track) == pytest.approx(M_PAPER, abs=RANGE_ATOL)
    # The inner knuckle needs about 75 degrees (DESIGN.md); degrees would have been clamped.
    assert math.degrees(model.joint("front_left_steer").range[1]) == pytest.approx(74.50, abs=0.01)


def test_linkage_variant_steer_limits() -> None:
    m = build_model(PhysicsConfig(steering="linkage"))
    assert tuple(m.joint("steer").range) == pytest.approx((-M_PAPER, M_PAPER), abs=RANGE_ATOL)
    assert tuple(m.actuator("steer").ctrlrange) == pytest.approx((-M_PAPER, M_PAPER),
                                                                abs=RANGE_ATOL)


def test_wheelbase_and_track(model: mujoco.MjModel) -> None:
    rear, front = model.site("rear_axle"), model.site("front_axle")
    assert rear.bodyid[0] == model.body("chassis").id
    assert np.all(rear.pos == 0.0)
    assert front.pos[0] - rear.pos[0] == pytest.approx(L_PAPER, abs=GEOM_ATOL)
    for side, y in (("left", 0.3), ("right", -0.3)):
        assert tuple(model.body(f"front_{side}_knuckle").pos) == pytest.approx((1.0, y, 0.0))
        assert tuple(model.body(f"rear_{side}_wheel").pos) == pytest.approx((0.0, y, 0.0))


@pytest.mark.parametrize("psi", [-1.0, -0.3, 0.05, 0.6, M_PAPER - 1e-6])
def test_ackermann_axes_meet_on_rear_axle_line(model: mujoco.MjModel, psi: float) -> None:
    """Each front wheel's spin axis passes through the bicycle turning centre (0, L/tan psi)."""
    dl, dr = ackermann.knuckle_angles(psi, L_PAPER, 0.6)
    centre = L_PAPER / math.tan(psi)
    for side, delta in (("left", dl), ("right", dr)):
        px, py = model.body(f"front_{side}_knuckle").pos[:2]
        # Spin axis (local y of the wheel) after the knuckle rotation about z.
        ax, ay = -math.sin(delta), math.cos(delta)
        s = -px / ax  # reach the rear-axle line x = 0
        assert py + s * ay == pytest.approx(centre, rel=1e-12, abs=1e-9)
    assert ackermann.bicycle_from_knuckles(dl, dr, L_PAPER, 0.6) == pytest.approx(psi, abs=1e-14)


def test_wheels_are_point_contact_with_visual_cylinders(model: mujoco.MjModel) -> None:
    for w in WHEELS:
        tyre, rim = model.geom(f"{w}_tyre"), model.geom(f"{w}_rim")
        assert tyre.type[0] == mujoco.mjtGeom.mjGEOM_SPHERE
        assert rim.type[0] == mujoco.mjtGeom.mjGEOM_CYLINDER
        assert rim.contype[0] == 0 and rim.conaffinity[0] == 0
        assert tyre.size[0] == rim.size[0]
        # Contact time constant at least twice the timestep (MuJoCo would clamp it).
        assert tyre.solref[0] >= 2 * model.opt.timestep


def test_masses_are_small_robot_sized(model: mujoco.MjModel) -> None:
    total = model.body("chassis").subtreemass[0]
    assert 15.0 <= total <= 40.0
    assert 10.0 <= model.body("chassis").mass[0] <= 30.0
    for w in WHEELS:
        assert 0.5 <= model.body(f"{w}_wheel").mass[0] <= 1.0
    assert 0.1 <= model.geom("rear_left_tyre").size[0] <= 0.2


def test_scene_has_floor_light_cameras(model: mujoco.MjModel) -> None:
    floor = model.geom("floor")
    assert floor.type[0] == mujoco.mjtGeom.mjGEOM_PLANE
    mat = model.material(floor.matid[0])
    rgb = int(mujoco.mjtTextureRole.mjTEXROLE_RGB)
    tex = model.texture(mat.texid[rgb])
    assert tex.type[0] == mujoco.mjtTexture.mjTEXTURE_2D
    assert model.nlight >= 1
    chase = model.camera("chase")
    follow = {int(mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM),
              int(mujoco.mjtCamLight.mjCAMLIGHT_TARGETBODY),
              int(mujoco.mjtCamLight.mjCAMLIGHT_TARGETBODYCOM)}
    assert int(chase.mode[0]) in follow


def test_home_keyframe_rests_on_the_floor(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    tyres = {model.geom(f"{w}_tyre").id for w in WHEELS}
    touching = {int(g) for c in data.contact[:data.ncon] for g in c.geom} & tyres
    assert touching == tyres
    assert all(-1e-5 < c.dist <= 0.0 for c in data.contact[:data.ncon])


def test_random_commands_soak_without_warnings(model: mujoco.MjModel) -> None:
    """10 s of seeded random drive / steering targets: no MuJoCo warning, |psi| <= pi/3."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    rng = np.random.default_rng(SOAK_SEED)
    track = 0.6
    drive = model.actuator("drive").id
    sl, sr = model.actuator("steer_left").id, model.actuator("steer_right").id
    kl, kr = (model.sensor("front_left_steer_pos"), model.sensor("front_right_steer_pos"))
    hold = round(SOAK_HOLD / model.opt.timestep)
    worst = 0.0
    for k in range(round(SOAK_SECONDS / model.opt.timestep)):
        if k % hold == 0:
            # Deliberately beyond the limits: the ctrlranges must clamp.
            psi = rng.uniform(-1.3, 1.3)
            speed = rng.uniform(-1.5, 1.5)
            dl, dr = ackermann.knuckle_angles(max(-M_PAPER, min(M_PAPER, psi)), L_PAPER, track)
            data.ctrl[drive] = speed / 0.15
            data.ctrl[sl], data.ctrl[sr] = dl + 0.3 * np.sign(psi), dr + 0.3 * np.sign(psi)
        mujoco.mj_step(model, data)
        for sensor, inv in ((kl, ackermann.bicycle_from_left), (kr, ackermann.bicycle_from_right)):
            worst = max(worst, abs(inv(float(data.sensordata[sensor.adr[0]]), L_PAPER, track)))
        assert not data.warning.number.any(), f"warning at t={data.time:.3f}"
    assert worst <= M_PAPER + STEER_LIMIT_ATOL
    assert worst > M_PAPER - 0.05  # the soak did reach the limit
