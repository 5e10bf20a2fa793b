"""Test session setup: select MuJoCo's headless EGL backend before anything imports mujoco.

``MUJOCO_GL`` is read when ``mujoco`` is first imported; a test module that imports mujoco
before carsim would otherwise get the default (windowed) backend. Likewise OpenBLAS reads its
thread count when numpy is first imported.

Also: one run of each built-in scenario through both plants per session
(:func:`scenario_run`), shared by the agreement tests and the command-line tests so that the
paper's full-length runs happen once; a builder of small hand-made trajectories; the shipped
car's model and data (:func:`shipped_car`).

Every test runs in a fresh empty working directory (:func:`_own_working_directory`):
MuJoCo's default warning handler appends to ``./MUJOCO_LOG.TXT`` (a NaN state, an unstable
model), and carsim's default outputs go to ``./renders/``; neither may land in the checkout.
Tests find the repository through ``__file__``, never through the working directory.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")
# OpenBLAS threads on tiny matrices only contend: on 2 busy cores a 3x3 expm (one per instant
# in the closed form of (28)) measured 0.94 ms with the default threads, 0.08 ms with one.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from collections.abc import Callable  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402


@pytest.fixture(autouse=True)
def _own_working_directory(tmp_path_factory: pytest.TempPathFactory,
                           monkeypatch: pytest.MonkeyPatch) -> None:
    """Run the test in a new empty folder (not the test's ``tmp_path``, which stays empty)."""
    monkeypatch.chdir(tmp_path_factory.mktemp("cwd"))


@pytest.fixture(scope="session")
def scenario_run() -> Callable[[str], object]:
    """``scenario_run(name)``: the built-in scenario ``name`` through both plants, run once."""
    from carsim.experiment import run_scenario
    from carsim.scenario import get_scenario

    cache: dict[str, object] = {}

    def get(name: str) -> object:
        if name not in cache:
            cache[name] = run_scenario(get_scenario(name), "both")
        return cache[name]

    return get


@pytest.fixture
def shipped_car() -> Callable[[], tuple[object, object]]:
    """``shipped_car()``: a fresh ``(MjModel, MjData)`` of the shipped car at its home key,
    after ``mj_forward`` (so that it touches the floor)."""
    import mujoco

    from carsim.physics import DEFAULT_SCENE

    def make() -> tuple[object, object]:
        m = mujoco.MjModel.from_xml_path(str(DEFAULT_SCENE))
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, 0)
        mujoco.mj_forward(m, d)
        return m, d

    return make


@pytest.fixture
def make_trajectory() -> Callable[..., object]:
    """Build a :class:`~carsim.trajectory.Trajectory` from a few hand-written rows.

    ``make_trajectory(t, xy, ref_xy, ...)``: only what a test cares about is given; heading,
    steering, compensator and inputs default to zero, the reference's derivatives to zero.
    """
    from carsim.trajectory import Trajectory

    def build(t, xy, ref_xy=None, *, label="physics", theta=None, psi=None, compensator=None,
              inputs=None, M=np.pi / 3, signals=None, events=(), measured=None):
        t = np.asarray(t, dtype=float)
        n = len(t)
        xy = np.asarray(xy, dtype=float).reshape(n, 2)
        state = np.column_stack([
            xy,
            np.zeros(n) if theta is None else np.asarray(theta, dtype=float),
            np.zeros(n) if psi is None else np.asarray(psi, dtype=float),
        ])
        reference = np.zeros((n, 4, 2))
        if ref_xy is not None:
            reference[:, 0, :] = np.asarray(ref_xy, dtype=float).reshape(n, 2)
        comp = np.zeros((n, 3)) if compensator is None else np.asarray(compensator, float)
        inp = np.zeros((n, 2)) if inputs is None else np.asarray(inputs, dtype=float)
        meas = state.copy() if measured is None else np.asarray(measured, dtype=float)
        return Trajectory(label, t, state, meas, comp, inp, reference, M, 0.01,
                          {k: np.asarray(v, dtype=float) for k, v in (signals or {}).items()},
                          tuple(events))

    return build
