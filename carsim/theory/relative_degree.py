"""Props. 2-3: the static decoupling matrix (16); the extended system, its Lie derivatives by
finite differences, the relative degree and the decoupling matrix (24), recomputed
independently of :mod:`carsim.flatness`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from carsim.kinematics import CarParams, beta
from carsim.theory.brackets import jacobian_fd
from carsim.theory.fields import I_P1, I_W, FloatArray, ScalarField, VectorField

# --------------------------------------------------------------------------------------------
# Prop. 2: static decoupling matrix (16)
# --------------------------------------------------------------------------------------------


def _constant_field(value: FloatArray) -> VectorField:
    """The vector field equal to ``value`` everywhere."""
    return lambda _: value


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
    b1[I_P1] = 1.0
    b2 = np.zeros(6)
    b2[I_W] = 1.0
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
            vals = np.array([lie_derivative_fd(lfk, _constant_field(b), s, h)
                             for b in b_fields])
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


