"""The wiring of a topology: signals, ports, connections and input values.

The small value types that the topology, its plan, its runs and its SSP
files share; they know nothing of the Topology that holds them, so every
module of the master can import them without importing ``topology``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from ..codegen import units as unitlib
from .slave import Connector


@dataclass(frozen=True)
class Signal:
    """One variable of one instance."""

    instance: str
    variable: str

    def __str__(self):
        return f"{self.instance}.{self.variable}"


@dataclass(frozen=True)
class Port:
    """A physical connector (flange, pin) of one instance."""

    instance: str
    connector: Connector

    def __str__(self):
        return f"{self.instance}.{self.connector.name}"


@dataclass(frozen=True)
class Connection:
    """A Real/Integer/Boolean value copied from an output to an input."""

    source: Signal
    target: Signal
    via: str = ""                 # the flange connection it belongs to, if any


@dataclass
class InputValue:
    """The value of a given input: a constant or a function of time (s)."""

    value: float | Callable[[float], float]

    def at(self, t: float) -> float:
        return float(self.value(t)) if callable(self.value) else float(self.value)


def units_agree(u1: str | None, u2: str | None) -> bool:
    """Same unit, or both parse to the same dimension and factor; a missing
    unit on either side is not a conflict."""
    if not u1 or not u2 or u1 == u2:
        return True
    try:
        d1, d2 = unitlib.parse(u1), unitlib.parse(u2)
    except unitlib.UnitError:
        return False
    return d1.same_kind(d2) and abs(d1.factor - d2.factor) <= 1e-12 * abs(d1.factor)
