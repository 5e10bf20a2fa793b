"""The numba decorators of carsim.fast, with the package's cache installed first.

Every compiled module takes its decorators from here, so that the package-wide cache stamp
(:mod:`carsim.fast._cache`) is in place before any ``@njit`` function is defined.
"""

from __future__ import annotations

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

__all__ = ["jit", "jit_inline", "jit_loop"]
