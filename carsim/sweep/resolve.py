"""Sweep points resolved into scenarios through the one scenario loader.

Each point becomes a scenario document: the base (``{"base": name}`` or a scenario file's
contents), the ``[set]`` overrides and the point's axis values, read by
:func:`carsim.scenario_file.scenario_from_dict`; then the speed scale is applied
(:func:`time_scaled`). A ``reference.*`` key without ``reference.kind`` edits the base
reference parameter by parameter.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from carsim.controller import Gains
from carsim.errors import CarsimError, ConfigurationError
from carsim.overrides import reference_table
from carsim.preflight import check_budget, estimate
from carsim.scenario import Scenario
from carsim.scenario_file import scenario_from_dict
from carsim.sweep.canon import dumps, same_run_text, scenario_json
from carsim.sweep.spec import (
    SPEED_KEY,
    SweepPoint,
    SweepSpec,
    finite_number,
    format_coords,
    set_path,
)
from carsim.sweep.timescale import TimeScaledReference
from carsim.timing import time_grid

#: Most wheelbases the reference may travel per control period (see check_scaled_speed).
MAX_WHEELBASES_PER_PERIOD = 1.0


def points(spec: SweepSpec) -> list[SweepPoint]:
    """Every point of ``spec`` resolved and validated; duplicates are an error.

    Two points are duplicates when they run the same way (:func:`~carsim.sweep.canon.
    same_run_text`: ``1`` and ``1.0``, ``0.0`` and ``-0.0`` are one value).
    """
    out: list[SweepPoint] = []
    seen: dict[str, int] = {}
    for i, coords in enumerate(spec.coordinates()):
        sc = resolve_point(spec, i, coords)
        text = same_run_text(scenario_json(sc))
        if text in seen:
            j = seen[text]
            raise ConfigurationError(
                f"{spec.where()}: points #{j} ({format_coords(out[j].coords)}) and #{i}"
                f" ({format_coords(coords)}) are the same run; remove the duplicate axis values")
        seen[text] = i
        out.append(SweepPoint(i, coords, sc))
    return out


def resolve_point(spec: SweepSpec, index: int, coords: dict[str, Any]) -> Scenario:
    """The scenario of one point: base document + [set] + axis values, then the speed scale."""
    where = f"{spec.where()} point #{index} ({format_coords(coords)})"
    values = dict(spec.fixed)
    for axis in spec.axes:
        values[axis.key] = axis.resolve(coords[axis.key])
    scale = values.pop(SPEED_KEY, 1.0)
    base = values.pop("base", None)
    base_doc = spec.base_docs[base] if base is not None else spec.base_doc
    doc = copy.deepcopy(base_doc)
    doc.pop("name", None)
    ref_keys = {k: v for k, v in values.items() if k.startswith("reference.")}
    try:
        if ref_keys and "kind" not in {k.split(".", 1)[1] for k in ref_keys}:
            base_ref = doc.get("reference")
            if base_ref is None:
                doc["reference"] = reference_table(
                    scenario_from_dict(copy.deepcopy(base_doc), f"{where} base"),
                    "[reference] table (kind and its parameters)")
        for key, v in values.items():
            set_path(doc, key, copy.deepcopy(v), where)
        doc["name"] = f"{spec.name}#{index}"
        sc = scenario_from_dict(doc, where)
        if scale != 1.0:
            sc = time_scaled(sc, finite_number(f"{where} speed_scale", scale), spec.scale_horizon,
                             spec.scale_gains)
        # Checked here, not when the run starts; the memory first (time_grid allocates).
        check_budget(estimate(sc.horizon, sc.control_period, spec.plant), where)
        t = time_grid(sc.horizon, sc.control_period)
        if scale != 1.0:
            check_scaled_speed(sc, t, scale)
    except ConfigurationError as exc:
        if where in str(exc):
            raise
        raise ConfigurationError(f"{where}: {exc}") from None
    except (CarsimError, TypeError, ValueError) as exc:
        raise ConfigurationError(f"{where}: {type(exc).__name__}: {exc}") from None
    return sc


def check_scaled_speed(sc: Scenario, t: np.ndarray, scale: float) -> None:
    """Refuse a speed scale whose reference a sampled loop cannot follow.

    The reference may cover at most one wheelbase per control period
    (:data:`MAX_WHEELBASES_PER_PERIOD`), i.e. its speed stays below ``L / T`` at the control
    instants ``t`` [s], shape (N + 1,). Faster, the car moves further between two
    measurements than the controller's model of it spans, and the integrators grind through
    ever smaller steps instead of failing.
    """
    d = sc.reference.sample_array(t)
    with np.errstate(all="ignore"):
        speed = float(np.max(np.hypot(d[:, 1, 0], d[:, 1, 1])))
    limit = MAX_WHEELBASES_PER_PERIOD * sc.params.L / sc.control_period
    if not speed <= limit:
        raise ConfigurationError(
            f"speed_scale {scale:g} drives the reference at up to {speed:.3g} m/s, more than"
            f" one wheelbase per control period ({limit:g} m/s = L / T = {sc.params.L:g} m /"
            f" {sc.control_period:g} s), which no sampled loop can follow; use a smaller"
            " speed_scale or a shorter control_period")


def time_scaled(sc: Scenario, s: float, scale_horizon: bool,
                scale_gains: bool = False) -> Scenario:
    """``sc`` with its reference replayed ``s`` times as fast.

    The compensator's initial speed and acceleration scale with the reference (``u1 s``,
    ``p1 s^2``) so the start is as consistent with the reference as in the base. With
    ``scale_horizon`` the run covers the same path (horizon and steady window / ``s``, the
    horizon rounded to a whole number of control periods). With ``scale_gains`` the error
    poles are ``s`` times the base's (coefficients ``c2 s, c1 s^2, c0 s^3``): the paper's
    design procedure for the faster manoeuvre, under which the ideal closed loop is the base's
    in the clock ``s t``; a baseline controller's times then scale by ``1 / s`` (its rates
    and speeds by ``s``: :meth:`carsim.controllers.ControllerSpec.scaled`).
    """
    changes: dict[str, Any] = {"reference": TimeScaledReference(sc.reference, s),
                               "u1": sc.u1 * s, "p1": sc.p1 * s * s}
    if scale_gains:
        def faster(c: tuple[float, float, float]) -> tuple[float, float, float]:
            return (c[0] * s, c[1] * s * s, c[2] * s * s * s)

        changes["gains"] = Gains(faster(sc.gains.x), faster(sc.gains.y))
        changes["control"] = sc.control.scaled(time=1.0 / s)  # a baseline's times and rates
    if scale_horizon:
        periods = max(1, round(sc.horizon / s / sc.control_period))
        changes["horizon"] = periods * sc.control_period
        changes["steady_window"] = (None if sc.steady_window is None
                                    else min(sc.steady_window / s, changes["horizon"]))
    return sc.with_(**changes)


def check_points(spec: SweepSpec, points: Sequence[SweepPoint], physics: bool) -> None:
    """Refuse the sweep, before anything runs, if one of its points would fail to start.

    Each point's memory estimate is checked as it is resolved (:func:`resolve_point`, as a
    run's is: :func:`carsim.preflight.check_budget`); here, with ``physics``, every distinct
    car (its physics options without the noise seed, and its parameters) is built once, so
    that a car the MuJoCo plant refuses (an unstable servo, ...) is named before anything
    runs, not as a failed row.

    Raises
    ------
    ConfigurationError
        Naming the first point that fails and why.
    """
    from carsim.experiment import make_physics_plant

    if not physics:
        return
    built: set[str] = set()
    for p in points:
        sc = p.scenario
        where = f"{spec.where()} point #{p.index} ({format_coords(p.coords)})"
        car = dumps([dataclasses.replace(sc.physics, seed=0), sc.params])
        if car in built:
            continue
        try:
            make_physics_plant(sc)
        except ConfigurationError as exc:
            raise ConfigurationError(f"{where}: {exc}") from None
        except (CarsimError, TypeError, ValueError) as exc:
            raise ConfigurationError(f"{where}: {type(exc).__name__}: {exc}") from None
        built.add(car)
