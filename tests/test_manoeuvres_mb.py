"""drive_mb (carsim.manoeuvres_mb) against CommonRoad MB's own steady states in trivial cases:
straight driving and a small constant steer at low speed."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("vehiclemodels")

from carsim.errors import ConfigurationError  # noqa: E402
from carsim.manoeuvres import StepSteer  # noqa: E402
from carsim.manoeuvres_mb import drive_mb, mb_parameters, wheel_loads  # noqa: E402
from carsim.vehicle.single_track import G  # noqa: E402  (MB's g as well)

#: CommonRoad's multi-body model integrated: the slow tier
pytestmark = pytest.mark.slow

#: Speed held in straight driving [m/s]: MB's speed loop has no load to fight there.
SPEED_TOL = 1e-4
#: Straight driving's yaw rate [rad/s] and sideslip [rad]: MB's tyres give a lateral offset
#: force sign(camber) p_vy1 F_z (and a slip shift sign(camber) p_hy1) that flips as the
#: wheels' camber crosses zero, a relay that keeps a bounded limit cycle of 1.4e-3 rad/s
#: and 0.07 deg at 10 m/s (none with the offsets zeroed); bounds with room for that.
STRAIGHT_YAW_TOL, STRAIGHT_BETA_TOL = 3e-3, math.radians(0.15)
#: Small steer at low speed: yaw rate against the kinematic v tan(delta) / L [-]. The
#: understeer of about 0.1 deg/g at a_y = 0.02 g is 1e-4 of the 2.9 deg steer; the rest
#: is the camber-offset limit cycle above, 2e-3 of this yaw rate.
KINEMATIC_YAW_TOL = 0.01
#: Steering angle after the ramp against the manoeuvre's [rad]: the integration's error.
STEER_TOL = 1e-7
#: Sideslip at low speed against the kinematic atan(b tan(delta) / L) [rad].
KINEMATIC_BETA_TOL = math.radians(0.1)


def _hold(v: float, delta: float) -> StepSteer:
    """``delta`` reached in 0.2 s (within MB's 0.4 rad/s) after 0.5 s straight, then held
    5 s at rear-axle speed v."""
    return StepSteer(v=v, delta=delta, t_step=0.5, ramp=0.2, duration=6.0)


@pytest.mark.slow
def test_straight_driving_keeps_speed_and_heading() -> None:
    log = drive_mb("bmw_320i", _hold(10.0, 0.0))
    assert np.max(np.abs(log.v - 10.0)) < SPEED_TOL
    assert np.max(np.abs(log.yaw_rate)) < STRAIGHT_YAW_TOL
    assert np.max(np.abs(log.beta)) < STRAIGHT_BETA_TOL
    assert np.max(np.abs(log.delta)) < STEER_TOL


@pytest.mark.slow
def test_small_steer_at_low_speed_is_kinematic() -> None:
    v, delta = 3.0, 0.05
    log = drive_mb("bmw_320i", _hold(v, delta))
    p = mb_parameters("bmw_320i")
    L = p.a + p.b
    tail = log.t >= 3.0
    assert log.delta[tail] == pytest.approx(delta, abs=STEER_TOL)
    r = float(np.mean(log.yaw_rate[tail]))
    # v is the rear axle's forward speed, v_x of the body
    assert r == pytest.approx(v * math.tan(delta) / L, rel=KINEMATIC_YAW_TOL)
    assert float(np.mean(log.beta[tail])) == pytest.approx(
        math.atan(p.b * math.tan(delta) / L), abs=KINEMATIC_BETA_TOL)


def test_unknown_vehicle_is_refused() -> None:
    with pytest.raises(ConfigurationError, match="bmw_320i"):
        mb_parameters("f1tenth")
    with pytest.raises(ConfigurationError):
        mb_parameters(4)


def test_rear_drive_sets_the_torque_split() -> None:
    assert (mb_parameters("ford_escort").T_se, mb_parameters("ford_escort").T_sb) == (0.0, 0.0)
    assert mb_parameters("ford_escort", rear_drive=False).T_se == 1.0


def test_a_ramp_faster_than_mbs_steering_limit_arrives_late() -> None:
    st = StepSteer(v=3.0, delta=0.05, t_step=0.5, ramp=0.05, duration=2.0)  # 1 rad/s
    log = drive_mb("bmw_320i", st)
    rate_max = mb_parameters("bmw_320i").steering.v_max
    reached = log.t[np.argmax(log.delta >= 0.999 * st.delta)]
    assert reached >= st.t_step + 0.999 * st.delta / rate_max
    assert log.delta[-1] == pytest.approx(st.delta, abs=STEER_TOL)


def test_wheel_loads_carry_the_car_at_init_mb() -> None:
    from vehiclemodels.init_mb import init_mb

    p = mb_parameters("bmw_320i")
    loads = wheel_loads(np.array(init_mb([0.0, 0.0, 0.0, 10.0, 0.0, 0.0, 0.0], p)), p)
    assert sum(loads) == pytest.approx((p.m_s + p.m_uf + p.m_ur) * G, rel=1e-12)
    assert loads[0] == pytest.approx(loads[1]) and loads[2] == pytest.approx(loads[3])
