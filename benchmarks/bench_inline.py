"""What a function call costs in the plant's Ackermann maths: inlined vs called.

* per physics step (``MujocoPlant._run``, which now calls
  :func:`carsim.physics.steps.servo_targets`, the one source it shares with the compiled
  loop): the knuckle servo targets of a steering angle and rate -- exact Ackermann angles
  plus the rate feed-forward -- written inline, vs the same arithmetic behind one function
  call returning both targets (what the Python loop pays for the one source);
* per control period (``_finish``, ``true_state``, ``diagnostics``, ``_measure``): the
  inverse Ackermann map inline vs :func:`carsim.ackermann.bicycle_angle` vs the plant's
  ``_psi_of`` method (method call + that function).

Prints the time per evaluation (best of ``--repeat`` runs of ``--number`` evaluations,
``timeit``) and the difference. Compare with the ~8 us of one physics step
(``benchmarks/bench_plant.py``).

    python benchmarks/bench_inline.py [--number 200000] [--repeat 7]
"""

from __future__ import annotations

import argparse
import math
import timeit

from carsim.ackermann import bicycle_angle, half_track_ratio
from carsim.physics import MujocoPlant

C = half_track_ratio(1.0, 0.6)


def _knuckle_targets(psi: float, rate: float, c: float) -> tuple[float, float]:
    t = math.tan(psi)
    a = 1.0 - c * t
    b = 1.0 + c * t
    s = (1.0 + t * t) * rate
    return math.atan(t / a) + s / (a * a + t * t), math.atan(t / b) + s / (b * b + t * t)


def per_step(number: int, repeat: int) -> tuple[float, float]:
    """(inline, called) seconds per evaluation of the two knuckle targets."""
    setup = ("ctrl = [0.0, 0.0, 0.0]; c = C; psi = 0.4; rate = 0.01; tan = math.tan;"
             " atan = math.atan")
    inline = """\
t = tan(psi)
a = 1.0 - c * t
b = 1.0 + c * t
s = (1.0 + t * t) * rate
ctrl[1] = atan(t / a) + s / (a * a + t * t)
ctrl[2] = atan(t / b) + s / (b * b + t * t)
"""
    called = "ctrl[1], ctrl[2] = f(psi, rate, c)"
    g = {"C": C, "math": math, "f": _knuckle_targets}
    ti = min(timeit.repeat(inline, setup, number=number, repeat=repeat, globals=g)) / number
    tc = min(timeit.repeat(called, setup, number=number, repeat=repeat, globals=g)) / number
    return ti, tc


def per_period(number: int, repeat: int) -> tuple[float, float, float]:
    """(inline, function, plant method) seconds per inverse-Ackermann evaluation."""
    plant = MujocoPlant()
    blk = plant._read_block()
    setup = "blk = B; c = C; psi_of = P._psi_of"
    inline = """\
tl, tr = math.tan(blk[6]), math.tan(blk[7])
psi = 0.5 * (math.atan(tl / (1.0 + c * tl)) + math.atan(tr / (1.0 - c * tr)))
"""
    g = {"B": blk, "C": C, "P": plant, "math": math, "f": bicycle_angle}
    t = [min(timeit.repeat(stmt, setup, number=number, repeat=repeat, globals=g)) / number
         for stmt in (inline, "psi = f(blk[6], blk[7], c)", "psi = P._psi_of(blk)")]
    return t[0], t[1], t[2]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--number", type=int, default=200_000)
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    si, sc = per_step(args.number, args.repeat)
    pi, pf, pm = per_period(args.number, args.repeat)
    print("| evaluation | inline [ns] | called [ns] | call cost [ns] |\n|---|---|---|---|")
    print(f"| knuckle targets, per physics step | {si * 1e9:.0f} | {sc * 1e9:.0f} |"
          f" {(sc - si) * 1e9:.0f} |")
    print(f"| inverse Ackermann, per period: ackermann.bicycle_angle | {pi * 1e9:.0f} |"
          f" {pf * 1e9:.0f} | {(pf - pi) * 1e9:.0f} |")
    print(f"| inverse Ackermann, per period: plant._psi_of | {pi * 1e9:.0f} |"
          f" {pm * 1e9:.0f} | {(pm - pi) * 1e9:.0f} |")


if __name__ == "__main__":
    main()
