"""A reference replayed faster or slower: the speed axis of a sweep.

``TimeScaledReference(base, s)`` is ``base`` evaluated at ``s t``: the same path, travelled
``s`` times as fast. Position is unchanged, velocity scales by ``s``, acceleration by ``s^2``
and jerk by ``s^3``, so the lateral acceleration ``a_y = v^2 / R`` of a circle scales by
``s^2`` and becomes a sweep coordinate through ``s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from carsim.errors import ConfigurationError
from carsim.references import CircleReference, Reference, RefSample


@dataclass(frozen=True)
class TimeScaledReference(Reference):
    """``base`` replayed at ``scale`` times its speed.

    Parameters
    ----------
    base : Reference
        The reference to replay.
    scale : float
        Time scale ``s`` > 0 [-]: the reference at time ``t`` is ``base`` at ``s t``.
    """

    name: ClassVar[str] = "time_scaled"

    base: Reference
    scale: float

    def __post_init__(self) -> None:
        if not isinstance(self.base, Reference):
            raise ConfigurationError(
                f"TimeScaledReference: base must be a Reference, got {type(self.base).__name__}")
        s = self.scale
        if isinstance(s, bool) or not isinstance(s, int | float) or not math.isfinite(s) \
                or s <= 0:
            raise ConfigurationError(
                f"speed_scale = {s!r}: must be a finite number > 0 (1 = the base speed)")
        object.__setattr__(self, "scale", float(s))

    def rescaling(self) -> tuple[Reference, float, tuple[float, float, float, float]]:
        """``(base, clock factor, factors)``: :meth:`sample` is ``base`` at ``clock * t``
        with position, velocity, acceleration and jerk multiplied by ``factors``.

        The one source of these numbers for :meth:`sample` and the compiled loops
        (:mod:`carsim.fast.reference`), which repeat its operations bit for bit.
        """
        s = self.scale
        s2 = s * s
        return self.base, s, (1.0, s, s2, s2 * s)

    def sample(self, t: float) -> RefSample:
        base, s, (_, s1, s2, s3) = self.rescaling()
        b = base.sample(s * t)
        return RefSample(t, b.x, b.y, s1 * b.vx, s1 * b.vy, s2 * b.ax, s2 * b.ay,
                         s3 * b.jx, s3 * b.jy)

    def _sample_array(self, t: np.ndarray) -> np.ndarray:
        s = self.scale
        out = self.base.sample_array(s * t)
        out[:, 1] *= s
        out[:, 2] *= s * s
        out[:, 3] *= s * s * s
        return out

    @property
    def goal(self) -> tuple[float, float] | None:
        return self.base.goal

    @property
    def waypoints(self) -> tuple[tuple[float, float], ...] | None:
        return self.base.waypoints

    @property
    def t_range(self) -> tuple[float, float]:
        t0, t1 = self.base.t_range
        return (t0 / self.scale, t1 / self.scale)

    def describe(self) -> str:
        return f"{self.base.describe()}, replayed at {self.scale:g}x speed"

    @classmethod
    def example(cls) -> TimeScaledReference:
        """The paper's circle at twice its speed."""
        return cls(CircleReference.example(), 2.0)


def lateral_acceleration(reference: Reference, t: np.ndarray) -> np.ndarray:
    """Acceleration of the reference point normal to its velocity [m/s^2], shape (N,).

    ``a_y = (v x a) / |v|`` (= v^2 / R on a circle); 0 where the reference is at rest
    (``|v|`` below 1e-9 m/s, where the normal direction is undefined).
    """
    d = reference.sample_array(t)
    vx, vy, ax, ay = d[:, 1, 0], d[:, 1, 1], d[:, 2, 0], d[:, 2, 1]
    speed = np.hypot(vx, vy)
    moving = speed > 1e-9
    out = np.zeros_like(speed)
    out[moving] = np.abs(vx[moving] * ay[moving] - vy[moving] * ax[moving]) / speed[moving]
    return out
