"""One planned episode: plan, execute reactively, detect progress and failure, re-plan, hold the goal.

:class:`PlannedEpisode` steps the plant at the domain's frequency. For the plan step
``S_i -> S_i+1`` in force it builds the executor's :class:`~qreason.executor.StepGoal` (the
landmark to reach and the way to go, the sign the velocity must take; :mod:`qreason.targets`);
when the goal is at most ``lookahead`` steps ahead it aims at the goal itself. After each control
step it abstracts the motion (sub-step interpolation, so no landmark is skipped) and compares
the states passed with the plan: a later state of the plan advances it; a state off the plan is
a *failed* transition, barred for the rest of the episode (``ExecutionSettings.bars_last``: or
until the next step succeeds; soft negative evidence: bars are ignored when they leave no plan)
and followed by a new plan from where the system is. At the goal the goal's own plan is to stay
there: the executor holds it, correcting overshoots, until the state strays beyond the hold
band, when a new plan is made (the paper's Figure 4). The hold is smooth by default
(``ExecutionSettings.hold``, :meth:`~qreason.executor.Executor.hold`): the least control the field
says brings position and speed to the goal together, where that lies within the control's limits;
elsewhere (a fast arrival) the full-scale action brakes; the field's swing: :mod:`qreason.swingway`.

>>> # trace = PlannedEpisode(task, space, model, planner, executor, ExecutionSettings(), rng).run()
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable, Sequence
from typing import Protocol

import numpy as np

from qreason.abstraction import states_passed
from qreason.delay import DelayPredictor
from qreason.errors import InputError, NoPlanError
from qreason.executor import Executor, StepGoal
from qreason.exploration import random_control
from qreason.goal import goal_states, in_band, in_region
from qreason.guard import Guard
from qreason.linearhold import LinearHold
from qreason.model import QualitativeModel
from qreason.plans import Chooser, Plan, PlanStep, choose_by
from qreason.records import EpisodeTrace, ExecutionSettings, Goal, Pair, PlanRecord
from qreason.statespace import QualitativeState, StateSpace
from qreason.swingway import SwingWay
from qreason.targets import creeping_transitions, goal_hold, region_goal, step_goal
from qreason.task import Plant, Task, terminated, true_observation

__all__ = ["PlanSource", "PlannedEpisode", "run_planned_episode"]

log = logging.getLogger(__name__)

class PlanSource(Protocol):
    """What the episode asks for plans: a :class:`~qreason.planner.Planner`, or a cache in front of one."""

    def plans(self, init: str, goal: Goal, depth: int, *, barred: Iterable[Pair] = ()) -> list[Plan]:
        """Every plan from ``init`` to ``goal`` of 1..``depth`` steps avoiding ``barred``, canonically sorted."""
        ...


class PlannedEpisode:
    """One episode along qualitative plans from the plant's start state (see the module docstring).

    :param task: the task (plant, goal, hold band, episode length).
    :param space: the qualitative state space.
    :param model: the qualitative model (region constraints give the action effects).
    :param planner: the planner, loaded with the situation's facts (anything with its ``plans``).
    :param executor: the reactive executor.
    :param settings: execution settings.
    :param rng: the source of every random choice (plan choice, random actions).
    :param choose: picks a plan from the canonically sorted candidates (default: by
        ``settings.plan_choice``, :func:`choose_by`).
    :param plant: the plant :meth:`run` runs (default: a new one from the task). Without
        :meth:`run`, a caller that steps its own plant calls :meth:`start` with the first
        observation, then :meth:`control` and :meth:`observe` once per control step.
    :param preferred: a remembered plan (its state names) to follow first when the episode starts
        in its first state; any later plan is searched as usual.
    :param guard: keeps bounded positions off their walls (:mod:`qreason.guard`; ``None``: no walls):
        where it brakes, its control replaces the executor's.
    :param linear_hold: the regulator that holds a goal over several chains (:mod:`qreason.linearhold`);
        without one, the goal of the planned variables is held as for one chain.
    :param explore_at: a plan step the learner's plans keep failing at (:mod:`qreason.exploration`):
        when it fails in this episode, random controls at their limits from there on, held for
        random times (the first on the other side of the neutral value from the one in force),
        until the goal is reached or the episode ends.
    """

    def __init__(self, task: Task, space: StateSpace, model: QualitativeModel, planner: PlanSource,
                 executor: Executor, settings: ExecutionSettings, rng: np.random.Generator,
                 choose: Chooser | None = None, plant: Plant | None = None,
                 preferred: Sequence[str] | None = None, guard: Guard | None = None,
                 linear_hold: LinearHold | None = None, explore_at: Pair | None = None) -> None:
        self.task, self.space, self.model, self.planner = task, space, model, planner
        settings = settings.resolved(task.domain.dt_s)
        self.executor, self.settings, self.rng = executor, settings, rng
        self.choose = choose if choose is not None else choose_by(settings)
        self.plant = plant  # None: a new one from the task when the episode runs
        self.guard = guard if guard is not None and guard.active else None
        self.preferred = list(preferred) if preferred else None
        domain = task.domain
        self.names = domain.names
        self.reach = bool(domain.reach)  # a region to enter (the episode ends there), not a state to hold
        self.goal_states = goal_states(space, domain)
        if not self.goal_states:
            raise InputError(f"goal: no qualitative state lies inside the goal ({dict(domain.reach or domain.goal)}); "
                             "widen the region or the variables' bands")
        # the planner's goal: the one goal state of a held goal over every variable, else the set
        self.goal_name: str | frozenset[str] = (next(iter(self.goal_states)) if len(self.goal_states) == 1
                                                and not self.reach else self.goal_states)
        self.arrived = False  # a reach goal's state entered, its region not yet: the last step's targets stay
        self.last_goal: StepGoal | None = None
        self.hold = goal_hold(task, space.planned)  # what the executor aims at in the goal: the planned variables
        self.linear_hold = linear_hold
        bands = {v.name: v.band for v in domain.variables}
        hold_time_s = getattr(executor, "hold_time_s", None)  # an executor without a smooth hold decides every step
        self.hold_time_s = (hold_time_s(self.hold, bands, domain.dt_s)
                            if settings.hold == "smooth" and hold_time_s is not None else None)
        self.hold_integral = 0.0  # the integral of the held position's error over the hold so far
        self.held_now = False  # whether the last control came from the smooth hold
        self.capture = settings.capture and bool(task.hold_exit)
        self.hold_band = [(self.names.index(n), domain.goal[n], limit, space.period_of(n))
                          for n, limit in task.hold_exit.items()]  # (column, goal, limit, period or 0)
        self.creeping = creeping_transitions(space) if settings.bar_creeping else set()
        by_field = settings.swing_by_field
        self.way = SwingWay(space, executor, self.hold, task.hold_exit, settings.pump) if by_field else None
        self.turned_in: str | None = None  # where the swing was turned since the goal ("": left since)
        self.turned, self.barred = set[Pair](), set[Pair]()  # the steps turned there; those barred
        assert settings.stuck_s is not None
        self.stuck_steps = max(1, int(round(settings.stuck_s / domain.dt_s)))
        self.goals: dict[Pair, StepGoal] = {}
        self.plan: Plan | None = None  # the state of the run: the plan in force and where in it, the hold, the bars
        self.record: PlanRecord | None = None
        self.idx = 0  # plan.states[idx] is the state the current step leaves
        self.entered = 0  # the control step at which plan.states[idx] was entered
        self.holding = False
        self.start_hold = False  # held from the start, within the goal's hold band (set by start())
        self.random_left = 0  # control steps of a random action left (no plan at all)
        self.explore_at = explore_at
        self.predictor: DelayPredictor | None = None  # the controls in flight (set by start() when delayed)
        self.exploring = False  # random controls from where the plans fail, until the goal
        self.t, self.obs, self.u = 0, np.empty(0), np.empty(0)  # set by start()
        self.now = self.obs  # the latest observation (the next one, while observe() takes it)
        self.here: QualitativeState | None = None
        self.current = ""
        steps, k, m = task.episode_steps, len(self.names), len(domain.controls)
        self.trace = EpisodeTrace(np.empty((steps, m)), np.empty((steps + 1, k)), np.empty(steps))

    # -- the plan in force ---------------------------------------------------------------------
    def new_plan(self, current: str, t: int) -> None:
        """Plan from ``current`` at step ``t`` (the goal itself: hold it; no plan: none in force)."""
        self.plan, self.record, self.idx, self.entered = None, None, 0, t
        if current in self.goal_states:
            self._at_goal()
            return
        preferred = self.preferred
        if t == 0 and preferred and preferred[0] == current and len(preferred) > 1 and not self.trace.plans:
            self._follow(Plan(tuple(PlanStep(a, b, "") for a, b in zip(preferred[:-1], preferred[1:], strict=True))),
                         t, 0)
            return
        candidates: list[Plan] = []
        for bars in dict.fromkeys((frozenset(self.barred | self.creeping), frozenset(self.barred), frozenset())):
            candidates = self.planner.plans(current, self.goal_name, self.settings.depth, barred=sorted(bars))
            if candidates or not bars:
                break
        if candidates:  # where the field says a pump should start one way, the plans that go that way
            kept = candidates if self.way is None else self.way.pump(candidates, self._values(self.now), current, (
                lambda s: self.planner.plans(s, self.goal_name, self.settings.depth, barred=sorted(bars))))
            self._follow(self.choose(kept, self.rng), t, len(kept))

    def _follow(self, plan: Plan, t: int, candidates: int) -> None:
        self.plan = plan
        self.record = PlanRecord(t, plan.to_dict(), candidates=candidates)
        self.trace.plans.append(self.record)

    def _fail(self, how: str, into: str, at: np.ndarray) -> None:
        """The plan's current step failed (``how``: ``failed`` or ``stuck``), the system ``into`` a state."""
        assert self.plan is not None and self.record is not None
        pair, record = (self.plan.states[self.idx], self.plan.states[self.idx + 1]), self.record
        record.outcome, record.failed, record.reached = how, pair, self.idx
        record.failed_into, record.failed_values = into, [float(v) for v in at]
        self.trace.failures.append(pair)
        self.barred.add(pair)

    def _after_failure(self, current: str, t: int) -> None:
        """Re-plan from ``current`` at step ``t``; or explore from here: at the step the learner asked
        to explore from, or at one that failed ``explore_repeats`` times in this episode."""
        failed, repeats = self.trace.failures[-1], self.settings.explore_repeats or 0
        if self.trace.explored_at is None and (failed == self.explore_at or (
                repeats and self.trace.failures.count(failed) >= repeats)):
            log.info("exploring from step %d, where %s -> %s keeps failing", t, *failed)
            self.trace.explored_at, self.trace.explored_from, self.exploring = t, failed, True
            self.plan, self.record, self.random_left = None, None, 0
            self._random_control(opposite=True)
            return
        self.new_plan(current, t)

    def _random_control(self, opposite: bool = False) -> None:
        """A random control (:func:`~qreason.exploration.random_control`) held for a random time
        (``task.experiment_hold_s``)."""
        lo_s, hi_s = self.task.experiment_hold_s
        self.random_left = max(1, int(round(self.rng.uniform(lo_s, hi_s) / self.task.domain.dt_s)))
        self.u = random_control(self.rng, self.task.domain.controls, self.u, self.exploring, opposite)

    def _at_goal(self) -> None:
        """In a goal state: hold a held goal; a reach goal goes on until the region itself is entered,
        aiming as the last step did."""
        self.turned_in, self.turned = None, set()
        if self.reach:
            self.arrived = True
        else:
            self.holding = True

    def _reached_goal(self, reached: int) -> None:
        assert self.record is not None
        self.record.outcome, self.record.reached = "goal", reached
        self.plan = None
        self._at_goal()

    def _advance(self, state: str, nxt: np.ndarray, t: int) -> None:
        """Compare one state the system passed with the plan in force."""
        plan = self.plan
        if self.holding or plan is None:
            if state in self.goal_states and not self.holding:
                self._at_goal()
            return
        if state in plan.states[self.idx + 1 :]:  # the next state of the plan, or one further on
            self.idx, self.entered = plan.states.index(state, self.idx + 1), t + 1
            if self.settings.bars_last == "next_step":
                self.barred.clear()
            if self.idx == len(plan.states) - 1:
                self._reached_goal(self.idx)
        elif state == plan.states[self.idx]:
            return
        elif self.reach and state in self.goal_states:  # another of the region's states: reached
            self._reached_goal(self.idx + 1)
        elif (plan.states[self.idx + 1] in self.goal_states and self.capture and self.in_hold_band(nxt)
              and self.space.moved_on(plan.states[self.idx], state)):
            # passed the goal state (too fast) but inside its hold band: reached; the hold brakes it back
            self._reached_goal(len(plan.states) - 1)
            assert self.record is not None
            self.record.captured = t + 1
        else:
            self._fail("failed", state, nxt)
            self._after_failure(state, t + 1)

    def _catch(self, obs: np.ndarray) -> bool:
        """Whether the field says the goal is in reach from ``obs`` the shorter way round (:class:`SwingWay`)."""
        return self.way is not None and self.way.catch(self._values(obs))

    def _turn(self, t: int) -> None:
        """Where the field says the swing in force turns now (:class:`SwingWay`) and a plan goes on without
        the step: end it as ``turned`` (barred, no failure), plan from here. A swing's turns: each step once,
        in the state of the first (turning short again proves the field wrong); once it swings back, anew."""
        assert self.plan is not None and self.record is not None and self.way is not None
        pair = (self.plan.states[self.idx], self.plan.states[self.idx + 1])
        if self.turned_in not in (None, self.current):  # moved on: no turn till it swings back, then anew
            back = self.way.swung_back(self._values(self.now))
            self.turned_in, self.turned = (None, set()) if back else ("", self.turned)
        if self.turned_in in (None, self.current) and pair not in self.turned and self.way.turns(
                pair, self._values(self.now)) and self.planner.plans(
                self.current, self.goal_name, self.settings.depth, barred=sorted(self.barred | {pair})):
            self.turned_in, self.record.outcome, self.record.reached = self.current, "turned", self.idx
            self.turned.add(pair)
            self.barred.add(pair)
            self.new_plan(self.current, t)

    # -- measuring -----------------------------------------------------------------------------
    def _values(self, x: np.ndarray) -> dict[str, float]:
        return dict(zip(self.names, x.tolist(), strict=True))

    def in_hold_band(self, x: np.ndarray) -> bool:
        """Whether the observation lies within the goal's hold band (``task.hold_exit``)."""
        return in_band(self.hold_band, x)

    def _target(self) -> StepGoal | None:
        """What the executor aims at now: the goal's hold, the plan step's targets, or nothing."""
        if self.holding:
            return self.hold
        if self.plan is None:
            return self.last_goal if self.arrived else None
        if len(self.plan.states) - 1 - self.idx <= self.settings.lookahead and not self.reach:
            return self.hold
        pair = (self.plan.states[self.idx], self.plan.states[self.idx + 1])
        if pair not in self.goals:
            self.goals[pair] = (region_goal(self.space, self.task.domain.reach, pair[0])
                                if self.reach and pair[1] in self.goal_states else step_goal(self.space, *pair))
        self.last_goal = self.goals[pair]
        return self.last_goal

    # -- the episode, one control step at a time ------------------------------------------------
    def start(self, obs: np.ndarray) -> None:
        """Begin at the first observation ``obs`` (the plant just reset): locate it and plan."""
        self.t, self.obs = 0, np.asarray(obs, dtype=float)
        self.now = self.obs
        self.u = np.array([c.neutral for c in self.task.domain.controls], dtype=float)
        if self.settings.delay_steps > 0:
            self.predictor = DelayPredictor(self.settings.delay_steps, self.task.domain.dt_s, self.names,
                                            getattr(self.executor, "chains", []), getattr(self.executor, "fields", {}),
                                            self.u)
        self.here = self.space.locate(self.obs)
        self.current = self.here.name
        self.start_hold = self.capture and not self.reach and (self.in_hold_band(self.obs) or self._catch(self.obs))
        if self.start_hold:  # begun within the goal's hold band: held, as if the goal had been reached
            self._at_goal()
            return
        try:
            self.new_plan(self.current, 0)
        except NoPlanError:
            self.plan = None

    def control(self) -> np.ndarray:
        """The controls for the current observation: the executor's decision for the plan in force.

        Re-plans first when the hold is lost or no plan is in force; with no plan at all, a random
        control held for a random time (``task.experiment_hold_s``).
        """
        task, t, obs = self.task, self.t, self.obs
        controls = task.domain.controls
        if self.holding and not self.in_hold_band(obs) and not (self.start_hold and self._catch(obs)):
            self.holding = False
            self.new_plan(self.current, t)
        if self.way is not None and self.plan is not None and not self.holding:
            self._turn(t)
        if self.holding:
            self.exploring = False
        if not self.holding and self.plan is None and self.random_left <= 0 and not self.arrived:
            if self.exploring:
                self._random_control()
            else:
                self.new_plan(self.current, t)
                if self.plan is None and not self.holding:  # no plan at all: a random action, then re-plan
                    self._random_control()
        goal = self._target()
        # the goal's hold is a feedback loop: it acts on the state its control first acts in
        ahead = self.predictor.predict(obs) if self.predictor is not None and self.holding else obs
        values = self._values(ahead)
        held = None
        if not self.holding:
            self.hold_integral = 0.0
        elif self.linear_hold is not None:  # a goal over several chains: the regulator
            u = self.linear_hold.control(ahead)
            held = {c.name: float(v) for c, v in zip(controls, u, strict=True)}
        elif self.hold_time_s is not None:  # the goal reached: held smoothly where it can be
            held = self.executor.hold(values, self.hold, self.hold_time_s, self.hold_integral)
            if held is None:  # full scale now: no integral wound up meanwhile
                self.hold_integral = 0.0
            else:
                self.hold_integral += self.executor.hold_error(values, self.hold) * task.domain.dt_s
        self.held_now = held is not None
        if held is not None:
            self.u = np.array([held[c.name] for c in controls])
        elif goal is not None:
            names = [c.name for c in controls]
            if ahead is not obs:  # the plan's steps act on the observation itself
                values = self._values(obs)
            left_s = math.inf if self.plan is None else (self.stuck_steps - t + self.entered) * task.domain.dt_s
            decision = self.executor.decide(values, goal, _constraint_signs(self.model, values),
                                            dict(zip(names, self.u.tolist(), strict=True)), left_s)
            self.u = np.array([decision.controls[name] for name in names])
        else:
            self.random_left -= 1
        if self.guard is not None:
            brake = self.guard.check(obs)
            if brake is not None:
                self.u = self.u.copy()
                self.u[0], self.held_now = brake, False
        if self.predictor is not None:
            self.predictor.sent(self.u)
        return self.u

    def observe(self, nxt: np.ndarray) -> None:
        """Take the observation after the control step: the states passed, progress, failure, stuck."""
        t, nxt = self.t, np.asarray(nxt, dtype=float)
        self.now = nxt
        if self.guard is not None:
            self.guard.step(self.obs, float(self.u[0]), nxt)
        there = self.space.locate(nxt)
        assert self.here is not None, "start() first"
        if there.name != self.current:
            for state in states_passed(self.space, self.obs, nxt, self.here, there, self.task.domain.dt_s):
                self._advance(state, nxt, t)
            self.current, self.here = there.name, there
            if self.arrived and there.name not in self.goal_states:  # fell back out: plan again
                self.arrived = False
        if self.plan is not None and t + 1 - self.entered > self.stuck_steps and not (
                self.way is not None and self.way.on_way(self._values(nxt))):
            self._fail("stuck", self.current, nxt)
            self._after_failure(self.current, t + 1)
        if self.start_hold:  # still held since the start (the hold lost, a plan is made: no longer)
            self.start_hold = self.holding
            self.trace.held_from_start = t + 1 if self.holding else t
        self.obs, self.t = nxt, t + 1

    def run(self) -> EpisodeTrace:
        """Run the episode on the plant; returns its trace."""
        trace = self.trace
        plant = self.plant if self.plant is not None else self.task.make_plant()
        obs = np.asarray(plant.reset(self.rng), dtype=float)
        trace.observations[0] = obs
        truth = true_observation(plant)
        if truth is not None:
            trace.true_observations = np.empty_like(trace.observations)
            trace.true_observations[0] = truth
        self.start(obs)
        for t in range(self.task.episode_steps):
            u = self.control()
            if self.held_now:
                trace.held = np.zeros(len(trace.rewards), dtype=bool) if trace.held is None else trace.held
                trace.held[t] = True
            nxt, reward = plant.step(u)
            nxt = np.asarray(nxt, dtype=float)
            trace.controls[t], trace.rewards[t], trace.observations[t + 1] = u, reward, nxt
            if trace.true_observations is not None:
                trace.true_observations[t + 1] = true_observation(plant)
            if self.reach:  # the last step's states and progress, before the episode may end
                self.observe(nxt)
            if terminated(plant):  # the plant ended the episode: nothing after it is observed
                if self.start_hold and self.holding:  # held from the start to the end
                    trace.held_from_start = t + 1
                if self.record is not None and self.plan is not None:
                    self.record.outcome, self.record.reached = "terminated", self.idx
                trace.end_at(t + 1)
                return trace
            if not self.reach:
                self.observe(nxt)
            elif in_region(self.task.domain.reach, self.names, nxt):  # entered: the goal reached, the episode ends
                if self.record is not None and self.plan is not None:
                    self._reached_goal(len(self.plan.states) - 1)
                trace.end_at(t + 1, terminated=False)
                return trace
        self.finish()
        return trace

    def finish(self) -> None:
        """Close the record of a plan still in force when the episode ends."""
        if self.record is not None and self.record.outcome == "episode_end" and self.plan is not None:
            self.record.reached = self.idx


def run_planned_episode(task: Task, space: StateSpace, model: QualitativeModel, planner: PlanSource,
                        executor: Executor, settings: ExecutionSettings, rng: np.random.Generator,
                        choose: Chooser | None = None, plant: Plant | None = None,
                        preferred: Sequence[str] | None = None) -> EpisodeTrace:
    """Run one episode along qualitative plans (:class:`PlannedEpisode`, its parameters) and return its trace."""
    return PlannedEpisode(task, space, model, planner, executor, settings, rng, choose=choose, plant=plant,
                          preferred=preferred).run()


def _constraint_signs(model: QualitativeModel, values: dict[str, float]) -> dict[tuple[str, str], int]:
    region = model.region_of(values)
    if region is None:
        return {}
    return {(c.dependent, c.action): c.sign for c in region.constraints}
