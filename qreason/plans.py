"""Qualitative plans as values: steps, plans, what the rules derived for a query, query timings.

A :class:`Plan` is a sequence of :class:`PlanStep` s, each a transition between two qualitative
states labelled with the qualitative action that produces it (``assumed`` when it rests on a
continuity hypothesis). :func:`choose_plan` draws one uniformly with the caller's generator.

>>> plan = Plan((PlanStep("-180/zero", "-180..-90/pos", "F:inc"), PlanStep("-180..-90/pos", "-90/pos", "F:inc")))
>>> plan.states
('-180/zero', '-180..-90/pos', '-90/pos')
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from qreason.errors import NoPlanError
from qreason.records import ExecutionSettings, Pair

__all__ = ["PlanStep", "Plan", "Knowledge", "Timing", "Chooser", "choose_plan", "choose_by", "choice_pool",
           "cheapest", "failure_rates", "plan_cost"]


@dataclass(frozen=True)
class PlanStep:
    """One step of a plan.

    :param src: the state the step leaves.
    :param dst: the state it reaches.
    :param action: the qualitative action producing it, ``"F:dec"`` (controls comma-separated).
    :param assumed: whether the step rests on a hypothesis rather than an observation.
    """

    src: str
    dst: str
    action: str
    assumed: bool = False

    def arrow(self) -> str:
        """``-[F:dec]->``; ``->`` when every control is ``std``; ``~`` instead of ``-`` when assumed."""
        dash = "~" if self.assumed else "-"
        moving = [p for p in self.action.split(",") if p and not p.endswith(":std")]
        return f"{dash}[{','.join(moving)}]{dash}>" if moving else f"{dash}>"


@dataclass(frozen=True)
class Plan:
    """A qualitative plan: a simple path of labelled steps.

    :param steps: the steps, in order.
    """

    steps: tuple[PlanStep, ...]
    __transient__ = ("states",)  # computed once (the executor reads it at every control step)

    @cached_property
    def states(self) -> tuple[str, ...]:
        """The states visited, first to last."""
        return (self.steps[0].src, *(s.dst for s in self.steps)) if self.steps else ()

    @property
    def actions(self) -> tuple[str, ...]:
        """The action of every step."""
        return tuple(s.action for s in self.steps)

    def __len__(self) -> int:
        return len(self.steps)

    def sort_key(self) -> tuple[int, tuple[str, ...]]:
        """The canonical order: shorter first, then by the state names."""
        return (len(self.steps), self.states)

    def text(self) -> str:
        """``-180/zero -[F:dec]-> -180..-90/neg -> ...`` (``~>`` marks an assumed step)."""
        parts = [self.steps[0].src] if self.steps else []
        for s in self.steps:
            parts += [s.arrow(), s.dst]
        return " ".join(parts)

    def to_dict(self) -> dict[str, Any]:
        """``{"states": [...], "actions": [...], "assumed": [...]}``."""
        return {
            "states": list(self.states),
            "actions": list(self.actions),
            "assumed": [s.assumed for s in self.steps],
        }


@dataclass(frozen=True)
class Knowledge:
    """What the rules derived for a query, before any plan is searched.

    :param edges: usable transition -> ``(action, assumed)``.
    :param rejected: observed transitions the physics rules out.
    :param refuted: hypotheses that failed.
    """

    edges: dict[Pair, tuple[str, bool]]
    rejected: tuple[Pair, ...] = ()
    refuted: tuple[Pair, ...] = ()

    def assumed(self) -> list[Pair]:
        """The usable transitions that rest on a hypothesis, sorted."""
        return sorted(p for p, (_, hyp) in self.edges.items() if hyp)


@dataclass
class Timing:
    """Seconds spent in the last query, and what it found.

    :param ground_s: grounding done by the query (0 when nothing new had to be grounded).
    :param solve_s: setting the externals and solving, including reading the models.
    :param plans: how many plans were enumerated.
    :param truncated: whether ``max_plans`` stopped the enumeration.
    """

    ground_s: float = 0.0
    solve_s: float = 0.0
    plans: int = 0
    truncated: bool = False


def choose_plan(plans: Sequence[Plan], rng: np.random.Generator) -> Plan:
    """One plan, uniformly at random, drawn with the caller's seeded generator.

    :param plans: the plans (in :meth:`Planner.plans`'s canonical order, so a seed gives one choice).
    :param rng: the generator.
    :raises NoPlanError: ``plans`` is empty.
    """
    if not plans:
        raise NoPlanError("no plan to choose from")
    return plans[int(rng.integers(len(plans)))]


#: Picks one plan from the canonically sorted candidates with the episode's generator.
Chooser = Callable[[Sequence[Plan], np.random.Generator], Plan]


def failure_rates(failed: Mapping[Pair, int], seen: Mapping[Pair, int]) -> dict[Pair, float]:
    """The share of failures among the tries of every transition that failed: ``f / (n + f + 1)``
    with ``f`` its failures in plans and ``n`` the times it was observed (the one keeps a single
    failure of a transition never seen below certainty).

    >>> failure_rates({("a", "b"): 3}, {("a", "b"): 1, ("b", "c"): 5})
    {('a', 'b'): 0.6}
    """
    return {pair: f / (seen.get(pair, 0) + f + 1) for pair, f in sorted(failed.items()) if f > 0}


def plan_cost(plan: Plan, rates: Mapping[Pair, float], failure_cost_steps: float) -> float:
    """A plan's expected cost in steps: each step one, plus ``failure_cost_steps`` times its failure rate."""
    return len(plan) + failure_cost_steps * sum(rates.get((step.src, step.dst), 0.0) for step in plan.steps)


def cheapest(plans: Sequence[Plan], rates: Mapping[Pair, float], failure_cost_steps: float) -> list[Plan]:
    """The plans of least :func:`plan_cost`, in their given order (with no failure known: the shortest)."""
    costs = [plan_cost(p, rates, failure_cost_steps) for p in plans]
    best = min(costs, default=0.0)
    return [p for p, c in zip(plans, costs, strict=True) if c <= best + 1e-9]


def choice_pool(settings: ExecutionSettings, failed: Mapping[Pair, int] | None = None,
                seen: Mapping[Pair, int] | None = None) -> Callable[[Sequence[Plan]], list[Plan]]:
    """The plans ``settings.plan_choice`` chooses among, in their given order: the shortest, all, or
    (``reliable``) the cheapest by the evidence ``failed`` (failures in plans) and ``seen``
    (observations), pair -> count; with no evidence given, ``reliable`` is ``shortest``."""
    if settings.plan_choice == "reliable":
        rates, cost = failure_rates(failed or {}, seen or {}), settings.failure_cost_steps
        return lambda plans: cheapest(plans, rates, cost)
    if settings.plan_choice == "shortest":
        return lambda plans: [p for p in plans if len(p) == len(plans[0])]
    return list


def choose_by(settings: ExecutionSettings, failed: Mapping[Pair, int] | None = None,
              seen: Mapping[Pair, int] | None = None, deterministic: bool = False) -> Chooser:
    """The plan choice ``settings.plan_choice`` names (:func:`choice_pool`): uniform among its plans,
    or (``deterministic``) the first of them, a shortest one where the evidence ranks none lower."""
    pool = choice_pool(settings, failed, seen)
    if deterministic:
        return lambda plans, rng: pool(plans)[0]
    return lambda plans, rng: choose_plan(pool(plans), rng)
