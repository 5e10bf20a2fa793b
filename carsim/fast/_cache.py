"""On-disk cache of the compiled functions, invalidated when any carsim.fast source changes.

numba's ``cache=True`` keys a function's cache on the stamp of *its own* source file only:
``closed_loop`` (loop.py) compiled with the kernels of an older kernels.py would be loaded
again after kernels.py changed. The locator below gives every function defined in this
package one stamp made of all the package's sources, so that any edit recompiles
everything. It is registered first in numba's list of cache locators
(``numba.core.caching.CacheImpl._locator_classes``, a semi-private API) and answers only for
files of this directory; the cache lives where numba's default would put it
(``NUMBA_CACHE_DIR`` if set, else ``__pycache__`` beside the sources).
"""

from __future__ import annotations

import os
from pathlib import Path

from numba.core import caching, config

_HERE = Path(__file__).resolve().parent


def sources_stamp() -> tuple[tuple[str, float, int], ...]:
    """``(name, mtime, size)`` of every ``.py`` file of the package."""
    out = []
    for p in sorted(_HERE.glob("*.py")):
        st = p.stat()
        out.append((p.name, st.st_mtime, st.st_size))
    return tuple(out)


class PackageStampLocator(caching.InTreeCacheLocator):
    """numba cache locator for carsim.fast: one stamp for all the package's sources."""

    def __init__(self, py_func: object, py_file: str) -> None:
        super().__init__(py_func, py_file)
        if config.CACHE_DIR:
            self._cache_path = os.path.join(config.CACHE_DIR,
                                            self.get_suitable_cache_subpath(py_file))

    def get_source_stamp(self) -> object:
        return sources_stamp()

    @classmethod
    def from_function(cls, py_func: object, py_file: str) -> PackageStampLocator | None:
        if Path(py_file).resolve().parent != _HERE:
            return None
        return super().from_function(py_func, py_file)


def install() -> None:
    """Put :class:`PackageStampLocator` first in numba's locator list (idempotent)."""
    classes = caching.CacheImpl._locator_classes
    if PackageStampLocator not in classes:
        classes.insert(0, PackageStampLocator)
