"""The paper's figure panels (Figs. 2-3), with several runs overlaid, written as PNG."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # headless: never open a window

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from carsim.atomic import atomic_path  # noqa: E402
from carsim.roster import ROSTER  # noqa: E402
from carsim.trajectory import Trajectory  # noqa: E402

#: Line style per run label, so that every figure reads the same way (from the roster).
STYLES: dict[str, dict[str, Any]] = {r.label: r.style for r in ROSTER.runs()}
REFERENCE_STYLE: dict[str, Any] = {"color": "k", "lw": 1.0, "ls": ":", "label": "reference"}
#: A signal has settled once within this fraction of its largest excursion from its end
#: value (2 %: the usual settling band of control engineering).
SETTLED_FRACTION = 0.02


def _style(traj: Trajectory) -> dict[str, Any]:
    """The roster's style of the run (read at call time: plants registered later count)."""
    try:
        return dict(ROSTER.run(traj.label).style)
    except KeyError:
        return {"lw": 1.2, "label": traj.label}


def _plant_title(traj: Trajectory) -> str:
    """Human name of the plant that logged ``traj`` (its label if not in the roster)."""
    try:
        return ROSTER.plant_of(traj.label).title
    except KeyError:
        return traj.label


def save_figure(fig: Figure, path: str | os.PathLike[str], dpi: int = 150) -> Path:
    """Save ``fig`` to ``path`` atomically (temporary file, then rename) and close it."""
    path = Path(path)
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=dpi)
    finally:
        plt.close(fig)
    return path


#: Style of the line and marker at a failure.
FAILURE_STYLE: dict[str, Any] = {"color": "#e31a1c", "lw": 1.2, "ls": "--"}


def mark_failure(fig: Figure, t: float, label: str, xy: tuple[float, float] | None) -> None:
    """Mark a failed run on a figure: a vertical line at ``t`` on every time axis, a cross
    at ``xy`` on the path axis (one whose x label is ``x [m]``), and a note in the title.

    Parameters
    ----------
    fig : Figure
        The figure of :func:`paper_panels` or :func:`difference_panels`.
    t : float
        Time of the failure [s].
    label : str
        Which run failed.
    xy : (float, float), optional
        Where the failed car was [m].
    """
    for ax in fig.axes:
        if ax.get_xlabel() == "t [s]":
            ax.axvline(t, **FAILURE_STYLE)
        elif ax.get_xlabel() == "x [m]" and xy is not None:
            ax.plot(*xy, marker="X", ms=10, color=FAILURE_STYLE["color"], ls="none",
                    label=f"{label} failed")
    title = fig.get_suptitle()
    fig.suptitle(f"{title}\nRUN FAILED: {label} at t = {t:.6g} s (dashed line)",
                 color=FAILURE_STYLE["color"])


def _active_window(t: np.ndarray, *signals: np.ndarray) -> tuple[float, float]:
    """The time span [s] over which ``signals`` move: until each has settled.

    A signal has settled once it stays within :data:`SETTLED_FRACTION` of its largest
    excursion from its final value. Padded by 5 % of the run; the whole run if nothing
    moves.
    """
    end = float(t[0])
    for sig in signals:
        dev = np.abs(sig - sig[-1])
        peak = float(dev.max()) if len(dev) else 0.0
        if peak > 0.0:
            end = max(end, float(t[np.flatnonzero(dev > SETTLED_FRACTION * peak)[-1]]))
    if end <= float(t[0]):
        return float(t[0]), float(t[-1])
    return float(t[0]), min(float(t[-1]), end + 0.05 * float(t[-1] - t[0]))


#: Style of the steering limit ±M.
LIMIT_STYLE: dict[str, Any] = {"color": "#7f7f7f", "lw": 1.0, "ls": "--"}


def steering_limit(ax: Any, M: float) -> None:
    """Draw the steering limit ±``M`` [rad] on a steering-angle axis in degrees, labelled."""
    for sign in (1.0, -1.0):
        ax.axhline(sign * np.degrees(M), **LIMIT_STYLE)
    deg = float(np.degrees(M))
    for sign, va in ((1.0, "top"), (-1.0, "bottom")):  # just inside the band, on the right
        ax.text(0.995, sign * deg, f"{'+' if sign > 0 else '−'}M = {sign * deg:.3g}°"
                .replace("-", "−"), transform=ax.get_yaxis_transform(), ha="right", va=va,
                fontsize=7, color=LIMIT_STYLE["color"])
    ax.set_ylim(-1.12 * np.degrees(M), 1.12 * np.degrees(M))


def paper_panels(runs: Sequence[Trajectory], title: str, *,
                 goal: tuple[float, float] | None = None,
                 waypoints: np.ndarray | None = None) -> Figure:
    """Figure with the panels of the paper's Figs. 2-3 for one or more runs.

    Panels: x with x_d, y with y_d, the tracking errors x - x_d and y - y_d (one per axis),
    the x-y path (equal scales, fitted to the data, with the start, the goal and the
    waypoints marked), the steering angle psi with its limit ±M (of the first run), the
    drive speed u1 and the steering rate u2. The reference is taken from the first run.

    Parameters
    ----------
    runs : sequence of Trajectory
        Runs to overlay (one style per run label, see :data:`STYLES`).
    title : str
        Figure title.
    goal : (float, float), optional
        Parking goal [m], marked on the path.
    waypoints : ndarray, shape (K, 2), optional
        Waypoints [m], marked on the path.
    """
    if not runs:
        raise ValueError("paper_panels needs at least one run")
    ref = runs[0]
    fig = plt.figure(figsize=(11, 14), layout="constrained")
    fig.suptitle(title)
    grid = fig.add_gridspec(5, 2)
    ax_x, ax_y = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[1, 0])
    ax_ex, ax_ey = fig.add_subplot(grid[2, 0]), fig.add_subplot(grid[3, 0])
    ax_path = fig.add_subplot(grid[0:3, 1])
    ax_psi = fig.add_subplot(grid[3, 1])
    ax_u1, ax_u2 = fig.add_subplot(grid[4, 0]), fig.add_subplot(grid[4, 1])

    ax_x.plot(ref.t, ref.reference[:, 0, 0], **REFERENCE_STYLE)
    ax_y.plot(ref.t, ref.reference[:, 0, 1], **REFERENCE_STYLE)
    ax_path.plot(ref.reference[:, 0, 0], ref.reference[:, 0, 1], **REFERENCE_STYLE)
    for run in runs:
        st = _style(run)
        ax_x.plot(run.t, run.x, **st)
        ax_y.plot(run.t, run.y, **st)
        ax_ex.plot(run.t, run.error[:, 0], **st)
        ax_ey.plot(run.t, run.error[:, 1], **st)
        ax_path.plot(run.x, run.y, **st)
        ax_u1.plot(run.t, run.u1, **st)
        ax_u2.plot(run.t, run.u2, **st)
        ax_psi.plot(run.t, np.degrees(run.psi), **st)
    steering_limit(ax_psi, ref.M)
    ax_path.plot(ref.x[0], ref.y[0], "o", color="k", ms=6, label="start")
    if goal is not None:
        ax_path.plot(*goal, marker="*", color="#ff7f0e", mec="k", ms=13, ls="none",
                     label="goal")
    if waypoints is not None and len(waypoints):
        wp = np.asarray(waypoints, dtype=float)
        ax_path.plot(wp[:, 0], wp[:, 1], "s", mfc="none", mec="#7f7f7f", ms=7, mew=1.4,
                     label="waypoints")
    ax_path.set_aspect("equal", adjustable="box")  # true shape, axes fitted to the data

    ax_x.set(xlabel="t [s]", ylabel="x [m]", title="x and $x_d$")
    ax_y.set(xlabel="t [s]", ylabel="y [m]", title="y and $y_d$")
    ax_ex.set(xlabel="t [s]", ylabel="$x - x_d$ [m]", title="tracking error in x")
    ax_ey.set(xlabel="t [s]", ylabel="$y - y_d$ [m]", title="tracking error in y")
    ax_path.set(xlabel="x [m]", ylabel="y [m]", title="path in the plane")
    ax_u1.set(xlabel="t [s]", ylabel="$u_1$ [m/s]", title="drive speed $u_1$")
    ax_u2.set(xlabel="t [s]", ylabel="$u_2$ [rad/s]", title="steering rate $u_2$")
    ax_psi.set(xlabel="t [s]", ylabel="steering angle $\\psi$ [deg]",
               title=f"steering angle $\\psi$ (dashed: its limit ±M = ±{np.degrees(ref.M):.3g}°)")
    for ax in (ax_ex, ax_ey):
        ax.axhline(0.0, color="0.6", lw=0.6)
    for ax in (ax_x, ax_y, ax_ex, ax_ey, ax_u1, ax_u2, ax_psi):
        ax.set_xlim(float(ref.t[0]), float(ref.t[-1]))
    for ax in fig.axes:
        ax.grid(True, alpha=0.3)
    handles, labels = ax_path.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=min(len(labels), 4),
               fontsize=9)
    return fig


def difference_panels(physics: Trajectory, kinematic: Trajectory, title: str) -> Figure:
    """Physics minus kinematic (same sampled-data loop), one quantity per axis.

    Panels: difference of the tracking-error magnitudes [mm]; distance between the two
    cars [mm]; lateral slip speed of the rear axle [mm/s]; drive speed commanded minus
    achieved [mm/s]; the steering angle of both cars [deg] and the steering commanded
    minus achieved [mrad], these two over the span where the steering moves.
    """
    if physics.t.shape != kinematic.t.shape or not np.array_equal(physics.t, kinematic.t):
        raise ValueError("difference_panels needs two runs on the same time grid")
    t = physics.t
    name = _plant_title(physics)
    fig, axes = plt.subplots(3, 2, figsize=(11, 9.5), layout="constrained")
    fig.suptitle(title)
    (ax_de, ax_dp), (ax_slip, ax_dv), (ax_psi, ax_dpsi) = axes
    de = physics.error_norm - kinematic.error_norm
    ax_de.plot(t, 1000.0 * de, color="#d62728")
    ax_de.set(xlabel="t [s]", ylabel="$|e_{phys}| - |e_{kin}|$ [mm]",
              title="difference of the tracking-error magnitudes")
    dist = np.hypot(physics.x - kinematic.x, physics.y - kinematic.y)
    ax_dp.plot(t, 1000.0 * dist, color="#9467bd")
    ax_dp.set(xlabel="t [s]", ylabel="distance [mm]", title="distance between the two cars")
    if "lateral_slip" in physics.signals:
        ax_slip.plot(t, 1000.0 * physics.signals["lateral_slip"], color="#8c564b")
    ax_slip.set(xlabel="t [s]", ylabel="lateral slip speed [mm/s]",
                title=f"rear-axle lateral slip ({name})")
    if "speed" in physics.signals:
        ax_dv.plot(t, 1000.0 * (physics.u1 - physics.signals["speed"]), color="#17becf")
    ax_dv.set(xlabel="t [s]", ylabel="$u_1$ - achieved speed [mm/s]",
              title=f"drive speed: commanded minus achieved ({name})")
    lo, hi = _active_window(t, physics.psi, kinematic.psi)
    ax_psi.plot(t, np.degrees(kinematic.psi), **_style(kinematic))
    ax_psi.plot(t, np.degrees(physics.psi), **_style(physics))
    steering_limit(ax_psi, physics.M)
    ax_psi.set(xlabel="t [s]", ylabel="steering angle $\\psi$ [deg]",
               title=f"steering angle, t = {lo:.3g} to {hi:.3g} s (where it moves);"
                     " dashed: limit ±M")
    ax_psi.legend(fontsize=8)
    ax_dpsi.plot(t, 1000.0 * (physics.psi_command - physics.psi), color="#ff7f0e")
    ax_dpsi.set(xlabel="t [s]", ylabel="$\\psi_{cmd} - \\psi$ [mrad]",
                title=f"steering: commanded minus achieved ({name})")
    for ax in (ax_psi, ax_dpsi):
        ax.set_xlim(lo, hi)
    for ax in (ax_de, ax_dp, ax_slip, ax_dv):
        ax.set_xlim(float(t[0]), float(t[-1]))
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    return fig
