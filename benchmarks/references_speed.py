"""Cost of evaluating references on floats vs through one vectorised (numpy) form.

Every reference has two paths: ``sample(t)`` on Python floats (the closed loop calls it at
every control instant, and the continuous-time integrator at every stage) and
``sample_array(t)`` on numpy arrays (the logged reference, plots, metrics). A closed-form
reference writes its formula once and evaluates it with :mod:`math` on floats and with numpy
on arrays. This script measures what the alternative -- a single numpy form for both, called
with a scalar -- would cost and whether it would give the same bits:

* per kind (the registry's examples, ``--calls`` instants each), microseconds per call of

  - ``sample``: the float path (what the closed loop uses);
  - ``twin``: the float path of a previous single-file ``references.py`` given with
    ``--baseline`` (formulas written twice), in the same process;
  - ``np 1-elem``: the array path on a one-element array, converted to a ``RefSample``;
  - ``np scalar``: the closed-form formula with numpy's functions on a float (numpy scalars,
    no array), converted to a ``RefSample``;

  and in how many of the instants the numpy form differs from ``sample`` in any bit, and by
  at most how many units in the last place of the component's largest magnitude on the grid;
* per scenario, the CPU time of the sampled kinematic run (best of ``--repeat``) as it is and
  with ``sample`` replaced by the one-element numpy form, the number of ``sample`` calls,
  and whether the two runs log the same bits;
* how often numpy's ``exp``/``sin``/``cos`` differ from libm's (:mod:`math`) on this machine.

Usage::

    python benchmarks/references_speed.py
    git show 0dbce03:carsim/references.py > /tmp/refs_old.py
    python benchmarks/references_speed.py --baseline /tmp/refs_old.py
    python benchmarks/references_speed.py --scenarios circle --calls 50000 --repeat 7
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import platform
import sys
import time
from collections.abc import Callable
from dataclasses import fields
from functools import partial
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from carsim.controller import DFLController
from carsim.kinematic_plant import KinematicPlant
from carsim.references import REFERENCES, ClosedFormReference, Reference, RefSample
from carsim.references.base import ARRAY, Evaluator
from carsim.scenario import SCENARIOS, get_scenario
from carsim.simulate import run_sampled

DEFAULT_SCENARIOS = ("parking", "circle", "waypoints")


def _pack_floats(t: float, *components: Any) -> RefSample:
    return RefSample(t, *(float(c) for c in components))


#: numpy's functions called on Python floats (numpy scalars in between), packed as floats.
_NUMPY_ON_FLOATS: Evaluator[Any, RefSample] = Evaluator(
    ARRAY.exp, ARRAY.sin, ARRAY.cos, ARRAY.clip01, _pack_floats)


def _best(fns: dict[str, Callable[[], object] | None], repeat: int) -> dict[str, float]:
    """Best CPU time [s] of each function (NaN for ``None``). The rounds interleave them, so
    that a change of load on the shared machine affects all alike."""
    best = {name: math.inf if fn is not None else math.nan for name, fn in fns.items()}
    for _ in range(repeat):
        for name, fn in fns.items():
            if fn is not None:
                t0 = time.process_time()
                fn()
                best[name] = min(best[name], time.process_time() - t0)
    return best


def _grid(ref: Reference, n: int) -> list[float]:
    t0, t1 = ref.t_range
    lo = 0.0 if math.isinf(t0) else t0
    hi = 250.0 if math.isinf(t1) else t1
    return np.linspace(lo, hi, n).tolist()


def _numpy_one_element(ref: Reference) -> Callable[[float], RefSample]:
    """``sample`` through the array path, as a single numpy form would be called."""
    body = ref._sample_array

    def sample(t: float) -> RefSample:
        return RefSample(t, *body(np.array([t])).ravel().tolist())

    return sample


def _numpy_scalar(ref: Reference) -> Callable[[float], RefSample] | None:
    """``sample`` through the closed-form formula with numpy's functions on a float."""
    if not isinstance(ref, ClosedFormReference):
        return None
    evaluate = ref._evaluate

    def sample(t: float) -> RefSample:
        return evaluate(t, _NUMPY_ON_FLOATS)  # type: ignore[type-var]

    return sample


def _per_call(fns: dict[str, Callable[[float], object] | None], times: list[float],
              repeat: int) -> dict[str, float]:
    """Best CPU time per call [us] of each function over ``times`` (NaN for ``None``)."""
    def loop(fn: Callable[[float], object]) -> None:
        for t in times:
            fn(t)

    best = _best({k: partial(loop, fn) if fn is not None else None for k, fn in fns.items()},
                 repeat)
    return {name: b / len(times) * 1e6 for name, b in best.items()}


def _agreement(ref: Reference, fn: Callable[[float], RefSample],
               times: list[float]) -> tuple[int, float]:
    """(instants where ``fn`` differs from ``sample`` in any bit, max difference [ulp])."""
    def rows(f: Callable[[float], RefSample]) -> np.ndarray:
        return np.array([[s.x, s.y, s.vx, s.vy, s.ax, s.ay, s.jx, s.jy]
                         for s in map(f, times)])

    a, b = rows(ref.sample), rows(fn)
    differ = int(np.count_nonzero(np.any(a.view(np.int64) != b.view(np.int64), axis=1)))
    ulp = np.spacing(np.max(np.abs(a), axis=0))
    return differ, float(np.max(np.abs(a - b) / ulp))


def _load_baseline(path: Path) -> ModuleType:
    spec = importlib.util.spec_from_file_location("_references_baseline", path)
    if spec is None or spec.loader is None:
        raise SystemExit(f"cannot import {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look the module up while building classes
    spec.loader.exec_module(module)
    return module


def kinds_table(calls: int, repeat: int, baseline: ModuleType | None) -> None:
    print(f"\nCPU time per call [us], {calls} instants per kind, best of {repeat}; 'differ'"
          " counts the instants where a numpy form's bits differ from sample's (1-elem, np scalar);"
          " max ulp: of the 1-elem form, in ulps of each component's largest magnitude")
    head = (f"{'kind':<13}{'sample':>8}{'twin':>8}{'np 1-elem':>11}{'np scalar':>11}"
            f"{'1-elem/sample':>15}  {'differ:':>7}{'np scal':>10}{'max ulp':>9}")
    print(head)
    print("-" * len(head))
    for kind, cls in REFERENCES.items():
        ref = cls.example()
        times = _grid(ref, calls)
        one = _numpy_one_element(ref)
        sc = _numpy_scalar(ref)
        twin = baseline.REFERENCES[kind].example().sample if baseline is not None else None
        us = _per_call({"sample": ref.sample, "twin": twin, "one": one, "scalar": sc},
                       times, repeat)
        us_sample, us_one = us["sample"], us["one"]
        differ, ulp = _agreement(ref, one, times)
        sc_differ = f"{_agreement(ref, sc, times)[0]:d}" if sc is not None else "-"
        print(f"{kind:<13}{us_sample:8.2f}{us['twin']:8.2f}{us_one:11.2f}{us['scalar']:11.2f}"
              f"{us_one / us_sample:14.1f}x  {differ:>7d}{sc_differ:>10}{ulp:9.1f}")


class _Via(Reference):
    """``inner`` with ``sample`` replaced by ``fn``, counting the calls."""

    def __init__(self, inner: Reference, fn: Callable[[float], RefSample]) -> None:
        self.inner, self.fn, self.calls = inner, fn, 0

    def sample(self, t: float) -> RefSample:
        self.calls += 1
        return self.fn(t)

    def _sample_array(self, t: np.ndarray) -> np.ndarray:
        return self.inner._sample_array(t)

    @property
    def goal(self) -> tuple[float, float] | None:
        return self.inner.goal

    @property
    def t_range(self) -> tuple[float, float]:
        return self.inner.t_range

    def describe(self) -> str:
        return self.inner.describe()

    @classmethod
    def example(cls) -> Reference:
        raise NotImplementedError


def _baseline_twin(baseline: ModuleType, ref: Reference) -> Callable[[float], RefSample]:
    """The baseline's ``sample`` of the same reference (its RefSample has the same fields)."""
    params = {f.name: getattr(ref, f.name) for f in fields(ref) if f.init}  # type: ignore[arg-type]
    sample: Callable[[float], RefSample] = baseline.make_reference(ref.name, **params).sample
    return sample


def runs_table(names: list[str], repeat: int, horizon: float | None,
               baseline: ModuleType | None) -> None:
    print(f"\nsampled kinematic run, CPU time [s], best of {repeat}; both through the same"
          " counting wrapper, which adds the same small cost to each")
    head = (f"{'scenario':<13}{'horizon':>8}{'sample calls':>13}{'float path':>12}"
            f"{'twin':>8}{'numpy form':>12}{'extra':>9}{'extra/call':>12}  logs")
    print(head)
    print("-" * len(head))
    for name in names:
        sc = get_scenario(name)
        if horizon is not None and horizon < sc.horizon:
            sc = sc.with_(horizon=horizon)

        def run(ref: Reference, sc: Any = sc) -> Any:
            ctl = DFLController(sc.params, sc.gains, ref, sc.policy, sc.w_source)
            return run_sampled(ctl, KinematicPlant(sc.params), sc.initial, sc.u1, sc.p1,
                               sc.horizon, sc.control_period, "kinematic-sampled")

        floats = _Via(sc.reference, sc.reference.sample)
        numpy1 = _Via(sc.reference, _numpy_one_element(sc.reference))
        a, b = run(floats), run(numpy1)
        calls = floats.calls
        twin = (_Via(sc.reference, _baseline_twin(baseline, sc.reference))
                if baseline is not None else None)
        best = _best({"float": partial(run, floats), "numpy": partial(run, numpy1),
                      "twin": partial(run, twin) if twin is not None else None}, repeat)
        t_float, t_twin, t_numpy = best["float"], best["twin"], best["numpy"]
        same = all(np.array_equal(getattr(a, k), getattr(b, k))
                   for k in ("state", "measured", "compensator", "inputs", "reference"))
        extra = t_numpy - t_float
        print(f"{name:<13}{sc.horizon:7g}s{calls:13d}{t_float:12.3f}{t_twin:8.3f}{t_numpy:12.3f}"
              f"{extra / t_float:+8.1%}{extra / calls * 1e6:10.2f}us"
              f"  {'bit-identical' if same else 'DIFFER'}")


def elementary_table(n: int) -> None:
    print(f"\nnumpy vs libm (math) on {n} arguments each: fraction of results that differ,"
          " and the largest difference [ulp]")
    rng = np.random.default_rng(0)
    for fname, lo, hi in (("exp", -60.0, 0.0), ("sin", -10.0, 10.0), ("cos", -10.0, 10.0)):
        x = rng.uniform(lo, hi, n)
        a = getattr(np, fname)(x)
        b = np.array([getattr(math, fname)(v) for v in x.tolist()])
        ulp = np.max(np.abs(a - b) / np.spacing(np.abs(b)))
        print(f"  {fname}: args in [{lo:g}, {hi:g}]  differ {np.mean(a != b):7.2%}"
              f"  max {ulp:.0f} ulp")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--calls", type=int, default=20000, help="instants per kind (20000)")
    p.add_argument("--repeat", type=int, default=5, help="timings per figure, best kept (5)")
    p.add_argument("--scenarios", default=",".join(DEFAULT_SCENARIOS),
                   help=f"comma-separated built-in scenarios (of {', '.join(SCENARIOS)})")
    p.add_argument("--horizon", type=float, default=None, help="shorten the runs to this [s]")
    p.add_argument("--baseline", type=Path, default=None,
                   help="a previous single-file carsim/references.py to time its float path")
    args = p.parse_args(argv)
    baseline = _load_baseline(args.baseline) if args.baseline is not None else None
    print(f"references speed: {platform.node()}, Python {platform.python_version()},"
          f" numpy {np.__version__}")
    kinds_table(args.calls, args.repeat, baseline)
    names = [s for s in args.scenarios.split(",") if s]
    runs_table(names, args.repeat, args.horizon, baseline)
    elementary_table(200_000)
    return 0


if __name__ == "__main__":
    sys.exit(main())
