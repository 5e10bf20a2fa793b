"""The paper's figure panels (Figs. 2-3), with several runs overlaid, written as PNG."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: never open a window

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from carsim.atomic import atomic_path  # noqa: E402
from carsim.trajectory import Trajectory  # noqa: E402

#: Line style per run label, so that every figure reads the same way.
STYLES: dict[str, dict[str, object]] = {
    # The runs agree to the millimetre: a wide pale line under a dashed one under a thin
    # one keeps all three visible where they overlap.
    "kinematic-continuous": {"color": "#1f77b4", "lw": 4.0, "alpha": 0.35,
                             "label": "ideal model (continuous)"},
    "kinematic-sampled": {"color": "#2ca02c", "lw": 1.6, "ls": "--",
                          "label": "ideal model (sampled, same loop as physics)"},
    "physics": {"color": "#d62728", "lw": 0.9, "label": "MuJoCo car"},
}
REFERENCE_STYLE: dict[str, object] = {"color": "k", "lw": 1.0, "ls": ":", "label": "reference"}


def _style(traj: Trajectory) -> dict[str, object]:
    return dict(STYLES.get(traj.label, {"lw": 1.2, "label": traj.label}))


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
FAILURE_STYLE: dict[str, object] = {"color": "#e31a1c", "lw": 1.2, "ls": "--"}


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


def paper_panels(runs: Sequence[Trajectory], title: str) -> Figure:
    """Figure with the panels of the paper's Figs. 2-3 for one or more runs.

    Panels: x with x_d, y with y_d, tracking errors, drive speed u1, steering rate u2 and
    steering angle psi, and the x-y path. The reference is taken from the first run.
    """
    if not runs:
        raise ValueError("paper_panels needs at least one run")
    ref = runs[0]
    fig, axes = plt.subplots(3, 2, figsize=(11, 10), layout="constrained")
    fig.suptitle(title)
    (ax_x, ax_y), (ax_e, ax_path), (ax_u1, ax_u2) = axes

    ax_x.plot(ref.t, ref.reference[:, 0, 0], **REFERENCE_STYLE)
    ax_y.plot(ref.t, ref.reference[:, 0, 1], **REFERENCE_STYLE)
    ax_path.plot(ref.reference[:, 0, 0], ref.reference[:, 0, 1], **REFERENCE_STYLE)
    for run in runs:
        st = _style(run)
        ax_x.plot(run.t, run.x, **st)
        ax_y.plot(run.t, run.y, **st)
        st_nolabel = {k: v for k, v in st.items() if k != "label"}
        thin = {**st_nolabel, "lw": min(float(st_nolabel.get("lw", 1.0)), 1.6)}
        ax_e.plot(run.t, run.error[:, 0], **{**thin, "ls": "-"})
        ax_e.plot(run.t, run.error[:, 1], **{**thin, "ls": ":"})
        ax_path.plot(run.x, run.y, **st)
        ax_u1.plot(run.t, run.u1, **st)
        ax_u2.plot(run.t, run.u2, **st)
    ax_path.plot(ref.x[0], ref.y[0], "o", color="k", ms=5, label="start")
    ax_path.set_aspect("equal", adjustable="datalim")

    ax_x.set(xlabel="t [s]", ylabel="x [m]", title="x and $x_d$")
    ax_y.set(xlabel="t [s]", ylabel="y [m]", title="y and $y_d$")
    ax_e.plot([], [], color="0.3", lw=1.2, label="$x - x_d$")
    ax_e.plot([], [], color="0.3", lw=1.2, ls=":", label="$y - y_d$")
    ax_e.legend(loc="best", fontsize=8)
    ax_e.set(xlabel="t [s]", ylabel="error [m]", title="tracking errors")
    ax_e.axhline(0.0, color="0.6", lw=0.6)
    ax_path.set(xlabel="x [m]", ylabel="y [m]", title="path in the plane")
    ax_u1.set(xlabel="t [s]", ylabel="$u_1$ [m/s]", title="drive speed $u_1$")
    ax_u2.set(xlabel="t [s]", ylabel="$u_2$ [rad/s]", title="steering rate $u_2$")
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    handles, labels = ax_path.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=len(labels), fontsize=9)
    return fig


def difference_panels(physics: Trajectory, kinematic: Trajectory, title: str) -> Figure:
    """Physics minus kinematic (same sampled-data loop): error, position and slip."""
    if physics.t.shape != kinematic.t.shape or not np.array_equal(physics.t, kinematic.t):
        raise ValueError("difference_panels needs two runs on the same time grid")
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), layout="constrained")
    fig.suptitle(title)
    ax_de, ax_dp, ax_slip, ax_cmd = axes.flat
    de = physics.error_norm - kinematic.error_norm
    ax_de.plot(physics.t, 1000.0 * de, color="#d62728")
    ax_de.set(xlabel="t [s]", ylabel="[mm]", title="$|e_{phys}| - |e_{kin}|$")
    dist = np.hypot(physics.x - kinematic.x, physics.y - kinematic.y)
    ax_dp.plot(physics.t, 1000.0 * dist, color="#9467bd")
    ax_dp.set(xlabel="t [s]", ylabel="[mm]", title="distance between the two cars")
    if "lateral_slip" in physics.signals:
        ax_slip.plot(physics.t, 1000.0 * physics.signals["lateral_slip"], color="#8c564b")
    ax_slip.set(xlabel="t [s]", ylabel="[mm/s]", title="rear-axle lateral slip speed (physics)")
    ax_cmd.plot(physics.t, np.degrees(physics.psi_command - physics.psi), color="#ff7f0e",
                label="steering: commanded - achieved [deg]")
    if "speed" in physics.signals:
        ax_cmd.plot(physics.t, 1000.0 * (physics.u1 - physics.signals["speed"]),
                    color="#17becf", label="speed: commanded - achieved [mm/s]")
    ax_cmd.set(xlabel="t [s]", title="actuator tracking (physics)")
    ax_cmd.legend(fontsize=8)
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    return fig
