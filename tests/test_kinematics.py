"""Model (2), model (11) and the steering map psi = M tanh(w)."""

import math

import numpy as np
import pytest

from carsim.errors import ConfigurationError
from carsim.kinematics import (
    CarParams,
    CarState,
    eta1,
    model2_rhs,
    model11_rhs,
    steering_from_w,
    w_from_steering,
)

#: Round trip through tanh/artanh loses a few ulps, more near the limit.
ROUNDTRIP_ATOL = 1e-12


def test_defaults_are_the_papers() -> None:
    p = CarParams()
    assert p.L == 1.0
    assert math.pi / 3 == p.M


@pytest.mark.parametrize("psi", np.linspace(-0.999, 0.999, 21) * math.pi / 3)
def test_steering_map_round_trip(psi: float) -> None:
    M = math.pi / 3
    assert steering_from_w(w_from_steering(psi, M), M) == pytest.approx(psi, abs=ROUNDTRIP_ATOL)


@pytest.mark.parametrize("w", [-50.0, -5.0, 0.0, 3.0, 50.0])
def test_steering_never_reaches_the_limit_for_finite_w(w: float) -> None:
    M = math.pi / 3
    assert abs(steering_from_w(w, M)) <= M
    assert abs(steering_from_w(min(abs(w), 18.0), M)) < M  # strict where float can tell


@pytest.mark.parametrize("psi", [math.pi / 3, -math.pi / 3, 1.2, float("nan"), float("inf")])
def test_inverse_map_rejects_psi_outside_open_interval(psi: float) -> None:
    with pytest.raises(ConfigurationError, match="psi"):
        w_from_steering(psi, math.pi / 3)


@pytest.mark.parametrize(("L", "M", "match"), [
    (0.0, 1.0, "wheelbase"), (-1.0, 1.0, "wheelbase"), (1.0, 0.0, "steering limit"),
    (1.0, math.pi / 2, "steering limit"), (1.0, 2.0, "steering limit"),
    (float("nan"), 1.0, "finite"), (1.0, float("inf"), "finite"), ("1", 1.0, "finite"),
])
def test_bad_params_are_rejected(L: float, M: float, match: str) -> None:
    with pytest.raises(ConfigurationError, match=match):
        CarParams(L=L, M=M)


def test_state_rejects_non_finite() -> None:
    with pytest.raises(ConfigurationError, match="theta"):
        CarState(0.0, 0.0, float("nan"), 0.0)


def test_model11_equals_model2_under_the_change_of_coordinates() -> None:
    p = CarParams(L=1.3, M=1.0)
    rng = np.random.default_rng(0)
    for _ in range(100):
        x, y, th, w, u1, mu2 = rng.normal(size=6)
        psi = steering_from_w(w, p.M)
        u2 = p.M * mu2 / math.cosh(w) ** 2  # (10)
        d2 = model2_rhs((x, y, th, psi), u1, u2, p)
        d11 = model11_rhs((x, y, th, w), u1, mu2, p)
        assert d2[:3] == pytest.approx(d11[:3], rel=1e-12, abs=1e-15)
        assert d2[3] == pytest.approx(p.M / math.cosh(w) ** 2 * d11[3], rel=1e-12, abs=1e-15)
        assert eta1(w, p) == pytest.approx(math.tan(psi) / p.L, rel=1e-12, abs=1e-15)
