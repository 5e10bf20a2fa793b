"""The sensor model: what stands between a plant's true state and its measurement.

One model for every plant of the sampled-data loop (the MuJoCo car, the sampled ideal run,
the single-track car), set by ``[physics] noise_std``, ``latency`` and ``seed``:

* **Latency** ``L``: the measurement returned at control instant ``t_k`` holds the state at
  ``max(0, t_k - L)`` (its ``t`` field says which instant); before ``L`` has elapsed it is
  the state at the reset.
* **Noise**: independent Gaussian noise of standard deviations ``noise_std`` on
  ``(x, y, theta, psi)``, added to the (delayed) state. The generator is
  ``numpy.random.default_rng(seed)``, re-seeded at every reset, and every measurement — the
  reset's included — takes the next four standard normals, in that order; so two plants
  with the same sensor model see the same noise realisation draw for draw.

:class:`Sensor` holds the generator (:meth:`Sensor.measure` adds the noise);
:class:`DelayLine` gives a plant that integrates a continuous state over each period its
state at the delayed instant (it integrates from the start of the period that holds it).
The MuJoCo car keeps its own delay, a ring of sensor blocks per physics step
(:mod:`carsim.physics.plant`): the same rule at the resolution of its timestep.

Which plants measure through the model is ``[physics] sensing`` (:data:`SENSING_MODES`):
``"shared"`` (default) gives it to every sampled run, so that the distance between two
sampled runs is what their physics makes of the same measurements; ``"physics_only"``
gives it to the MuJoCo car alone (the other sampled runs measure their true state). The
continuous-time ideal run is the paper's model either way: noise-free, no latency.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np

from carsim.errors import ConfigurationError

#: ``[physics] sensing`` values: which sampled runs measure through the car's sensor model.
SENSING_MODES = ("shared", "physics_only")
#: The default: every sampled run (car-to-car distances then measure physics only).
DEFAULT_SENSING = "shared"
#: Two instants [s] this close are one: far above the rounding of control instants (about
#: 1e-12 s at t = 1e4 s), far below the smallest physics timestep (1e-6 s).
SAME_INSTANT = 1e-9
#: Largest seed (numpy seeds are non-negative; 64 bits is plenty).
MAX_SEED = 2**64 - 1

State = TypeVar("State")


def check_sensing(value: object) -> str:
    """``value`` if it is one of :data:`SENSING_MODES`, else a one-line error."""
    if value not in SENSING_MODES:
        raise ConfigurationError(
            f"physics.sensing = {value!r}: use 'shared' (every sampled run measures through"
            " the car's sensor model) or 'physics_only' (the MuJoCo car alone)")
    return str(value)


@dataclass(frozen=True)
class SensorConfig:
    """Noise, latency and seed of a sensor model.

    Attributes
    ----------
    noise_std : (float, float, float, float)
        Standard deviations on ``(x, y, theta, psi)`` [m, m, rad, rad], each >= 0.
    latency : float
        [s], >= 0.
    seed : int
        Seed of the noise generator, in 0 .. :data:`MAX_SEED`.
    """

    noise_std: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    latency: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        noise = self.noise_std
        if (not isinstance(noise, tuple | list) or len(noise) != 4
                or any(isinstance(s, bool) or not isinstance(s, int | float)
                       or not (math.isfinite(s) and s >= 0.0) for s in noise)):
            raise ConfigurationError(
                "noise_std must be four finite non-negative standard deviations (x, y, theta,"
                f" psi), got {noise!r}")
        object.__setattr__(self, "noise_std", tuple(float(s) for s in noise))
        if not (isinstance(self.latency, int | float) and math.isfinite(self.latency)
                and self.latency >= 0.0):
            raise ConfigurationError(f"latency {self.latency!r} s must be finite and >= 0")
        if (isinstance(self.seed, bool) or not isinstance(self.seed, int)
                or not 0 <= self.seed <= MAX_SEED):
            raise ConfigurationError(f"seed {self.seed!r} must be an integer in 0..2**64 - 1")

    @property
    def noisy(self) -> bool:
        """Some noise standard deviation is positive."""
        return any(s > 0.0 for s in self.noise_std)

    @property
    def ideal(self) -> bool:
        """No noise and no latency: the measurement is the true state."""
        return not self.noisy and self.latency == 0.0

    def describe(self) -> str:
        """One line: ``noise std (x, y, theta, psi) = (...), latency 0.02 s, seed 0``."""
        return (f"noise std (x, y, theta, psi) = {self.noise_std}, latency {self.latency:g} s,"
                f" seed {self.seed}")


class Sensor:
    """The noise of a sensor model, drawn from its own generator.

    Parameters
    ----------
    config : SensorConfig
    """

    def __init__(self, config: SensorConfig) -> None:
        self.config = config
        self.noise_std = config.noise_std
        self.noisy = config.noisy
        self.latency = config.latency
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        """Re-seed the generator with ``seed`` (default: the config's); a plant's reset
        does, so that each run repeats."""
        self._rng = np.random.default_rng(self.config.seed if seed is None else seed)

    def measure(self, x: float, y: float, theta: float,
                psi: float) -> tuple[float, float, float, float]:
        """``(x, y, theta, psi)`` plus the next draw of noise (as is without noise)."""
        if self.noisy:
            e = self._rng.standard_normal(4)
            sx, sy, st, sp = self.noise_std
            x += sx * float(e[0])
            y += sy * float(e[1])
            theta += st * float(e[2])
            psi += sp * float(e[3])
        return x, y, theta, psi

    def draw(self, count: int) -> np.ndarray:
        """The next ``count`` draws, shape (count, 4) standard normals (compiled loops draw
        a run's noise beforehand): the same stream as ``count`` calls of :meth:`measure`."""
        return self._rng.standard_normal((count, 4))


@dataclass(frozen=True)
class _Period(Generic[State]):
    t0: float
    duration: float
    start: State
    command: object
    end: State


class DelayLine(Generic[State]):
    """A plant's state at ``t - latency`` from the periods it has integrated.

    The plant records each period (:meth:`push`) and asks for the delayed state
    (:meth:`at`) with a function that integrates its model from a period's start state over
    a part of it: ``integrate(start, command, tau) -> state`` for ``0 < tau < duration``.
    States at period boundaries are the recorded ones, not integrated again.

    Parameters
    ----------
    latency : float
        [s], > 0.
    """

    def __init__(self, latency: float) -> None:
        if not latency > 0.0:
            raise ConfigurationError(f"a delay line needs a latency > 0 s, got {latency!r}")
        self.latency = latency
        self._t_reset = 0.0
        self._reset_state: State | None = None
        self._periods: deque[_Period[State]] = deque()

    def reset(self, t: float, state: State) -> None:
        """Start again at time ``t`` [s] in ``state`` (held until ``latency`` has elapsed)."""
        self._t_reset = t
        self._reset_state = state
        self._periods.clear()

    def push(self, t0: float, duration: float, start: State, command: object,
             end: State) -> None:
        """Record a period of ``duration`` [s] from ``t0`` [s], ``start`` to ``end``."""
        self._periods.append(_Period(t0, duration, start, command, end))

    def at(self, t: float,
           integrate: Callable[[State, object, float], State]) -> tuple[float, State]:
        """``(t_d, state)``: the state at ``t_d = max(t_reset, t - latency)`` [s].

        Periods before the one that holds ``t_d`` are dropped (control instants only move
        forward).
        """
        td = t - self.latency
        periods = self._periods
        for i in range(len(periods) - 1, -1, -1):
            p = periods[i]
            offset = td - p.t0
            if offset < -SAME_INSTANT:
                continue
            for _ in range(i):
                periods.popleft()
            if offset >= p.duration - SAME_INSTANT:
                return p.t0 + p.duration, p.end
            if offset <= SAME_INSTANT:
                return p.t0, p.start
            return td, integrate(p.start, p.command, offset)
        assert self._reset_state is not None, "DelayLine.reset was not called"
        return self._t_reset, self._reset_state


__all__ = ["DEFAULT_SENSING", "DelayLine", "MAX_SEED", "SAME_INSTANT", "SENSING_MODES",
           "Sensor", "SensorConfig", "check_sensing"]
