"""What every reference shares: the sample type, the abstract reference, one-formula evaluation.

A reference is evaluated in two ways, :meth:`Reference.sample` (one instant, plain floats: the
hot path of the closed loop) and :meth:`Reference.sample_array` (many instants with numpy, for
the logs, plots and metrics). A closed-form reference (:class:`ClosedFormReference`) writes its
formula once, as :meth:`ClosedFormReference._evaluate`: plain arithmetic on ``t`` and on the
elementary functions of an :class:`Evaluator`. :data:`SCALAR` (the :mod:`math` module)
evaluates it on a float and :data:`ARRAY` (numpy ufuncs) on an array; the arithmetic is the
same IEEE operations in the same order on both, so the two paths differ only where numpy's
``exp``/``sin``/``cos`` differ from libm's (``benchmarks/references_speed.py`` measures how
often, and why the scalar path does not go through numpy).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, Generic, TypeVar

import numpy as np

from carsim.errors import ConfigurationError, check_finite

_INF = math.inf

#: A float on the scalar path, a 1-D float array on the array path.
Real = TypeVar("Real", float, np.ndarray)
#: What an evaluation returns: a :class:`RefSample`, or an ``(N, 4, 2)`` array.
Out = TypeVar("Out", covariant=True)


@dataclass(frozen=True, slots=True, init=False)
class RefSample:
    """The desired flat outputs and their first three derivatives at one instant.

    Attributes
    ----------
    t : float
        Time [s].
    x, y : float
        Desired position of the rear-axle midpoint [m].
    vx, vy : float
        Velocity [m/s].
    ax, ay : float
        Acceleration [m/s^2].
    jx, jy : float
        Jerk (third derivative of position) [m/s^3].
    """

    t: float
    x: float
    y: float
    vx: float
    vy: float
    ax: float
    ay: float
    jx: float
    jy: float

    def __init__(self, t: float, x: float, y: float, vx: float, vy: float, ax: float,
                 ay: float, jx: float, jy: float) -> None:
        # The closed loop builds one per control instant (and per integrator stage): writing
        # the slots directly is about 2x cheaper than the frozen dataclass's generated
        # object.__setattr__ per field (benchmarks/references_speed.py).
        _set_t(self, t)
        _set_x(self, x)
        _set_y(self, y)
        _set_vx(self, vx)
        _set_vy(self, vy)
        _set_ax(self, ax)
        _set_ay(self, ay)
        _set_jx(self, jx)
        _set_jy(self, jy)


(_set_t, _set_x, _set_y, _set_vx, _set_vy, _set_ax, _set_ay, _set_jx, _set_jy) = (
    getattr(RefSample, name).__set__
    for name in ("t", "x", "y", "vx", "vy", "ax", "ay", "jx", "jy"))


@dataclass(frozen=True, slots=True)
class Evaluator(Generic[Real, Out]):
    """How a closed-form formula is evaluated: its elementary functions and its result.

    Attributes
    ----------
    exp, sin, cos : callable
        Exponential and trigonometric functions (radians).
    clip01 : callable
        Clamp to the interval [0, 1].
    pack : callable(t, x, y, vx, vy, ax, ay, jx, jy)
        Builds the result from the time and position [m] with its first three derivatives
        [m/s, m/s^2, m/s^3]; on the array path a component may be a constant float.
    """

    exp: Callable[[Real], Real]
    sin: Callable[[Real], Real]
    cos: Callable[[Real], Real]
    clip01: Callable[[Real], Real]
    pack: Callable[..., Out]


def _clip01_float(u: float) -> float:
    if u <= 0.0:
        return 0.0
    if u >= 1.0:
        return 1.0
    return u


def _clip01_array(u: np.ndarray) -> np.ndarray:
    return np.clip(u, 0.0, 1.0)


def _stack(t: np.ndarray, *components: np.ndarray | float) -> np.ndarray:
    """Arrange ``(x, y, vx, vy, ax, ay, jx, jy)`` as ``(N, 4, 2)`` (see ``sample_array``)."""
    out = np.empty((t.shape[0], 8), dtype=float)
    for i, component in enumerate(components):
        out[:, i] = component
    return out.reshape(t.shape[0], 4, 2)


#: Scalar path: :mod:`math` (libm) on Python floats, giving a :class:`RefSample`.
SCALAR: Evaluator[float, RefSample] = Evaluator(
    math.exp, math.sin, math.cos, _clip01_float, RefSample)
#: Array path: numpy ufuncs on 1-D float arrays, giving an ``(N, 4, 2)`` array.
ARRAY: Evaluator[np.ndarray, np.ndarray] = Evaluator(
    np.exp, np.sin, np.cos, _clip01_array, _stack)


class Reference(ABC):
    """A desired trajectory ``t -> (x_d, y_d)`` with analytic derivatives up to 3rd order.

    Subclasses are frozen dataclasses whose parameters are validated at construction.

    Attributes
    ----------
    name : str
        Registry key of the reference kind (see :data:`carsim.references.REFERENCES`).
    """

    __slots__ = ()

    name: ClassVar[str]

    @abstractmethod
    def sample(self, t: float) -> RefSample:
        """Position and its first three derivatives at time ``t`` [s].

        Plain floats only; cheap enough to be called at every control step.
        """

    def sample_array(self, t: Any) -> np.ndarray:
        """Position and derivatives at many times.

        Parameters
        ----------
        t : array_like, shape (N,)
            Times [s] (a scalar is treated as N = 1).

        Returns
        -------
        numpy.ndarray, shape (N, 4, 2)
            ``out[i, k, j]``: ``k``-th time derivative (0 = position [m], 1 = velocity [m/s],
            2 = acceleration [m/s^2], 3 = jerk [m/s^3]) of coordinate ``j`` (0 = x, 1 = y)
            at ``t[i]``.
        """
        try:
            tt = np.asarray(t, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ConfigurationError(
                f"{type(self).__name__}.sample_array: t must be an array of real times, got {t!r}"
            ) from exc
        if tt.ndim == 0:
            tt = tt.reshape(1)
        if tt.ndim != 1:
            raise ConfigurationError(
                f"{type(self).__name__}.sample_array: t must be 1-D (shape (N,)), got shape"
                f" {tt.shape}"
            )
        return self._sample_array(tt)

    @abstractmethod
    def _sample_array(self, t: np.ndarray) -> np.ndarray:
        """Vectorised body of :meth:`sample_array`: ``t`` is 1-D float, returns (N, 4, 2)."""

    @property
    def goal(self) -> tuple[float, float] | None:
        """Point ``(x, y)`` [m] the reference comes to rest at, or ``None`` if it never does."""
        return None

    @property
    def waypoints(self) -> tuple[tuple[float, float], ...] | None:
        """Points ``(x, y)`` [m] the reference is built to pass through, or ``None``."""
        return None

    @property
    def t_range(self) -> tuple[float, float]:
        """Interval ``(t_min, t_max)`` [s] on which the reference is defined."""
        return (-_INF, _INF)

    @abstractmethod
    def describe(self) -> str:
        """One line naming the reference and its parameters (with units)."""

    @classmethod
    @abstractmethod
    def example(cls) -> Reference:
        """A representative instance (the paper's parameters where the paper has them)."""


class ClosedFormReference(Reference):
    """A reference given by one closed-form formula, :meth:`_evaluate`, for both paths."""

    __slots__ = ()

    def sample(self, t: float) -> RefSample:
        return self._evaluate(t, SCALAR)

    def _sample_array(self, t: np.ndarray) -> np.ndarray:
        return self._evaluate(t, ARRAY)

    @abstractmethod
    def _evaluate(self, t: Real, ev: Evaluator[Real, Out]) -> Out:
        """Position and derivatives at ``t`` (a float, or a 1-D array), packed by ``ev.pack``.

        Only arithmetic operators and the functions of ``ev`` may be used, so that the float
        and the array evaluation perform the same floating-point operations.
        """


# --------------------------------------------------------------------------- validation


def coerce_finite(obj: object, *names: str) -> None:
    """Check that the named fields of a frozen dataclass are finite reals; store as float."""
    owner = type(obj).__name__
    check_finite(owner, **{n: getattr(obj, n) for n in names})
    for n in names:
        object.__setattr__(obj, n, float(getattr(obj, n)))


def require_positive(obj: object, name: str, unit: str) -> None:
    """Raise :class:`ConfigurationError` unless field ``name`` [``unit``] is > 0."""
    value = getattr(obj, name)
    if not value > 0.0:
        raise ConfigurationError(
            f"{type(obj).__name__}: {name} = {value!r} {unit} must be > 0"
        )


def require_nonzero(obj: object, name: str, unit: str, hint: str) -> None:
    """Raise :class:`ConfigurationError` if field ``name`` [``unit``] is zero; ``hint`` says why."""
    value = getattr(obj, name)
    if value == 0.0:
        raise ConfigurationError(
            f"{type(obj).__name__}: {name} = {value!r} {unit} must be nonzero ({hint})"
        )
