"""One planned episode: plan, execute reactively, detect progress and failure, re-plan, hold the goal.

:func:`run_planned_episode` steps the plant at the domain's frequency. For the plan step
``S_i -> S_i+1`` in force it builds the executor's :class:`~qreason.executor.StepGoal` (the
landmark to reach and the way to go, the sign the velocity must take); when the goal is at most
``lookahead`` steps ahead it aims at the goal itself. After each control step it abstracts the
motion (sub-step interpolation, so no landmark is skipped) and compares the states passed with
the plan: the next state advances the plan; a state off the plan is a *failed* transition,
barred for the rest of the episode (``ExecutionSettings.bars_last``: or until the next step
succeeds; soft negative evidence: bars are ignored when they leave no plan) and followed by a
new plan from where the system is. At the goal the goal's own plan is
to stay there: the executor holds it, correcting overshoots, until the state strays beyond the
hold band, when a new plan is made (the paper's Figure 4).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from qreason.abstraction import abstract_trace
from qreason.errors import InputError, NoPlanError
from qreason.executor import Executor, StepGoal
from qreason.model import QualitativeModel
from qreason.planner import Plan, Planner, PlanStep
from qreason.samples import wrap
from qreason.statespace import QualitativeState, QuantitySpace, QValue, StateSpace
from qreason.task import Plant, Task

__all__ = ["PlanRecord", "EpisodeTrace", "ExecutionSettings", "run_planned_episode", "step_goal"]

log = logging.getLogger(__name__)
Pair = tuple[str, str]


@dataclass(frozen=True)
class ExecutionSettings:
    """Settings of plan execution.

    :param depth: plans have 1..depth steps.
    :param plan_choice: ``shortest`` (uniform among the shortest plans) or ``uniform`` (uniform
        among all plans up to ``depth``, the paper's choice).
    :param lookahead: aim at the goal itself once it is at most this many plan steps ahead.
    :param stuck_s: a plan step that takes longer than this counts as failed.
    :param rate_per_step: the control's change per step (``None``: bang-bang).
    :param max_time_s: infinite time estimates are capped here in eq. (1).
    :param bars_last: how long a failed transition stays barred: ``episode`` (the rest of the
        episode) or ``next_step`` (until the next plan step that succeeds; on a pendulum that
        pumps, a bar kept all episode forces full rotations).
    :param bar_creeping: also bar every *creeping* transition, a position entering a landmark
        while its velocity stays zero (``interval/zero -> landmark/zero``): observed when the
        system drifts into a band, it cannot be executed on purpose. Soft, like every bar.
    :param capture: a step into the goal that passes the goal state (a position moves on) but
        stays inside the goal's hold band (the task's ``hold_exit``) counts as reaching the goal:
        a swing a little too fast is then held and braked back, instead of failing its last step
        and being re-planned (often the long way round). A swing that stops short is not captured.
    """

    depth: int = 12
    plan_choice: str = "shortest"
    lookahead: int = 2
    stuck_s: float = 2.0
    rate_per_step: float | None = None
    max_time_s: float = 20.0
    bars_last: str = "episode"
    bar_creeping: bool = False
    capture: bool = True

    def __post_init__(self) -> None:
        if self.bars_last not in ("episode", "next_step"):
            raise InputError(f"bars_last must be episode or next_step, got {self.bars_last!r}")


@dataclass
class PlanRecord:
    """A plan chosen during an episode and how it ended.

    :param step: the control step at which it was chosen.
    :param plan: the plan's states, actions and assumed marks.
    :param outcome: ``goal``, ``failed``, ``stuck`` or ``episode_end``.
    :param failed: the transition that failed, if any.
    :param reached: how many of its steps were carried out.
    :param candidates: how many plans it was chosen from (0: a remembered plan, not a search).
    :param failed_into: the state the system went to instead, when a step failed.
    :param failed_values: the numeric state (one value per variable) when the failure was seen.
    """

    step: int
    plan: dict
    outcome: str = "episode_end"
    failed: Pair | None = None
    reached: int = 0
    candidates: int = 0
    failed_into: str | None = None
    failed_values: list[float] | None = None


@dataclass
class EpisodeTrace:
    """What an episode did.

    :param controls: ``(T, m)`` applied control values.
    :param observations: ``(T + 1, k)`` observed states.
    :param rewards: ``(T,)`` the plant's rewards (performance only).
    :param plans: the plans chosen, in order.
    :param failures: the transitions that failed, in order.
    :param kind: ``planned`` or ``experiment``.
    """

    controls: np.ndarray
    observations: np.ndarray
    rewards: np.ndarray
    plans: list[PlanRecord] = field(default_factory=list)
    failures: list[Pair] = field(default_factory=list)
    kind: str = "planned"


def _direction(qs: QuantitySpace, a: QValue, b: QValue) -> int:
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
    landmark it leaves (beyond the band); one staying on a landmark while its velocity must
    become zero holds the landmark. A velocity aims at zero, or just past the zero band in the
    sign it must take.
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
                    velocities[qs.variable] = 1.5 * qs.band
                elif b.sign == "neg":
                    velocities[qs.variable] = -1.5 * qs.band
            continue
        deriv = space.derivative_of(qs.variable)
        if b == a:
            if a.is_point and deriv is not None:
                dv = b_state.values[space.names.index(deriv)]
                if dv.sign == "zero":
                    positions[qs.variable] = (a.lo, 0)
            continue
        d = _direction(qs, a, b)
        if b.is_point:
            positions[qs.variable] = (b.lo, d)
        else:
            positions[qs.variable] = (a.lo + d * 1.5 * qs.band, d)
    return StepGoal(positions, velocities)


def goal_hold(task: Task) -> StepGoal:
    """The goal's own plan: stay at the goal values (positions the shorter way, velocities to them)."""
    domain = task.domain
    velocity_names = set(domain.velocities())
    positions = {n: (v, 0) for n, v in domain.goal.items() if n not in velocity_names}
    velocities = {n: v for n, v in domain.goal.items() if n in velocity_names}
    return StepGoal(positions, velocities)


def _constraint_signs(model: QualitativeModel, values: dict[str, float]) -> dict[tuple[str, str], int]:
    region = model.region_of(values)
    if region is None:
        return {}
    return {(c.dependent, c.action): c.sign for c in region.constraints}


def run_planned_episode(
    task: Task,
    space: StateSpace,
    model: QualitativeModel,
    planner: Planner,
    executor: Executor,
    settings: ExecutionSettings,
    rng: np.random.Generator,
    choose: Callable[[Sequence[Plan], np.random.Generator], Plan] | None = None,
    plant: Plant | None = None,
    preferred: Sequence[str] | None = None,
) -> EpisodeTrace:
    """Run one episode along qualitative plans from the plant's start state.

    :param task: the task (plant, goal, hold band, episode length).
    :param space: the qualitative state space.
    :param model: the qualitative model (region constraints give the action effects).
    :param planner: the planner, loaded with the situation's facts.
    :param executor: the reactive executor.
    :param settings: execution settings.
    :param rng: the source of every random choice (plan choice, random actions).
    :param choose: picks a plan from the canonically sorted candidates (default: by
        ``settings.plan_choice``).
    :param plant: the plant to run (default: a new one from the task).
    :param preferred: a remembered plan (its state names) to follow first when the episode starts
        in its first state; any later plan is searched as usual.
    """
    domain = task.domain
    names = domain.names
    controls_spec = domain.controls
    plant = plant if plant is not None else task.make_plant()
    steps = task.episode_steps
    obs_all = np.empty((steps + 1, len(names)))
    u_all = np.empty((steps, len(controls_spec)))
    rewards = np.empty(steps)
    obs = np.asarray(plant.reset(rng), dtype=float)
    obs_all[0] = obs
    u = np.array([c.neutral for c in controls_spec], dtype=float)
    goal_name = space.locate([domain.goal[n] for n in names]).name
    hold = goal_hold(task)
    capture = settings.capture and bool(task.hold_exit)

    def in_hold_band(x: np.ndarray) -> bool:
        """Whether the observation lies within the goal's hold band (``task.hold_exit``)."""
        return all(_distance(space, n, float(x[names.index(n)]), domain.goal[n]) <= lim
                   for n, lim in task.hold_exit.items())
    trace = EpisodeTrace(u_all, obs_all, rewards)
    barred: set[Pair] = set()
    creeping = creeping_transitions(space) if settings.bar_creeping else set()
    stuck_steps = max(1, int(round(settings.stuck_s / domain.dt_s)))

    plan: Plan | None = None
    record: PlanRecord | None = None
    idx = 0  # plan.states[idx] is the state the current step leaves
    entered = 0  # the control step at which plan.states[idx] was entered
    holding = False
    random_left = 0

    def new_plan(current: str, t: int) -> None:
        nonlocal plan, record, idx, entered, holding
        plan, record, idx, entered = None, None, 0, t
        if current == goal_name:
            holding = True
            return
        if t == 0 and preferred and preferred[0] == current and len(preferred) > 1:
            plan = Plan(tuple(PlanStep(a, b, "") for a, b in zip(preferred[:-1], preferred[1:], strict=True)))
            record = PlanRecord(t, plan.to_dict(), candidates=0)
            trace.plans.append(record)
            return
        candidates: list[Plan] = []
        for bars in dict.fromkeys((frozenset(barred | creeping), frozenset(barred), frozenset())):
            candidates = planner.plans(current, goal_name, settings.depth, barred=sorted(bars))
            if candidates or not bars:
                break
        if not candidates:
            return
        if choose is not None:
            plan = choose(candidates, rng)
        elif settings.plan_choice == "shortest":
            shortest = [p for p in candidates if len(p) == len(candidates[0])]
            plan = shortest[int(rng.integers(len(shortest)))]
        else:
            plan = candidates[int(rng.integers(len(candidates)))]
        record = PlanRecord(t, plan.to_dict(), candidates=len(candidates))
        trace.plans.append(record)

    def fail(t: int, how: str, into: str, at: np.ndarray) -> None:
        assert plan is not None and record is not None
        pair = (plan.states[idx], plan.states[idx + 1])
        record.outcome, record.failed, record.reached = how, pair, idx
        record.failed_into, record.failed_values = into, [float(v) for v in at]
        trace.failures.append(pair)
        barred.add(pair)

    goals: dict[Pair, StepGoal] = {}

    def goal_of(src: str, dst: str) -> StepGoal:
        if (src, dst) not in goals:
            goals[(src, dst)] = step_goal(space, src, dst)
        return goals[(src, dst)]

    here = space.locate(obs)
    current = here.name
    try:
        new_plan(current, 0)
    except NoPlanError:
        plan = None
    for t in range(steps):
        values = dict(zip(names, obs.tolist(), strict=True))
        if holding and not in_hold_band(obs):
            holding = False
            new_plan(current, t)
        if not holding and plan is None and random_left <= 0:
            new_plan(current, t)
            if plan is None and not holding:  # no plan at all: a random action, then re-plan
                lo_s, hi_s = task.experiment_hold_s
                random_left = max(1, int(round(rng.uniform(lo_s, hi_s) / domain.dt_s)))
                u = np.array([rng.uniform(c.low, c.high) for c in controls_spec])
        if holding:
            goal = hold
        elif plan is not None:
            ahead = len(plan.states) - 1 - idx
            goal = hold if ahead <= settings.lookahead else goal_of(plan.states[idx], plan.states[idx + 1])
        else:
            goal = None
        if goal is not None:
            decision = executor.decide(values, goal, _constraint_signs(model, values), dict(zip(
                [c.name for c in controls_spec], u.tolist(), strict=True)))
            u = np.array([decision.controls[c.name] for c in controls_spec])
        else:
            random_left -= 1
        nxt, reward = plant.step(u)
        nxt = np.asarray(nxt, dtype=float)
        u_all[t], rewards[t], obs_all[t + 1] = u, reward, nxt
        there = space.locate(nxt)
        located = there.name
        if located != current:
            if _adjacent(space, here, there):
                passed = [located]
            else:  # a landmark may have been skipped within the step: interpolate
                passed = [dst for _, dst, _ in abstract_trace(space, np.vstack([obs, nxt]), domain.dt_s)]
            for state in passed or [located]:
                if holding or plan is None:
                    if state == goal_name and not holding:
                        holding = True
                    continue
                if state == plan.states[idx + 1]:
                    idx, entered = idx + 1, t + 1
                    if settings.bars_last == "next_step":
                        barred.clear()
                    if idx == len(plan.states) - 1:
                        record.outcome, record.reached = "goal", idx  # type: ignore[union-attr]
                        plan, holding = None, True
                elif state in plan.states[idx + 2 :]:
                    idx, entered = plan.states.index(state, idx + 2), t + 1
                    if settings.bars_last == "next_step":
                        barred.clear()
                    if idx == len(plan.states) - 1:
                        record.outcome, record.reached = "goal", idx  # type: ignore[union-attr]
                        plan, holding = None, True
                elif (state != plan.states[idx] and plan.states[idx + 1] == goal_name and capture
                      and in_hold_band(nxt) and _moved_on(space, plan.states[idx], state)):
                    # passed the goal state (too fast) but inside its hold band: reached; the hold brakes it back
                    record.outcome, record.reached = "goal", len(plan.states) - 1  # type: ignore[union-attr]
                    plan, holding = None, True
                elif state != plan.states[idx]:
                    fail(t, "failed", state, nxt)
                    new_plan(state, t + 1)
            current, here = located, there
        if plan is not None and t + 1 - entered > stuck_steps:
            fail(t, "stuck", current, nxt)
            new_plan(current, t + 1)
        obs = nxt
    if record is not None and record.outcome == "episode_end" and plan is not None:
        record.reached = idx
    return trace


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


def _moved_on(space: StateSpace, src: str, dst: str) -> bool:
    """Whether some position has a different value in ``dst`` than in ``src`` (not stopped short)."""
    a, b = space.parse_state(src), space.parse_state(dst)
    return any(x != y for name, x, y in zip(space.names, a.values, b.values, strict=True)
               if space.derivative_of(name) in space.names)  # positions whose velocity is observed


def _adjacent(space: StateSpace, a: QualitativeState, b: QualitativeState) -> bool:
    """Whether every variable keeps its value or moves to a neighbouring one from ``a`` to ``b``."""
    return all(x == y or y in qs.neighbours(x) for qs, x, y in zip(space.spaces, a.values, b.values, strict=True))


def _distance(space: StateSpace, name: str, x: float, goal: float) -> float:
    """``|x - goal|``, the short way round for a circular variable."""
    qs = space.space(name)
    d = x - goal
    return abs(float(wrap(d, qs.period))) if qs.circular and qs.period else abs(d)
