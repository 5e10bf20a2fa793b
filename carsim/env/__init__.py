"""A Gymnasium environment of carsim's tracking task: ``carsim/Track-v0``.

Importing this module registers the environment (it needs the ``gym`` extra,
``pip install carsim[gym]``)::

    import gymnasium
    import carsim.env  # registers carsim/Track-v0

    env = gymnasium.make("carsim/Track-v0", scenario="lane_change", plant="physics")
    # or, without the import: gymnasium.make("carsim.env:carsim/Track-v0", ...)

One step is one control period of the scenario, through the same plant as ``carsim run``
(:data:`carsim.roster.ROSTER`: ``kinematic``, ``physics``, ``single_track``).

Action
    ``(mu1, mu2)``: the jerk of the drive speed [m/s^3] and the rate of the steering
    coordinate ``w`` [1/s], held over the period: the inputs of the paper's compensator
    ``u1' = p1, p1' = mu1, w' = mu2`` with ``psi = M tanh(w)``. The environment keeps the
    compensator state ``(u1, p1, w)`` and hands the plant the command profile of the period
    (:class:`carsim.plant.Command`), exactly as the paper's controller does, so an episode
    driven by :class:`carsim.controller.DFLController` reproduces ``carsim run`` bit for
    bit. The action is applied as given (wrap in ``gymnasium.wrappers.ClipAction`` to clip
    it to :attr:`TrackEnv.action_space`).
Observation
    ``[x, y, theta, psi, u1, p1, w, dx_1, dy_1, ..., dx_K, dy_K]`` (float64): the measured
    state [m, m, rad, rad] (with the plant's sensor model: noise and latency of the MuJoCo
    car), the compensator state [m/s, m/s^2, -], and the reference ``preview`` seconds ahead
    as positions in the measured car frame (``dx`` forward, ``dy`` to the left) [m]; the
    first default offset, 0 s, is the current tracking error seen from the car (past the
    end of a reference defined on a finite interval, its last point).
Reward
    ``-|p - p_ref|`` [m] of the true rear-axle position at the end of the step
    (``reward="distance"``), ``-|p - p_ref|^2`` (``"squared"``), or a callable
    ``(e_x, e_y) -> float`` of the true error [m].
Episode
    Truncated after the scenario's horizon (``horizon / control_period`` steps);
    terminated when the plant fails (a MuJoCo car turned over: ``info["failure"]``) or the
    tracking error exceeds ``max_error`` [m] (default: never).
Seeding
    ``reset(seed=s)`` seeds the measurement noise of the MuJoCo car with ``s``; the first
    ``reset()`` without a seed uses the scenario's ``physics.seed`` (as ``carsim run``),
    later ones a seed drawn from the environment's generator. The start is the scenario's.
Rendering
    ``render_mode="rgb_array"``: a frame (H, W, 3) uint8 of the MuJoCo car model at the
    true pose, rendered off-screen (EGL) with the preview points as white balls.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from carsim.errors import CarsimError, ConfigurationError
from carsim.experiment import check_plant_car
from carsim.kinematics import CarState, w_from_steering
from carsim.plant import Command, Measurement, Plant
from carsim.roster import PHYSICS, ROSTER, parse_plants, resolve
from carsim.scenario import Scenario
from carsim.scenario_file import resolve_scenario
from carsim.timing import time_grid

#: The registered id.
ENV_ID = "carsim/Track-v0"
#: Default preview offsets [s]: now and every half second for 2 s.
DEFAULT_PREVIEW = (0.0, 0.5, 1.0, 1.5, 2.0)
#: Default bounds of the action space: jerk [m/s^3] and steering-coordinate rate [1/s].
DEFAULT_MAX_JERK = 2.0
DEFAULT_MAX_STEER_RATE = 2.0
#: Observation entries before the preview: measured (x, y, theta, psi), then (u1, p1, w).
STATE_SIZE = 7
#: Rendered frame size [px] (even; within the scene's off-screen buffer).
DEFAULT_RENDER_SIZE = (480, 360)

RewardFn = Callable[[float, float], float]
_REWARDS: dict[str, RewardFn] = {
    "distance": lambda ex, ey: -math.hypot(ex, ey),
    "squared": lambda ex, ey: -(ex * ex + ey * ey),
}


class TrackEnv(gymnasium.Env[np.ndarray, np.ndarray]):
    """Track a scenario's reference with one plant; see the module docstring.

    Parameters
    ----------
    scenario : str or Scenario
        A built-in scenario's name, a scenario file (``*.toml``), or a :class:`Scenario`.
    plant : str
        One plant of the roster: ``"kinematic"``, ``"physics"`` or ``"single_track"``.
    preview : sequence of float
        Offsets [s] >= 0 of the previewed reference positions.
    reward : {"distance", "squared"} or callable(e_x, e_y) -> float
        Reward of a step from the true tracking error [m].
    max_error : float, optional
        Terminate when the true tracking error exceeds it [m].
    max_jerk, max_steer_rate : float
        Bounds of :attr:`action_space` [m/s^3], [1/s] (not enforced; see the module).
    render_mode : {"rgb_array"}, optional
    render_size : (int, int)
        Frame width and height [px].
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, scenario: str | Scenario = "lane_change", plant: str = PHYSICS.name, *,
                 preview: Sequence[float] = DEFAULT_PREVIEW,
                 reward: str | RewardFn = "distance", max_error: float | None = None,
                 max_jerk: float = DEFAULT_MAX_JERK,
                 max_steer_rate: float = DEFAULT_MAX_STEER_RATE,
                 render_mode: str | None = None,
                 render_size: tuple[int, int] = DEFAULT_RENDER_SIZE) -> None:
        sc = resolve_scenario(scenario) if isinstance(scenario, str) else scenario
        if not isinstance(sc, Scenario):
            raise ConfigurationError(
                f"scenario must be a name, a .toml file or a carsim Scenario, got {scenario!r}")
        names = parse_plants(plant, "plant")
        if len(names) != 1:
            raise ConfigurationError(
                f"plant {plant!r}: the environment drives one plant; choose one of"
                f" {', '.join(ROSTER.names())}")
        self.plant_name = names[0]
        self.preview = tuple(float(s) for s in preview)
        if not all(math.isfinite(s) and s >= 0 for s in self.preview):
            raise ConfigurationError(f"preview {tuple(preview)!r}: offsets must be finite >= 0 s")
        if isinstance(reward, str):
            if reward not in _REWARDS:
                raise ConfigurationError(
                    f"reward {reward!r}: choose one of {', '.join(_REWARDS)} or pass a callable"
                    " (e_x, e_y) -> float")
            self._reward = _REWARDS[reward]
        elif callable(reward):
            self._reward = reward
        else:
            raise ConfigurationError(f"reward {reward!r} is neither a name nor a callable")
        if max_error is not None and not max_error > 0:
            raise ConfigurationError(f"max_error {max_error!r} must be > 0 m (or None)")
        self.max_error = max_error
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigurationError(f"render_mode {render_mode!r}: only 'rgb_array' is offered")
        self.render_mode = render_mode
        self.render_size = (int(render_size[0]), int(render_size[1]))
        self.scenario = sc
        self.period = sc.control_period
        self.times = time_grid(sc.horizon, sc.control_period)
        self._make = resolve(ROSTER[self.plant_name].factory)
        self._noisy = any(sc.physics.noise_std)
        self._built_seed = sc.physics.seed
        self.plant: Plant = self._build(sc.physics.seed)
        high = np.array([max_jerk, max_steer_rate], dtype=np.float64)
        self.action_space = spaces.Box(-high, high, dtype=np.float64)
        size = STATE_SIZE + 2 * len(self.preview)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float64)
        self._k = 0
        self._done = True
        self._seeded_once = False
        self._u1 = self._p1 = self._w = 0.0
        self._meas = Measurement(0.0, 0.0, 0.0, 0.0, 0.0)
        self._renderer: Any = None

    # ------------------------------------------------------------------ plant

    def _build(self, seed: int) -> Plant:
        sc = self.scenario
        if seed != sc.physics.seed:
            sc = sc.with_(physics=dataclasses.replace(sc.physics, seed=seed))
        plant = self._make(sc)
        check_plant_car(plant, sc)
        return plant

    # ------------------------------------------------------------------ Gymnasium API

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if seed is not None:
            noise_seed = int(seed)
        elif not self._seeded_once:
            noise_seed = self.scenario.physics.seed
        else:
            noise_seed = int(self.np_random.integers(2**31 - 1))
        self._seeded_once = True
        if self._noisy and noise_seed != self._built_seed:
            self.plant = self._build(noise_seed)
            self._built_seed = noise_seed
            self.close()  # the renderer drew the car that was replaced
        sc = self.scenario
        meas = self.plant.reset(sc.initial, sc.u1)
        self._u1, self._p1 = float(sc.u1), float(sc.p1)
        self._w = w_from_steering(meas.psi, sc.params.M)  # as DFLController.reset
        self._meas = meas
        self._k = 0
        self._done = False
        return self._observation(), self._info(self.plant.true_state())

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._done:
            raise ConfigurationError("the episode is over; call reset() first")
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (2,):
            raise ConfigurationError(f"action must be (mu1, mu2), got shape {a.shape}")
        mu1, mu2 = float(a[0]), float(a[1])
        sc, T = self.scenario, self.period
        if sc.w_source == "measured":  # as DFLController.update
            M = sc.params.M
            limit = M * (1.0 - sc.policy.steering_margin)
            self._w = w_from_steering(max(-limit, min(limit, self._meas.psi)), M)
        t = float(self.times[self._k])
        cmd = Command(t, self._u1, self._p1, mu1, self._w, mu2, sc.params.M)
        self._u1 += T * (self._p1 + 0.5 * mu1 * T)
        self._p1 += mu1 * T
        self._w += mu2 * T
        failure: str | None = None
        try:
            m = self.plant.advance(cmd, T)
        except CarsimError as exc:
            failure = f"{type(exc).__name__}: {exc}"
        self._k += 1
        if failure is None:
            # The controller's clock is the grid (as carsim.simulate.run_sampled).
            self._meas = Measurement(float(self.times[self._k]), m.x, m.y, m.theta, m.psi)
        truth = self.plant.true_state()
        info = self._info(truth)
        ex, ey = info["error"]
        reward = float(self._reward(ex, ey))
        terminated = failure is not None or (self.max_error is not None
                                             and math.hypot(ex, ey) > self.max_error)
        truncated = not terminated and self._k >= len(self.times) - 1
        if failure is not None:
            info["failure"] = failure
        self._done = terminated or truncated
        return self._observation(), reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        if self.render_mode is None:
            gymnasium.logger.warn("render() without render_mode: pass render_mode='rgb_array'")
            return None
        from carsim.env.render import EnvRenderer

        if self._renderer is None:
            self._renderer = EnvRenderer(self.plant, *self.render_size)
        truth = self.plant.true_state()
        return self._renderer.frame(truth, self._preview_points(), self.scenario.params.L)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ------------------------------------------------------------------ helpers

    @property
    def measurement(self) -> Measurement:
        """The last measurement (what a controller would read at the current instant)."""
        return self._meas

    def _preview_points(self) -> np.ndarray:
        """The previewed reference positions [m], shape (K, 2); past the end of a reference
        defined on a finite interval (waypoints), its last point."""
        ref = self.scenario.reference
        lo, hi = ref.t_range
        t = np.clip(float(self.times[self._k]) + np.array(self.preview), lo, hi)
        return ref.sample_array(t)[:, 0, :]

    def _observation(self) -> np.ndarray:
        m = self._meas
        ref = self._preview_points()
        c, s = math.cos(m.theta), math.sin(m.theta)
        dx, dy = ref[:, 0] - m.x, ref[:, 1] - m.y
        rel = np.column_stack([c * dx + s * dy, -s * dx + c * dy]).ravel()
        head = [m.x, m.y, m.theta, m.psi, self._u1, self._p1, self._w]
        return np.concatenate([np.array(head, dtype=np.float64), rel])

    def _info(self, truth: CarState) -> dict[str, Any]:
        t = float(self.times[self._k])
        ref = self.scenario.reference.sample_array(np.array([t]))[0, 0, :]
        return {"t": t, "measurement": self._meas,
                "state": (truth.x, truth.y, truth.theta, truth.psi),
                "error": (float(truth.x - ref[0]), float(truth.y - ref[1]))}


def register() -> None:
    """Register :data:`ENV_ID` with Gymnasium (done on import; a second call does nothing)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="carsim.env:TrackEnv")


register()

__all__ = ["DEFAULT_PREVIEW", "ENV_ID", "TrackEnv", "register"]
