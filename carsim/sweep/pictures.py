"""Pictures of a sweep, drawn from its stored rows next to the database.

* one axis: each metric against the parameter (failed runs marked along the bottom,
  tolerances dashed): ``sweep_1d.png``;
* two or more axes: heat maps of the first two axes (one row per combination of the
  others), log colour scale for distances, the tolerance as a white contour, failed runs
  crossed: ``sweep_2d.png``;
* ``plot = "lines"`` with two or more axes: also each metric against the first axis (a
  speed axis against a_y/(mu g)), one line per combination of the others:
  ``sweep_lines.png``;
* start poses: the region of attraction, ideal and physics side by side, coloured by outcome
  (converged ones by their final error), one row per start heading: ``roa.png``.
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # headless: never open a window

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import LogNorm, Normalize  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from carsim.plots import save_figure  # noqa: E402
from carsim.roster import ROSTER
from carsim.sweep.spec import SPEED_KEY, Axis, SweepSpec  # noqa: E402

#: Metrics drawn when the sweep file does not list its own (those the rows have).
DEFAULT_METRICS = ("max_trajectory_distance", "physics_steady_error", "kinematic_steady_error",
                   "lateral_slip_max", "steering_error_max", "speed_error_max")
#: Heat maps per row of ``sweep_2d.png`` (the first metrics of the list).
MAX_HEATMAPS = 3
#: Rows of small multiples at most (combinations of the extra axes, or start headings).
MAX_FACETS = 8
#: Heat maps with at most this many cells print each cell's value.
MAX_ANNOTATED = 80
#: Start headings side by side in a region-of-attraction figure.
ROA_COLUMNS = 4
#: Log colour scale when the finite positive values span more than this factor.
LOG_SPAN = 10.0

OUTCOME_STYLE = {  # outcome -> (colour, legend text); "converged" is coloured by final error
    "not_converged": ("#ff7f0e", "did not converge"),
    "singular": ("#d62728", "controller singular"),
    "sim_failure": ("#000000", "simulation failure"),
    "error": ("#e377c2", "other error"),
    "not_run": ("#bbbbbb", "not run"),
}
_START = ("initial.x", "initial.y", "initial.theta")


def _tolerances(rows: Sequence[dict[str, Any]]) -> dict[str, float]:
    try:
        return dict(json.loads(rows[0]["scenario_json"]).get("tolerances", {}))
    except (KeyError, ValueError, IndexError, TypeError):
        return {}


def _metrics(spec: SweepSpec, rows: Sequence[dict[str, Any]]) -> list[str]:
    wanted = spec.metrics or DEFAULT_METRICS
    return [m for m in wanted if any(_num(r.get(m)) is not None for r in rows)]


def _num(v: Any) -> float | None:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        return None
    return float(v)


def _label(axis: Axis) -> str:
    return axis.key + (" [x vector]" if axis.vector is not None else "")


def _norm(values: np.ndarray) -> Normalize:
    fin = values[np.isfinite(values)]
    pos = fin[fin > 0]
    if pos.size and pos.size == fin.size and pos.max() > LOG_SPAN * pos.min():
        return LogNorm(pos.min(), pos.max())
    if fin.size == 0:
        return Normalize(0, 1)
    lo, hi = float(fin.min()), float(fin.max())
    return Normalize(lo, hi if hi > lo else lo + 1e-12)


def _fmt(v: Any) -> str:
    return f"{v:.3g}" if isinstance(v, float) else str(v)


# --------------------------------------------------------------------------- 1-D


def draw_1d(spec: SweepSpec, rows: Sequence[dict[str, Any]], out_dir: Path) -> Path:
    """Each metric against the single axis; failures marked, tolerances dashed."""
    axis = spec.axes[0]
    metrics = _metrics(spec, rows) or ["wall_time"]
    tol = _tolerances(rows)
    use_ay = axis.key == SPEED_KEY and any((_num(r.get("ay_over_mu_g")) or 0) > 0 for r in rows)
    xkey = "ay_over_mu_g" if use_ay else axis.key
    categorical = any(isinstance(r.get(xkey), str) for r in rows)
    cats = sorted({r[xkey] for r in rows}) if categorical else []

    def xval(r: dict[str, Any]) -> float:
        return float(cats.index(r[xkey])) if categorical else float(r[xkey])

    panels = [metrics] if spec.plot == "overlay" else [[m] for m in metrics]
    n = len(panels)
    ncol = 2 if n > 1 else 1
    nrow = math.ceil(n / ncol)
    size = (6.2 * ncol, 3.3 * nrow) if spec.plot != "overlay" else (7.5, 4.8)
    fig, axs = plt.subplots(nrow, ncol, figsize=size, squeeze=False)
    rs = sorted(rows, key=xval)
    xs_num = [xval(r) for r in rs]
    log_x = not categorical and not use_ay and (axis.log or (
        min(xs_num) > 0 and max(xs_num) >= 50 * min(xs_num)))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, names in enumerate(panels):
        ax = axs[k // ncol][k % ncol]
        ys_all: list[float] = []
        for c, name in enumerate(names):
            colour = colours[c % len(colours)]
            ok = [(xval(r), y) for r in rs
                  if r["status"] != "failed" and (y := _num(r.get(name))) is not None]
            if ok:
                xs, ys = zip(*ok, strict=True)
                ax.plot(xs, ys, "o-", ms=3.5, lw=1.0, color=colour,
                        label=name if len(names) > 1 else "run")
            bad = [(xval(r), y) for r in rs
                   if r["status"] == "check_failed" and (y := _num(r.get(name))) is not None]
            if bad and len(names) == 1:
                xs, ys = zip(*bad, strict=True)
                ax.plot(xs, ys, "o", ms=6, mfc="none", color="#ff7f0e", label="check failed")
            if name in tol:
                ax.axhline(tol[name], color=colour if len(names) > 1 else "k", ls="--", lw=0.8,
                           label=f"tolerance {tol[name]:g}" + (f" ({name})" if len(names) > 1
                                                                else ""))
            ys_all += [y for _, y in ok]
        fails = [xval(r) for r in rs if r["status"] == "failed"]
        if fails:
            ax.plot(fails, [0.02] * len(fails), "x", color="#d62728", ms=7, mew=2,
                    transform=ax.get_xaxis_transform(), label="run failed", clip_on=False)
        if ys_all and min(ys_all) > 0 and max(ys_all) > LOG_SPAN * min(ys_all):
            ax.set_yscale("log")
        if log_x:
            ax.set_xscale("log")
        if categorical:
            ax.set_xticks(range(len(cats)), cats)
        ax.set_title(names[0] if len(names) == 1 else "metrics [SI units]", fontsize=9)
        ax.set_xlabel("a_y / (mu g)" if use_ay else _label(axis), fontsize=8)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    for k in range(n, nrow * ncol):
        axs[k // ncol][k % ncol].set_visible(False)
    fig.suptitle(f"sweep {spec.name}: {len(rows)} runs, "
                 f"{sum(r['status'] == 'failed' for r in rows)} failed", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, out_dir / "sweep_1d.png")


# --------------------------------------------------------------------------- 2-D


def _values(rows: Sequence[dict[str, Any]], key: str) -> list[Any]:
    vals = {r[key] for r in rows}
    return sorted(vals, key=lambda v: (isinstance(v, str), v))


def draw_2d(spec: SweepSpec, rows: Sequence[dict[str, Any]], out_dir: Path) -> Path:
    """Heat maps over the first two axes, one row per combination of the other axes."""
    ax_x, ax_y = spec.axes[0], spec.axes[1]
    extra = list(spec.axes[2:])
    metrics = (_metrics(spec, rows) or ["wall_time"])[:MAX_HEATMAPS]
    tol = _tolerances(rows)
    combos = list(itertools.product(*(_values(rows, a.key) for a in extra)))[:MAX_FACETS]
    grid = spec.mode == "grid"
    nrow, ncol = len(combos), len(metrics)
    fig, axs = plt.subplots(nrow, ncol, figsize=(4.8 * ncol, 3.9 * nrow), squeeze=False)
    for ri, combo in enumerate(combos):
        sub = [r for r in rows if all(r[a.key] == v for a, v in zip(extra, combo, strict=True))]
        tag = ", ".join(f"{a.key}={_fmt(v)}" for a, v in zip(extra, combo, strict=True))
        for ci, name in enumerate(metrics):
            ax = axs[ri][ci]
            vals = np.array([np.nan if r["status"] == "failed" or _num(r.get(name)) is None
                             else _num(r.get(name)) for r in sub])
            norm = _norm(np.array([_num(r.get(name)) or np.nan for r in rows], dtype=float))
            if grid:
                xs, ys = _values(sub, ax_x.key), _values(sub, ax_y.key)
                z = np.full((len(ys), len(xs)), np.nan)
                failed = []
                for r, v in zip(sub, vals, strict=True):
                    i, j = xs.index(r[ax_x.key]), ys.index(r[ax_y.key])
                    z[j, i] = v
                    if r["status"] == "failed":
                        failed.append((i, j))
                im = ax.imshow(z, origin="lower", aspect="auto", norm=norm, cmap="viridis",
                               interpolation="nearest")
                step_x = max(1, len(xs) // 6)
                step_y = max(1, len(ys) // 6)
                ax.set_xticks(range(0, len(xs), step_x), [_fmt(v) for v in xs[::step_x]])
                ax.set_yticks(range(0, len(ys), step_y), [_fmt(v) for v in ys[::step_y]])
                if name in tol and len(xs) > 1 and len(ys) > 1 and np.isfinite(z).any():
                    zz = np.where(np.isfinite(z), z, np.nanmax(z))
                    if zz.min() < tol[name] < zz.max():
                        ax.contour(zz, levels=[tol[name]], colors="white", linewidths=1.5)
                if z.size <= MAX_ANNOTATED:
                    for (j, i), v in np.ndenumerate(z):
                        if np.isfinite(v):
                            ax.text(i, j, f"{v:.2g}", ha="center", va="center", fontsize=6,
                                    color="w" if norm(v) < 0.6 else "k")
                if failed:
                    fi, fj = zip(*failed, strict=True)
                    ax.plot(fi, fj, "x", color="#d62728", ms=7, mew=2)
            else:
                xv = [r[ax_x.key] for r in sub]
                yv = [r[ax_y.key] for r in sub]
                im = ax.scatter(xv, yv, c=vals, norm=norm, cmap="viridis", s=18)
                bad = [(r[ax_x.key], r[ax_y.key]) for r in sub if r["status"] == "failed"]
                if bad:
                    bx, by = zip(*bad, strict=True)
                    ax.plot(bx, by, "x", color="#d62728", ms=6, mew=1.5)
                if ax_x.log:
                    ax.set_xscale("log")
                if ax_y.log:
                    ax.set_yscale("log")
            fig.colorbar(im, ax=ax, shrink=0.85)
            title = name + (f" (tol {tol[name]:g}: white)" if name in tol else "")
            ax.set_title(title + (f"\n{tag}" if tag else ""), fontsize=8)
            ax.set_xlabel(_label(ax_x), fontsize=8)
            ax.set_ylabel(_label(ax_y), fontsize=8)
            ax.tick_params(labelsize=7)
    fig.suptitle(f"sweep {spec.name}: {len(rows)} runs, red x = run failed", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, out_dir / "sweep_2d.png")


# --------------------------------------------------------------------------- lines


#: Line styles of the combinations of the third and later axes in ``sweep_lines.png``.
_STYLES = ("-", "--", ":", "-.")
_MARKERS = ("o", "s", "^", "v", "D", "P")


def _short(key: str) -> str:
    return key.rsplit(".", 1)[-1]


def draw_lines(spec: SweepSpec, rows: Sequence[dict[str, Any]], out_dir: Path) -> Path:
    """Each metric against the first axis (a speed axis: against a_y/(mu g)), one line per
    combination of the other axes: colour by the second axis, line style by the rest."""
    ax_x, ax_c = spec.axes[0], spec.axes[1]
    extra = list(spec.axes[2:])
    metrics = _metrics(spec, rows) or ["wall_time"]
    tol = _tolerances(rows)
    use_ay = ax_x.key == SPEED_KEY and any((_num(r.get("ay_over_mu_g")) or 0) > 0
                                           for r in rows)
    xkey = "ay_over_mu_g" if use_ay else ax_x.key
    if any(_num(r.get(xkey)) is None for r in rows):
        return draw_2d(spec, rows, out_dir)  # a categorical first axis has no line
    cvals = _values(rows, ax_c.key)
    combos = list(itertools.product(*(_values(rows, a.key) for a in extra)))
    cmap = plt.get_cmap("viridis")
    ncol = 2 if len(metrics) > 1 else 1
    nrow = math.ceil(len(metrics) / ncol)
    fig, axs = plt.subplots(nrow, ncol, figsize=(6.4 * ncol, 4.2 * nrow), squeeze=False)
    for k, name in enumerate(metrics):
        ax = axs[k // ncol][k % ncol]
        for ci, cv in enumerate(cvals):
            colour = cmap(ci / max(1, len(cvals) - 1) * 0.9)
            for si, combo in enumerate(combos):
                sub = sorted((r for r in rows if r[ax_c.key] == cv and all(
                    r[a.key] == v for a, v in zip(extra, combo, strict=True))),
                    key=lambda r: float(r[xkey]))
                ok = [(float(r[xkey]), y) for r in sub
                      if r["status"] != "failed" and (y := _num(r.get(name))) is not None]
                tag = ", ".join([f"{_short(ax_c.key)} = {_fmt(cv)}"] + [
                    f"{_short(a.key)} = {_fmt(v)}" for a, v in zip(extra, combo, strict=True)])
                if ok:
                    xs, ys = zip(*ok, strict=True)
                    ax.plot(xs, ys, ls=_STYLES[si % len(_STYLES)],
                            marker=_MARKERS[si % len(_MARKERS)], ms=2.5, lw=1.0,
                            color=colour, label=tag)
                fails = [float(r[xkey]) for r in sub if r["status"] == "failed"]
                if fails:
                    ax.plot(fails, [0.02 + 0.02 * si] * len(fails), "x", color=colour, ms=5,
                            mew=1.5, transform=ax.get_xaxis_transform(), clip_on=False)
        if name in tol:
            ax.axhline(tol[name], color="k", ls="--", lw=0.8, label=f"tolerance {tol[name]:g}")
        ax.set_yscale("log")
        if ax_x.log and not use_ay:
            ax.set_xscale("log")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("a_y / (mu g)" if use_ay else _label(ax_x), fontsize=8)
        ax.grid(alpha=0.3, which="both")
        ax.tick_params(labelsize=7)
    spare = [axs[k // ncol][k % ncol] for k in range(len(metrics), nrow * ncol)]
    for ax in spare:
        ax.set_visible(False)
    handles, labels = axs[0][0].get_legend_handles_labels()
    many = len(cvals) * len(combos) > 8
    if spare:  # the legend in the empty panel
        spare[0].set_visible(True)
        spare[0].axis("off")
        spare[0].legend(handles, labels, loc="center", fontsize=7, ncol=2 if many else 1)
    else:
        axs[0][0].legend(fontsize=6, ncol=2 if many else 1)
    fig.suptitle(f"sweep {spec.name}: {len(rows)} runs, "
                 f"{sum(r['status'] == 'failed' for r in rows)} failed (x along the bottom)",
                 fontsize=10)
    fig.tight_layout()
    return save_figure(fig, out_dir / "sweep_lines.png")


# --------------------------------------------------------------------------- start poses


def _final(r: dict[str, Any], prefix: str) -> float | None:
    v = _num(r.get(f"{prefix}_final_goal_distance"))
    return v if v is not None else _num(r.get(f"{prefix}_final_error"))


def draw_roa(spec: SweepSpec, rows: Sequence[dict[str, Any]], out_dir: Path) -> Path:
    """Region of attraction: start position map per start heading, ideal | physics."""
    keys = [a.key for a in spec.axes]
    xk = "initial.x" if "initial.x" in keys else keys[0]
    yk = "initial.y" if "initial.y" in keys else next((k for k in keys if k != xk), None)
    fk = next((k for k in keys if k not in (xk, yk)), None)
    facets = _values(rows, fk)[:MAX_FACETS] if fk is not None else [None]
    plants = [p for p in ROSTER.names() if any(f"outcome_{p}" in r for r in rows)]
    finals = np.array([v for r in rows for p in plants
                       if (v := _final(r, ROSTER[p].compared.prefix)) is not None and v > 0])
    lo, hi = ((float(finals.min()), max(float(finals.max()), float(finals.min()) * 1.01))
              if finals.size else (0.0, 1.0))
    norm = LogNorm(lo, hi) if finals.size else Normalize(lo, hi)
    cmap = plt.get_cmap("viridis")
    # Facets (start headings) in columns, ROA_COLUMNS at most; each facet row of the figure
    # is one row per plant, so ideal and physics of a heading sit one above the other.
    fcols = min(ROA_COLUMNS, len(facets))
    frows = math.ceil(len(facets) / fcols)
    nrow, ncol = frows * len(plants), fcols
    fig, axs = plt.subplots(nrow, ncol, figsize=(3.4 * ncol, 2.9 * nrow + 1.2), squeeze=False)
    for k in range(len(facets), frows * fcols):
        for pi in range(len(plants)):
            axs[(k // fcols) * len(plants) + pi][k % fcols].set_visible(False)
    xs_all = _values(rows, xk)
    ms = max(8.0, min(100.0, 4000.0 / max(1, len(xs_all)) ** 2))
    for fi, fv in enumerate(facets):
        sub = [r for r in rows if fk is None or r[fk] == fv]
        for pi, p in enumerate(plants):
            ax = axs[(fi // fcols) * len(plants) + pi][fi % fcols]
            counts: dict[str, int] = {}
            for r in sub:
                oc = r.get(f"outcome_{p}") or "not_run"
                counts[oc] = counts.get(oc, 0) + 1
                yv = r[yk] if yk is not None else 0.0
                fe = _final(r, ROSTER[p].compared.prefix)
                if oc in ("converged", "not_converged") and fe is not None and fe > 0:
                    ax.scatter([r[xk]], [yv], color=[cmap(norm(fe))], s=ms, linewidths=0,
                               marker="s" if oc == "converged" else "o")
                else:
                    colour = OUTCOME_STYLE.get(oc, OUTCOME_STYLE["error"])[0]
                    ax.scatter([r[xk]], [yv], color=[colour], marker="X", s=ms * 0.8,
                               linewidths=0)
            conv = counts.get("converged", 0)
            plant_name = ROSTER[p].title
            head = ""
            if fk is not None:
                short = {"initial.theta": "θ0", "initial.x": "x0", "initial.y": "y0"}.get(fk, fk)
                head = f", {short} = {_fmt(fv)}"
            ax.set_title(f"{plant_name}{head}: {conv}/{len(sub)} converged", fontsize=8)
            ax.set_xlabel(xk, fontsize=8)
            ax.set_ylabel(yk or "", fontsize=8)
            ax.tick_params(labelsize=7)
            ax.set_aspect("equal", adjustable="datalim")
    handles = [Line2D([], [], marker="s", ls="", color=cmap(0.5),
                      label=f"converged: final goal distance < {spec.converge_tol:g} m"),
               Line2D([], [], marker="o", ls="", color=cmap(0.9),
                      label="ran to the end, not converged")]
    handles += [Line2D([], [], marker="X", ls="", color=c, label=t)
                for k, (c, t) in OUTCOME_STYLE.items() if k not in ("not_converged", "not_run")]
    fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=8, frameon=False)
    height = fig.get_figheight()
    fig.subplots_adjust(top=1 - 0.7 / height, bottom=0.9 / height, left=0.06, right=0.88,
                        hspace=0.5, wspace=0.3)
    cax = fig.add_axes((0.91, 0.3, 0.015, 0.4))
    sm = plt.cm.ScalarMappable(norm=norm, cmap=cmap)
    cb = fig.colorbar(sm, cax=cax, label="final distance to goal [m] (runs that ended)")
    if lo <= spec.converge_tol <= hi:
        cb.ax.axhline(spec.converge_tol, color="w", lw=2)
    fig.suptitle(f"region of attraction, sweep {spec.name}: {len(rows)} start poses",
                 fontsize=10, y=1 - 0.25 / height)
    return save_figure(fig, out_dir / "roa.png")


def draw_all(spec: SweepSpec, rows: Sequence[dict[str, Any]], out_dir: Path) -> list[Path]:
    """Every picture that fits the sweep's axes; the paths written."""
    if not rows:
        return []
    out_dir.mkdir(parents=True, exist_ok=True)
    if spec.start_pose:
        return [draw_roa(spec, rows, out_dir)]
    if len(spec.axes) == 1:
        return [draw_1d(spec, rows, out_dir)]
    if spec.plot == "lines":
        return [draw_2d(spec, rows, out_dir), draw_lines(spec, rows, out_dir)]
    return [draw_2d(spec, rows, out_dir)]
