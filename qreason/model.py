"""The qualitative model: operating regions, each with monotonic qualitative constraints.

A :class:`QualitativeModel` is a list of :class:`Region` s. A region has interval conditions on
the conditional variables (``-89.94 deg <= theta < 93.53 deg``) and constraints such as
``theta_ddot = Q+(F)``: within the region, ``theta_ddot`` increases with ``F`` when everything
else is held fixed.

``model.json`` schema (bounds in the variable's own units, radians for angles)::

    {
      "variables": {"theta": {"unit": "rad", "period": 6.283185307179586}, ...},
      "regions": [
        {"conditions": {"theta": [-1.5698, 1.6325]},
         "constraints": ["theta_ddot = Q+(F)"]},
        {"conditions": {"theta": [1.6325, -1.5698]},        # low > high: wraps across +-180 deg
         "constraints": ["theta_ddot = Q-(F)"]}
      ],
      "relevant": ["theta"]          # the conditional variables the regions depend on
    }

A condition ``[low, high]`` means ``low <= v < high``; ``null`` for an unbounded side. A variable
with no condition in a region is unconstrained there.
"""

from __future__ import annotations

import json
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from qreason.errors import InputError
from qreason.io import atomic_write_json
from qreason.samples import wrap

__all__ = ["Constraint", "Region", "VariableInfo", "QualitativeModel", "model_changes"]

_CONSTRAINT_RE = re.compile(r"^\s*([A-Za-z_][\w]*)\s*=\s*Q\s*([+-])\s*\(\s*([A-Za-z_][\w]*)\s*\)\s*$")


@dataclass(frozen=True, order=True)
class Constraint:
    """A monotonic qualitative constraint ``dependent = Q<sign>(action)``.

    :param dependent: the dependent variable (e.g. ``theta_ddot``).
    :param action: the action (control) variable (e.g. ``F``).
    :param sign: ``+1`` for Q+ (increasing), ``-1`` for Q- (decreasing).
    """

    dependent: str
    action: str
    sign: int

    def __post_init__(self) -> None:
        if self.sign not in (1, -1):
            raise InputError(f"constraint sign must be +1 or -1, got {self.sign!r}")

    def __str__(self) -> str:
        return f"{self.dependent} = Q{'+' if self.sign > 0 else '-'}({self.action})"

    @classmethod
    def parse(cls, text: str) -> Constraint:
        """Parse ``"theta_ddot = Q+(F)"``."""
        match = _CONSTRAINT_RE.match(text)
        if not match:
            raise InputError(f"malformed constraint {text!r}; write it like 'theta_ddot = Q+(F)'")
        dependent, sign, action = match.groups()
        return cls(dependent, action, 1 if sign == "+" else -1)


@dataclass(frozen=True)
class VariableInfo:
    """What the model needs to know of a conditional variable.

    :param unit: the unit of its values (``rad``, ``rad/s``, ``m``...).
    :param period: the period of a circular variable (``2 pi`` for an angle in ``(-pi, pi]``),
        ``None`` for a linear one.
    """

    unit: str = ""
    period: float | None = None


@dataclass(frozen=True)
class Region:
    """An operating region: interval conditions and the constraints that hold inside.

    :param conditions: variable -> ``(low, high)``, meaning ``low <= v < high``; ``None`` for an
        open side; for a circular variable ``low > high`` means the interval wraps across the
        cut (``[low, period/2] U (-period/2, high)``).
    :param constraints: the constraints holding in the region, sorted.
    """

    conditions: dict[str, tuple[float | None, float | None]]
    constraints: tuple[Constraint, ...]

    def contains(self, values: dict[str, float], variables: dict[str, VariableInfo] | None = None) -> bool:
        """Whether a numeric state (variable -> value) lies inside the region."""
        for name, (low, high) in self.conditions.items():
            v = values[name]
            if low is not None and high is not None and low > high:  # wraps
                if not (v >= low or v < high):
                    return False
            elif (low is not None and v < low) or (high is not None and v >= high):
                return False
        return True

    def constraint_sign(self, dependent: str, action: str) -> int:
        """The sign of ``dependent = Q?(action)`` in this region, 0 if there is no such constraint."""
        for c in self.constraints:
            if c.dependent == dependent and c.action == action:
                return c.sign
        return 0


def _fmt_bound(value: float, unit: str) -> str:
    if unit == "rad":
        return f"{math.degrees(value):.2f} deg"
    return f"{value:.4g} {unit}".rstrip()


@dataclass
class QualitativeModel:
    """The induced model: regions, variable descriptions and the conditional variables that matter."""

    regions: list[Region]
    variables: dict[str, VariableInfo] = field(default_factory=dict)
    relevant: list[str] = field(default_factory=list)

    # -- queries -------------------------------------------------------------------------------
    def region_of(self, values: dict[str, float]) -> Region | None:
        """The first region containing the numeric state, or ``None``."""
        for region in self.regions:
            if region.contains(values, self.variables):
                return region
        return None

    def boundaries(self, variable: str) -> list[float]:
        """Every finite region bound on ``variable``, sorted and without duplicates."""
        found: set[float] = set()
        for region in self.regions:
            low, high = region.conditions.get(variable, (None, None))
            found.update(b for b in (low, high) if b is not None)
        return sorted(found)

    # -- text ----------------------------------------------------------------------------------
    def condition_text(self, region: Region) -> str:
        """``-89.94 deg <= theta < 93.53 deg`` (or ``always`` when unconditioned)."""
        parts = []
        for name, (low, high) in sorted(region.conditions.items()):
            unit = self.variables.get(name, VariableInfo()).unit
            if low is not None and high is not None and low > high:
                parts.append(f"({name} >= {_fmt_bound(low, unit)} or {name} < {_fmt_bound(high, unit)})")
            elif low is not None and high is not None:
                parts.append(f"{_fmt_bound(low, unit)} <= {name} < {_fmt_bound(high, unit)}")
            elif low is not None:
                parts.append(f"{name} >= {_fmt_bound(low, unit)}")
            elif high is not None:
                parts.append(f"{name} < {_fmt_bound(high, unit)}")
        return " and ".join(parts) if parts else "always"

    def to_text(self) -> str:
        """The model in the paper's style, one region a line, then one sentence per region."""
        lines = []
        for region in self.regions:
            cons = ", ".join(str(c) for c in region.constraints) or "no constraint"
            lines.append(f"if {self.condition_text(region)}: {cons}")
        if self.relevant:
            lines.append(f"conditional variables that matter: {', '.join(self.relevant)}")
        for region in self.regions:
            for c in region.constraints:
                verb = "increase" if c.sign > 0 else "decrease"
                lines.append(
                    f"When {self.condition_text(region)}, increasing {c.action} will {verb} "
                    f"{c.dependent}, and vice versa."
                )
        return "\n".join(lines) + "\n"

    # -- JSON ----------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The ``model.json`` document (see the module docstring)."""
        return {
            "variables": {n: {"unit": v.unit, "period": v.period} for n, v in sorted(self.variables.items())},
            "regions": [
                {
                    "conditions": {n: [lo, hi] for n, (lo, hi) in sorted(r.conditions.items())},
                    "constraints": [str(c) for c in r.constraints],
                }
                for r in self.regions
            ],
            "relevant": list(self.relevant),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> QualitativeModel:
        """Read a ``model.json`` document; raises :class:`InputError` naming what is malformed."""
        if not isinstance(data, dict) or not isinstance(data.get("regions"), list):
            raise InputError("model JSON must be an object with a 'regions' list")
        variables = {}
        for name, info in (data.get("variables") or {}).items():
            if not isinstance(info, dict):
                raise InputError(f"model JSON: variables.{name} must be an object")
            period = info.get("period")
            variables[name] = VariableInfo(str(info.get("unit", "")), None if period is None else float(period))
        regions = []
        for i, reg in enumerate(data["regions"]):
            if not isinstance(reg, dict):
                raise InputError(f"model JSON: regions[{i}] must be an object")
            conds: dict[str, tuple[float | None, float | None]] = {}
            for name, bounds in (reg.get("conditions") or {}).items():
                if not (isinstance(bounds, list | tuple) and len(bounds) == 2):
                    raise InputError(f"model JSON: regions[{i}].conditions.{name} must be [low, high]")
                conds[name] = tuple(None if b is None else float(b) for b in bounds)  # type: ignore[assignment]
            cons = tuple(sorted(Constraint.parse(c) for c in reg.get("constraints", [])))
            regions.append(Region(conds, cons))
        return cls(regions, variables, list(data.get("relevant", [])))

    def save_json(self, path: str | os.PathLike[str]) -> Path:
        """Write ``model.json`` atomically."""
        return atomic_write_json(path, self.to_dict())

    @classmethod
    def load_json(cls, path: str | os.PathLike[str]) -> QualitativeModel:
        """Read ``model.json``; a missing or malformed file raises :class:`InputError`."""
        p = Path(path)
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
        except FileNotFoundError as exc:
            raise InputError(f"model file {p} not found; run `qreason induce` first") from exc
        except json.JSONDecodeError as exc:
            raise InputError(f"model file {p} is not valid JSON (line {exc.lineno}): {exc.msg}") from exc
        return cls.from_dict(data)

    # -- ASP -----------------------------------------------------------------------------------
    def to_facts(self) -> str:
        """The model as ASP facts (documented in ``asp/physics.lp``), sorted, one a line.

        * ``region(R)``: operating region ``R`` (1-based, in model order).
        * ``constraint(R, Y, X, S)``: in region ``R``, ``Y = Q^S(X)``, ``S`` is ``pos`` or ``neg``;
          variable names are quoted strings (``"F"`` would otherwise be an ASP variable).
        * ``condition(R, V, Low, High)``: the numeric bounds, as strings (``"none"`` when open),
          for reading only; which qualitative values lie in a region is derived by the state
          space, which knows the landmarks.
        """
        facts = []
        for r, region in enumerate(self.regions, start=1):
            facts.append(f"region({r}).")
            for c in region.constraints:
                facts.append(f'constraint({r},"{c.dependent}","{c.action}",{"pos" if c.sign > 0 else "neg"}).')
            for name, (low, high) in sorted(region.conditions.items()):
                lo = "none" if low is None else f"{low:.6f}"
                hi = "none" if high is None else f"{high:.6f}"
                facts.append(f'condition({r},"{name}","{lo}","{hi}").')
        return "\n".join(sorted(facts)) + "\n"


def _bound_shift(a: float | None, b: float | None, period: float | None) -> float:
    """How far a region bound moved (``inf`` when one side is open and the other not)."""
    if a is None or b is None:
        return 0.0 if a is None and b is None else math.inf
    return abs(float(wrap(a - b, period))) if period else abs(a - b)


def model_changes(old: QualitativeModel, new: QualitativeModel, tolerance: float) -> list[str]:
    """What differs between two models, one sentence each; empty when they are the same.

    Two models are the same when their regions carry the same constraints under conditions on the
    same variables, and every region bound moved by at most ``tolerance`` (in the variable's units;
    circular variables measured the short way round). Regions are matched by their constraints
    and conditioned variables, so their order does not matter.

    :param old: the reference model (e.g. the one transferred).
    :param new: the model to compare (e.g. the one induced on a changed plant).
    :param tolerance: the largest bound shift still counted as unchanged.
    """

    def key(region: Region) -> tuple[Any, ...]:
        return (tuple(sorted(region.conditions)), region.constraints)

    changes: list[str] = []
    if sorted(old.relevant) != sorted(new.relevant):
        changes.append(f"conditional variables that matter: {old.relevant} -> {new.relevant}")
    unmatched = list(new.regions)
    for region in old.regions:
        match = next((r for r in unmatched if key(r) == key(region)), None)
        cons = ", ".join(str(c) for c in region.constraints) or "no constraint"
        if match is None:
            changes.append(f"region gone: if {old.condition_text(region)}: {cons}")
            continue
        unmatched.remove(match)
        for name, (lo, hi) in sorted(region.conditions.items()):
            info = old.variables.get(name, VariableInfo())
            lo2, hi2 = match.conditions[name]
            shift = max(_bound_shift(lo, lo2, info.period), _bound_shift(hi, hi2, info.period))
            if shift > tolerance:
                changes.append(f"region with {cons}: {old.condition_text(region)} -> {new.condition_text(match)}")
    for region in unmatched:
        cons = ", ".join(str(c) for c in region.constraints) or "no constraint"
        changes.append(f"new region: if {new.condition_text(region)}: {cons}")
    return changes
