"""``summary.md`` of a sweep: the envelope in words and numbers, from the stored rows.

It states how many runs passed, failed and why; where along each axis the physics car
stays within the distance tolerance of the ideal one (in units of ``a_y / (mu g)`` for a
speed axis); the region of attraction of a start-pose sweep; and the error-budget test:
whether the measured lateral slip follows the soft-contact creep ``a_c tau_c / 2``.
"""

from __future__ import annotations

import json
import math
import statistics
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from carsim.atomic import atomic_path
from carsim.roster import DEFAULT_PLANTS, PHYSICS, ROSTER
from carsim.sweep.spec import SPEED_KEY, SweepSpec

#: The agreement metric of the envelope and its tolerance when the scenario sets none [m]:
#: the 2 cm that every built-in scenario checks.
ENVELOPE_METRIC = "max_trajectory_distance"
DEFAULT_DISTANCE_TOL = 0.02
#: The creep prediction "holds" where measured / predicted slip lies in this band: a
#: factor 2 either way (the prediction is an order-of-magnitude budget, not a fit).
CREEP_BAND = (0.5, 2.0)
#: Below this predicted creep [m/s] the slip is at the solver's noise floor; not judged.
CREEP_FLOOR = 1e-7
#: Steering within this fraction of the scenario's limit ``car.M`` counts as saturated.
STEER_SATURATION = 0.99
#: The steering limit of a row whose scenario JSON does not name one: the paper's pi/3 [rad].
_DEFAULT_M = math.pi / 3
#: Combinations of the other axes listed one by one under a speed axis's envelope.
MAX_GROUPS = 32


def _num(v: Any) -> float | None:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        return None
    return float(v)


def _g(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.3g}"


def _v(v: Any) -> str:
    return _g(v) if isinstance(v, float) else str(v)


def _coord(r: dict[str, Any]) -> str:
    try:
        coords = json.loads(r["params_json"])
    except (KeyError, ValueError, TypeError):
        return r.get("name", "?")
    return ", ".join(f"{k} = {_g(v) if isinstance(v, float) else v}" for k, v in coords.items())


def _steer_limit(r: dict[str, Any]) -> float:
    """The steering limit ``car.M`` [rad] of the row's resolved scenario."""
    try:
        m = _num(json.loads(r["scenario_json"])["params"]["M"])
    except (KeyError, ValueError, TypeError):
        m = None
    return _DEFAULT_M if m is None else m


def _tolerance(rows: Sequence[dict[str, Any]]) -> float:
    try:
        tol = json.loads(rows[0]["scenario_json"]).get("tolerances", {})
        return float(tol.get(ENVELOPE_METRIC, DEFAULT_DISTANCE_TOL))
    except (KeyError, ValueError, IndexError, TypeError):
        return DEFAULT_DISTANCE_TOL


def _within(r: dict[str, Any], tol: float) -> bool:
    d = _num(r.get(ENVELOPE_METRIC))
    return r["status"] != "failed" and d is not None and d <= tol


def _ay_envelope(ay: Sequence[tuple[float, dict[str, Any]]], tol: float) -> str:
    """Up to which a_y/(mu g) the runs ``ay`` (sorted by it) stay within ``tol``."""
    first_out = next((a for a, r in ay if not _within(r, tol)), None)
    if first_out is None:
        return (f"within {tol * 100:g} cm over the whole range tried, a_y up to"
                f" {_g(ay[-1][0])} μg.")
    last_in = max((a for a, _ in ay if a < first_out), default=0.0)
    return (f"max distance ≤ {tol * 100:g} cm while a_y ≤ {_g(last_in)} μg; the first run"
            f" beyond it has a_y = {_g(first_out)} μg.")


def envelope_lines(spec: SweepSpec, rows: Sequence[dict[str, Any]]) -> list[str]:
    """Where physics stays within the distance tolerance of the ideal model."""
    tol = _tolerance(rows)
    have = [r for r in rows if _num(r.get(ENVELOPE_METRIC)) is not None
            or r["status"] == "failed"]
    if not have or spec.plants != DEFAULT_PLANTS:
        return []
    n_in = sum(_within(r, tol) for r in have)
    ran = [r for r in have if r["status"] != "failed"]
    largest = max(((_num(r.get(ENVELOPE_METRIC)) or 0.0) for r in ran), default=None)
    out = [f"- Max distance physics–kinematic ≤ {tol * 100:g} cm in {n_in} of {len(have)} runs"
           f" ({len(have) - len(ran)} failed, see Failures); largest over the runs that ended"
           f" {_g(largest)} m."]
    ay = [(a, r) for r in have if (a := _num(r.get("ay_over_mu_g"))) is not None]
    use_ay = SPEED_KEY in spec.axis_keys and any(a > 0 for a, _ in ay)
    if use_ay:
        ay.sort(key=lambda p: p[0])
        overall = _ay_envelope(ay, tol)
        out.append("- " + overall[0].upper() + overall[1:])
        others = [a.key for a in spec.axes if a.key != SPEED_KEY]
        if others and spec.mode == "grid" and not spec.start_pose:
            groups: dict[str, list[tuple[float, dict[str, Any]]]] = {}
            for a, r in ay:
                groups.setdefault(json.dumps([r.get(k) for k in others]), []).append((a, r))
            if len(groups) > 1:
                out.append(f"- The same for each combination of {', '.join(others)}:")
                try:
                    ordered = sorted(groups.items(), key=lambda kv: json.loads(kv[0]))
                except TypeError:  # values of different types: keep the order of a_y
                    ordered = list(groups.items())
                for label, sub in ordered[:MAX_GROUPS]:
                    tag = ", ".join(f"{k} = {_v(v)}"
                                    for k, v in zip(others, json.loads(label), strict=True))
                    out.append(f"  - {tag}: {_ay_envelope(sub, tol)}")
    for axis in spec.axes:
        if (axis.key == SPEED_KEY and use_ay or axis.values is None or spec.mode != "grid"
                or spec.start_pose):
            continue
        ok_vals = [v for v in axis.values
                   if all(_within(r, tol) for r in have if r.get(axis.key) == v)]
        if len(ok_vals) == len(axis.values):
            out.append(f"- `{axis.key}`: within tolerance at every value tried"
                       f" ({_v(axis.values[0])} … {_v(axis.values[-1])}).")
        elif ok_vals:
            out.append(f"- `{axis.key}`: every run ended within tolerance only at "
                       + ", ".join(_v(v) for v in ok_vals)
                       + ".")
        else:
            out.append(f"- `{axis.key}`: no value keeps every run within tolerance.")
    return out


def failure_lines(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Failed runs by class and cause, with the first one's coordinates."""
    failed = [r for r in rows if r["status"] == "failed"]
    if not failed:
        return ["- No run failed."]
    out = []
    groups = Counter((r.get("error_class"), r.get("error_cause"), r.get("error_plant"))
                     for r in failed)
    for (cls, cause, plant), n in groups.most_common():
        first = next(r for r in failed if (r.get("error_class"), r.get("error_cause"),
                                           r.get("error_plant")) == (cls, cause, plant))
        times = [t for r in failed if (r.get("error_class"), r.get("error_cause"),
                                       r.get("error_plant")) == (cls, cause, plant)
                 and (t := _num(r.get("error_time"))) is not None]
        when = f", at t = {_g(min(times))}–{_g(max(times))} s" if times else ""
        out.append(f"- {n} × {cls} ({cause}) in the {plant} run{when}; e.g. {first['name']}"
                   f" ({_coord(first)}).")
    return out


def roa_lines(spec: SweepSpec, rows: Sequence[dict[str, Any]]) -> list[str]:
    """Region of attraction: converged fraction per plant and per start heading."""
    if not spec.start_pose:
        return []
    out = []
    for kind in ROSTER:
        p, label = kind.name, kind.title
        oc = [r.get(f"outcome_{p}") for r in rows if r.get(f"outcome_{p}")]
        if not oc:
            continue
        c = Counter(oc)
        parts = ", ".join(f"{k} {v}" for k, v in c.most_common())
        out.append(f"- {label}: converges (final goal distance < {spec.converge_tol:g} m) from"
                   f" {c.get('converged', 0)} of {len(oc)} start poses"
                   f" ({100 * c.get('converged', 0) / len(oc):.1f} %); {parts}.")
    if any(a.key == "initial.theta" for a in spec.axes):
        heads = sorted({r["initial.theta"] for r in rows})
        cells = []
        for h in heads:
            sub = [r for r in rows if r["initial.theta"] == h]
            k = sum(r.get("outcome_kinematic") == "converged" for r in sub)
            ph = sum(r.get("outcome_physics") == "converged" for r in sub)
            cells.append(f"θ0 = {h:.3g}: {k}/{len(sub)} ideal, {ph}/{len(sub)} physics")
        out.append("- By start heading: " + "; ".join(cells) + ".")
    both = [r for r in rows if r.get("outcome_kinematic") and r.get("outcome_physics")]
    if both:
        same = sum(r["outcome_kinematic"] == r["outcome_physics"] for r in both)
        out.append(f"- Ideal and physics reach the same outcome from {same} of {len(both)}"
                   " start poses.")
    return out


def creep_lines(spec: SweepSpec, rows: Sequence[dict[str, Any]]) -> list[str]:
    """The error budget: measured slip against the creep prediction a_c tau_c / 2."""
    judged = [(r, q) for r in rows
              if (_num(r.get("creep_pred_rms")) or 0) > CREEP_FLOOR
              and (q := _num(r.get("slip_ratio"))) is not None]
    if not judged:
        return ["- No run turned enough to test the creep prediction (predicted creep below"
                f" {CREEP_FLOOR:g} m/s everywhere, or no physics run)."]
    lo, hi = CREEP_BAND
    inside = [(r, q) for r, q in judged if lo <= q <= hi]
    qs = [q for _, q in judged]
    out = [f"- Measured / predicted lateral slip (RMS over the run, prediction a_c·τ_c/2"
           f" from the physics car's own turn rate): median {statistics.median(qs):.4f},"
           f" range {min(qs):.4f}–{max(qs):.4f} over {len(judged)} runs;"
           f" {len(inside)} of them within a factor 2."]
    if len(inside) == len(judged):
        out.append("- The slip follows the soft-contact creep prediction across the whole"
                   " range.")
    else:
        outside = [(r, q) for r, q in judged if not lo <= q <= hi]
        sat = sum((_num(r.get("steering_max_abs")) or 0) >= STEER_SATURATION * _steer_limit(r)
                  for r, _ in outside)
        slide = sum((_num(r.get("ay_over_mu_g")) or 0) > 0.5 for r, _ in outside)
        first = min(outside, key=lambda p: p[0]["idx"])[0]
        out.append(f"- It stops following it in {len(outside)} runs (e.g. {_coord(first)},"
                   f" ratio {_g(_num(first.get('slip_ratio')))}); of these {sat} have the"
                   f" steering at its limit and {slide} exceed a_y = 0.5 μg (sliding).")
    dist = [(_num(r.get(ENVELOPE_METRIC)), _num(r.get("creep_pred_rms"))) for r, _ in judged]
    k = [d / c for d, c in dist if d is not None and c]
    if len(k) >= 2 and min(k) > 0:
        spread = max(k) / min(k)
        verdict = ("scales with the predicted creep" if spread <= 3.0
                   else "does not scale with the creep alone")
        out.append(f"- Car-to-car distance / predicted creep: {_g(min(k))}–{_g(max(k))} s"
                   f" (spread ×{spread:.3g}): the distance {verdict}"
                   " (a spread within ×3 counts as scaling).")
    return out


def write_summary(spec: SweepSpec, rows: Sequence[dict[str, Any]], out_dir: Path,
                  pictures: Sequence[Path] = ()) -> Path:
    """Write ``summary.md`` atomically; returns its path."""
    status = Counter(r["status"] for r in rows)
    wall = sum(_num(r.get("wall_time")) or 0.0 for r in rows)
    axes = "; ".join(
        f"`{a.key}` " + (f"{len(a.values)} values {a.values[0]!r} … {a.values[-1]!r}"
                         if a.values is not None else f"range {a.bounds}")
        for a in spec.axes)
    lines = [f"# Sweep `{spec.name}`", ""]
    if spec.description:
        lines += [spec.description, ""]
    lines += [f"Base `{spec.base}`, plants `{spec.plant}`, mode `{spec.mode}`; axes: {axes}.",
              f"{len(rows)} runs: " + ", ".join(f"{k} {v}" for k, v in status.most_common())
              + f"; {wall:.0f} s of run time in total.", ""]
    for title, body in (("Envelope", envelope_lines(spec, rows)),
                        ("Region of attraction", roa_lines(spec, rows)),
                        ("Failures", failure_lines(rows)),
                        ("Error budget: soft-contact creep", creep_lines(spec, rows)
                         if PHYSICS.name in spec.plants else [])):
        if body:
            lines += [f"## {title}", "", *body, ""]
    if pictures:
        lines += ["## Pictures", "", *[f"![{p.stem}]({p.name})" for p in pictures], ""]
    path = out_dir / "summary.md"
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines))
    return path
