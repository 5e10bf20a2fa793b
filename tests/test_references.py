"""Tests of carsim.references: analytic derivatives, array/scalar agreement, validation."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import carsim.references
from carsim.errors import ConfigurationError
from carsim.references import (
    MIN_WAYPOINTS,
    REFERENCES,
    CircleReference,
    ClosedFormReference,
    FigureEightReference,
    LaneChangeReference,
    ParkingReference,
    Reference,
    RefSample,
    ShuttleReference,
    WaypointReference,
    make_reference,
)
from carsim.references.base import ARRAY, Evaluator

FD_STEP = 1e-4  # [s] central-difference step; all references vary on time scales >= ~1 s
FD_RTOL = 1e-6  # central difference with h=1e-4: O(h^2) truncation, rounding ~eps*|f|/h << 1e-6
# The lane change is C3, not C4: its snap jumps by offset*840/duration^4 at both ends, where the
# central difference of the acceleration is off by |jump| h / 4 = O(h) (3e-5 of the jerk scale).
FD_RTOL_SNAP_JUMP = 1e-4
# sample vs sample_array: one formula, the same operations; only numpy's exp/sin/cos may differ
# from libm's, by <= 1 ulp (benchmarks/references_speed.py: exp differs in ~5% of arguments,
# sin/cos in none on x86-64 numpy 2.4), i.e. <= 2 ulp of a column's largest magnitude; 1e-15
# is about 4.5 ulp of it.
SAMPLE_RTOL = 1e-15
KNOT_DELTA = 1e-7  # [s] distance either side of a knot at which left/right limits are taken
KNOT_RTOL = 1e-5  # jerk changes by ~2*KNOT_DELTA*|snap| between the two sides if continuous
ZERO_SPEED_ATOL = 1e-12  # [m/s] speed at a zero-speed time: rounding of omega*t_k near pi/2
PARKING_CONVERGED = 1e-6  # [m] distance to goal after 100 s: e^(-0.15*100) * 1 m = 3e-7 m

EXPECTED_KINDS = {"parking", "circle", "figure_eight", "lane_change", "waypoints", "shuttle"}
POLYNOMIAL_KINDS = {"lane_change", "waypoints"}  # no exp/sin/cos: both paths give equal bits


def _libm(f: object) -> np.vectorize:
    return np.vectorize(f, otypes=[float])


#: The array path with libm's elementary functions, element by element.
LIBM_ARRAY = Evaluator(_libm(math.exp), _libm(math.sin), _libm(math.cos), ARRAY.clip01,
                       ARRAY.pack)


def _grid(ref: Reference, n: int = 1301) -> np.ndarray:
    """Times covering the interesting part of a reference, FD_STEP inside its range."""
    t0, t1 = ref.t_range
    lo = -10.0 if math.isinf(t0) else t0 + 2 * FD_STEP
    hi = 250.0 if math.isinf(t1) else t1 - 2 * FD_STEP
    return np.linspace(lo, hi, n)


def _as_array(s: RefSample) -> np.ndarray:
    return np.array([[s.x, s.y], [s.vx, s.vy], [s.ax, s.ay], [s.jx, s.jy]])


@pytest.fixture(params=sorted(REFERENCES), name="ref")
def _ref(request: pytest.FixtureRequest) -> Reference:
    return REFERENCES[request.param].example()


# ------------------------------------------------------------------ generic, over the registry


def test_registry_has_every_kind() -> None:
    assert set(REFERENCES) == EXPECTED_KINDS
    for kind, cls in REFERENCES.items():
        assert cls.name == kind
        assert issubclass(cls, Reference)
        assert isinstance(cls.example(), cls)


@pytest.mark.parametrize("order", [1, 2, 3])
def test_derivative_matches_central_difference(ref: Reference, order: int) -> None:
    t = _grid(ref)
    exact = ref.sample_array(t)[:, order, :]
    lower_p = ref.sample_array(t + FD_STEP)[:, order - 1, :]
    lower_m = ref.sample_array(t - FD_STEP)[:, order - 1, :]
    fd = (lower_p - lower_m) / (2 * FD_STEP)
    scale = max(np.max(np.abs(exact)), 1e-300)
    err = np.max(np.abs(fd - exact)) / scale
    rtol = FD_RTOL_SNAP_JUMP if (ref.name, order) == ("lane_change", 3) else FD_RTOL
    assert err < rtol, f"{ref.describe()}: derivative {order} off by {err:.2e} (relative)"


def _bits(a: np.ndarray) -> np.ndarray:
    """The IEEE bit patterns (so that 0.0 and -0.0 differ, and NaN equals itself)."""
    return np.ascontiguousarray(a, dtype=float).view(np.int64)


def test_sample_agrees_with_sample_array(ref: Reference) -> None:
    t = _grid(ref, 501)
    arr = ref.sample_array(t)
    one = np.array([_as_array(ref.sample(float(ti))) for ti in t])
    scale = np.max(np.abs(arr), axis=0, keepdims=True)
    assert np.all(np.abs(arr - one) <= SAMPLE_RTOL * scale)
    if ref.name in POLYNOMIAL_KINDS:
        np.testing.assert_array_equal(_bits(arr), _bits(one))


def test_sample_is_the_array_formula_evaluated_on_floats(ref: Reference) -> None:
    """Row for row, bit for bit: the array path with libm's exp/sin/cos is ``sample``."""
    t = np.r_[_grid(ref, 501), 0.0]
    one = np.array([_as_array(ref.sample(float(ti))) for ti in t])
    if isinstance(ref, ClosedFormReference):
        arr = ref._evaluate(t, LIBM_ARRAY)
    else:
        assert ref.name in POLYNOMIAL_KINDS, f"{ref.name}: not closed form, not polynomial"
        arr = ref.sample_array(t)
    assert arr.shape == (t.shape[0], 4, 2)
    differ = np.flatnonzero(np.any(_bits(arr) != _bits(one), axis=(1, 2)))
    assert differ.size == 0, f"{ref.describe()}: differs at t = {t[differ[:5]].tolist()}"


def test_refsample_is_a_frozen_dataclass() -> None:
    s = RefSample(1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0)
    names = [f.name for f in dataclasses.fields(RefSample)]
    assert names == ["t", "x", "y", "vx", "vy", "ax", "ay", "jx", "jy"]
    assert [getattr(s, n) for n in names] == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]
    assert RefSample(**dict(zip(names, range(1, 10), strict=True))) == s
    assert hash(s) == hash(dataclasses.replace(s))
    assert dataclasses.replace(s, jy=0.0).jy == 0.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.x = 0.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        RefSample(1.0, 2.0)  # type: ignore[call-arg]


def test_public_names_are_exported() -> None:
    for name in carsim.references.__all__:
        assert getattr(carsim.references, name) is not None, name
    assert set(carsim.references.__all__) >= {
        "REFERENCES", "make_reference", "RefSample", "Reference", "MIN_WAYPOINTS",
        *(cls.__name__ for cls in REFERENCES.values())}


def test_sample_returns_plain_floats(ref: Reference) -> None:
    s = ref.sample(1.5)
    assert isinstance(s, RefSample)
    for f in dataclasses.fields(s):
        assert type(getattr(s, f.name)) is float, f.name
    assert s.t == 1.5


def test_sample_array_shape_and_scalar(ref: Reference) -> None:
    t0 = 0.0 if math.isinf(ref.t_range[0]) else ref.t_range[0]
    assert ref.sample_array(np.array([t0, t0 + 1.0, t0 + 2.0])).shape == (3, 4, 2)
    assert ref.sample_array(t0 + 1.0).shape == (1, 4, 2)
    with pytest.raises(ConfigurationError, match="1-D"):
        ref.sample_array(np.zeros((2, 2)) + t0)


def test_describe_is_one_line_naming_the_kind(ref: Reference) -> None:
    text = ref.describe()
    assert text.startswith(ref.name + ":")
    assert "\n" not in text


def test_make_reference_rebuilds_the_example(ref: Reference) -> None:
    params = {f.name: getattr(ref, f.name) for f in dataclasses.fields(ref) if f.init}
    assert make_reference(ref.name, **params) == ref


def test_references_are_frozen(ref: Reference) -> None:
    f = next(f for f in dataclasses.fields(ref) if f.init)
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(ref, f.name, 1.0)
    hash(ref)


# ------------------------------------------------------------------ make_reference


def test_make_reference_unknown_kind_lists_known_kinds() -> None:
    with pytest.raises(ConfigurationError, match="known kinds: .*parking.*circle"):
        make_reference("spiral", R=3.0)


def test_make_reference_names_unknown_parameter() -> None:
    with pytest.raises(ConfigurationError, match="unknown parameter.*radius"):
        make_reference("circle", radius=3.0)


def test_make_reference_names_missing_parameter() -> None:
    with pytest.raises(ConfigurationError, match="missing required parameter.*y0"):
        make_reference("parking", x0=1.0)


def test_make_reference_keeps_defaults() -> None:
    assert make_reference("circle") == CircleReference()
    assert make_reference("parking", x0=1.0, y0=10.0) == ParkingReference.example()


def test_make_reference_waypoints_by_speed() -> None:
    pts = [(0, 0), (1, 0), (2, 1), (3, 1), (4, 0), (5, 0)]
    ref = make_reference("waypoints", points=pts, speed=0.5, end="natural")
    assert ref == WaypointReference.from_waypoints(pts, 0.5, end="natural")
    with pytest.raises(ConfigurationError, match="unknown parameter.*times"):
        make_reference("waypoints", points=pts, speed=0.5, times=list(range(6)))


def test_make_reference_wraps_value_errors() -> None:
    with pytest.raises(ConfigurationError, match="r1"):
        make_reference("parking", x0=1.0, y0=2.0, r1=-1.0)


# ------------------------------------------------------------------ per-reference properties


def test_parking_paper_reference_starts_at_x0_and_converges_to_goal() -> None:
    ref = ParkingReference(x0=1.0, y0=10.0)  # Simulation 4.1
    s0 = ref.sample(0.0)
    assert (s0.x, s0.y) == (1.0, 10.0)
    assert (s0.vx, s0.vy) == pytest.approx((-0.15 * 1.0, -0.20 * 10.0))
    assert ref.goal == (0.0, 0.0)
    s = ref.sample(100.0)
    assert math.hypot(s.x, s.y) < PARKING_CONVERGED
    assert math.hypot(s.vx, s.vy) < PARKING_CONVERGED


def test_parking_with_offset_goal() -> None:
    ref = ParkingReference(x0=-3.0, y0=2.0, x_goal=5.0, y_goal=-1.0, r1=0.5, r2=0.3)
    assert ref.goal == (5.0, -1.0)
    s = ref.sample(0.0)
    assert (s.x, s.y) == (-3.0, 2.0)
    far = ref.sample(200.0)
    assert (far.x, far.y) == pytest.approx((5.0, -1.0), abs=1e-12)


@pytest.mark.parametrize("omega", [0.017, -0.3])
def test_circle_speed_radius_and_sense(omega: float) -> None:
    ref = CircleReference(R=15.0, omega=omega, cx=2.0, cy=-1.0, phase=0.7)
    arr = ref.sample_array(np.linspace(0.0, 400.0, 777))
    pos, vel = arr[:, 0, :] - (2.0, -1.0), arr[:, 1, :]
    np.testing.assert_allclose(np.hypot(*pos.T), 15.0, rtol=1e-14)
    np.testing.assert_allclose(np.hypot(*vel.T), 15.0 * abs(omega), rtol=1e-14)
    assert ref.speed == pytest.approx(15.0 * abs(omega))
    spin = pos[:, 0] * vel[:, 1] - pos[:, 1] * vel[:, 0]
    assert np.all(np.sign(spin) == np.sign(omega))
    s0 = ref.sample(0.0)
    assert (s0.x, s0.y) == pytest.approx((2.0 + 15.0 * math.cos(0.7), -1.0 + 15.0 * math.sin(0.7)))
    assert ref.goal is None


def test_figure_eight_speed_never_zero_and_bounds_tight() -> None:
    ref = FigureEightReference(a=15.0, omega=-0.012)
    period = 2 * math.pi / 0.012
    arr = ref.sample_array(np.linspace(0.0, period, 20001))
    speed = np.hypot(*arr[:, 1, :].T)
    lo, hi = ref.speed_bounds()
    assert lo > 0.0
    assert np.min(speed) >= lo * (1 - 1e-12)
    assert np.max(speed) <= hi * (1 + 1e-12)
    assert np.min(speed) == pytest.approx(lo, rel=1e-6)
    assert np.max(speed) == pytest.approx(hi, rel=1e-6)
    # shape: crossing at the centre, extent [-a, a] x [-a/2, a/2]
    assert np.max(arr[:, 0, 0]) == pytest.approx(15.0)
    assert np.max(arr[:, 0, 1]) == pytest.approx(7.5)
    assert ref.goal is None


def test_lane_change_profile() -> None:
    ref = LaneChangeReference(speed=0.5, offset=3.0, t_change=30.0, duration=12.0, x0=1.0,
                              y0=-2.0)
    before, mid, after = ref.sample(24.0), ref.sample(30.0), ref.sample(36.0)
    assert (before.y, before.vy, before.ay, before.jy) == (-2.0, 0.0, 0.0, 0.0)
    assert (after.y, after.vy, after.ay, after.jy) == (1.0, 0.0, 0.0, 0.0)
    assert mid.y == pytest.approx(-0.5)
    assert mid.vy == pytest.approx(35.0 / 16.0 * 3.0 / 12.0)
    arr = ref.sample_array(np.linspace(0.0, 60.0, 601))
    np.testing.assert_allclose(arr[:, 1, 0], 0.5)
    np.testing.assert_allclose(arr[:, 0, 0], 1.0 + 0.5 * np.linspace(0.0, 60.0, 601))
    assert np.all(np.diff(arr[:, 0, 1]) >= 0.0)  # monotone shift
    assert ref.goal is None


@pytest.mark.parametrize("edge", [24.0, 36.0])
def test_lane_change_jerk_continuous_at_ends(edge: float) -> None:
    ref = LaneChangeReference.example()
    left, right = ref.sample(edge - KNOT_DELTA), ref.sample(edge + KNOT_DELTA)
    jscale = np.max(np.abs(ref.sample_array(np.linspace(24.0, 36.0, 101))[:, 3, 1]))
    assert abs(left.jy - right.jy) < KNOT_RTOL * jscale


def _spline_example() -> tuple[np.ndarray, np.ndarray]:
    times = np.array([0.0, 3.0, 5.0, 9.0, 10.0, 14.0, 18.0, 21.0])
    pts = np.array([[0, 0], [2, 1], [3, 3], [6, 4], [7, 4], [9, 2], [12, 1], [13, 1.5]])
    return times, pts


@pytest.mark.parametrize("start", ["natural", "clamped"])
@pytest.mark.parametrize("end", ["natural", "clamped"])
def test_waypoint_spline_interpolates_and_end_conditions(start: str, end: str) -> None:
    times, pts = _spline_example()
    ref = WaypointReference(times, pts, start=start, end=end)
    got = np.array([[ref.sample(t).x, ref.sample(t).y] for t in times])
    np.testing.assert_allclose(got, pts, atol=1e-12)
    np.testing.assert_allclose(ref.sample_array(times)[:, 0, :], pts, atol=1e-12)
    assert ref.t_range == (0.0, 21.0)
    for t, cond in ((times[0], start), (times[-1], end)):
        s = ref.sample(float(t))
        if cond == "clamped":
            assert max(abs(s.vx), abs(s.vy), abs(s.ax), abs(s.ay)) < 1e-12
        else:
            assert max(abs(s.jx), abs(s.jy)) < 1e-12
    assert ref.goal == ((13.0, 1.5) if end == "clamped" else None)


def test_waypoint_jerk_continuous_across_knots() -> None:
    times, pts = _spline_example()
    ref = WaypointReference(times, pts)
    jscale = np.max(np.abs(ref.sample_array(np.linspace(0.0, 21.0, 2001))[:, 3, :]))
    for knot in times[1:-1]:
        left = _as_array(ref.sample(float(knot) - KNOT_DELTA))
        right = _as_array(ref.sample(float(knot) + KNOT_DELTA))
        assert np.max(np.abs(left - right)) < KNOT_RTOL * jscale, knot


def test_waypoint_from_waypoints_times_by_chord_length() -> None:
    pts = [(0.0, 0.0), (3.0, 4.0), (3.0, 8.0), (6.0, 12.0), (6.0, 13.0), (7.0, 13.0)]
    ref = WaypointReference.from_waypoints(pts, speed=2.0, t0=1.0)
    np.testing.assert_allclose(ref.times, [1.0, 3.5, 5.5, 8.0, 8.5, 9.0])
    assert ref.points[-1] == (7.0, 13.0)


def test_waypoint_sample_outside_range_raises() -> None:
    ref = WaypointReference(*_spline_example())
    for t in (-0.1, 21.1, math.nan):
        with pytest.raises(ConfigurationError, match=r"outside the range \[0, 21\] s"):
            ref.sample(t)
    with pytest.raises(ConfigurationError, match="outside the range"):
        ref.sample_array(np.array([1.0, 22.0]))


def test_shuttle_speed_changes_sign_at_zero_speed_times() -> None:
    ref = ShuttleReference(amplitude=4.0, omega=0.1, x0=1.0, y0=2.0, heading=0.5)
    tz = ref.zero_speed_times(0.0, 200.0)
    expected = [(math.pi / 2 + k * math.pi) / 0.1 for k in range(6)]
    assert tz == pytest.approx(expected)
    direction = np.array([math.cos(0.5), math.sin(0.5)])
    eps = 0.5
    for k, t in enumerate(tz):
        s = ref.sample(t)
        assert math.hypot(s.vx, s.vy) < ZERO_SPEED_ATOL
        assert math.hypot(s.ax, s.ay) == pytest.approx(4.0 * 0.1**2)  # transversal crossing
        before = float(np.dot(_as_array(ref.sample(t - eps))[1], direction))
        after = float(np.dot(_as_array(ref.sample(t + eps))[1], direction))
        assert before * after < 0.0
        assert (before > 0.0) == (k % 2 == 0)  # even k: forward -> reverse
        assert ref.signed_speed(t - eps) == pytest.approx(before)
    # speed is nonzero everywhere else on a dense grid
    t = np.linspace(0.0, 200.0, 4001)
    speed = np.hypot(*ref.sample_array(t)[:, 1, :].T)
    gap = np.min(np.abs(t[:, None] - np.array(tz)[None, :]), axis=1)
    assert np.all(speed[gap > 1.0] > 0.0)
    # straight path: every point lies on the line through (x0, y0) along heading
    pos = ref.sample_array(t)[:, 0, :] - (1.0, 2.0)
    np.testing.assert_allclose(pos[:, 0] * direction[1] - pos[:, 1] * direction[0], 0.0,
                               atol=1e-12)
    assert ref.goal is None


def test_shuttle_zero_speed_times_default_window_and_errors() -> None:
    ref = ShuttleReference.example()
    assert ref.zero_speed_times() == pytest.approx([10 * math.pi, 30 * math.pi])
    assert ref.zero_speed_times(40.0, 50.0) == []
    with pytest.raises(ConfigurationError, match="t_max"):
        ref.zero_speed_times(10.0, 5.0)
    with pytest.raises(ConfigurationError, match="t_min"):
        ref.zero_speed_times(math.nan, 5.0)


# ------------------------------------------------------------------ bad parameters

_FINITE = ["nan", "inf"]

BAD_PARAMETERS = [
    # (class, keyword arguments, regex the message must match)
    (ParkingReference, {"x0": math.nan, "y0": 0.0}, "x0=nan"),
    (ParkingReference, {"x0": 1.0, "y0": math.inf}, "y0=inf"),
    (ParkingReference, {"x0": 1.0, "y0": 0.0, "x_goal": math.nan}, "x_goal"),
    (ParkingReference, {"x0": 1.0, "y0": 0.0, "y_goal": "a"}, "y_goal"),
    (ParkingReference, {"x0": 1.0, "y0": 0.0, "r1": 0.0}, "r1 = 0.0 1/s must be > 0"),
    (ParkingReference, {"x0": 1.0, "y0": 0.0, "r2": -0.2}, "r2 = -0.2 1/s must be > 0"),
    (ParkingReference, {"x0": 1.0, "y0": 0.0, "r2": math.nan}, "r2"),
    (CircleReference, {"R": 0.0}, "R = 0.0 m must be > 0"),
    (CircleReference, {"R": -1.0}, "R = -1.0 m"),
    (CircleReference, {"omega": 0.0}, "omega = 0.0 rad/s must be nonzero"),
    (CircleReference, {"omega": math.inf}, "omega=inf"),
    (CircleReference, {"cx": math.nan}, "cx"),
    (CircleReference, {"cy": None}, "cy"),
    (CircleReference, {"phase": math.nan}, "phase"),
    (FigureEightReference, {"a": 0.0, "omega": 0.1}, "a = 0.0 m must be > 0"),
    (FigureEightReference, {"a": 1.0, "omega": 0.0}, "omega = 0.0 rad/s must be nonzero"),
    (FigureEightReference, {"a": math.nan, "omega": 0.1}, "a=nan"),
    (FigureEightReference, {"a": 1.0, "omega": 0.1, "cx": math.inf}, "cx"),
    (FigureEightReference, {"a": 1.0, "omega": 0.1, "cy": math.nan}, "cy"),
    (LaneChangeReference, {"speed": 0.0, "offset": 1.0, "t_change": 5.0, "duration": 2.0},
     "speed = 0.0 m/s must be nonzero"),
    (LaneChangeReference, {"speed": 1.0, "offset": 1.0, "t_change": 5.0, "duration": 0.0},
     "duration = 0.0 s must be > 0"),
    (LaneChangeReference, {"speed": 1.0, "offset": 1.0, "t_change": 5.0, "duration": -2.0},
     "duration = -2.0 s"),
    (LaneChangeReference, {"speed": 1.0, "offset": math.nan, "t_change": 5.0, "duration": 2.0},
     "offset=nan"),
    (LaneChangeReference, {"speed": 1.0, "offset": 1.0, "t_change": math.inf, "duration": 2.0},
     "t_change=inf"),
    (LaneChangeReference,
     {"speed": 1.0, "offset": 1.0, "t_change": 5.0, "duration": 2.0, "x0": math.nan}, "x0"),
    (LaneChangeReference,
     {"speed": 1.0, "offset": 1.0, "t_change": 5.0, "duration": 2.0, "y0": math.nan}, "y0"),
    (ShuttleReference, {"amplitude": 0.0}, "amplitude = 0.0 m must be > 0"),
    (ShuttleReference, {"omega": -0.1}, "omega = -0.1 rad/s must be > 0"),
    (ShuttleReference, {"omega": 0.0}, "omega = 0.0 rad/s"),
    (ShuttleReference, {"heading": math.nan}, "heading"),
    (ShuttleReference, {"x0": math.inf}, "x0"),
    (ShuttleReference, {"y0": math.nan}, "y0"),
]


@pytest.mark.parametrize(("cls", "kwargs", "match"), BAD_PARAMETERS,
                         ids=[f"{c.name}-{m}" for c, _, m in BAD_PARAMETERS])
def test_bad_parameter_raises(cls: type[Reference], kwargs: dict, match: str) -> None:
    with pytest.raises(ConfigurationError, match=match):
        cls(**kwargs)


_T, _P = _spline_example()

BAD_WAYPOINTS = [
    ({"times": _T[:5], "points": _P[:5]}, "needs at least 6 points"),
    ({"times": _T[::-1], "points": _P}, "times must be strictly increasing"),
    ({"times": np.r_[_T[:3], _T[2], _T[4:]], "points": _P}, r"times\[2\] = 5.0 s and times\[3\]"),
    ({"times": np.r_[_T[:3], math.nan, _T[4:]], "points": _P}, r"times must be finite.*\[3\]"),
    ({"times": _T, "points": np.r_[_P[:6], [[math.nan, 0.0]], _P[7:]]},
     r"points must be finite.*\[6\]"),
    ({"times": _T, "points": _P[:, :1]}, r"points must have shape \(N, 2\)"),
    ({"times": _T, "points": _P[:7]}, "times has 8 entries but points has 7"),
    ({"times": _T.reshape(2, 4), "points": _P}, "times must be 1-D"),
    ({"times": ["a"] * 8, "points": _P}, "times must be"),
    ({"times": _T, "points": _P, "start": "free"}, "start = 'free' is not an end condition"),
    ({"times": _T, "points": _P, "end": "periodic"}, "end = 'periodic'"),
]


@pytest.mark.parametrize(("kwargs", "match"), BAD_WAYPOINTS,
                         ids=[m for _, m in BAD_WAYPOINTS])
def test_bad_waypoints_raise(kwargs: dict, match: str) -> None:
    with pytest.raises(ConfigurationError, match=match):
        WaypointReference(**kwargs)


def test_minimum_waypoints_is_six() -> None:
    assert MIN_WAYPOINTS == 6
    WaypointReference(_T[:6], _P[:6])  # exactly enough


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"speed": 0.0}, "speed = 0.0 m/s must be > 0"),
    ({"speed": math.nan}, "speed=nan"),
    ({"speed": 1.0, "t0": math.inf}, "t0=inf"),
    ({"speed": 1.0, "points": _P[:4]}, "needs at least 6 points"),
    ({"speed": 1.0, "points": np.r_[_P[:3], _P[2:3], _P[3:]]},
     r"points\[2\] and points\[3\] are both"),
])
def test_bad_from_waypoints_raise(kwargs: dict, match: str) -> None:
    kwargs = {"points": _P, **kwargs}
    with pytest.raises(ConfigurationError, match=match):
        WaypointReference.from_waypoints(**kwargs)


def test_waypoints_are_the_points_a_reference_passes_through() -> None:
    from carsim.references import REFERENCES
    from carsim.sweep.timescale import TimeScaledReference

    for name, cls in REFERENCES.items():
        ref = cls.example()
        if name == "waypoints":
            assert ref.waypoints == ref.points and len(ref.waypoints) >= 2
        else:
            assert ref.waypoints is None, name
    spline = REFERENCES["waypoints"].example()
    assert TimeScaledReference(spline, 2.0).waypoints == spline.points
