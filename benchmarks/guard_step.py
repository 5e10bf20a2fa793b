"""Cost of the guarded physics step (carsim.fast.guard) against plain mj_step2 + mj_step1.

Both variants run from numba-compiled code, ``n`` steps per block, with MuJoCo's profiling
timers off (as in the compiled loop). Blocks alternate between the variants (the order
swapped every round) and are timed on the thread's CPU clock, from the same state (the car:
its keyframe); the machine is shared, so the report is the median over rounds of each
variant's ns per step and of the paired difference (guarded - plain, same round), with its
quartiles.

Three measurements: the guard alone (the same IR compiled around ``mj_checkVel`` +
``mj_checkPos`` of a model without degrees of freedom, two near-empty MuJoCo calls, against
those two calls made directly: the guard's own cost in ns), a one-body model (a cheap real
step) and carsim's car (``carsim.physics.DEFAULT_SCENE``: the relative cost in a real step).
A real step's own noise on a shared machine is larger than the guard's cost; hence also
``--instructions``.

``--instructions`` counts instructions instead (the machine's load does not change them):
the script re-runs itself under ``valgrind --tool=callgrind`` with instrumentation off, and
switches it on (``callgrind_control``) around one block of each variant.

    PYTHONPATH=$PWD python benchmarks/guard_step.py [--rounds 41] [--steps 2000]
    PYTHONPATH=$PWD python benchmarks/guard_step.py --instructions   # ~1 min
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import llvmlite.binding as llvm
import mujoco
import numba
import numpy as np

from carsim.fast import guard, mjbind
from carsim.physics import DEFAULT_SCENE

EMPTY_XML = "<mujoco><worldbody><body><freejoint/><geom size='.1'/></body></worldbody></mujoco>"
_INNER = "CARSIM_GUARD_CALLGRIND"  # set (to the dump directory) in the run under callgrind

# The guard around two near-empty MuJoCo calls (no degrees of freedom: nothing to check).
_ALONE = "carsim_bench_guarded_checks"
_engine, _alone_address, _ = guard._compile(guard._KEY, "mj_checkVel", "mj_checkPos", _ALONE,
                                            "carsim_bench_unused_handler")
llvm.add_symbol(_ALONE, _alone_address)
_sig = numba.types.void(numba.types.voidptr, numba.types.voidptr)
_check_vel = numba.types.ExternalFunction("mj_checkVel", _sig)
_check_pos = numba.types.ExternalFunction("mj_checkPos", _sig)
_guarded_checks = numba.types.ExternalFunction(
    _ALONE, numba.types.intc(numba.types.voidptr, numba.types.voidptr))


@numba.njit(nogil=True)
def _plain(mp: int, dp: int, n: int) -> int:
    for _ in range(n):
        mjbind.mj_step2(mp, dp)
        mjbind.mj_step1(mp, dp)
    return 0


@numba.njit(nogil=True)
def _guarded(mp: int, dp: int, n: int) -> int:
    for _ in range(n):
        s = guard.guarded_step21(mp, dp)
        if s != 0:
            return s
    return 0


@numba.njit(nogil=True)
def _plain_checks(mp: int, dp: int, n: int) -> int:
    for _ in range(n):
        _check_vel(mp, dp)
        _check_pos(mp, dp)
    return 0


@numba.njit(nogil=True)
def _guarded_checks_loop(mp: int, dp: int, n: int) -> int:
    for _ in range(n):
        s = _guarded_checks(mp, dp)
        if s != 0:
            return s
    return 0


def _measure(name: str, model: mujoco.MjModel, rounds: int, steps: int,
             plain: Callable[[int, int, int], int] = _plain,
             guarded: Callable[[int, int, int], int] = _guarded) -> None:
    data = mujoco.MjData(model)
    start = mujoco.MjData(model)
    if model.nkey:
        mujoco.mj_resetDataKeyframe(model, start, 0)
    mujoco.mj_forward(model, start)
    mp, dp = model._address, data._address
    fns = {"plain": plain, "guarded": guarded}
    times: dict[str, list[float]] = {k: [] for k in fns}
    for r in range(rounds + 1):
        order = list(fns) if r % 2 == 0 else list(fns)[::-1]
        for key in order:
            mujoco.mj_copyData(data, model, start)
            t0 = time.thread_time_ns()
            status = fns[key](mp, dp, steps)
            t1 = time.thread_time_ns()
            if status != 0:
                raise RuntimeError(f"{name}: guarded step failed: {guard.last_error()}")
            if r > 0:  # round 0 warms up (compilation, caches)
                times[key].append((t1 - t0) / steps)
    tp, tg = np.array(times["plain"]), np.array(times["guarded"])
    q1, q2, q3 = np.percentile(tg - tp, [25, 50, 75])
    print(f"{name:5s}: plain {np.median(tp):8.1f} ns/step, guarded {np.median(tg):8.1f}"
          f" ns/step; guarded - plain (paired) median {q2:+6.1f} ns [IQR {q1:+.1f}, {q3:+.1f}]"
          f" = {100.0 * q2 / np.median(tp):+.2f} %")


def _total(path: Path) -> int:
    """The ``totals:`` line of a callgrind dump."""
    for line in reversed(path.read_text().splitlines()):
        if line.startswith("totals:"):
            return int(line.split()[1])
    raise RuntimeError(f"no totals in {path}")


def _count(name: str, model: mujoco.MjModel, steps: int, dumps: Path,
           plain: Callable[[int, int, int], int] = _plain,
           guarded: Callable[[int, int, int], int] = _guarded) -> None:
    """Instructions per step of each variant (inside callgrind).

    Each variant is counted over 0 and over ``steps`` steps from the same state; the
    difference removes what the instrumented window holds besides the steps (the return
    from ``callgrind_control``, the call into the compiled function).
    """
    data, start = mujoco.MjData(model), mujoco.MjData(model)
    if model.nkey:
        mujoco.mj_resetDataKeyframe(model, start, 0)
    mujoco.mj_forward(model, start)
    pid = str(os.getpid())

    def counted(fn: Callable[[int, int, int], int], n: int) -> int:
        mujoco.mj_copyData(data, model, start)
        for cmd in (["-z"], ["-i", "on"]):
            subprocess.run(["callgrind_control", *cmd, pid], check=True, capture_output=True)
        fn(model._address, data._address, n)
        for cmd in (["-i", "off"], ["-d"]):
            subprocess.run(["callgrind_control", *cmd, pid], check=True, capture_output=True)
        _DUMPS[0] += 1
        return _total(dumps / f"cg.out.{_DUMPS[0]}")

    per_step = {}
    for key, fn in (("plain", plain), ("guarded", guarded)):
        fn(model._address, data._address, 0)  # compiled before counting
        per_step[key] = (counted(fn, steps) - counted(fn, 0)) / steps
    p, g = per_step["plain"], per_step["guarded"]
    print(f"{name:5s}: plain {p:10.1f} instructions/step, guarded {g:10.1f};"
          f" guarded - plain {g - p:+.1f}")


_DUMPS = [0]  # callgrind dumps written so far (cg.out.1, cg.out.2, ...)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rounds", type=int, default=41, help="timed rounds per model")
    parser.add_argument("--steps", type=int, default=2000, help="steps per timed block")
    parser.add_argument("--instructions", action="store_true",
                        help="count instructions under callgrind instead of timing")
    args = parser.parse_args()
    car = mujoco.MjModel.from_xml_path(str(DEFAULT_SCENE))
    empty = mujoco.MjModel.from_xml_string(EMPTY_XML)
    nothing = mujoco.MjModel.from_xml_string("<mujoco/>")
    inner = os.environ.get(_INNER)
    if args.instructions and not inner:
        with tempfile.TemporaryDirectory() as tmp:
            cmd = ["valgrind", "--tool=callgrind", "--instr-atstart=no",
                   f"--callgrind-out-file={tmp}/cg.out", sys.executable, *sys.argv]
            env = dict(os.environ, **{_INNER: tmp})
            sys.exit(subprocess.run(cmd, env=env, stderr=subprocess.DEVNULL).returncode)
    with guard.installed(), mjbind.timers_paused():
        if inner:
            _count("alone", nothing, 10 * args.steps, Path(inner), _plain_checks,
                   _guarded_checks_loop)
            _count("empty", empty, 10 * args.steps, Path(inner))
            _count("car", car, args.steps, Path(inner))
            return
        _measure("alone", nothing, args.rounds, 500 * args.steps, _plain_checks,
                 _guarded_checks_loop)
        _measure("empty", empty, args.rounds, 20 * args.steps)
        _measure("car", car, args.rounds, args.steps)


if __name__ == "__main__":
    main()
