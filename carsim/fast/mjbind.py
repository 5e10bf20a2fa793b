"""MuJoCo's C step functions and raw ``mjData`` fields, for numba-compiled code.

Compiled code calls ``mj_step1`` / ``mj_step2`` of the very ``libmujoco`` that the ``mujoco``
Python bindings loaded: the shared object shipped inside the ``mujoco`` package is loaded
(again, which returns the same handle) with :func:`llvmlite.binding.load_library_permanently`,
and the two functions are declared to numba as :class:`numba.types.ExternalFunction` by
symbol name. A call then compiles to a plain C call, and the compiled function can be cached
on disk (numba refuses to cache code that embeds a runtime address, such as a ``ctypes``
function object; a symbol name is resolved again when the cache is loaded).

The model and data go in as integers: ``MjModel._address`` / ``MjData._address`` of the
bindings are the ``mjModel*`` / ``mjData*`` pointers. Everything else the loop reads or writes
is a numpy array over MuJoCo's own memory: ``ctrl``, ``qpos``, ``sensordata``,
``warning.number`` and, for the magic-formula tyre step, ``qvel``, ``xaxis``, ``xpos``,
``xipos``, ``cvel``, ``subtree_com`` and ``xfrc_applied`` come from the bindings as such
views, and :func:`bind` adds two that the bindings only expose as scalars or per-call
copies:

* ``ncon`` -- an ``int32[1]`` view of ``mjData.ncon``, the ``int`` right after the
  ``timer`` array (``mjdata.h``); its address is derived from the bindings' own view of
  ``timer`` and checked by writing probe values through ``data.ncon``;
* the contact geoms -- an ``int32`` view of the arena, where ``mjData.contact`` always lives
  (``mj_collision`` resets the arena to ``ncon * sizeof(mjContact)``, the contacts first);
  the stride and the offset of ``mjContact.geom`` come from the bindings' ``contact`` views
  and are checked against ``data.contact.geom``.

MuJoCo's profiling timers: the ``mujoco`` bindings install a C ``mjcb_time`` callback, so
every ``mj_step1`` / ``mj_step2`` reads the clock at each stage of the pipeline to fill
``mjData.timer``. carsim never reads those timers, and on the car they cost about a tenth
of a step (``clock_gettime`` about 20 times per step; ``benchmarks/fast_loop.py`` measures
it). :func:`timers_paused` sets ``mjcb_time`` to NULL while compiled loops run (no physics
quantity depends on it: logs are unchanged) and restores it when the last one ends.

A MuJoCo *error* (not a warning) inside a plain compiled call of ``mj_step1`` /
``mj_step2`` would not become ``mujoco.FatalError``: the bindings install their error
handler only around their own calls, so MuJoCo's default handler would print the message
and exit the process. The compiled loop therefore steps through
:data:`carsim.fast.guard.guarded_step21`, which returns a status instead. Warnings are
unaffected (counted in ``mjData.warning`` as usual, and checked by the loop).
"""

from __future__ import annotations

import ctypes
import os
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np

from carsim.errors import ConfigurationError
from carsim.mujoco_gl import mujoco

try:
    import llvmlite.binding as _llvm  # type: ignore[import-untyped]
    from numba import types as _nbtypes
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError(
        "carsim.fast needs numba (a carsim dependency): pip install 'numba>=0.68'"
    ) from exc

#: The shared object the ``mujoco`` bindings link against (same file, hence same handle).
LIB_PATH = os.path.join(os.path.dirname(mujoco.__file__), f"libmujoco.so.{mujoco.__version__}")

if not os.path.isfile(LIB_PATH):  # pragma: no cover - depends on the installed wheel
    raise ImportError(f"carsim.fast: no MuJoCo shared library at {LIB_PATH}")
_llvm.load_library_permanently(LIB_PATH)

#: ``void mj_step1(const mjModel* m, mjData* d)``, callable from nopython code.
mj_step1: Any = _nbtypes.ExternalFunction(
    "mj_step1", _nbtypes.void(_nbtypes.voidptr, _nbtypes.voidptr))
#: ``void mj_step2(const mjModel* m, mjData* d)``.
mj_step2: Any = _nbtypes.ExternalFunction(
    "mj_step2", _nbtypes.void(_nbtypes.voidptr, _nbtypes.voidptr))
#: ``int mj_version(void)``.
mj_version: Any = _nbtypes.ExternalFunction("mj_version", _nbtypes.intc())

_INT32 = np.dtype(np.int32).itemsize

#: ``mjfTime mjcb_time`` of the loaded library (a global function pointer).
_MJCB_TIME = ctypes.c_void_p.in_dll(ctypes.CDLL(LIB_PATH), "mjcb_time")
_timers_lock = threading.Lock()
_timers_users = 0
_timers_saved: int | None = None


@contextmanager
def timers_paused() -> Iterator[None]:
    """MuJoCo's profiling timers off (``mjcb_time = NULL``) for the duration of the block.

    Process-wide, since ``mjcb_time`` is a global: nested and concurrent blocks (threads)
    are counted, and the callback the bindings installed is restored when the last block
    ends. ``mjData.timer`` is not updated meanwhile, for any model stepped in the process.
    """
    global _timers_users, _timers_saved
    with _timers_lock:
        if _timers_users == 0:
            _timers_saved = _MJCB_TIME.value
            _MJCB_TIME.value = None
        _timers_users += 1
    try:
        yield
    finally:
        with _timers_lock:
            _timers_users -= 1
            if _timers_users == 0:
                _MJCB_TIME.value = _timers_saved


def library_version() -> int:
    """``mj_version()`` of the loaded shared object (through ctypes), e.g. 4000001."""
    fn = ctypes.CDLL(LIB_PATH).mj_version
    fn.restype = ctypes.c_int
    return int(fn())


def _view_int32(address: int, count: int) -> np.ndarray:
    return np.ctypeslib.as_array((ctypes.c_int32 * count).from_address(address))


@dataclass(frozen=True)
class Binding:
    """Raw access to one ``MjModel`` / ``MjData`` pair for compiled code.

    Attributes
    ----------
    model_ptr, data_ptr : int
        ``mjModel*`` and ``mjData*``.
    ctrl, qpos, sensordata : ndarray of float64
        The bindings' views (shapes (nu,), (nq,), (nsensordata,)).
    warnings : ndarray of int32, shape (mjNWARNING,)
        ``mjData.warning[i].number`` (strided view).
    ncon : ndarray of int32, shape (1,)
        ``mjData.ncon``.
    contacts : ndarray of int32
        The arena as int32; contact ``i``'s geoms are at
        ``contacts[i * con_stride + con_geom + (0, 1)]``.
    con_stride, con_geom : int
        ``sizeof(mjContact)`` and ``offsetof(mjContact, geom)``, in int32 units.
    max_contacts : int
        Contacts that fit in the arena.
    qvel : ndarray of float64, shape (nv,)
    xaxis : ndarray of float64, shape (njnt, 3)
    xpos, xipos : ndarray of float64, shape (nbody, 3)
    xfrc_applied, cvel : ndarray of float64, shape (nbody, 6)
    subtree_com : ndarray of float64, shape (nbody, 3)
        The bindings' views (read and written by the compiled tyre step).
    """

    model_ptr: int
    data_ptr: int
    ctrl: np.ndarray
    qpos: np.ndarray
    sensordata: np.ndarray
    warnings: np.ndarray
    ncon: np.ndarray
    contacts: np.ndarray
    con_stride: int
    con_geom: int
    max_contacts: int
    qvel: np.ndarray
    xaxis: np.ndarray
    xpos: np.ndarray
    xipos: np.ndarray
    xfrc_applied: np.ndarray
    cvel: np.ndarray
    subtree_com: np.ndarray


def bind(model: mujoco.MjModel, data: mujoco.MjData) -> Binding:
    """Build and verify the raw views of ``data`` (which must have at least one contact).

    The views stay valid as long as ``data`` lives (MuJoCo never reallocates its buffers).

    Raises
    ------
    ConfigurationError
        If the layout found does not agree with the bindings (another MuJoCo version with a
        different ``mjData``); the message says which field.
    """
    base = data._address
    n = int(data.ncon)
    if n < 1:
        raise ConfigurationError(
            "carsim.fast.bind needs data with at least one contact (call mj_forward on a"
            " pose touching the floor first) to locate the contact array")
    # ncon: the int right after timer[mjNTIMER].
    timer = data.timer.duration
    ncon_addr = timer.ctypes.data + len(data.timer) * timer.strides[0]
    ncon = _view_int32(ncon_addr, 1)
    try:
        for probe in (n + 1, n + 2, n):
            data.ncon = probe
            if int(ncon[0]) != probe:
                raise ConfigurationError(
                    f"carsim.fast.bind: mjData.ncon is not at offset {ncon_addr - base} in"
                    f" MuJoCo {mujoco.__version__}; the compiled loop cannot run")
    finally:
        data.ncon = n
    # Contacts: the arena's start, as the bindings see contact 0.
    dist = data.contact.dist
    geom = data.contact.geom
    arena = dist.ctypes.data
    stride = int(geom.strides[0])
    goff = geom.ctypes.data - arena
    if stride % _INT32 or goff % _INT32 or dist.strides[0] != stride:
        raise ConfigurationError("carsim.fast.bind: unexpected mjContact layout")
    max_contacts = int(data.narena) // stride
    contacts = _view_int32(arena, max_contacts * stride // _INT32)
    s, g = stride // _INT32, goff // _INT32
    got = np.array([[contacts[i * s + g], contacts[i * s + g + 1]] for i in range(n)])
    if not np.array_equal(got, data.contact.geom[:n]):
        raise ConfigurationError("carsim.fast.bind: contact geoms do not match the bindings")
    warnings = data.warning.number
    return Binding(model._address, base, data.ctrl, data.qpos, data.sensordata, warnings,
                   ncon, contacts, s, g, max_contacts, data.qvel, data.xaxis, data.xpos,
                   data.xipos, data.xfrc_applied, data.cvel, data.subtree_com)


__all__ = ["LIB_PATH", "Binding", "bind", "library_version", "mj_step1",
           "mj_step2", "mj_version", "timers_paused"]
