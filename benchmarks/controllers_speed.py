"""What a controller written in Python costs on the MuJoCo car, at 100 Hz.

The lane change (40 s, T = 10 ms: 4 000 periods of 10 physics steps) on the MuJoCo car:

* the DFL in the compiled loop (``carsim.fast``; JIT warm-up excluded),
* the DFL in the Python loop (``carsim.simulate.run_sampled``: ``MujocoPlant.advance``
  runs each period's ten steps in Python around ``mj_step``),
* each baseline in the Python loop,
* each baseline on the compiled plant (``carsim.fast.pyctl``: ``update`` in Python once per
  period, the period's physics steps compiled; what ``run_sampled_auto`` runs),
* each baseline's ``update`` alone, replayed on the logged measurements (its own cost).

Best of ``--repeat`` runs (default 2).

    PYTHONPATH=$PWD python benchmarks/controllers_speed.py [--repeat N]
"""

from __future__ import annotations

import argparse
import time

from carsim.controllers import ControllerSpec, PythonController
from carsim.experiment import make_physics_plant
from carsim.fast.dispatch import COMPILED_PLANT, run_sampled_auto
from carsim.plant import Measurement
from carsim.scenario import Scenario, get_scenario
from carsim.simulate import run_sampled

BASELINES = ("pure_pursuit", "stanley", "lqr")


def _args(sc: Scenario) -> tuple:
    return (sc.initial, sc.u1, sc.p1, sc.horizon, sc.control_period, "physics")


def best(fn, repeat: int) -> float:
    """Smallest wall time of ``repeat`` calls of ``fn`` [s]."""
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return min(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2)
    repeat = ap.parse_args().repeat
    sc = get_scenario("lane_change")
    n = round(sc.horizon / sc.control_period)

    def compiled() -> None:
        _, loop = run_sampled_auto(sc.controller(), make_physics_plant(sc), *_args(sc))
        assert loop == "compiled", loop

    compiled()  # JIT warm-up
    rows = [("dfl, compiled loop", best(compiled, repeat)),
            ("dfl, Python loop", best(lambda: run_sampled(sc.controller(), make_physics_plant(sc),
                                                          *_args(sc)), repeat))]
    alone = []
    for kind in BASELINES:
        bsc = sc.with_(control=ControllerSpec(kind))
        rows.append((f"{kind}, Python loop",
                     best(lambda bsc=bsc: run_sampled(bsc.controller(), make_physics_plant(bsc),
                                                      *_args(bsc)), repeat)))

        def pyctl(bsc: Scenario = bsc) -> None:
            _, loop = run_sampled_auto(bsc.controller(), make_physics_plant(bsc), *_args(bsc))
            assert loop == COMPILED_PLANT, loop

        pyctl()  # JIT warm-up
        rows.append((f"{kind}, compiled plant", best(pyctl, repeat)))
        traj = run_sampled(bsc.controller(), make_physics_plant(bsc), *_args(bsc))
        meas = [Measurement(float(t), *map(float, m)) for t, m in zip(traj.t, traj.measured,
                                                                       strict=True)]

        def replay(bsc: Scenario = bsc, meas: list[Measurement] = meas) -> None:
            ctl = bsc.controller()
            assert isinstance(ctl, PythonController)
            ctl.reset(meas[0], bsc.u1, bsc.p1)
            for m in meas:
                ctl.update(m, bsc.control_period)

        alone.append((f"{kind}: update() alone", best(replay, repeat)))
    base = rows[0][1]
    print(f"lane change on the MuJoCo car, {n} periods of T = {sc.control_period * 1e3:g} ms"
          f" ({sc.physics.timestep * 1e3:g} ms physics steps), best of {repeat}\n")
    print("| run | wall [s] | per period [µs] | × compiled DFL |")
    print("|---|---|---|---|")
    for name, t in rows + alone:
        print(f"| {name} | {t:.2f} | {t / n * 1e6:.0f} | {t / base:.1f} |")


if __name__ == "__main__":
    main()
