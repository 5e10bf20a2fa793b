"""Pictures of a sweep, drawn from its stored rows next to the database.

* one axis: each metric against the parameter (failed runs marked along the bottom,
  tolerances dashed): ``sweep_1d.png``;
* two or more axes: heat maps of the first two axes (one row per combination of the
  others), log colour scale for distances, the tolerance boundary along cell edges (each
  cell plainly inside or outside), failed runs crossed: ``sweep_2d.png``;
* ``plot = "lines"`` with two or more axes: also each metric against the first axis (a
  speed axis against a_y/(mu g)), one line per combination of the others:
  ``sweep_lines.png``;
* start poses: the region of attraction, one map per plant in the same sampled-data loop
  (sampled ideal model, MuJoCo car), coloured by outcome (converged ones by their final
  distance), and the continuous against the sampled ideal loop as its own map; one column
  per start heading: ``roa.png``.

Every axis and colour bar carries a human name and its unit (:func:`carsim.units.quantity`);
statuses and outcomes are said in the words of :mod:`carsim.sweep.vocabulary`.
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # headless: never open a window

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.colors import LogNorm, Normalize  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.ticker import FuncFormatter  # noqa: E402

from carsim.plots import save_figure  # noqa: E402
from carsim.roster import ROSTER  # noqa: E402
from carsim.sweep.runrow import outcome_column  # noqa: E402
from carsim.sweep.spec import SPEED_KEY, Axis, SweepSpec  # noqa: E402
from carsim.sweep.vocabulary import OUTCOME_WORDS, status_words  # noqa: E402
from carsim.units import axis_label, format_quantity, format_value, quantity, run_title  # noqa: E402

#: Metrics drawn when the sweep file does not list its own (those the rows have).
DEFAULT_METRICS = ("max_trajectory_distance", "physics_steady_error", "kinematic_steady_error",
                   "lateral_slip_max", "steering_error_max", "speed_error_max")
#: Heat maps per row of ``sweep_2d.png`` (the first metrics of the list).
MAX_HEATMAPS = 3
#: Rows of small multiples at most (combinations of the extra axes, or start headings).
MAX_FACETS = 8
#: Heat maps with at most this many cells print each cell's value.
MAX_ANNOTATED = 80
#: Offset of a grid's runs above a search's line in a 1-D ``boundary.png`` [lines].
GRID_OFFSET = 0.25
#: Panels of ``boundary.png`` at most (combinations, times slices of a third searched axis).
MAX_BOUNDARY_FACETS = 16
#: Start headings side by side in a region-of-attraction figure.
ROA_COLUMNS = 4
#: Log colour scale when the finite positive values span more than this factor.
LOG_SPAN = 10.0

OUTCOME_STYLE = {  # outcome -> (colour, legend text); "converged" is coloured by final error
    k: (c, OUTCOME_WORDS[k]) for k, c in (
        ("not_converged", "#ff7f0e"), ("singular", "#d62728"), ("sim_failure", "#000000"),
        ("error", "#e377c2"), ("not_run", "#bbbbbb"))}
#: Colours of the continuous-vs-sampled map: (continuous converged, sampled converged) ->
#: (colour, legend text).
AGREEMENT_STYLE = {
    (True, True): ("#2ca02c", "both loops converge"),
    (False, False): ("#7f7f7f", "neither loop converges"),
    (True, False): ("#9467bd", "only the continuous loop converges"),
    (False, True): ("#17becf", "only the sampled loop converges"),
}
#: Most significant digits of a heat-map cell's value (one near its tolerance).
CELL_MAX_DIGITS = 6
#: Colour of the tolerance boundary drawn on the heat maps (along cell edges).
BOUNDARY_COLOUR = "#ff00ff"
_START = ("initial.x", "initial.y", "initial.theta")


def _tolerances(rows: Sequence[Mapping[str, Any]]) -> dict[str, float]:
    try:
        return dict(json.loads(rows[0]["scenario_json"]).get("tolerances", {}))
    except (KeyError, ValueError, IndexError, TypeError):
        return {}


def _metrics(spec: SweepSpec, rows: Sequence[Mapping[str, Any]]) -> list[str]:
    wanted = spec.metrics or DEFAULT_METRICS
    return [m for m in wanted if any(_num(r.get(m)) is not None for r in rows)]


def _num(v: Any) -> float | None:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        return None
    return float(v)


def _label(axis: Axis, values: Sequence[Any] = ()) -> tuple[str, float]:
    """(axis label with its unit, factor from stored to shown values) of ``axis``."""
    nums = [float(v) for v in values if _num(v) is not None]
    return axis_label(axis.key, nums)


def _metric_label(name: str, rows: Sequence[Mapping[str, Any]],
                  tol: float | None = None) -> tuple[str, str, float]:
    """(human name, unit shown, factor) of metric ``name`` over ``rows``: in the unit of its
    tolerance where it has one (the boundary reads in round numbers), else of its median."""
    vals = [v for r in rows if (v := _num(r.get(name))) is not None]
    label, factor = axis_label(name, [tol] if tol else [float(np.median(vals))] if vals else [])
    q = quantity(name)
    unit = label[len(q.name):].strip().strip("[]")
    return q.name, unit, factor


def _cell_text(v: float, tol: float | None = None) -> str:
    """A heat-map cell's value in four characters or so (``160``, ``0.41``, ``4e-05``); near
    the tolerance ``tol`` (same unit) with the digits that show on which side it lies."""
    text = f"{v:.0f}" if abs(v) >= 100 else f"{v:.2g}"
    if tol is None or v == tol:
        return text
    digits = 2
    while ((float(text) > tol) != (v > tol) or float(text) == tol) and digits < CELL_MAX_DIGITS:
        digits += 1
        text = f"{v:.{digits}g}"
    return text


def _plain_ticks(ax: Any) -> None:
    """Log axes labelled 0.1, 1, 10 rather than 10^-1, 10^0, 10^1."""
    for axis, scale in ((ax.xaxis, ax.get_xscale()), (ax.yaxis, ax.get_yscale())):
        if scale == "log":
            axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))


def _tol_text(name: str, tol: float) -> str:
    return format_quantity(tol, quantity(name).unit or "")


def boundary_edges(z: np.ndarray, tol: float) -> list[tuple[tuple[float, float],
                                                          tuple[float, float]]]:
    """Cell edges between the cells of ``z`` within ``tol`` (finite, ``<= tol``) and the
    others, as segments ((x0, y0), (x1, y1)) in cell coordinates (cell ``z[j, i]`` centred
    at (i, j)): the tolerance boundary drawn so that each cell is plainly in or out."""
    inside = np.isfinite(z) & (np.nan_to_num(z, nan=np.inf) <= tol)
    ny, nx = z.shape
    change = np.zeros((ny, nx, 2), dtype=bool)  # [j, i, 0]: right edge; [j, i, 1]: top edge
    change[:, :-1, 0] = inside[:, :-1] != inside[:, 1:]
    change[:-1, :, 1] = inside[:-1, :] != inside[1:, :]
    segs = []
    for j, i, top in zip(*(a.tolist() for a in np.nonzero(change)), strict=True):
        segs.append(((i - 0.5, j + 0.5), (i + 0.5, j + 0.5)) if top
                    else ((i + 0.5, j - 0.5), (i + 0.5, j + 0.5)))
    return segs


def _norm(values: np.ndarray) -> Normalize:
    fin = values[np.isfinite(values)]
    pos = fin[fin > 0]
    if pos.size and pos.size == fin.size and pos.max() > LOG_SPAN * pos.min():
        return LogNorm(pos.min(), pos.max())
    if fin.size == 0:
        return Normalize(0, 1)
    lo, hi = float(fin.min()), float(fin.max())
    return Normalize(lo, hi if hi > lo else lo + 1e-12)


def _fmt(v: Any, key: str = "") -> str:
    """A coordinate as text: in its key's unit where one is given."""
    if key:
        return format_value(key, v)
    return f"{v:.3g}" if isinstance(v, float) else str(v)


# --------------------------------------------------------------------------- 1-D


def _failed_count(rows: Sequence[Mapping[str, Any]]) -> str:
    n = sum(r["status"] == "failed" for r in rows)
    return f"{n} {'run' if n == 1 else 'runs'} failed"


def draw_1d(spec: SweepSpec, rows: Sequence[Mapping[str, Any]], out_dir: Path) -> Path:
    """Each metric against the single axis; failures marked, tolerances dashed."""
    axis = spec.axes[0]
    metrics = _metrics(spec, rows) or ["wall_time"]
    tol = _tolerances(rows)
    use_ay = axis.key == SPEED_KEY and any((_num(r.get("ay_over_mu_g")) or 0) > 0 for r in rows)
    xkey = "ay_over_mu_g" if use_ay else axis.key
    categorical = any(isinstance(r.get(xkey), str) for r in rows)
    cats = sorted({r[xkey] for r in rows}) if categorical else []
    xlabel, xfac = axis_label(xkey, [] if categorical else [float(r[xkey]) for r in rows])

    def xval(r: Mapping[str, Any]) -> float:
        return float(cats.index(r[xkey])) if categorical else float(r[xkey]) * xfac

    panels = [metrics] if spec.plot == "overlay" else [[m] for m in metrics]
    n = len(panels)
    ncol = 2 if n > 1 else 1
    nrow = math.ceil(n / ncol)
    size = (6.2 * ncol, 3.5 * nrow) if spec.plot != "overlay" else (7.5, 5.0)
    fig, axs = plt.subplots(nrow, ncol, figsize=size, squeeze=False)
    rs = sorted(rows, key=xval)
    xs_num = [xval(r) for r in rs]
    log_x = not categorical and not use_ay and (axis.log or (
        min(xs_num) > 0 and max(xs_num) >= 50 * min(xs_num)))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, names in enumerate(panels):
        ax = axs[k // ncol][k % ncol]
        ys_all: list[float] = []
        # one unit for the panel: that of the metrics' common SI unit and largest value
        panel_rows = [{"v": r.get(m)} for r in rows for m in names]
        units = {quantity(m).unit for m in names}
        shared = len(units) == 1
        _, unit, yfac = _metric_label(names[0], [{names[0]: p["v"]} for p in panel_rows],
                                      max((tol[m] for m in names if m in tol), default=None))
        if not shared:
            unit, yfac = "SI units", 1.0
        for c, name in enumerate(names):
            colour = colours[c % len(colours)]
            human = quantity(name).name
            ok = [(xval(r), y * yfac) for r in rs
                  if r["status"] != "failed" and (y := _num(r.get(name))) is not None]
            if ok:
                xs, ys = zip(*ok, strict=True)
                ax.plot(xs, ys, "o-", ms=3.5, lw=1.0, color=colour,
                        label=human if len(names) > 1 else "run")
            bad = [(xval(r), y * yfac) for r in rs
                   if r["status"] == "check_failed" and (y := _num(r.get(name))) is not None]
            if bad and len(names) == 1:
                xs, ys = zip(*bad, strict=True)
                ax.plot(xs, ys, "o", ms=6, mfc="none", color="#ff7f0e",
                        label=f"run {status_words('check_failed')}")
            if name in tol:
                ax.axhline(tol[name] * yfac, color=colour if len(names) > 1 else "k", ls="--",
                           lw=0.8, label=f"tolerance {_tol_text(name, tol[name])}"
                           + (f" ({human})" if len(names) > 1 else ""))
            ys_all += [y for _, y in ok]
        fails = [xval(r) for r in rs if r["status"] == "failed"]
        if fails:
            ax.plot(fails, [0.02] * len(fails), "x", color="#d62728", ms=7, mew=2,
                    transform=ax.get_xaxis_transform(), label=status_words("failed"),
                    clip_on=False)
        if ys_all and min(ys_all) > 0 and max(ys_all) > LOG_SPAN * min(ys_all):
            ax.set_yscale("log")
        if log_x:
            ax.set_xscale("log")
        _plain_ticks(ax)
        if categorical:
            ax.set_xticks(range(len(cats)), [_fmt(c, xkey) for c in cats])
        if len(names) == 1:
            ax.set_title(quantity(names[0]).name, fontsize=9)
        ax.set_ylabel(f"[{unit}]" if len(names) == 1 else
                      ("distance" if units == {"m"} else "value") + f" [{unit}]", fontsize=8)
        ax.set_xlabel(xlabel, fontsize=8)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    for k in range(n, nrow * ncol):
        axs[k // ncol][k % ncol].set_visible(False)
    fig.suptitle(f"sweep {spec.name}: {len(rows)} runs, {_failed_count(rows)}", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, out_dir / "sweep_1d.png")


# --------------------------------------------------------------------------- 2-D


def _values(rows: Sequence[Mapping[str, Any]], key: str) -> list[Any]:
    vals = {_hashable(r[key]) for r in rows}
    return sorted(vals, key=lambda v: (isinstance(v, str), v))


def _hashable(v: Any) -> Any:
    return tuple(v) if isinstance(v, list) else v


def _vector_value(axis: Axis, v: Any) -> Any:
    """A vector axis's coordinate: its scalar (the first non-zero component's factor)."""
    if isinstance(v, tuple) and axis.vector is not None:
        c = next((x for x in axis.vector if x), 1.0)
        return next((float(x) / c for x in v if x), 0.0)
    return v


def _tick_text(axis: Axis, v: Any, factor: float) -> str:
    v = _vector_value(axis, v)
    if _num(v) is not None:
        return f"{float(v) * factor:.3g}"
    return _fmt(v, axis.key)


def draw_2d(spec: SweepSpec, rows: Sequence[Mapping[str, Any]], out_dir: Path) -> Path:
    """Heat maps over the first two axes, one row per combination of the other axes; the
    tolerance boundary along cell edges."""
    ax_x, ax_y = spec.axes[0], spec.axes[1]
    extra = list(spec.axes[2:])
    metrics = (_metrics(spec, rows) or ["wall_time"])[:MAX_HEATMAPS]
    tol = _tolerances(rows)
    combos = list(itertools.product(*(_values(rows, a.key) for a in extra)))[:MAX_FACETS]
    grid = spec.mode == "grid"
    nrow, ncol = len(combos), len(metrics)
    fig, axs = plt.subplots(nrow, ncol, figsize=(5.0 * ncol, 4.0 * nrow + 0.6), squeeze=False)
    xvals_all = [_vector_value(ax_x, _hashable(r[ax_x.key])) for r in rows]
    yvals_all = [_vector_value(ax_y, _hashable(r[ax_y.key])) for r in rows]
    xlabel, xfac = _label(ax_x, xvals_all)
    ylabel, yfac = _label(ax_y, yvals_all)
    for ri, combo in enumerate(combos):
        sub = [r for r in rows
               if all(_hashable(r[a.key]) == v for a, v in zip(extra, combo, strict=True))]
        tag = ", ".join(f"{quantity(a.key).name} = {_fmt(_vector_value(a, v), a.key)}"
                        for a, v in zip(extra, combo, strict=True))
        for ci, name in enumerate(metrics):
            ax = axs[ri][ci]
            human, unit, factor = _metric_label(name, rows, tol.get(name))
            vals = np.array([np.nan if r["status"] == "failed" or _num(r.get(name)) is None
                             else float(r[name]) for r in sub])
            norm = _norm(np.array([(_num(r.get(name)) or np.nan) * factor for r in rows],
                                  dtype=float))
            if grid:
                xs, ys = _values(sub, ax_x.key), _values(sub, ax_y.key)
                z = np.full((len(ys), len(xs)), np.nan)
                failed = []
                col = {v: i for i, v in enumerate(xs)}
                line = {v: j for j, v in enumerate(ys)}
                for r, v in zip(sub, vals, strict=True):
                    i, j = col[_hashable(r[ax_x.key])], line[_hashable(r[ax_y.key])]
                    z[j, i] = v
                    if r["status"] == "failed":
                        failed.append((i, j))
                im = ax.imshow(z * factor, origin="lower", aspect="auto", norm=norm,
                               cmap="viridis", interpolation="nearest")
                step_x = max(1, len(xs) // 6)
                step_y = max(1, len(ys) // 6)
                ax.set_xticks(range(0, len(xs), step_x),
                              [_tick_text(ax_x, v, xfac) for v in xs[::step_x]])
                ax.set_yticks(range(0, len(ys), step_y),
                              [_tick_text(ax_y, v, yfac) for v in ys[::step_y]])
                if name in tol:
                    edges = boundary_edges(z, tol[name])
                    if edges:  # one collection, not one line per edge
                        ax.add_collection(LineCollection(edges, colors=BOUNDARY_COLOUR,
                                                         linewidths=2.2,
                                                         capstyle="projecting"),
                                          autolim=False)
                if z.size <= MAX_ANNOTATED:
                    for (j, i), v in np.ndenumerate(z):
                        if np.isfinite(v):
                            bound = tol[name] * factor if name in tol else None
                            ax.text(i, j, _cell_text(v * factor, bound), ha="center", va="center",
                                    fontsize=6, color="w" if norm(v * factor) < 0.6 else "k")
                if failed:
                    fi, fj = zip(*failed, strict=True)
                    ax.plot(fi, fj, "x", color="#d62728", ms=7, mew=2)
                ax.set_xlim(-0.5, len(xs) - 0.5)
                ax.set_ylim(-0.5, len(ys) - 0.5)
            else:
                xv = [float(_vector_value(ax_x, _hashable(r[ax_x.key]))) * xfac for r in sub]
                yv = [float(_vector_value(ax_y, _hashable(r[ax_y.key]))) * yfac for r in sub]
                im = ax.scatter(xv, yv, c=vals * factor, norm=norm, cmap="viridis", s=18)
                bad = [(x, y) for x, y, r in zip(xv, yv, sub, strict=True)
                       if r["status"] == "failed"]
                if bad:
                    bx, by = zip(*bad, strict=True)
                    ax.plot(bx, by, "x", color="#d62728", ms=6, mew=1.5)
                if ax_x.log:
                    ax.set_xscale("log")
                if ax_y.log:
                    ax.set_yscale("log")
            cb = fig.colorbar(im, ax=ax, shrink=0.85)
            cb.set_label(f"{human} [{unit}]" if unit else human, fontsize=7)
            cb.ax.tick_params(labelsize=7)
            title = human + (f"\nmagenta: {_tol_text(name, tol[name])} boundary" if name in tol
                             else "")
            ax.set_title(title + (f"\n{tag}" if tag else ""), fontsize=8)
            ax.set_xlabel(xlabel, fontsize=8)
            ax.set_ylabel(ylabel, fontsize=8)
            ax.tick_params(labelsize=7)
    fig.suptitle(f"sweep {spec.name}: {len(rows)} runs; red × = {status_words('failed')} (no"
                 " value); magenta cell edges: tolerance boundary (cells inside are within it)",
                 fontsize=9)
    fig.tight_layout()
    return save_figure(fig, out_dir / "sweep_2d.png")


# --------------------------------------------------------------------------- lines


#: Line styles and markers of the combinations of the third and later axes.
_STYLES = ("-", "--", ":", "-.")
_MARKERS = ("o", "s", "^", "v", "D", "P")


def draw_lines(spec: SweepSpec, rows: Sequence[Mapping[str, Any]], out_dir: Path) -> Path:
    """Each metric against the first axis (a speed axis: against a_y/(mu g)), one line per
    combination of the other axes: colour by the second axis, line style by the rest; the
    legend says once which colour and which style is which."""
    ax_x, ax_c = spec.axes[0], spec.axes[1]
    extra = list(spec.axes[2:])
    metrics = _metrics(spec, rows) or ["wall_time"]
    tol = _tolerances(rows)
    use_ay = ax_x.key == SPEED_KEY and any((_num(r.get("ay_over_mu_g")) or 0) > 0
                                           for r in rows)
    xkey = "ay_over_mu_g" if use_ay else ax_x.key
    if any(_num(r.get(xkey)) is None for r in rows):
        return draw_2d(spec, rows, out_dir)  # a categorical first axis has no line
    xlabel, xfac = axis_label(xkey, [float(r[xkey]) for r in rows])
    cvals = _values(rows, ax_c.key)
    combos = list(itertools.product(*(_values(rows, a.key) for a in extra)))
    cmap = plt.get_cmap("viridis")
    ncol = 2 if len(metrics) > 1 else 1
    nrow = math.ceil(len(metrics) / ncol)
    fig, axs = plt.subplots(nrow, ncol, figsize=(6.4 * ncol, 4.2 * nrow + 0.8), squeeze=False)

    def colour_of(ci: int) -> Any:
        return cmap(ci / max(1, len(cvals) - 1) * 0.9)

    for k, name in enumerate(metrics):
        ax = axs[k // ncol][k % ncol]
        human, unit, factor = _metric_label(name, rows, tol.get(name))
        for ci, cv in enumerate(cvals):
            for si, combo in enumerate(combos):
                sub = sorted((r for r in rows if _hashable(r[ax_c.key]) == cv and all(
                    _hashable(r[a.key]) == v for a, v in zip(extra, combo, strict=True))),
                    key=lambda r: float(r[xkey]))
                ok = [(float(r[xkey]) * xfac, y * factor) for r in sub
                      if r["status"] != "failed" and (y := _num(r.get(name))) is not None]
                if ok:
                    xs, ys = zip(*ok, strict=True)
                    ax.plot(xs, ys, ls=_STYLES[si % len(_STYLES)],
                            marker=_MARKERS[si % len(_MARKERS)], ms=2.5, lw=1.0,
                            color=colour_of(ci))
                fails = [float(r[xkey]) * xfac for r in sub if r["status"] == "failed"]
                if fails:
                    ax.plot(fails, [0.02 + 0.02 * si] * len(fails), "x", color=colour_of(ci),
                            ms=5, mew=1.5, transform=ax.get_xaxis_transform(), clip_on=False)
        if name in tol:
            ax.axhline(tol[name] * factor, color="k", ls="--", lw=0.8)
        ax.set_yscale("log")
        if ax_x.log and not use_ay:
            ax.set_xscale("log")
        _plain_ticks(ax)
        ax.set_title(human + (f" (dashed: tolerance {_tol_text(name, tol[name])})"
                              if name in tol else ""), fontsize=9)
        ax.set_ylabel(f"[{unit}]" if unit else "", fontsize=8)
        ax.set_xlabel(xlabel, fontsize=8)
        ax.grid(alpha=0.3, which="both")
        ax.tick_params(labelsize=7)
    colour_handles = [Line2D([], [], color=colour_of(ci), lw=2.5,
                             label=_fmt(_vector_value(ax_c, cv), ax_c.key))
                      for ci, cv in enumerate(cvals)]
    style_handles = [Line2D([], [], color="k", ls=_STYLES[si % len(_STYLES)],
                            marker=_MARKERS[si % len(_MARKERS)], ms=3, lw=1.0,
                            label=", ".join(_fmt(_vector_value(a, v), a.key)
                                            for a, v in zip(extra, combo, strict=True)))
                     for si, combo in enumerate(combos)] if extra else []
    marks = [Line2D([], [], color="k", ls="--", lw=0.8, label="tolerance"),
             Line2D([], [], color="k", ls="", marker="x", label=status_words("failed")
                    + " (along the bottom)")]
    spare = [axs[k // ncol][k % ncol] for k in range(len(metrics), nrow * ncol)]
    for ax in spare:
        ax.set_visible(False)
    legends = [(colour_handles, f"colour: {quantity(ax_c.key).name}")]
    if style_handles:
        legends.append((style_handles, "line style: " + ", ".join(quantity(a.key).name
                                                                  for a in extra)))
    legends.append((marks, "marks"))
    if spare:  # the legends in the empty panel, one per grouping
        holder = spare[0]
        holder.set_visible(True)
        holder.axis("off")
        locs = ("upper left", "upper right", "lower center")
        for (handles, title), loc in zip(legends, locs, strict=False):
            holder.add_artist(holder.legend(handles=handles, title=title, loc=loc, fontsize=7,
                                            title_fontsize=7, frameon=False))
    else:
        for n_leg, (handles, title) in enumerate(legends):
            fig.legend(handles=handles, title=title, fontsize=7, title_fontsize=7,
                       loc="lower center", bbox_to_anchor=((n_leg + 0.5) / len(legends), 0.0),
                       ncol=min(4, len(handles)), frameon=False)
        fig.subplots_adjust(bottom=0.2)
    fig.suptitle(f"sweep {spec.name}: {len(rows)} runs, {_failed_count(rows)}", fontsize=10)
    fig.tight_layout(rect=(0, 0.12 if not spare else 0, 1, 1))
    return save_figure(fig, out_dir / "sweep_lines.png")


# --------------------------------------------------------------------------- start poses


def _final(r: Mapping[str, Any], prefix: str) -> float | None:
    v = _num(r.get(f"{prefix}_final_goal_distance"))
    return v if v is not None else _num(r.get(f"{prefix}_final_error"))


def _roa_maps(rows: Sequence[Mapping[str, Any]]) -> list[tuple[str, str, str, str | None]]:
    """The maps of a region of attraction: (title, outcome column, metric prefix, column
    compared with) — each plant's compared run (the same sampled loop for all), then each
    other run of a plant against its compared run (continuous vs sampled) as its own map."""
    maps: list[tuple[str, str, str, str | None]] = []
    for kind in ROSTER:
        col = outcome_column(kind, kind.compared)
        if any(r.get(col) for r in rows):
            maps.append((run_title(kind.compared.label), col, kind.compared.prefix, None))
    for kind in ROSTER:
        for run in kind.runs:
            col = outcome_column(kind, run)
            if run != kind.compared and any(r.get(col) for r in rows):
                maps.append((f"{kind.title}: continuous vs sampled loop", col, run.prefix,
                             outcome_column(kind, kind.compared)))
    return maps


def draw_roa(spec: SweepSpec, rows: Sequence[Mapping[str, Any]], out_dir: Path) -> Path:
    """Region of attraction: start position maps per start heading, one row per run compared
    like with like (every plant in the same sampled loop), and continuous vs sampled."""
    keys = [a.key for a in spec.axes]
    xk = "initial.x" if "initial.x" in keys else keys[0]
    yk = "initial.y" if "initial.y" in keys else next((k for k in keys if k != xk), None)
    fk = next((k for k in keys if k not in (xk, yk)), None)
    facets = _values(rows, fk)[:MAX_FACETS] if fk is not None else [None]
    maps = _roa_maps(rows)
    finals = np.array([v for r in rows for _, _, prefix, other in maps if other is None
                       if (v := _final(r, prefix)) is not None and v > 0])
    lo, hi = ((float(finals.min()), max(float(finals.max()), float(finals.min()) * 1.01))
              if finals.size else (0.0, 1.0))
    _, dfac = axis_label("physics_final_goal_distance", [hi])
    dunit = axis_label("physics_final_goal_distance", [hi])[0].rsplit("[", 1)[-1].rstrip("]")
    norm = LogNorm(lo * dfac, hi * dfac) if finals.size else Normalize(lo, hi)
    cmap = plt.get_cmap("viridis")
    fcols = min(ROA_COLUMNS, len(facets))
    frows = math.ceil(len(facets) / fcols)
    nrow, ncol = frows * len(maps), fcols
    fig, axs = plt.subplots(nrow, ncol, figsize=(3.4 * ncol, 2.9 * nrow + 1.8), squeeze=False)
    for k in range(len(facets), frows * fcols):
        for mi in range(len(maps)):
            axs[(k // fcols) * len(maps) + mi][k % fcols].set_visible(False)
    xs_all = _values(rows, xk)
    ms = max(8.0, min(100.0, 4000.0 / max(1, len(xs_all)) ** 2))
    xlabel, _ = axis_label(xk, [])
    ylabel, _ = axis_label(yk, []) if yk is not None else ("", 1.0)
    for fi, fv in enumerate(facets):
        sub = [r for r in rows if fk is None or r[fk] == fv]
        for mi, (title, col, prefix, other) in enumerate(maps):
            ax = axs[(fi // fcols) * len(maps) + mi][fi % fcols]
            hits = 0
            for r in sub:
                oc = r.get(col) or "not_run"
                yv = r[yk] if yk is not None else 0.0
                if other is not None:
                    key = (oc == "converged", (r.get(other) or "") == "converged")
                    hits += key[0] == key[1]
                    ax.scatter([r[xk]], [yv], color=[AGREEMENT_STYLE[key][0]], s=ms,
                               marker="s" if key[0] == key[1] else "D", linewidths=0)
                    continue
                hits += oc == "converged"
                fe = _final(r, prefix)
                if oc in ("converged", "not_converged") and fe is not None and fe > 0:
                    ax.scatter([r[xk]], [yv], color=[cmap(norm(fe * dfac))], s=ms,
                               linewidths=0, marker="s" if oc == "converged" else "o")
                else:
                    colour = OUTCOME_STYLE.get(oc, OUTCOME_STYLE["error"])[0]
                    ax.scatter([r[xk]], [yv], color=[colour], marker="X", s=ms * 0.8,
                               linewidths=0)
            head = f"{quantity(fk).name.split()[-1]} = {_fmt(fv, fk)}: " if fk is not None else ""
            what = "same outcome" if other is not None else "converged"
            ax.set_title(f"{title}\n{head}{hits}/{len(sub)} {what}", fontsize=7.5)
            ax.set_xlabel(xlabel, fontsize=7)
            ax.set_ylabel(ylabel, fontsize=7)
            ax.tick_params(labelsize=7)
            ax.set_aspect("equal", adjustable="datalim")
    handles = [Line2D([], [], marker="s", ls="", color=cmap(0.5),
                      label=f"converged: final distance to goal <"
                            f" {format_quantity(spec.converge_tol, 'm')}"),
               Line2D([], [], marker="o", ls="", color=cmap(0.9),
                      label=OUTCOME_WORDS["not_converged"])]
    handles += [Line2D([], [], marker="X", ls="", color=c, label=t)
                for k, (c, t) in OUTCOME_STYLE.items() if k not in ("not_converged", "not_run")]
    if any(other is not None for *_, other in maps):
        handles += [Line2D([], [], marker="s" if a == b else "D", ls="", color=c, label=t)
                    for (a, b), (c, t) in AGREEMENT_STYLE.items()]
    fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=7.5, frameon=False)
    height = fig.get_figheight()
    fig.subplots_adjust(top=1 - 1.0 / height, bottom=1.3 / height, left=0.06, right=0.88,
                        hspace=0.6, wspace=0.3)
    cax = fig.add_axes((0.91, 0.3, 0.015, 0.4))
    sm = plt.cm.ScalarMappable(norm=norm, cmap=cmap)
    cb = fig.colorbar(sm, cax=cax, label=f"final distance to goal [{dunit}] (runs that ended)")
    cb.ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    cb.ax.yaxis.set_minor_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    if lo <= spec.converge_tol <= hi:
        cb.ax.axhline(spec.converge_tol * dfac, color="w", lw=2)
    plants = " and ".join(title for title, _, _, other in maps if other is None)
    fig.suptitle(f"region of attraction, sweep {spec.name}: {len(rows)} start poses\n"
                 f"{plants} compared in the same sampled-data loop; the continuous-time ideal"
                 " loop against the sampled one on its own row", fontsize=9,
                 y=1 - 0.15 / height)
    return save_figure(fig, out_dir / "roa.png")


def _group_title(coords: dict[str, Any]) -> str:
    return ", ".join(f"{quantity(k).name.split()[-1]} {format_value(k, v)}"
                     for k, v in coords.items()) or "all runs"


def _scale(log: bool, ax: Any, which: str) -> None:
    if log:
        getattr(ax, f"set_{which}scale")("log")
        _plain_ticks(ax)
        getattr(ax, f"{which}axis").set_minor_formatter(FuncFormatter(lambda v, _: f"{v:g}"))


def draw_boundary(spec: SweepSpec, found: dict[str, Any], rows: Sequence[Mapping[str, Any]],
                  out_dir: Path, grid: Sequence[Mapping[str, Any]] = (),
                  name: str = "boundary.png") -> Path:
    """``boundary.png``: the boundary a search found, over the points it evaluated.

    One searched axis: one line per combination of the other axes, its evaluated points
    (inside filled, outside open) and each crossing's bracket (thick). Two or more: one
    panel per combination (the first two searched axes; a third as slices at its values),
    the boundary cells outlined and the coarse cells that hid a boundary hatched.
    ``grid``: the rows of a dense grid sweep over the same axes, drawn beneath as squares
    labelled by the same predicate (slices at the grid's values of a third axis): the
    boundary overlaid on the grid.
    """
    keys, logs = found["axes"], found["log"]
    predicate = spec.search.predicate if spec.search is not None else None
    groups = found["groups"]

    def group_of(r: Mapping[str, Any]) -> int | None:
        for g, grp in enumerate(groups):
            if all(r.get(k) == v for k, v in grp["coords"].items()):
                return g
        return None

    inside_col, outside_col = "#2ca02c", "#d62728"
    what = found["describe"]
    if len(keys) == 1:
        key = keys[0]
        fig, ax = plt.subplots(figsize=(8.0, 1.2 + 0.32 * len(groups)))
        for r in grid:
            g = group_of(r)
            x = _num(r.get(key))
            if g is None or x is None or predicate is None:
                continue
            ins = predicate.inside(r)
            ax.plot([x], [g + GRID_OFFSET], "s", ms=3, alpha=0.6,
                    color=inside_col if ins else outside_col, mfc=inside_col if ins else "none")
        for r in rows:
            g = group_of(r)
            x = _num(r.get(key))
            if g is None or x is None or predicate is None:
                continue
            ins = predicate.inside(r)
            ax.plot([x], [g], "o", ms=4, color=inside_col if ins else outside_col,
                    mfc=inside_col if ins else "none")
        for g, grp in enumerate(groups):
            for c in grp["cells"]:
                ax.plot(c[key], [g, g], "-", lw=5, color=BOUNDARY_COLOUR, alpha=0.7,
                        solid_capstyle="butt")
        ax.set_yticks(range(len(groups)), [_group_title(g["coords"]) for g in groups],
                      fontsize=7)
        ax.set_ylim(-0.7, len(groups) - 0.3)
        ax.set_xlabel(axis_label(key)[0], fontsize=8)
        _scale(logs[0], ax, "x")
        ax.tick_params(labelsize=7)
        ax.grid(True, axis="x", alpha=0.3)
        handles = [Line2D([], [], marker="o", ls="", color=inside_col, label=f"inside: {what}"),
                   Line2D([], [], marker="o", ls="", color=outside_col, mfc="none",
                          label="outside (or failed)"),
                   Line2D([], [], lw=5, color=BOUNDARY_COLOUR, alpha=0.7,
                          label=f"boundary bracket (resolution {found['resolution'][key]:g})")]
        if grid:
            handles.append(Line2D([], [], marker="s", ls="", color="grey", alpha=0.6,
                                  label="the grid's runs (squares, above each line)"))
        ax.tick_params(which="minor", labelsize=6)
        fig.legend(handles=handles, fontsize=7, loc="lower center", ncol=3, frameon=False)
        height = fig.get_figheight()
        fig.subplots_adjust(left=0.3, right=0.97, top=1 - 0.75 / height,
                            bottom=1.1 / height)
    else:
        kx, ky = keys[0], keys[1]
        kz = keys[2] if len(keys) > 2 else None
        # One panel per combination; with a third searched axis, per value of it too (a
        # slice: the points at that value and the cells that span it).
        facets: list[tuple[int, float | None]] = []
        for g in range(len(groups)):
            zs = sorted({z for r in (grid or rows) if group_of(r) == g
                         and (z := _num(r.get(kz))) is not None}) if kz else [None]
            facets += [(g, z) for z in zs]
        shown = facets[:MAX_BOUNDARY_FACETS]
        cols = min(len(shown), ROA_COLUMNS)
        nrows = math.ceil(len(shown) / cols)
        fig, axs = plt.subplots(nrows, cols, figsize=(3.6 * cols, 3.4 * nrows + 0.8),
                                squeeze=False)
        for n, (g, z) in enumerate(shown):
            grp = groups[g]
            ax = axs[n // cols][n % cols]
            # the grid's runs (faint squares), then the search's own (dots)
            for source, marker, ms, alpha in ((grid, "s", 6, 0.45), (rows, "o", 3.5, None)):
                for r in source:
                    if group_of(r) != g or predicate is None or (kz and r.get(kz) != z):
                        continue
                    x, y = _num(r.get(kx)), _num(r.get(ky))
                    if x is None or y is None:
                        continue
                    ins = predicate.inside(r)
                    ax.plot([x], [y], marker, ms=ms, alpha=alpha,
                            color=inside_col if ins else outside_col,
                            mfc=inside_col if ins else "none")
            for cells, ec, hatch, lw in ((grp["cells"], BOUNDARY_COLOUR, None, 1.2),
                                         (grp["hidden"], "k", "//", 0.8)):
                for c in cells:
                    if kz and z is not None and not c[kz][0] <= z <= c[kz][1]:
                        continue
                    (x0, x1), (y0, y1) = c[kx], c[ky]
                    ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False,
                                               ec=ec, hatch=hatch, lw=lw))
            title = _group_title(grp["coords"]) if grp["coords"] or not kz else ""
            if kz and z is not None:
                title = ", ".join(t for t in (title, f"{quantity(kz).name.split()[-1]}"
                                              f" {format_value(kz, z)}") if t)
            ax.set_title(title, fontsize=7.5)
            for set_lim, k in ((ax.set_xlim, kx), (ax.set_ylim, ky)):
                lo, hi = found["coarse"][k][0], found["coarse"][k][-1]
                pad = (hi - lo) * 0.04
                set_lim(lo - pad, hi + pad)
            ax.set_xlabel(axis_label(kx)[0], fontsize=7)
            ax.set_ylabel(axis_label(ky)[0], fontsize=7)
            _scale(logs[0], ax, "x")
            _scale(logs[1], ax, "y")
            ax.tick_params(labelsize=7)
        for g in range(len(shown), nrows * cols):
            axs[g // cols][g % cols].set_visible(False)
        handles = [Line2D([], [], marker="o", ls="", color=inside_col, label=f"inside: {what}"),
                   Line2D([], [], marker="o", ls="", color=outside_col, mfc="none",
                          label="outside (or failed)"),
                   Line2D([], [], marker="s", ls="", mfc="none", color=BOUNDARY_COLOUR,
                          label="boundary cell"),
                   Line2D([], [], marker="s", ls="", mfc="none", color="k",
                          label="coarse cell that hid a boundary")]
        if grid:
            handles.append(Line2D([], [], marker="s", ls="", color="grey", alpha=0.45,
                                  label="the grid's runs"))
        fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=7,
                   frameon=False)
        fig.subplots_adjust(bottom=0.8 / fig.get_figheight() + 0.05,
                            top=1 - 0.7 / fig.get_figheight(), hspace=0.5, wspace=0.35)
    res = ", ".join(f"{k} {v:g}{' (ratio)' if lg else ''}"
                    for (k, v), lg in zip(found["resolution"].items(), logs, strict=True))
    fig.suptitle(f"boundary of {what}, sweep {spec.name}\n{found['runs']} runs in"
                 f" {found['rounds']} rounds; resolution {res}", fontsize=8.5)
    return save_figure(fig, out_dir / name)


def draw_all(spec: SweepSpec, rows: Sequence[Mapping[str, Any]], out_dir: Path,
             found: dict[str, Any] | None = None) -> list[Path]:
    """Every picture that fits the sweep's axes; the paths written.

    A boundary sweep (``found``: its boundary) draws ``boundary.png``, and the one-axis
    picture when it has one axis (its points are no grid, so no heat map or map).
    """
    if not rows:
        return []
    out_dir.mkdir(parents=True, exist_ok=True)
    if found is not None:
        files = [draw_boundary(spec, found, rows, out_dir)]
        if len(spec.axes) == 1:
            files.append(draw_1d(spec, rows, out_dir))
        return files
    if spec.start_pose:
        return [draw_roa(spec, rows, out_dir)]
    if len(spec.axes) == 1:
        return [draw_1d(spec, rows, out_dir)]
    if spec.plot == "lines":  # a categorical first axis has no lines: the map once
        return list(dict.fromkeys([draw_2d(spec, rows, out_dir),
                                   draw_lines(spec, rows, out_dir)]))
    return [draw_2d(spec, rows, out_dir)]
