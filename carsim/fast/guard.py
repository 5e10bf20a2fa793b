"""A physics step for compiled code that turns a MuJoCo error into a status code.

A MuJoCo *error* (``mju_error``) raised inside ``mj_step1`` / ``mj_step2`` called from
numba-compiled code is fatal: the bindings install their error handler only around their own
calls, so MuJoCo's default log handler runs, prints the message and calls ``exit`` -- the
whole process dies, every thread of a sweep with it (:mod:`carsim.fast.mjbind`). This module
provides, to compiled code, :data:`guarded_step21`::

    status = guarded_step21(model_ptr, data_ptr)   # mj_step2 then mj_step1

which returns :data:`STEP_OK` after a normal step, :data:`STEP_MUJOCO_ERROR` when MuJoCo
raised an error inside it (the message is then read on the Python side by
:func:`last_error`), and :data:`STEP_NOT_INSTALLED` (without stepping) when the guard is not
installed on the calling thread. Compiled callers run between ``with installed():`` on the
thread that runs them::

    with guard.installed():
        status = compiled_loop(...)          # calls guarded_step21 at every physics step
    if status == ERR_MUJOCO:
        raise SimulationError(f"MuJoCo error: {guard.last_error()}")

How it works. MuJoCo dispatches every log message (``mju_error``, ``mju_warning``) to a
thread-local handler if one is set (``_mjPRIVATE_setTlsLogHandler``, the hook the Python
bindings use), else to the global one; an error handler must not return. Two small functions
are compiled at import, from the LLVM IR below, by llvmlite's MCJIT:

* ``int carsim_guarded_step21(const mjModel*, mjData*)`` sets a jump point (libc
  ``_setjmp``: no signal mask saved), publishes it in the thread's context, calls
  ``mj_step2`` then ``mj_step1`` and returns 0; it returns 1 when an error jumped back to
  that point. Nothing else is installed per step. Cost: about 7 ns and 83 instructions per
  step over the two plain calls (``benchmarks/guard_step.py``), 0.1 % of a car step.
  (LLVM's own ``llvm.eh.sjlj.setjmp`` would save about 4 ns, but only on x86_64: LLVM 22
  lowers it to nothing on aarch64, silently.)
* ``void carsim_log_handler(const mjLogMessage*)``: on an error, with a jump point armed on
  the thread, copies the text (``"func: subject"`` or ``"subject"``, as the bindings word a
  ``mujoco.FatalError``) to the thread's context and ``longjmp``\\ s back. Anything else
  (warnings, info, or an error with no jump point armed) goes to the handler that was active
  before -- the previous thread-local handler or MuJoCo's global one, live, as the bindings
  do -- so warnings print and log exactly as they do in the Python loop and in unguarded
  compiled code (MuJoCo's default handler: stderr and ``MUJOCO_LOG.TXT``), and they are
  still counted in ``mjData.warning`` by ``mj_warning`` itself, before any handler runs.

Per-thread state: MCJIT cannot allocate thread-local globals (``thread_local`` in the IR
aborts the process with "LLVM ERROR: allocation of TLS not implemented", llvmlite 0.50 /
LLVM 22), so each thread's context (jump point, forward handler, message buffer) is a buffer
owned by that thread's :func:`installed` block and found through a POSIX thread-specific
key (``pthread_getspecific``, once per step). :func:`installed` sets the key and MuJoCo's
thread-local handler on entry and restores both on exit; blocks nest (only the outermost one
acts) and are independent per thread.

The two functions are registered under their symbol names (:func:`llvmlite.binding.add_symbol`)
at import, so that a numba function calling :data:`guarded_step21` can be cached on disk: the
name is resolved again when the cache is loaded in a new process (any process that loads
such a cache imports this module first, through the module that declares the call).

After an error the ``mjData`` is left mid-step (state partly advanced, MuJoCo's stack marks
not released: ``pstack`` / ``pbase`` stay set): reset it (``mj_resetData`` / a keyframe)
before stepping it again.

Every compiled function that reaches :data:`guarded_step21` must be called inside
:func:`installed` on its thread (tests calling such a function directly included): outside,
the step returns :data:`STEP_NOT_INSTALLED` without stepping, rather than run unguarded.
MuJoCo's own worker threads (``mju_threadPoolCreate``) are not covered.

Platform: Linux with glibc (``_setjmp`` / ``longjmp`` / ``pthread_key_t`` as ``unsigned``);
the jump buffer is sized generously (:data:`_JMP_BUF_BYTES`) for x86_64 and aarch64.
"""

from __future__ import annotations

import ctypes
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import llvmlite.binding as _llvm  # type: ignore[import-untyped]
from numba import types as _nbtypes

from carsim.fast.mjbind import LIB_PATH

#: Status codes of :data:`guarded_step21`.
STEP_OK, STEP_MUJOCO_ERROR, STEP_NOT_INSTALLED = 0, 1, 2

#: ``int carsim_guarded_step21(const mjModel* m, mjData* d)``, callable from nopython code:
#: ``mj_step2(m, d)`` then ``mj_step1(m, d)``; a status (:data:`STEP_OK`, ...).
guarded_step21: Any = _nbtypes.ExternalFunction(
    "carsim_guarded_step21", _nbtypes.intc(_nbtypes.voidptr, _nbtypes.voidptr))

#: Bytes reserved for a ``jmp_buf`` (glibc: 200 on x86_64, 312 on aarch64).
_JMP_BUF_BYTES = 512
#: Bytes of an error message kept (the bindings keep 2048 too); longer ones are truncated.
MESSAGE_BYTES = 2048
_MJ_LOG_ERROR = 3  # mjtLogLevel mjLOG_ERROR (mjtype.h)

_STEP_SYMBOL = "carsim_guarded_step21"
_HANDLER_SYMBOL = "carsim_log_handler"


class _Context(ctypes.Structure):
    """One thread's state, shared with the compiled code (``%ctx`` in the IR below)."""

    _fields_ = [
        ("jump", ctypes.c_void_p),       # armed jmp_buf of the running step, or NULL
        ("forward", ctypes.c_void_p),    # handler active before installed(), or NULL (global)
        ("errors", ctypes.c_int64),      # errors caught since the outermost installed()
        ("message", ctypes.c_char * MESSAGE_BYTES),
    ]


# mjLogMessage (mjtype.h, MuJoCo 4.1): level, topic, subject[1024], body, func, file, line,
# timestamp (mjtBool = _Bool). LLVM lays the struct out as C does.
_IR = r"""
%msg_t = type {{ i32, i32, [1024 x i8], ptr, ptr, ptr, i32, i8 }}
%ctx_t = type {{ ptr, ptr, i64, [{msg_bytes} x i8] }}

@fmt_func = private unnamed_addr constant [7 x i8] c"%s: %s\00"
@fmt_subject = private unnamed_addr constant [3 x i8] c"%s\00"

declare void @{first}(ptr, ptr)
declare void @{second}(ptr, ptr)
declare ptr @_mjPRIVATE_getGlobalLogHandler()
declare ptr @pthread_getspecific(i32) nounwind
declare i32 @_setjmp(ptr) returns_twice
declare void @longjmp(ptr, i32) noreturn nounwind
declare i32 @snprintf(ptr, i64, ptr, ...) nounwind
declare void @abort() noreturn nounwind

define i32 @{step}(ptr %m, ptr %d) {{
entry:
  %buf = alloca [{jmp_bytes} x i8], align 16  ; in the entry block: a fixed frame slot
  %ctx = call ptr @pthread_getspecific(i32 {key})
  %none = icmp eq ptr %ctx, null
  br i1 %none, label %not_installed, label %arm

not_installed:
  ret i32 2

arm:
  %slot = getelementptr inbounds %ctx_t, ptr %ctx, i32 0, i32 0
  %outer = load ptr, ptr %slot
  %jumped = call i32 @_setjmp(ptr %buf) returns_twice
  %first = icmp eq i32 %jumped, 0
  br i1 %first, label %run, label %caught

run:
  store ptr %buf, ptr %slot
  call void @{first}(ptr %m, ptr %d)
  call void @{second}(ptr %m, ptr %d)
  store ptr %outer, ptr %slot
  ret i32 0

caught:
  store ptr %outer, ptr %slot
  ret i32 1
}}

define void @{handler}(ptr %msg) {{
entry:
  %lvp = getelementptr inbounds %msg_t, ptr %msg, i32 0, i32 0
  %level = load i32, ptr %lvp
  %is_error = icmp eq i32 %level, {log_error}
  %ctx = call ptr @pthread_getspecific(i32 {key})
  %has_ctx = icmp ne ptr %ctx, null
  %slot = getelementptr inbounds %ctx_t, ptr %ctx, i32 0, i32 0
  br i1 %is_error, label %error, label %forward

error:
  br i1 %has_ctx, label %error_ctx, label %forward

error_ctx:
  %jb = load ptr, ptr %slot
  %armed = icmp ne ptr %jb, null
  br i1 %armed, label %catch, label %forward

catch:
  %text = getelementptr inbounds %ctx_t, ptr %ctx, i32 0, i32 3, i32 0
  %subject = getelementptr inbounds %msg_t, ptr %msg, i32 0, i32 2, i32 0
  %fnp = getelementptr inbounds %msg_t, ptr %msg, i32 0, i32 4
  %fn = load ptr, ptr %fnp
  %has_fn = icmp ne ptr %fn, null
  br i1 %has_fn, label %with_func, label %subject_only

with_func:
  %r1 = call i32 (ptr, i64, ptr, ...) @snprintf(ptr %text, i64 {msg_bytes}, ptr @fmt_func,
                                                ptr %fn, ptr %subject)
  br label %jump

subject_only:
  %r2 = call i32 (ptr, i64, ptr, ...) @snprintf(ptr %text, i64 {msg_bytes}, ptr @fmt_subject,
                                                ptr %subject)
  br label %jump

jump:
  %cnt = getelementptr inbounds %ctx_t, ptr %ctx, i32 0, i32 2
  %n = load i64, ptr %cnt
  %n1 = add i64 %n, 1
  store i64 %n1, ptr %cnt
  store ptr null, ptr %slot
  call void @longjmp(ptr %jb, i32 1)
  unreachable

forward:
  br i1 %has_ctx, label %saved, label %global

saved:
  %fwp = getelementptr inbounds %ctx_t, ptr %ctx, i32 0, i32 1
  %fw = load ptr, ptr %fwp
  %fw_null = icmp eq ptr %fw, null
  br i1 %fw_null, label %global, label %call

global:
  %gl = call ptr @_mjPRIVATE_getGlobalLogHandler()
  br label %call

call:
  %h = phi ptr [ %fw, %saved ], [ %gl, %global ]
  %self = icmp eq ptr %h, @{handler}
  br i1 %self, label %nowhere, label %dispatch

dispatch:
  call void %h(ptr %msg)
  ret void

nowhere:
  ; installed() never makes this handler the global one; an error must not return
  br i1 %is_error, label %die, label %done

die:
  call void @abort()
  unreachable

done:
  ret void
}}
"""


def _libc() -> ctypes.CDLL:
    return ctypes.CDLL(None, use_errno=True)


def _create_key() -> int:
    key = ctypes.c_uint(0)
    create = _libc().pthread_key_create
    create.argtypes = [ctypes.POINTER(ctypes.c_uint), ctypes.c_void_p]
    create.restype = ctypes.c_int
    rc = create(ctypes.byref(key), None)
    if rc != 0:  # pragma: no cover - only when the process ran out of keys
        raise ImportError(f"carsim.fast.guard: pthread_key_create failed (error {rc})")
    return int(key.value)


def _compile(key: int, first: str = "mj_step2", second: str = "mj_step1",
             step_symbol: str = _STEP_SYMBOL,
             handler_symbol: str = _HANDLER_SYMBOL) -> tuple[Any, int, int]:
    """JIT the IR; ``(engine, step address, handler address)``.

    ``first`` / ``second``: the ``void (const mjModel*, mjData*)`` functions the step calls
    (other ones only for ``benchmarks/guard_step.py``, which times the guard around
    near-empty calls).
    """
    _llvm.initialize_native_target()
    _llvm.initialize_native_asmprinter()
    ir = _IR.format(key=key, step=step_symbol, handler=handler_symbol, first=first,
                    second=second, msg_bytes=MESSAGE_BYTES, jmp_bytes=_JMP_BUF_BYTES,
                    log_error=_MJ_LOG_ERROR)
    module = _llvm.parse_assembly(ir)
    module.verify()
    target = _llvm.Target.from_default_triple()
    engine = _llvm.create_mcjit_compiler(module, target.create_target_machine(opt=2))
    engine.finalize_object()
    step = engine.get_function_address(step_symbol)
    handler = engine.get_function_address(handler_symbol)
    if not step or not handler:  # pragma: no cover - a broken llvmlite
        raise ImportError("carsim.fast.guard: the guard functions did not compile")
    return engine, step, handler


_mujoco = ctypes.CDLL(LIB_PATH)
_HOOKS = ("_mjPRIVATE_setTlsLogHandler", "_mjPRIVATE_getGlobalLogHandler")
if not all(hasattr(_mujoco, name) for name in _HOOKS):  # pragma: no cover - MuJoCo < 4
    raise ImportError(f"carsim.fast.guard: {LIB_PATH} lacks the log handler hooks {_HOOKS}"
                      " that the bindings use; MuJoCo errors cannot be guarded")
_set_tls_handler = _mujoco._mjPRIVATE_setTlsLogHandler
_set_tls_handler.argtypes = [ctypes.c_void_p]
_set_tls_handler.restype = ctypes.c_void_p

_set_specific = _libc().pthread_setspecific
_set_specific.argtypes = [ctypes.c_uint, ctypes.c_void_p]
_set_specific.restype = ctypes.c_int

_KEY = _create_key()
_ENGINE, _STEP_ADDRESS, _HANDLER_ADDRESS = _compile(_KEY)  # the engine owns the code: keep it
_llvm.add_symbol(_STEP_SYMBOL, _STEP_ADDRESS)
_llvm.add_symbol(_HANDLER_SYMBOL, _HANDLER_ADDRESS)

_local = threading.local()


def _context() -> _Context:
    ctx: _Context | None = getattr(_local, "ctx", None)
    if ctx is None:
        ctx = _local.ctx = _Context()
        _local.depth = 0
    return ctx


@contextmanager
def installed() -> Iterator[None]:
    """The guard active on the calling thread for the duration of the block.

    The outermost block of a thread clears the thread's error state, makes the thread's
    context visible to :data:`guarded_step21` and installs the guard's log handler as
    MuJoCo's thread-local handler (forwarding everything but caught errors to the handler
    active before); on exit it restores both. Inner blocks do nothing. Other threads are
    unaffected: each needs its own block.
    """
    ctx = _context()
    if _local.depth == 0:
        ctx.jump = None
        ctx.errors = 0
        ctx.message = b""
        rc = _set_specific(_KEY, ctypes.addressof(ctx))
        if rc != 0:  # pragma: no cover - only on resource exhaustion
            raise OSError(rc, "carsim.fast.guard: pthread_setspecific failed")
        ctx.forward = _set_tls_handler(_HANDLER_ADDRESS)
    _local.depth += 1
    try:
        yield
    finally:
        _local.depth -= 1
        if _local.depth == 0:
            _set_tls_handler(ctx.forward)
            _set_specific(_KEY, None)


def is_installed() -> bool:
    """Whether the calling thread is inside an :func:`installed` block."""
    return getattr(_local, "depth", 0) > 0


def error_count() -> int:
    """MuJoCo errors caught on the calling thread since its outermost :func:`installed`."""
    ctx: _Context | None = getattr(_local, "ctx", None)
    return 0 if ctx is None else int(ctx.errors)


def last_error() -> str | None:
    """The text of the last MuJoCo error caught on the calling thread, or None.

    Worded as the bindings word ``mujoco.FatalError`` (``"func: subject"`` when MuJoCo gave
    the function, else the subject alone); kept since the thread's outermost
    :func:`installed` block began, and readable after it ended.
    """
    ctx: _Context | None = getattr(_local, "ctx", None)
    if ctx is None or ctx.errors == 0:
        return None
    return bytes(ctx.message).decode("utf-8", errors="replace")


__all__ = ["MESSAGE_BYTES", "STEP_MUJOCO_ERROR", "STEP_NOT_INSTALLED", "STEP_OK",
           "error_count", "guarded_step21", "installed", "is_installed", "last_error"]
