"""Numerical checks of the paper's Propositions 1-3.

This module is *not* on the closed-loop hot path: it uses numpy arrays and scipy freely.
It provides

* the vector fields ``g1, g2`` of the driftless model (4) and their Lie brackets (7)-(8),
  by hand and by central finite differences, with the controllability matrix (9) and its
  closed-form determinant (Prop. 1);
* the static decoupling matrix (16) of Prop. 2;
* for Prop. 3, the extended system ``(x, y, theta, w, u1, p1)`` as numpy vector fields,
  Lie derivatives by finite differences (so the relative degree, ``a(x)`` and ``rho(x)`` can
  be recomputed independently of :mod:`carsim.flatness`), a high-accuracy integrator of
  :func:`carsim.flatness.extended_rhs` returning a callable trajectory, and central
  finite-difference time derivatives along it.

Lie bracket convention
----------------------
Throughout, ``[f, g] = (dg/dq) f - (df/dq) g``. With this convention the hand-derived brackets
are exactly the paper's (7) ``[g1, g2] = (0, 0, -sec^2(psi)/L, 0)`` and (8)
``[[g1, g2], g1] = (sec^2(psi) sin(theta)/L, -sec^2(psi) cos(theta)/L, 0, 0)``. With the
opposite convention ``[f, g]' = (df/dq) g - (dg/dq) f = -[f, g]``, (7) changes sign while (8)
does not (two sign flips cancel), so the paper's signs pin the convention down through (7).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from carsim.errors import ConfigurationError, SimulationError
from carsim.flatness import extended_rhs, third_derivatives, z_coordinates
from carsim.kinematics import CarParams, beta

FloatArray = NDArray[np.float64]
VectorField = Callable[[FloatArray], FloatArray]
ScalarField = Callable[[FloatArray], float]

#: Relative tolerance of the reference integration of the extended system (per the design).
RTOL_IVP = 1e-11
#: Absolute tolerance of the reference integration of the extended system.
ATOL_IVP = 1e-12

# Indices in the extended state (x, y, theta, w, u1, p1).
_X, _Y, _TH, _W, _U1, _P1 = range(6)


# --------------------------------------------------------------------------------------------
# Prop. 1: model (4), brackets (7)-(8), controllability (9)
# --------------------------------------------------------------------------------------------


def g1(q: FloatArray, params: CarParams) -> FloatArray:
    """Drive vector field of (4): ``g1(q) = (cos theta, sin theta, tan(psi)/L, 0)``.

    Parameters
    ----------
    q : array_like, shape (4,)
        Configuration ``(x, y, theta, psi)`` [m, m, rad, rad].
    params : CarParams
        Wheelbase ``L`` [m] is used.

    Returns
    -------
    ndarray, shape (4,)
        State velocity per unit drive speed ``u1`` [1, 1, 1/m, 0].
    """
    _, _, th, psi = np.asarray(q, dtype=float)
    return np.array([np.cos(th), np.sin(th), np.tan(psi) / params.L, 0.0])


def g2(q: FloatArray) -> FloatArray:
    """Steering vector field of (4): ``g2 = (0, 0, 0, 1)`` (constant).

    Parameters
    ----------
    q : array_like, shape (4,)
        Configuration ``(x, y, theta, psi)``; unused, kept for a uniform signature.

    Returns
    -------
    ndarray, shape (4,)
        State velocity per unit steering rate ``u2`` [dimensionless].
    """
    del q
    return np.array([0.0, 0.0, 0.0, 1.0])


def bracket_g1_g2(q: FloatArray, params: CarParams) -> FloatArray:
    """Hand-derived ``[g1, g2] = (0, 0, -sec^2(psi)/L, 0)``, eq. (7).

    Derivation: ``g2`` is constant, so ``[g1, g2] = -(dg1/dq) g2 = -dg1/dpsi``.

    Parameters
    ----------
    q : array_like, shape (4,)
        Configuration ``(x, y, theta, psi)`` [m, m, rad, rad].
    params : CarParams
        Wheelbase ``L`` [m].

    Returns
    -------
    ndarray, shape (4,)
        [1/m] in the theta component, zero elsewhere.
    """
    psi = float(np.asarray(q, dtype=float)[3])
    sec2 = 1.0 / math.cos(psi) ** 2
    return np.array([0.0, 0.0, -sec2 / params.L, 0.0])


def bracket_g1g2_g1(q: FloatArray, params: CarParams) -> FloatArray:
    """Hand-derived ``[[g1, g2], g1] = (sec^2(psi) sin(theta)/L, -sec^2(psi) cos(theta)/L, 0, 0)``.

    Eq. (8). Derivation: with ``b = [g1, g2]``, ``[b, g1] = (dg1/dq) b - (db/dq) g1``;
    ``b`` depends on ``psi`` only and ``g1`` has zero ``psi`` component, so the second term
    vanishes, and ``(dg1/dq) b = -(sec^2(psi)/L) dg1/dtheta
    = -(sec^2(psi)/L) (-sin theta, cos theta, 0, 0)``.

    Parameters
    ----------
    q : array_like, shape (4,)
        Configuration ``(x, y, theta, psi)`` [m, m, rad, rad].
    params : CarParams
        Wheelbase ``L`` [m].

    Returns
    -------
    ndarray, shape (4,)
        [1/m] in the x and y components, zero elsewhere.
    """
    _, _, th, psi = np.asarray(q, dtype=float)
    k = 1.0 / (math.cos(psi) ** 2 * params.L)
    return np.array([k * math.sin(th), -k * math.cos(th), 0.0, 0.0])


def lie_bracket_analytic(q: FloatArray, params: CarParams) -> tuple[FloatArray, FloatArray]:
    """Both hand-derived brackets ``([g1, g2], [[g1, g2], g1])`` of (7)-(8).

    Convention ``[f, g] = (dg/dq) f - (df/dq) g`` (see the module docstring).

    Returns
    -------
    (ndarray shape (4,), ndarray shape (4,))
    """
    return bracket_g1_g2(q, params), bracket_g1g2_g1(q, params)


def jacobian_fd(f: VectorField, q: FloatArray, h: float) -> FloatArray:
    """Central finite-difference Jacobian ``J[i, j] = d f_i / d q_j``.

    Parameters
    ----------
    f : callable, ndarray shape (n,) -> array_like shape (m,) (or a scalar, m = 1)
        The map to differentiate.
    q : array_like, shape (n,)
        Point of evaluation.
    h : float
        Step in every coordinate (same units as ``q``). Truncation error is ``O(h^2)``,
        round-off ``O(eps / h)``.

    Returns
    -------
    ndarray, shape (m, n)
    """
    if not h > 0.0:
        raise ConfigurationError(f"finite-difference step h = {h!r} must be positive")
    q = np.asarray(q, dtype=float)
    cols = []
    for j in range(q.size):
        dq = np.zeros_like(q)
        dq[j] = h
        fp = np.atleast_1d(np.asarray(f(q + dq), dtype=float))
        fm = np.atleast_1d(np.asarray(f(q - dq), dtype=float))
        cols.append((fp - fm) / (2.0 * h))
    return np.stack(cols, axis=1)


def lie_bracket_numeric(f: VectorField, g: VectorField, q: FloatArray, h: float) -> FloatArray:
    """Lie bracket ``[f, g] = (dg/dq) f - (df/dq) g`` with central-FD Jacobians.

    Parameters
    ----------
    f, g : callable, ndarray shape (n,) -> ndarray shape (n,)
        Vector fields.
    q : array_like, shape (n,)
        Point of evaluation.
    h : float
        Finite-difference step, see :func:`jacobian_fd`.

    Returns
    -------
    ndarray, shape (n,)
    """
    q = np.asarray(q, dtype=float)
    return jacobian_fd(g, q, h) @ np.asarray(f(q)) - jacobian_fd(f, q, h) @ np.asarray(g(q))


def controllability_matrix(q: FloatArray, params: CarParams) -> FloatArray:
    """Matrix of (9) with columns ``(g1, g2, [g1, g2], [[g1, g2], g1])``.

    Parameters
    ----------
    q : array_like, shape (4,)
        Configuration ``(x, y, theta, psi)`` [m, m, rad, rad], ``|psi| < pi/2``.
    params : CarParams

    Returns
    -------
    ndarray, shape (4, 4)
    """
    b12, b121 = lie_bracket_analytic(q, params)
    return np.column_stack([g1(q, params), g2(q), b12, b121])


def controllability_rank(q: FloatArray, params: CarParams, tol: float = 1e-9) -> int:
    """Numerical rank of :func:`controllability_matrix`: singular values above ``tol``.

    Parameters
    ----------
    q : array_like, shape (4,)
    params : CarParams
    tol : float
        Absolute threshold on the singular values (their unit mixes 1 and 1/m).

    Returns
    -------
    int
        4 wherever Prop. 1 holds.
    """
    return int(np.linalg.matrix_rank(controllability_matrix(q, params), tol=tol))


def controllability_det(q: FloatArray, params: CarParams) -> float:
    """Closed-form determinant of (9): ``det = -sec^4(psi) / L^2`` [1/m^2].

    Derivation: expanding along the ``psi`` row (only ``g2`` contributes, cofactor sign +),
    then along the ``[g1, g2]`` column (entry ``-k`` in the theta row, sign -), with
    ``k = sec^2(psi)/L``, leaves ``det [[cos, k sin], [sin, -k cos]] = -k``; altogether
    ``(-1)(-k)(-k) = -k^2``. It never vanishes for ``|psi| < pi/2``, independently of the
    steering limit ``M``; ``|det| >= 1/L^2``.
    """
    psi = float(np.asarray(q, dtype=float)[3])
    return -1.0 / (math.cos(psi) ** 4 * params.L**2)


# --------------------------------------------------------------------------------------------
# Prop. 2: static decoupling matrix (16)
# --------------------------------------------------------------------------------------------


def static_decoupling_matrix(theta: float) -> FloatArray:
    """Decoupling matrix (16) of outputs ``(x, y)`` w.r.t. inputs ``(u1, mu2)`` of model (11).

    ``d(x_dot, y_dot)/d(u1, mu2) = [[cos theta, 0], [sin theta, 0]]`` (15): ``mu2`` does not
    appear in the first derivatives.

    Parameters
    ----------
    theta : float
        Heading [rad].

    Returns
    -------
    ndarray, shape (2, 2)
    """
    return np.array([[math.cos(theta), 0.0], [math.sin(theta), 0.0]])


def static_decoupling_rank(theta: float, tol: float = 1e-12) -> int:
    """Numerical rank of (16) (singular values above ``tol``); 1 for every ``theta``."""
    return int(np.linalg.matrix_rank(static_decoupling_matrix(theta), tol=tol))


# --------------------------------------------------------------------------------------------
# Prop. 3: extended system, Lie derivatives, relative degree, decoupling matrix (24)
# --------------------------------------------------------------------------------------------


def extended_drift(s: FloatArray, params: CarParams) -> FloatArray:
    """Drift ``f(s)`` of the extended system, written independently of :mod:`carsim.flatness`.

    ``s' = f(s) + b1 mu1 + b2 mu2`` with ``f = (cos th u1, sin th u1, tan(M tanh w) u1 / L,
    0, p1, 0)``: model (2) with ``psi = M tanh w`` (10) plus the compensator (17).

    Parameters
    ----------
    s : array_like, shape (6,)
        Extended state ``(x, y, theta, w, u1, p1)`` [m, m, rad, 1, m/s, m/s^2].
    params : CarParams

    Returns
    -------
    ndarray, shape (6,)
    """
    _, _, th, w, u1, p1 = np.asarray(s, dtype=float)
    psi = params.M * np.tanh(w)
    return np.array([np.cos(th) * u1, np.sin(th) * u1, np.tan(psi) * u1 / params.L, 0.0, p1,
                     0.0])


def extended_input_fields() -> tuple[FloatArray, FloatArray]:
    """Input vector fields ``(b1, b2)`` of the extended system: ``mu1`` drives ``p1``, ``mu2``
    drives ``w``.

    Returns
    -------
    (ndarray shape (6,), ndarray shape (6,))
    """
    b1 = np.zeros(6)
    b1[_P1] = 1.0
    b2 = np.zeros(6)
    b2[_W] = 1.0
    return b1, b2


def lie_derivative_fd(phi: ScalarField, f: VectorField, s: FloatArray, h: float) -> float:
    """Lie derivative ``L_f phi(s) = (d phi/ds)(s) . f(s)`` with a central-FD gradient.

    Parameters
    ----------
    phi : callable, ndarray shape (n,) -> float
    f : callable, ndarray shape (n,) -> ndarray shape (n,)
    s : array_like, shape (n,)
    h : float
        Finite-difference step, see :func:`jacobian_fd`.
    """
    s = np.asarray(s, dtype=float)
    return float((jacobian_fd(phi, s, h) @ np.asarray(f(s), dtype=float))[0])


def iterated_lie_derivative(phi: ScalarField, f: VectorField, k: int, h: float) -> ScalarField:
    """``L_f^k phi`` as a callable, by nesting :func:`lie_derivative_fd` ``k`` times.

    Round-off grows as ``eps / h^k``; keep ``h^k`` well above ``1e-16`` (``h = 1e-3`` for
    ``k <= 3``).

    Parameters
    ----------
    phi : callable, ndarray shape (n,) -> float
    f : callable, ndarray shape (n,) -> ndarray shape (n,)
    k : int
        Order, ``k >= 0`` (``k = 0`` returns ``phi``).
    h : float
        FD step at every level.

    Returns
    -------
    callable, ndarray shape (n,) -> float
    """
    out = phi
    for _ in range(k):
        out = (lambda inner: (lambda s: lie_derivative_fd(inner, f, s, h)))(out)
    return out


def flat_output(i: int) -> ScalarField:
    """Flat output ``y_i`` as a function of the extended state: ``x`` (i = 0), ``y`` (i = 1)."""
    return lambda s: float(s[i])


@dataclass(frozen=True, slots=True)
class RelativeDegreeResult:
    """Relative degree of the outputs ``(x, y)`` of the extended system at one state.

    Attributes
    ----------
    degrees : tuple[int, int]
        ``r_i`` = the smallest ``r`` with ``L_b L_f^{r-1} y_i`` not zero (above ``tol``).
        ``0`` means "not found up to the order examined".
    rho : ndarray, shape (2, 2)
        ``[L_bj L_f^{r_i - 1} y_i]``: the decoupling matrix, rows = outputs, columns =
        ``(mu1, mu2)``; computed at order 3 when both degrees are 3.
    lower_order_max : float
        Largest ``|L_bj L_f^k y_i|`` for ``k < r_i - 1``: should be round-off only.
    """

    degrees: tuple[int, int]
    rho: FloatArray
    lower_order_max: float

    @property
    def total(self) -> int:
        """``r1 + r2``: equal to the state dimension 6 for full linearization."""
        return sum(self.degrees)


def relative_degree_numeric(s: FloatArray, params: CarParams, h: float = 1e-3,
                            tol: float = 1e-5, max_order: int = 4) -> RelativeDegreeResult:
    """Relative degree and decoupling matrix of ``(x, y)`` by nested FD Lie derivatives.

    Uses only :func:`extended_drift` and :func:`extended_input_fields`, not the formulas of
    :mod:`carsim.flatness`, so it checks them independently. Nesting ``k`` central
    differences amplifies round-off as ``eps / h^k``: with ``h = 1e-3`` and ``k <= 3`` that is
    ~1e-7, and truncation is ``O(h^2)`` ~ 1e-6 times the size of the derivatives.

    Parameters
    ----------
    s : array_like, shape (6,)
        Extended state ``(x, y, theta, w, u1, p1)``.
    params : CarParams
    h : float
        FD step at every nesting level.
    tol : float
        ``|L_b L_f^k y_i|`` at or below ``tol`` counts as zero.
    max_order : int
        Highest relative degree examined.

    Returns
    -------
    RelativeDegreeResult
    """
    s = np.asarray(s, dtype=float)
    b_fields = extended_input_fields()

    def f(z: FloatArray) -> FloatArray:
        return extended_drift(z, params)

    degrees: list[int] = []
    rows: list[FloatArray] = []
    lower = 0.0
    for i in range(2):
        found = 0
        row = np.zeros(2)
        for k in range(max_order):
            lfk = iterated_lie_derivative(flat_output(i), f, k, h)
            vals = np.array([lie_derivative_fd(lfk, (lambda z, b=b: b), s, h) for b in b_fields])
            if np.max(np.abs(vals)) > tol:
                found, row = k + 1, vals
                break
            lower = max(lower, float(np.max(np.abs(vals))))
        degrees.append(found)
        rows.append(row)
    return RelativeDegreeResult((degrees[0], degrees[1]), np.vstack(rows), lower)


def decoupling_det(w: float, u1: float, params: CarParams) -> float:
    """Closed form ``det rho = beta(w) u1^2`` of eq. (24) [m/s^2].

    ``rho = [[cos th, -beta sin th u1^2], [sin th, beta cos th u1^2]]``, so
    ``det = beta u1^2 (cos^2 + sin^2)``, independent of ``theta``. Units: ``beta`` [1/m] times
    ``u1^2`` [m^2/s^2] = [m/s^2].
    """
    return beta(w, params) * u1 * u1


# --------------------------------------------------------------------------------------------
# Prop. 3 along trajectories: reference integration and time derivatives
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ExtendedTrajectory:
    """Dense solution of the extended system under given inputs ``mu1(t), mu2(t)``.

    Call it with a time (or an array of times) to get the state ``(x, y, theta, w, u1, p1)``:
    shape (6,) for a scalar time, (6, n) for n times.

    Attributes
    ----------
    t0, t1 : float
        Time interval covered [s].
    mu1, mu2 : callable float -> float
        The inputs [m/s^3, 1/s].
    params : CarParams
    sol : scipy OdeSolution
        The dense output.
    """

    t0: float
    t1: float
    mu1: Callable[[float], float]
    mu2: Callable[[float], float]
    params: CarParams
    sol: Callable[[float | FloatArray], FloatArray]

    def __call__(self, t: float | FloatArray) -> FloatArray:
        t_arr = np.asarray(t, dtype=float)
        if np.any(t_arr < self.t0) or np.any(t_arr > self.t1):
            raise ConfigurationError(
                f"time {t!r} outside the integrated interval [{self.t0}, {self.t1}] s"
            )
        return np.asarray(self.sol(t_arr))


def simulate_extended(s0: FloatArray, mu1: Callable[[float], float],
                      mu2: Callable[[float], float], t_span: tuple[float, float],
                      params: CarParams, rtol: float = RTOL_IVP,
                      atol: float = ATOL_IVP) -> ExtendedTrajectory:
    """Integrate :func:`carsim.flatness.extended_rhs` with ``solve_ivp`` (DOP853, dense output).

    Parameters
    ----------
    s0 : array_like, shape (6,)
        Initial extended state ``(x, y, theta, w, u1, p1)`` [m, m, rad, 1, m/s, m/s^2].
    mu1, mu2 : callable float -> float
        Smooth inputs: jerk of the drive [m/s^3] and rate of ``w`` [1/s].
    t_span : (float, float)
        Start and end time [s].
    params : CarParams
    rtol, atol : float
        Integrator tolerances (default 1e-11, 1e-12).

    Returns
    -------
    ExtendedTrajectory

    Raises
    ------
    SimulationError
        If the integrator fails.
    """
    s0 = np.asarray(s0, dtype=float)
    if s0.shape != (6,):
        raise ConfigurationError(f"extended state must have shape (6,), got {s0.shape}")

    def rhs(t: float, s: FloatArray) -> list[float]:
        return list(extended_rhs(tuple(s), mu1(t), mu2(t), params))

    res = solve_ivp(rhs, t_span, s0, method="DOP853", rtol=rtol, atol=atol, dense_output=True)
    if not res.success:
        raise SimulationError(float(res.t[-1]), f"solve_ivp failed: {res.message}")
    return ExtendedTrajectory(float(t_span[0]), float(t_span[1]), mu1, mu2, params, res.sol)


def central_diff(fun: Callable[[float], FloatArray | float], t: float, h: float,
                 order: int = 1) -> FloatArray:
    """Central finite-difference time derivative of ``fun`` at ``t``.

    Parameters
    ----------
    fun : callable float -> float or ndarray
    t : float
        Time [s].
    h : float
        Step [s]. Truncation ``O(h^2)``; round-off ``O(eps_fun / h^order)``, where
        ``eps_fun`` is the accuracy of ``fun`` (the integrator tolerance along a trajectory).
    order : {1, 2}
        First derivative ``(f(t+h) - f(t-h)) / 2h`` or second
        ``(f(t+h) - 2 f(t) + f(t-h)) / h^2``.

    Returns
    -------
    ndarray (or 0-d array for scalar ``fun``)
    """
    fp = np.asarray(fun(t + h), dtype=float)
    fm = np.asarray(fun(t - h), dtype=float)
    if order == 1:
        return (fp - fm) / (2.0 * h)
    if order == 2:
        return (fp - 2.0 * np.asarray(fun(t), dtype=float) + fm) / (h * h)
    raise ConfigurationError(f"central_diff supports order 1 or 2, got {order!r}")


def flatness_fd_residuals(traj: ExtendedTrajectory, times: FloatArray, h_pos: float = 1e-4,
                          h_pos2: float = 2e-3, h_acc: float = 1e-4) -> dict[str, FloatArray]:
    """Analytic Prop. 3 formulas minus finite differences along a trajectory.

    Compares, at each time in ``times`` (each at least ``max(h)`` inside the interval):

    * ``z2, z5`` (:func:`carsim.flatness.z_coordinates`) with the first central difference of
      ``x(t), y(t)`` (step ``h_pos``), keys ``"z2"``, ``"z5"`` [m/s];
    * ``z3, z6`` with the second central difference of ``x(t), y(t)`` (step ``h_pos2``; a
      larger step because round-off grows as ``eps / h^2``), keys ``"z3"``, ``"z6"``
      [m/s^2], and with the first difference of ``z2(s(t)), z5(s(t))`` (step ``h_acc``),
      keys ``"z3_from_z2"``, ``"z6_from_z5"``;
    * the third derivatives (19) (:func:`carsim.flatness.third_derivatives`, with the actual
      inputs ``mu(t)``) with the first central difference of ``z3(s(t)), z6(s(t))`` (step
      ``h_acc``), keys ``"x3"``, ``"y3"`` [m/s^3].

    Parameters
    ----------
    traj : ExtendedTrajectory
    times : array_like, shape (n,)
        Sample times [s].
    h_pos, h_pos2, h_acc : float
        FD steps [s].

    Returns
    -------
    dict[str, ndarray shape (n,)]
        Signed residuals ``analytic - finite difference``.
    """
    p = traj.params

    def z(t: float) -> FloatArray:
        _, _, th, w, u1, p1 = traj(t)
        return np.array(z_coordinates(th, w, u1, p1, p))

    def pos(t: float) -> FloatArray:
        return traj(t)[:2]

    keys = ("z2", "z5", "z3", "z6", "z3_from_z2", "z6_from_z5", "x3", "y3")
    out: dict[str, list[float]] = {k: [] for k in keys}
    for t in np.asarray(times, dtype=float):
        s = traj(t)
        zt = z(t)  # (z2, z3, z5, z6)
        d1 = central_diff(pos, t, h_pos, 1)
        d2 = central_diff(pos, t, h_pos2, 2)
        dz = central_diff(z, t, h_acc, 1)
        x3, y3 = third_derivatives(s[_TH], s[_W], s[_U1], s[_P1], traj.mu1(t), traj.mu2(t), p)
        out["z2"].append(zt[0] - d1[0])
        out["z5"].append(zt[2] - d1[1])
        out["z3"].append(zt[1] - d2[0])
        out["z6"].append(zt[3] - d2[1])
        out["z3_from_z2"].append(zt[1] - dz[0])
        out["z6_from_z5"].append(zt[3] - dz[2])
        out["x3"].append(x3 - dz[1])
        out["y3"].append(y3 - dz[3])
    return {k: np.asarray(v) for k, v in out.items()}
