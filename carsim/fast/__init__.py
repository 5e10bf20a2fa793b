"""Compiled (numba) fast path of the sampled-data closed loop on the MuJoCo plant.

:mod:`carsim.fast.dispatch` chooses the loop of a run (compiled where it supports the run,
the Python reference loop otherwise, with a one-line note why) and imports numba only when
a run needs it; the other modules need numba: :mod:`carsim.fast.mjbind` binds MuJoCo's C
step functions and raw ``mjData`` fields, :mod:`carsim.fast.kernels` holds the plain-float
mathematics, :mod:`carsim.fast.plant` the plant's per-step functions,
:mod:`carsim.fast.loop` the compiled loop and its Python driver.
"""
