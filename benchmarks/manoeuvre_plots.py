"""The field's manoeuvre plots: the single-track STD car and the MuJoCo car with its tyres.

For each preset, the same open-loop manoeuvres as ``benchmarks/tyre_validation.py``
(:mod:`carsim.manoeuvres`) on the STD model, the MuJoCo car with magic-formula tyres (the
same coefficients) and the MuJoCo car with its point contacts, drawn as the field draws
them (ISO 4138 steady-state circular driving at fixed steer; ISO 7401 step steer):

* steering beyond Ackermann ``delta - L/R`` against ``a_y / (mu g)``: its slope is the
  understeer gradient (given in the legend, deg/g, over ``a_y <= 0.4 mu g``);
* the sideslip at the centre of mass ``beta`` against ``a_y / (mu g)``, beside the kinematic
  car's ``atan(l_r tan(delta) / L)``;
* the yaw rate against time after the step steer.

Usage::

    python benchmarks/manoeuvre_plots.py                    # f1tenth and bmw_320i
    python benchmarks/manoeuvre_plots.py --preset paper --out /tmp/plots
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from tyre_validation import CASES, K_RANGE, mujoco_car  # noqa: E402

from carsim.manoeuvres import (  # noqa: E402
    SETTLE,
    ManoeuvreLog,
    drive_mujoco,
    drive_std,
    understeer_gradient,
)
from carsim.physics import MujocoPlant  # noqa: E402
from carsim.vehicle.presets import preset  # noqa: E402
from carsim.vehicle.single_track import G  # noqa: E402

DEFAULT_OUT = Path(__file__).resolve().parent.parent / "docs" / "images"
STYLE = {"STD (single-track, magic formula)": {"color": "#ff7f0e", "lw": 2.2},
         "MuJoCo car, magic-formula tyres": {"color": "#d62728", "lw": 1.2, "ls": "--"},
         "MuJoCo car, point contacts": {"color": "#1f77b4", "lw": 1.0, "ls": ":"}}


def _rising(log: ManoeuvreLog) -> np.ndarray:
    """Samples after the start transient and before the largest a_y (ramp up only)."""
    return (log.t >= SETTLE) & (np.arange(log.t.size) <= int(np.argmax(log.a_y)))


def draw(name: str, out: Path) -> Path:
    """Run the preset's manoeuvres on the three cars and write ``manoeuvres_{name}.png``."""
    # the MuJoCo car drives and brakes its rear wheels: the STD gets the same split
    p = dataclasses.replace(preset(name), T_se=0.0, T_sb=0.0)
    case = CASES[name]
    mu = p.tyre.p_dy1
    cp, cfg = mujoco_car(name, name == "paper")
    cars = {"STD (single-track, magic formula)": None,
            "MuJoCo car, magic-formula tyres": MujocoPlant(cfg, cp),
            "MuJoCo car, point contacts": MujocoPlant(
                dataclasses.replace(cfg, tyre="contact"), cp)}
    fig, (ax_k, ax_b, ax_r) = plt.subplots(1, 3, figsize=(15, 4.6), layout="constrained")
    fig.suptitle(f"{name}: ISO 4138 fixed steer {case.steady.delta:g} rad, speed"
                 f" {case.steady.v_start:g}→{case.steady.v_end:g} m/s;"
                 f" ISO 7401 step steer {case.step.delta:g} rad at {case.step.v:g} m/s")
    for label, plant in cars.items():
        style = STYLE[label]
        steady = drive_std(p, case.steady) if plant is None else drive_mujoco(plant,
                                                                               case.steady)
        step = drive_std(p, case.step) if plant is None else drive_mujoco(plant, case.step)
        sel = _rising(steady)
        ay = steady.a_y[sel] / (mu * G)
        beyond = steady.delta[sel] - p.L * steady.yaw_rate[sel] / steady.v[sel]
        K = understeer_gradient(steady, p.L, K_RANGE * mu * G)
        ax_k.plot(ay, np.degrees(beyond), label=f"{label}: K = {math.degrees(K) * G:.3g} deg/g",
                  **style)
        ax_b.plot(ay, np.degrees(steady.beta[sel]), label=label, **style)
        ax_r.plot(step.t, step.yaw_rate, label=label, **style)
    kin_beta = math.degrees(math.atan(p.l_r * math.tan(case.steady.delta) / p.L))
    ax_b.axhline(kin_beta, color="k", lw=0.8, ls="-.", label="kinematic car")
    ax_k.axhline(0.0, color="k", lw=0.8, ls="-.", label="kinematic car (δ = L/R)")
    ax_k.set(xlabel="lateral acceleration a_y / (μ g) [-]",
             ylabel="steering beyond Ackermann δ − L/R [deg]",
             title="steering against lateral acceleration")
    ax_b.set(xlabel="lateral acceleration a_y / (μ g) [-]", ylabel="sideslip β at the CoM [deg]",
             title="sideslip against lateral acceleration")
    ax_r.set(xlabel="t [s]", ylabel="yaw rate [rad/s]", title="step steer: yaw rate")
    for ax in (ax_k, ax_b, ax_r):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"manoeuvres_{name}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", nargs="*", default=["f1tenth", "bmw_320i"], choices=list(CASES))
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = ap.parse_args()
    for name in args.preset:
        print(f"{name}: {draw(name, args.out)}")


if __name__ == "__main__":
    main()
