"""Compiled (numba) fast path of the sampled-data closed loop, beside its Python reference.

:mod:`carsim.fast.dispatch` chooses the loop of a run (compiled where it supports the run,
the Python reference loop :func:`carsim.simulate.run_sampled` otherwise, with a one-line
note why) and imports numba only when a run needs it; the other modules need numba:
:mod:`carsim.fast.jit` the decorators (and the package's cache), :mod:`carsim.fast.mjbind`
binds MuJoCo's C step functions and raw ``mjData`` fields, :mod:`carsim.fast.guard` traps
MuJoCo errors, :mod:`carsim.fast.kernels` the plain-float mathematics (the law's are
:mod:`carsim.law`'s, compiled), :mod:`carsim.fast.reference` the built-in references as
arrays, :mod:`carsim.fast.plant` the plant's per-step and per-period functions,
:mod:`carsim.fast.control` the controller, :mod:`carsim.fast.loop` the compiled loop on the
MuJoCo plant and its driver, :mod:`carsim.fast.kinematic` the one on the kinematic plant,
:mod:`carsim.fast.pyctl` a controller written in Python on the compiled MuJoCo plant.
"""
