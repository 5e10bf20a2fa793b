"""Numerical checks of the paper's Propositions 1-3 (carsim.theory against carsim.flatness)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from carsim import theory
from carsim.flatness import (
    decoupling_matrix,
    drift_terms,
    extended_rhs,
    third_derivatives,
    z_coordinates,
)
from carsim.kinematics import CarParams, beta, eta1, model11_rhs

# ---- tolerances (each with its reason) ------------------------------------------------------

#: Random states per parameter set for Prop. 1 (at least 1000, to sample the state space densely).
N_STATES = 1000
#: Rank threshold on singular values of (9): far below the measured minimum (0.4 at L = 2.5).
RANK_TOL = 1e-9
#: Floor the smallest singular value of (9) must stay above: 1/4 of the least measured (0.4).
SIGMA_MIN_FLOOR = 0.1
#: FD step for single-level brackets: O(h^2) ~ 1e-12 truncation, O(eps/h) ~ 1e-10 round-off.
H_BRACKET = 1e-6
#: Single-level FD bracket vs (7)/(8), relative to |bracket|_inf: measured <= 1e-9.
BRACKET_FD_RTOL = 1e-7
#: FD step when both levels of (8) are finite differences: round-off eps/h^2 ~ 1e-8.
H_NESTED = 1e-4
#: Fully nested FD of (8), relative: measured <= 3e-7 (sec^2 psi up to 34 at M = 1.4).
NESTED_FD_RTOL = 1e-5
#: Closed-form det of (9) vs numpy det, relative: both are O(1)-conditioned, round-off only.
DET_RTOL = 1e-12
#: Rank threshold for the 2x2 static decoupling matrix (16), whose entries are O(1).
STATIC_RANK_TOL = 1e-12
#: FD step for d(eta1)/dw: O(h^2) truncation ~ 1e-12, round-off ~ 1e-10.
H_BETA = 1e-6
#: beta vs FD of eta1, relative: round-off eps/h dominates, ~ 1e-10.
BETA_FD_RTOL = 1e-7
#: FD step of the nested Lie derivatives (order <= 3): eps/h^3 ~ 1e-7, h^2 ~ 1e-6.
H_LIE = 1e-3
#: Nested-FD Lie derivatives vs z/a/rho formulas, relative to max(1, |value|): measured <= 1e-6.
LIE_FD_RTOL = 1e-4
#: |L_b L_f^k y| below this counts as zero in the relative-degree search (noise ~ 1e-7).
ZERO_TOL = 1e-5
#: det rho closed form vs numpy det of decoupling_matrix: pure round-off.
RHO_DET_RTOL = 1e-12
#: z2, z5 vs first central FD of x(t), y(t), h = 1e-4 s [m/s]: measured 3.3e-8.
Z_VEL_TOL = 1e-6
#: z3, z6 vs second central FD of x(t), y(t), h = 2e-3 s [m/s^2]: measured 1.6e-5 (h^2).
Z_ACC_TOL = 2e-4
#: z3, z6 vs first FD of z2, z5 along the trajectory, h = 1e-4 s [m/s^2]: measured 8e-8.
Z_ACC_FROM_VEL_TOL = 2e-6
#: (19) vs first FD of z3, z6 along the trajectory, h = 1e-4 s [m/s^3]: measured 2.1e-7.
JERK_TOL = 5e-6

PARAM_SETS = [
    CarParams(L=1.0, M=math.pi / 3),  # the paper's
    CarParams(L=0.5, M=1.4),  # short car, steering close to pi/2
    CarParams(L=2.5, M=0.3),  # long car, small steering range
]
PARAM_IDS = ["paper_L1_Mpi3", "L0.5_M1.4", "L2.5_M0.3"]


def _random_configurations(rng: np.random.Generator, n: int, M: float) -> np.ndarray:
    """n configurations (x, y, theta, psi) with |psi| < M, theta over several turns."""
    return np.column_stack([
        rng.uniform(-10.0, 10.0, n),
        rng.uniform(-10.0, 10.0, n),
        rng.uniform(-4 * math.pi, 4 * math.pi, n),
        rng.uniform(-M, M, n),
    ])


def _random_extended_states(rng: np.random.Generator, n: int) -> np.ndarray:
    """n extended states (x, y, theta, w, u1, p1) with |u1| in [0.2, 3] m/s, both signs."""
    speed = rng.uniform(0.2, 3.0, n) * rng.choice([-1.0, 1.0], n)
    return np.column_stack([
        rng.uniform(-5.0, 5.0, n),
        rng.uniform(-5.0, 5.0, n),
        rng.uniform(-math.pi, math.pi, n),
        rng.uniform(-2.0, 2.0, n),
        speed,
        rng.uniform(-1.0, 1.0, n),
    ])


def _rho(s: np.ndarray, params: CarParams) -> np.ndarray:
    return np.array(decoupling_matrix(s[2], s[3], s[4], params)).reshape(2, 2)


# ---- Prop. 1 --------------------------------------------------------------------------------


@pytest.mark.parametrize("params", PARAM_SETS, ids=PARAM_IDS)
def test_prop1_full_rank_with_min_singular_value(params: CarParams) -> None:
    rng = np.random.default_rng(20240601)
    qs = _random_configurations(rng, N_STATES, params.M)
    sigma_min = np.inf
    for q in qs:
        assert theory.controllability_rank(q, params, RANK_TOL) == 4, q
        sv = np.linalg.svd(theory.controllability_matrix(q, params), compute_uv=False)
        sigma_min = min(sigma_min, float(sv[-1]))
    print(f"\nProp. 1 {params}: min singular value over {N_STATES} states = {sigma_min:.6g}")
    assert sigma_min > SIGMA_MIN_FLOOR


@pytest.mark.parametrize("params", PARAM_SETS, ids=PARAM_IDS)
@pytest.mark.slow
def test_prop1_brackets_match_finite_differences(params: CarParams) -> None:
    rng = np.random.default_rng(7)
    qs = _random_configurations(rng, N_STATES, params.M)

    def f1(z: np.ndarray) -> np.ndarray:
        return theory.g1(z, params)

    def b12(z: np.ndarray) -> np.ndarray:
        return theory.bracket_g1_g2(z, params)

    worst7 = worst8 = 0.0
    for q in qs:
        a7, a8 = theory.lie_bracket_analytic(q, params)
        n7 = theory.lie_bracket_numeric(f1, theory.g2, q, H_BRACKET)
        n8 = theory.lie_bracket_numeric(b12, f1, q, H_BRACKET)
        worst7 = max(worst7, float(np.max(np.abs(a7 - n7)) / np.max(np.abs(a7))))
        worst8 = max(worst8, float(np.max(np.abs(a8 - n8)) / np.max(np.abs(a8))))
    print(f"\nbracket FD rel. error: (7) {worst7:.2e}, (8) {worst8:.2e}")
    assert worst7 < BRACKET_FD_RTOL
    assert worst8 < BRACKET_FD_RTOL


@pytest.mark.parametrize("params", PARAM_SETS, ids=PARAM_IDS)
def test_prop1_fully_numeric_double_bracket(params: CarParams) -> None:
    """(8) with no analytic input at all: FD of an FD bracket (fewer states: cost ~ n^3)."""
    rng = np.random.default_rng(11)

    def f1(z: np.ndarray) -> np.ndarray:
        return theory.g1(z, params)

    def b12_fd(z: np.ndarray) -> np.ndarray:
        return theory.lie_bracket_numeric(f1, theory.g2, z, H_NESTED)

    worst = 0.0
    for q in _random_configurations(rng, 100, params.M):
        a8 = theory.bracket_g1g2_g1(q, params)
        n8 = theory.lie_bracket_numeric(b12_fd, f1, q, H_NESTED)
        worst = max(worst, float(np.max(np.abs(a8 - n8)) / np.max(np.abs(a8))))
    assert worst < NESTED_FD_RTOL


def test_prop1_bracket_convention_signs() -> None:
    """The paper's signs of (7) hold with [f, g] = Dg f - Df g; the opposite flips (7) only."""
    p = CarParams()
    q = np.array([0.3, -1.0, 0.7, 0.4])

    def f1(z: np.ndarray) -> np.ndarray:
        return theory.g1(z, p)

    sec2 = 1.0 / math.cos(q[3]) ** 2
    b12 = theory.lie_bracket_numeric(f1, theory.g2, q, H_BRACKET)
    assert b12[2] == pytest.approx(-sec2 / p.L, rel=BRACKET_FD_RTOL)
    opposite = theory.lie_bracket_numeric(theory.g2, f1, q, H_BRACKET)  # = -[g1, g2]
    assert opposite[2] == pytest.approx(+sec2 / p.L, rel=BRACKET_FD_RTOL)
    # (8) in the opposite convention: [[g1,g2]', g1]' = -[-[g1,g2], g1] = [[g1,g2], g1].
    b121_opp = theory.lie_bracket_numeric(f1, lambda z: -theory.bracket_g1_g2(z, p), q, H_BRACKET)
    np.testing.assert_allclose(b121_opp, theory.bracket_g1g2_g1(q, p), rtol=0,
                               atol=BRACKET_FD_RTOL * sec2)


@pytest.mark.parametrize("params", PARAM_SETS, ids=PARAM_IDS)
def test_prop1_closed_form_determinant(params: CarParams) -> None:
    rng = np.random.default_rng(3)
    for q in _random_configurations(rng, N_STATES, params.M):
        d = theory.controllability_det(q, params)
        assert d == pytest.approx(-1.0 / (math.cos(q[3]) ** 4 * params.L**2), rel=DET_RTOL)
        assert np.linalg.det(theory.controllability_matrix(q, params)) == pytest.approx(d,
                                                                                   rel=DET_RTOL)
        assert abs(d) >= 1.0 / params.L**2 * (1.0 - DET_RTOL)


def test_prop1_vector_fields_match_model2() -> None:
    """g1 u1 + g2 u2 reproduces the right-hand side of model (2)."""
    from carsim.kinematics import model2_rhs

    p = CarParams(L=1.7)
    q = np.array([1.0, 2.0, -0.4, 0.6])
    np.testing.assert_allclose(theory.g1(q, p) * 0.8 + theory.g2(q) * -0.3,
                               model2_rhs(tuple(q), 0.8, -0.3, p), rtol=1e-15, atol=0)


# ---- Prop. 2 --------------------------------------------------------------------------------


def test_prop2_static_decoupling_rank_one() -> None:
    rng = np.random.default_rng(5)
    p = CarParams()
    for theta in rng.uniform(-4 * math.pi, 4 * math.pi, 500):
        assert theory.static_decoupling_rank(theta, STATIC_RANK_TOL) == 1
        # (16) is the Jacobian of (x_dot, y_dot) of model (11) w.r.t. (u1, mu2).
        s = (0.0, 0.0, theta, 0.3)

        def first_derivs(u: np.ndarray, s: tuple[float, ...] = s) -> np.ndarray:
            return np.array(model11_rhs(s, u[0], u[1], p)[:2])

        J = theory.jacobian_fd(first_derivs, np.array([0.7, 0.2]), H_BETA)
        np.testing.assert_allclose(J, theory.static_decoupling_matrix(theta), rtol=0,
                                   atol=BETA_FD_RTOL)


# ---- Prop. 3: pointwise -----------------------------------------------------------------------


@pytest.mark.parametrize("params", PARAM_SETS, ids=PARAM_IDS)
def test_prop3_beta_is_derivative_of_eta1(params: CarParams) -> None:
    for w in np.linspace(-3.0, 3.0, 61):
        fd = theory.jacobian_fd(lambda v: eta1(float(v[0]), params), np.array([w]), H_BETA)[0, 0]
        assert beta(w, params) == pytest.approx(fd, rel=BETA_FD_RTOL)


def test_prop3_extended_rhs_matches_independent_fields() -> None:
    rng = np.random.default_rng(13)
    p = CarParams()
    b1, b2 = theory.extended_input_fields()
    for s in _random_extended_states(rng, 50):
        mu1, mu2 = rng.normal(size=2)
        np.testing.assert_allclose(extended_rhs(tuple(s), mu1, mu2, p),
                                   theory.extended_drift(s, p) + b1 * mu1 + b2 * mu2,
                                   rtol=1e-14, atol=1e-14)


@pytest.mark.slow
def test_prop3_relative_degree_and_linearizing_terms() -> None:
    """Nested FD Lie derivatives of x, y (from the model alone) vs (20), (23), (24)."""
    rng = np.random.default_rng(17)
    p = CarParams()

    def f(z: np.ndarray) -> np.ndarray:
        return theory.extended_drift(z, p)

    worst = 0.0
    for s in _random_extended_states(rng, 12):
        res = theory.relative_degree_numeric(s, p, h=H_LIE, tol=ZERO_TOL)
        assert res.degrees == (3, 3)
        assert res.total == 6
        assert res.lower_order_max < ZERO_TOL
        rho = _rho(s, p)
        np.testing.assert_allclose(res.rho, rho, rtol=0,
                                   atol=LIE_FD_RTOL * max(1.0, np.abs(rho).max()))
        assert abs(np.linalg.det(res.rho)) > 0.0
        z2, z3, z5, z6 = z_coordinates(s[2], s[3], s[4], s[5], p)
        a1, a2 = drift_terms(s[2], s[3], s[4], s[5], p)
        numeric = {
            "z2": (theory.iterated_lie_derivative(theory.flat_output(0), f, 1, H_LIE)(s), z2),
            "z3": (theory.iterated_lie_derivative(theory.flat_output(0), f, 2, H_LIE)(s), z3),
            "z5": (theory.iterated_lie_derivative(theory.flat_output(1), f, 1, H_LIE)(s), z5),
            "z6": (theory.iterated_lie_derivative(theory.flat_output(1), f, 2, H_LIE)(s), z6),
            "a1": (theory.iterated_lie_derivative(theory.flat_output(0), f, 3, H_LIE)(s), a1),
            "a2": (theory.iterated_lie_derivative(theory.flat_output(1), f, 3, H_LIE)(s), a2),
        }
        for name, (num, ana) in numeric.items():
            err = abs(num - ana) / max(1.0, abs(ana))
            worst = max(worst, err)
            assert err < LIE_FD_RTOL, (name, s, num, ana)
    print(f"\nnested-FD Lie derivatives: max rel. error {worst:.2e}")


@pytest.mark.parametrize("params", PARAM_SETS, ids=PARAM_IDS)
def test_prop3_decoupling_determinant(params: CarParams) -> None:
    rng = np.random.default_rng(19)
    for s in _random_extended_states(rng, 500):
        d = theory.decoupling_det(s[3], s[4], params)
        assert np.linalg.det(_rho(s, params)) == pytest.approx(d, rel=RHO_DET_RTOL)
        assert d == pytest.approx(beta(s[3], params) * s[4] ** 2, rel=RHO_DET_RTOL)
        assert d > 0.0  # u1 != 0 here: rho nonsingular


def test_prop3_rho_singular_at_zero_speed_and_steering_limit() -> None:
    p = CarParams()
    s = np.array([0.0, 0.0, 0.3, 0.5, 0.0, 0.4])
    assert theory.decoupling_det(s[3], 0.0, p) == 0.0
    assert np.linalg.matrix_rank(_rho(s, p), tol=STATIC_RANK_TOL) == 1
    res = theory.relative_degree_numeric(s, p, h=H_LIE, tol=ZERO_TOL)
    assert abs(np.linalg.det(res.rho)) < ZERO_TOL  # mu2 has dropped out of the third derivs
    assert np.linalg.matrix_rank(res.rho, tol=ZERO_TOL) == 1
    # beta -> 0 as |w| -> inf: det rho -> 0 even at speed (steering pressed on its limit).
    dets = [theory.decoupling_det(w, 1.0, p) for w in (0.0, 2.0, 5.0, 10.0, 20.0)]
    assert all(a > b for a, b in zip(dets, dets[1:], strict=False))
    assert dets[-1] < 1e-15


# ---- Prop. 3: along a trajectory -------------------------------------------------------------


@pytest.fixture(scope="module")
def trajectory() -> theory.ExtendedTrajectory:
    def mu1(t: float) -> float:
        return 0.05 * math.sin(0.3 * t)

    def mu2(t: float) -> float:
        return 0.2 * math.cos(0.5 * t)

    s0 = np.array([0.0, 0.0, 0.0, 0.2, 0.5, 0.0])  # x, y, theta, w, u1, p1
    return theory.simulate_extended(s0, mu1, mu2, (0.0, 20.0), CarParams())


def test_prop3_trajectory_derivatives_match_fd(trajectory: theory.ExtendedTrajectory) -> None:
    times = np.linspace(0.1, 19.9, 200)
    res = theory.flatness_fd_residuals(trajectory, times)
    worst = {k: float(np.max(np.abs(v))) for k, v in res.items()}
    print("\nmax |analytic - FD| along trajectory: "
          + ", ".join(f"{k} {v:.2e}" for k, v in worst.items()))
    assert worst["z2"] < Z_VEL_TOL and worst["z5"] < Z_VEL_TOL
    assert worst["z3"] < Z_ACC_TOL and worst["z6"] < Z_ACC_TOL
    assert worst["z3_from_z2"] < Z_ACC_FROM_VEL_TOL and worst["z6_from_z5"] < Z_ACC_FROM_VEL_TOL
    assert worst["x3"] < JERK_TOL and worst["y3"] < JERK_TOL


def test_prop3_trajectory_is_not_trivial(trajectory: theory.ExtendedTrajectory) -> None:
    """The checks above mean something only if every term of (19) is exercised."""
    p = trajectory.params
    terms = []
    for t in np.linspace(0.0, 20.0, 101):
        _, _, th, w, u1, p1 = trajectory(t)
        e = eta1(w, p)
        terms.append((abs(e * e * u1**3), abs(3 * e * u1 * p1), abs(beta(w, p) * u1**2
                      * trajectory.mu2(t)), abs(trajectory.mu1(t))))
    peak = np.max(np.array(terms), axis=0)
    assert np.all(peak > 100 * JERK_TOL), peak
    x3, y3 = third_derivatives(*trajectory(7.0)[2:], trajectory.mu1(7.0), trajectory.mu2(7.0), p)
    assert math.hypot(x3, y3) > 100 * JERK_TOL
    _, _, th, w, u1, _ = trajectory(7.0)
    assert abs(u1) > 0.5 and abs(np.linalg.det(_rho(trajectory(7.0), p))) > 0.1


def test_trajectory_rejects_times_outside(trajectory: theory.ExtendedTrajectory) -> None:
    from carsim.errors import ConfigurationError

    with pytest.raises(ConfigurationError):
        trajectory(25.0)
