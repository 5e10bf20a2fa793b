"""The OpenGL side of rendering: the guarded ``import mujoco`` and the off-screen context.

Every module of :mod:`carsim.render` takes ``mujoco`` from here, so that a broken GL
backend (which can make ``import mujoco`` itself fail) becomes a
:class:`RenderUnavailableError` that says how to get a context, not an import error.
"""

from __future__ import annotations

import os
import sys

from carsim.errors import CarsimError

try:
    from carsim.mujoco_gl import mujoco
except Exception as _err:  # a broken GL backend can make `import mujoco` itself fail
    mujoco = None  # type: ignore[assignment]
    MUJOCO_IMPORT_ERROR: BaseException | None = _err
else:
    MUJOCO_IMPORT_ERROR = None


class RenderUnavailableError(CarsimError):
    """No off-screen OpenGL context could be made; the message says how to get one."""


def gl_backend() -> str:
    """The OpenGL backend mujoco actually loaded (it reads MUJOCO_GL once, at import)."""
    try:
        from mujoco.rendering.classic import gl_context

        return str(getattr(gl_context, "GLContext", None).__module__).rsplit(".", 1)[-1]
    except Exception:
        return "none"


def unavailable_message(err: BaseException) -> str:
    """What failed, and how to get an off-screen context."""
    env = os.environ.get("MUJOCO_GL", "(unset)")
    loaded = gl_backend() if mujoco is not None else "none (import mujoco failed)"
    note = ""
    if mujoco is not None and env.lower() != loaded.lower():
        note = (f" mujoco was imported before MUJOCO_GL={env} took effect and uses {loaded!r};"
                " set MUJOCO_GL before the first `import mujoco` (carsim sets egl when it is"
                " the first to import mujoco).")
    detail = str(err).strip().splitlines()[0] if str(err).strip() else "no detail"
    return (
        f"cannot create an off-screen OpenGL context (MUJOCO_GL={env}, backend {loaded}:"
        f" {type(err).__name__}: {detail}).{note} On a headless Debian/Ubuntu"
        " machine install Mesa's EGL: `sudo apt-get install libegl1 libegl-mesa0"
        " libgl1-mesa-dri`. The environment variable MUJOCO_GL selects the backend (egl, the"
        " default here; osmesa needs libosmesa6; glfw needs a display) and must be set before"
        " mujoco is first imported. To run without video, pass --no-video."
    )


def require_mujoco() -> None:
    """Raise :class:`RenderUnavailableError` if ``import mujoco`` failed."""
    if mujoco is None:
        assert MUJOCO_IMPORT_ERROR is not None
        raise RenderUnavailableError(unavailable_message(MUJOCO_IMPORT_ERROR))


#: The message of the first failure to make a GL context in this process: a backend does
#: not recover, and a second attempt with GLFW and no display aborts the interpreter.
_GL_FAILURE: str | None = None


def open_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """A :class:`mujoco.Renderer` for ``model``, ``width`` x ``height`` px.

    Raises
    ------
    RenderUnavailableError
        If no context can be made (then also for every later call in this process).
    """
    global _GL_FAILURE
    if _GL_FAILURE is not None:
        raise RenderUnavailableError(_GL_FAILURE)
    backend = gl_backend()
    if (backend == "glfw" and sys.platform.startswith("linux")
            and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))):
        _GL_FAILURE = unavailable_message(RuntimeError("GLFW needs a display; DISPLAY is unset"))
        raise RenderUnavailableError(_GL_FAILURE)
    try:
        return mujoco.Renderer(model, height, width, max_geom=model.ngeom + 64)
    except Exception as err:
        _GL_FAILURE = unavailable_message(err)
        raise RenderUnavailableError(_GL_FAILURE) from err


def check_gl_context() -> None:
    """Open (and close) a tiny off-screen renderer, as a video will, before any work.

    Raises
    ------
    RenderUnavailableError
        With the same message the video would give (a backend that failed once is not
        tried again).
    """
    require_mujoco()
    open_renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 16, 16).close()
