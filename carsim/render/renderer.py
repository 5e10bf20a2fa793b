"""The renderer of one run: poses the MuJoCo car, adds the markings and the ghost, draws,
and adds the 2-D layer (text, legend, scale bar, events, deviation inset, strip chart).

Frames are sampled from simulation time, not one per physics step (see
:func:`~carsim.render.options.frame_times`). A frame whose scene has not moved by
:data:`REUSE_PIXELS` repeats the last picture.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
from pathlib import Path

import numpy as np

from carsim.errors import ConfigurationError
from carsim.render.camera import CHASE_DISTANCE, CameraRig
from carsim.render.chart import StripChart
from carsim.render.gl import mujoco, open_renderer, require_mujoco
from carsim.render.inset import DeviationInset
from carsim.render.marks import add_marks, check_goal, check_waypoints
from carsim.render.options import (
    DEFAULT_QUALITY,
    CameraName,
    RenderQuality,
    check_camera,
    check_ghost,
    check_physics,
    check_positive,
    check_size,
)
from carsim.render.overlay import FrameEvent, Overlay, chart_colours
from carsim.render.qpos import Interp, interpolate_qpos, quaternion_slots
from carsim.render.scene import (
    DEFAULT_MODEL_PATH,
    GHOST_LINE_WIDTH,
    CarShape,
    Markings,
    add_ghost,
    coarsen_cylinders,
    coarsen_planes,
)
from carsim.trajectory import Trajectory

#: A frame whose scene would move no point by more than this many pixels from the last
#: frame drawn (car, ghost, desired point, camera) repeats that frame instead of drawing it:
#: invisible, and a parked or creeping car (the end of the parking run) costs no rendering.
REUSE_PIXELS = 0.05
#: Side of the deviation inset, and height of the strip chart, as fractions of the frame
#: height; both sit in a column at the right edge, as wide as the inset.
INSET_FRACTION = 0.36
CHART_FRACTION = 0.42


class TrajectoryRenderer:
    """Renders frames of one physics run (and optional ghost) at arbitrary times.

    Owns an off-screen GL context; use it as a context manager or call :meth:`close`.

    Parameters
    ----------
    physics : Trajectory
        A MuJoCo-plant run with ``qpos`` logged, shape (N, nq) of the model.
    ghost : Trajectory, optional
        The ideal kinematic run over the same time span, drawn as a magenta wireframe car
        (and magnified in the deviation inset).
    model_path : path-like
        The scene the run was simulated in.
    width, height : int
        Frame size [px], even, in ``MIN_FRAME_SIDE..MAX_FRAME_SIDE``.
    camera : {"chase", "overview"}
    overlay : bool
        Draw the 2-D layer: time, errors, speed, legend, scale bar, events, the deviation
        inset and the strip chart (needs Pillow; skipped with a warning if it cannot be
        imported).
    speedup : float
        Simulation seconds per video second (sets the chase camera's smoothing and the
        overlay's speed note).
    quality : RenderQuality
    title : str, optional
        First line of the overlay panel.
    spec : mujoco.MjSpec, optional
        A model built in code (e.g. a variant of the plant's) to render instead of
        ``model_path``; it is copied, never changed.
    reuse : bool
        Repeat the last picture when the scene has not moved by :data:`REUSE_PIXELS`
        (benchmarks turn this off to time every frame).
    goal : (x, y), optional
        Where the reference comes to rest [m] (``reference.goal``), drawn as a gold ring.
    waypoints : array_like, shape (M, 2), optional
        Waypoints of the reference [m] (``WaypointReference.points``), gold rings.
    video_end : float, optional
        Simulation time [s] at which the video stops, when before the run's end: stated in
        the overlay's panel.

    Raises
    ------
    ConfigurationError
        For invalid inputs.
    RenderUnavailableError
        If no GL context can be made.
    """

    def __init__(self, physics: Trajectory, *, ghost: Trajectory | None = None,
                 model_path: str | os.PathLike[str] = DEFAULT_MODEL_PATH, width: int = 640,
                 height: int = 480, camera: CameraName = "chase", overlay: bool = True,
                 speedup: float = 1.0, quality: RenderQuality = DEFAULT_QUALITY,
                 title: str | None = None, spec: mujoco.MjSpec | None = None,
                 reuse: bool = True, goal: object = None, waypoints: object = None,
                 video_end: float | None = None) -> None:
        self._renderer: mujoco.Renderer | None = None
        self.reuse = reuse
        require_mujoco()
        self.width, self.height = check_size(width, height)
        self.camera_name = check_camera(camera)
        self.speedup = check_positive("speedup", speedup, "")
        if not isinstance(quality, RenderQuality):
            raise ConfigurationError(f"quality must be a RenderQuality, got {quality!r}")
        self.quality = quality
        self.model_path = Path(model_path)
        if spec is None and not self.model_path.is_file():
            raise ConfigurationError(f"model file {self.model_path} does not exist")
        try:
            if spec is None:
                spec = mujoco.MjSpec.from_file(str(self.model_path))
            else:
                spec = spec.copy()  # the caller's spec stays as it was
                self.model_path = Path(f"<MjSpec {spec.modelname}>")
            base = spec.compile()
        except Exception as err:  # mujoco raises ValueError with the parser's message
            raise ConfigurationError(f"cannot load the model {self.model_path}: {err}") from err
        self.qpos = check_physics(physics, base.nq, self.model_path)
        check_ghost(ghost, physics)
        goal_xy, points = check_goal(goal), check_waypoints(waypoints)
        self.physics, self.ghost = physics, ghost
        self.t = np.asarray(physics.t, dtype=float)
        self._interp = Interp(self.t)
        self._ghost_interp = Interp(np.asarray(ghost.t, dtype=float)) if ghost else None
        self.shape = CarShape.from_model(base)
        xy = np.asarray(physics.state[:, :2], dtype=float)
        ref = np.asarray(physics.reference[:, 0, :], dtype=float)
        self._xy, self._ref = xy, ref
        self._error = np.asarray(physics.error_norm, dtype=float)
        self._speed = self._signed_speed()
        # The ideal car at the physics run's instants, and the distance between the cars.
        self._ghost_at_t: np.ndarray | None = None
        if ghost is not None:
            gt, gs = np.asarray(ghost.t, dtype=float), np.asarray(ghost.state, dtype=float)
            self._ghost_at_t = np.column_stack([np.interp(self.t, gt, gs[:, i])
                                                for i in range(4)])
        self._gap = (np.hypot(*(self._ghost_at_t[:, :2] - xy).T)
                     if self._ghost_at_t is not None else None)
        extra = [ref] + ([np.asarray(ghost.state[:, :2], dtype=float)] if ghost else [])
        extra += [p for p in (None if goal_xy is None else goal_xy[None], points)
                  if p is not None]
        self.inset_size = round(INSET_FRACTION * self.height) if overlay else 0
        reserve = self.inset_size + round(0.04 * self.height) if overlay else 0
        self.overlay: Overlay | None = None
        if overlay:
            try:
                self.overlay = self._make_layer(base, title, goal_xy is not None,
                                                points is not None, reserve, video_end)
            except ImportError:
                print("carsim.render: Pillow is not importable; frames have no overlay",
                      file=sys.stderr)
        top_down = self.camera_name == "overview"
        free = (self.overlay.free_rect(self.width - reserve)
                if self.overlay is not None and top_down else None)
        self.rig = CameraRig(self.camera_name, self.width, self.height, self.speedup, self.t,
                             xy, np.asarray(physics.state[:, 2], dtype=float), extra,
                             self.shape, reserve_right=reserve, free=free)
        if self.overlay is not None:
            self.overlay.set_scale(self.rig.m_per_px)
        self.markings = Markings(spec, self.t, ref, xy, self.rig.m_per_px)
        add_marks(spec, goal_xy, points, self.rig.m_per_px)
        coarsen_planes(spec)
        model = spec.compile()
        coarsen_cylinders(model)
        self.model = model
        self.data = mujoco.MjData(model)
        if model.nkey > 0:
            mujoco.mj_resetDataKeyframe(model, self.data, 0)
        self._quat_slots = quaternion_slots(model)
        self.markings.bind(model)
        # Render settings on the private model: buffer size, anti-aliasing, camera, lights.
        vis = model.vis
        # An off-screen buffer of exactly the frame size (scene.xml asks for 1920 x 1080,
        # which with 4x MSAA is 66 MB of buffers for a 640 x 480 video).
        vis.global_.offwidth = self.width
        vis.global_.offheight = self.height
        vis.quality.offsamples = quality.msaa
        if quality.shadows:
            model.light_castshadow[:] = 1
        self.rig.configure(model)
        vis.global_.linewidth = GHOST_LINE_WIDTH * max(1.0, self.height / 480.0)
        self.inset: DeviationInset | None = None
        self.chart: StripChart | None = None
        if self.overlay is not None:
            self._make_overlay(base)
        self._renderer = open_renderer(model, self.width, self.height)
        self._option = mujoco.MjvOption()
        self._option.sitegroup[:] = 0  # the axle sites sit inside the chassis: draw calls only
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        self._last_key: np.ndarray | None = None
        self._last_image = np.zeros((self.height, self.width, 3), dtype=np.uint8)
        self._key_scale = self._pixel_scales(model)
        #: Frames drawn by OpenGL so far (the others repeated an unchanged scene).
        self.drawn = 0

    # -- set-up --------------------------------------------------------------------

    @staticmethod
    def _car_rgb(base: mujoco.MjModel) -> tuple[int, int, int]:
        """The MuJoCo car's body colour (0..255)."""
        gid = mujoco.mj_name2id(base, mujoco.mjtObj.mjOBJ_GEOM, "chassis_body")
        rgba = base.geom_rgba[gid] if gid >= 0 else (0.2, 0.35, 0.7, 1.0)
        return (round(255 * rgba[0]), round(255 * rgba[1]), round(255 * rgba[2]))

    def _make_layer(self, base: mujoco.MjModel, title: str | None, goal: bool,
                    waypoints: bool, reserve: int, video_end: float | None) -> Overlay:
        """The 2-D layer's text, legend and events (made before the camera, which fits the
        overview's map into what the layer leaves free)."""
        events = [FrameEvent(float(e.t), "MuJoCo", str(e.kind), str(e.detail))
                  for e in self.physics.events]
        if self.ghost is not None:
            events += [FrameEvent(float(e.t), "ideal", str(e.kind), str(e.detail))
                       for e in self.ghost.events]
        top_down = self.camera_name == "overview"
        end = float(self.t[-1])
        return Overlay(self.width, self.height, self.speedup, self.ghost is not None, title,
                       m_per_px=1.0 if top_down else 0.0, goal=goal, waypoints=waypoints,
                       events=events, car_rgb=self._car_rgb(base), events_beside=top_down,
                       video_end=(video_end, end) if video_end is not None
                       and video_end < end else None,
                       right_edge=self.width - reserve)

    def _make_overlay(self, base: mujoco.MjModel) -> None:
        """The inset and the strip chart of the 2-D layer."""
        ov = self.overlay
        assert ov is not None
        size = self.inset_size
        if self._ghost_at_t is not None and size >= 48:
            car_rgb = self._car_rgb(base)
            self.inset = DeviationInset(size, self.shape, car_rgb, self.t,
                                        np.asarray(self.physics.state, dtype=float),
                                        self._ghost_at_t, ov.small)
        chart_h = round(CHART_FRACTION * self.height)
        if size >= 48 and chart_h >= 48:
            c_phys, c_kin, c_gap = chart_colours()
            series = [("MuJoCo error", self._error, c_phys)]
            if self.ghost is not None and self._gap is not None:
                kin_err = np.interp(self.t, np.asarray(self.ghost.t, dtype=float),
                                    np.asarray(self.ghost.error_norm, dtype=float))
                # the ideal error dashed on top of the MuJoCo error it nearly equals
                series += [("cars apart", self._gap, c_gap), ("ideal error", kin_err, c_kin)]
            self.chart = StripChart(size, chart_h, self.t, series, ov.small,
                                    dashed=(2,) if len(series) == 3 else ())

    def _column(self) -> list[tuple[int, int, int, int]]:
        """Rectangles (x0, y0, x1, y1) [px] of the inset and the strip chart."""
        assert self.overlay is not None
        pad = self.overlay.pad
        x = self.width - pad - self.inset_size
        y = pad
        out = []
        if self.inset is not None:
            out.append((x, y, x + self.inset_size, y + self.inset_size))
            y += self.inset_size + pad
        if self.chart is not None:
            y = max(0, min(y, self.overlay.legend_top - pad - self.chart.height))
            out.append((x, y, x + self.chart.width, y + self.chart.height))
        return out

    def panel_boxes(self) -> list[tuple[int, int, int, int]]:
        """Every rectangle (x0, y0, x1, y1) [px] a panel of the 2-D layer may cover in some
        frame (text, events, banner, legend, scale bar, inset, strip chart)."""
        if self.overlay is None:
            return []
        return self.overlay.boxes() + self._column()

    def _draw_2d(self, img: np.ndarray, tq: float) -> None:
        """The 2-D layer at simulation time ``tq`` onto ``img``, in place."""
        assert self.overlay is not None
        error = float(self._interp.rows(self._error[:, None], tq)[0])
        speed = float(self._interp.rows(self._speed[:, None], tq)[0])
        gap = (float(self._interp.rows(self._gap[:, None], tq)[0])
               if self._gap is not None else None)
        self.overlay.draw(img, tq, error if math.isfinite(error) else None, gap, speed)
        pad = self.overlay.pad
        x = self.width - pad - self.inset_size
        y = pad
        if self.inset is not None:
            k, a = self._interp.weights(tq)
            self.inset.draw(img, (x, y), k, a)
            y += self.inset_size + pad
        if self.chart is not None:
            y = min(y, self.overlay.legend_top - pad - self.chart.height)
            self.chart.draw(img, (x, max(0, y)), tq)

    def _pixel_scales(self, model: mujoco.MjModel) -> np.ndarray:
        """Pixels per unit of each entry of the frame key (see :data:`REUSE_PIXELS`).

        An upper bound of how far a change of each coordinate moves something on screen:
        lengths over the metres per pixel at the car; rotations times a lever arm (half
        the car's length for the body, the wheel radius for hinges); camera angles over the
        radians per pixel of the field of view.
        """
        sh = self.shape
        m_px, rad_px = self.rig.pixel_sizes(float(model.vis.global_.fovy))
        body = float(np.max(np.abs(sh.body_pos[:2]) + sh.body_half[:2]))
        hinge = sh.wheel_radius
        q = np.empty(model.nq)
        for j in range(model.njnt):
            a = int(model.jnt_qposadr[j])
            kind = model.jnt_type[j]
            if kind == mujoco.mjtJoint.mjJNT_FREE:
                q[a:a + 3], q[a + 3:a + 7] = 1.0, 2.0 * body
            elif kind == mujoco.mjtJoint.mjJNT_BALL:
                q[a:a + 4] = 2.0 * body
            elif kind == mujoco.mjtJoint.mjJNT_HINGE:
                q[a] = hinge
            else:
                q[a] = 1.0
        ghost = [1.0, 1.0, body, hinge] if self.ghost is not None else []
        lengths = np.concatenate([q, [1.0, 1.0], ghost, [1.0, 1.0, 1.0]]) / m_px
        camera = np.array([rad_px, rad_px, 0.5 * self.height / CHASE_DISTANCE])
        return np.concatenate([lengths, camera])

    def _signed_speed(self) -> np.ndarray:
        """Speed of the rear axle along the heading [m/s], shape (N,)."""
        if self.t.shape[0] < 2:
            return np.zeros(self.t.shape[0])
        v = np.gradient(self._xy, self.t, axis=0)
        th = np.asarray(self.physics.state[:, 2], dtype=float)
        return v[:, 0] * np.cos(th) + v[:, 1] * np.sin(th)

    # -- per frame -----------------------------------------------------------------

    @property
    def t_span(self) -> tuple[float, float]:
        """First and last logged times [s]."""
        return float(self.t[0]), float(self.t[-1])

    def frame(self, tq: float) -> np.ndarray:
        """The picture at simulation time ``tq`` [s] (clamped to the run), (H, W, 3) uint8."""
        if self._renderer is None:
            raise RuntimeError("TrajectoryRenderer is closed")
        tq = float(tq)
        qpos, target, ghost, key = self._pose(tq)
        last = self._last_key
        if self.reuse and last is not None and np.max(np.abs(key - last)) < REUSE_PIXELS:
            img = self._last_image.copy()
        else:
            img = self._draw(tq, qpos, target, ghost)
            self._last_key, self._last_image = key, img.copy()
            self.drawn += 1
        if self.overlay is not None:
            self._draw_2d(img, tq)
        return img

    def _pose(self, tq: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Car qpos, desired point, ghost state at ``tq``, and the frame key [px].

        Places the camera as a side effect.
        """
        qpos = interpolate_qpos(self._interp, self.qpos, self._quat_slots, tq)
        target = self._interp.rows(self._ref, tq)
        ghost = (self._ghost_interp.rows(np.asarray(self.ghost.state, dtype=float), tq)
                 if self.ghost is not None and self._ghost_interp is not None else np.zeros(0))
        self.rig.place(self._cam, tq)
        cam = self._cam
        key = np.concatenate([qpos, target, ghost, cam.lookat,
                              np.radians([cam.azimuth, cam.elevation]), [cam.distance]])
        return qpos, target, ghost, key * self._key_scale

    def drawn_mask(self, times: np.ndarray) -> np.ndarray:
        """Which of the frames at ``times`` [s] :meth:`frame` would draw (not repeat).

        Cheap (no rendering); for progress estimates and benchmarks.
        """
        out = np.ones(len(times), dtype=bool)
        if not self.reuse:
            return out
        last = None
        for i, tq in enumerate(times):
            key = self._pose(float(tq))[3]
            if last is not None and np.max(np.abs(key - last)) < REUSE_PIXELS:
                out[i] = False
            else:
                last = key
        return out

    def _draw(self, tq: float, qpos: np.ndarray, target: np.ndarray,
              ghost: np.ndarray) -> np.ndarray:
        """Pose the car, add the markings and render (no overlay)."""
        model, data = self.model, self.data
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_camlight(model, data)
        pending = self.markings.show_trace(model, tq, self._interp.rows(self._xy, tq))
        r = self._renderer
        assert r is not None
        r.update_scene(data, self._cam, self._option)
        scene = r.scene
        scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = self.quality.reflections
        scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.quality.shadows
        scene.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = self.quality.skybox
        self.markings.add_segments(scene, pending)
        self.markings.add_disc(scene, target)
        if ghost.size:
            add_ghost(scene, self.shape, ghost)
        image: np.ndarray = r.render()
        return image

    def close(self) -> None:
        """Free the GL context."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> TrajectoryRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # at interpreter shutdown
            self.close()


def render_frame(physics: Trajectory, t: float, *, ghost: Trajectory | None = None,
                 model_path: str | os.PathLike[str] = DEFAULT_MODEL_PATH, width: int = 640,
                 height: int = 480, camera: CameraName = "chase", overlay: bool = True,
                 speedup: float = 1.0, quality: RenderQuality = DEFAULT_QUALITY,
                 title: str | None = None, spec: mujoco.MjSpec | None = None,
                 goal: object = None, waypoints: object = None) -> np.ndarray:
    """One frame at simulation time ``t`` [s], as in :func:`~carsim.render.render_video`;
    (H, W, 3) uint8."""
    with TrajectoryRenderer(physics, ghost=ghost, model_path=model_path, width=width,
                            height=height, camera=camera, overlay=overlay, speedup=speedup,
                            quality=quality, title=title, spec=spec, goal=goal,
                            waypoints=waypoints) as renderer:
        return renderer.frame(t)
