"""On-disk cache of the compiled functions, invalidated when any carsim.fast source changes.

numba's ``cache=True`` keys a function's cache on the stamp of *its own* source file only:
``closed_loop`` (loop.py) compiled with the kernels of an older kernels.py would be loaded
again after kernels.py changed. The locator below gives every function defined in this
package one stamp made of the sources of all its compiled modules
(:data:`COMPILED_SOURCES`, and :data:`SHARED_SOURCES`, the plain-Python modules it compiles
functions of), so that any edit of them recompiles everything. It is registered first in
numba's list of cache locators (``numba.core.caching.CacheImpl._locator_classes``, a
semi-private API) and answers only for those files; the cache lives where numba's default
would put it (``NUMBA_CACHE_DIR`` if set, else ``__pycache__`` beside the sources, else
numba's user-wide cache directory when the sources' directory is read-only).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from numba.core import caching, config

_HERE = Path(__file__).resolve().parent


#: The package's modules that import numba (the compiled code and what it calls); the
#: pure-Python one (dispatch) are left out so that editing them recompiles nothing.
COMPILED_SOURCES = ("_cache.py", "continuous.py", "control.py", "dop853.py", "guard.py",
                    "jit.py", "kernels.py", "kinematic.py", "loop.py", "mjbind.py", "plant.py",
                    "pyctl.py", "reference.py")
#: Plain-Python modules outside the package whose functions carsim.fast compiles (the one
#: source of a formula both loops use), relative to this directory: in the stamp too, and
#: their compiled functions cached with it.
SHARED_SOURCES = ("../ackermann.py", "../law.py", "../physics/steps.py",
                  "../physics/tyres.py", "../vehicle/tyres.py")
_STAMPED = {(_HERE / name).resolve() for name in COMPILED_SOURCES + SHARED_SOURCES}


_digests: dict[tuple[str, float, int], str] = {}


def sources_stamp() -> tuple[tuple[str, str], ...]:
    """``(name, sha256 of the contents)`` of every compiled and shared source file.

    Contents, not modification times: a checkout that rewrites a file unchanged (``git
    checkout``, a copy) keeps the cache.
    """
    out = []
    for name in COMPILED_SOURCES + SHARED_SOURCES:
        path = _HERE / name
        st = path.stat()
        key = (name, st.st_mtime, st.st_size)
        digest = _digests.get(key)
        if digest is None:
            digest = _digests[key] = hashlib.sha256(path.read_bytes()).hexdigest()
        out.append((name, digest))
    return tuple(out)


class PackageStampLocator(caching.InTreeCacheLocator):
    """numba cache locator for carsim.fast: one stamp for all the package's sources."""

    def __init__(self, py_func: object, py_file: str) -> None:
        super().__init__(py_func, py_file)
        cache_dir = getattr(config, "CACHE_DIR", "")  # set from NUMBA_CACHE_DIR at import
        if cache_dir:
            self._cache_path = os.path.join(cache_dir,
                                            self.get_suitable_cache_subpath(py_file))

    def get_source_stamp(self) -> object:
        return sources_stamp()

    @classmethod
    def from_function(cls, py_func: object, py_file: str) -> PackageStampLocator | None:
        if Path(py_file).resolve() not in _STAMPED:
            return None
        return super().from_function(py_func, py_file)


class UserWidePackageStampLocator(caching.UserWideCacheLocator):
    """The same stamp, in the user-wide cache directory when the sources' is read-only
    (an installed package)."""

    def get_source_stamp(self) -> object:
        return sources_stamp()

    @classmethod
    def from_function(cls, py_func: object,
                      py_file: str) -> UserWidePackageStampLocator | None:
        if Path(py_file).resolve() not in _STAMPED:
            return None
        return super().from_function(py_func, py_file)


def install() -> None:
    """Put the package's locators first in numba's locator list (idempotent)."""
    classes = caching.CacheImpl._locator_classes
    for cls in (UserWidePackageStampLocator, PackageStampLocator):
        if cls not in classes:
            classes.insert(0, cls)
