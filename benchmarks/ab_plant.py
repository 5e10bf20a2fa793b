"""A/B timing of the MuJoCo plant in two checkouts of carsim, interleaved in one session.

Runs ``benchmarks/bench_plant.py --json`` as a subprocess with ``PYTHONPATH`` set to each
checkout in turn (A, B, A, B, ...), so a spell of load on a shared machine hits both alike,
then prints, per row, the best CPU time per physics step (``call:`` rows: per call) of each
side over all rounds, the physics steps per second, and the ratio B / A of the throughputs
(> 1: B is faster).

Usage::

    git worktree add /tmp/carsim-old <commit>
    python benchmarks/ab_plant.py --a /tmp/carsim-old --b . [--rounds 3] [--steps 20000]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parent / "bench_plant.py"


def _run(root: Path, extra: list[str]) -> dict[str, float]:
    env = dict(os.environ, PYTHONPATH=str(root.resolve()))
    out = subprocess.run([sys.executable, str(BENCH), "--json", *extra], env=env, check=True,
                         capture_output=True, text=True, cwd=root)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--a", type=Path, required=True, help="checkout A (e.g. the old code)")
    ap.add_argument("--b", type=Path, required=True, help="checkout B (e.g. the new code)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeat", type=int, default=3, help="repeats inside each subprocess")
    ap.add_argument("--horizon", type=float, default=10.0)
    ap.add_argument("--steering", choices=("servo", "linkage"), default="servo")
    args = ap.parse_args(argv)
    extra = ["--steps", str(args.steps), "--repeat", str(args.repeat),
             "--horizon", str(args.horizon), "--steering", args.steering]
    runs: dict[str, list[dict[str, float]]] = {"A": [], "B": []}
    for i in range(args.rounds):
        for side, root in (("A", args.a), ("B", args.b)):
            runs[side].append(_run(root, extra))
            print(f"round {i + 1}/{args.rounds} {side} done", file=sys.stderr)
    print(f"A = {args.a}, B = {args.b}; {args.rounds} interleaved rounds, each the best of"
          f" {args.repeat}; CPU time; steering {args.steering}\n")
    print("| row | A us per step (call) | B us per step (call) | A steps/s | B steps/s |"
          " B/A throughput | B/A median of rounds |\n|---|---|---|---|---|---|---|")
    for row in runs["A"][0]:
        a = [r[row] for r in runs["A"]]
        b = [r[row] for r in runs["B"]]
        per_round = statistics.median(x / y for x, y in zip(a, b, strict=True))
        rates = ("- | -" if row.startswith("call:")
                 else f"{1 / min(a):,.0f} | {1 / min(b):,.0f}")
        print(f"| {row} | {min(a) * 1e6:.3f} | {min(b) * 1e6:.3f} | {rates} |"
              f" {min(a) / min(b):.3f} | {per_round:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
