"""The paper's parking and circle on a preset car through every plant, with the pairwise
distances: the kinematic model, the MuJoCo car (point contacts, and magic-formula tyres)
and the dynamic single-track car.

The circle is scaled to the car (``scale_to_car = true``); the parking keeps the paper's
size (``scale_to_car = 1.0``), since scaled to a small car it needs the paper car's
0.86 rad of steering, beyond the f1tenth's 0.42 rad.

Usage::

    python benchmarks/preset_scenarios.py                 # f1tenth
    python benchmarks/preset_scenarios.py --preset bmw_320i --horizon 60
"""

from __future__ import annotations

import argparse
import time

from carsim.experiment import run_scenario
from carsim.roster import ROSTER, pair_prefix, pairs
from carsim.scenario_file import scenario_from_dict

PLANTS = ("kinematic", "physics", "single_track")
SCALE = {"parking": 1.0, "circle": True}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="f1tenth")
    ap.add_argument("--horizon", type=float, help="shorter runs [s] (default: the paper's)")
    args = ap.parse_args()
    names = " | ".join(f"{a.title} vs {b.title}" for a, b in pairs(PLANTS))
    print(f"| scenario | MuJoCo tyres | {names} | tracking error at the end (kinematic /"
          " MuJoCo / single-track) | wall [s] |")
    print("|---|---|" + "---|" * len(pairs(PLANTS)) + "---|---|")
    for base, scale in SCALE.items():
        for tyre in ("contact", "magic_formula"):
            doc: dict[str, object] = {"base": base, "car": {"preset": args.preset},
                                      "scale_to_car": scale, "physics": {"tyre": tyre}}
            if args.horizon is not None:
                doc.update(horizon=args.horizon, steady_window=args.horizon / 4)
            sc = scenario_from_dict(doc, f"{base} on {args.preset}")
            t0 = time.perf_counter()
            r = run_scenario(sc, PLANTS)
            dist = [r.value(pair_prefix(a.name, b.name) + "max_trajectory_distance")
                    for a, b in pairs(PLANTS)]
            ends = [r.value(f"{ROSTER[p].compared.prefix}_final_error") for p in PLANTS]
            print(f"| {base} | {tyre} | " + " | ".join(f"{d * 1e3:.2f} mm" for d in dist)
                  + " | " + " / ".join(f"{e * 1e3:.2f} mm" for e in ends)
                  + f" | {time.perf_counter() - t0:.0f} |")


if __name__ == "__main__":
    main()
