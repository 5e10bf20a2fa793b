"""The MuJoCo car with magic-formula tyres against CommonRoad's single-track STD model.

Same preset on both sides (``paper``: the shipped car; a CommonRoad car built with
:func:`carsim.physics.preset_car.preset_car`), same open-loop manoeuvres
(:mod:`carsim.manoeuvres`): steady-state circular driving at fixed steer (yaw rate and
sideslip against a_y / mu g, the understeer gradient) and a step steer (response time, peak
response time, overshoot). Then an ablation of the MuJoCo car (narrow track: Ackermann and
lateral load transfer; CoM at the floor: no load transfer), and the cost of a physics step.
The STD model gets the MuJoCo car's rear drive and brakes (``T_se = T_sb = 0``).

Usage::

    python benchmarks/tyre_validation.py                      # paper and bmw_320i
    python benchmarks/tyre_validation.py --preset bmw_320i --no-ablation
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from carsim.kinematics import CarParams, CarState
from carsim.manoeuvres import (
    SteadySteer,
    StepSteer,
    drive_mujoco,
    drive_std,
    steady_rows,
    step_metrics,
    understeer_gradient,
)
from carsim.physics import MujocoPlant, PhysicsConfig
from carsim.physics.config import WHEELS
from carsim.physics.preset_car import preset_car
from carsim.plant import Command
from carsim.vehicle.params import TyreParams, VehicleParams
from carsim.vehicle.presets import preset
from carsim.vehicle.single_track import G
from carsim.vehicle.tyres import forces

LEVELS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8)
#: The issue's thresholds: yaw rate and sideslip 5 % (beta 0.2 deg) up to 0.8 mu g,
#: understeer gradient 10 %, step-steer peak response time and overshoot 10 %.
YAW_TOL, BETA_TOL_DEG, K_TOL, STEP_TOL = 0.05, 0.2, 0.10, 0.10
#: Fit range of the understeer gradient [mu g]: the linear range.
K_RANGE = 0.4


@dataclass(frozen=True)
class Case:
    """One preset's manoeuvres."""

    steady: SteadySteer
    step: StepSteer


CASES = {
    "paper": Case(SteadySteer(delta=0.3, v_start=1.5, v_end=5.8, duration=40.0),
                  StepSteer(v=5.8, delta=0.04, t_step=0.5, ramp=0.05, duration=3.0)),
    "f1tenth": Case(SteadySteer(delta=0.2, v_start=1.2, v_end=4.2, duration=40.0),
                    StepSteer(v=5.0, delta=0.05, t_step=0.5, ramp=0.02, duration=3.0)),
    "bmw_320i": Case(SteadySteer(delta=0.1, v_start=5.0, v_end=16.0, duration=60.0),
                     StepSteer(v=30.0, delta=0.02, t_step=0.5, ramp=0.05, duration=4.0)),
}


def mujoco_car(name: str, shipped: bool, **overrides: object) -> tuple[CarParams, PhysicsConfig]:
    """The MuJoCo car of preset ``name`` with magic-formula tyres: ``shipped`` (``paper``
    only) the shipped car, else built by :func:`preset_car` (the mass properties matched
    after the overrides)."""
    if shipped:
        return CarParams(), PhysicsConfig(tyre="magic_formula")
    return preset_car(preset(name), **overrides)


def compare(name: str, p: VehicleParams, case: Case, overrides: dict[str, object],
            std_p: VehicleParams | None = None, quiet: bool = False) -> dict[str, float]:
    """Run both manoeuvres on both plants; print the tables unless ``quiet``."""
    cp, cfg = mujoco_car(name, name == "paper" and not overrides and not quiet, **overrides)
    plant = MujocoPlant(cfg, cp)
    sp = std_p if std_p is not None else p
    mu = p.tyre.p_dy1
    out: dict[str, float] = {}
    t0 = time.perf_counter()
    ls, lm = drive_std(sp, case.steady), drive_mujoco(plant, case.steady)
    rs, rm = steady_rows(ls, mu, LEVELS), steady_rows(lm, mu, LEVELS)
    a_max = K_RANGE * mu * G
    ks, km = understeer_gradient(ls, p.L, a_max), understeer_gradient(lm, p.L, a_max)
    out.update(K_std=ks, K_mj=km)
    worst_r = max(abs(b.yaw_rate / a.yaw_rate - 1) for a, b in zip(rs, rm, strict=True))
    worst_b = max(abs(math.degrees(b.beta - a.beta)) for a, b in zip(rs, rm, strict=True))
    out.update(yaw=worst_r, beta=worst_b)
    st = case.step
    ms, mm = step_metrics(drive_std(sp, st), st), step_metrics(drive_mujoco(plant, st), st)
    out.update(t90_std=ms.response_time, t90_mj=mm.response_time, tp_std=ms.peak_time,
               tp_mj=mm.peak_time, os_std=ms.overshoot, os_mj=mm.overshoot)
    if quiet:
        return out
    print(f"\n## {name}: steady-state circle, fixed steer {case.steady.delta:g} rad,"
          f" rear-axle speed {case.steady.v_start:g} -> {case.steady.v_end:g} m/s over"
          f" {case.steady.duration:g} s  ({time.perf_counter() - t0:.0f} s)")
    print("| a_y/mu g | v MJ [m/s] | r STD [rad/s] | r MJ-MF | diff | beta STD [deg] | beta MJ-MF"
          " | diff [deg] |")
    print("|---|---|---|---|---|---|---|---|")
    for a, b in zip(rs, rm, strict=True):
        print(f"| {a.level:.1f} | {b.v:.3f} | {a.yaw_rate:.4f} | {b.yaw_rate:.4f} |"
              f" {b.yaw_rate / a.yaw_rate - 1:+.2%} | {math.degrees(a.beta):.3f} |"
              f" {math.degrees(b.beta):.3f} | {math.degrees(b.beta - a.beta):+.3f} |")
    print(f"understeer gradient (a_y <= {K_RANGE:g} mu g): STD {math.degrees(ks) * G:.4f} deg/g,"
          f" MJ-MF {math.degrees(km) * G:.4f} deg/g ({km / ks - 1:+.1%});"
          f" worst yaw rate {worst_r:.2%} (tol {YAW_TOL:.0%}), worst beta {worst_b:.3f} deg"
          f" (tol {BETA_TOL_DEG:g})")
    print(f"\n## {name}: step steer {st.delta:g} rad in {st.ramp:g} s at {st.v:g} m/s")
    print("| | STD | MJ-MF | diff |")
    print("|---|---|---|---|")
    print(f"| steady yaw rate [rad/s] | {ms.steady:.4f} | {mm.steady:.4f} |"
          f" {mm.steady / ms.steady - 1:+.2%} |")
    print(f"| response time (90 %) [s] | {ms.response_time:.4f} | {mm.response_time:.4f} |"
          f" {mm.response_time / ms.response_time - 1:+.1%} |")
    print(f"| peak response time [s] | {ms.peak_time:.4f} | {mm.peak_time:.4f} |"
          f" {mm.peak_time / ms.peak_time - 1:+.1%} |")
    print(f"| overshoot [-] | {ms.overshoot:.4f} | {mm.overshoot:.4f} |"
          f" {mm.overshoot - ms.overshoot:+.4f} |")
    return out


def ablation(name: str, p: VehicleParams, case: Case) -> None:
    """Understeer gradient and step response of MuJoCo variants against the STD."""
    print(f"\n## {name}: ablation (MuJoCo car built by preset_car; STD with the same h_cg)")
    print("| variant | K STD [deg/g] | K MJ-MF [deg/g] | diff | worst yaw | worst beta [deg] |"
          " t90 diff | peak-time diff | overshoot STD / MJ |")
    print("|---|---|---|---|---|---|---|---|---|")
    low = 0.01
    narrow = max(0.1 * p.track, 0.1)  # the track bound is 0.1 m
    variants = {
        "as built": ({}, None),
        f"CoM at {low:g} m (no load transfer)": ({"com_height": low},
                                                 dataclasses.replace(p, h_cg=low)),
        f"CoM at {low:g} m, track {narrow:.3g} m (no Ackermann spread)": (
            {"com_height": low, "track": narrow}, dataclasses.replace(p, h_cg=low)),
    }
    for label, (over, std_p) in variants.items():
        r = compare(name, p, case, over, std_p, quiet=True)
        tp = (r["tp_mj"] / r["tp_std"] - 1) if r["tp_std"] == r["tp_std"] else math.nan
        print(f"| {label} | {math.degrees(r['K_std']) * G:.4f} | {math.degrees(r['K_mj']) * G:.4f}"
              f" | {r['K_mj'] / r['K_std'] - 1:+.1%} | {r['yaw']:.2%} | {r['beta']:.3f} |"
              f" {r['t90_mj'] / r['t90_std'] - 1:+.1%} | {tp:+.1%} |"
              f" {r['os_std']:.4f} / {r['os_mj']:.4f} |")


#: Levels of the sideslip ablation [mu g]: where the f1tenth's beta leaves the STD's.
BETA_LEVELS = (0.5, 0.6, 0.7, 0.8)


def beta_ablation(name: str, p: VehicleParams, case: Case) -> None:
    """Sideslip of the MuJoCo car minus the STD's at :data:`BETA_LEVELS`, one effect of the
    four-wheeled car (or of the MuJoCo tyre step) changed at a time: the finite track with
    its Ackermann steering, load transfer, wheel spin inertia, relaxation length, timestep,
    and the ramp's rate (both plants)."""
    print(f"\n## {name}: sideslip ablation (steady-state ramp only; beta MJ-MF - STD [deg])")
    print("| variant | " + " | ".join(f"{lv:g} mu g" for lv in BETA_LEVELS)
          + f" | yaw rate at {BETA_LEVELS[-2]:g} mu g |")
    print("|---|" + "---|" * (len(BETA_LEVELS) + 1))
    cp0, cfg0 = mujoco_car(name, False)
    low, narrow = 0.01, max(0.1 * p.track, 0.1)
    sigma, spin = float(cfg0.tyre_relaxation or 0.0), float(cfg0.wheel_spin_inertia or 0.0)
    slow = dataclasses.replace(case.steady, duration=2.0 * case.steady.duration)
    variants: dict[str, tuple[dict[str, object], VehicleParams, SteadySteer]] = {
        "as built": ({}, p, case.steady),
        f"track {narrow:.3g} m (Ackermann spread, per-wheel slips)": (
            {"track": narrow}, p, case.steady),
        f"CoM at {low:g} m, both (no load transfer)": (
            {"com_height": low}, dataclasses.replace(p, h_cg=low), case.steady),
        f"CoM at {low:g} m and track {narrow:.3g} m": (
            {"com_height": low, "track": narrow}, dataclasses.replace(p, h_cg=low),
            case.steady),
        "wheel spin inertia x4, both": (
            {"wheel_spin_inertia": 4.0 * spin}, dataclasses.replace(p, I_y_w=4.0 * p.I_y_w),
            case.steady),
        f"relaxation length x2 ({2 * sigma:.3g} m)": (
            {"tyre_relaxation": 2.0 * sigma}, p, case.steady),
        f"relaxation length x4 ({4 * sigma:.3g} m)": (
            {"tyre_relaxation": 4.0 * sigma}, p, case.steady),
        f"timestep / 2 ({0.5 * cfg0.timestep:g} s)": (
            {"timestep": 0.5 * cfg0.timestep}, p, case.steady),
        f"ramp over {slow.duration:g} s, both": ({}, p, slow),
    }
    mu = p.tyre.p_dy1
    for label, (over, std_p, man) in variants.items():
        cp, cfg = mujoco_car(name, False, **over)
        rs = steady_rows(drive_std(std_p, man), mu, BETA_LEVELS)
        rm = steady_rows(drive_mujoco(MujocoPlant(cfg, cp), man), mu, BETA_LEVELS)
        cells = [f"{math.degrees(b.beta - a.beta):+.3f}" for a, b in zip(rs, rm, strict=True)]
        a7, b7 = rs[-2], rm[-2]
        print(f"| {label} | " + " | ".join(cells)
              + f" | {b7.yaw_rate / a7.yaw_rate - 1:+.2%} |")


def _axle(rows: list[tuple[float, ...]], tp: TyreParams, kappa: float | None = None,
          alpha: float | None = None) -> tuple[float, float]:
    """Sum of the formula's ``(F_x, F_y)`` [N] over ``rows`` (``F_z, kappa, alpha, ...`` of
    :attr:`MagicFormulaTyres.last`), ``kappa`` / ``alpha`` replaced when given."""
    fx = fy = 0.0
    for row in rows:
        x, y = forces(row[1] if kappa is None else kappa, row[2] if alpha is None else alpha,
                      row[0], tp)
        fx, fy = fx + x, fy + y
    return fx, fy


def axle_attribution(name: str, case: Case, level: float) -> None:
    """The MuJoCo car's four tyres where its ramp reaches ``level`` mu g, and what each axle
    would give as a single-track axle at the same state: the axle's load at one slip ratio
    (what the open differential does not give) and at one slip angle (the wheels' spread
    from the finite track and Ackermann steering, weighted by the lateral load transfer),
    as the change of the axle's slip angle that makes up the force [deg]."""
    cp, cfg = mujoco_car(name, False)
    tp = preset(name).tyre
    man = case.steady
    mu = tp.p_dy1
    log = drive_mujoco(MujocoPlant(cfg, cp), man)
    t_hit = float(log.t[(log.t >= 2.0) & (log.a_y >= level * mu * G)][0])
    short = dataclasses.replace(man, v_end=man.speed(t_hit), duration=t_hit)
    plant = MujocoPlant(cfg, cp)
    drive_mujoco(plant, short)
    assert plant.tyres is not None
    last = [tuple(float(v) for v in row) for row in plant.tyres.last]
    print(f"\n## {name}: the four tyres at {level:g} mu g (t = {t_hit:.2f} s of the ramp)")
    print("| wheel | F_z [N] | kappa [-] | alpha [deg] | F_x [N] | F_y [N] |")
    print("|---|---|---|---|---|---|")
    for w, row in zip(WHEELS, last, strict=True):
        print(f"| {w} | {row[0]:.3f} | {row[1]:+.4f} | {math.degrees(row[2]):+.3f} |"
              f" {row[3]:+.3f} | {row[4]:+.3f} |")
    k_hit = int(np.searchsorted(log.t, t_hit))
    ax = -float(log.yaw_rate[k_hit] * log.v[k_hit] * math.sin(log.beta[k_hit]))
    vp = preset(name)
    front, rear = last[2][0] + last[3][0], last[0][0] + last[1][0]
    print(f"\naxle loads front / rear {front:.3f} / {rear:.3f} N; the STD's (its load transfer"
          f" from the commanded acceleration, {man.acceleration(t_hit):.3f} m/s^2)"
          f" {vp.m * (G * vp.l_r - man.acceleration(t_hit) * vp.h_cg) / vp.L:.3f} /"
          f" {vp.m * (G * (vp.L - vp.l_r) + man.acceleration(t_hit) * vp.h_cg) / vp.L:.3f} N;"
          f" the chassis-frame acceleration -r v sin(beta) = {ax:.3f} m/s^2 moves"
          f" m a_x h_cg / L = {vp.m * ax * vp.h_cg / vp.L:.3f} N to the rear")
    print("\n| axle | F_y [N] | F_y at one slip ratio | and at the axle-centre slip angle |"
          " slip-angle equivalent: slip ratios, slip angles [deg] |")
    print("|---|---|---|---|---|")
    for axle, idx in (("rear", (0, 1)), ("front", (2, 3))):
        rows = [last[i] for i in idx]
        fx0, fy0 = _axle(rows, tp)
        k1 = brentq(lambda k, rows=rows, fx0=fx0: _axle(rows, tp, kappa=k)[0] - fx0, -0.5, 0.5)
        fy1 = _axle(rows, tp, kappa=k1)[1]
        # the slip angle of the axle's centre: tan(alpha_i) = V / (U -+ r W / 2)
        ac = math.atan(2.0 / (1.0 / math.tan(rows[0][2]) + 1.0 / math.tan(rows[1][2])))
        k2 = brentq(lambda k, rows=rows, fx0=fx0, ac=ac: _axle(rows, tp, k, ac)[0] - fx0,
                    -0.5, 0.5)
        fy2 = _axle(rows, tp, k2, ac)[1]
        d = 1e-5
        slope = (_axle(rows, tp, k2, ac + d)[1] - _axle(rows, tp, k2, ac - d)[1]) / (2 * d)
        dk, da = math.degrees((fy1 - fy0) / slope), math.degrees((fy2 - fy1) / slope)
        print(f"| {axle} | {fy0:.4f} | {fy1:.4f} | {fy2:.4f} (alpha {math.degrees(ac):+.3f}) |"
              f" {dk:+.3f}, {da:+.3f} |")


def cost() -> None:
    """Python-loop physics step with contact and magic-formula tyres [us]."""
    print("\n## cost of a physics step (Python reference loop, shipped car, 3 m/s circle)")
    for tyre in ("contact", "magic_formula"):
        plant = MujocoPlant(PhysicsConfig(tyre=tyre))
        M = plant.params.M
        plant.reset(CarState(0.0, 0.0, 0.0, 0.2), 3.0)
        cmd = Command(0.0, 3.0, 0.0, 0.0, math.atanh(0.2 / M), 0.0, M)
        plant.advance(cmd, 0.5)
        t0 = time.perf_counter()
        for _ in range(20):
            plant.advance(cmd, 0.1)
        print(f"{tyre}: {(time.perf_counter() - t0) / 2000 * 1e6:.1f} us/step")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", nargs="*", default=list(CASES), choices=list(CASES))
    ap.add_argument("--no-ablation", action="store_true")
    ap.add_argument("--no-cost", action="store_true")
    ap.add_argument("--beta-ablation", nargs="*", default=["f1tenth"], choices=list(CASES),
                    help="presets of the sideslip ablation (default f1tenth)")
    args = ap.parse_args()
    for name in args.preset:
        # the MuJoCo car drives and brakes its rear wheels: the STD gets the same split
        p, case = dataclasses.replace(preset(name), T_se=0.0, T_sb=0.0), CASES[name]
        compare(name, p, case, {})
        if not args.no_ablation:
            ablation(name, p, case)
            if name in args.beta_ablation:
                beta_ablation(name, p, case)
                axle_attribution(name, case, BETA_LEVELS[-2])
    if not args.no_cost:
        cost()


if __name__ == "__main__":
    main()
