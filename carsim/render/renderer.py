"""The renderer of one run: poses the MuJoCo car, adds the markings and the ghost, draws.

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
from carsim.render.gl import mujoco, open_renderer, require_mujoco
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
from carsim.render.overlay import Overlay
from carsim.render.qpos import Interp, interpolate_qpos, quaternion_slots
from carsim.render.scene import (
    DEFAULT_MODEL_PATH,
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


class TrajectoryRenderer:
    """Renders frames of one physics run (and optional ghost) at arbitrary times.

    Owns an off-screen GL context; use it as a context manager or call :meth:`close`.

    Parameters
    ----------
    physics : Trajectory
        A MuJoCo-plant run with ``qpos`` logged, shape (N, nq) of the model.
    ghost : Trajectory, optional
        The ideal kinematic run over the same time span, drawn as a translucent car.
    model_path : path-like
        The scene the run was simulated in.
    width, height : int
        Frame size [px], even, in ``MIN_FRAME_SIDE..MAX_FRAME_SIDE``.
    camera : {"chase", "overview"}
    overlay : bool
        Draw time, error, speed and a legend (needs Pillow; skipped with a warning if
        it cannot be imported).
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
                 reuse: bool = True) -> None:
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
        extra = [ref] + ([np.asarray(ghost.state[:, :2], dtype=float)] if ghost else [])
        self.rig = CameraRig(self.camera_name, self.width, self.height, self.speedup, self.t,
                             xy, np.asarray(physics.state[:, 2], dtype=float), extra,
                             self.shape)
        self.markings = Markings(spec, self.t, ref, xy, self.rig.m_per_px)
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
        self.overlay: Overlay | None = None
        if overlay:
            try:
                self.overlay = Overlay(self.width, self.height, self.speedup, ghost is not None,
                                       title)
            except ImportError:
                print("carsim.render: Pillow is not importable; frames have no overlay",
                      file=sys.stderr)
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
            error = float(self._interp.rows(self._error[:, None], tq)[0])
            speed = float(self._interp.rows(self._speed[:, None], tq)[0])
            self.overlay.draw(img, tq, error if math.isfinite(error) else None, speed)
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
                 title: str | None = None, spec: mujoco.MjSpec | None = None) -> np.ndarray:
    """One frame at simulation time ``t`` [s], as in :func:`~carsim.render.render_video`;
    (H, W, 3) uint8."""
    with TrajectoryRenderer(physics, ghost=ghost, model_path=model_path, width=width,
                            height=height, camera=camera, overlay=overlay, speedup=speedup,
                            quality=quality, title=title, spec=spec) as renderer:
        return renderer.frame(t)
