"""``--set KEY=VALUE``: scenario keys overridden on the command line, through the one loader.

A scenario (a built-in name or a TOML file) becomes a scenario document (``{"base": name}``
or the file's contents); each override sets one key of it, dotted for a table
(``physics.latency``, ``car.L``), its value read as a TOML value; the document is then read
by :func:`carsim.scenario_file.scenario_from_dict`, so a bad key or value gets the loader's
own one-line error. A ``reference.*`` key without ``reference.kind`` edits the base
reference parameter by parameter, as a sweep's ``[set]`` does.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import re
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from carsim.errors import ConfigurationError
from carsim.references import REFERENCES
from carsim.scenario import SCENARIOS, Scenario
from carsim.scenario_file import load_scenario_file, resolve_scenario, scenario_from_dict

#: A value that is not TOML but reads as a bare word (``circle``, ``st``) is taken as that
#: string, so that ``--set reference.kind=circle`` needs no shell-quoted TOML quotes.
_BARE_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_.:/-]*")


@dataclass(frozen=True)
class Override:
    """One ``--set KEY=VALUE``.

    Attributes
    ----------
    key : str
        ``name`` or ``table.name`` (e.g. ``physics.latency``).
    value : object
        The TOML value (number, string, boolean, list or inline table).
    text : str
        The option as given (``KEY=VALUE``).
    """

    key: str
    value: Any
    text: str


def parse_override(text: str) -> Override:
    """Read one ``KEY=VALUE`` (the value a TOML value, or a bare word as a string).

    Raises
    ------
    ConfigurationError
        Naming the option and what is wrong with it.
    """
    key, sep, raw = text.partition("=")
    key, raw = key.strip(), raw.strip()
    if not sep or not key or not raw:
        raise ConfigurationError(
            f"--set {text!r}: expected KEY=VALUE with a scenario key, e.g. --set"
            " physics.latency=0.02 or --set car.L=0.8")
    parts = key.split(".")
    if len(parts) > 2 or not all(p and re.fullmatch(r"[A-Za-z0-9_-]+", p) for p in parts):
        raise ConfigurationError(
            f"--set {text!r}: key {key!r} must be 'name' or 'table.name' (e.g. physics.latency)")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        if not _BARE_WORD.fullmatch(raw):
            raise ConfigurationError(
                f"--set {text!r}: {raw!r} is not a TOML value; write a number, true/false, a"
                " list [1, 2], or a string (quoted if it has spaces)") from None
        value = raw
    return Override(key, value, text)


def parse_overrides(texts: Sequence[str] | None) -> tuple[Override, ...]:
    """Every ``--set`` option, in order; a key given twice is an error."""
    out = tuple(parse_override(t) for t in texts or ())
    keys = [o.key for o in out]
    dup = sorted({k for k in keys if keys.count(k) > 1})
    if dup:
        raise ConfigurationError(f"--set {dup[0]} is given twice; keep one")
    return out


def _set_option(text: str) -> Override:
    """``--set KEY=VALUE``: its form checked when the command line is parsed."""
    try:
        return parse_override(text)
    except ConfigurationError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_set_option(p: argparse.ArgumentParser, what: str = "scenario key") -> None:
    """``--set KEY=VALUE`` (repeatable) on ``p``; the values land in ``args.set``."""
    p.add_argument("--set", metavar="KEY=VALUE", type=_set_option, action="append",
                   default=None,
                   help=f"override a {what} as in a scenario file, dotted for a table"
                        " (e.g. --set physics.latency=0.02 --set car.L=0.8); the value is a"
                        " TOML value; repeatable")


def cli_overrides(args: argparse.Namespace) -> tuple[Override, ...]:
    """The ``--set`` overrides of ``args`` (a key given twice refused)."""
    return parse_overrides([o.text for o in getattr(args, "set", None) or ()])


def reference_table(scenario: Scenario,
                    whole: str = "reference (--set reference.kind=... and its parameters)",
                    ) -> dict[str, Any]:
    """The reference of ``scenario`` as a ``[reference]`` table, to override one parameter
    (a ``--set`` or a sweep's key); ``whole`` says how to give a whole reference instead."""
    ref = scenario.reference
    if not dataclasses.is_dataclass(ref) or REFERENCES.get(ref.name) is not type(ref):
        raise ConfigurationError(
            f"the base reference {ref.describe()} cannot be edited key by key; give the whole"
            f" {whole}")
    return {"kind": ref.name, **{f.name: _plain(getattr(ref, f.name))
                                 for f in dataclasses.fields(ref) if f.init}}


def _plain(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, tuple):
        return [_plain(x) for x in v]
    return v


def scenario_document(name_or_path: str) -> tuple[dict[str, Any], str]:
    """``(document, where)`` of a built-in scenario or a scenario file (validated once)."""
    if name_or_path in SCENARIOS:
        return {"base": name_or_path}, name_or_path
    sc = load_scenario_file(name_or_path)  # the file's own errors, before any override
    doc = tomllib.loads(Path(name_or_path).read_text(encoding="utf-8"))
    doc.setdefault("name", sc.name)  # not the stem of the label with the overrides
    doc.setdefault("description", sc.description)
    return doc, name_or_path


def apply_overrides(doc: dict[str, Any], overrides: Sequence[Override],
                    where: str) -> dict[str, Any]:
    """A copy of the scenario document ``doc`` with every override set into it."""
    doc = copy.deepcopy(doc)
    ref_keys = {o.key.split(".", 1)[1] for o in overrides if o.key.startswith("reference.")}
    if ref_keys and "kind" not in ref_keys and "reference" not in doc:
        doc["reference"] = reference_table(scenario_from_dict(copy.deepcopy(doc), where))
    for o in overrides:
        head, _, leaf = o.key.partition(".")
        if not leaf:
            doc[head] = copy.deepcopy(o.value)
            continue
        table = doc.setdefault(head, {})
        if not isinstance(table, dict):
            raise ConfigurationError(
                f"--set {o.text}: {head!r} is not a table in {where}; cannot set {o.key!r}")
        if head == "reference" and leaf == "kind":
            table.clear()  # a new kind: its parameters come from the other overrides
        table[leaf] = copy.deepcopy(o.value)
    return doc


def resolve_with_overrides(name_or_path: str, overrides: Sequence[Override]) -> Scenario:
    """The scenario ``name_or_path`` (as :func:`~carsim.scenario_file.resolve_scenario`)
    with ``overrides`` applied through the one loader.

    Raises
    ------
    ConfigurationError
        The loader's one-line error for a bad key or value, naming the overrides.
    """
    if not overrides:
        return resolve_scenario(name_or_path)
    if name_or_path not in SCENARIOS and not Path(name_or_path).is_file():
        resolve_scenario(name_or_path)  # raises its own error (unknown name, missing file)
    doc, where = scenario_document(name_or_path)
    shown = " ".join(f"--set {o.text}" for o in overrides)
    label = f"{where} with {shown}"
    return scenario_from_dict(apply_overrides(doc, overrides, label), label)


def overrides_record(overrides: Sequence[Override]) -> dict[str, Any]:
    """The overrides as plain JSON values, by key (``metrics.json``'s ``"overrides"``)."""
    return {o.key: o.value for o in overrides}


def describe_overrides(overrides: Sequence[Override]) -> str:
    """One banner line's text: ``physics.latency = 0.02, car.L = 0.8``."""
    return ", ".join(f"{o.key} = {o.value!r}" for o in overrides)


__all__ = ["Override", "add_set_option", "apply_overrides", "cli_overrides",
           "describe_overrides", "overrides_record", "parse_override", "parse_overrides",
           "reference_table", "resolve_with_overrides", "scenario_document"]
