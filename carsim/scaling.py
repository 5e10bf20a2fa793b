"""A scenario scaled to another car: the paper's manoeuvres for a car of another size.

The paper's scenarios are designed for a wheelbase of 1 m at walking pace. For a car of
wheelbase ``L'`` the same manoeuvre is the scenario scaled by ``lambda = L' / L`` about the
origin with the clock unchanged: reference, start position, initial speed ``u1`` and
acceleration ``p1``, and the policy's lengths (goal tolerance) and speeds (``min_speed``) all
scale by ``lambda``; headings and steering angles are unchanged.

Why the controller's gains stay as they are: the kinematic model (2) is invariant under
``(x, y, L, u1) -> lambda (x, y, L, u1)`` at fixed ``t``, and the error dynamics the gains
place (``e''' + k2 e'' + k1 e' + k0 e = 0`` per axis, Prop. 4) are linear in the position
error, so the paper's design procedure -- the same poles, in 1/s -- gives the same gains for
the scaled car, and the scaled closed loop is the original one magnified by ``lambda``
(``tests/test_scaling.py`` checks both). A faster manoeuvre is a separate choice: the
sweeps' ``speed_scale`` replays the reference faster with the gains held.

A baseline controller's parameters (``[controller]``: lookahead distances, speeds, weights)
scale by their units (:meth:`carsim.controllers.ControllerSpec.scaled`): lengths and speeds
by ``lambda``, times unchanged, so that its scaled closed loop is the magnified one too.
"""

from __future__ import annotations

import dataclasses

from carsim.errors import ConfigurationError
from carsim.kinematics import CarParams, CarState
from carsim.references.scaled import ScaledReference
from carsim.scenario import Scenario
from carsim.vehicle.params import VehicleParams


def scale_geometry(sc: Scenario, length: float) -> Scenario:
    """``sc`` with its geometry scaled by ``length`` about the origin (module docstring).

    Raises
    ------
    ConfigurationError
        A non-positive or non-finite scale.
    """
    if isinstance(length, bool) or not (isinstance(length, int | float)
                                        and 0 < length < float("inf")):
        raise ConfigurationError(f"scale {length!r} must be a finite number > 0")
    if length == 1.0:
        return sc
    s0 = sc.initial
    policy = dataclasses.replace(sc.policy, min_speed=sc.policy.min_speed * length,
                                 goal_tolerance=sc.policy.goal_tolerance * length)
    return sc.with_(reference=ScaledReference(sc.reference, length),
                    initial=CarState(s0.x * length, s0.y * length, s0.theta, s0.psi),
                    u1=sc.u1 * length, p1=sc.p1 * length, policy=policy,
                    control=sc.control.scaled(length=length))


def scale_to_car(sc: Scenario, params: CarParams, vehicle: VehicleParams | None,
                 length: float | None = None) -> Scenario:
    """``sc``, designed for its car ``sc.params``, for the car ``params`` (and ``vehicle``):
    geometry scaled by ``length`` (default ``params.L / sc.params.L``), the car replaced."""
    scaled = scale_geometry(sc, params.L / sc.params.L if length is None else length)
    return scaled.with_(params=params, vehicle=vehicle)
