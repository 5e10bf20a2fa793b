"""The Gymnasium environment carsim/Track-v0: the API checker, seeding, rendering, and an
episode of the paper's controller that is ``carsim run``'s sampled run bit for bit."""

import math

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import carsim.env  # noqa: E402  (registers carsim/Track-v0)
from carsim.env import ENV_ID, STATE_SIZE, TrackEnv  # noqa: E402
from carsim.errors import ConfigurationError  # noqa: E402
from carsim.experiment import run_scenario  # noqa: E402
from carsim.roster import ROSTER  # noqa: E402
from carsim.scenario import get_scenario  # noqa: E402

#: A short lane change [s]: long enough to steer (the shift starts at once from y = 0.3 m).
SHORT_HORIZON = 3.0


def _short(**physics: object):
    sc = get_scenario("lane_change").with_(horizon=SHORT_HORIZON, tolerances={})
    if physics:
        import dataclasses

        sc = sc.with_(physics=dataclasses.replace(sc.physics, **physics))
    return sc


@pytest.mark.slow
@pytest.mark.parametrize("plant", ["kinematic", "physics", "single_track"])
def test_check_env_passes(plant: str) -> None:
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(ENV_ID, scenario=_short(), plant=plant, render_mode="rgb_array")
    check_env(env.unwrapped)
    env.close()


def test_make_by_module_path_registers_on_import() -> None:
    env = gymnasium.make(f"carsim.env:{ENV_ID}", scenario=_short(), plant="kinematic")
    obs, info = env.reset(seed=0)
    assert obs.shape == (STATE_SIZE + 2 * len(carsim.env.DEFAULT_PREVIEW),)
    assert obs.dtype == np.float64 and info["t"] == 0.0


def _episode_with_dfl(env: TrackEnv, seed: int | None = None):
    """Drive ``env`` with the scenario's own DFL controller; the logs of the episode."""
    sc = env.scenario
    ctrl = sc.controller()
    obs, info = env.reset(seed=seed)
    meas = info["measurement"]
    ctrl.reset(meas, sc.u1, sc.p1)
    states, measured, commands = [info["state"]], [tuple(obs[:4])], []
    done = False
    while not done:
        cmd = ctrl.update(meas, sc.control_period)
        commands.append((cmd.u1, cmd.p1, cmd.w))
        assert tuple(obs[4:7]) == (cmd.u1, cmd.p1, cmd.w)  # the env's compensator is the law's
        obs, _, terminated, truncated, info = env.step(np.array([cmd.mu1, cmd.mu2]))
        assert not terminated
        done = truncated
        meas = info["measurement"]
        states.append(info["state"])
        measured.append(tuple(obs[:4]))
    last = ctrl.update(meas, sc.control_period)  # logged by carsim run, never applied
    commands.append((last.u1, last.p1, last.w))
    return np.array(states), np.array(measured), np.array(commands)


@pytest.mark.parametrize(("plant", "physics"), [
    ("kinematic", {}),
    ("single_track", {}),
    ("physics", {}),
    ("physics", {"noise_std": (0.01, 0.01, 0.005, 0.0), "latency": 0.02, "seed": 3}),
    # the shared sensor model (physics.sensing = "shared"): the ideal car's noise and latency
    ("kinematic", {"noise_std": (0.01, 0.01, 0.005, 0.0), "latency": 0.015, "seed": 3}),
])
@pytest.mark.slow
def test_an_episode_of_the_papers_controller_is_carsim_run_bit_for_bit(
        plant: str, physics: dict) -> None:
    sc = _short(**physics)
    run = run_scenario(sc, plant).runs[ROSTER[plant].compared.label]
    env = TrackEnv(sc, plant)
    states, measured, commands = _episode_with_dfl(env)
    assert states.shape == run.state.shape
    np.testing.assert_array_equal(states, run.state)  # bit for bit, not close
    np.testing.assert_array_equal(measured, run.measured)
    np.testing.assert_array_equal(commands, run.compensator)


def test_reset_with_a_seed_is_deterministic_and_seeds_the_noise() -> None:
    sc = _short(noise_std=(0.01, 0.01, 0.0, 0.0))
    env = TrackEnv(sc, "physics")
    a, _ = env.reset(seed=5)
    b, _ = env.reset(seed=5)
    c, _ = env.reset(seed=6)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[:2], c[:2])  # another noise stream
    first, _ = TrackEnv(sc, "physics").reset()
    seeded, _ = TrackEnv(sc, "physics").reset(seed=sc.physics.seed)
    np.testing.assert_array_equal(first, seeded)  # the first reset uses the scenario's seed


def test_the_preview_is_the_reference_in_the_car_frame() -> None:
    env = TrackEnv(_short(), "kinematic", preview=(0.0, 1.0))
    obs, info = env.reset()
    sc = env.scenario
    x, y, th = obs[0], obs[1], obs[2]
    ref = sc.reference.sample_array(np.array([0.0, 1.0]))[:, 0, :]
    dx, dy = ref[:, 0] - x, ref[:, 1] - y
    forward = math.cos(th) * dx + math.sin(th) * dy
    left = -math.sin(th) * dx + math.cos(th) * dy
    np.testing.assert_allclose(obs[STATE_SIZE:], np.column_stack([forward, left]).ravel(),
                               rtol=0, atol=1e-15)
    ex, ey = info["error"]
    assert math.hypot(ex, ey) == pytest.approx(math.hypot(forward[0], left[0]), abs=1e-12)


def test_rewards_are_configurable() -> None:
    action = np.zeros(2)
    rewards = {}
    for reward in ("distance", "squared", lambda ex, ey: abs(ex)):
        env = TrackEnv(_short(), "kinematic", reward=reward)
        env.reset()
        _, rewards[str(reward)[:8]], _, _, info = env.step(action)
    ex, ey = info["error"]
    assert rewards["distance"] == -math.hypot(ex, ey)
    assert rewards["squared"] == -(ex * ex + ey * ey)
    assert rewards["<functio"] == abs(ex)


def test_max_error_terminates_and_the_horizon_truncates() -> None:
    env = TrackEnv(_short().with_(horizon=0.05), "kinematic", max_error=10.0)
    env.reset()
    steps = 0
    truncated = terminated = False
    while not (truncated or terminated):
        _, _, terminated, truncated, _ = env.step(np.zeros(2))
        steps += 1
    assert truncated and not terminated and steps == 5
    with pytest.raises(ConfigurationError, match="reset"):
        env.step(np.zeros(2))
    tight = TrackEnv(_short(), "kinematic", max_error=0.01)  # starts 0.3 m off the path
    tight.reset()
    assert tight.step(np.zeros(2))[2]


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"plant": "both"}, "one plant"),
    ({"reward": "huber"}, "choose one of"),
    ({"preview": (-1.0,)}, "offsets"),
    ({"render_mode": "human"}, "rgb_array"),
])
def test_bad_options_are_one_line_errors(kwargs: dict, message: str) -> None:
    with pytest.raises(ConfigurationError, match=message):
        TrackEnv(_short(), **{"plant": "kinematic", **kwargs})


@pytest.mark.slow
@pytest.mark.render
@pytest.mark.parametrize("plant", ["kinematic", "physics"])
def test_render_draws_the_car(plant: str) -> None:
    env = TrackEnv(_short(), plant, render_mode="rgb_array")
    env.reset()
    frame = env.render()
    assert frame is not None and frame.shape == (360, 480, 3) and frame.dtype == np.uint8
    assert frame.std() > 5.0  # a picture, not a blank frame
    env.close()
    env.close()


def test_the_preview_past_the_end_of_a_finite_reference_is_its_last_point() -> None:
    sc = get_scenario("waypoints")
    end = sc.reference.t_range[1]
    env = TrackEnv(sc.with_(horizon=0.03), "kinematic", preview=(end + 5.0,))
    obs, _ = env.reset()
    last = sc.reference.sample_array(np.array([end]))[0, 0, :]
    x, y, th = obs[0], obs[1], obs[2]
    dx, dy = last[0] - x, last[1] - y
    assert obs[STATE_SIZE] == pytest.approx(math.cos(th) * dx + math.sin(th) * dy, abs=1e-12)
