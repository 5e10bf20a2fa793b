"""Policy events: small immutable records, the same type wherever they are reported."""

from __future__ import annotations

import dataclasses
import typing

import pytest

from carsim.events import EventKind, PolicyEvent


def test_event_is_an_immutable_value() -> None:
    e = PolicyEvent(12.5, "parked", "u1 = 0 at the goal")
    assert (e.t, e.kind, e.detail) == (12.5, "parked", "u1 = 0 at the goal")
    same = PolicyEvent(12.5, "parked", "u1 = 0 at the goal")
    assert e == same and hash(e) == hash(same)
    assert e != PolicyEvent(12.5, "coast_start", "u1 = 0 at the goal")
    with pytest.raises(dataclasses.FrozenInstanceError):
        e.t = 13.0  # type: ignore[misc]
    assert not hasattr(e, "__dict__")  # slots: no stray attributes


def test_the_kinds_are_the_three_the_controller_emits() -> None:
    assert set(typing.get_args(EventKind)) == {"parked", "coast_start", "coast_end"}
