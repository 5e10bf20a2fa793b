"""carsim.fast.kernels: the plain-float mathematics equals the Python path's bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("numba")

from carsim import flatness, kinematics, law  # noqa: E402
from carsim.controller import coast_inputs, tracking_inputs  # noqa: E402
from carsim.fast import kernels  # noqa: E402
from carsim.fast.reference import reference_arrays  # noqa: E402
from carsim.references import REFERENCES  # noqa: E402
from carsim.scenario import SCENARIOS, get_scenario  # noqa: E402

_EDGE = [0.0, -0.0, 1e-310, -1e-310, 5e-324, 1.0, 3.0, 4.0, 1e308, -1e308, 1e-200, 0.1]


def _pairs(n: int) -> list[tuple[float, float]]:
    rng = np.random.default_rng(7)
    a = np.concatenate([rng.normal(size=n), rng.normal(size=n) * 1e-3,
                        rng.normal(size=n) * 1e150])
    b = np.concatenate([rng.normal(size=n), rng.normal(size=n), rng.normal(size=n) * 1e-160])
    pairs = list(zip(a.tolist(), b.tolist(), strict=True))
    return pairs + [(x, y) for x in _EDGE for y in _EDGE]


def test_hypot_source_is_cpythons() -> None:
    bad = [(x, y) for x, y in _pairs(2000) if kernels.hypot.py_func(x, y) != math.hypot(x, y)]
    assert not bad


def test_hypot_compiled_is_cpythons() -> None:
    bad = [(x, y) for x, y in _pairs(3000) if kernels.hypot(x, y) != math.hypot(x, y)]
    assert not bad
    assert math.isinf(kernels.hypot(math.inf, math.nan))
    assert math.isnan(kernels.hypot(1.0, math.nan))


@pytest.mark.slow
def test_flatness_terms_equal_python_path() -> None:
    """carsim.law (the one source, interpreted and compiled) == the readable forms."""
    rng = np.random.default_rng(11)
    params = kinematics.CarParams()
    L, M = params.L, params.M
    for th, w, u1, p1, b1, b2 in rng.normal(size=(2000, 6)).tolist():
        c, s, tw = math.cos(th), math.sin(th), math.tanh(w)
        e = law.eta1_t(tw, L, M)
        assert e == kinematics.eta1(w, params)
        assert law.beta_t(w, tw, L, M) == kinematics.beta(w, params)
        assert law.z_coordinates_cs(c, s, e, u1, p1) == flatness.z_coordinates(
            th, w, u1, p1, params)
        assert law.drift_terms_cs(c, s, e, u1, p1) == flatness.drift_terms(
            th, w, u1, p1, params)
        r11, r12, r21, r22 = flatness.decoupling_matrix(th, w, u1, params)
        det = r11 * r22 - r12 * r21
        assert tracking_inputs(th, w, u1, b1, b2, params) == (
            (r22 * b1 - r12 * b2) / det, (r11 * b2 - r21 * b1) / det)
        assert coast_inputs(th, b1, b2) == (c * b1 + s * b2, 0.0)
        for compiled, args in ((kernels.eta1_t, (tw, L, M)), (kernels.beta_t, (w, tw, L, M)),
                               (kernels.z_coordinates_cs, (c, s, e, u1, p1)),
                               (kernels.drift_terms_cs, (c, s, e, u1, p1)),
                               (kernels.tracking_inputs_cs, (c, s, e, u1, b1, b2)),
                               (kernels.coast_inputs_cs, (c, s, b1, b2))):
            assert compiled(*args) == compiled.py_func(*args), compiled


def test_the_compiled_law_is_carsim_law() -> None:
    """One source: the compiled law's arithmetic is carsim.law's functions, compiled."""
    for name in law.__all__:
        assert getattr(kernels, name).py_func is getattr(law, name), name


def test_demanded_equals_the_python_controllers() -> None:
    """The compiled ``v - a`` (reference sample + carsim.law) == DFLController.demanded."""
    rng = np.random.default_rng(3)
    for name in SCENARIOS:
        ctrl = get_scenario(name).controller()
        kind, rp, breaks, coef, wrap = reference_arrays(ctrl.reference)
        gains = np.array([*ctrl.gains.x, *ctrl.gains.y])
        L, M = ctrl.params.L, ctrl.params.M
        t0, t1 = ctrl.reference.t_range
        for t, x, y, th, w, u1, p1 in rng.normal(size=(50, 7)).tolist():
            t = abs(t) if math.isinf(t0) else t0 + (t1 - t0) * abs(t) / 4.0 % (t1 - t0)
            want = ctrl.demanded(t, x, y, th, w, u1, p1)
            got = kernels.demanded_cs(kind, rp, breaks, coef, wrap, gains, t, x, y, math.cos(th),
                                      math.sin(th), kernels.eta1_t(math.tanh(w), L, M), u1,
                                      p1)
            assert got == want, (name, t)


@pytest.mark.slow
@pytest.mark.parametrize("ref", [cls.example() for cls in REFERENCES.values()]
                         + [get_scenario(n).reference for n in SCENARIOS], ids=repr)
def test_reference_sample_equals_python(ref: object) -> None:
    kind, p, breaks, coef, wrap = reference_arrays(ref)
    t0, t1 = ref.t_range
    lo, hi = (0.0, 200.0) if math.isinf(t0) else (t0, t1)
    ts = np.concatenate([np.linspace(lo, hi, 3001), [lo, hi]]).tolist()
    for t in ts:
        s = ref.sample(t)
        want = (s.x, s.y, s.vx, s.vy, s.ax, s.ay, s.jx, s.jy)
        assert kernels.ref_sample(kind, p, breaks, coef, wrap, t) == want, t


def test_cache_stamp_covers_every_compiled_source() -> None:
    from pathlib import Path

    from carsim.fast import _cache

    assert kernels.hypot._cache._impl._locator.__class__ in (
        _cache.PackageStampLocator, _cache.UserWidePackageStampLocator)
    names = {name for name, _ in _cache.sources_stamp()} - set(_cache.SHARED_SOURCES)
    assert set(_cache.SHARED_SOURCES) == {"../ackermann.py", "../law.py", "../physics/steps.py",
                                          "../physics/tyres.py", "../vehicle/tyres.py"}
    here = Path(kernels.__file__).parent
    marks = ("import numba", "from numba", "from carsim.fast.jit import",
             "from carsim.fast.plant import", "from carsim.fast.control import",
             "from carsim.fast import kernels")
    uses_numba = {p.name for p in here.glob("*.py")
                  if any(mark in p.read_text() for mark in marks)}
    assert names == uses_numba >= {"control.py", "jit.py", "kernels.py", "kinematic.py",
                                   "loop.py", "mjbind.py", "plant.py", "reference.py"}
