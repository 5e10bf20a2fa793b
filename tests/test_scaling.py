"""A scenario scaled to another car is the same closed loop, magnified."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from carsim.controller import Gains
from carsim.errors import ConfigurationError
from carsim.kinematic_plant import KinematicPlant
from carsim.kinematics import CarParams
from carsim.references.scaled import ScaledReference
from carsim.scaling import scale_geometry, scale_to_car
from carsim.scenario import get_scenario
from carsim.scenario_file import scenario_from_dict
from carsim.simulate import run_sampled
from carsim.vehicle.presets import preset

#: Relative agreement of a scaled run with the magnified original: both run the same
#: floating-point operations up to the scale factor's rounding (~1e-16 per operation, over
#: a few thousand control periods).
SCALED_RUN_RTOL = 1e-9
#: Finite-difference check of the scaled reference's derivatives (central, step 1e-5 s).
FD_STEP = 1e-5
FD_RTOL = 1e-6


def _run(sc):
    return run_sampled(sc.controller(), KinematicPlant(sc.params), sc.initial, sc.u1, sc.p1,
                       sc.horizon, sc.control_period, "kinematic-sampled")


@pytest.mark.parametrize("name", ["lane_change", "circle"])
def test_the_scaled_closed_loop_is_the_original_magnified(name: str) -> None:
    sc = get_scenario(name).with_(horizon=20.0)
    lam = 0.3302
    big = scale_geometry(sc, lam).with_(
        params=CarParams(sc.params.L * lam, sc.params.M),
        physics=dataclasses.replace(sc.physics, track=0.6 * lam))  # the MuJoCo car's check
    a, b = _run(sc), _run(big)
    np.testing.assert_allclose(b.x, lam * a.x, rtol=SCALED_RUN_RTOL, atol=1e-12)
    np.testing.assert_allclose(b.y, lam * a.y, rtol=SCALED_RUN_RTOL, atol=1e-12)
    np.testing.assert_allclose(b.theta, a.theta, rtol=SCALED_RUN_RTOL, atol=1e-12)
    np.testing.assert_allclose(b.psi, a.psi, rtol=SCALED_RUN_RTOL, atol=1e-12)


def test_the_scaled_gains_are_the_papers_design_for_the_scaled_car() -> None:
    """The gains place the error poles, in 1/s: geometry does not enter them, so the
    paper's procedure for the scaled car (same poles) gives the same gains."""
    sc = scenario_from_dict({"base": "circle", "car": {"preset": "f1tenth"},
                             "scale_to_car": True}, "s.toml")
    base = get_scenario("circle")
    assert sc.gains == base.gains
    # The procedure itself: the poles of the base's gains give its gains back.
    px, py = np.roots([1.0, *base.gains.x]), np.roots([1.0, *base.gains.y])
    again = Gains.from_poles(tuple(px), tuple(py))
    np.testing.assert_allclose(again.x, base.gains.x, rtol=1e-9)
    np.testing.assert_allclose(again.y, base.gains.y, rtol=1e-9)


def test_a_preset_scales_the_base_geometry_by_the_wheelbase() -> None:
    sc = scenario_from_dict({"base": "parking", "car": {"preset": "bmw_320i"},
                             "scale_to_car": True}, "s.toml")
    car = preset("bmw_320i")
    base = get_scenario("parking")
    lam = car.L / base.params.L
    assert sc.params.L == car.L and sc.vehicle == car
    assert sc.initial.x == pytest.approx(lam * base.initial.x)
    assert sc.reference.goal == pytest.approx((lam * base.reference.goal[0],
                                               lam * base.reference.goal[1]))
    assert sc.u1 == pytest.approx(lam * base.u1)
    assert sc.policy.goal_tolerance == pytest.approx(lam * base.policy.goal_tolerance)
    fixed = scenario_from_dict({"base": "parking", "car": {"preset": "f1tenth"},
                                "scale_to_car": 1.0}, "s.toml")
    assert fixed.initial == base.initial and fixed.params.L == preset("f1tenth").L


def test_scaled_reference_derivatives_match_finite_differences() -> None:
    ref = ScaledReference(get_scenario("figure_eight").reference, 2.5, 1.7)
    t = np.linspace(0.5, 30.0, 50)
    d = ref.sample_array(t)
    for k in range(3):
        fd = (ref.sample_array(t + FD_STEP)[:, k] - ref.sample_array(t - FD_STEP)[:, k]) \
            / (2 * FD_STEP)
        np.testing.assert_allclose(fd, d[:, k + 1], rtol=FD_RTOL, atol=1e-6)
    s = ref.sample(3.0)
    np.testing.assert_array_equal([s.x, s.y, s.vx, s.vy], ref.sample_array([3.0])[0, :2].ravel())


@pytest.mark.parametrize("scale", [0.0, -1.0, float("inf"), True])
def test_bad_scales_are_refused(scale: object) -> None:
    with pytest.raises(ConfigurationError):
        scale_geometry(get_scenario("circle"), scale)  # type: ignore[arg-type]


def test_scaling_to_a_car_refuses_a_start_beyond_its_steering() -> None:
    sc = get_scenario("circle")
    tilted = sc.with_(initial=dataclasses.replace(sc.initial, psi=0.3))
    with pytest.raises(ConfigurationError, match="psi"):
        scale_to_car(tilted, CarParams(0.3, 0.2), None)
