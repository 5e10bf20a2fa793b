"""A scenario's choice of controller (``[controller]``): its kind and parameters, validated.

``kind`` is a built-in name (:data:`BUILTIN`) or an import path ``"module:Class"``; the
other keys of the table are the class's constructor arguments. The class is imported and
instantiated when the scenario is built, so a wrong name, a missing module or a bad
parameter fails at load, with a one-line error.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
from dataclasses import dataclass
from typing import Any

from carsim.errors import CarsimError, ConfigurationError

#: The built-in controllers: name -> import path.
BUILTIN: dict[str, str] = {
    "dfl": "carsim.controllers.dfl:DFL",
    "pure_pursuit": "carsim.controllers.pure_pursuit:PurePursuit",
    "stanley": "carsim.controllers.stanley:Stanley",
    "lqr": "carsim.controllers.lqr:KinematicLQR",
}
#: The paper's controller: the default, run by :class:`carsim.controller.DFLController`.
DFL_KIND = "dfl"
_VALUE_TYPES = (int, float, str, bool, list)


def controller_class(kind: str) -> type:
    """The class ``kind`` names (built-in name or ``"module:Class"``)."""
    if not isinstance(kind, str) or not kind:
        raise ConfigurationError(f"[controller] kind must be a non-empty string, got {kind!r}")
    path = BUILTIN.get(kind, kind)
    module, sep, attr = path.partition(":")
    if not sep or not module or not attr:
        raise ConfigurationError(
            f"[controller] kind = {kind!r}: use a built-in controller ({', '.join(BUILTIN)})"
            " or an import path 'module:Class'")
    try:
        cls = getattr(importlib.import_module(module), attr)
    except ImportError as exc:
        raise ConfigurationError(f"[controller] kind = {kind!r}: cannot import {module!r}"
                                 f" ({exc}); is it on PYTHONPATH?") from None
    except AttributeError:
        raise ConfigurationError(f"[controller] kind = {kind!r}: module {module!r} has no"
                                 f" attribute {attr!r}") from None
    if not (isinstance(cls, type) and callable(getattr(cls, "reset", None))
            and callable(getattr(cls, "update", None))):
        raise ConfigurationError(
            f"[controller] kind = {kind!r}: {attr} is not a controller class (it needs methods"
            " reset(scenario, first) and update(measurement); see docs/controllers.md)")
    return cls


def parameter_names(cls: type) -> tuple[str, ...]:
    """The constructor arguments of a controller class."""
    if dataclasses.is_dataclass(cls):
        return tuple(f.name for f in dataclasses.fields(cls) if f.init)
    sig = inspect.signature(cls)
    return tuple(p.name for p in sig.parameters.values()
                 if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY))


def parameter_defaults(cls: type) -> dict[str, Any]:
    """The constructor arguments of a controller class that have defaults, with them."""
    if dataclasses.is_dataclass(cls):
        return {f.name: f.default for f in dataclasses.fields(cls)
                if f.init and f.default is not dataclasses.MISSING}
    sig = inspect.signature(cls)
    return {p.name: p.default for p in sig.parameters.values()
            if p.default is not inspect.Parameter.empty}


@dataclass(frozen=True)
class ControllerSpec:
    """Which controller a scenario runs, and its parameters.

    Attributes
    ----------
    kind : str
        Built-in name (``dfl``, ``pure_pursuit``, ``stanley``, ``lqr``) or ``"module:Class"``.
    params : tuple of (name, value)
        Constructor arguments, sorted by name (numbers, strings, booleans or lists).
    """

    kind: str = DFL_KIND
    params: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        if isinstance(self.params, dict):
            object.__setattr__(self, "params", tuple(self.params.items()))
        items = tuple(sorted((str(k), v) for k, v in self.params))
        for name, value in items:
            if isinstance(value, tuple):
                value = list(value)
            if not isinstance(value, _VALUE_TYPES):
                raise ConfigurationError(
                    f"[controller] {name} = {value!r}: a parameter is a number, a string, a"
                    " boolean or a list")
        object.__setattr__(self, "params", items)
        if self.kind == DFL_KIND and items:
            raise ConfigurationError(
                f"[controller] kind = 'dfl' takes no parameters here (got"
                f" {', '.join(k for k, _ in items)}); its gains are [gains], its policy [policy]")
        self.build()  # fails now, at load, on a bad kind or parameter

    def build(self) -> Any:
        """A fresh controller object of this kind with these parameters."""
        cls = controller_class(self.kind)
        names = parameter_names(cls)
        given = dict(self.params)
        unknown = [k for k in given if k not in names]
        if unknown:
            raise ConfigurationError(
                f"[controller] kind = {self.kind!r}: unknown key(s) {', '.join(unknown)};"
                f" allowed keys: kind, {', '.join(names) or '(none)'}")
        try:
            return cls(**given)
        except CarsimError:
            raise
        except (TypeError, ValueError, ArithmeticError) as exc:
            raise ConfigurationError(
                f"[controller] kind = {self.kind!r}: {type(exc).__name__}: {exc}") from None

    def scaled(self, length: float = 1.0, time: float = 1.0) -> ControllerSpec:
        """This controller for a scenario with lengths times ``length`` and times ``time``.

        A parameter the class's ``SCALING`` table (``{name: (a, b)}``: its unit is
        m^a s^b) names is multiplied by ``length**a * time**b``, given or default; a class
        without the table (the DFL, whose gains are poles in 1/s and live in the
        scenario's ``[gains]``, or a user class that declares none) is returned as is.
        ``scale_geometry`` (``[car] scale_to_car``) passes ``length``; a sweep's
        ``speed_scale = s`` with ``scale_gains`` passes ``time = 1 / s``.
        """
        if length == 1.0 and time == 1.0 or self.kind == DFL_KIND:
            return self
        cls = controller_class(self.kind)
        table = getattr(cls, "SCALING", None)
        if not table:
            return self
        given = dict(self.params)
        defaults = parameter_defaults(cls)
        for name, (a, b) in table.items():
            value = given.get(name, defaults.get(name))
            if isinstance(value, int | float) and not isinstance(value, bool):
                given[name] = float(value) * length**a * time**b
        return ControllerSpec(self.kind, tuple(given.items()))

    def describe(self) -> str:
        """One line: the kind and its parameters."""
        args = ", ".join(f"{k}={v!r}" for k, v in self.params)
        return f"{self.kind}({args})" if args else self.kind


__all__ = ["BUILTIN", "DFL_KIND", "ControllerSpec", "controller_class", "parameter_defaults",
           "parameter_names"]
