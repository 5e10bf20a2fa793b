"""Floor marks of the scenario: the goal (a ring with a cross) and the waypoints (rings).

Like the paths (:mod:`carsim.render.scene`), they are static triangle meshes compiled into
the private model, so they cost one draw call each kind however many waypoints there are.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from carsim.errors import ConfigurationError
from carsim.references import Reference
from carsim.render.gl import mujoco
from carsim.render.scene import add_mesh

#: Colour of the goal and the waypoints (gold: no other mark, nor the car, is this colour).
MARK_RGBA = (1.0, 0.84, 0.0, 1.0)
#: Height of the marks above the floor [m] (below the trace, which may drive over them).
Z_MARK = 0.004
#: Outer radius of the goal ring and of a waypoint ring [m], at least so many pixels of a
#: fixed camera.
GOAL_RADIUS = 0.45
WAYPOINT_RADIUS = 0.25
GOAL_RADIUS_PX = 9.0
WAYPOINT_RADIUS_PX = 5.0
#: Ring width as a fraction of its outer radius.
RING_WIDTH = 0.28
#: Segments of a ring.
RING_SEGMENTS = 40


def check_goal(goal: object) -> np.ndarray | None:
    """``goal`` as a finite (2,) array [m], or None."""
    if goal is None:
        return None
    try:
        g = np.asarray(goal, dtype=float)
    except (TypeError, ValueError):
        g = np.zeros(0)
    if g.shape != (2,) or not np.all(np.isfinite(g)):
        raise ConfigurationError(
            f"goal must be a finite point (x, y) [m] such as reference.goal, got {goal!r}"
        )
    return g


def check_waypoints(waypoints: object) -> np.ndarray | None:
    """``waypoints`` as a finite (M, 2) array [m], or None."""
    if waypoints is None:
        return None
    try:
        w = np.asarray(waypoints, dtype=float)
    except (TypeError, ValueError):
        w = np.zeros((0, 3))
    if w.ndim != 2 or w.shape[1] != 2 or w.shape[0] < 1 or not np.all(np.isfinite(w)):
        raise ConfigurationError(
            "waypoints must be finite points of shape (M, 2) [m] such as"
            f" WaypointReference.points, got {waypoints!r}"
        )
    return w


def reference_marks(reference: Reference) -> dict[str, Any]:
    """``goal`` and ``waypoints`` of a reference, as keyword arguments of the renderers.

    ``render_video(physics, path, ghost=ghost, **reference_marks(scenario.reference))``
    shows the goal where the reference comes to rest and the points it passes through.
    """
    return {"goal": reference.goal, "waypoints": reference.waypoints}


def ring(center: np.ndarray, r_out: float, r_in: float,
         n: int = RING_SEGMENTS) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (2n, 3) and faces (2n, 3) of a flat annulus, counter-clockwise from above."""
    a = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    c, s = np.cos(a), np.sin(a)
    outer = np.column_stack([center[0] + r_out * c, center[1] + r_out * s, np.full(n, Z_MARK)])
    inner = np.column_stack([center[0] + r_in * c, center[1] + r_in * s, np.full(n, Z_MARK)])
    verts = np.concatenate([outer, inner])
    k = np.arange(n)
    k1 = (k + 1) % n
    faces = np.concatenate([np.column_stack([k, k1, n + k1]), np.column_stack([k, n + k1, n + k])])
    return verts, faces


def cross(center: np.ndarray, half: float, width: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces of a flat ``+`` of arm ``half`` and bar ``width`` [m]."""
    verts: list[tuple[float, float, float]] = []
    faces: list[tuple[int, int, int]] = []
    for ux, uy in ((1.0, 0.0), (0.0, 1.0)):
        nx, ny = -uy, ux
        base = len(verts)
        for sa, sb in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            verts.append((center[0] + sa * half * ux + sb * 0.5 * width * nx,
                          center[1] + sa * half * uy + sb * 0.5 * width * ny, Z_MARK))
        faces += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return np.array(verts), np.array(faces)


def merge(parts: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """One mesh of several."""
    verts, faces, base = [], [], 0
    for v, f in parts:
        verts.append(v)
        faces.append(f + base)
        base += v.shape[0]
    return np.concatenate(verts), np.concatenate(faces)


def add_marks(spec: mujoco.MjSpec, goal: np.ndarray | None, waypoints: np.ndarray | None,
              m_per_px: float) -> None:
    """Add the goal and waypoint meshes to the private model ``spec`` (before compiling)."""
    if waypoints is not None:
        r = max(WAYPOINT_RADIUS, WAYPOINT_RADIUS_PX * m_per_px)
        add_mesh(spec, "carsim_waypoints",
                 merge([ring(p, r, (1.0 - RING_WIDTH) * r) for p in waypoints]), MARK_RGBA)
    if goal is not None:
        r = max(GOAL_RADIUS, GOAL_RADIUS_PX * m_per_px)
        add_mesh(spec, "carsim_goal",
                 merge([ring(goal, r, (1.0 - RING_WIDTH) * r),
                        cross(goal, 0.75 * r, RING_WIDTH * r)]), MARK_RGBA)
