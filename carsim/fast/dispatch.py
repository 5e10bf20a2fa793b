"""Which closed loop runs a sampled-data run: compiled where it can, Python otherwise.

:func:`run_sampled_auto` has :func:`carsim.simulate.run_sampled`'s signature and result.
It runs a compiled loop (:func:`carsim.fast.loop.run_sampled_fast` for the DFL on the
MuJoCo plant, :func:`carsim.fast.kinematic.run_kinematic_fast` on the kinematic one,
:func:`carsim.fast.pyctl.run_sampled_pyctl` for a controller written in Python on the MuJoCo
plant: bit-identical logs, the same typed errors with the same partial log) whenever numba
imports and the loop supports the run, and the Python loop otherwise; the reason for the
Python loop is one line through ``note`` (default: :func:`say`, on stderr, each distinct
line once per process). Set ``CARSIM_LOOP=python`` to run the Python loop always (quietly:
the choice is the caller's). This is the one place that chooses: the compiled drivers run only what
they support and refuse anything else.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable

from carsim.console import ProgressFn
from carsim.controller import DFLController
from carsim.kinematic_plant import KinematicPlant
from carsim.kinematics import CarState
from carsim.plant import Plant
from carsim.simulate import LoopController, run_continuous, run_sampled
from carsim.trajectory import Trajectory

#: Environment variable choosing the loop: ``auto`` (default) or ``python``.
LOOP_ENV = "CARSIM_LOOP"
NoteFn = Callable[[str], None]
#: The loop of a controller written in Python whose plant steps in compiled code.
COMPILED_PLANT = "compiled plant"

_said: set[str] = set()


def say(text: str) -> None:
    """Print ``text`` on stderr, once per process for each distinct text."""
    if text not in _said:
        _said.add(text)
        print(text, file=sys.stderr)


def compiled_unavailable() -> str | None:
    """Why the compiled loop cannot be used at all in this process (``None`` if it can)."""
    choice = os.environ.get(LOOP_ENV, "auto")
    if choice == "python":
        return f"{LOOP_ENV}=python"
    try:
        import carsim.fast.loop  # noqa: F401 - imports numba
    except ImportError as exc:  # numba missing, or no MuJoCo shared library to bind
        return f"the compiled loop cannot be loaded: {exc}"
    except Exception as exc:  # noqa: BLE001 - e.g. LLVM cannot build the guard on this platform
        return f"the compiled loop cannot be loaded: {type(exc).__name__}: {exc}"
    return None


def run_sampled_auto(controller: LoopController, plant: Plant, initial: CarState, u1: float,
                     p1: float, horizon: float, period: float, label: str,
                     progress: ProgressFn | None = None,
                     note: NoteFn | None = None) -> tuple[Trajectory, str]:
    """``(trajectory, loop)``: the run through the compiled loop if it supports it.

    ``loop`` is ``"compiled"``, :data:`COMPILED_PLANT` (a controller written in Python on
    the compiled MuJoCo plant: :func:`carsim.fast.pyctl.run_sampled_pyctl`) or ``"python"``.
    Parameters, result and errors as :func:`carsim.simulate.run_sampled`; ``note`` gets the
    one-line reason whenever the Python loop runs (except when ``CARSIM_LOOP=python`` asked for it).
    """
    tell = note if note is not None else say
    why = compiled_unavailable()
    if not isinstance(controller, DFLController):
        if why is None and not isinstance(plant, KinematicPlant):
            from carsim.fast import pyctl

            why = pyctl.unsupported_reason(controller, plant, period)
            if why is None:
                return pyctl.run_sampled_pyctl(controller, plant, initial, u1, p1, horizon,
                                               period, label, progress), COMPILED_PLANT
        why = why or (f"the controller {getattr(controller, 'name', type(controller).__name__)}"
                      " is written in Python (the compiled loop runs the paper's DFL only)")
    elif why is None and isinstance(plant, KinematicPlant):
        from carsim.fast import kinematic

        why = kinematic.unsupported_reason(controller, plant)
        if why is None:
            traj = kinematic.run_kinematic_fast(controller, plant, initial, u1, p1, horizon,
                                                period, label)
            if progress is not None:  # a compiled kinematic run is short: once, at the end
                progress(float(traj.t[-1]), horizon)
            return traj, "compiled"
    elif why is None:
        from carsim.fast.loop import run_sampled_fast, unsupported_reason

        why = unsupported_reason(controller, plant, period)
        if why is None:
            return run_sampled_fast(controller, plant, initial, u1, p1, horizon, period,
                                    label, progress), "compiled"
    if not why.startswith(LOOP_ENV):
        tell(f"carsim: the {label} run uses the Python loop: {why}")
    return run_sampled(controller, plant, initial, u1, p1, horizon, period, label,
                       progress), "python"


def run_continuous_auto(controller: LoopController, initial: CarState, u1: float, p1: float,
                        horizon: float, period: float, label: str,
                        note: NoteFn | None = None) -> Trajectory:
    """:func:`carsim.simulate.run_continuous`, compiled where it can be.

    :func:`carsim.fast.continuous.run_continuous_fast` for the DFL on a built-in reference
    (its solution agrees with the reference form's to the integration's rounding, not bit
    for bit), the reference form (scipy calling the Python law) otherwise, with a one-line
    ``note`` why, except under ``CARSIM_LOOP=python``. A controller other than the DFL has
    no continuous-time law and keeps its sampled route, as in ``run_continuous``.
    """
    if not isinstance(controller, DFLController):
        return run_continuous(controller, initial, u1, p1, horizon, period, label)
    why: str | None
    if os.environ.get(LOOP_ENV, "auto") == "python":
        why = f"{LOOP_ENV}=python"
    else:
        try:
            from carsim.fast import continuous
        except ImportError as exc:
            why = f"the compiled integrator cannot be loaded: {exc}"
        else:
            why = continuous.unsupported_reason(controller)
            if why is None:
                return continuous.run_continuous_fast(controller, initial, u1, p1, horizon,
                                                      period, label)
    if not why.startswith(LOOP_ENV):
        (note if note is not None else say)(
            f"carsim: the {label} run uses scipy's integrator: {why}")
    return run_continuous(controller, initial, u1, p1, horizon, period, label)


__all__ = ["COMPILED_PLANT", "LOOP_ENV", "compiled_unavailable", "run_continuous_auto",
           "run_sampled_auto", "say"]
