"""``carsim compare A B [C ...]``: report folders side by side.

Each folder must be a report of ``carsim run`` (carsim's marker, :func:`carsim.outputs.
is_report_folder`, and its ``metrics.json``). The comparison is one picture,
``compare.png`` (the paths of every sampled run of every report over the reference, and
their tracking errors over time), a table of every metric with its differences from the
first report (printed, and written as ``compare.md`` and ``compare.json``), and the
scenario keys in which the reports differ.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from carsim.console import format_table
from carsim.errors import ConfigurationError
from carsim.outputs import MARKER_NAME, RENDERS_DIRNAME, claim, is_report_folder
from carsim.roster import ROSTER

#: Folder under ``renders/`` of the default ``--out``.
COMPARE_DIRNAME = "compare"
#: The logs that are not drawn: continuous-time ideal runs, within micrometres of the
#: sampled kinematic run they would hide.
SKIPPED_CSVS = frozenset(r.csv_name for r in ROSTER.runs() if not r.sampled)
#: Smallest tracking error drawn on the log axis [m] (an exact start would be log 0).
ERROR_FLOOR = 1e-6
#: Line style of each logged run in the picture, by CSV stem: the roster's (the colour is
#: the report's).
RUN_STYLES = {Path(r.csv_name).stem: r.style.get("ls", "-") for r in ROSTER.runs()}
#: Largest ratio of the paths' extents [-] drawn to scale; a longer, thinner picture (a
#: lane change 30 m long and 3 m wide) is stretched across so that the paths stay apart.
MAX_EQUAL_ASPECT = 4.0
#: Line widths [pt]: each report's lines thinner than the one before, so that identical runs
#: (the same ideal run in two reports) show both colours.
FIRST_LINE_WIDTH = 2.4
LINE_WIDTH_STEP = 0.5
MIN_LINE_WIDTH = 0.8
#: Most reports one comparison takes (one colour each in the picture).
MAX_REPORTS = 10


@dataclass(frozen=True)
class Report:
    """One report folder as read for a comparison.

    Attributes
    ----------
    label : str
        Its name in the table and the legend (the folder's name, made unique).
    path : Path
    doc : dict
        Its ``metrics.json``.
    runs : dict of str to dict of ndarray
        The CSV columns of each drawn run (``t``, ``x``, ``y``, ``x_ref``, ``y_ref``,
        ``e_norm``, ...), by run label.
    """

    label: str
    path: Path
    doc: dict[str, Any]
    runs: dict[str, dict[str, np.ndarray]] = field(repr=False)

    @property
    def metrics(self) -> dict[str, dict[str, Any]]:
        """``metrics.json``'s metrics: ``{name: {"value", "unit", "description"}}``."""
        return self.doc.get("metrics") or {}


def _refuse(path: Path, why: str) -> ConfigurationError:
    return ConfigurationError(f"{path}: {why}; carsim compare takes report folders written by"
                              " carsim run (e.g. renders/lane_change)")


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise _refuse(path.parent, f"{path.name} is empty")
    names, body = rows[0], rows[1:]
    data = np.array(body, dtype=float).reshape(len(body), len(names))
    return {name: data[:, i] for i, name in enumerate(names)}


def read_report(path: Path, label: str | None = None) -> Report:
    """Read the report folder ``path``; refuse anything that is not one, in one line."""
    path = Path(path)
    if not path.exists():
        raise _refuse(path, "does not exist")
    if not is_report_folder(path):
        raise _refuse(path, f"is not a carsim report (no {MARKER_NAME} marker written by"
                            " carsim)")
    try:
        doc = json.loads((path / "metrics.json").read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise _refuse(path, "has no metrics.json (a sweep or comparison folder?)") from None
    except (OSError, ValueError) as exc:
        raise _refuse(path, f"metrics.json cannot be read ({exc})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("metrics"), dict):
        raise _refuse(path, "metrics.json has no metrics table")
    runs: dict[str, dict[str, np.ndarray]] = {}
    for name in doc.get("csv_columns") or {}:
        run = Path(name).stem
        if name in SKIPPED_CSVS or not (path / name).is_file():
            continue
        try:
            runs[run] = _read_csv(path / name)
        except (OSError, ValueError) as exc:
            raise _refuse(path, f"{name} cannot be read ({exc})") from None
    return Report(label or path.name, path, doc, runs)


def read_reports(paths: Sequence[Path]) -> list[Report]:
    """The reports, labelled by folder name (with the parent's where two names clash)."""
    if len(paths) < 2:
        raise ConfigurationError("carsim compare needs at least two report folders")
    if len(paths) > MAX_REPORTS:
        raise ConfigurationError(f"carsim compare takes at most {MAX_REPORTS} reports, got"
                                 f" {len(paths)}")
    resolved = [Path(p).resolve() for p in paths]
    for i, p in enumerate(resolved):
        if p in resolved[:i]:
            raise ConfigurationError(f"{paths[i]} is given twice; compare different reports")
    names = [p.name for p in resolved]
    labels = [f"{p.parent.name}/{p.name}" if names.count(p.name) > 1 else p.name
              for p in resolved]
    return [read_report(Path(p), lbl) for p, lbl in zip(paths, labels, strict=True)]


# ------------------------------------------------------------------------ the table


def _value(report: Report, name: str) -> float | None:
    m = report.metrics.get(name)
    v = m.get("value") if isinstance(m, dict) else None
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else None


def metric_names(reports: Sequence[Report]) -> list[str]:
    """Every metric of any report, in the order they first appear."""
    out: list[str] = []
    for r in reports:
        out += [n for n in r.metrics if n not in out]
    return out


def comparison(reports: Sequence[Report]) -> dict[str, Any]:
    """The content of ``compare.json``: the reports, the metrics and their differences
    from the first report, and the scenario keys that differ."""
    first = reports[0]
    metrics: dict[str, Any] = {}
    for name in metric_names(reports):
        unit = next((r.metrics[name].get("unit") for r in reports if name in r.metrics), "")
        values = {r.label: _value(r, name) for r in reports}
        base = values[first.label]
        diffs = {r.label: (values[r.label] - base  # type: ignore[operator]
                           if values[r.label] is not None and base is not None else None)
                 for r in reports[1:]}
        metrics[name] = {"unit": unit, "values": values, "differences": diffs}
    return {
        "reports": [{"label": r.label, "path": str(r.path),
                     "scenario": (r.doc.get("scenario") or {}).get("name"),
                     "status": r.doc.get("status"), "overrides": r.doc.get("overrides") or {},
                     "runs": list(r.runs)} for r in reports],
        "baseline": first.label,
        "scenario_differences": scenario_differences(reports),
        "metrics": metrics,
    }


def _flatten(doc: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(doc, dict):
        out: dict[str, Any] = {}
        for k, v in doc.items():
            out.update(_flatten(v, f"{prefix}{k}."))
        return out
    return {prefix[:-1]: doc}


def scenario_differences(reports: Sequence[Report]) -> dict[str, dict[str, Any]]:
    """The scenario keys (dotted, as in metrics.json's ``scenario``) whose values differ
    between the reports: ``{key: {label: value}}``."""
    flat = [_flatten(r.doc.get("scenario") or {}) for r in reports]
    keys: list[str] = []
    for f in flat:
        keys += [k for k in f if k not in keys]
    return {k: {r.label: f.get(k) for r, f in zip(reports, flat, strict=True)}
            for k in keys if len({json.dumps(f.get(k), sort_keys=True) for f in flat}) > 1}


def _fmt(v: float | None, signed: bool = False) -> str:
    if v is None:
        return "-"
    if not math.isfinite(v):
        return str(v)
    return f"{v:+.4g}" if signed else f"{v:.4g}"


def table_rows(doc: dict[str, Any]) -> list[tuple[str, ...]]:
    """Header and one row per metric: values of every report, then the differences."""
    labels = [r["label"] for r in doc["reports"]]
    base = doc["baseline"]
    head = ("metric", "unit", *labels, *(f"{lbl} - {base}" for lbl in labels[1:]))
    rows: list[tuple[str, ...]] = [head]
    for name, m in doc["metrics"].items():
        rows.append((name, str(m["unit"] or ""), *(_fmt(m["values"][lbl]) for lbl in labels),
                     *(_fmt(m["differences"][lbl], signed=True) for lbl in labels[1:])))
    return rows


def markdown(doc: dict[str, Any], picture: str | None) -> str:
    """``compare.md``: the reports, what differs in their scenarios, the table, the picture."""
    lines = ["# Comparison of carsim reports", ""]
    for r in doc["reports"]:
        extra = f", --set {r['overrides']}" if r["overrides"] else ""
        lines.append(f"- **{r['label']}**: `{r['path']}` (scenario {r['scenario']!r},"
                     f" {r['status']}, runs {', '.join(r['runs'])}{extra})")
    lines.append("")
    diffs = doc["scenario_differences"]
    if diffs:
        lines += ["Scenario keys that differ:", ""]
        for key, values in diffs.items():
            shown = "; ".join(f"{lbl}: {v!r}" for lbl, v in values.items())
            lines.append(f"- `{key}`: {shown}")
    else:
        lines.append("The scenarios are the same.")
    lines.append("")
    rows = table_rows(doc)
    lines.append("| " + " | ".join(rows[0]) + " |")
    lines.append("|" + "---|" * len(rows[0]))
    lines += ["| " + " | ".join(row) + " |" for row in rows[1:]]
    if picture is not None:
        lines += ["", f"![paths and tracking errors]({picture})"]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------ the picture


def draw(reports: Sequence[Report], path: Path) -> Path:
    """``compare.png``: the paths over the reference(s), and the tracking errors [m]."""
    from carsim.plots import plt, save_figure

    fig, (ax_path, ax_err) = plt.subplots(1, 2, figsize=(13, 5.2))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    drawn_refs: list[np.ndarray] = []
    for i, r in enumerate(reports):
        colour = colours[i % len(colours)]
        lw = max(MIN_LINE_WIDTH, FIRST_LINE_WIDTH - LINE_WIDTH_STEP * i)
        for run, cols in r.runs.items():
            style = RUN_STYLES.get(run, "-.")
            ref = np.column_stack([cols["x_ref"], cols["y_ref"]]) if "x_ref" in cols else None
            if ref is not None and not any(d.shape == ref.shape and np.allclose(d, ref)
                                           for d in drawn_refs):
                ax_path.plot(ref[:, 0], ref[:, 1], color="0.6", lw=3.0, alpha=0.5, zorder=0,
                             label="reference" if not drawn_refs else None)
                drawn_refs.append(ref)
            ax_path.plot(cols["x"], cols["y"], style, color=colour, lw=lw,
                         label=f"{r.label}: {run}")
            err = cols["e_norm"] if "e_norm" in cols else np.hypot(cols["e_x"], cols["e_y"])
            ax_err.semilogy(cols["t"], np.maximum(err, ERROR_FLOOR), style, color=colour,
                            lw=lw, label=f"{r.label}: {run}")
    ax_path.set(xlabel="x [m]", ylabel="y [m]", title="rear-axle paths")
    span = np.ptp(np.concatenate([ax_path.get_xlim(), ax_path.get_ylim()]).reshape(2, 2),
                  axis=1)
    if span.max() <= MAX_EQUAL_ASPECT * span.min():  # a long straight path gets stretched
        ax_path.set_aspect("equal", adjustable="datalim")
    ax_path.grid(alpha=0.3)
    ax_path.legend(fontsize=8, loc="best")
    ax_err.set(xlabel="t [s]", ylabel="tracking error |p - p_ref| [m]",
               title="tracking error (true position)")
    ax_err.grid(alpha=0.3, which="both")
    ax_err.legend(fontsize=8, loc="best")
    fig.suptitle("carsim compare: " + " vs ".join(r.label for r in reports))
    fig.tight_layout()
    return save_figure(fig, path)


# ------------------------------------------------------------------------ the command


def default_out() -> Path:
    """``renders/compare`` under the working directory."""
    return Path.cwd() / RENDERS_DIRNAME / COMPARE_DIRNAME


def compare(paths: Sequence[Path], out: Path | None = None, *, force: bool = False,
            picture: bool = True) -> tuple[dict[str, Any], Path]:
    """Compare the report folders ``paths``; write compare.png/.md/.json into ``out``.

    Returns
    -------
    (dict, Path)
        The comparison (``compare.json``'s content) and the folder written.

    Raises
    ------
    ConfigurationError
        A folder that is not a carsim report, fewer than two, or a refused ``out``.
    """
    reports = read_reports(paths)
    doc = comparison(reports)
    dest_path = out if out is not None else default_out()
    resolved = Path(dest_path).resolve()
    inside = [r.path for r in reports
              if resolved == r.path.resolve() or resolved in r.path.resolve().parents]
    if inside:
        raise ConfigurationError(f"--out {dest_path} is or holds the compared report"
                                 f" {inside[0]}; choose another folder")
    with claim(dest_path, COMPARE_DIRNAME, force=force) as dest:
        name = None
        if picture:
            draw(reports, dest.tmp / "compare.png")
            name = "compare.png"
        (dest.tmp / "compare.json").write_text(json.dumps(doc, indent=2) + "\n")
        (dest.tmp / "compare.md").write_text(markdown(doc, name))
        dest.commit()
    return doc, Path(dest_path)


def format_comparison(doc: dict[str, Any]) -> str:
    """The printed table, with the scenario keys that differ above it."""
    lines = []
    diffs = doc["scenario_differences"]
    if diffs:
        lines.append("scenario keys that differ: " + ", ".join(diffs))
    lines.append(format_table(table_rows(doc)))
    return "\n".join(lines)


__all__ = ["Report", "compare", "comparison", "default_out", "draw", "format_comparison",
           "markdown", "metric_names", "read_report", "read_reports", "scenario_differences",
           "table_rows"]
