"""Boundary search: where a predicate of a run changes, found by refinement, not a grid.

A sweep with ``mode = "boundary"`` names a predicate of one run (``predicate = {metric =
"max_trajectory_distance", below = 0.02}``: inside while the metric is at most 0.02;
``{outcome = "physics", equals = "converged"}``; a failed run is outside) and, in its
``[boundary]`` table, the axes searched and the resolution along each::

    [boundary]
    axes = ["speed_scale"]               # searched; every other axis is a grid
    resolution = {speed_scale = 0.05}    # a ratio for a logspace axis, else the axis's unit

The values of a searched axis are its coarse grid. Per combination of the other axes, every
coarse cell (a segment between neighbouring values on one axis, a rectangle on two, a box on
three) whose corners disagree is split in halves along each axis across which they disagree
(some edge along it has corners on both sides) and that is still wider than its resolution,
until none is: along one axis that is bracketing and bisection, over two a quadtree (split
only across the boundary, so a boundary parallel to an axis costs no refinement along it).
The boundary is the set of finest cells whose corners disagree: each is at the resolution
across the boundary, and may be wider along it.

Assumption: the boundary is connected at the coarse grid's resolution, i.e. every coarse
cell it crosses has corners that disagree. A cell whose corners agree is not refined; where a
point evaluated for a neighbour's refinement (on their shared face) disagrees with such a
cell's corners, the assumption has failed there: the cell is reported
(:attr:`Search.hidden`) and refined too. Along one axis no such witness exists (neighbouring
segments share only corners): two crossings inside one coarse segment go unseen.

The proposals are a pure function of the labels of points already proposed (never of other
stored rows, nor of the order runs finish in), so a search resumed from its store, or run on
another backend, proposes the same points in the same order and finds the same boundary.
Positions are exact fractions of the coarse grid's index; the value of a position between
coarse values is interpolated (geometrically along a logspace axis).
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
#: coarse cell is below any float's resolution, so a search never needs more).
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
        Finest cell width per searched axis (a ratio ``hi / lo - 1`` along a logspace axis).
    """

    predicate: Predicate
    axes: tuple[str, ...]
    resolution: dict[str, float] = field(default_factory=dict)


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


def parse_search(raw: Any, where: str, axes: Sequence[Any]) -> tuple[tuple[str, ...],
                                                                     dict[str, float]]:
    """The searched axes and their resolutions from the ``[boundary]`` table.

    ``axes``: the sweep's :class:`~carsim.sweep.spec.Axis` objects (their keys, values, log).
    """
    w = f"{where} [boundary]"
    if not isinstance(raw, dict):
        raise ConfigurationError(f"{where}: mode = 'boundary' needs a [boundary] table with"
                                 " axes = [...] and resolution = {AXIS = WIDTH}")
    extra = sorted(set(raw) - {"axes", "resolution"})
    if extra:
        raise ConfigurationError(f"{w}: unknown key(s) {', '.join(extra)}; use axes, resolution")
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
    res = raw.get("resolution")
    if not isinstance(res, dict) or set(res) != set(names):
        raise ConfigurationError(f"{w}: resolution must give one width per searched axis"
                                 f" ({', '.join(names)}), e.g. resolution = {{{names[0]} = 0.1}}")
    out: dict[str, float] = {}
    for n in names:
        a = by_key[n]
        v = res[n]
        if isinstance(v, bool) or not isinstance(v, int | float) or not v > 0:
            raise ConfigurationError(f"{w}: resolution {n} = {v!r} must be a number > 0")
        vals = a.values
        if a.vector is not None or vals is None or len(vals) < 2 or not all(
                isinstance(x, int | float) and not isinstance(x, bool) for x in vals):
            raise ConfigurationError(f"{w}: searched axis {n!r} needs two or more numbers (its"
                                     " coarse grid), without vector")
        if any(b <= a_ for a_, b in itertools.pairwise(vals)):
            raise ConfigurationError(f"{w}: the coarse grid of {n!r} must increase")
        out[n] = float(v)
    ordered = tuple(a.key for a in axes if a.key in out)
    return ordered, out


@dataclass(frozen=True)
class Lattice:
    """The coarse grid of the searched axes and the value of any position between.

    Attributes
    ----------
    keys : tuple of str
    values : tuple of tuple of float
        Coarse values per searched axis, increasing.
    log : tuple of bool
        Interpolate geometrically (a logspace axis).
    resolution : tuple of float
    """

    keys: tuple[str, ...]
    values: tuple[tuple[float, ...], ...]
    log: tuple[bool, ...]
    resolution: tuple[float, ...]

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
        a, b = self.value(j, lo), self.value(j, hi)
        width = b / a - 1.0 if self.log[j] else b - a
        return width > self.resolution[j] * RESOLUTION_SLACK

    def coarse_cells(self) -> list[Cell]:
        spans = [[(Fraction(i), Fraction(i + 1)) for i in range(len(v) - 1)]
                 for v in self.values]
        return [tuple(c) for c in itertools.product(*spans)]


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
    by_group: dict[int, list[Position]] = {}
    for g, p in labels:
        by_group.setdefault(g, []).append(p)
    pending: dict[tuple[int, Position], None] = {}
    cells: list[Found] = []
    hidden: list[Found] = []
    for g in range(groups):
        known = by_group.get(g, [])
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
            halves = [[(lo, (lo + hi) / 2), ((lo + hi) / 2, hi)] if j in split else [(lo, hi)]
                      for j, (lo, hi) in enumerate(cell)]
            children = [tuple(c) for c in itertools.product(*halves)]
            stack.extend((c, coarse) for c in reversed(children))
    return Plan(list(pending), cells, hidden)


def predict(lattice: Lattice, labels: Mapping[tuple[int, Position], bool], group: int,
            coords: Sequence[float]) -> bool | None:
    """Whether a point of ``group`` at ``coords`` (one value per searched axis) is inside,
    as the finished search over ``labels`` says: the label of the refined cell that holds
    it when that cell's corners agree; None in a boundary cell or outside the coarse grid.
    """
    cell_: list[tuple[Fraction, Fraction]] = []
    for j, x in enumerate(coords):
        vals = lattice.values[j]
        if not vals[0] <= x <= vals[-1]:
            return None
        i = max(k for k in range(len(vals) - 1) if vals[k] <= x)
        cell_.append((Fraction(i), Fraction(i + 1)))
    cell: Cell = tuple(cell_)
    while True:
        cs = corners(cell)
        if any((group, p) not in labels for p in cs):
            return None
        lab = tuple(labels[(group, p)] for p in cs)
        mixed = len(set(lab)) > 1
        if not mixed and not any(v != lab[0] for (g, p), v in labels.items()
                                 if g == group and _inside_box(p, cell)):
            return lab[0]
        across = _disagreeing_axes(lab, len(cell)) if mixed else range(len(cell))
        split = [j for j in across if lattice.too_wide(j, *cell[j])]
        if not split:
            return None
        nxt = []
        for j, (lo, hi) in enumerate(cell):
            mid = (lo + hi) / 2
            if j in split:
                nxt.append((lo, mid) if coords[j] <= lattice.value(j, mid) else (mid, hi))
            else:
                nxt.append((lo, hi))
        cell = tuple(nxt)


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
    while rounds < MAX_ROUNDS:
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
            "coarse": {k: list(v) for k, v in zip(lattice.keys, lattice.values, strict=True)},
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
