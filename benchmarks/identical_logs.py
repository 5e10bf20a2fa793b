"""Fingerprint the logs of every built-in scenario, to prove a change keeps behaviour.

Runs each built-in scenario through both plants (the continuous and sampled kinematic runs
and the MuJoCo run) and hashes every logged array bit for bit (times, states,
measurements, compensator, inputs, reference, plant signals, qpos) and the policy events.

Usage::

    python benchmarks/identical_logs.py --save before.json     # on the old code
    python benchmarks/identical_logs.py --check before.json    # on the new code

``--check`` prints one line per scenario and run, and exits 1 if any log differs.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

from carsim.experiment import run_scenario
from carsim.scenario import SCENARIOS, get_scenario


def _digest(array: np.ndarray | None) -> str:
    if array is None:
        return "none"
    a = np.ascontiguousarray(np.asarray(array, dtype=float))
    return f"{a.shape}:" + hashlib.sha256(a.tobytes()).hexdigest()[:16]


def fingerprint(name: str) -> dict[str, dict[str, str]]:
    """``{run label: {array name: shape and sha256 prefix}}`` of one built-in scenario."""
    result = run_scenario(get_scenario(name), "both")
    out: dict[str, dict[str, str]] = {}
    for label, tr in result.runs.items():
        logs = {key: _digest(getattr(tr, key)) for key in
                ("t", "state", "measured", "compensator", "inputs", "reference", "qpos")}
        logs.update({f"signal:{k}": _digest(v) for k, v in sorted(tr.signals.items())})
        logs["events"] = hashlib.sha256(repr(tr.events).encode()).hexdigest()[:16]
        out[label] = logs
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--save", type=Path, help="write the fingerprints to this JSON file")
    g.add_argument("--check", type=Path, help="compare with fingerprints saved earlier")
    p.add_argument("scenarios", nargs="*", default=list(SCENARIOS))
    args = p.parse_args(argv)
    prints = {name: fingerprint(name) for name in args.scenarios}
    if args.save:
        args.save.write_text(json.dumps(prints, indent=1, sort_keys=True) + "\n")
        print(f"saved fingerprints of {len(prints)} scenarios to {args.save}")
        return 0
    saved = json.loads(args.check.read_text())
    bad = 0
    for name, runs in prints.items():
        for label, logs in runs.items():
            old = saved.get(name, {}).get(label)
            diff = [k for k in sorted(set(logs) | set(old or {}))
                    if old is None or logs.get(k) != old.get(k)]
            verdict = "bit-identical" if not diff else f"DIFFERS in {', '.join(diff)}"
            bad += bool(diff)
            print(f"{name:<13} {label:<21} {len(logs):2d} logs  {verdict}")
    print("all logs bit-identical" if not bad else f"{bad} runs differ")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
