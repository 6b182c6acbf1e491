"""The ``[goal]`` and ``[success]`` tables of a domain description, and the table checks they share.

Two kinds of goal (:mod:`qreason.goal`)::

    [goal]
    kind = "held"                  # reach these values and hold them
    values = { theta = 0.0, theta_dot = 0.0 }   # a variable left out is free
    hold_exit = { theta = "radians(15)" }        # optional hysteresis: re-plan beyond it

    [goal]
    kind = "reach"                 # enter this region; the episode succeeds and ends there
    region = { x = [0.45, inf] }   # variable = [lowest, highest] (TOML's inf, or "inf"); others free

A held goal's ``[success]`` says how long it must be held (``last_s``, ``tolerance``); a reach
goal succeeds when the region is entered and takes neither. Both may say what an episode the
plant ends early counts as (``terminated``: by default ``failure`` for a held goal, a fail state,
and ``success`` for a reach goal, whose plant typically ends the episode at the goal; a reach
goal's success is its region entered either way, ``terminated`` only says whether the plant's
ends elsewhere are fail states to keep off) and score its missing steps (``terminated_step_reward``).

>>> from qreason.domain import Variable
>>> x = Variable("x", "m", -1.2, 0.6)
>>> spec = parse_goal({"kind": "reach", "region": {"x": [0.45, "inf"]}}, {}, [x], 1.0, 999)
>>> spec.reach, spec.termination
({'x': (0.45, inf)}, 'success')
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from qreason.domain import Variable
from qreason.errors import InputError
from qreason.expression import number
from qreason.task import TERMINATIONS

__all__ = ["GoalSpec", "parse_goal", "table", "check_keys", "variable_values", "GOAL_KINDS"]

#: the kinds of goal a description may state
GOAL_KINDS = ("held", "reach")


@dataclass(frozen=True)
class GoalSpec:
    """What ``[goal]`` and ``[success]`` say.

    :param goal: variable -> held goal value (empty for a reach goal).
    :param reach: variable -> ``(lowest, highest)`` of a reach goal's region (empty for a held goal).
    :param hold_exit: variable -> how far the held goal may be left before re-planning.
    :param success_steps: a held goal must be held over the last this many steps.
    :param tolerance: variable -> the success criterion's tolerance around the goal value.
    :param termination: what an episode the plant ends early counts as.
    :param step_reward: what each step left after such an end scores (``None``: not scored).
    """

    goal: dict[str, float] = field(default_factory=dict)
    reach: dict[str, tuple[float, float]] = field(default_factory=dict)
    hold_exit: dict[str, float] = field(default_factory=dict)
    success_steps: int = 1
    tolerance: dict[str, float] = field(default_factory=dict)
    termination: str = "failure"
    step_reward: float | None = None


def table(data: Mapping[str, Any], key: str, where: str, required: bool = False) -> dict[str, Any]:
    """``data[key]`` as a table (``{}`` when absent and not ``required``); one-line errors naming it."""
    value = data.get(key)
    if value is None:
        if required:
            raise InputError(f"{where}{key}: missing; see the schema in qreason.domainfile")
        return {}
    if not isinstance(value, dict):
        raise InputError(f"{where}{key}: expected a table, got {value!r}")
    return value


def check_keys(data: Mapping[str, Any], allowed: Sequence[str], where: str) -> None:
    """Refuse a field of ``data`` that is not in ``allowed``."""
    unknown = sorted(set(data) - set(allowed))
    if unknown:
        raise InputError(f"{where}{unknown[0]}: unknown field; known: {', '.join(allowed)}")


def _range(var: Variable) -> str:
    low = "-inf" if var.low is None else f"{var.low:g}"
    high = "inf" if var.high is None else f"{var.high:g}"
    return f"[{low}, {high}]"


def variable_values(raw: Any, where: str, variables: Sequence[Variable], positive: bool = False) -> dict[str, float]:
    """A table of ``variable = number``: known variables, finite numbers, in range (or > 0 if ``positive``)."""
    if not isinstance(raw, dict):
        raise InputError(f"{where}: expected a table of variable = value, got {raw!r}")
    by_name = {v.name: v for v in variables}
    out = {}
    for key, value in raw.items():
        if key not in by_name:
            raise InputError(f"{where}.{key}: unknown variable; known: {', '.join(by_name)}")
        x = number(value, f"{where}.{key}")
        var = by_name[key]
        if positive and x <= 0:
            raise InputError(f"{where}.{key}: must be > 0, got {x}")
        if not positive and ((var.low is not None and x < var.low) or (var.high is not None and x > var.high)):
            raise InputError(f"{where}.{key}: {x:g} lies outside the range {_range(var)} of {key}")
        out[key] = x
    return out


def _bound(value: Any, where: str) -> float:
    if isinstance(value, float) and math.isinf(value):
        return value
    if isinstance(value, str) and value.strip().lstrip("+-") == "inf":
        return -math.inf if value.strip().startswith("-") else math.inf
    return number(value, where)


def _region(raw: Any, variables: Sequence[Variable]) -> dict[str, tuple[float, float]]:
    if not isinstance(raw, dict) or not raw:
        raise InputError(f"goal.region: expected a table of variable = [lowest, highest] naming at least one "
                         f"variable, got {raw!r}")
    by_name = {v.name: v for v in variables}
    out = {}
    for key, value in raw.items():
        where = f"goal.region.{key}"
        if key not in by_name:
            raise InputError(f"{where}: unknown variable; known: {', '.join(by_name)}")
        if not (isinstance(value, list) and len(value) == 2):
            raise InputError(f"{where}: expected [lowest, highest] (inf for no bound), got {value!r}")
        low, high = _bound(value[0], f"{where}[0]"), _bound(value[1], f"{where}[1]")
        if not low < high or (math.isinf(low) and math.isinf(high)):
            raise InputError(f"{where}: need lowest < highest with one of them finite, got [{low:g}, {high:g}]")
        var = by_name[key]
        if (var.high is not None and low >= var.high) or (var.low is not None and high <= var.low):
            raise InputError(f"{where}: [{low:g}, {high:g}] lies outside the range {_range(var)} of {key}")
        out[key] = (low, high)
    return out


def parse_goal(goal_t: Mapping[str, Any], success: Mapping[str, Any], variables: Sequence[Variable],
               dt_s: float, steps: int) -> GoalSpec:
    """Validate ``[goal]`` and ``[success]`` (see the module docstring).

    :param goal_t: the ``[goal]`` table.
    :param success: the ``[success]`` table (``{}`` when absent).
    :param variables: the description's variables.
    :param dt_s: the control period.
    :param steps: the episode's steps.
    :raises InputError: the first problem, naming the field.
    """
    kind = goal_t.get("kind", "held")
    if kind not in GOAL_KINDS:
        raise InputError(f"goal.kind: expected one of {', '.join(GOAL_KINDS)}, got {kind!r}")
    check_keys(success, ("last_s", "tolerance", "terminated", "terminated_step_reward"), "success.")
    termination = success.get("terminated", "success" if kind == "reach" else "failure")
    if termination not in TERMINATIONS:
        raise InputError(f"success.terminated: expected one of {', '.join(TERMINATIONS)}, got {termination!r}")
    step_reward = (number(success["terminated_step_reward"], "success.terminated_step_reward")
                   if "terminated_step_reward" in success else None)
    if kind == "reach":
        check_keys(goal_t, ("kind", "region"), "goal.")
        for key in ("last_s", "tolerance"):
            if key in success:
                raise InputError(f"success.{key}: a reach goal succeeds when its region is entered; remove {key}")
        return GoalSpec(reach=_region(goal_t.get("region"), variables), termination=termination,
                        step_reward=step_reward)
    check_keys(goal_t, ("kind", "values", "hold_exit"), "goal.")
    if not success:
        raise InputError("success: missing; a held goal needs [success] last_s and tolerance (see qreason.domainfile)")
    goal = variable_values(goal_t.get("values"), "goal.values", variables)
    if not goal:
        raise InputError("goal.values: name at least one variable's goal value")
    hold_exit = variable_values(goal_t.get("hold_exit", {}), "goal.hold_exit", variables, positive=True)
    for key in hold_exit:
        if key not in goal:
            raise InputError(f"goal.hold_exit.{key}: {key} has no goal value (it is free)")
    last_s = number(success.get("last_s", dt_s * steps / 3), "success.last_s")
    success_steps = int(round(last_s / dt_s))
    if not 1 <= success_steps <= steps:
        raise InputError(f"success.last_s: {last_s} s must cover 1..{steps} steps of {dt_s} s")
    tolerance = variable_values(success.get("tolerance", {}), "success.tolerance", variables, positive=True)
    for key in tolerance:
        if key not in goal:
            raise InputError(f"success.tolerance.{key}: {key} has no goal value")
    return GoalSpec(goal=goal, hold_exit=hold_exit, success_steps=success_steps, tolerance=tolerance,
                    termination=termination, step_reward=step_reward)
