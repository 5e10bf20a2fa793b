"""The MuJoCo plant: the car of ``carsim/models/scene.xml`` behind the
:class:`~carsim.plant.Plant` contract.

The plant turns a command profile into actuator controls at every physics step, steps MuJoCo,
and returns measurements read from the model's **sensors** (never ``qpos``):

* ``x, y``   -- ``framepos`` of the site ``rear_axle`` (the rear-axle midpoint);
* ``theta``  -- ``atan2`` of the site's ``framexaxis``, unwrapped continuously over the run;
* ``psi``    -- the bicycle-equivalent steering angle, recovered from the two knuckle
  ``jointpos`` sensors by the exact inverse Ackermann map (or, in the ``"linkage"``
  variant, read from the steering-column joint sensor).

Control mapping per physics step ``k`` of a period (``tau`` = midpoint of the step, the
value whose zero-order hold best matches the continuous profile over the step):

* ``drive``  ctrl = ``command.speed(tau) / r_eff`` -- commanded mean rear-wheel angular speed;
* ``steer_left`` / ``steer_right`` ctrl = exact Ackermann angles of
  ``command.steering(tau)`` plus the servo's velocity feed-forward ``(kv / kp) d delta/dt``
  (removes the ramp lag ``kv / kp`` of a PD position servo).

The step is split as ``mj_step2`` then ``mj_step1``: after it the position/velocity-stage
sensors describe the state at the *end* of the step (a plain ``mj_step`` leaves them one
step stale), at no extra cost.

Failure detection (raises :class:`~carsim.errors.SimulationError` with time and cause):
MuJoCo warnings (non-finite state, contact buffer full, ...), non-finite measurements, a
wheel out of contact with the floor longer than :attr:`PhysicsConfig.airborne_limit`, the
chassis touching the floor, chassis tilt above :attr:`PhysicsConfig.tilt_limit`.

Modules
-------
config        :class:`PhysicsConfig` (no ``mujoco`` import), :data:`PHYSICAL` (parameter
              ranges), :data:`SHIPPED`, :data:`MODELS_DIR`, :data:`DEFAULT_SCENE`, :data:`WHEELS`
model         :func:`build_spec` / :func:`build_model` (the MjSpec built to the car's
              parameters, with the overrides and variants), :func:`find`
car_spec      the car built to L, M and the physical parameters (MjSpec edits); read-back
calibration   settling the car: pose, rolling radii, drive feed-forward
checks        failure detection; steering-servo stability before the run
plant         :class:`MujocoPlant` (two knuckle servos): per-step loop, sensor model
linkage       :class:`LinkagePlant` (steering column + quartic equalities)
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

from carsim.physics.config import (
    DEFAULT_SCENE,
    MODELS_DIR,
    PHYSICAL,
    SHIPPED,
    WHEELS,
    PhysicsConfig,
)
from carsim.timing import control_steps

if TYPE_CHECKING:
    from carsim.physics.linkage import LinkagePlant
    from carsim.physics.model import build_model, build_spec, find
    from carsim.physics.plant import MujocoPlant

#: Names imported from a submodule on first use: they import ``mujoco``, which
#: :class:`PhysicsConfig` (held by every scenario) does not need. ``MujocoPlant`` comes
#: through :mod:`~carsim.physics.linkage`, which registers the linkage variant with it.
_LAZY = {"LinkagePlant": "linkage", "MujocoPlant": "linkage", "build_model": "model",
         "build_spec": "model", "find": "model"}

__all__ = ["DEFAULT_SCENE", "MODELS_DIR", "PHYSICAL", "SHIPPED", "WHEELS", "LinkagePlant",
           "MujocoPlant", "PhysicsConfig", "build_model", "build_spec", "control_steps",
           "find"]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(import_module(f"carsim.physics.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'carsim.physics' has no attribute {name!r}")
