"""The tracking controller: gains, the law, the sampled-data form and the singularity policy."""

import math

import numpy as np
import pytest

from carsim.controller import (
    PAPER_CIRCLE_GAINS,
    PAPER_PARKING_GAINS,
    DFLController,
    Gains,
    SingularityPolicy,
)
from carsim.errors import ConfigurationError, ControllerSingularityError
from carsim.flatness import third_derivatives, z_coordinates
from carsim.kinematics import CarParams
from carsim.plant import Measurement
from carsim.references import CircleReference, ParkingReference, Reference, RefSample

#: Coefficients computed from poles in floating point: a few ulps.
POLES_RTOL = 1e-12
#: Exact compensator update vs the profile it hands out: a few ulps.
PROFILE_RTOL = 1e-12


def test_paper_gains_match_their_poles() -> None:
    g = Gains.from_poles((-0.1, -0.2, -0.3), (-0.2, -0.3, -0.4))
    np.testing.assert_allclose(g.x, PAPER_PARKING_GAINS.x, rtol=POLES_RTOL)
    np.testing.assert_allclose(g.y, PAPER_PARKING_GAINS.y, rtol=POLES_RTOL)
    g = Gains.from_poles((-0.1,) * 3, (-0.1,) * 3)
    np.testing.assert_allclose(g.x, PAPER_CIRCLE_GAINS.x, rtol=POLES_RTOL)


def test_complex_conjugate_poles_are_accepted() -> None:
    g = Gains.from_poles((-1 + 1j, -1 - 1j, -2), (-1, -1, -1))
    np.testing.assert_allclose(g.x, (4.0, 6.0, 4.0), rtol=POLES_RTOL)


@pytest.mark.parametrize("coeffs", [(0.6, 0.11, -0.006), (-0.3, 0.03, 0.001), (0.1, 0.1, 0.5)])
def test_non_hurwitz_gains_name_the_polynomial_and_its_roots(coeffs) -> None:
    with pytest.raises(ConfigurationError, match=r"x gains.*not Hurwitz; its roots are \["):
        Gains(x=coeffs, y=(0.9, 0.26, 0.024))


@pytest.mark.parametrize(("poles", "match"), [
    ((-0.1, 0.2, -0.3), "negative real parts"), ((-0.1, -0.2), "exactly 3"),
    ((-1 + 1j, -1, -2), "conjugate pairs"), ((-0.1, float("nan"), -0.3), "finite"),
])
def test_bad_poles_are_rejected(poles, match: str) -> None:
    with pytest.raises(ConfigurationError, match=match):
        Gains.from_poles(poles, (-1, -1, -1))


def test_non_finite_gains_are_rejected() -> None:
    with pytest.raises(ConfigurationError, match="finite"):
        Gains(x=(0.6, float("inf"), 0.006), y=(0.9, 0.26, 0.024))


def _controller(**kw) -> DFLController:
    return DFLController(CarParams(), PAPER_PARKING_GAINS,
                         ParkingReference(x0=1.0, y0=10.0), **kw)


def test_zero_initial_speed_is_rejected_with_advice() -> None:
    c = _controller()
    with pytest.raises(ConfigurationError, match=r"singular at u1 = 0.*Start moving"):
        c.reset(Measurement(0.0, 1.0, 10.0, 0.0, 0.0), u1=0.0)


def test_initial_steering_at_the_limit_is_rejected() -> None:
    c = _controller()
    with pytest.raises(ConfigurationError, match="outside the open interval"):
        c.reset(Measurement(0.0, 1.0, 10.0, 0.0, math.pi / 3), u1=0.4)


def test_reference_without_derivatives_is_rejected() -> None:
    class PositionOnly(Reference):
        name = "position_only"

        def sample(self, t: float) -> RefSample:
            return RefSample(t, t, 0.0, 1.0, 0.0, 0.0, 0.0, float("nan"), float("nan"))

        def _sample_array(self, t):
            raise NotImplementedError

        def describe(self) -> str:
            return "position only"

        @classmethod
        def example(cls):
            return cls()

    with pytest.raises(ConfigurationError, match=r"lacks finite derivatives \['jx', 'jy'\]"):
        DFLController(CarParams(), PAPER_PARKING_GAINS, PositionOnly())
    with pytest.raises(ConfigurationError, match="must be a carsim.references.Reference"):
        DFLController(CarParams(), PAPER_PARKING_GAINS, object())  # type: ignore[arg-type]


def test_law_imposes_the_linear_error_dynamics() -> None:
    """At any state, (19) with the law's mu equals v of (26): the error obeys (28)."""
    ref = CircleReference()
    c = DFLController(CarParams(), PAPER_CIRCLE_GAINS, ref)
    rng = np.random.default_rng(1)
    for _ in range(50):
        t, x, y, th, w, p1 = rng.normal(size=6) * (10, 5, 5, 2, 0.5, 0.1)
        u1 = rng.uniform(0.2, 1.0) * rng.choice((-1, 1))
        mu1, mu2 = c.law(t, x, y, th, w, u1, p1)
        j = third_derivatives(th, w, u1, p1, mu1, mu2, c.params)
        d1x, d2x, d1y, d2y = z_coordinates(th, w, u1, p1, c.params)
        r = ref.sample(t)
        l2, l1, l0 = c.gains.x
        v1 = r.jx - l2 * (d2x - r.ax) - l1 * (d1x - r.vx) - l0 * (x - r.x)
        v2 = r.jy - l2 * (d2y - r.ay) - l1 * (d1y - r.vy) - l0 * (y - r.y)
        assert j == pytest.approx((v1, v2), rel=1e-9, abs=1e-12)


def test_update_integrates_the_compensator_exactly_and_returns_its_profile() -> None:
    c = _controller()
    c.reset(Measurement(0.0, 1.0, 10.0, 0.0, 0.1), u1=0.4, p1=0.05)
    T = 0.01
    cmd = c.update(Measurement(0.0, 1.0, 10.0, 0.0, 0.1), T)
    assert cmd.speed(0.0) == 0.4
    assert c.state.u1 == pytest.approx(cmd.speed(T), rel=PROFILE_RTOL)
    assert c.state.p1 == pytest.approx(0.05 + cmd.mu1 * T, rel=PROFILE_RTOL)
    assert math.tanh(c.state.w) * c.params.M == pytest.approx(cmd.steering(T), rel=PROFILE_RTOL)
    assert cmd.steering(0.0) == pytest.approx(0.1, rel=PROFILE_RTOL)


def test_measured_w_source_follows_the_measured_steering() -> None:
    c = _controller(w_source="measured")
    c.reset(Measurement(0.0, 1.0, 10.0, 0.0, 0.0), u1=0.4)
    cmd = c.update(Measurement(0.0, 1.0, 10.0, 0.0, 0.3), 0.01)
    assert cmd.steering(0.0) == pytest.approx(0.3, rel=1e-12)
    # a measured psi at or beyond the limit (possible in physics) is a typed error, never NaN
    with pytest.raises(ControllerSingularityError, match="steering_limit"):
        c.update(Measurement(0.01, 1.0, 10.0, 0.0, 1.2), 0.01)


def test_zero_speed_away_from_goal_raises_typed_error() -> None:
    c = _controller()
    c.reset(Measurement(0.0, 1.0, 10.0, 0.0, 0.0), u1=0.4)
    with pytest.raises(ControllerSingularityError) as info:
        c.law(3.0, 1.0, 5.0, 0.2, 0.1, 1e-9, 0.0)
    err = info.value
    assert err.cause == "speed" and err.t == 3.0
    assert err.state["u1"] == 1e-9 and "coast" in str(err)


def test_zero_speed_at_the_goal_parks_and_stays_parked() -> None:
    c = _controller()
    c.reset(Measurement(0.0, 1.0, 10.0, 0.0, 0.0), u1=0.4)
    assert c.law(90.0, 1e-4, -2e-4, -math.pi, 0.0, 1e-8, 0.0) == (0.0, 0.0)
    assert c.stopped and c.events[0].kind == "parked"
    cmd = c.update(Measurement(90.01, 1e-4, -2e-4, -math.pi, 0.0), 0.01)
    assert (cmd.u1, cmd.p1, cmd.mu1, cmd.mu2) == (0.0, 0.0, 0.0, 0.0)


def test_coast_policy_freezes_steering_through_zero_speed() -> None:
    c = _controller(policy=SingularityPolicy(min_speed=0.01, on_zero_speed="coast"))
    c.reset(Measurement(0.0, 1.0, 10.0, 0.0, 0.0), u1=0.4)
    mu1, mu2 = c.law(3.0, 1.0, 5.0, 0.2, 0.1, 1e-3, 0.0)
    assert mu2 == 0.0 and math.isfinite(mu1) and c.coasting
    c.law(3.5, 1.0, 5.0, 0.2, 0.1, -0.02, 0.0)
    assert not c.coasting
    assert [e.kind for e in c.events] == ["coast_start", "coast_end"]


def test_steering_limit_raises_typed_error() -> None:
    c = _controller()
    c.reset(Measurement(0.0, 1.0, 10.0, 0.0, 0.0), u1=0.4)
    with pytest.raises(ControllerSingularityError, match="steering_limit") as info:
        c.law(1.0, 1.0, 10.0, 0.0, 20.0, 0.4, 0.0)
    assert info.value.cause == "steering_limit"


@pytest.mark.parametrize(("kw", "match"), [
    ({"min_speed": 0.0}, "min_speed"), ({"on_zero_speed": "ignore"}, "on_zero_speed"),
    ({"steering_margin": 1.5}, "steering_margin"), ({"goal_tolerance": float("nan")}, "finite"),
])
def test_bad_policy_is_rejected(kw, match: str) -> None:
    with pytest.raises(ConfigurationError, match=match):
        SingularityPolicy(**kw)
