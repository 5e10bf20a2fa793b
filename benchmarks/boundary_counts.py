"""Boundary sweeps against their dense grids: run counts, and the same boundary.

Each built-in boundary sweep searches its dense twin's own grid, so its search is replayed
here over the dense sweep's stored labels (its proposals answered from the grid's rows: the
runs it would make are those rows). Printed per sweep: the boundary search's runs and rounds
beside the grid's, the grid points whose labels it reproduces (evaluated, or inside a
refined cell whose corners agree) and any it gets wrong, and the lower bound on any search
that reproduces every label at the grid's resolution (the grid points with a neighbour of
the other label; docs/sweeps.md). Where a boundary sweep's own store exists, its rows are
checked against the grid's (same keys, same columns but the run times and the row's
index and name).

    carsim sweep speed_friction; carsim sweep parking_roa; carsim sweep parking_slice
    python benchmarks/boundary_counts.py [--renders renders/sweeps] [--pictures DIR]

``--pictures``: each boundary drawn over its grid (``carsim.sweep.pictures.draw_boundary``
with the grid's rows; a two-axis search of one combination by :func:`draw_plane`), written
as ``DIR/<boundary sweep>.png``.
"""

from __future__ import annotations

import argparse
import itertools
import sys
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

from carsim.sweep.boundary import Lattice, Search, predict, result_doc, search
from carsim.sweep.builtin import sweep_path
from carsim.sweep.command import group_coords, lattice_of
from carsim.sweep.spec import SweepSpec, load_sweep
from carsim.sweep.store import NONDETERMINISTIC, SweepStore

#: (boundary sweep, its dense twin).
PAIRS = (("speed_friction_boundary", "speed_friction"),
         ("parking_roa_boundary", "parking_roa"),
         ("parking_slice_boundary", "parking_slice"))

Point = tuple[int, tuple[int, ...]]


@dataclass
class Replay:
    """A boundary search replayed over a dense grid's rows.

    Attributes
    ----------
    spec, lattice : the boundary sweep's
    found : Search
    labels : dict of Point to bool
        The grid's label at every grid point (group, indices along the searched axes).
    rows : dict of Point to dict
        The grid's row at every grid point.
    """

    spec: SweepSpec
    lattice: Lattice
    found: Search
    labels: dict[Point, bool]
    rows: dict[Point, dict[str, Any]]


def replay(name: str, grid_rows: list[dict[str, Any]]) -> Replay:
    """Replay boundary sweep ``name`` over the rows of its dense grid."""
    spec = load_sweep(sweep_path(name))
    assert spec.search is not None
    lat = lattice_of(spec)
    groups = group_coords(spec)
    index = [{v: i for i, v in enumerate(vals)} for vals in lat.values]
    rows: dict[Point, dict[str, Any]] = {}
    for r in grid_rows:
        g = next(i for i, c in enumerate(groups) if all(r[k] == v for k, v in c.items()))
        rows[(g, tuple(index[j][r[k]] for j, k in enumerate(lat.keys)))] = r
    labels = {p: spec.search.predicate.inside(r) for p, r in rows.items()}

    def evaluate(batch: list[tuple[int, int, tuple[Fraction, ...]]]) -> dict[Any, bool]:
        return {(g, p): labels[(g, tuple(int(x) for x in p))] for _, g, p in batch}

    return Replay(spec, lat, search(lat, len(groups), evaluate), labels, rows)


def adjacent(labels: dict[Point, bool]) -> set[Point]:
    """The grid points with a neighbour (one step along one searched axis) of the other
    label."""
    out = set()
    for (g, p), v in labels.items():
        for j, d in itertools.product(range(len(p)), (-1, 1)):
            q = (g, tuple(x + d if i == j else x for i, x in enumerate(p)))
            if q in labels and labels[q] != v:
                out.add((g, p))
                break
    return out


def check(rep: Replay) -> dict[str, int]:
    """Runs, rounds, and the grid points the search labels right, wrong or not at all."""
    lat, s = rep.lattice, rep.found
    evaluated = {(g, tuple(int(x) for x in p)) for g, p in s.order}
    wrong = unlabelled = 0
    for (g, p), v in rep.labels.items():
        if (g, p) in evaluated:
            continue
        got = predict(lat, s.labels, g, [lat.value(j, Fraction(x)) for j, x in enumerate(p)])
        unlabelled += got is None
        wrong += got is not None and got != v
    adj = adjacent(rep.labels)
    return {"runs": len(s.order), "rounds": s.rounds, "grid": len(rep.labels),
            "wrong": wrong, "unlabelled": unlabelled, "adjacent": len(adj),
            "adjacent_evaluated": len(adj & evaluated), "hidden": len(s.hidden)}


def onsets_match(rep: Replay) -> tuple[int, int]:
    """1-D: combinations whose found crossing is the grid's first label change, of all."""
    n = len(rep.lattice.values[0])
    groups = {g for g, _ in rep.labels}
    found = {f.group: int(f.cell[0][0]) for f in rep.found.cells}
    same = 0
    for g in groups:
        seq = [rep.labels[(g, (i,))] for i in range(n)]
        first = next((i for i in range(n - 1) if seq[i] != seq[i + 1]), None)
        same += found.get(g) == first and sum(f.group == g for f in rep.found.cells) <= 1
    return same, len(groups)


def compare_store(rep: Replay, db: Path) -> str:
    """Whether a boundary sweep's own store holds the grid's rows at the searched points."""
    with SweepStore(db, readonly=True) as st:
        mine = {r["key"]: r for r in st.rows()}
    want = {rep.rows[(g, tuple(int(x) for x in p))]["key"]: rep.rows[(g, tuple(int(x) for x in p))]
            for g, p in rep.found.order}
    if set(mine) != set(want):
        return f"its store {db}: {len(mine)} rows, not the {len(want)} searched points"
    # metrics_json: stores written before the creep metrics joined it hold them as columns
    # only; every metric is a column of its own, compared there.
    skip = set(NONDETERMINISTIC) | {"idx", "name", "metrics_json"}
    diff = [k for k, r in mine.items()
            if {c: v for c, v in r.items() if c not in skip}
            != {c: v for c, v in want[k].items() if c not in skip}]
    return (f"its store {db}: the grid's rows (same key and columns) at all {len(want)}"
            " searched points" if not diff
            else f"its store {db}: {len(diff)} rows differ from the grid's")


def draw_plane(rep: Replay, path: Path) -> Path:
    """A two-axis search of one combination over its grid: the grid's labels as cells
    (green inside), the search's runs as dots, its boundary cells outlined (magenta)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.patches import Rectangle

    lat, s = rep.lattice, rep.found
    xs, ys = (np.asarray(v) for v in lat.values)
    z = np.array([[rep.labels[(0, (i, j))] for i in range(len(xs))] for j in range(len(ys))])
    dx, dy = xs[1] - xs[0], ys[1] - ys[0]
    fig, ax = plt.subplots(figsize=(7.0, 7.4))
    ax.imshow(z, origin="lower", cmap=matplotlib.colors.ListedColormap(["#f4c7c3", "#b7e1b0"]),
              extent=(xs[0] - dx / 2, xs[-1] + dx / 2, ys[0] - dy / 2, ys[-1] + dy / 2),
              interpolation="nearest", aspect="auto")
    for f in s.cells:
        (x0, x1), (y0, y1) = ((lat.value(j, lo), lat.value(j, hi))
                              for j, (lo, hi) in enumerate(f.cell))
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, lw=1.0,
                               ec="#e600e6"))
    pts = np.array([[lat.value(j, x) for j, x in enumerate(p)] for _, p in s.order])
    ax.plot(pts[:, 0], pts[:, 1], ".", ms=2.5, color="k")
    c = check(rep)
    ax.set_xlabel(f"{lat.keys[0]} [m]")
    ax.set_ylabel(f"{lat.keys[1]} [m]")
    assert rep.spec.search is not None
    ax.set_title(f"{rep.spec.name}: {rep.spec.search.predicate.describe()}\n"
                 f"grid {len(xs)} x {len(ys)} = {c['grid']} runs (green: inside, red: outside);"
                 f" search {c['runs']} runs (dots) in {c['rounds']} rounds\n"
                 f"magenta: its {len(s.cells)} boundary cells; {c['wrong']} grid labels wrong,"
                 f" {c['unlabelled']} inside a boundary cell", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--renders", type=Path, default=Path("renders/sweeps"),
                    help="folder of the sweeps' output folders (default renders/sweeps)")
    ap.add_argument("--pictures", type=Path, help="draw each boundary over its grid here")
    args = ap.parse_args(argv)
    print("| sweep | runs (rounds) | the grid's | fewer | reproduces | lower bound |")
    print("|---|---|---|---|---|---|")
    for name, dense in PAIRS:
        db = args.renders / dense / "sweep.sqlite"
        if not db.exists():
            print(f"| `{name}` | (no {db}: run `carsim sweep {dense}` first) | | | | |")
            continue
        with SweepStore(db, readonly=True) as st:
            grid_rows = list(st.rows())
        rep = replay(name, grid_rows)
        c = check(rep)
        if len(rep.lattice.keys) == 1:
            same, groups = onsets_match(rep)
            what = (f"{same} of {groups} onsets the grid's;"
                    f" {c['grid'] - c['unlabelled'] - c['wrong']} of {c['grid']} labels"
                    f" ({c['wrong']} wrong)")
            bound = f"{2 * groups} (2 per combination)"
        else:
            what = (f"{c['grid'] - c['unlabelled'] - c['wrong']} of {c['grid']} labels"
                    f" ({c['wrong']} wrong, {c['unlabelled']} in a boundary cell)")
            bound = (f"{c['adjacent']} (≤ {c['grid'] / c['adjacent']:.1f}× fewer);"
                     f" {c['adjacent_evaluated']} of them evaluated")
        print(f"| `{name}` | {c['runs']} ({c['rounds']}) | {c['grid']} |"
              f" {c['grid'] / c['runs']:.1f}× | {what} | {bound} |")
        own = args.renders / name / "sweep.sqlite"
        if own.exists():
            print(f"  {name}: {compare_store(rep, own)}", file=sys.stderr)
        if args.pictures is not None:
            from carsim.sweep.pictures import draw_boundary

            assert rep.spec.search is not None
            doc = result_doc(rep.lattice, rep.found, rep.spec.search.predicate,
                             group_coords(rep.spec))
            searched = [rep.rows[(g, tuple(int(x) for x in p))] for g, p in rep.found.order]
            args.pictures.mkdir(parents=True, exist_ok=True)
            if len(rep.lattice.keys) == 2 and len(doc["groups"]) == 1:
                path = draw_plane(rep, args.pictures / f"{name}.png")
            else:
                path = draw_boundary(rep.spec, doc, searched, args.pictures, grid=grid_rows,
                                     name=f"{name}.png")
            print(f"  drew {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
