"""A generic description of a control domain: what the core needs to know, and nothing physical.

A :class:`Domain` names the observed variables (with units, value range and the band inside
which a landmark counts as reached), the derivative chains between them (``theta' = theta_dot``,
``theta_dot' = theta_ddot``; the last link may name a variable that is not observed), the
control variables with their limits, and the initial and goal values. A variable's range is
only what its numbers can be: whether it is circular is *discovered* from observations
(:meth:`qreason.statespace.StateSpace.discover_circular`), never assumed.

>>> x = Variable("x", "m", low=-2.0, high=2.0, band=0.05)
>>> v = Variable("x_dot", "m/s", band=0.1)
>>> d = Domain((x, v), (("x", "x_dot"), ("x_dot", "x_ddot")), (ControlVariable("u", "N", -1.0, 1.0),),
...            initial={"x": 0.0, "x_dot": 0.0}, goal={"x": 1.0, "x_dot": 0.0})
>>> d.velocities()
('x_dot',)
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from qreason.errors import InputError

__all__ = ["Variable", "ControlVariable", "Domain", "EFFORTS"]

#: what using a control may cost (:attr:`ControlVariable.effort`)
EFFORTS = ("none", "quadratic")


@dataclass(frozen=True)
class Variable:
    """An observed state variable.

    :param name: its name (``theta``).
    :param unit: the unit of its values (``rad``, ``rad/s``, ``m``); radians are shown in degrees.
    :param low: the lowest value its numbers take (``-pi`` for an angle reported in ``(-pi, pi]``),
        ``None`` when unbounded.
    :param high: the highest value, ``None`` when unbounded.
    :param band: half-width of the band around a landmark inside which the landmark counts as
        reached (same unit; e.g. 2 deg for an angle, 0.3 rad/s around zero for a velocity).
    """

    name: str
    unit: str = ""
    low: float | None = None
    high: float | None = None
    band: float = 0.0

    def __post_init__(self) -> None:
        if self.low is not None and self.high is not None and not self.low < self.high:
            raise InputError(f"variable {self.name}: low {self.low} must be below high {self.high}")
        if not (self.band >= 0 and math.isfinite(self.band)):
            raise InputError(f"variable {self.name}: band must be a finite number >= 0, got {self.band}")

    @property
    def span(self) -> float | None:
        """``high - low`` when both are finite (the period, should the variable turn out circular)."""
        if self.low is None or self.high is None:
            return None
        return self.high - self.low


@dataclass(frozen=True)
class ControlVariable:
    """A control variable (an output signal).

    :param name: its name (``F``).
    :param unit: its unit (``N``).
    :param low: the lower limit.
    :param high: the upper limit.
    :param neutral: the value meaning "no action"; a value above it is the qualitative action
        ``inc`` in force, below it ``dec`` (a bang-bang executor maps ``inc`` to ``high``).
    :param deadband: values within ``neutral +- deadband`` count as ``std``.
    :param effort: what using the control costs: ``none`` (the executor applies its limits) or
        ``quadratic`` (the executor applies the least control that keeps each plan step on time
        according to the reachable-acceleration field, :class:`~qreason.executor.Executor`).
    """

    name: str
    unit: str = ""
    low: float = -math.inf
    high: float = math.inf
    neutral: float = 0.0
    deadband: float = 0.0
    effort: str = "none"

    def __post_init__(self) -> None:
        if self.effort not in EFFORTS:
            raise InputError(f"control {self.name}: effort must be one of {', '.join(EFFORTS)}, got {self.effort!r}")
        if self.effort != "none" and not (self.neutral == 0.0 and self.low < 0.0 < self.high):
            raise InputError(f"control {self.name}: effort is scaled about a neutral 0 inside the range; "
                             f"got neutral {self.neutral:g} in [{self.low:g}, {self.high:g}] (shift the control)")

    def direction(self, value: float) -> str:
        """The qualitative direction (``inc``, ``dec`` or ``std``) a control value stands for.

        :param value: the control value in force.
        """
        if value > self.neutral + self.deadband:
            return "inc"
        if value < self.neutral - self.deadband:
            return "dec"
        return "std"


@dataclass(frozen=True)
class Domain:
    """Variables, derivative chains, controls, initial and goal values.

    :param variables: the observed state variables, in the column order of numeric traces.
    :param derivatives: ``(x, y)`` pairs meaning ``x' = y``; ``y`` need not be observed.
    :param controls: the control variables.
    :param initial: variable -> initial value (observed variables only).
    :param goal: variable -> goal value (observed variables only; a variable left out is free).
    :param dt_s: the time between two observations in seconds.
    :param reach: variable -> ``(lowest, highest)``: the goal is to enter this region (a *reach*
        goal, :mod:`qreason.goal`; either bound may be infinite) instead of holding ``goal``.
    """

    variables: tuple[Variable, ...]
    derivatives: tuple[tuple[str, str], ...] = ()
    controls: tuple[ControlVariable, ...] = ()
    initial: Mapping[str, float] = field(default_factory=dict)
    goal: Mapping[str, float] = field(default_factory=dict)
    dt_s: float = 0.02
    reach: Mapping[str, tuple[float, float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        names = [v.name for v in self.variables]
        if len(set(names)) != len(names):
            raise InputError(f"domain: variable names must be unique, got {names}")
        if self.reach and self.goal:
            raise InputError("domain: a goal is either held values or a region to reach, not both")
        for name, (low, high) in self.reach.items():
            if not low < high or (math.isinf(low) and math.isinf(high)):
                raise InputError(f"domain: the reach region of {name} needs low < high, one of them finite, "
                                 f"got [{low}, {high}]")
        for which, values in (("initial", self.initial), ("goal", self.goal), ("reach", self.reach)):
            unknown = sorted(set(values) - set(names))
            if unknown:
                raise InputError(f"domain: {which} values name unknown variables {unknown}; known: {names}")
        for x, y in self.derivatives:
            if x not in names:
                raise InputError(f"domain: derivative chain {x}' = {y} names an unobserved variable {x}")
        if not self.dt_s > 0:
            raise InputError(f"domain: dt_s must be > 0, got {self.dt_s}")
        if len(self.controls) > 1 and any(c.effort != "none" for c in self.controls):
            raise InputError("domain: effort is supported for a domain with one control (the fields are fitted on "
                             "the first); remove effort or the other controls")

    @property
    def names(self) -> tuple[str, ...]:
        """The observed variable names, in column order."""
        return tuple(v.name for v in self.variables)

    def variable(self, name: str) -> Variable:
        """The observed variable called ``name``; :class:`InputError` if there is none.

        :param name: the variable name.
        """
        for v in self.variables:
            if v.name == name:
                return v
        raise InputError(f"unknown variable {name!r}; known: {', '.join(self.names)}")

    def derivative_of(self, name: str) -> str | None:
        """The name of ``name``'s time derivative, ``None`` if no chain gives one.

        :param name: the variable name.
        """
        for x, y in self.derivatives:
            if x == name:
                return y
        return None

    def velocities(self) -> tuple[str, ...]:
        """The observed variables that are the derivative of another observed variable."""
        observed = set(self.names)
        return tuple(y for x, y in self.derivatives if x in observed and y in observed)
