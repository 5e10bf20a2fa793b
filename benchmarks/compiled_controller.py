"""What a compiled controller could save on the MuJoCo car, at 100 Hz.

The lane change (40 s, T = 10 ms: 4 000 periods of 10 physics steps) on the MuJoCo car:

* the DFL in the compiled loop (the floor: plant and controller compiled),
* a controller whose ``update`` costs nothing (it returns one ``Drive``) on the compiled
  plant (``carsim.fast.pyctl``): the per-period cost of calling any controller from Python,
* pure pursuit on the compiled plant (a controller written in Python),
* the cost of one call of a numba ``@njit`` kernel from Python (six floats in, two out):
  what an ``update`` pays to run its arithmetic compiled,
* with ``--cold``, the JIT compile time of the compiled plant's per-period loop from an
  empty numba cache (a loop with a user's controller compiled into it would be compiled
  afresh for every controller).

Best of ``--repeat`` runs (default 3).

    PYTHONPATH=$PWD python benchmarks/compiled_controller.py [--repeat N] [--cold]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile

import numba
from controllers_speed import best  # the same timing as the per-period table

from carsim.controllers import ControllerSpec, Drive, PythonController
from carsim.experiment import make_physics_plant
from carsim.fast.dispatch import COMPILED_PLANT, run_sampled_auto
from carsim.scenario import Scenario, get_scenario


class Idle:
    """A controller whose update costs nothing: the reference's start speed, no steering."""

    def reset(self, scenario: object, first: object) -> None:
        self.drive = Drive(1.0, 0.0)

    def update(self, m: object) -> Drive:
        return self.drive


@numba.njit(cache=True)
def _kernel(x: float, y: float, theta: float, psi: float, rx: float,
            ry: float) -> tuple[float, float]:
    return x - rx + theta, y - ry + psi




def run(sc: Scenario, controller: object, want: str) -> None:
    _, loop = run_sampled_auto(controller, make_physics_plant(sc), sc.initial, sc.u1, sc.p1,
                               sc.horizon, sc.control_period, "physics")
    assert loop == want, loop


def cold_compile() -> float:
    """Seconds of the first pure-pursuit run in a fresh process with an empty numba cache,
    minus a warm run's."""
    code = ("import time\nfrom carsim.scenario_file import scenario_from_dict\n"
            "from carsim.experiment import make_physics_plant\n"
            "from carsim.fast.dispatch import run_sampled_auto\n"
            "sc = scenario_from_dict({'base': 'lane_change', 'horizon': 1.0,"
            " 'controller': {'kind': 'pure_pursuit'}})\n"
            "ts = []\nfor _ in range(2):\n    p = make_physics_plant(sc)\n"
            "    t0 = time.perf_counter()\n"
            "    run_sampled_auto(sc.controller(), p, sc.initial, sc.u1, sc.p1, sc.horizon,"
            " sc.control_period, 'physics')\n    ts.append(time.perf_counter() - t0)\n"
            "print(ts[0] - ts[1])\n")
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        out = subprocess.run([sys.executable, "-c", code], env=env, check=True,
                             capture_output=True, text=True).stdout
    return float(out.split()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--cold", action="store_true", help="also time a cold JIT compile")
    args = ap.parse_args()
    sc = get_scenario("lane_change")
    pp = sc.with_(control=ControllerSpec("pure_pursuit"))
    n = round(sc.horizon / sc.control_period)

    def idle_run() -> None:
        run(sc, PythonController(Idle(), sc, sc.policy.steering_margin), COMPILED_PLANT)

    run(sc, sc.controller(), "compiled")  # JIT warm-up of both loops
    idle_run()
    rows = [("dfl, compiled loop", best(lambda: run(sc, sc.controller(), "compiled"),
                                        args.repeat)),
            ("idle controller, compiled plant", best(idle_run, args.repeat)),
            ("pure_pursuit, compiled plant", best(lambda: run(pp, pp.controller(),
                                                              COMPILED_PLANT), args.repeat))]
    _kernel(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    calls = 100_000

    def kernel_calls() -> None:
        for _ in range(calls):
            _kernel(1.0, 2.0, 0.1, 0.2, 0.5, 0.5)

    per_call = best(kernel_calls, args.repeat) / calls
    floor = rows[0][1]
    print(f"lane change on the MuJoCo car, {n} periods of T = {sc.control_period * 1e3:g} ms,"
          f" best of {args.repeat}\n")
    print("| run | wall [s] | per period [µs] | × compiled DFL |")
    print("|---|---|---|---|")
    for name, wall in rows:
        print(f"| {name} | {wall:.2f} | {wall / n * 1e6:.0f} | {wall / floor:.1f} |")
    print(f"\none @njit kernel call from Python (6 floats in, 2 out): {per_call * 1e6:.2f} µs")
    if args.cold:
        print(f"cold JIT compile of the compiled plant's period loop: {cold_compile():.1f} s")


if __name__ == "__main__":
    main()
