"""Compiled (numba) fast path of the sampled-data closed loop on the MuJoCo plant.

Optional: needs the ``fast`` extra (numba). :mod:`carsim.fast.mjbind` binds MuJoCo's C step
functions and raw ``mjData`` fields, :mod:`carsim.fast.kernels` holds the plain-float
mathematics, :mod:`carsim.fast.loop` the compiled loop and its Python driver.
"""

from carsim.fast import _cache

_cache.install()
