"""What is drawn besides the MuJoCo car: the floor markings, the ghost, the car's shape.

The ghost, and why a wireframe
------------------------------
The ideal car and the MuJoCo car agree to the millimetre, so any solid or translucent
ghost sits exactly on the car and tints it (a translucent green ghost made the blue car
look teal, and the two could not be told apart). The ghost is therefore drawn as magenta
wire boxes (:data:`GHOST_RGBA`, ``mjGEOM_LINEBOX``: one draw call each) around the body and
the four wheels, slightly outside the MuJoCo car's surfaces: the solid blue car shows
through, the magenta edges show where the ideal car is, and the front wheel boxes show its
steering. Millimetre offsets are shown magnified by :mod:`carsim.render.inset`.

How the paths are drawn, and why
--------------------------------
On the Mesa CPU renderer every scene geom costs a draw call of about 15 us (no MSAA) to
100 us (4x MSAA) however small it is, so a path of a thousand capsules or boxes costs
more than the whole rest of the frame (a capsule, with its 28 x 16 tessellation, costs
0.3 ms). The reference and the trace are therefore built once as triangle-mesh ribbons
and compiled into a private copy of the model (:class:`mujoco.MjSpec`; the XML on disk is
never changed). The reference is one mesh. The trace is cut into blocks of 512, 64 and 8
segments, one mesh each; a prefix of the trace is shown by making the right few blocks
visible (``geom_rgba`` alpha 1, all others 0, which :func:`mujoco.mjv_updateScene` skips),
so that at most 7 + 7 + 7 meshes and 8 custom boxes draw any trace of up to 4096 segments.
The ghost, the target disc and the trace's last few segments are custom scene geoms added
after ``update_scene`` (:func:`mujoco.mjv_initGeom`), well within ``scene.maxgeom``.

Two changes to the private model give the same picture (pixel differences at most 2/255)
for less work: planes are tessellated on a 5 m grid instead of scene.xml's 0.1 m
(:data:`PLANE_GRID`) and cylinders with 2 stacks instead of 16 (:data:`CYLINDER_STACKS`);
each saved about a third of the frame time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from carsim import ackermann
from carsim.render.gl import mujoco


def _scene_path() -> Path:
    """The physics layer's scene (a placeholder if ``import mujoco`` failed: then every
    renderer raises :class:`~carsim.render.gl.RenderUnavailableError` before using it)."""
    if mujoco is None:
        return Path("<no scene: mujoco failed to import>")
    from carsim.physics import DEFAULT_SCENE

    return DEFAULT_SCENE


#: The scene the MuJoCo plant simulates: car.xml on a floor, with a light.
DEFAULT_MODEL_PATH = _scene_path()

#: Largest number of trace segments (decimated uniformly in time above this).
TRACE_MAX_SEGMENTS = 4096
#: Block sizes of the trace meshes, largest first (see the module docstring).
TRACE_BLOCKS = (512, 64, 8)
#: Largest number of reference-path samples (arc-length resampling).
REFERENCE_MAX_POINTS = 6000
#: Smallest render-grid spacing of planes in the private model [m]. A plane's third size
#: is the spacing of the grid MuJoCo tessellates it into for lighting; scene.xml's 0.1 m
#: floor costs a third of each frame on the CPU renderer, and under directional lights
#: (the scene's) any spacing gives the same picture.
PLANE_GRID = 5.0
#: Tessellation of cylinders along their axis in the private model, when no sphere,
#: capsule or ellipsoid is visible (those need the stacks for their shape). A cylinder's
#: side is straight: scene.xml's 16 stacks only add triangles, about 30 % of the frame.
CYLINDER_STACKS = 2

# Colours, RGBA in [0, 1].
REFERENCE_RGBA = (0.95, 0.95, 0.95, 1.0)
TRACE_RGBA = (1.0, 0.45, 0.08, 1.0)
#: The ideal car's wire boxes: magenta, a hue nothing else in the scene has.
GHOST_RGBA = (1.0, 0.12, 0.85, 1.0)
#: Line width of the wire boxes [px at 480 px frame height] (scaled with the frame).
GHOST_LINE_WIDTH = 2.0

# Heights of the floor markings above the floor [m]: the thin dashed reference is drawn
# over the wider trace, so that both show where the car tracks well (as in the paper's plots).
Z_TRACE = 0.006
Z_REFERENCE = 0.012
Z_DISC = 0.016
#: The ghost's boxes are this much [m] outside the MuJoCo car, where the two coincide.
GHOST_INFLATE = 0.015

def yaw_matrix(yaw: float) -> np.ndarray:
    """Rotation about the vertical by ``yaw`` [rad], shape (3, 3)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class CarShape:
    """Dimensions of the car, read from the model (chassis frame: rear-axle midpoint)."""

    body_pos: np.ndarray          # (3,) centre of the body box [m]
    body_half: np.ndarray         # (3,) half sizes [m]
    wheels: np.ndarray            # (4, 3) centres: rear left, rear right, front left, front right
    wheel_radius: float
    wheel_half_width: float
    ride_height: float            # height of the chassis frame above the floor [m]
    wheelbase: float
    track: float

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> CarShape:
        """Read the chassis box and the wheel positions by name; defaults where absent."""
        data = mujoco.MjData(model)
        if model.nkey > 0:
            mujoco.mj_resetDataKeyframe(model, data, 0)
        mujoco.mj_kinematics(model, data)

        def body(name: str) -> int:
            return int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name))

        def geom(name: str) -> int:
            return int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name))

        chassis = body("chassis")
        names = ("rear_left_wheel", "rear_right_wheel", "front_left_wheel", "front_right_wheel")
        ids = [body(n) for n in names]
        if chassis < 0 or min(ids) < 0:
            # Not our car model: a generic car of wheelbase 1 m.
            return cls(np.array([0.5, 0.0, 0.05]), np.array([0.65, 0.22, 0.06]),
                       np.array([[0, 0.3, 0], [0, -0.3, 0], [1, 0.3, 0], [1, -0.3, 0.0]]),
                       0.15, 0.03, 0.15, 1.0, 0.6)
        R = data.xmat[chassis].reshape(3, 3)
        origin = data.xpos[chassis]
        wheels = np.array([R.T @ (data.xpos[i] - origin) for i in ids])
        g = geom("chassis_body")
        if g >= 0:
            body_pos = R.T @ (data.geom_xpos[g] - origin)
            body_half = model.geom_size[g].copy()
        else:
            body_pos = np.array([0.5 * wheels[2, 0], 0.0, 0.05])
            body_half = np.array([0.6 * wheels[2, 0], 0.7 * abs(wheels[0, 1]), 0.06])
        rim = geom("rear_left_rim")
        radius, half_w = ((float(model.geom_size[rim, 0]), float(model.geom_size[rim, 1]))
                          if rim >= 0 else (0.15, 0.03))
        return cls(body_pos, body_half, wheels, radius, half_w, float(origin[2]),
                   float(wheels[2, 0] - wheels[0, 0]), float(wheels[2, 1] - wheels[3, 1]))

    def knuckles(self, psi: float) -> tuple[float, float]:
        """Ackermann angles (left, right) [rad] of the bicycle steering angle ``psi``."""
        return ackermann.knuckle_angles(psi, self.wheelbase, self.track)


# --------------------------------------------------------------------------- ribbons


def ribbon(points: np.ndarray, half_width: float, z: float) -> np.ndarray:
    """Left/right vertices of a flat ribbon along a polyline.

    Parameters
    ----------
    points : ndarray, shape (n, 2)
    half_width : float
        [m]
    z : float
        Height [m].

    Returns
    -------
    ndarray, shape (n, 2, 3)
        ``[:, 0]`` left edge, ``[:, 1]`` right edge.
    """
    n = points.shape[0]
    tangent = np.zeros((n, 2))
    if n >= 2:
        tangent[1:-1] = points[2:] - points[:-2]
        tangent[0] = points[1] - points[0]
        tangent[-1] = points[-1] - points[-2]
    length = np.hypot(tangent[:, 0], tangent[:, 1])
    ok = length > 1e-9
    tangent[ok] /= length[ok, None]
    # Where the path stands still (or reverses exactly), keep the last good direction.
    last = np.array([1.0, 0.0])
    if ok.any():
        last = tangent[int(np.argmax(ok))]
    for i in np.flatnonzero(~ok):
        tangent[i] = tangent[i - 1] if i > 0 else last
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    out = np.empty((n, 2, 3))
    out[:, 0, :2] = points + half_width * normal
    out[:, 1, :2] = points - half_width * normal
    out[:, :, 2] = z
    return out


def ribbon_mesh(edges: np.ndarray, segments: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Vertices and faces (counter-clockwise seen from above) of chosen ribbon segments.

    Parameters
    ----------
    edges : ndarray, shape (n, 2, 3)
        From :func:`ribbon`.
    segments : ndarray of int
        Indices ``k`` of the quads between samples ``k`` and ``k + 1``.

    Returns
    -------
    (vertices (m, 3), faces (f, 3)) or None if the segments have no area.
    """
    if segments.size == 0:
        return None
    used = np.unique(np.concatenate([segments, segments + 1]))
    index = np.full(edges.shape[0], -1)
    index[used] = np.arange(used.size)
    verts = edges[used].reshape(-1, 3)
    left0, right0 = 2 * index[segments], 2 * index[segments] + 1
    left1, right1 = 2 * index[segments + 1], 2 * index[segments + 1] + 1
    faces = np.concatenate([np.column_stack([right0, right1, left1]),
                            np.column_stack([right0, left1, left0])])
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    area = 0.5 * np.abs(np.cross(b - a, c - a)[:, 2])
    faces = faces[area > 1e-10]
    if faces.shape[0] == 0 or float(area.sum()) < 1e-8:
        return None
    return verts, faces


def resample_by_arc_length(points: np.ndarray, step: float,
                           max_points: int) -> tuple[np.ndarray, np.ndarray]:
    """Points every ``step`` metres along a polyline (at most ``max_points``), and their s."""
    d = np.hypot(*np.diff(points, axis=0).T) if points.shape[0] > 1 else np.zeros(0)
    s = np.concatenate([[0.0], np.cumsum(d)])
    total = float(s[-1])
    if total <= 0.0:
        return points[:1].copy(), np.zeros(1)
    n = min(max_points, max(2, math.ceil(total / step) + 1))
    sq = np.linspace(0.0, total, n)
    keep = np.concatenate([[True], d > 0])
    x = np.interp(sq, s[keep], points[keep, 0])
    y = np.interp(sq, s[keep], points[keep, 1])
    return np.column_stack([x, y]), sq


def trace_blocks(n_done: int, n_segments: int) -> tuple[list[tuple[int, int]], int]:
    """Decompose the first ``n_done`` trace segments into mesh blocks.

    Returns
    -------
    blocks : list of (level, index)
        Block ``index`` of size ``TRACE_BLOCKS[level]`` covers segments
        ``[index * size, (index + 1) * size)``.
    rest : int
        First segment not covered by a block (``n_done - rest < TRACE_BLOCKS[-1]``).
    """
    blocks: list[tuple[int, int]] = []
    start = 0
    for level, size in enumerate(TRACE_BLOCKS):
        if size > n_segments:
            continue
        while start + size <= n_done:
            blocks.append((level, start // size))
            start += size
    return blocks, start


# --------------------------------------------------------------------------- private model


def add_mesh(spec: mujoco.MjSpec, name: str, mesh: tuple[np.ndarray, np.ndarray],
             rgba: tuple[float, ...]) -> None:
    """Add a visual-only mesh geom (no contact, no mass) to the world body of ``spec``."""
    verts, faces = mesh
    m = spec.add_mesh()
    m.name = name
    m.uservert = verts.ravel().tolist()
    m.userface = faces.ravel().astype(int).tolist()
    m.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
    g = spec.worldbody.add_geom()
    g.name = name
    g.type = mujoco.mjtGeom.mjGEOM_MESH
    g.meshname = name
    g.contype = 0
    g.conaffinity = 0
    g.density = 0.0
    g.group = 1
    g.rgba = list(rgba)


def coarsen_planes(spec: mujoco.MjSpec) -> None:
    """Render grid of every plane at least :data:`PLANE_GRID`."""
    for g in spec.geoms:
        if g.type == mujoco.mjtGeom.mjGEOM_PLANE and 0.0 < g.size[2] < PLANE_GRID:
            g.size = [g.size[0], g.size[1], PLANE_GRID]


def coarsen_cylinders(model: mujoco.MjModel) -> None:
    """:data:`CYLINDER_STACKS` stacks, unless a round geom is visible that needs more."""
    round_kinds = (mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_CAPSULE,
                   mujoco.mjtGeom.mjGEOM_ELLIPSOID)
    visible_round = any(model.geom_type[g] in round_kinds and model.geom_group[g] < 3
                        and model.geom_rgba[g, 3] > 0 for g in range(model.ngeom))
    if not visible_round:
        model.vis.quality.numstacks = min(int(model.vis.quality.numstacks), CYLINDER_STACKS)


Segment = tuple[np.ndarray, np.ndarray]


class Markings:
    """The reference (dashed) and the trace (in blocks) as ribbon meshes of the private model.

    Parameters
    ----------
    spec : mujoco.MjSpec
        The private model, before compilation; the meshes are added to it.
    t : ndarray, shape (N,)
        Logged times [s].
    ref : ndarray, shape (N, 2)
        Desired rear-axle positions [m].
    xy : ndarray, shape (N, 2)
        Rear-axle positions of the MuJoCo car [m].
    m_per_px : float
        Metres per pixel of a fixed camera (widens the lines to stay visible), else 0.
    """

    def __init__(self, spec: mujoco.MjSpec, t: np.ndarray, ref: np.ndarray, xy: np.ndarray,
                 m_per_px: float) -> None:
        mpp = m_per_px  # sizes [m] of lines and dashes: at least a few pixels wide
        self.ref_half = max(0.02, 1.1 * mpp)
        self.trace_half = max(0.03, 1.5 * mpp)
        self.disc_radius = max(0.09, 4.0 * mpp)
        dash = max(0.30, 9.0 * mpp)
        gap = max(0.18, 6.0 * mpp)
        # Reference: dashed, resampled along its arc length.
        pts, s = resample_by_arc_length(ref, min(0.05, dash / 4), REFERENCE_MAX_POINTS)
        self.trace_names: dict[tuple[int, int], str] = {}
        self._ids: dict[tuple[int, int], int] = {}
        self._all = np.zeros(0, dtype=int)
        if pts.shape[0] >= 2:
            mid = 0.5 * (s[:-1] + s[1:])
            on = np.flatnonzero(np.mod(mid, dash + gap) < dash)
            mesh = ribbon_mesh(ribbon(pts, self.ref_half, Z_REFERENCE), on)
            if mesh is not None:
                add_mesh(spec, "carsim_reference", mesh, REFERENCE_RGBA)
        # Trace: samples uniformly in time, cut into blocks.
        n_seg = min(TRACE_MAX_SEGMENTS, t.shape[0] - 1)
        self.trace_n = n_seg
        if n_seg < 1:
            self.trace_t = t[:1]
            self.trace_pts = xy[:1]
            return
        tt = np.linspace(t[0], t[-1], n_seg + 1)
        tp = np.column_stack([np.interp(tt, t, xy[:, 0]), np.interp(tt, t, xy[:, 1])])
        self.trace_t, self.trace_pts = tt, tp
        edges = ribbon(tp, self.trace_half, Z_TRACE)
        for level, size in enumerate(TRACE_BLOCKS):
            if size > n_seg:
                continue
            for index in range(n_seg // size):
                mesh = ribbon_mesh(edges, np.arange(index * size, (index + 1) * size))
                if mesh is not None:
                    name = f"carsim_trace_{level}_{index}"
                    add_mesh(spec, name, mesh, TRACE_RGBA)
                    self.trace_names[(level, index)] = name

    def bind(self, model: mujoco.MjModel) -> None:
        """Find the trace meshes in the compiled model, and hide them all."""
        self._ids = {key: int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name))
                     for key, name in self.trace_names.items()}
        self._all = np.array(sorted(self._ids.values()), dtype=int)
        model.geom_rgba[self._all, 3] = 0.0

    def show_trace(self, model: mujoco.MjModel, tq: float,
                   current: np.ndarray) -> list[Segment]:
        """Show the trace blocks driven by ``tq`` [s]; the segments left to draw as geoms.

        ``current`` (2,) is the rear axle at ``tq``, the end of the last, partial segment.
        """
        rgba = model.geom_rgba
        if self._all.size:
            rgba[self._all, 3] = 0.0
        if self.trace_n < 1:
            return []
        tt = self.trace_t
        dt = (tt[-1] - tt[0]) / self.trace_n
        done = min(self.trace_n, max(0, math.floor((tq - tt[0]) / dt + 1e-9)))
        blocks, rest = trace_blocks(done, self.trace_n)
        for key in blocks:
            gid = self._ids.get(key, -1)
            if gid >= 0:
                rgba[gid, 3] = 1.0
        pending = [(self.trace_pts[k], self.trace_pts[k + 1]) for k in range(rest, done)]
        if done < self.trace_n:
            pending.append((self.trace_pts[done], current))
        return pending

    def add_segments(self, scene: mujoco.MjvScene, segments: Sequence[Segment]) -> None:
        """The trace segments not covered by a block, as thin boxes."""
        for a, b in segments:
            d = b - a
            length = float(math.hypot(d[0], d[1]))
            if length < 1e-6:
                continue
            yaw = math.atan2(d[1], d[0])
            mid = np.array([0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), Z_TRACE - 0.002])
            add_geom(scene, mujoco.mjtGeom.mjGEOM_BOX,
                     (0.5 * length + 0.5 * self.trace_half, self.trace_half, 0.002),
                     mid, yaw_matrix(yaw), TRACE_RGBA)

    def add_disc(self, scene: mujoco.MjvScene, target: np.ndarray) -> None:
        """A disc at the desired point ``target`` (2,) [m]."""
        add_geom(scene, mujoco.mjtGeom.mjGEOM_CYLINDER, (self.disc_radius, 0.004, 0.0),
                 np.array([target[0], target[1], Z_DISC]), np.eye(3), REFERENCE_RGBA)


# --------------------------------------------------------------------------- scene geoms


def add_geom(scene: mujoco.MjvScene, kind: int, size: Sequence[float] | np.ndarray,
             pos: np.ndarray, mat: np.ndarray, rgba: Sequence[float]) -> None:
    """Append a decoration geom to ``scene`` (after ``update_scene``)."""
    if scene.ngeom >= scene.maxgeom:
        raise RuntimeError(f"scene.maxgeom = {scene.maxgeom} exhausted")
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(g, kind, np.asarray(size, dtype=float), np.asarray(pos, dtype=float),
                        np.asarray(mat, dtype=float).ravel(),
                        np.asarray(rgba, dtype=np.float32))
    g.category = mujoco.mjtCatBit.mjCAT_DECOR
    scene.ngeom += 1


def add_ghost(scene: mujoco.MjvScene, shape: CarShape, state: np.ndarray) -> None:
    """The ideal car at ``state`` = (x, y, theta, psi): wire boxes of the body and wheels."""
    x, y, th, psi = state
    sh = shape
    R = yaw_matrix(float(th))
    origin = np.array([x, y, sh.ride_height])
    inflate = GHOST_INFLATE
    box = mujoco.mjtGeom.mjGEOM_LINEBOX
    add_geom(scene, box, sh.body_half + inflate, origin + R @ sh.body_pos, R, GHOST_RGBA)
    left, right = sh.knuckles(float(psi))
    wheel_half = (sh.wheel_radius + inflate, sh.wheel_half_width + inflate,
                  sh.wheel_radius + inflate)
    for k, steer in enumerate((0.0, 0.0, left, right)):
        add_geom(scene, box, wheel_half, origin + R @ sh.wheels[k],
                 yaw_matrix(float(th) + steer), GHOST_RGBA)
