"""The MuJoCo car with magic-formula tyres, CommonRoad's STD and CommonRoad's multi-body MB.

Same CommonRoad vehicle, same open-loop manoeuvres (:mod:`carsim.manoeuvres`; the MuJoCo car
built by :func:`carsim.physics.preset_car.preset_car`, STD by
:func:`carsim.manoeuvres.drive_std`, MB by :func:`carsim.manoeuvres_mb.drive_mb`): yaw rate
and sideslip on the steady-state circle at a_y / mu g = 0.1 .. 0.8 and the understeer
gradient, then the step steer's response time, peak response time and overshoot. All three
drive and brake the rear wheels (``T_sb = T_se = 0``), as the MuJoCo car does. No threshold:
two independent multi-body implementations beside the single-track model. Then MB with tyres
blind to camber (CommonRoad's camber terms zeroed), the tyre STD and the MuJoCo car use.

Usage::

    python benchmarks/mb_comparison.py                    # bmw_320i and ford_escort
    python benchmarks/mb_comparison.py --preset bmw_320i --no-camber
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from typing import Any

from tyre_validation import CASES, K_RANGE, LEVELS, Case, mujoco_car

from carsim.errors import ConfigurationError
from carsim.manoeuvres import (
    ManoeuvreLog,
    SteadyRow,
    StepMetrics,
    drive_mujoco,
    drive_std,
    steady_rows,
    step_metrics,
    understeer_gradient,
)
from carsim.manoeuvres_mb import drive_mb, mb_parameters
from carsim.physics import MujocoPlant
from carsim.vehicle.presets import preset
from carsim.vehicle.single_track import G

#: The manoeuvres per vehicle: tyre_validation.py's, and the BMW's for the Ford (a 7 %
#: shorter wheelbase: the same steer gives 0.8 mu g below the ramp's end speed).
MB_CASES = {"bmw_320i": CASES["bmw_320i"], "ford_escort": CASES["bmw_320i"]}
#: CommonRoad's camber terms of the tyre: zeroed, the tyre is the one STD and the MuJoCo
#: car evaluate at zero camber (``sign(0) = 0`` drops the offsets).
CAMBER_TERMS = ("p_hy1", "p_hy3", "p_vy1", "p_vy3", "p_dy3", "p_dx3", "r_vy3")


@dataclasses.dataclass
class Result:
    """One plant's answers: the steady rows, understeer gradient [rad/(m/s^2)], step
    metrics, the ramp's largest a_y / mu g [-] and its end [s] (MB's ends when a wheel
    lifts), the wall time [s]."""

    rows: list[SteadyRow]
    K: float
    step: StepMetrics
    top: float
    end: float
    seconds: float


def evaluate(drive: Any, case: Case, mu: float, L: float) -> Result:
    """``drive(manoeuvre) -> ManoeuvreLog`` through both manoeuvres."""
    t0 = time.perf_counter()
    steady: ManoeuvreLog = drive(case.steady)
    rows = steady_rows(steady, mu, LEVELS)
    K = understeer_gradient(steady, L, K_RANGE * mu * G)
    step = step_metrics(drive(case.step), case.step)
    return Result(rows, K, step, float(steady.a_y.max()) / (mu * G), float(steady.t[-1]),
                  time.perf_counter() - t0)


def camber_blind(name: str) -> Any:
    """MB's parameter set of ``name`` with :data:`CAMBER_TERMS` zeroed (rear drive)."""
    p = mb_parameters(name)
    return dataclasses.replace(p, tire=dataclasses.replace(
        p.tire, **{k: 0.0 for k in CAMBER_TERMS}))


def _fmt(x: float, spec: str) -> str:
    return "nan" if math.isnan(x) else format(x, spec)


def tables(name: str, case: Case, res: dict[str, Result]) -> None:
    """Print the steady-state and step-steer tables of ``res`` (keyed by plant)."""
    st, ss = case.step, case.steady
    labels = list(res)
    print(f"\n## {name}: steady-state circle, fixed steer {ss.delta:g} rad, rear-axle speed"
          f" {ss.v_start:g} -> {ss.v_end:g} m/s over {ss.duration:g} s")
    print("| a_y/mu g | " + " | ".join(f"r {k} [rad/s]" for k in labels) + " | "
          + " | ".join(f"beta {k} [deg]" for k in labels) + " |")
    print("|---" * (1 + 2 * len(labels)) + "|")
    for i, level in enumerate(LEVELS):
        rs = [res[k].rows[i] for k in labels]
        print(f"| {level:.1f} | " + " | ".join(_fmt(r.yaw_rate, ".4f") for r in rs) + " | "
              + " | ".join(_fmt(math.degrees(r.beta), ".3f") for r in rs) + " |")
    print(f"\n## {name}: understeer gradient (a_y <= {K_RANGE:g} mu g) and step steer"
          f" {st.delta:g} rad in {st.ramp:g} s at {st.v:g} m/s")
    print("| | " + " | ".join(labels) + " |")
    print("|---" * (1 + len(labels)) + "|")
    lines: list[tuple[str, Any]] = [
        ("circle: largest a_y / mu g [-]", lambda r: f"{r.top:.3f}"),
        ("circle: end of the run [s]", lambda r: f"{r.end:.2f}"),
        ("understeer gradient [deg/g]", lambda r: _fmt(math.degrees(r.K) * G, ".4f")),
        ("steady yaw rate [rad/s]", lambda r: _fmt(r.step.steady, ".4f")),
        ("response time (90 %) [s]", lambda r: _fmt(r.step.response_time, ".4f")),
        ("peak response time [s]", lambda r: _fmt(r.step.peak_time, ".4f")),
        ("overshoot [-]", lambda r: _fmt(r.step.overshoot, ".4f")),
        ("wall time, both manoeuvres [s]", lambda r: f"{r.seconds:.0f}"),
    ]
    for label, cell in lines:
        print(f"| {label} | " + " | ".join(cell(res[k]) for k in labels) + " |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", nargs="*", default=list(MB_CASES), choices=list(MB_CASES))
    ap.add_argument("--no-camber", action="store_true",
                    help="skip MB with camber-blind tyres")
    args = ap.parse_args()
    for name in args.preset:
        case = MB_CASES[name]
        p = dataclasses.replace(preset(name), T_se=0.0, T_sb=0.0)
        mu, L = p.tyre.p_dy1, p.L
        res: dict[str, Result] = {}
        try:
            cp, cfg = mujoco_car(name, False)
        except ConfigurationError as exc:
            print(f"\n{name}: no MuJoCo car (preset_car: {exc})")
        else:
            plant = MujocoPlant(cfg, cp)
            res["MJ-MF"] = evaluate(lambda m, pl=plant: drive_mujoco(pl, m), case, mu, L)
        res["STD"] = evaluate(lambda m, sp=p: drive_std(sp, m), case, mu, L)
        res["MB"] = evaluate(lambda m, n=name: drive_mb(n, m), case, mu, L)
        if not args.no_camber:
            blind = camber_blind(name)
            res["MB camber-blind"] = evaluate(
                lambda m, n=name, b=blind: drive_mb(n, m, params=b), case, mu, L)
        tables(name, case, res)


if __name__ == "__main__":
    main()
