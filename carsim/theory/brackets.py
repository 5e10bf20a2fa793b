"""Prop. 1: the driftless model (4), its Lie brackets (7)-(8) by hand and by finite
differences, and the controllability matrix (9) with its closed-form determinant.

Lie bracket convention: ``[f, g] = (dg/dq) f - (df/dq) g`` (see :mod:`carsim.theory`).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from carsim.errors import ConfigurationError
from carsim.kinematics import CarParams
from carsim.theory.fields import FloatArray, VectorField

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


def jacobian_fd(f: Callable[[FloatArray], FloatArray | float], q: FloatArray,
                h: float) -> FloatArray:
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


