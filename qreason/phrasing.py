"""Plans in a control engineer's words: what each qualitative action does to the controls, and phases.

A plan ``-180/zero -[F:dec]-> -180/pos -[F:dec]-> ... -[F:inc]-> 0/zero`` reads, in phases::

    1. F = -100 N (its minimum) until theta passes -165.8 deg
    2. F = +100 N (its maximum) until theta reaches 0 deg and theta_dot = 0 (the goal)

A phase is a run of steps with the same qualitative action; it lasts until the event that ends
its last step (a landmark reached or passed, a speed turning or coming to rest). Numbers are shown
as the state names show them (:func:`qreason.quantity.show_value`: degrees for radians, two
decimals with trailing zeros dropped).

>>> # [p.text() for p in phases(plan, space, domain, execution)]
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from qreason.domain import Domain
from qreason.plans import Plan
from qreason.quantity import QuantitySpace, QValue, display_unit, show_value
from qreason.records import ExecutionSettings
from qreason.statespace import StateSpace

__all__ = ["Phase", "action_words", "phases", "legend", "value_words"]


@dataclass(frozen=True)
class Phase:
    """One phase of a plan.

    :param action: the qualitative action (``F:dec``).
    :param controls: what it does to each control, in words (``F = -100 N (its minimum)``).
    :param until: the event that ends the phase (``theta passes -165.8 deg``).
    :param states: the states the phase passes through, its last one included.
    :param assumed: whether a step of it rests on a continuity hypothesis.
    """

    action: str
    controls: str
    until: str
    states: tuple[str, ...]
    assumed: bool = False

    def text(self) -> str:
        """``F = -100 N (its minimum) until theta passes -165.8 deg``."""
        return f"{self.controls} until {self.until}" + ("; assumed by continuity" if self.assumed else "")

    def to_dict(self) -> dict[str, Any]:
        """The phase as plain data."""
        out = asdict(self)
        out["states"] = list(self.states)
        return out


def action_words(action: str, domain: Domain, execution: ExecutionSettings) -> str:
    """What the qualitative ``action`` (``F:inc``, ``F:dec,G:std``) does to the controls, in their units."""
    words = []
    directions = dict(part.split(":", 1) for part in action.split(",") if ":" in part)
    for c in domain.controls:
        way = directions.get(c.name, "std")
        unit = f" {c.unit}" if c.unit else ""
        if way == "std":
            words.append(f"{c.name} kept as it is")
        elif execution.rate_per_step is None:  # bang-bang: straight to the limit
            limit, which = (c.high, "maximum") if way == "inc" else (c.low, "minimum")
            words.append(f"{c.name} = {limit:+g}{unit} (its {which})")
        else:
            verb, limit = ("rising", c.high) if way == "inc" else ("falling", c.low)
            words.append(f"{c.name} {verb} by {execution.rate_per_step:g}{unit} a step towards {limit:+g}{unit}")
    return " and ".join(words)


def value_words(qs: QuantitySpace, value: QValue, unit: str) -> str:
    """A variable's qualitative value in words.

    ``theta = -165.8 deg``, ``theta in (-180, -165.8) deg``, ``theta_dot > 0``.
    """
    name = qs.variable
    if qs.velocity and value.label in ("zero", "pos", "neg"):
        return {"zero": f"{name} = 0", "pos": f"{name} > 0", "neg": f"{name} < 0"}[value.label]
    if value.lo == value.hi:
        return f"{name} = {show_value(value.lo, unit)}"
    lo = "min" if value.lo == float("-inf") else show_value(value.lo, unit).split(" ")[0]
    hi = "max" if value.hi == float("inf") else show_value(value.hi, unit).split(" ")[0]
    return f"{name} in ({lo}, {hi}) {display_unit(unit)}".rstrip()


def _event(space: StateSpace, domain: Domain, before: str, after: str) -> str:
    """The event of one step ``before -> after``: what changed, in words."""
    a, b = space.parse_state(before), space.parse_state(after)
    events = []
    for qs, x, y in zip(space.spaces, a.values, b.values, strict=True):
        if x == y:
            continue
        unit = domain.variable(qs.variable).unit
        name = qs.variable
        if qs.velocity and y.label in ("zero", "pos", "neg"):
            events.append({"zero": f"{name} comes to 0", "pos": f"{name} turns positive",
                           "neg": f"{name} turns negative"}[y.label])
        elif y.lo == y.hi:
            events.append(f"{name} reaches {show_value(y.lo, unit)}")
        elif x.lo == x.hi and x.lo in (y.lo, y.hi):  # leaves a landmark into an interval next to it
            events.append(f"{name} passes {show_value(x.lo, unit)}")
        else:
            events.append(value_words(qs, y, unit).replace(" in ", " enters ", 1))
    return " and ".join(events) or "the state is reached"


def phases(plan: Plan, space: StateSpace, domain: Domain, execution: ExecutionSettings,
           goal: str | None = None) -> list[Phase]:
    """The plan as phases of one qualitative action each (see the module docstring).

    :param goal: the goal state's name: the phase that ends there says so.
    """
    out: list[Phase] = []
    steps = list(plan.steps)
    i = 0
    while i < len(steps):
        j = i
        while j + 1 < len(steps) and steps[j + 1].action == steps[i].action:
            j += 1
        last = steps[j]
        until = _event(space, domain, last.src, last.dst)
        if goal is not None and last.dst == goal:
            until += " (the goal)"
        out.append(Phase(steps[i].action, action_words(steps[i].action, domain, execution), until,
                         tuple(s.dst for s in steps[i : j + 1]), any(s.assumed for s in steps[i : j + 1])))
        i = j + 1
    return out


def legend(space: StateSpace, domain: Domain, execution: ExecutionSettings) -> list[str]:
    """How to read the state and action notation of this space and domain."""
    names = "/".join(space.names)
    units = ", ".join(f"{n} in {display_unit(domain.variable(n).unit)}" for n in space.names
                      if domain.variable(n).unit)
    lines = [f"A state is {names}: one qualitative value per variable" + (f" ({units})." if units else "."),
             "A number is a landmark (the variable within its band of it), a..b the open interval between two "
             "landmarks (min and max: no bound); neg, zero and pos are the sign of a speed.",
             "-[A]-> is a step and the qualitative action that makes it; ~[A]~> rests on a hypothesis of "
             "continuity that no observation has confirmed yet; a plain -> needs no change of the controls."]
    for c in domain.controls:
        lines.append(f"{c.name}:inc means {action_words(c.name + ':inc', domain, execution)}; "
                     f"{c.name}:dec means {action_words(c.name + ':dec', domain, execution)}; "
                     f"{c.name}:std: {action_words(c.name + ':std', domain, execution)}.")
    return lines
