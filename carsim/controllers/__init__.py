"""Controllers: the protocol a tracking controller implements, and the built-in ones.

* :class:`Controller` — ``reset(scenario, first)``, ``update(measurement) -> Drive``,
  optional ``signals()`` (:mod:`carsim.controllers.base`).
* Built-in (``[controller] kind = ...``): ``dfl`` (the paper's, the default),
  ``pure_pursuit`` (Coulter 1992), ``stanley`` (Hoffmann et al. 2007), ``lqr`` (kinematic
  LQR on the error model). A user class is ``kind = "module:Class"``.

See ``docs/controllers.md``.
"""

from carsim.controllers.base import Controller, Drive, PythonController, ScenarioView
from carsim.controllers.spec import BUILTIN, DFL_KIND, ControllerSpec, controller_class

__all__ = ["BUILTIN", "DFL_KIND", "Controller", "ControllerSpec", "Drive", "PythonController",
           "ScenarioView", "controller_class"]
