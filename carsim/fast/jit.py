"""The numba decorators of carsim.fast, with the package's cache installed first.

Every compiled module takes its decorators from here, so that the package-wide cache stamp
(:mod:`carsim.fast._cache`) is in place before any ``@njit`` function is defined.
"""

from __future__ import annotations

import types
from typing import Any

import numba

from carsim.fast._cache import install as _install_cache

_install_cache()

#: A compiled function, cached on disk, releasing the GIL.
jit = numba.njit(cache=True, nogil=True)
#: Functions taking arrays that the loops call every period or step: inlined in numba IR, so
#: that the runtime's atomic reference counting of their array arguments is pruned.
jit_inline = numba.njit(cache=True, nogil=True, inline="always")
# The whole-run loops allocate nothing and return no array: every array they touch is the
# caller's for the whole call. Without numba's runtime (NRT) they carry no reference counts:
# the inlined per-period helpers otherwise take about 30 references a period, two atomic
# updates each, which numba's pruning leaves in place (~4 % of a run at 1 kHz, perf).
# ``_nrt`` is an option numba's own library code uses; where it is gone, the default.
_NO_NRT = {"_nrt": False} if hasattr(numba.core.options.DefaultOptions, "_nrt") else {}
#: A whole-run loop: :data:`jit` without numba's runtime (see above).
jit_loop = numba.njit(cache=True, nogil=True, **_NO_NRT)  # type: ignore[call-overload]



def jit_with(fn: Any, inline: bool = False, loop: bool = False, name: str | None = None,
             **callees: Any) -> Any:
    """:data:`jit` (:data:`jit_inline` if ``inline``, :data:`jit_loop` if ``loop``) of the
    plain-Python function ``fn``, its globals ``callees`` (by name) replaced by their
    compiled versions; ``name`` the compiled function's ``__qualname__`` (default ``fn``'s).

    One source for a chain of plain functions (the Python loop calls them as they are):
    numba cannot call a Python function from compiled code, so ``fn`` is compiled from its
    own code object over a copy of its module's globals in which each callee is compiled.
    A variant of a function that is compiled too (another callee swapped in) needs its own
    ``name``: numba's disk cache files a function under its qualified name and first line,
    so two functions of one source and one name would share (and overwrite) one entry.
    """
    glob = dict(fn.__globals__)
    for key, compiled in callees.items():
        if key not in glob:
            raise NameError(f"jit_with: {fn.__qualname__} has no global {key!r}")
        glob[key] = compiled
    clone = types.FunctionType(fn.__code__, glob, fn.__name__, fn.__defaults__,
                               fn.__closure__)
    clone.__module__ = fn.__module__
    clone.__qualname__ = name if name is not None else fn.__qualname__
    clone.__doc__ = fn.__doc__
    return (jit_loop if loop else jit_inline if inline else jit)(clone)


__all__ = ["jit", "jit_inline", "jit_loop", "jit_with"]
