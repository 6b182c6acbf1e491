"""Explanations of a trained learner: the model in words, the plan it follows, the way back.

:func:`explain` returns an :class:`Explanation`: the model's sentences; the qualitative path the
controller took in its last planned episode from the initial state to the goal (the loop-free
sequence of qualitative states it passed, each step with the qualitative action in force); the
plans chosen in that episode and how each ended; and, for every state next to the goal (where an
overshoot lands), the plan back to the goal.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from qreason.abstraction import executed_path
from qreason.domain import Domain
from qreason.errors import InputError
from qreason.goal import goal_states
from qreason.guard import Guard
from qreason.learner import Learner
from qreason.linearhold import LinearHold
from qreason.phrasing import Phase, legend, phases
from qreason.planner import Planner
from qreason.plans import Plan, PlanStep
from qreason.quantity import display_scale, display_unit
from qreason.records import EpisodeTrace, ExecutionSettings
from qreason.statespace import StateSpace

if TYPE_CHECKING:
    from qreason.controller import Controller

__all__ = ["Explanation", "explain", "explain_controller", "path_taken"]


@dataclass
class Explanation:
    """What :func:`explain` found.

    :param model_text: the model in the paper's words.
    :param path: the loop-free qualitative path of the last planned episode, up to the goal.
    :param episode: the episode the path comes from (1-based).
    :param chosen: that episode's plans as ``(plan text, outcome, failed transition)``.
    :param returns: overshoot state -> the shortest plan back to the goal (``None``: no plan).
    :param landmarks: the discovered switching landmarks, each with why it exists.
    :param origin: for a run started with ``--init-from``, where its knowledge came from.
    :param phases: the path in control terms (:func:`qreason.phrasing.phases`).
    :param return_phases: the same for every way back.
    :param legend: how to read the notation.
    :param goal: the goal state's name.
    :param holding: how the goal is held over several chains and which walls are kept off
        (:func:`holding_sentences`; empty for a one-chain domain).
    :param explored: the episodes that explored from where the plans kept failing
        (:mod:`qreason.exploration`), one sentence each.
    """

    model_text: str
    path: Plan | None
    episode: int | None
    chosen: list[tuple[str, str, tuple[str, str] | None]] = field(default_factory=list)
    returns: dict[str, Plan | None] = field(default_factory=dict)
    landmarks: list[str] = field(default_factory=list)
    origin: list[str] = field(default_factory=list)
    phases: list[Phase] = field(default_factory=list)
    return_phases: dict[str, list[Phase]] = field(default_factory=dict)
    legend: list[str] = field(default_factory=list)
    goal: str = ""
    holding: list[str] = field(default_factory=list)
    explored: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """The explanation as plain data (``qreason explain --format json``; schema in the README)."""
        def plan(p: Plan | None) -> dict[str, Any] | None:
            return None if p is None else {**p.to_dict(), "text": p.text()}

        return {
            "model": self.model_text.splitlines(),
            "goal": self.goal,
            "episode": self.episode,
            "plan": plan(self.path),
            "phases": [ph.to_dict() for ph in self.phases],
            "chosen": [{"plan": text, "outcome": outcome, "failed": list(failed) if failed else None}
                       for text, outcome, failed in self.chosen],
            "returns": [{"from": state, "plan": plan(p),
                         "phases": [ph.to_dict() for ph in self.return_phases.get(state, [])]}
                        for state, p in sorted(self.returns.items())],
            "landmarks": list(self.landmarks),
            "holding": list(self.holding),
            "explored": list(self.explored),
            "transferred": list(self.origin),
            "legend": list(self.legend),
        }

    def text(self) -> str:
        """The explanation as plain text."""
        lines = ["The learned qualitative model:", *("  " + line for line in self.model_text.splitlines())]
        if self.origin:
            lines += ["", "Transferred:", *("  " + text for text in self.origin)]
        if self.landmarks:
            lines += ["", "Landmarks discovered while learning:", *("  " + text for text in self.landmarks)]
        if self.explored:
            lines += ["", "Explored where the plans kept failing:", *("  " + text for text in self.explored)]
        if self.path is not None:
            where = (f"episode {self.episode}, as executed" if self.episode is not None
                     else "the plan that worked, as the controller remembers it")
            lines += ["", f"The plan the controller follows ({where}):", "  " + self.path.text()]
            if self.phases:
                lines += ["", "In control terms:"]
                lines += [f"  {i}. {ph.text()}" for i, ph in enumerate(self.phases, 1)]
            if self.chosen:
                lines += ["", "The plans it chose in that episode, in order:"]
            for text, outcome, failed in self.chosen:
                why = f" (failed at {failed[0]} -> {failed[1]})" if failed else ""
                lines.append(f"  [{outcome}{why}] {text}")
        else:
            lines += ["", "No planned episode yet: train for more episodes than the experimentation ones."]
        if self.holding:
            lines += ["", "At the goal and at the walls:", *("  " + text for text in self.holding)]
        if self.returns:
            lines += ["", "After an overshoot, the way back to the goal:"]
            for state, plan in sorted(self.returns.items()):
                lines.append(f"  from {state}: {plan.text() if plan is not None else 'no plan'}")
                if self.return_phases.get(state):
                    lines.append("    " + "; then ".join(ph.text() for ph in self.return_phases[state]))
        if self.legend:
            lines += ["", "How to read this:", *("  " + text for text in self.legend)]
        return "\n".join(lines) + "\n"


def path_taken(learner: Learner, episode: int) -> Plan | None:
    """The loop-free qualitative path of ``episode`` (1-based) from its start to the goal's first arrival
    (``None`` also for an episode held from its start: the regulator's, no plan's)."""
    if learner.space is None or learner.traces[episode - 1].held_from_start:
        return None
    found = executed_path(learner.space, learner.task.domain, learner.traces[episode - 1])
    if found is None:
        return None
    states, actions = found
    goal = states[-1]
    edges = learner.planner().knowledge(goal).edges
    return Plan(tuple(
        PlanStep(a, b, act, edges.get((a, b), ("", False))[1])
        for a, b, act in zip(states[:-1], states[1:], actions, strict=True)
    ))


def explain(learner: Learner, depth: int | None = None) -> Explanation:
    """Explain what ``learner`` has learned (see the module docstring)."""
    if learner.model is None or learner.space is None:
        raise InputError("the run has no model yet; train past the experimentation episodes first")
    depth = depth or learner.settings.execution.depth
    planned = [s for s in learner.summaries if s.kind == "planned"]
    episode = None
    path = None
    for s in reversed(planned):
        path = path_taken(learner, s.episode)
        if path is not None:
            episode = s.episode
            break
    chosen = []
    if episode is not None:
        for p in learner.summaries[episode - 1].plans:
            steps = p["plan"]
            plan = Plan(tuple(
                PlanStep(a, b, act, hyp)
                for a, b, act, hyp in zip(steps["states"][:-1], steps["states"][1:], steps["actions"], steps["assumed"],
                                          strict=True)
            ))
            chosen.append((plan.text(), p["outcome"], tuple(p["failed"]) if p["failed"] else None))
    domain = learner.task.domain
    landmarks = [sw.reason(domain.variable(sw.variable).unit) for sw in learner.switches]
    explained = _explained(learner.model.to_text(), path, episode, chosen, landmarks, _origin(learner),
                           learner.space, domain, learner.execution, learner.planner(), depth)
    explained.holding = holding_sentences(learner.linear_hold, Guard.of(learner.task, learner.traces), domain)
    explained.explored = explored_sentences(learner.traces, domain.dt_s)
    return explained


def explored_sentences(traces: list[EpisodeTrace], dt_s: float) -> list[str]:
    """One sentence per episode that explored from where the plans kept failing (:mod:`qreason.exploration`)."""
    out = []
    for episode, trace in enumerate(traces, 1):
        pair, step = getattr(trace, "explored_from", None), trace.explored_at
        if pair is not None and step is not None:
            out.append(f"episode {episode}: {pair[0]} -> {pair[1]} had failed in each of the planned episodes "
                       f"before; from step {step} ({step * dt_s:g} s) on, random controls at their limits "
                       "until the goal")
    return out


def holding_sentences(hold: LinearHold | None, guard: Guard, domain: Domain) -> list[str]:
    """The goal's regulator and the wall guard in words (gains in display units per unit of each variable)."""
    out = []
    if hold is not None:
        for row, u0, control in zip(hold.gain, hold.u0, domain.controls, strict=True):
            terms = []
            for name, k in zip(hold.names, row, strict=True):
                unit = domain.variable(name).unit
                scale = display_scale(unit)
                terms.append(f"{k / scale:.4g} {control.unit} per {display_unit(unit)} of {name}")
            out.append(f"{control.name} holds every goal variable at once: {control.name} = "
                       f"{u0:.3g} {control.unit} minus {', '.join(terms)} off the goal, clipped to "
                       f"[{control.low:g}, {control.high:g}] {control.unit} (the LQR of a linear model fitted on "
                       f"{hold.samples} samples near the goal)")
    for wall in guard.walls:
        unit = domain.variable(wall.position).unit
        line = guard.responses.get(wall.position)
        fitted = line.line if line is not None else None
        how = (f"{wall.velocity}' = {fitted[0]:.3g} + {fitted[1]:.3g} {domain.controls[0].name}, from every step seen"
               if fitted is not None else "no line fitted yet")
        out.append(f"{wall.position} is kept within [{wall.low:g}, {wall.high:g}] {unit}: braked at full force when "
                   f"it would not stop {wall.margin:g} {unit} short of an end ({how})")
    return out


def _explained(model_text: str, path: Plan | None, episode: int | None,
               chosen: list[tuple[str, str, tuple[str, str] | None]], landmarks: list[str], origin: list[str],
               space: StateSpace, domain: Domain, execution: ExecutionSettings, planner: Planner,
               depth: int) -> Explanation:
    """The explanation's common part: the ways back around the goal, the phases, the legend."""
    goals = goal_states(space, domain)
    returns: dict[str, Plan | None] = {}
    if len(goals) == 1 and not domain.reach:  # one goal state held: the ways back after an overshoot
        goal = next(iter(goals))
        around = [[v, *qs.neighbours(v)] for qs, v in zip(space.spaces, space.parse_state(goal).values, strict=True)]
        for values in itertools.product(*around):
            name = "/".join(v.label for v in values)
            if name == goal:
                continue
            plans = planner.plans(name, goal, depth)
            returns[name] = plans[0] if plans else None
    else:  # a region (a reach goal, or variables left free): the path's last state is the goal it entered
        goal = path.steps[-1].dst if path is not None and path.steps else ""
    return Explanation(
        model_text, path, episode, chosen, returns, landmarks, origin,
        phases=phases(path, space, domain, execution, goal) if path is not None else [],
        return_phases={s: phases(p, space, domain, execution, goal) for s, p in returns.items() if p is not None},
        legend=legend(space, domain, execution), goal=goal,
    )


def explain_controller(controller: Controller) -> Explanation:
    """Explain an exported controller: its model, the plan that worked (as remembered), the ways back.

    A controller file keeps no episodes, so the plan is the one it follows first, with each step's
    action as the planner labels it; there are no chosen plans to list.
    """
    space, domain = controller.space, controller.task.domain
    path = None
    if controller.preferred:
        goal = controller.preferred[-1]
        edges = controller.planner.knowledge(goal).edges
        states = controller.preferred
        path = Plan(tuple(PlanStep(a, b, *edges.get((a, b), ("", False)))
                          for a, b in zip(states[:-1], states[1:], strict=True)))
    explained = _explained(controller.model.to_text(), path, None, [], [], [], space, domain, controller.execution,
                           controller.planner, controller.execution.depth)
    explained.holding = holding_sentences(controller.linear_hold, controller.guard, domain)
    return explained


def _origin(learner: Learner) -> list[str]:
    """Where a transferred run's knowledge came from, and what the new plant made of it."""
    if learner.transferred_from is None:
        return []
    from qreason.transfer import transfer_report

    rep = transfer_report(learner)
    src = rep["source"]

    def verdict(flag: bool | None, what: str) -> str:
        return f"{what} {'unchanged' if flag else 'changed'}" if flag is not None else f"{what} not checked yet"

    lines = [f"from {src['folder']} ({src['domain']}, seed {src['seed']}, {src['episodes']} episodes, "
             f"plant {src['plant'] or 'as described'}): model, state space, landmarks, transitions and "
             f"the plan that worked; execution parameters re-learned here",
             f"{verdict(rep['model_unchanged'], 'the model is')}; {verdict(rep['plan_unchanged'], 'the plan is')}"]
    lines += [f"- {c}" for c in rep["model_changes"] or []]
    if rep["landmarks_dropped"]:
        dropped = ", ".join(f"{m['variable']} = {m['value']:.4g}" for m in rep["landmarks_dropped"])
        lines.append(f"- the first episode's shortest plans reached the goal by a shorter way, turning short nowhere: "
                     f"the switching landmark(s) ({dropped}, internal units) are not needed on this plant")
    return lines
