"""The reference as a path (for the path-tracking baselines) and the longitudinal loop.

The baselines of :mod:`carsim.controllers` steer towards the *path* of the reference, as
published; carsim measures tracking against the reference *at time t*, so each also runs
the same speed loop (:func:`speed_command`): the reference speed plus a proportional term
on the along-track error, which keeps the car level with the reference in time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from carsim.references import Reference, RefSample

#: Spacing in time of the path table [s]: 1 cm at 0.5 m/s; segments are interpolated.
PATH_DT = 0.02
#: Reference speed below which its heading is undefined [m/s].
MIN_REF_SPEED = 1e-9


def ref_heading(s: RefSample) -> float:
    """Heading of the reference's velocity [rad]."""
    return math.atan2(s.vy, s.vx)


def ref_yaw_rate(s: RefSample) -> float:
    """Yaw rate of the reference ``(vx ay - vy ax) / v^2`` [rad/s]."""
    v2 = s.vx * s.vx + s.vy * s.vy
    return (s.vx * s.ay - s.vy * s.ax) / max(v2, MIN_REF_SPEED)


def wrap(a: float) -> float:
    """``a`` wrapped to ``[-pi, pi)`` [rad]."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def speed_command(s: RefSample, x: float, y: float, theta: float, gain: float) -> float:
    """Reference speed plus ``gain`` [1/s] times the along-track error [m/s], at least 0."""
    along = (s.x - x) * math.cos(theta) + (s.y - y) * math.sin(theta)
    return max(0.0, math.hypot(s.vx, s.vy) + gain * along)


@dataclass(frozen=True)
class PathPoint:
    """The nearest point of a path to a position.

    Attributes
    ----------
    x, y : float
        Its position [m].
    heading : float
        Path tangent there [rad] (unwrapped along the path).
    arc : float
        Arc length from the path's start [m].
    cross_track : float
        Signed distance of the position from the path, positive to the path's left [m].
    """

    x: float
    y: float
    heading: float
    arc: float
    cross_track: float


class PathTable:
    """A path sampled every :data:`PATH_DT` of its time parameter, searched near a time.

    Parameters
    ----------
    xy : ndarray, shape (N, 2)
        Points of the path [m], at the times ``t``.
    t : ndarray, shape (N,)
        Their times [s], increasing.
    """

    def __init__(self, xy: np.ndarray, t: np.ndarray) -> None:
        self.xy, self.t = xy, t
        d = np.diff(xy, axis=0)
        seg = np.hypot(d[:, 0], d[:, 1])
        self.arc = np.concatenate([[0.0], np.cumsum(seg)])
        self.heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))  # per segment

    @classmethod
    def of_reference(cls, reference: Reference, horizon: float,
                     front: float = 0.0) -> PathTable:
        """The reference's path over ``[0, horizon]`` [s], or that of a point ``front`` [m]
        ahead of it along its heading (the front axle's path for ``front = L``)."""
        n = max(2, math.ceil(horizon / PATH_DT) + 1)
        t = np.linspace(0.0, horizon, n)
        d = reference.sample_array(t)
        xy = d[:, 0, :].copy()
        if front:
            h = np.arctan2(d[:, 1, 1], d[:, 1, 0])
            xy[:, 0] += front * np.cos(h)
            xy[:, 1] += front * np.sin(h)
        return cls(xy, t)

    def nearest(self, x: float, y: float, t: float, window: float) -> PathPoint:
        """The nearest point to ``(x, y)`` among the path's points timed within ``window``
        [s] of ``t`` [s], projected onto the segments beside it."""
        i0 = int(np.searchsorted(self.t, t - window))
        i1 = max(i0 + 2, int(np.searchsorted(self.t, t + window, side="right")))
        i1 = min(i1, len(self.t))
        i0 = min(i0, i1 - 2)
        pts = self.xy[i0:i1]
        i = i0 + int(np.argmin((pts[:, 0] - x) ** 2 + (pts[:, 1] - y) ** 2))
        best: PathPoint | None = None
        best_d = math.inf
        for j in (i - 1, i):  # the segments (i-1, i) and (i, i+1)
            if j < 0 or j + 1 >= len(self.t):
                continue
            ax, ay = self.xy[j]
            bx, by = self.xy[j + 1]
            dx, dy = bx - ax, by - ay
            ll = dx * dx + dy * dy
            u = 0.0 if ll == 0.0 else min(1.0, max(0.0, ((x - ax) * dx + (y - ay) * dy) / ll))
            px, py = ax + u * dx, ay + u * dy
            dist = math.hypot(x - px, y - py)
            if dist < best_d:
                h = float(self.heading[j])
                side = -math.sin(h) * (x - px) + math.cos(h) * (y - py)
                best_d = dist
                best = PathPoint(float(px), float(py), h,
                                 float(self.arc[j] + u * math.sqrt(ll)), float(side))
        assert best is not None
        return best

    def at_arc(self, s: float) -> tuple[float, float]:
        """The path's point at arc length ``s`` [m] (clipped to the path's ends)."""
        return (float(np.interp(s, self.arc, self.xy[:, 0])),
                float(np.interp(s, self.arc, self.xy[:, 1])))


__all__ = ["PATH_DT", "PathPoint", "PathTable", "ref_heading", "ref_yaw_rate",
           "speed_command", "wrap"]
