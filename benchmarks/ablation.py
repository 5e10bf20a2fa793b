"""Open-loop validation of the MuJoCo car against the ideal kinematic model (2), and an
ablation of the physics knobs.

Each case drives the car open loop with a command profile (speed ``u1(t)``, steering
``psi(t) = M tanh(w(t))``) and integrates model (2) with the *same* inputs (scipy
``solve_ivp``, DOP853, rtol 1e-10). Reported per case:

* ``slip``       max |lateral velocity| of the rear-axle site [m/s] (constraint (1), rear)
* ``front``      max |front-axle velocity across the bicycle wheel| [m/s]
* ``ratio``      achieved / commanded speed, mean over the run [-]
* ``steer``      max |psi - psi_cmd| [rad]; ``lag`` = that over max |dpsi/dt| [s]
* ``drift``      max over time of the position distance physics - ideal [m]
* ``dtheta``     heading difference at the end [rad]

Usage::

    python benchmarks/ablation.py                # baseline open-loop table + ablation table
    python benchmarks/ablation.py --quick        # 20 s runs instead of 60 s
    python benchmarks/ablation.py --only baseline,soft_contact
    python benchmarks/ablation.py --closed-loop  # paper scenarios with carsim.simulate
    python benchmarks/ablation.py --radius --only baseline,soft_contact
    python benchmarks/ablation.py --summary --out benchmarks/ablation.md   # everything

Markdown tables go to stdout (and to ``--out FILE`` if given).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from carsim.kinematics import CarState
from carsim.physics import MujocoPlant, PhysicsConfig
from carsim.plant import Command

PERIOD = 0.01  # control period of the open-loop profiles [s] (100 Hz)


@dataclass(frozen=True)
class Profile:
    """An open-loop input: speed and steering coordinate as functions of time.

    ``speed(t) -> (u1, du1/dt, d2u1/dt2)`` is evaluated at the start of every period and
    held as a quadratic; ``w(t)`` is sampled on the period grid and linearly interpolated,
    exactly what a :class:`Command` expresses, so the ideal model sees the same inputs.
    """

    name: str
    speed: Callable[[float], tuple[float, float, float]]
    w: Callable[[float], float]


def constant(name: str, v: float, psi: float, M: float = math.pi / 3) -> Profile:
    w0 = math.atanh(psi / M)
    return Profile(name, lambda t: (v, 0.0, 0.0), lambda t: w0)


def slalom(name: str = "slalom") -> Profile:
    """Speed 0.3 + 0.1 sin(0.2 t) m/s, steering 0.6 sin(0.5 t) rad: everything varies."""
    M = math.pi / 3
    return Profile(
        name,
        lambda t: (0.3 + 0.1 * math.sin(0.2 * t), 0.02 * math.cos(0.2 * t),
                   -0.004 * math.sin(0.2 * t)),
        lambda t: math.atanh(0.6 * math.sin(0.5 * t) / M),
    )


def run_case(config: PhysicsConfig, profile: Profile, horizon: float) -> dict[str, float]:
    """Drive the MuJoCo car and the ideal model with ``profile``; return the metrics."""
    plant = MujocoPlant(config)
    M, L = plant.params.M, plant.params.L
    n = round(horizon / PERIOD)
    tg = np.arange(n + 1) * PERIOD
    wg = np.array([profile.w(t) for t in tg])
    sp = [profile.speed(t) for t in tg]
    psi0 = M * math.tanh(wg[0])
    meas = plant.reset(CarState(0.0, 0.0, 0.0, psi0), sp[0][0])
    phys = np.empty((n + 1, 3))
    phys[0] = (meas.x, meas.y, meas.theta)
    slip = front = steer = 0.0
    v_sum = vc_sum = 0.0
    t0 = time.perf_counter()
    for k in range(n):
        u1, p1, j1 = sp[k]
        cmd = Command(tg[k], u1, p1, j1, wg[k], (wg[k + 1] - wg[k]) / PERIOD, M)
        meas = plant.advance(cmd, PERIOD)
        phys[k + 1] = (meas.x, meas.y, meas.theta)
        dg = plant.diagnostics()
        slip = max(slip, abs(dg["lateral_slip"]))
        front = max(front, abs(dg["front_slip"]))
        steer = max(steer, abs(dg["steer_error"]))
        v_sum += dg["speed"]
        vc_sum += dg["speed_cmd"]
    wall = time.perf_counter() - t0

    def speed_at(t: float) -> float:
        k = min(int(t / PERIOD), n - 1)
        tau = t - tg[k]
        u1, p1, j1 = sp[k]
        return u1 + tau * (p1 + 0.5 * j1 * tau)

    def rhs(t: float, q: np.ndarray) -> list[float]:
        psi = M * math.tanh(float(np.interp(t, tg, wg)))
        u = speed_at(t)
        return [math.cos(q[2]) * u, math.sin(q[2]) * u, math.tan(psi) * u / L]

    sol = solve_ivp(rhs, (0.0, horizon), [0.0, 0.0, 0.0], method="DOP853", t_eval=tg,
                    rtol=1e-10, atol=1e-12, max_step=PERIOD)
    ideal = sol.y.T
    dist = np.hypot(phys[:, 0] - ideal[:, 0], phys[:, 1] - ideal[:, 1])
    psi_g = M * np.tanh(wg)
    rate = np.max(np.abs(np.diff(psi_g))) / PERIOD
    return {
        "slip": slip, "front": front, "ratio": v_sum / vc_sum if vc_sum else math.nan,
        "steer": steer, "lag": steer / rate if rate > 1e-9 else math.nan,
        "drift": float(dist.max()), "dtheta": float(phys[-1, 2] - ideal[-1, 2]),
        "r_eff": plant.drive_radius, "wall": wall, "rt": horizon / wall,
    }


BASE = PhysicsConfig()

#: name -> (config, note)
VARIANTS: dict[str, tuple[PhysicsConfig, str]] = {
    "baseline": (BASE, "shipped model"),
    "solimp_default": (replace(BASE, contact_solimp=(0.9, 0.95, 0.001, 0.5, 2.0)),
                       "MuJoCo default impedance 0.9-0.95"),
    "soft_contact": (replace(BASE, contact_solref=(0.02, 1.0),
                             contact_solimp=(0.9, 0.95, 0.001, 0.5, 2.0)),
                     "MuJoCo default solref 0.02 + solimp"),
    "soft_contact_geomr": (replace(BASE, contact_solref=(0.02, 1.0),
                                   contact_solimp=(0.9, 0.95, 0.001, 0.5, 2.0),
                                   rolling_radius="geometric"),
                           "same, rolling radius NOT calibrated"),
    "solref_0.005": (replace(BASE, contact_solref=(0.005, 1.0)), "contact time const 5 ms"),
    "pyramidal": (replace(BASE, cone="pyramidal"), "pyramidal friction cone"),
    "impratio_1": (replace(BASE, impratio=1.0), "elliptic, impratio 1"),
    "noslip_10": (replace(BASE, noslip_iterations=10), "noslip post-solver, 10 it."),
    "ellipsoid": (replace(BASE, wheel_shape="ellipsoid"), "ellipsoid tyres (0.15,0.03,0.15)"),
    "cylinder": (replace(BASE, wheel_shape="cylinder"), "cylinder tyres (r 0.15, hw 0.03)"),
    "no_steer_ff": (replace(BASE, steer_feedforward=False), "servo without velocity FF"),
    "soft_steer": (replace(BASE, steer_kp=30.0, steer_kv=1.0), "steer kp 30, kv 1"),
    "weak_drive": (replace(BASE, drive_kv=20.0), "drive kv 20 (vs 30)"),
    "linkage": (replace(BASE, steering="linkage"), "column + quartic equalities"),
    "implicitfast": (replace(BASE, integrator="implicitfast"), "implicitfast, drive kv 30"),
    "implicitfast_kv400": (replace(BASE, integrator="implicitfast", drive_kv=400.0),
                           "implicitfast, drive kv 400"),
    "dt_0.002": (replace(BASE, timestep=0.002), "timestep 2 ms"),
    "dt_0.0005": (replace(BASE, timestep=0.0005), "timestep 0.5 ms"),
}


def cases(quick: bool) -> list[tuple[Profile, float]]:
    h = 20.0 if quick else 60.0
    return [
        (constant("straight v0.3", 0.3, 0.0), h),
        (constant("psi 0.3 v0.3", 0.3, 0.3), h),
        (constant("psi 1.0 v0.3", 0.3, 1.0), h),
        (constant("psi -1.0 v0.3", 0.3, -1.0), h),
        (constant("circle R15 v0.255", 0.255, math.atan(1.0 / 15.0)), h),
        (slalom(), h),
    ]


def _job(args: tuple[str, int, bool]) -> tuple[str, str, dict[str, float]]:
    name, ci, quick = args
    profile, horizon = cases(quick)[ci]
    try:
        res = run_case(VARIANTS[name][0], profile, horizon)
    except Exception as exc:  # noqa: BLE001 -- a failing variant is a result too
        res = {"error": f"{type(exc).__name__}: {exc}"}
    return name, profile.name, res


def _fmt(x: float) -> str:
    return "nan" if not math.isfinite(x) else f"{x:.2e}"


def table(results: dict[str, dict[str, dict[str, float]]], names: list[str],
          profiles: list[str], keys: tuple[str, ...]) -> str:
    head = "| variant | case | " + " | ".join(keys) + " |"
    lines = [head, "|" + "---|" * (len(keys) + 2)]
    for n in names:
        for p in profiles:
            r = results[n][p]
            if "error" in r:
                lines.append(f"| {n} | {p} | " + r["error"][:120] + " |" + " |" * (len(keys) - 1))
                continue
            cells = []
            for k in keys:
                v = r[k]
                cells.append(f"{v:.6f}" if k == "ratio" else _fmt(v))
            lines.append(f"| {n} | {p} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


#: Closed-loop metrics reported per scenario (carsim.metrics names).
CLOSED_LOOP_METRICS = {
    "parking": ("physics_final_goal_distance", "max_error_difference", "lateral_slip_max",
                "steering_error_max", "speed_error_max"),
    "circle": ("physics_steady_error", "max_error_difference", "lateral_slip_max",
               "steering_error_max", "speed_error_max"),
}


def _closed_job(args: tuple[str, str]) -> tuple[str, str, dict[str, float]]:
    """One paper scenario, kinematic (sampled) and physics with variant ``name``."""
    name, scen = args
    from carsim.experiment import run_scenario
    from carsim.scenario import get_scenario

    cfg = VARIANTS[name][0]
    sc = get_scenario(scen)

    def factory(scenario: object) -> MujocoPlant:
        opts = scenario.physics  # type: ignore[attr-defined]
        return MujocoPlant(replace(cfg, noise_std=opts.noise_std, latency=opts.latency,
                                   seed=opts.seed), scenario.params)  # type: ignore[attr-defined]

    try:
        res = run_scenario(sc, "both", physics_factory=factory)
        out = {k: res.value(k) for k in CLOSED_LOOP_METRICS[scen]}
        out["wall"] = res.wall_time["physics"]
    except Exception as exc:  # noqa: BLE001 -- a failing variant is a result too
        out = {"error": f"{type(exc).__name__}: {exc}"}
    return name, scen, out


def closed_loop_results(names: list[str], jobs: int) -> dict[tuple[str, str], dict[str, float]]:
    """The paper's two scenarios through each physics variant, by (variant, scenario)."""
    work = [(n, s) for n in names for s in CLOSED_LOOP_METRICS]
    res: dict[tuple[str, str], dict[str, float]] = {}
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=jobs) as ex:
        for name, scen, out in ex.map(_closed_job, work):
            res[name, scen] = out
            print(f"  {name:20s} {scen:10s} {time.perf_counter() - t0:7.1f} s", file=sys.stderr)
    return res


def closed_loop_table(names: list[str], res: dict[tuple[str, str], dict[str, float]]) -> str:
    lines = ["| variant | parking goal dist [m] | parking max|e_phys-e_kin| [m] |"
             " circle steady err [m] | circle max|e_phys-e_kin| [m] | max slip [m/s] |"
             " max steer err [rad] |",
             "|---|---|---|---|---|---|---|"]
    for n in names:
        p, c = res[n, "parking"], res[n, "circle"]
        if "error" in p or "error" in c:
            lines.append(f"| {n} | {p.get('error', '')[:60]} | | {c.get('error', '')[:60]} |"
                         " | | |")
            continue
        lines.append(
            f"| {n} | {_fmt(p['physics_final_goal_distance'])} |"
            f" {_fmt(p['max_error_difference'])} | {_fmt(c['physics_steady_error'])} |"
            f" {_fmt(c['max_error_difference'])} |"
            f" {_fmt(max(p['lateral_slip_max'], c['lateral_slip_max']))} |"
            f" {_fmt(max(p['steering_error_max'], c['steering_error_max']))} |")
    return "\n".join(lines)


def open_loop_results(names: list[str], quick: bool, idx: list[int],
                      jobs: int) -> dict[str, dict[str, dict[str, float]]]:
    """Open-loop metrics by variant and case name."""
    work = [(n, i, quick) for n in names for i in idx]
    results: dict[str, dict[str, dict[str, float]]] = {n: {} for n in names}
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=jobs) as ex:
        for name, pname, res in ex.map(_job, work):
            results[name][pname] = res
            print(f"  {name:20s} {pname:20s} {time.perf_counter() - t0:7.1f} s", file=sys.stderr)
    return results


def summary_table(names: list[str], ol: dict[str, dict[str, dict[str, float]]],
                  cl: dict[tuple[str, str], dict[str, float]]) -> str:
    """One row per variant: the open-loop drifts and the closed-loop targets."""
    head = ("| variant | what | slip psi=1 [m/s] | speed ratio psi=1 | drift psi=0.3 [m] |"
            " drift psi=1 [m] | drift circle [m] | drift slalom [m] | steer err slalom [rad] |"
            " parking goal [m] | parking dE [m] | circle steady [m] | circle dE [m] |")
    lines = [head, "|" + "---|" * 13]
    for n in names:
        o = ol[n]

        def g(case: str, key: str, o: dict = o) -> str:
            r = o.get(case, {})
            if "error" in r:
                return "fails"
            v = r.get(key, math.nan)
            return f"{v:.6f}" if key == "ratio" else _fmt(v)

        def c(scen: str, key: str, n: str = n) -> str:
            r = cl.get((n, scen), {})
            return "fails" if "error" in r else _fmt(r.get(key, math.nan))

        lines.append(
            f"| {n} | {VARIANTS[n][1]} | {g('psi 1.0 v0.3', 'slip')} |"
            f" {g('psi 1.0 v0.3', 'ratio')} | {g('psi 0.3 v0.3', 'drift')} |"
            f" {g('psi 1.0 v0.3', 'drift')} | {g('circle R15 v0.255', 'drift')} |"
            f" {g('slalom', 'drift')} | {g('slalom', 'steer')} |"
            f" {c('parking', 'physics_final_goal_distance')} |"
            f" {c('parking', 'max_error_difference')} | {c('circle', 'physics_steady_error')} |"
            f" {c('circle', 'max_error_difference')} |")
    return "\n".join(lines)


def _write(path: str, text: str) -> None:
    if path:
        tmp = Path(path).with_suffix(".tmp")
        tmp.write_text(text + "\n")
        tmp.replace(path)


def radius_check(names: list[str]) -> str:
    """Rolling radius: geometric, contact-calibrated (settled pose), and from a straight run.

    The run drives straight at 0.3 m/s for 10 s and divides the distance by the integrated
    rear-wheel angle (from the wheel jointvel sensors) -- the radius that actually rolls.
    """
    lines = ["| variant | geometric r [m] | contact r_eff [m] | rolled r [m] |"
             " (rolled - r_eff) / r_eff |", "|---|---|---|---|---|"]
    for n in names:
        cfg = VARIANTS[n][0]
        p = MujocoPlant(cfg)
        p.reset(CarState(0.0, 0.0, 0.0, 0.0), 0.3)
        sd = p.data.sensordata
        a = p.model.sensor("rear_left_spin_vel").adr[0]
        b = p.model.sensor("rear_right_spin_vel").adr[0]
        angle = 0.0
        cmd = Command(0.0, 0.3, 0.0, 0.0, 0.0, 0.0, p.params.M)
        for _ in range(10000):
            w0 = 0.5 * (sd[a] + sd[b])
            p.advance(cmd, p.timestep)
            angle += 0.5 * (w0 + 0.5 * (sd[a] + sd[b])) * p.timestep
        rolled = p.true_state().x / angle
        lines.append(f"| {n} | {p.wheel_radius:.6f} | {p.contact_radii[0]:.7f} |"
                     f" {rolled:.7f} | {(rolled - p.contact_radii[0]) / p.contact_radii[0]:.1e} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--only", default="")
    ap.add_argument("--cases", default="", help="comma-separated case indices")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default="")
    ap.add_argument("--closed-loop", action="store_true",
                    help="run the paper's parking and circle scenarios per variant instead")
    ap.add_argument("--radius", action="store_true",
                    help="check the rolling-radius calibration against a straight run")
    ap.add_argument("--summary", action="store_true",
                    help="open loop (60 s) and closed loop for every variant, one row each")
    args = ap.parse_args()
    names = [n for n in (args.only.split(",") if args.only else VARIANTS) if n]
    all_cases = cases(args.quick)
    idx = [int(i) for i in args.cases.split(",")] if args.cases else list(range(len(all_cases)))
    if args.radius:
        out = radius_check(names)
    elif args.closed_loop:
        out = closed_loop_table(names, closed_loop_results(names, args.jobs))
    elif args.summary:
        ol = open_loop_results(names, args.quick, list(range(len(all_cases))), args.jobs)
        cl = closed_loop_results(names, args.jobs)
        keys = ("slip", "front", "ratio", "steer", "lag", "drift", "dtheta", "rt")
        out = (summary_table(names, ol, cl) + "\n\n"
               + table(ol, names, [c[0].name for c in all_cases], keys) + "\n\n"
               + closed_loop_table(names, cl))
    else:
        ol = open_loop_results(names, args.quick, idx, args.jobs)
        keys = ("slip", "front", "ratio", "steer", "lag", "drift", "dtheta", "rt")
        out = table(ol, names, [all_cases[i][0].name for i in idx], keys)
    print(out)
    _write(args.out, out)


if __name__ == "__main__":
    main()
