"""``summary.md`` of a sweep: the envelope in words and numbers, from the stored rows.

It opens with the finding (:func:`headline`: which axis sets the envelope and where its
boundary lies, in units; failed runs attributed to the axis whose values change their share
most, its marginal effect), then states how many runs were within or outside tolerance or
failed and why; where along each axis the physics car stays within the distance tolerance of
the ideal one (in units of ``a_y / (μ g)`` for a speed axis); the region of attraction of a
start-pose sweep, the sampled ideal run against the MuJoCo car (the same loop) and the
continuous against the sampled ideal run; and the error-budget test: whether the measured
lateral slip follows the soft-contact creep ``a_c (tau_c - h) / 2``. Statuses and outcomes are said
in the words of :mod:`carsim.sweep.vocabulary`.
"""

from __future__ import annotations

import itertools
import json
import math
import statistics
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from carsim.atomic import atomic_path
from carsim.roster import DEFAULT_PLANTS, PHYSICS, ROSTER, pair_prefix, pairs
from carsim.sweep.onset import onsets
from carsim.sweep.spec import SPEED_KEY, SweepSpec
from carsim.sweep.vocabulary import outcome_words, status_words
from carsim.units import format_length, format_value, quantity, run_title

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
#: Another axis of a speed sweep "sets the envelope" when it moves the a_y/(μ g) at which
#: the cars part by this factor or more (else lateral acceleration alone does).
AXIS_SETS_ENVELOPE = 2.0
#: Neighbouring axis values whose shares differ by at most this are said as one range.
SAME_SHARE = 0.05
#: A start-pose axis whose marginal effect on convergence reaches this share is named too.
SECOND_AXIS_EFFECT = 0.5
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


def _runs(n: int) -> str:
    return f"{n} run" if n == 1 else f"{n} runs"


def _coord(r: Mapping[str, Any]) -> str:
    try:
        coords = json.loads(r["params_json"])
    except (KeyError, ValueError, TypeError):
        return r.get("name", "?")
    return ", ".join(f"{quantity(k).name} = {format_value(k, v)}" for k, v in coords.items())


def _steer_limit(r: Mapping[str, Any]) -> float:
    """The steering limit ``car.M`` [rad] of the row's resolved scenario."""
    try:
        m = _num(json.loads(r["scenario_json"])["params"]["M"])
    except (KeyError, ValueError, TypeError):
        m = None
    return _DEFAULT_M if m is None else m


def _tolerance(rows: Sequence[Mapping[str, Any]]) -> float:
    try:
        tol = json.loads(rows[0]["scenario_json"]).get("tolerances", {})
        return float(tol.get(ENVELOPE_METRIC, DEFAULT_DISTANCE_TOL))
    except (KeyError, ValueError, IndexError, TypeError):
        return DEFAULT_DISTANCE_TOL


def _within(r: Mapping[str, Any], tol: float) -> bool:
    d = _num(r.get(ENVELOPE_METRIC))
    return r["status"] != "failed" and d is not None and d <= tol


def _ay(v: float | None) -> str:
    """A lateral acceleration in units of μ g: ``a_y = 0.3 μ·g``."""
    return f"a_y = {_g(v)} μ·g"


def _ay_envelope(ay: Sequence[tuple[float, Mapping[str, Any]]], tol: float) -> str:
    """Up to which a_y/(mu g) the runs ``ay`` (sorted by it) stay within ``tol``."""
    first_out = next((a for a, r in ay if not _within(r, tol)), None)
    if first_out is None:
        return (f"within {format_length(tol)} over the whole range tried, up to"
                f" {_ay(ay[-1][0])}.")
    last_in = max((a for a, _ in ay if a < first_out), default=None)
    if last_in is None:
        return (f"beyond {format_length(tol)} already at the lowest lateral acceleration"
                f" tried, {_ay(first_out)}.")
    return (f"max distance ≤ {format_length(tol)} while a_y ≤ {_g(last_in)} μ·g; the first run"
            f" beyond it has {_ay(first_out)}.")


def _envelope_name() -> str:
    return quantity(ENVELOPE_METRIC).name


def _marginal(rows: Sequence[Mapping[str, Any]], key: str,
              hit: Callable[[Mapping[str, Any]], bool]) -> list[tuple[Any, float, int]]:
    """(value, fraction of its runs where ``hit``, run count) per value of axis ``key``."""
    by: dict[Any, list[bool]] = {}
    for r in rows:
        by.setdefault(_hashable(r.get(key)), []).append(hit(r))
    order = sorted(by, key=lambda v: (isinstance(v, str), v))
    return [(v, sum(by[v]) / len(by[v]), len(by[v])) for v in order]


def _hashable(v: Any) -> Any:
    return tuple(v) if isinstance(v, list) else v


def _effect(marg: Sequence[tuple[Any, float, int]]) -> float:
    """The marginal effect of an axis: the range of its values' fractions."""
    fr = [f for _, f, _ in marg]
    return max(fr) - min(fr) if fr else 0.0


def _driver(spec: SweepSpec, rows: Sequence[Mapping[str, Any]],
            hit: Callable[[Mapping[str, Any]], bool]) -> tuple[str, list[tuple[Any, float, int]],
                                                          float] | None:
    """The axis whose values change the fraction of ``hit`` runs most, its marginal, and the
    largest effect of any other axis; None without axes that vary."""
    effects = [(a.key, m) for a in spec.axes if len(m := _marginal(rows, a.key, hit)) > 1]
    if not effects:
        return None
    effects.sort(key=lambda km: -_effect(km[1]))
    others = max((_effect(m) for _, m in effects[1:]), default=0.0)
    return effects[0][0], effects[0][1], others


def _side(key: str, marg: Sequence[tuple[Any, float, int]], what: str) -> str:
    """Where along axis ``key`` the runs with ``what`` lie, in words, from its marginal."""
    name = quantity(key).name
    every = [v for v, f, _ in marg if f == 1.0]
    none = [v for v, f, _ in marg if f == 0.0]
    vals = [v for v, _, _ in marg]
    if every and none and all(isinstance(v, int | float) for v in vals):
        ordered = [f for _, f, _ in marg]
        if ordered == sorted(ordered):  # more of them at larger values
            lo = max(none)
            hi = min(every)
            return (f"{what} in every run with {name} ≥ {format_value(key, hi)} and in none"
                    f" with {name} ≤ {format_value(key, lo)}")
        if ordered == sorted(ordered, reverse=True):
            lo, hi = max(every), min(none)
            return (f"{what} in every run with {name} ≤ {format_value(key, lo)} and in none"
                    f" with {name} ≥ {format_value(key, hi)}")
    zeros = next((k for k, (_, f, _) in enumerate(marg) if f > 0), len(marg))
    if len(marg) > 5 and 0 < zeros < len(marg):
        tail = ", ".join(f"{format_value(key, v)}: {round(100 * f)} %" for v, f, _ in marg[zeros:])
        if len(marg) - zeros > 4:
            tail = (f"{round(100 * marg[zeros][1])} % at {format_value(key, marg[zeros][0])}"
                    f" rising to {round(100 * marg[-1][1])} % at"
                    f" {format_value(key, marg[-1][0])}")
        return (f"{what} in no run with {name} ≤ {format_value(key, marg[zeros - 1][0])};"
                f" above, by {name}: {tail}")
    groups: list[list[tuple[Any, float, int]]] = []
    for m in marg:  # neighbouring values of about the same share said once
        if groups and abs(m[1] - groups[-1][0][1]) <= SAME_SHARE:
            groups[-1].append(m)
        else:
            groups.append([m])
    parts = []
    for g in groups:
        lo, hi = round(100 * min(f for _, f, _ in g)), round(100 * max(f for _, f, _ in g))
        share = f"{lo} %" if lo == hi else f"{lo}–{hi} %"
        at = (f"at {format_value(key, g[0][0])}" if len(g) == 1 else
              f"from {format_value(key, g[0][0])} to {format_value(key, g[-1][0])}")
        parts.append(f"{share} {at}")
    return f"the share {what} by {name} is {', '.join(parts)}"


def _crossings(spec: SweepSpec, rows: Sequence[Mapping[str, Any]], tol: float) -> list[str]:
    """Along a single numeric axis: where the sampling error overtakes the physics error,
    and where each distance metric first exceeds ``tol``."""
    if len(spec.axes) != 1:
        return []
    key = spec.axes[0].key
    ran = sorted((r for r in rows if r["status"] != "failed" and _num(r.get(key)) is not None),
                 key=lambda r: float(r[key]))
    out = []
    sampling = [n for kind in ROSTER for n in kind.internal_metric_names
                if n.endswith("max_distance")]
    for name in sampling:
        pairs_ = [(r[key], a, b) for r in ran if (a := _num(r.get(name))) is not None
                  and (b := _num(r.get(ENVELOPE_METRIC))) is not None]
        over = next((p for p in pairs_ if p[1] > p[2]), None)
        if over is not None and pairs_[0][1] <= pairs_[0][2]:
            out.append(f"sampling (the ideal model's sampled vs continuous loop,"
                       f" {format_length(over[1])}) overtakes physics (MuJoCo car vs sampled"
                       f" ideal model, {format_length(over[2])}) from {quantity(key).name} ="
                       f" {format_value(key, over[0])} on")
    for name in [*sampling, ENVELOPE_METRIC]:
        vals = [(r[key], v) for r in ran if (v := _num(r.get(name))) is not None]
        first = next(((x, v) for x, v in vals if v > tol), None)
        if first is not None and vals[0][1] <= tol:
            out.append(f"the {quantity(name).name} passes {format_length(tol)} at"
                       f" {quantity(key).name} = {format_value(key, first[0])}"
                       f" ({format_length(first[1])})")
    return out


def headline(spec: SweepSpec, rows: Sequence[Mapping[str, Any]]) -> str:
    """The finding in one or two sentences: which factor sets the envelope, where its
    boundary lies (with units), and what causes the failed runs."""
    if not rows:
        return "No run stored yet."
    if spec.start_pose:
        return _roa_headline(spec, rows)
    tol = _tolerance(rows)
    out: list[str] = []
    failed = [r for r in rows if r["status"] == "failed"]
    if failed:
        out.append(_failure_cause(spec, rows))
    ay = [(a, r) for r in rows if (a := _num(r.get("ay_over_mu_g"))) is not None]
    metric_known = any(_num(r.get(ENVELOPE_METRIC)) is not None for r in rows)
    if SPEED_KEY in spec.axis_keys and any(a > 0 for a, _ in ay) and metric_known:
        out.append(_speed_headline(spec, rows, tol))
    elif metric_known:
        inside = [r for r in rows if _within(r, tol)]
        worst = max((r for r in rows if r["status"] != "failed"
                     and _num(r.get(ENVELOPE_METRIC)) is not None),
                    key=lambda r: float(r[ENVELOPE_METRIC]), default=None)
        outside = [r for r in rows if not _within(r, tol) and r["status"] != "failed"]
        if not outside and failed and worst is not None:
            out.append(f"Every run that ended stays within {format_length(tol)} of the ideal"
                       f" model (largest {format_length(float(worst[ENVELOPE_METRIC]))}).")
        elif len(inside) == len(rows) and worst is not None:
            out.append(f"The MuJoCo car stays within {format_length(tol)} of the ideal model in"
                       f" every run (largest {format_length(float(worst[ENVELOPE_METRIC]))},"
                       f" at {_coord(worst)}).")
        else:
            drive = _driver(spec, rows, lambda r: not _within(r, tol))
            if drive is not None:
                key, marg, others = drive
                rest = ("" if len(spec.axes) == 1 else " (no other axis changes it)"
                        if others == 0 else f" (the other axes change that share by at most"
                        f" {round(100 * others)} %)")
                what = (f"outside {format_length(tol)} or failed" if failed
                        else f"distance > {format_length(tol)}")
                out.append(f"{quantity(key).name[0].upper()}{quantity(key).name[1:]} sets the"
                           f" envelope: {_side(key, marg, what)}{rest}.")
        cross = _crossings(spec, rows, tol)
        if cross:
            out.append("Along the axis, " + "; ".join(cross) + ".")
    return " ".join(out) or "No run reports the agreement metric; see the sections below."


def _speed_headline(spec: SweepSpec, rows: Sequence[Mapping[str, Any]], tol: float) -> str:
    """Where, in a_y/(μ g), the MuJoCo car leaves the ideal model, over all other axes."""
    others = [a.key for a in spec.axes if a.key != SPEED_KEY]
    groups: dict[str, list[tuple[float, Mapping[str, Any]]]] = {}
    for r in rows:
        a = _num(r.get("ay_over_mu_g"))
        if a is not None:
            groups.setdefault(json.dumps([_hashable(r.get(k)) for k in others]),
                              []).append((a, r))
    bounds: list[tuple[str, float | None, float | None]] = []
    for label, sub in groups.items():
        sub.sort(key=lambda p: p[0])
        first_out = next((a for a, r in sub if not _within(r, tol)), None)
        last_in = max((a for a, r in sub if first_out is None or a < first_out), default=None)
        bounds.append((label, last_in, first_out))
    outs = [b for _, _, b in bounds if b is not None]
    ins = [a for _, a, _ in bounds if a is not None]
    names = ", ".join(quantity(k).name for k in others)
    where = f" over all {len(groups)} combinations of {names}" if len(groups) > 1 else ""
    if not outs:
        return (f"Lateral acceleration sets the envelope, and the MuJoCo car stays within"
                f" {format_length(tol)} of the ideal model up to the largest tried,"
                f" {_ay(max(ins) if ins else None)}{where}.")
    if not ins:
        return (f"Lateral acceleration a_y / (μ g) sets no envelope here: the MuJoCo car is"
                f" beyond {format_length(tol)} of the ideal model already at the lowest lateral"
                f" acceleration tried, {_ay(min(outs))}{where}.")
    if len(groups) == 1:
        text = (f"Lateral acceleration a_y / (μ g) sets the envelope: the MuJoCo car leaves the"
                f" ideal model by more than {format_length(tol)} between"
                f" {_ay(ins[0] if ins else 0.0)} (last run within) and {_g(outs[0])} μ·g"
                " (first run beyond).")
    else:
        text = (f"Lateral acceleration a_y / (μ g) sets the envelope: the MuJoCo car leaves the"
                f" ideal model by more than {format_length(tol)} between a_y ="
                f" {_g(min(ins) if ins else 0.0)} and {_g(max(outs))} μ·g{where}"
                f" (last run within: {_g(min(ins) if ins else None)}–"
                f"{_g(max(ins) if ins else None)} μ·g; first beyond: {_g(min(outs))}–"
                f"{_g(max(outs))} μ·g).")
    if len(groups) > 1 and others:
        spread = []
        for k in others:
            by: dict[Any, list[float]] = {}
            for label, _, b in bounds:
                if b is not None:
                    v = json.loads(label)[others.index(k)]
                    by.setdefault(_hashable(v), []).append(b)
            if len(by) > 1:
                med = {v: statistics.median(bs) for v, bs in by.items()}
                lo, hi = min(med, key=med.__getitem__), max(med, key=med.__getitem__)
                spread.append((med[hi] - med[lo], k, lo, hi, med))
        if spread:
            d, k, lo, hi, med = max(spread, key=lambda p: p[0])
            rest = [quantity(o).name for o in others if o != k]
            over = f"median over {', '.join(rest)}" if rest else "one run each"
            if med[lo] > 0 and med[hi] / med[lo] >= AXIS_SETS_ENVELOPE:
                name = quantity(k).name
                return (f"{name[0].upper()}{name[1:]} sets where the MuJoCo car leaves the"
                        f" ideal model by more than {format_length(tol)}: from a_y ="
                        f" {_g(med[hi])} μ·g at {format_value(k, hi)} down to {_g(med[lo])} μ·g"
                        f" at {format_value(k, lo)} (first run beyond, {over}); over all"
                        f" {len(groups)} combinations the first run beyond lies at"
                        f" {_g(min(outs))}–{_g(max(outs))} μ·g.")
            text += (f" Of the other axes, {quantity(k).name} moves it most: first run beyond at"
                     f" {_g(med[lo])} μ·g ({format_value(k, lo)}) to {_g(med[hi])} μ·g"
                     f" ({format_value(k, hi)}), {over}.")
    return text


def _failure_cause(spec: SweepSpec, rows: Sequence[Mapping[str, Any]]) -> str:
    """The failed runs attributed to the axis whose values change their share most."""
    failed = [r for r in rows if r["status"] == "failed"]
    classes = Counter(str(r.get("error_class")) for r in failed)
    kinds = ", ".join(f"{n} × {c}" for c, n in classes.most_common())
    ay = [(a, r) for r in rows if (a := _num(r.get("ay_over_mu_g"))) is not None]
    if SPEED_KEY in spec.axis_keys and len(ay) == len(rows) and not spec.start_pose:
        lowest = min(a for a, r in ay if r["status"] == "failed")
        above = [r for a, r in ay if a >= lowest]
        where = (f"every run from {_ay(lowest)} on, none below" if len(above) == len(failed)
                 else f"none below {_ay(lowest)}, {len(failed)} of the {len(above)} runs from"
                 " there on")
        return (f"{len(failed)} of {len(rows)} runs failed ({kinds}), all at high lateral"
                f" acceleration: {where}.")
    drive = _driver(spec, rows, lambda r: r["status"] == "failed")
    if drive is None or spec.start_pose:
        return f"{len(failed)} of {len(rows)} runs failed ({kinds})."
    key, marg, others = drive
    rest = (f" (the other axes change the share of failures by at most {round(100 * others)} %)"
            if len(spec.axes) > 1 else "")
    return (f"{len(failed)} of {len(rows)} runs failed ({kinds}), caused by"
            f" {quantity(key).name}: {_side(key, marg, 'failed')}{rest}.")


#: Tolerances of the onset of departure [m]: the envelope's 2 cm and a coarse 10 cm.
ONSET_TOLERANCES = (0.02, 0.10)


def onset_lines(spec: SweepSpec, rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """For a speed sweep: the a_y / (mu g) at which each pair of plants first parts by more
    than each of :data:`ONSET_TOLERANCES`, per combination of the other axes
    (:func:`carsim.sweep.onset.onsets`: bracketed by neighbouring runs; a failed run counts
    as beyond)."""
    if SPEED_KEY not in spec.axis_keys:
        return []
    others = [a.key for a in spec.axes if a.key != SPEED_KEY]
    out: list[str] = []
    for a, b in pairs(spec.plants):
        metric = pair_prefix(a.name, b.name) + ENVELOPE_METRIC
        if not any(_num(r.get(metric)) is not None for r in rows):
            continue
        for tol in ONSET_TOLERANCES:
            for o in onsets(rows, metric, tol, by=others):
                group = ", ".join(f"{quantity(k).name} = {format_value(k, v)}"
                                  for k, v in o.group)
                out.append(f"- {a.title} vs {b.title}, {format_length(tol)}"
                           + (f", {group}" if group else "") + f": {o.describe()}.")
    if out and spec.search is not None:
        out.insert(0, "From the evaluated runs only: a boundary search runs the points its"
                      " predicate needs, so a bracket of another pair or tolerance spans the"
                      " runs around it, not the grid's neighbours.")
    return out


def envelope_lines(spec: SweepSpec, rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Where physics stays within the distance tolerance of the ideal model."""
    tol = _tolerance(rows)
    have = [r for r in rows if _num(r.get(ENVELOPE_METRIC)) is not None
            or r["status"] == "failed"]
    if not have or spec.plants != DEFAULT_PLANTS:
        return []
    n_in = sum(_within(r, tol) for r in have)
    ran = [r for r in have if r["status"] != "failed"]
    largest = max(((_num(r.get(ENVELOPE_METRIC)) or 0.0) for r in ran), default=None)
    name = _envelope_name()
    out = [f"- {name[0].upper()}{name[1:]} ≤ {format_length(tol)} in {n_in} of {len(have)} runs"
           f" ({_runs(len(have) - len(ran))} failed, see Failures); largest over"
           " the runs that ended "
           + (format_length(largest) if largest is not None else "n/a") + "."]
    ay = [(a, r) for r in have if (a := _num(r.get("ay_over_mu_g"))) is not None]
    use_ay = SPEED_KEY in spec.axis_keys and any(a > 0 for a, _ in ay)
    if use_ay:
        ay.sort(key=lambda p: p[0])
        overall = _ay_envelope(ay, tol)
        out.append("- " + overall[0].upper() + overall[1:])
        others = [a.key for a in spec.axes if a.key != SPEED_KEY]
        if others and spec.mode == "grid" and not spec.start_pose:
            groups: dict[str, list[tuple[float, Mapping[str, Any]]]] = {}
            for a, r in ay:
                groups.setdefault(json.dumps([r.get(k) for k in others]), []).append((a, r))
            if len(groups) > 1:
                out.append("- The same for each combination of "
                           f"{', '.join(quantity(k).name for k in others)}:")
                try:
                    ordered = sorted(groups.items(), key=lambda kv: json.loads(kv[0]))
                except TypeError:  # values of different types: keep the order of a_y
                    ordered = list(groups.items())
                for label, sub in ordered[:MAX_GROUPS]:
                    tag = ", ".join(f"{quantity(k).name} = {format_value(k, v)}"
                                    for k, v in zip(others, json.loads(label), strict=True))
                    out.append(f"  - {tag}: {_ay_envelope(sub, tol)}")
    for axis in spec.axes:
        if (axis.key == SPEED_KEY and use_ay or axis.values is None or spec.mode != "grid"
                or spec.start_pose):
            continue
        name = quantity(axis.key).name
        marg = _marginal(have, axis.key, lambda r: _within(r, tol))
        ok_vals = [v for v, f, _ in marg if f == 1.0]
        if len(ok_vals) == len(marg):
            out.append(f"- {name}: within tolerance at every value tried"
                       f" ({format_value(axis.key, marg[0][0])} …"
                       f" {format_value(axis.key, marg[-1][0])}).")
        else:
            out.append(f"- {name}: share of its runs within tolerance: " + ", ".join(
                f"{format_value(axis.key, v)}: {round(100 * f)} %" for v, f, _ in marg)
                + f" (marginal effect {round(100 * _effect(marg))} %).")
    return out


def failure_lines(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Failed runs by class and cause, with the first one's coordinates."""
    failed = [r for r in rows if r["status"] == "failed"]
    if not failed:
        return [f"- No {status_words('failed')}."]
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


def _run_columns() -> list[tuple[str, str]]:
    """(row column, human name) of every run's outcome, compared runs first."""
    from carsim.sweep.runrow import outcome_column

    cols = [(outcome_column(k, k.compared), run_title(k.compared.label)) for k in ROSTER]
    cols += [(outcome_column(k, r), run_title(r.label)) for k in ROSTER for r in k.runs
             if r != k.compared]
    return cols


def _roa_headline(spec: SweepSpec, rows: Sequence[Mapping[str, Any]]) -> str:
    cols = [(c, t) for c, t in _run_columns() if any(r.get(c) for r in rows)]
    parts = [f"{t} from {sum(r.get(c) == 'converged' for r in rows)}" for c, t in cols]
    text = (f"Of {len(rows)} start poses, the car converges (within"
            f" {format_length(spec.converge_tol)} of the goal) for the " + ", ".join(parts)
            + ".")
    compared = [c for c, _ in cols[:len([k for k in ROSTER if any(
        r.get(f'outcome_{k.name}') for r in rows)])]]
    if compared:
        first = compared[0]
        drive = _driver(spec, rows, lambda r: r.get(first) == "converged")
        if drive is not None and _effect(drive[1]) > 0:
            key, marg, _ = drive
            text += (f" {quantity(key).name[0].upper()}{quantity(key).name[1:]} bounds it most:"
                     f" {_side(key, marg, 'converged')}.")
            hit = (lambda r: r.get(first) == "converged")  # noqa: E731
            runner = max(((a.key, m) for a in spec.axes if a.key != key
                          and len(m := _marginal(rows, a.key, hit)) > 1),
                         key=lambda km: _effect(km[1]), default=None)
            if runner is not None and _effect(runner[1]) >= SECOND_AXIS_EFFECT:
                k2, m2 = runner
                text += f" Next, {_side(k2, m2, 'converged')}."
    if len(compared) >= 2:
        a, b = compared[:2]
        same = sum(r.get(a) == r.get(b) for r in rows)
        text += (f" In the same sampled loop, the plants agree on the outcome from {same} of"
                 f" {len(rows)} starts")
        extra = [(c, t) for c, t in cols if c not in compared]
        if extra:
            c, t = extra[0]
            base = next(cc for cc, _ in cols if cc in compared)
            diff = sum(r.get(c) != r.get(base) for r in rows if r.get(c))
            text += f"; sampling alone (continuous vs sampled loop) changes it at {diff}"
        text += "."
    return text


def roa_lines(spec: SweepSpec, rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Region of attraction: converged fraction per run and per start heading."""
    if not spec.start_pose:
        return []
    out = []
    cols = [(c, t) for c, t in _run_columns() if any(r.get(c) for r in rows)]
    for column, label in cols:
        oc = [str(r[column]) for r in rows if r.get(column)]
        c = Counter(oc)
        parts = ", ".join(f"{outcome_words(k)} {v}" for k, v in c.most_common())
        out.append(f"- {label}: converges (final goal distance < {spec.converge_tol:g} m) from"
                   f" {c.get('converged', 0)} of {len(oc)} start poses"
                   f" ({100 * c.get('converged', 0) / len(oc):.1f} %); {parts}.")
    if any(a.key == "initial.theta" for a in spec.axes):
        heads = sorted({r["initial.theta"] for r in rows})
        cells = []
        for h in heads:
            sub = [r for r in rows if r["initial.theta"] == h]
            counts = ", ".join(f"{sum(r.get(c) == 'converged' for r in sub)}/{len(sub)} {t}"
                               for c, t in cols)
            cells.append(f"θ₀ = {h:.3g} rad: {counts}")
        out.append("- By start heading: " + "; ".join(cells) + ".")
    for (a, ta), (b, tb) in itertools.combinations(cols, 2):
        both = [r for r in rows if r.get(a) and r.get(b)]
        if both:
            same = sum(r[a] == r[b] for r in both)
            out.append(f"- {ta} and {tb} reach the same outcome from {same} of {len(both)}"
                       " start poses.")
    return out


def creep_lines(spec: SweepSpec, rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The error budget: measured slip against the creep prediction a_c (tau_c - h) / 2."""
    judged = [(r, q) for r in rows
              if (_num(r.get("creep_pred_rms")) or 0) > CREEP_FLOOR
              and (q := _num(r.get("slip_ratio"))) is not None]
    if not judged:
        return ["- No run turned enough to test the creep prediction (predicted creep below"
                f" {CREEP_FLOOR:g} m/s everywhere, or no physics run)."]
    lo, hi = CREEP_BAND
    inside = [(r, q) for r, q in judged if lo <= q <= hi]
    qs = [q for _, q in judged]
    out = [f"- Measured / predicted lateral slip (RMS over the run, prediction a_c·(τ_c − h)/2"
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
        out.append(f"- It stops following it in {_runs(len(outside))} (e.g. {_coord(first)},"
                   f" ratio {_g(_num(first.get('slip_ratio')))}); of these {sat} have the"
                   f" steering at its limit and {slide} exceed a_y = 0.5 μ·g (sliding).")
    dist = [(_num(r.get(ENVELOPE_METRIC)), _num(r.get("creep_pred_rms"))) for r, _ in judged]
    k = [d / c for d, c in dist if d is not None and c]
    if len(k) >= 2 and min(k) > 0:
        spread = max(k) / min(k)
        verdict = ("scales with the predicted creep" if spread <= 3.0
                   else "does not scale with the creep alone")
        out.append(f"- Car-to-car distance ÷ predicted creep speed: {_g(min(k))}–{_g(max(k))} s,"
                   " i.e. the distance is what the creep would accumulate in that time"
                   f" (spread ×{spread:.3g}): the distance {verdict}"
                   " (a spread within ×3 counts as scaling).")
    return out


def _span(key: str, lo: float, hi: float) -> str:
    return f"{format_value(key, lo)}–{format_value(key, hi)}"


def boundary_lines(spec: SweepSpec, found: dict[str, Any] | None,
                   rows: Sequence[Mapping[str, Any]] = ()) -> list[str]:
    """The boundary a search found, with its resolution and coarse grid, in words (along a
    speed axis also in a_y/(μ g), from the ``rows`` at the bracket's ends)."""
    if found is None:
        return []

    def ay_at(coords: dict[str, Any], key: str, v: float) -> float | None:
        for r in rows:
            if r.get(key) == v and all(r.get(k) == c for k, c in coords.items()):
                return _num(r.get("ay_over_mu_g"))
        return None

    keys = found["axes"]
    res = "; ".join(f"`{k}` {v:g}" + (" (ratio of neighbours minus 1)" if lg else "")
                    for (k, v), lg in zip(found["resolution"].items(), found["log"],
                                          strict=True))
    coarse = "; ".join(f"`{k}` {len(v)} values {format_value(k, v[0])} … {format_value(k, v[-1])}"
                       for k, v in found["coarse"].items())
    out = [f"- Predicate: inside while {found['describe']} (a failed run is outside).",
           f"- Searched over {', '.join(f'`{k}`' for k in keys)} from the coarse grid {coarse},"
           f" to the resolution {res}: {found['runs']} runs in {found['rounds']} rounds"
           + ("" if found["complete"] else " (incomplete: runs lost; rerun to finish)") + "."]
    hidden = sum(len(g["hidden"]) for g in found["groups"])
    out.append("- Assumption (a boundary connected at the coarse grid's resolution): "
               + ("no coarse cell hid a boundary." if not hidden else
                  f"FAILED in {hidden} coarse cell(s) whose corners agree but whose"
                  " refinement does not (listed below; refined too)."))
    for g in found["groups"][:MAX_GROUPS]:
        head = ", ".join(f"{quantity(k).name} {format_value(k, v)}"
                         for k, v in g["coords"].items()) or "all runs"
        cells = g["cells"]
        if not cells:
            side = ("inside" if g["inside"] == g["runs"] else "outside" if not g["inside"]
                    else "mixed without a boundary cell")
            out.append(f"- {head}: no boundary within the grid; every run {side}"
                       f" ({g['runs']} runs).")
        elif len(keys) == 1:
            k = keys[0]
            parts = []
            for c in cells:
                lo, hi = c[k]
                a, _ = c["inside"]
                ins, outs = (lo, hi) if a else (hi, lo)
                ay = (ay_at(g["coords"], k, ins), ay_at(g["coords"], k, outs))
                parts.append(f"inside at {format_value(k, ins)}, outside at"
                             f" {format_value(k, outs)}"
                             + (f" ({_ay(ay[0])} and {_ay(ay[1])})"
                                if k == SPEED_KEY and None not in ay else "")
                             + (" (a hidden crossing)" if c["hidden"] else ""))
            out.append(f"- {head}: boundary {'; '.join(parts)} ({g['runs']} runs).")
        else:
            box = ", ".join(f"`{k}` " + _span(k, min(c[k][0] for c in cells),
                                              max(c[k][1] for c in cells)) for k in keys)
            out.append(f"- {head}: {len(cells)} boundary cells within {box}"
                       f" ({g['runs']} runs, {g['inside']} inside).")
        for h in g["hidden"]:
            out.append("  - hidden boundary in the coarse cell "
                       + ", ".join(f"`{k}` {_span(k, *h[k])}" for k in keys))
    if len(found["groups"]) > MAX_GROUPS:
        out.append(f"- … and {len(found['groups']) - MAX_GROUPS} more combinations (the store's"
                   " meta `boundary` holds them all).")
    return out


def write_summary(spec: SweepSpec, rows: Sequence[Mapping[str, Any]], out_dir: Path,
                  pictures: Sequence[Path] = (), found: dict[str, Any] | None = None) -> Path:
    """Write ``summary.md`` atomically; returns its path (``found``: a boundary search's
    boundary, stated in its own section)."""
    status = Counter(r["status"] for r in rows)
    wall = sum(_num(r.get("wall_time")) or 0.0 for r in rows)
    axes = "; ".join(
        f"{quantity(a.key).name} (`{a.key}`) "
        + (f"{len(a.values)} values {format_value(a.key, a.values[0])} …"
           f" {format_value(a.key, a.values[-1])}"
           if a.values is not None else f"range {a.bounds}")
        for a in spec.axes)
    lines = [f"# Sweep `{spec.name}`", "", f"**{headline(spec, rows)}**", ""]
    if spec.description:
        lines += [spec.description, ""]
    lines += [f"Base `{spec.base}`, plants `{spec.plant}`, mode `{spec.mode}`; axes: {axes}.",
              f"{len(rows)} runs: " + ", ".join(f"{status_words(k)} {v}"
                                                for k, v in status.most_common())
              + f"; {wall:.0f} s of run time in total.", ""]
    for title, body in (("Boundary", boundary_lines(spec, found, rows)),
                        ("Envelope", envelope_lines(spec, rows)),
                        ("Onset of departure", onset_lines(spec, rows)),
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
