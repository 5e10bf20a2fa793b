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

The checks are split by proposition: :mod:`~carsim.theory.brackets` (Prop. 1),
:mod:`~carsim.theory.relative_degree` (Props. 2-3) and :mod:`~carsim.theory.trajectories`
(Prop. 3 along trajectories).
"""

from carsim.theory.brackets import (
    bracket_g1_g2,
    bracket_g1g2_g1,
    controllability_det,
    controllability_matrix,
    controllability_rank,
    g1,
    g2,
    jacobian_fd,
    lie_bracket_analytic,
    lie_bracket_numeric,
)
from carsim.theory.fields import (
    FloatArray,
    ScalarField,
    VectorField,
)
from carsim.theory.relative_degree import (
    RelativeDegreeResult,
    decoupling_det,
    extended_drift,
    extended_input_fields,
    flat_output,
    iterated_lie_derivative,
    lie_derivative_fd,
    relative_degree_numeric,
    static_decoupling_matrix,
    static_decoupling_rank,
)
from carsim.theory.trajectories import (
    ATOL_IVP,
    RTOL_IVP,
    ExtendedTrajectory,
    central_diff,
    flatness_fd_residuals,
    simulate_extended,
)

__all__ = [
    "ATOL_IVP",
    "ExtendedTrajectory",
    "FloatArray",
    "RTOL_IVP",
    "RelativeDegreeResult",
    "ScalarField",
    "VectorField",
    "bracket_g1_g2",
    "bracket_g1g2_g1",
    "central_diff",
    "controllability_det",
    "controllability_matrix",
    "controllability_rank",
    "decoupling_det",
    "extended_drift",
    "extended_input_fields",
    "flat_output",
    "flatness_fd_residuals",
    "g1",
    "g2",
    "iterated_lie_derivative",
    "jacobian_fd",
    "lie_bracket_analytic",
    "lie_bracket_numeric",
    "lie_derivative_fd",
    "relative_degree_numeric",
    "simulate_extended",
    "static_decoupling_matrix",
    "static_decoupling_rank",
]
