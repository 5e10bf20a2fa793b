"""Boundary search: where a predicate of a run changes, found by refinement, not a grid.

A sweep with ``mode = "boundary"`` names a predicate of one run (``predicate = {metric =
"max_trajectory_distance", below = 0.02}``: inside while the metric is at most 0.02;
``{outcome = "physics", equals = "converged"}``; a failed run is outside) and, in its
``[boundary]`` table, the axes searched and the resolution along each::

    [boundary]
    axes = ["speed_scale"]               # searched; every other axis is a grid
    resolution = {speed_scale = 0.05}    # a ratio for a logspace axis, else the axis's unit

The values of a searched axis are its coarse grid, refined by halving down to ``resolution``;
or, with ``coarse = {AXIS = K}`` in place of its resolution, they are the grid searched (the
boundary is found to one step of it, on its own values) and every K-th of them, with the
last, is the coarse grid. Per combination of the other axes, every coarse cell (a segment
between neighbouring values on one axis, a rectangle on two, a box on three) whose corners
disagree is split in halves along each axis across which they disagree (some edge along it
has corners on both sides) and that is still wider than its resolution, until none is:
along one axis that is bracketing and bisection, over two a quadtree (split only across the
boundary, so a boundary parallel to an axis costs no refinement along it).
The boundary is the set of finest cells whose corners disagree: each is at the resolution
across the boundary, and may be wider along it.

Warm start (``warm_start = true``: one searched axis given by ``coarse``): the combinations
are searched one after another along a path through their grid on which each is a
neighbour of the one before (a boustrophedon). The first is bracketed and bisected from its
coarse grid; each next one starts from what its solved neighbours found: the crossings of
its solved grid neighbours, and ``a + b - c`` for every solved parallelogram of neighbours
(the change along one other axis carried to the next), their median verified first (its two
grid points), then the other predictions inside what is left, then galloping outwards
(2, 4, 8, ... grid steps: doubling with each point on that side) until the labels change,
then bisection. It assumes one crossing per combination; a prediction that is wrong costs
runs, never a wrong crossing, and labels that contradict one crossing fall back to the
coarse grid and bisection.

Assumption: the boundary is connected at the coarse grid's resolution, i.e. every coarse
cell it crosses has corners that disagree. A cell whose corners agree is not refined; where a
point evaluated for a neighbour's refinement (on their shared face) disagrees with such a
cell's corners, the assumption has failed there: the cell is reported
(:attr:`Search.hidden`) and refined too. Along one axis no such witness exists (neighbouring
segments share only corners): two crossings inside one coarse segment go unseen.

The proposals are a pure function of the labels of points already proposed (never of other
stored rows, nor of the order runs finish in), so a search resumed from its store, or run on
another backend, proposes the same points in the same order and finds the same boundary.
Positions are exact fractions of the coarse grid's index, the value of a position between
coarse values interpolated (geometrically along a logspace axis); along an axis given by
``coarse``, positions are indices of its values (a cell is halved at the grid point below its
middle), so every evaluated point is a point of the grid.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

from carsim.errors import ConfigurationError

#: Comparisons of a predicate on a metric (inside when ``value <= below`` / ``>= above``:
#: the tolerance convention of the metrics) and on an outcome.
METRIC_OPS = ("below", "above")
OUTCOME_OPS = ("equals",)
#: Most refinement rounds of one search (each halves the finest cells; 40 halvings of a
#: coarse cell is below any float's resolution, so a search never needs more); a warm
#: start searches its combinations one after another: this many rounds per combination.
MAX_ROUNDS = 60
#: A cell is at the resolution when its width is at most the resolution times this: the
#: interpolated values of dyadic positions carry float rounding (0.3 + 4e-17).
RESOLUTION_SLACK = 1.0 + 1e-9

Position = tuple[Fraction, ...]
Cell = tuple[tuple[Fraction, Fraction], ...]


@dataclass(frozen=True)
class Predicate:
    """What a run must satisfy to be inside.

    Attributes
    ----------
    column : str
        Row column judged: a metric (``max_trajectory_distance``) or an outcome column
        (``outcome_physics``).
    op : str
        ``below`` / ``above`` (a metric, bounds included) or ``equals`` (an outcome).
    value : float or str
        The bound (in the metric's unit) or the outcome (``converged``).
    """

    column: str
    op: str
    value: float | str

    def inside(self, row: Mapping[str, Any]) -> bool:
        """Whether ``row`` is inside; a failed run, or one without the column, is outside."""
        if row.get("status") == "failed" and self.op != "equals":
            return False
        v = row.get(self.column)
        if self.op == "equals":
            return v == self.value
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            return False
        bound = float(self.value)
        return float(v) <= bound if self.op == "below" else float(v) >= bound

    def describe(self) -> str:
        """``max_trajectory_distance <= 0.02``, ``outcome_physics == converged``."""
        sign = {"below": "<=", "above": ">=", "equals": "=="}[self.op]
        return f"{self.column} {sign} {self.value:g}" if isinstance(self.value, float) \
            else f"{self.column} {sign} {self.value}"

    def as_doc(self) -> dict[str, Any]:
        return {"column": self.column, "op": self.op, "value": self.value}


@dataclass(frozen=True)
class SearchSpec:
    """The ``predicate`` and ``[boundary]`` table of a boundary sweep.

    Attributes
    ----------
    predicate : Predicate
    axes : tuple of str
        Keys of the searched axes, in the sweep's axis order.
    resolution : dict of str to float
        Finest cell width per searched axis refined by halving (a ratio ``hi / lo - 1``
        along a logspace axis).
    coarse : dict of str to int
        Per searched axis searched on its own values: the coarse grid's stride (every K-th
        value, and the last).
    warm_start : bool
        Start each combination from its solved neighbours' crossings (one searched axis).
    """

    predicate: Predicate
    axes: tuple[str, ...]
    resolution: dict[str, float] = field(default_factory=dict)
    coarse: dict[str, int] = field(default_factory=dict)
    warm_start: bool = False


def parse_predicate(raw: Any, where: str, metric_names: Iterable[str]) -> Predicate:
    """A :class:`Predicate` from its TOML table (see the module docstring)."""
    w = f"{where}: predicate"
    if not isinstance(raw, dict):
        raise ConfigurationError(f"{w} must be a table, e.g. {{metric ="
                                 ' "max_trajectory_distance", below = 0.02}')
    if ("metric" in raw) == ("outcome" in raw):
        raise ConfigurationError(f"{w}: give exactly one of metric = NAME or outcome = PLANT")
    if "metric" in raw:
        ops = [k for k in METRIC_OPS if k in raw]
        extra = sorted(set(raw) - {"metric", *METRIC_OPS})
        if len(ops) != 1 or extra:
            raise ConfigurationError(f"{w}: a metric takes exactly one of below = X or above = X"
                                     f" (got {', '.join(sorted(raw))})")
        name = raw["metric"]
        known = set(metric_names)
        if name not in known:
            raise ConfigurationError(f"{w}: unknown metric {name!r}; known: "
                                     f"{', '.join(sorted(known))}")
        v = raw[ops[0]]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ConfigurationError(f"{w}: {ops[0]} = {v!r} must be a finite number")
        return Predicate(name, ops[0], float(v))
    extra = sorted(set(raw) - {"outcome", *OUTCOME_OPS})
    if "equals" not in raw or extra:
        raise ConfigurationError(f"{w}: an outcome takes equals = OUTCOME, e.g. {{outcome ="
                                 ' "physics", equals = "converged"}')
    plant, value = raw["outcome"], raw["equals"]
    if not isinstance(plant, str) or not isinstance(value, str):
        raise ConfigurationError(f"{w}: outcome and equals must be strings (a plant name and"
                                 " an outcome such as converged)")
    return Predicate(f"outcome_{plant}", "equals", value)


def parse_search(raw: Any, where: str, axes: Sequence[Any], predicate: Predicate) -> SearchSpec:
    """The :class:`SearchSpec` of a ``[boundary]`` table (see the module docstring).

    ``axes``: the sweep's :class:`~carsim.sweep.spec.Axis` objects (their keys, values, log).
    """
    w = f"{where} [boundary]"
    if not isinstance(raw, dict):
        raise ConfigurationError(f"{where}: mode = 'boundary' needs a [boundary] table with"
                                 " axes = [...] and resolution = {AXIS = WIDTH} (or coarse ="
                                 " {AXIS = STRIDE})")
    extra = sorted(set(raw) - {"axes", "resolution", "coarse", "warm_start"})
    if extra:
        raise ConfigurationError(f"{w}: unknown key(s) {', '.join(extra)}; use axes,"
                                 " resolution, coarse, warm_start")
    names = raw.get("axes")
    by_key = {a.key: a for a in axes}
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise ConfigurationError(f"{w}: axes must be a non-empty list of swept keys")
    unknown = [n for n in names if n not in by_key]
    if unknown:
        raise ConfigurationError(f"{w}: {', '.join(map(repr, unknown))} not swept; searched axes"
                                 f" are some of {', '.join(by_key)}")
    if len(set(names)) != len(names):
        raise ConfigurationError(f"{w}: an axis is listed twice in axes")
    res, strides = raw.get("resolution", {}), raw.get("coarse", {})
    if (not isinstance(res, dict) or not isinstance(strides, dict) or set(res) & set(strides)
            or set(res) | set(strides) != set(names)):
        raise ConfigurationError(f"{w}: resolution must give one width per searched axis"
                                 f" ({', '.join(names)}), or coarse its stride on the axis's"
                                 f" own grid, e.g. resolution = {{{names[0]} = 0.1}}")
    out: dict[str, float] = {}
    coarse: dict[str, int] = {}
    for n in names:
        a = by_key[n]
        vals = a.values
        if a.vector is not None or vals is None or len(vals) < 2 or not all(
                isinstance(x, int | float) and not isinstance(x, bool) for x in vals):
            raise ConfigurationError(f"{w}: searched axis {n!r} needs two or more numbers (its"
                                     " coarse grid), without vector")
        if any(b <= a_ for a_, b in itertools.pairwise(vals)):
            raise ConfigurationError(f"{w}: the values of {n!r} must increase")
        if n in strides:
            k = strides[n]
            if isinstance(k, bool) or not isinstance(k, int) or k < 1:
                raise ConfigurationError(f"{w}: coarse {n} = {k!r} must be a whole number >= 1"
                                         " (every K-th value is the coarse grid)")
            coarse[n] = k
            continue
        v = res[n]
        if isinstance(v, bool) or not isinstance(v, int | float) or not v > 0:
            raise ConfigurationError(f"{w}: resolution {n} = {v!r} must be a number > 0")
        out[n] = float(v)
    warm = raw.get("warm_start", False)
    if not isinstance(warm, bool):
        raise ConfigurationError(f"{w}: warm_start must be true or false")
    if warm and (len(names) != 1 or names[0] not in coarse):
        raise ConfigurationError(f"{w}: warm_start needs one searched axis given by coarse ="
                                 " {AXIS = STRIDE} (it predicts crossings on that axis's grid)")
    ordered = tuple(a.key for a in axes if a.key in set(names))
    return SearchSpec(predicate, ordered, out, coarse, warm)


@dataclass(frozen=True)
class Lattice:
    """The coarse grid of the searched axes and the value of any position between.

    Attributes
    ----------
    keys : tuple of str
    values : tuple of tuple of float
        Coarse values per searched axis, increasing (with a stride: the whole grid).
    log : tuple of bool
        Interpolate geometrically (a logspace axis).
    resolution : tuple of float
        Finest width per axis (with a stride: the grid's widest step, as stated).
    stride : tuple of int
        Per axis, 0: refined by halving to ``resolution``; K: searched on ``values`` themselves
        (positions are indices), every K-th value and the last the coarse grid. Empty: all 0.
    warm_shape : tuple of int or None
        With a warm start: the number of values of each other axis (the combinations' grid,
        in run order).
    """

    keys: tuple[str, ...]
    values: tuple[tuple[float, ...], ...]
    log: tuple[bool, ...]
    resolution: tuple[float, ...]
    stride: tuple[int, ...] = ()
    warm_shape: tuple[int, ...] | None = None

    def on_grid(self, j: int) -> bool:
        """Whether axis ``j`` is searched on its own values (positions are indices)."""
        return bool(self.stride) and self.stride[j] > 0

    def value(self, j: int, p: Fraction) -> float:
        """The coordinate along searched axis ``j`` at position ``p`` (an index fraction)."""
        vals = self.values[j]
        i = min(math.floor(p), len(vals) - 2)
        t = p - i
        if t == 0:
            return float(vals[i])
        if t == 1:
            return float(vals[i + 1])
        a, b = float(vals[i]), float(vals[i + 1])
        if self.log[j]:
            return a * (b / a) ** float(t)
        return a + float(t) * (b - a)

    def too_wide(self, j: int, lo: Fraction, hi: Fraction) -> bool:
        if self.on_grid(j):
            return hi - lo > 1
        a, b = self.value(j, lo), self.value(j, hi)
        width = b / a - 1.0 if self.log[j] else b - a
        return width > self.resolution[j] * RESOLUTION_SLACK

    def mid(self, j: int, lo: Fraction, hi: Fraction) -> Fraction:
        """Where a cell ``lo .. hi`` along axis ``j`` is halved."""
        return Fraction(math.floor((lo + hi) / 2)) if self.on_grid(j) else (lo + hi) / 2

    def coarse_positions(self, j: int) -> list[Fraction]:
        n = len(self.values[j])
        if not self.on_grid(j):
            return [Fraction(i) for i in range(n)]
        out = [Fraction(i) for i in range(0, n, self.stride[j])]
        return out if out[-1] == n - 1 else [*out, Fraction(n - 1)]

    def coarse_cells(self) -> list[Cell]:
        spans = [list(itertools.pairwise(self.coarse_positions(j)))
                 for j in range(len(self.keys))]
        return [tuple(c) for c in itertools.product(*spans)]


def grid_step(values: Sequence[float], log: bool) -> float:
    """The widest step of a grid: ``hi / lo - 1`` on a logspace axis, else ``hi - lo``."""
    return max(b / a - 1.0 if log else b - a for a, b in itertools.pairwise(values))


def build_lattice(search: SearchSpec, axes: Sequence[Any]) -> Lattice:
    """The :class:`Lattice` of a boundary sweep (``axes``: its
    :class:`~carsim.sweep.spec.Axis` objects)."""
    by_key = {a.key: a for a in axes}
    keys = search.axes
    values = tuple(tuple(float(v) for v in by_key[k].values or ()) for k in keys)
    log = tuple(bool(by_key[k].log) for k in keys)
    res = tuple(grid_step(v, lg) if k in search.coarse else search.resolution[k]
                for k, v, lg in zip(keys, values, log, strict=True))
    shape = (tuple(len(a.values or ()) for a in axes if a.key not in keys)
             if search.warm_start else None)
    return Lattice(keys, values, log, res, tuple(search.coarse.get(k, 0) for k in keys), shape)


def corners(cell: Cell) -> list[Position]:
    return [tuple(c) for c in itertools.product(*cell)]


def _disagreeing_axes(labels: Sequence[bool], d: int) -> list[int]:
    """The axes along which some edge of a cell has corners that disagree (``labels`` in
    :func:`corners` order: the bit ``d - 1 - j`` of a corner's index is its side along j)."""
    out = []
    for j in range(d):
        bit = 1 << (d - 1 - j)
        if any(labels[c] != labels[c | bit] for c in range(len(labels)) if not c & bit):
            out.append(j)
    return out


def _inside_box(p: Position, cell: Cell) -> bool:
    return all(lo <= x <= hi for x, (lo, hi) in zip(p, cell, strict=True))


@dataclass(frozen=True)
class Found:
    """One finest cell of the boundary (or a coarse cell that hid one).

    Attributes
    ----------
    group : int
        Index of the combination of the other axes.
    cell : Cell
        Position bounds per searched axis.
    inside : tuple of bool
        Labels of the cell's corners (in :func:`corners` order).
    hidden : bool
        The cell's corners agree but a point on it does not (the assumption failed).
    coarse : Cell
        The coarse cell it lies in.
    """

    group: int
    cell: Cell
    inside: tuple[bool, ...]
    hidden: bool
    coarse: Cell


@dataclass
class Plan:
    """One replay of the refinement over the labels known so far.

    Attributes
    ----------
    pending : list of (int, Position)
        Points to evaluate next, in proposal order (empty: the search is done).
    cells : list of Found
        The boundary cells found (complete once ``pending`` is empty).
    hidden : list of Found
        Coarse cells whose corners agree but whose refinement does not.
    """

    pending: list[tuple[int, Position]]
    cells: list[Found]
    hidden: list[Found]


def plan(lattice: Lattice, groups: int,
         labels: Mapping[tuple[int, Position], bool]) -> Plan:
    """Replay the refinement of every group over ``labels``: the points still to evaluate
    and the boundary cells so far.

    ``labels[(group, position)]``: whether that evaluated point is inside. Pure: the same
    labels give the same plan.
    """
    if lattice.warm_shape is not None:
        return _plan_warm(lattice, groups, labels)
    by_group: dict[int, list[Position]] = {}
    for g, p in labels:
        by_group.setdefault(g, []).append(p)
    pending: dict[tuple[int, Position], None] = {}
    cells: list[Found] = []
    hidden: list[Found] = []
    for g in range(groups):
        todo, found, hid = _plan_group(lattice, g, labels, by_group.get(g, []))
        pending.update(dict.fromkeys(todo))
        cells += found
        hidden += hid
    return Plan(list(pending), cells, hidden)


def _plan_group(lattice: Lattice, g: int, labels: Mapping[tuple[int, Position], bool],
                known: Sequence[Position]) -> tuple[list[tuple[int, Position]], list[Found],
                                                    list[Found]]:
    """The refinement of group ``g`` from its coarse grid: pending points, boundary cells,
    coarse cells that hid a boundary (``known``: the group's evaluated positions)."""
    pending: dict[tuple[int, Position], None] = {}
    cells: list[Found] = []
    hidden: list[Found] = []
    stack = [(c, c) for c in reversed(lattice.coarse_cells())]
    while stack:
        cell, coarse = stack.pop()
        cs = corners(cell)
        missing = [(g, p) for p in cs if (g, p) not in labels]
        if missing:
            pending.update(dict.fromkeys(missing))
            continue
        lab = tuple(labels[(g, p)] for p in cs)
        mixed = len(set(lab)) > 1
        hides = not mixed and any(labels[(g, p)] != lab[0] for p in known
                                  if _inside_box(p, cell))
        if hides and cell == coarse:
            hidden.append(Found(g, cell, lab, True, coarse))
        if not (mixed or hides):
            continue
        across = _disagreeing_axes(lab, len(cell)) if mixed else range(len(cell))
        split = [j for j in across if lattice.too_wide(j, *cell[j])]
        if not split:
            cells.append(Found(g, cell, lab, hides, coarse))
            continue
        halves = []
        for j, (lo, hi) in enumerate(cell):
            mid = lattice.mid(j, lo, hi)
            halves.append([(lo, mid), (mid, hi)] if j in split else [(lo, hi)])
        children = [tuple(c) for c in itertools.product(*halves)]
        stack.extend((c, coarse) for c in reversed(children))
    return list(pending), cells, hidden


#: A crossing along a warm-started axis: the lower grid index of its bracket, and the label
#: there (True: inside below the crossing).
Crossing = tuple[int, bool]


def snake(shape: Sequence[int]) -> list[tuple[int, ...]]:
    """Every index of a grid of ``shape``, each a neighbour of the one before (the last axis
    runs back and forth, and so on outwards)."""
    if not shape:
        return [()]
    inner = snake(shape[1:])
    out: list[tuple[int, ...]] = []
    for i in range(shape[0]):
        out += [(i, *t) for t in (inner if i % 2 == 0 else inner[::-1])]
    return out


def _ravel(idx: Sequence[int], shape: Sequence[int]) -> int:
    g = 0
    for i, n in zip(idx, shape, strict=True):
        g = g * n + i
    return g


def warm_hints(idx: tuple[int, ...], solved: Mapping[tuple[int, ...], list[Crossing]],
               n: int) -> list[Crossing]:
    """The crossings predicted for combination ``idx`` from the solved ones (``n`` values on
    the searched axis): each solved grid neighbour's (one crossing), and ``a + b - c`` for
    each parallelogram of solved neighbours ``a = idx - s e_i``, ``b = idx - t e_k``,
    ``c = idx - s e_i - t e_k`` whose crossings go the same way."""
    def one(k: tuple[int, ...]) -> Crossing | None:
        got = solved.get(k)
        return got[0] if got is not None and len(got) == 1 else None

    def shift(k: tuple[int, ...], axis: int, by: int) -> tuple[int, ...]:
        return tuple(v + by if i == axis else v for i, v in enumerate(k))

    out: list[Crossing] = []
    for a in range(len(idx)):
        for s in (-1, 1):
            c = one(shift(idx, a, s))
            if c is not None:
                out.append(c)
    for a, b in itertools.combinations(range(len(idx)), 2):
        for s, t in itertools.product((-1, 1), repeat=2):
            ca, cb = one(shift(idx, a, s)), one(shift(idx, b, t))
            cc = one(shift(shift(idx, a, s), b, t))
            if ca and cb and cc and ca[1] == cb[1] == cc[1]:
                out.append((min(max(ca[0] + cb[0] - cc[0], 0), n - 2), ca[1]))
    return out


class _PendingError(Exception):
    """A warm-started group's replay reached a point not evaluated yet."""

    def __init__(self, points: list[int]) -> None:
        super().__init__(points)
        self.points = points


def warm_group(n: int, hints: Sequence[Crossing], labels: Mapping[int, bool]) -> Crossing | None:
    """Replay the warm-started search of one combination over its ``labels`` (grid index to
    inside): its crossing, or None where the labels contradict one crossing (search it from
    the coarse grid). Raises :class:`_PendingError` with the next indices to evaluate."""
    seen: dict[int, bool] = {}

    def probe(ks: Iterable[int]) -> None:
        new = [k for k in dict.fromkeys(ks) if k not in seen]
        missing = [k for k in new if k not in labels]
        if missing:
            raise _PendingError(missing)
        seen.update({k: labels[k] for k in new})

    hs = sorted(set(hints))
    first, d = hs[len(hs) // 2]

    def bracket() -> tuple[int | None, int | None]:
        below = [k for k, v in seen.items() if v == d]
        beyond = [k for k, v in seen.items() if v != d]
        return max(below) if below else None, min(beyond) if beyond else None

    probe([first, first + 1])
    tried = {first}
    while True:
        lo, hi = bracket()
        if lo is not None and hi is not None and hi - lo == 1:
            return lo, d
        if lo is not None and hi is not None and lo > hi:
            return None
        if lo is not None and hi is not None:
            ref = (lo + hi) / 2
        else:  # the first probe evaluated two points: one end is known
            ref = float(lo if lo is not None else hi or 0)
        cand = [e for e, dd in hs if dd == d and e not in tried
                and (lo is None or e >= lo) and (hi is None or e + 1 <= hi)]
        if not cand:
            break
        e = min(cand, key=lambda e: (abs(e + 0.5 - ref), e))
        tried.add(e)
        probe([e, e + 1])
    while True:  # gallop outwards: doubling steps beyond the farthest point so far
        lo, hi = bracket()
        if lo is not None and hi is not None:
            break
        if lo is None:
            assert hi is not None
            if hi == 0:
                return None
            probe([max(hi - 2 ** (sum(v != d for v in seen.values()) - 1), 0)])
        else:
            if lo == n - 1:
                return None
            probe([min(lo + 2 ** (sum(v == d for v in seen.values()) - 1), n - 1)])
    while True:
        lo, hi = bracket()
        assert lo is not None and hi is not None
        if lo > hi:
            return None
        if hi - lo == 1:
            return lo, d
        probe([(lo + hi) // 2])


def _plan_warm(lattice: Lattice, groups: int,
               labels: Mapping[tuple[int, Position], bool]) -> Plan:
    """:func:`plan` with a warm start: the combinations one after another along
    :func:`snake`, each from its solved neighbours' crossings (:func:`warm_hints`)."""
    shape = lattice.warm_shape
    assert shape is not None and len(lattice.keys) == 1
    if math.prod(shape) != groups:
        raise ValueError(f"warm start over {shape} combinations, but {groups} groups")
    n = len(lattice.values[0])
    coarse = lattice.coarse_positions(0)
    by_group: dict[int, dict[int, bool]] = {}
    for (g, p), v in labels.items():
        by_group.setdefault(g, {})[int(p[0])] = v
    cells: list[Found] = []
    hidden: list[Found] = []
    solved: dict[tuple[int, ...], list[Crossing]] = {}
    for idx in snake(shape):
        g = _ravel(idx, shape)
        own = by_group.get(g, {})
        hints = warm_hints(idx, solved, n)
        found: Crossing | None = None
        if hints:
            try:
                found = warm_group(n, hints, own)
            except _PendingError as p:
                return Plan([(g, (Fraction(k),)) for k in p.points], cells, hidden)
        if found is None:
            todo, fc, fh = _plan_group(lattice, g, labels,
                                       [(Fraction(k),) for k in own])
            cells += fc
            hidden += fh
            if todo:
                return Plan(todo, cells, hidden)
            solved[idx] = [(int(f.cell[0][0]), f.inside[0]) for f in fc]
            continue
        e, d = found
        lo = max(c for c in coarse if c <= e)
        cell: Cell = ((Fraction(e), Fraction(e + 1)),)
        cells.append(Found(g, cell, (d, not d), False, ((lo, min(c for c in coarse if c > e)),)))
        solved[idx] = [found]
    return Plan([], cells, hidden)


def predict(lattice: Lattice, labels: Mapping[tuple[int, Position], bool], group: int,
            coords: Sequence[float]) -> bool | None:
    """Whether a point of ``group`` at ``coords`` (one value per searched axis) is inside,
    as the finished search over ``labels`` says: the label of the refined cell that holds
    it when that cell's corners agree; None in a boundary cell or outside the coarse grid.
    A warm-started search: the side of the group's one crossing it is on.
    """
    if lattice.warm_shape is not None:
        return _predict_warm(lattice, labels, group, coords[0])
    cell_: list[tuple[Fraction, Fraction]] = []
    for j, x in enumerate(coords):
        vals = lattice.values[j]
        if not vals[0] <= x <= vals[-1]:
            return None
        cps = lattice.coarse_positions(j)
        i = max(k for k in range(len(cps) - 1) if lattice.value(j, cps[k]) <= x)
        cell_.append((cps[i], cps[i + 1]))
    cell: Cell = tuple(cell_)
    known = [(p, v) for (g, p), v in labels.items() if g == group]
    while True:
        cs = corners(cell)
        if any((group, p) not in labels for p in cs):
            return None
        lab = tuple(labels[(group, p)] for p in cs)
        mixed = len(set(lab)) > 1
        if not mixed and not any(v != lab[0] for p, v in known if _inside_box(p, cell)):
            return lab[0]
        across = _disagreeing_axes(lab, len(cell)) if mixed else range(len(cell))
        split = [j for j in across if lattice.too_wide(j, *cell[j])]
        if not split:
            return None
        nxt = []
        for j, (lo, hi) in enumerate(cell):
            mid = lattice.mid(j, lo, hi)
            if j in split:
                nxt.append((lo, mid) if coords[j] <= lattice.value(j, mid) else (mid, hi))
            else:
                nxt.append((lo, hi))
        cell = tuple(nxt)


def _predict_warm(lattice: Lattice, labels: Mapping[tuple[int, Position], bool], group: int,
                  x: float) -> bool | None:
    """:func:`predict` of a warm-started search: the side of the group's one crossing (or,
    without one, the label its evaluated points share)."""
    assert lattice.warm_shape is not None
    vals = lattice.values[0]
    if not vals[0] <= x <= vals[-1]:
        return None
    found = [f for f in plan(lattice, math.prod(lattice.warm_shape), labels).cells
             if f.group == group]
    if not found:
        own = {v for (g, _), v in labels.items() if g == group}
        return own.pop() if len(own) == 1 else None
    if len(found) > 1:
        return None
    (lo, hi), = found[0].cell
    d = found[0].inside[0]
    if x <= lattice.value(0, lo):
        return d
    return (not d) if x >= lattice.value(0, hi) else None


@dataclass
class Search:
    """A finished (or stopped) search.

    Attributes
    ----------
    order : list of (int, Position)
        Every point proposed, in proposal order (its index in the sweep).
    labels : dict
        Inside or not, per evaluated point.
    cells, hidden : list of Found
        See :class:`Plan`.
    rounds : int
        Rounds of proposals.
    complete : bool
        False when points are still pending (runs lost, or the round limit).
    """

    order: list[tuple[int, Position]]
    labels: dict[tuple[int, Position], bool]
    cells: list[Found]
    hidden: list[Found]
    rounds: int
    complete: bool


def search(lattice: Lattice, groups: int,
           evaluate: Callable[[list[tuple[int, int, Position]]],
                              Mapping[tuple[int, Position], bool]]) -> Search:
    """Run the refinement to the end.

    ``evaluate(points)`` gets one round's ``(index, group, position)`` and returns the labels
    of those it could evaluate (stored or run now); a point it leaves out is retried once
    in the next plan and, left out again, ends the search incomplete.
    """
    order: list[tuple[int, Position]] = []
    index: dict[tuple[int, Position], int] = {}
    labels: dict[tuple[int, Position], bool] = {}
    rounds = 0
    limit = MAX_ROUNDS * (groups if lattice.warm_shape is not None else 1)
    while rounds < limit:
        p = plan(lattice, groups, labels)
        if not p.pending:
            return Search(order, labels, p.cells, p.hidden, rounds, True)
        for q in p.pending:
            if q not in index:
                index[q] = len(order)
                order.append(q)
        rounds += 1
        got = evaluate([(index[q], q[0], q[1]) for q in p.pending])
        labels.update({q: got[q] for q in p.pending if q in got})
        if not any(q in got for q in p.pending):
            break
    p = plan(lattice, groups, labels)
    return Search(order, labels, p.cells, p.hidden, rounds, not p.pending)


def result_doc(lattice: Lattice, s: Search, predicate: Predicate,
               group_coords: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The boundary as plain data (stored in the sweep's store, drawn, summarised).

    Coordinates are axis values (not positions); per group: its coordinates, the boundary
    cells (``lo``/``hi`` per searched axis, ``inside`` corners), the coarse cells that hid a
    boundary, and whether all its evaluated points agree.
    """
    def box(cell: Cell) -> dict[str, list[float]]:
        return {k: [lattice.value(j, lo), lattice.value(j, hi)]
                for j, (k, (lo, hi)) in enumerate(zip(lattice.keys, cell, strict=True))}

    out_groups = []
    for g, coords in enumerate(group_coords):
        labs = [v for (gg, _), v in s.labels.items() if gg == g]
        out_groups.append({
            "coords": dict(coords),
            "runs": len(labs),
            "inside": sum(labs),
            "cells": [{**box(f.cell), "inside": list(f.inside), "hidden": f.hidden}
                      for f in s.cells if f.group == g],
            "hidden": [box(f.cell) for f in s.hidden if f.group == g],
        })
    return {"predicate": predicate.as_doc(), "describe": predicate.describe(),
            "axes": list(lattice.keys), "log": list(lattice.log),
            "resolution": dict(zip(lattice.keys, lattice.resolution, strict=True)),
            "coarse": {k: [lattice.value(j, c) for c in lattice.coarse_positions(j)]
                       for j, k in enumerate(lattice.keys)},
            "grid": {k: len(lattice.values[j]) for j, k in enumerate(lattice.keys)
                     if lattice.on_grid(j)},
            "warm_start": lattice.warm_shape is not None,
            "runs": len(s.labels), "proposed": len(s.order), "rounds": s.rounds,
            "complete": s.complete, "groups": out_groups}


def brackets(doc: Mapping[str, Any]) -> list[tuple[dict[str, Any], float, float, bool]]:
    """The 1-D boundary of a stored result: ``(coords, inside end, outside end, hidden)``
    per boundary cell (a combination may have several crossings)."""
    key = doc["axes"][0]
    out = []
    for grp in doc["groups"]:
        for c in grp["cells"]:
            lo, hi = c[key]
            a, b = c["inside"]
            out.append((grp["coords"], lo if a else hi, hi if a else lo, bool(c["hidden"])))
    return out
