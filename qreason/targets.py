"""The executor's targets for a plan step, and the transitions no executor can carry out on purpose.

A plan step ``S_i -> S_i+1`` becomes a :class:`~qreason.executor.StepGoal` (:func:`step_goal`):
the landmark each position must reach and the way to go, and the sign each velocity must take.
The goal's own plan is to stay there (:func:`goal_hold`). :func:`creeping_transitions` lists the
steps that happen only by drifting (a position entering a landmark while its velocity is zero).

>>> # goal = step_goal(space, "-180..-90/pos", "-90/pos")   # reach -90 deg moving up
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from qreason.defaults import PAST_BAND
from qreason.executor import StepGoal
from qreason.goal import held_values, value_inside
from qreason.quantity import QuantitySpace, QValue
from qreason.records import Pair
from qreason.statespace import QualitativeState, StateSpace
from qreason.task import Task

__all__ = ["step_goal", "region_goal", "goal_hold", "creeping_transitions", "direction"]


def direction(qs: QuantitySpace, a: QValue, b: QValue) -> int:
    """Which way a variable moves from value ``a`` to the neighbouring value ``b`` (+1 up, -1 down)."""
    if qs.circular:
        top = qs.values()[-1]
        if a == top and b == qs.values()[0]:
            return 1
        if a == qs.values()[0] and b == top:
            return -1
    return 1 if b.lo >= a.hi else -1


def step_goal(space: StateSpace, src: str, dst: str) -> StepGoal:
    """The executor's targets for the plan step ``src -> dst``.

    A position entering a landmark aims at it; one entering an interval aims just past the
    landmark it leaves (:data:`~qreason.defaults.PAST_BAND` bands beyond it); one staying on a
    landmark while its velocity must become zero holds the landmark. A velocity aims at zero, or
    just past the zero band in the sign it must take.

    :param space: the state space the states are named in.
    :param src: the state the step leaves.
    :param dst: the state it enters.
    """
    a_state, b_state = space.parse_state(src), space.parse_state(dst)
    positions: dict[str, tuple[float, int]] = {}
    velocities: dict[str, float] = {}
    velocity_names = {y for _, y in space.derivatives}
    for qs, a, b in zip(space.spaces, a_state.values, b_state.values, strict=True):
        if qs.velocity or qs.variable in velocity_names:
            if b != a or b.sign == "zero":
                if b.sign == "zero":
                    velocities[qs.variable] = 0.0
                elif b.sign == "pos":
                    velocities[qs.variable] = PAST_BAND * qs.band
                elif b.sign == "neg":
                    velocities[qs.variable] = -PAST_BAND * qs.band
            continue
        deriv = space.derivative_of(qs.variable)
        if b == a:
            if a.is_point and deriv is not None:
                dv = b_state.values[space.names.index(deriv)]
                if dv.sign == "zero":
                    positions[qs.variable] = (a.lo, 0)
            continue
        d = direction(qs, a, b)
        if b.is_point:
            positions[qs.variable] = (b.lo, d)
        else:
            positions[qs.variable] = (a.lo + d * PAST_BAND * qs.band, d)
    return StepGoal(positions, velocities)


def region_goal(space: StateSpace, region: Mapping[str, tuple[float, float]], src: str) -> StepGoal:
    """The executor's targets for a step into a reach goal's region from state ``src``.

    Only what the region asks: each position or velocity outside its range aims just past the
    threshold it must cross (:data:`~qreason.defaults.PAST_BAND` bands), a position moving towards
    it; a variable already inside, or free, has no target (no braking at the goal).

    :param space: the state space.
    :param region: variable -> ``(lowest, highest)``.
    :param src: the state the step leaves.
    """
    state = space.parse_state(src)
    positions: dict[str, tuple[float, int]] = {}
    velocities: dict[str, float] = {}
    velocity_names = {y for _, y in space.derivatives}
    for qs, v in zip(space.spaces, state.values, strict=True):
        if qs.variable not in region:
            continue
        low, high = region[qs.variable]
        if value_inside(v, low, high):
            continue
        # just past the threshold it must cross (a landmark there counts as inside: its band straddles it)
        up = v.lo < low
        past = low + PAST_BAND * qs.band if up else high - PAST_BAND * qs.band
        if qs.velocity or qs.variable in velocity_names:
            velocities[qs.variable] = past
        else:
            positions[qs.variable] = (past, 1 if up else -1)
    return StepGoal(positions, velocities)


def goal_hold(task: Task, planned: Iterable[str] | None = None) -> StepGoal:
    """The goal's own plan: stay at the goal values (positions the shorter way, velocities to them).

    :param task: the task (its domain's goal values and derivative chains).
    :param planned: only these variables' goal values (default: every one).
    """
    domain = task.domain
    velocity_names = set(domain.velocities())
    values = held_values(domain)  # a held position's velocity the goal leaves out: held at zero
    keep = set(values if planned is None else planned)
    goal = {n: v for n, v in values.items() if n in keep}
    positions = {n: (v, 0) for n, v in goal.items() if n not in velocity_names}
    velocities = {n: v for n, v in goal.items() if n in velocity_names}
    return StepGoal(positions, velocities)


def creeping_transitions(space: StateSpace) -> set[Pair]:
    """Every ``interval/zero -> landmark/zero`` transition of a position whose velocity is observed.

    :param space: the state space.
    """
    chains = [(space.names.index(x), space.names.index(y)) for x, y in space.derivatives
              if x in space.names and y in space.names]
    out: set[Pair] = set()
    for state in space.states():
        for i, j in chains:
            a, w = state.values[i], state.values[j]
            if a.is_point or w.sign != "zero":
                continue
            for b in space.spaces[i].neighbours(a):
                if b.is_point:
                    values = list(state.values)
                    values[i] = b
                    out.add((state.name, QualitativeState(tuple(values)).name))
    return out
