"""carsim.physics.loop_view: the plant as the compiled loop reads it, by name."""

from __future__ import annotations

import dataclasses

import numpy as np

from carsim.kinematics import CarState
from carsim.physics import MujocoPlant, PhysicsConfig
from carsim.physics.loop_view import (
    draw_noise,
    loop_constants,
    loop_state,
    restore_loop_state,
)


def test_constants_name_the_models_components() -> None:
    p = MujocoPlant(PhysicsConfig(latency=0.003, noise_std=(1e-3, 2e-3, 3e-3, 4e-3)))
    c = loop_constants(p)
    m = p.model
    assert c.drive_actuator == m.actuator("drive").id
    assert c.steer_actuators == (m.actuator("steer_left").id, m.actuator("steer_right").id)
    assert c.knuckle_qpos == (m.joint("front_left_steer").qposadr[0],
                              m.joint("front_right_steer").qposadr[0])
    assert c.block == m.sensor("rear_axle_pos").adr[0]
    assert c.rear_velocity == m.sensor("rear_axle_vel").adr[0]
    assert c.tyres == tuple(m.geom(f"{w}_tyre").id for w in ("rear_left", "rear_right",
                                                             "front_left", "front_right"))
    assert not set(c.tyres) & set(c.chassis_geoms)
    assert c.timestep == m.opt.timestep and c.latency_steps == 3
    assert c.noise_std == (1e-3, 2e-3, 3e-3, 4e-3) and c.noisy
    assert c.steer_limit == p.params.M and not c.linkage and c.column_qpos == -1


def test_linkage_constants_name_the_column() -> None:
    p = MujocoPlant(PhysicsConfig(steering="linkage"))
    c = loop_constants(p)
    assert c.linkage and c.steer_actuators == (p.model.actuator("steer").id,)
    assert c.column_qpos == p.model.joint("steer").qposadr[0]
    assert c.column_sensor == p.model.sensor("steer_pos").adr[0]


def test_state_round_trip_and_noise_stream() -> None:
    p = MujocoPlant(PhysicsConfig(latency=0.002, noise_std=(1e-3, 1e-3, 1e-3, 1e-3), seed=3))
    p.reset(CarState(0.5, -0.2, 0.3, 0.1), 1.2)
    st = loop_state(p)
    assert st.step == 0 and st.last_command is None and st.commanded_speed == 1.2
    assert st.latency_ring is not None and st.latency_ring.shape == (3, 11)
    moved = dataclasses.replace(st, step=17, heading=st.heading + 2 * np.pi, airborne=True,
                                air_steps=[0, 1, 2, 3])
    restore_loop_state(p, moved)
    back = loop_state(p)
    assert (back.step, back.heading, back.airborne, back.air_steps) == (
        17, st.heading + 2 * np.pi, True, [0, 1, 2, 3])
    # The draws continue the generator's stream after the reset's own measurement (4).
    p.reset(CarState(0.0, 0.0, 0.0, 0.0), 1.0)
    got = draw_noise(p, 5)
    assert np.array_equal(got, np.random.default_rng(3).standard_normal((6, 4))[1:])
