"""The open-loop manoeuvres (carsim.manoeuvres): input sequences and the ISO metrics, on
signals whose answers are known in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from carsim.errors import ConfigurationError
from carsim.manoeuvres import (
    ManoeuvreLog,
    SteadySteer,
    StepSteer,
    steady_rows,
    step_metrics,
    understeer_gradient,
)

#: Sampling of the synthetic responses [s]: the metrics interpolate, so their error is a
#: small fraction of it.
DT = 1e-3
#: Time metrics of a sampled response against the closed form [s].
TIME_TOL = 2e-4


def _second_order(zeta: float, wn: float, t0: float, t_end: float) -> ManoeuvreLog:
    """Unit-step response of a second-order system starting at ``t0``."""
    t = np.arange(0.0, t_end, DT)
    s = np.clip(t - t0, 0.0, None)
    wd = wn * math.sqrt(1.0 - zeta * zeta)
    r = 1.0 - np.exp(-zeta * wn * s) * (np.cos(wd * s) + zeta / math.sqrt(1 - zeta ** 2)
                                         * np.sin(wd * s))
    z = np.zeros_like(t)
    return ManoeuvreLog(t, z, z + 1.0, r, z, r)


def test_inputs() -> None:
    st = StepSteer(v=10.0, delta=0.1, t_step=1.0, ramp=0.2, duration=5.0)
    assert (st.steering(0.5), st.steering(1.1), st.steering(2.0)) == pytest.approx(
        (0.0, 0.05, 0.1))
    assert st.steering_rate(1.1) == pytest.approx(0.5) and st.steering_rate(1.3) == 0.0
    assert st.t_half == pytest.approx(1.1) and st.speed(3.0) == 10.0
    ss = SteadySteer(delta=0.2, v_start=2.0, v_end=6.0, duration=40.0)
    assert ss.speed(10.0) == pytest.approx(3.0) and ss.acceleration(10.0) == pytest.approx(0.1)
    assert ss.speed(50.0) == 6.0 and ss.acceleration(50.0) == 0.0
    with pytest.raises(ConfigurationError):
        StepSteer(v=10.0, delta=0.1, t_step=1.0, ramp=0.2, duration=1.5)
    with pytest.raises(ConfigurationError):
        SteadySteer(delta=0.2, v_start=0.0, v_end=6.0, duration=40.0)


def test_step_metrics_of_a_second_order_response() -> None:
    zeta, wn = 0.4, 10.0
    st = StepSteer(v=10.0, delta=0.1, t_step=0.999, ramp=0.002, duration=6.0)
    m = step_metrics(_second_order(zeta, wn, st.t_half, 6.0), st)
    wd = wn * math.sqrt(1 - zeta ** 2)
    assert m.steady == pytest.approx(1.0, abs=1e-7)  # transient left at the tail: e^-16
    assert m.overshoot == pytest.approx(math.exp(-math.pi * zeta / math.sqrt(1 - zeta ** 2)),
                                        rel=1e-5)
    assert m.peak_time == pytest.approx(math.pi / wd, abs=TIME_TOL)
    # 90 %: solve the closed form by bisection
    lo, hi = 0.0, math.pi / wd
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        val = 1 - math.exp(-zeta * wn * mid) * (math.cos(wd * mid)
                                                 + zeta / math.sqrt(1 - zeta ** 2)
                                                 * math.sin(wd * mid))
        lo, hi = (mid, hi) if val < 0.9 else (lo, mid)
    assert m.response_time == pytest.approx(lo, abs=TIME_TOL)


def test_no_overshoot_has_no_peak_time() -> None:
    st = StepSteer(v=10.0, delta=0.1, t_step=0.999, ramp=0.002, duration=6.0)
    m = step_metrics(_second_order(0.9999, 10.0, st.t_half, 6.0), st)
    assert math.isnan(m.peak_time) and m.overshoot < 1e-3


def test_understeer_gradient_and_rows_of_a_linear_car() -> None:
    """Fixed steer delta: 1/R = (delta - K a_y) / L, so the fit must return K."""
    L, delta, K = 2.5, 0.1, 0.002
    a = np.linspace(0.05, 9.0, 400)
    R = L / (delta - K * a)
    v = np.sqrt(a * R)
    r = v / R
    beta = 0.01 - 0.001 * a
    log = ManoeuvreLog(np.arange(a.size) * 0.1, np.full_like(a, delta), v, r, beta, a)
    assert understeer_gradient(log, L, 4.0) == pytest.approx(K, rel=1e-9)
    rows = steady_rows(log, 1.0, (0.3, 0.5, 1.2))
    target = 0.3 * 9.81
    assert rows[0].a_y == pytest.approx(target)
    assert rows[0].beta == pytest.approx(0.01 - 0.001 * target, rel=1e-6)
    assert rows[1].yaw_rate == pytest.approx(
        math.sqrt(0.5 * 9.81 * (delta - K * 0.5 * 9.81) / L), rel=1e-4)
    assert math.isnan(rows[2].yaw_rate)  # beyond the log's largest a_y
