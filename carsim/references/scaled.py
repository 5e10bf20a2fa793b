"""A reference scaled in space and time: the same manoeuvre for another car.

``ScaledReference(base, length, time)`` is ``length * base(time * t)``: positions about the
origin scaled by ``length`` [-], the clock by ``time`` [-]. The ``k``-th derivative scales by
``length * time**k``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from carsim.errors import ConfigurationError
from carsim.references.base import Reference, RefSample


def _positive(name: str, v: object) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v <= 0:
        raise ConfigurationError(f"ScaledReference: {name} = {v!r} must be a finite number > 0")
    return float(v)


@dataclass(frozen=True)
class ScaledReference(Reference):
    """``base`` scaled by ``length`` about the origin and replayed ``time`` times as fast.

    Parameters
    ----------
    base : Reference
        The reference to scale.
    length : float
        Length scale [-]: positions, goal and waypoints are ``length`` times the base's.
    time : float
        Time scale [-]: the reference at ``t`` is the base at ``time * t``.
    """

    name: ClassVar[str] = "scaled"

    base: Reference
    length: float
    time: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.base, Reference):
            raise ConfigurationError(
                f"ScaledReference: base must be a Reference, got {type(self.base).__name__}")
        object.__setattr__(self, "length", _positive("length", self.length))
        object.__setattr__(self, "time", _positive("time", self.time))

    def rescaling(self) -> tuple[Reference, float, tuple[float, float, float, float]]:
        """``(base, clock factor, factors)``: :meth:`sample` is ``base`` at ``clock * t``
        with position, velocity, acceleration and jerk multiplied by ``factors``.

        The one source of these numbers for :meth:`sample` and the compiled loops
        (:mod:`carsim.fast.reference`), which repeat its operations bit for bit.
        """
        lam, s = self.length, self.time
        return self.base, s, (lam, lam * s, lam * s * s, lam * s * s * s)

    def sample(self, t: float) -> RefSample:
        base, s, (lam, v, a, j) = self.rescaling()
        b = base.sample(s * t)
        return RefSample(t, lam * b.x, lam * b.y, v * b.vx, v * b.vy, a * b.ax, a * b.ay,
                         j * b.jx, j * b.jy)

    def _sample_array(self, t: np.ndarray) -> np.ndarray:
        lam, s = self.length, self.time
        out = self.base.sample_array(s * t)
        out[:, 0] *= lam
        out[:, 1] *= lam * s
        out[:, 2] *= lam * s * s
        out[:, 3] *= lam * s * s * s
        return out

    @property
    def goal(self) -> tuple[float, float] | None:
        g = self.base.goal
        return None if g is None else (self.length * g[0], self.length * g[1])

    @property
    def waypoints(self) -> tuple[tuple[float, float], ...] | None:
        w = self.base.waypoints
        return None if w is None else tuple((self.length * x, self.length * y) for x, y in w)

    @property
    def t_range(self) -> tuple[float, float]:
        t0, t1 = self.base.t_range
        return (t0 / self.time, t1 / self.time)

    def describe(self) -> str:
        time = f", replayed at {self.time:g}x speed" if self.time != 1.0 else ""
        return f"{self.base.describe()}, scaled {self.length:g}x about the origin{time}"

    @classmethod
    def example(cls) -> Reference:
        from carsim.references.analytic import CircleReference

        return cls(CircleReference.example(), 0.5, 2.0)
