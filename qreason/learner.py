"""The learning loop: experiment, induce, abstract, plan, execute, feed back, every episode.

>>> # learner = Learner(qreason.domains.get_task("cartpole"), LearnerSettings(seed=0))
>>> # for _ in range(10): print(learner.run_episode())

The first ``experimentation`` episodes apply random forces of random durations. After each of
them, and after every later episode, the learner refines what it knows from all observations:
the qualitative model (Padé + tree; a re-induced model replaces the old one only if its regions
or constraints differ, or a boundary moved by more than ``boundary_tolerance``), the state
space (landmarks from the model, the initial and goal values; circularity discovered from the
traces), the observed transitions, and the reachable-acceleration field. Each planned episode
then follows qualitative plans (:mod:`qreason.episode`), the plan that worked first
(:mod:`qreason.memory`). No reward is used for learning: it is recorded as the performance
measure only. A run may start from knowledge carried over from another (:meth:`Learner.from_knowledge`).
"""

from __future__ import annotations

import logging
import time
import weakref
from dataclasses import asdict, replace
from typing import Any

import numpy as np

from qreason.abstraction import abstract_traces
from qreason.acceleration import AccelerationField, FieldSums
from qreason.assembly import chains, hold_supported, make_executor, make_planner
from qreason.delay import applied_controls
from qreason.episode import PlannedEpisode
from qreason.errors import InputError
from qreason.estimator import EstimatingPlant, StateEstimator
from qreason.executor import Chain, Executor
from qreason.experiment import estimate_delay, random_episode, traces_samples
from qreason.exploration import repeated_failure
from qreason.guard import Guard
from qreason.knowledge import StartingKnowledge
from qreason.linearhold import LinearHold, blas_libraries, fit_linear_hold, needs_linear_hold
from qreason.memory import PlanMemory
from qreason.model import QualitativeModel, model_changes
from qreason.planner import Planner
from qreason.plannercache import CachedPlans, KeptPlanner
from qreason.plans import choose_by
from qreason.records import EpisodeSummary, EpisodeTrace, ExecutionSettings, LearnerSettings
from qreason.regions import Induction, TreeOptions, induce_full, make_settings
from qreason.samples import Samples
from qreason.situation import situation_facts
from qreason.statespace import StateSpace, planned_variables
from qreason.switching import SwitchingLandmark
from qreason.task import Plant, Task
from qreason.timelimit import TimeLimit
from qreason.transitions import TransitionTable

__all__ = ["LearnerSettings", "EpisodeSummary", "Learner"]

log = logging.getLogger(__name__)

class Learner:
    """The qualitative learner of one task (see the module docstring).

    :param task: the task.
    :param settings: the run's settings.
    """

    def __init__(self, task: Task, settings: LearnerSettings | None = None) -> None:
        self.task = task
        self.settings = settings or LearnerSettings()
        self.rng = np.random.default_rng(self.settings.seed)
        self.traces: list[EpisodeTrace] = []
        self.samples: Samples | None = None
        self.model: QualitativeModel | None = None
        self.induction: Induction | None = None
        self.space: StateSpace | None = None
        self.transitions = TransitionTable()
        self.fields: dict[str, AccelerationField] = {}
        self.top_speeds: dict[str, float] = {}
        self._speeds_seen: dict[str, tuple[int, float]] = {}  # traces counted into top_speeds, and their max
        self._field_sums: dict[str, FieldSums] = {}  # per planned position, the samples its field holds
        self.linear_hold: LinearHold | None = None  # the goal's regulator when it holds an unplanned chain
        self._blas: Any = None  # threadpoolctl's view of the BLAS libraries, for the regulator's fits
        self.delay_estimate: int | None = None  # the actuator's delay estimated from the experiments
        self.summaries: list[EpisodeSummary] = []
        self.memory = PlanMemory(self.settings.discover_landmarks, self.settings.switch_tolerance,
                                 self.settings.switch_margin)
        self.experiment_episodes = self.settings.experimentation
        self._circular: set[str] = set()
        self._abstracted = 0  # evidence and traces already abstracted into self.transitions
        self._sampled = 0  # traces already turned into samples (copies of samples held are dropped)
        # knowledge carried over from another run (from_knowledge); empty for a run from scratch
        self.prior_traces: list[EpisodeTrace] = []  # evidence of transitions only
        self.prior_dt_s = self.task.domain.dt_s  # their step time
        self.prior_delay_steps = 0  # their plant's delay (their transitions' actions: the controls applied)
        self.model_check: float | None = None  # a carried-over model stands while this share of labels agree
        self.transferred_from: dict[str, Any] | None = None  # where carried-over knowledge came from
        # rebuilt, never saved
        self._plant: Plant | None = None  # built at the first episode (explaining a run builds none)
        self.time_limit = TimeLimit()  # on each grounding and solving call (--time-limit); not saved
        self._planners = self._kept_planner()

    @classmethod
    def from_knowledge(cls, task: Task, settings: LearnerSettings, knowledge: StartingKnowledge) -> Learner:
        """A learner for ``task`` that starts from carried-over ``knowledge`` instead of from nothing.

        The model, the circular variables, the failure counts, the switching landmarks and the plan
        that worked are taken as they are; the evidence episodes are abstracted over the state space
        built from them; the acceleration fields serve until the first episode's samples re-fit them.

        :param task: the task to learn now.
        :param settings: the run's settings.
        :param knowledge: what is carried over (:class:`~qreason.knowledge.StartingKnowledge`).
        """
        learner = cls(task, settings)
        learner.model = knowledge.model
        learner._circular = set(knowledge.circular)
        learner.prior_traces = list(knowledge.evidence)
        if knowledge.evidence_dt_s is not None:
            learner.prior_dt_s = knowledge.evidence_dt_s
        learner.prior_delay_steps = knowledge.evidence_delay_steps
        learner.transitions = TransitionTable(failed=dict(knowledge.failed))
        learner.memory.switches = list(knowledge.switches)
        learner.memory.remembered = knowledge.remembered
        learner.memory.retry_shortest = knowledge.retry_shortest
        learner.fields = dict(knowledge.fields)
        learner.top_speeds = dict(knowledge.top_speeds)
        learner.experiment_episodes = knowledge.experimentation
        learner.model_check = knowledge.model_check
        learner.transferred_from = knowledge.origin
        if knowledge.model is not None:
            learner.space = learner._space_for(knowledge.model)
            learner._abstract_evidence()
            learner._update_preferred()
        return learner

    # -- checkpoints ---------------------------------------------------------------------------
    _TRANSIENT = ("task", "_planners", "_plant", "time_limit", "_blas")

    def state(self) -> dict[str, Any]:
        """Everything needed to continue the run (the random generator's state included).

        The task (which holds the plant factory) and the planner (a clingo control) are not
        part of it: :meth:`from_state` takes the task again and rebuilds the planner.
        """
        return {k: v for k, v in self.__dict__.items() if k not in self._TRANSIENT}

    @classmethod
    def from_state(cls, task: Task, state: dict[str, Any]) -> Learner:
        """A learner continuing from :meth:`state` on ``task``.

        :raises InputError: the state was written by a qreason from before the plan memory
            (:mod:`qreason.memory`); it cannot be continued faithfully.
        """
        if "memory" not in state or not isinstance(state.get("settings"), LearnerSettings):
            raise InputError("the checkpoint was written by an older qreason (before its plan memory); "
                             "start a new run, or train it again with this version")
        learner = cls(task, state["settings"])
        learner.__dict__.update({k: v for k, v in state.items() if k not in cls._TRANSIENT})
        if "_sampled" not in state and learner.samples is not None:  # an earlier version's: its samples say
            learner._sampled = int(learner.samples["episode"].max()) + 1
        return learner

    def set_time_limit(self, limit: TimeLimit) -> None:
        """Limit each grounding and solving call from now on (a planner built before is rebuilt)."""
        self.time_limit = limit
        self._planners = self._kept_planner()

    @property
    def plant(self) -> Plant:
        """The plant episodes run on, built from the task on first use (seen through the state
        estimator where the settings say the sensors are noisy, :mod:`qreason.estimator`)."""
        if self._plant is None:
            plant = self.task.make_plant()
            noise = dict(self.settings.sensor_noise)
            self._plant = EstimatingPlant(plant, StateEstimator.for_task(self.task, noise, self.chains())) \
                if noise else plant
        return self._plant

    @property
    def circular(self) -> set[str]:
        """The variables discovered to be circular."""
        return set(self._circular)

    @property
    def switches(self) -> list[SwitchingLandmark]:
        """The switching landmarks discovered (or carried over), the one being tuned first."""
        return self.memory.switches

    def preferred_plan(self) -> list[str] | None:
        """The plan that worked, re-expressed over the current state space (``None``: none yet)."""
        return self.memory.preferred

    # -- the loop ------------------------------------------------------------------------------
    @property
    def episode(self) -> int:
        """Episodes run so far."""
        return len(self.traces)

    def run_episode(self) -> EpisodeSummary:
        """Run the next episode (experimentation or planned) and learn from it."""
        start = time.perf_counter()
        used_preferred = False
        if self.episode < self.experiment_episodes:
            trace = self._experiment()
        else:
            assert self.space is not None and self.model is not None
            self._update_preferred()
            preferred, execution = self.memory.plan_for_episode(), self.settings.execution
            used_preferred = preferred is not None
            if execution.hold == "smooth" and not self._hold_supported():
                execution = replace(execution, hold="bang-bang")  # the full-scale hold teaches the field first
            explore_at = None if used_preferred and not self.memory.tuned else repeated_failure(  # trapped: explore
                self.traces, [s.balanced for s in self.summaries], self.settings.explore_after)
            trace = PlannedEpisode(
                self.task, self.space, self.model, self._plans_source(), self.executor(),
                execution, self.rng, plant=self.plant, preferred=preferred, guard=Guard.of(self.task, self.traces),
                linear_hold=self.linear_hold, explore_at=explore_at,
                choose=choose_by(execution, self.transitions.failed, self.transitions.counts()),
            ).run()
        if isinstance(self.plant, EstimatingPlant):  # the raw readings beside the estimates
            trace.readings = np.array(self.plant.readings[: len(trace.observations)])
        self._feedback(trace)
        succeeded = bool(self.task.success(trace.measured, trace.terminated))
        if trace.kind == "planned":  # run on another plant's fields (no sample here yet): no trial of a switch
            self.memory.after_episode(trace, used_preferred and self.samples is not None, self.space, self.task.domain)
        if self.episode >= self.experiment_episodes:
            self.refine()
            if self.episode == self.experiment_episodes and self._needs_more_experiments():
                self.experiment_episodes += 1
        self._update_preferred()
        summary = EpisodeSummary(
            episode=self.episode, kind=trace.kind, reward=self.task.episode_reward(trace.rewards, trace.terminated),
            balanced=succeeded, plans=[asdict(p) for p in trace.plans], failures=list(trace.failures),
            wall_time_s=time.perf_counter() - start, terminated=trace.terminated, steps=len(trace.rewards),
            gym_return=getattr(self.plant, "episode_return", None),  # a gymnasium plant's own return
            explored_at=trace.explored_at,
        )
        self.summaries.append(summary)
        return summary

    def _update_preferred(self) -> None:
        """Keep the plan that worked expressed over the current space (data for the next episode and the writers)."""
        if self.memory.remembered is not None and self.space is not None:
            self.memory.update_preferred(self.space, self.task.domain,
                                         lambda goal: self._plans_source().planner.knowledge(goal).edges)
        else:
            self.memory.preferred = None

    def _hold_supported(self) -> bool:
        """Whether the samples know the goal enough for the smooth hold (:func:`~qreason.assembly.hold_supported`)."""
        return hold_supported(self.task, self.samples, self.fields, self.chains(planned_only=True))

    def _needs_more_experiments(self) -> bool:
        """Whether the model just induced from the experiments has a boundary the samples do not support."""
        if self.transferred_from is not None or self.episode >= self.settings.experiment_limit:
            return False
        assert self.induction is not None
        loose = [(n, b, g) for n, b, g in self.induction.boundary_support() if g > self.settings.support_gap]
        for name, bound, gap in loose:
            log.info("experimenting once more: the boundary %s = %.4g lies in a gap of %.4g without samples",
                     name, bound, gap)
        return bool(loose)

    def _experiment(self) -> EpisodeTrace:
        """One experimentation episode (:func:`~qreason.experiment.random_episode`; informed or not)."""
        previous = [t.controls[0] for t in self.traces if t.kind == "experiment"][-1:]
        return random_episode(self.task, self.plant, self.rng, previous[0] if previous else None,
                              alternate=self.settings.alternate_experiments, guard=Guard.of(self.task, self.traces),
                              informed=self.settings.experiments == "informed")[0]

    # -- feedback and refinement ---------------------------------------------------------------
    def _feedback(self, trace: EpisodeTrace) -> None:
        """Add the episode's trace and samples; failed transitions become negative evidence."""
        self.traces.append(trace)
        if self.space is None or not self._circular:
            probe = StateSpace.from_domain(self.task.domain)
            found = probe.discover_circular(trace.observations)
            self._circular |= {qs.variable for qs in found.spaces if qs.circular}
        for src, dst in trace.failures:
            self.transitions.add_failure(src, dst)

    def _samples_of(self, traces: list[EpisodeTrace], first: int) -> Samples:
        return traces_samples(self.task, traces, first, self.chains(), self.settings.drop_switch_samples,
                              self.settings.execution.delay_steps, bool(self.settings.sensor_noise))

    def refine(self) -> None:
        """Refine the model with the new samples, rebuild the state space if it changed, abstract the
        new traces into transitions, refit the acceleration field.

        The model is induced from every sample so far: the first time (and whenever the variables'
        topology changed) from scratch, afterwards incrementally (:meth:`~qreason.regions.Induction.extend`:
        only the new samples are labelled; the fields add only the new samples' sums).
        """
        domain = self.task.domain
        periods = {n: span for n in sorted(self._circular) if (span := domain.variable(n).span) is not None}
        units = {v.name: v.unit for v in domain.variables}
        settings = make_settings(
            [c.name for c in domain.controls], list(self.task.dependents), list(self.task.conditional),
            periods, units=units,
            tree=TreeOptions(ccp_alpha=self.settings.tree_ccp_alpha, max_samples=self.settings.max_tree_samples))
        if self.settings.estimate_delay and self.delay_estimate is None:  # before the first samples are made
            self.delay_estimate = estimate_delay(self.task, self.traces, self.chains(), estimated=bool(
                self.settings.sensor_noise))
            log.info("the actuator's delay, estimated from the experiments: %d steps", self.delay_estimate)
            self.settings = replace(self.settings, execution=replace(self.settings.execution,
                                                                     delay_steps=self.delay_estimate))
        if self.induction is None or self.induction.settings != settings:
            self.samples = self._samples_of(self.traces, 0)
            self._field_sums = {}  # new samples: every field from them again
            if len(self.samples) == 0 and self.traces:
                caps = ", ".join(f"{v} = {x:g}" for v, x in self.task.speed_limits.items()) or "none"
                raise InputError(f"no induction sample is left from {len(self.traces)} episodes: every step "
                                 f"reaches a speed limit ({caps}) or the episodes ended at once; raise speed_limit "
                                 "to the plant's real cap")
            self.induction = induce_full(self.samples, settings, self.rng)
            self.samples = self.induction.samples  # copies left out
            carried = self.model
            if (self.model_check is not None and carried is not None
                    and self.induction.agreement(carried) >= self.model_check):
                self.induction = self.induction.with_model(carried)  # the evidence agrees: keep it
        else:
            done = self._sampled
            if done < len(self.traces):
                more = self._samples_of(self.traces[done:], done)
                if not len(more):  # episodes the plant ended at once: nothing new to label
                    pass
                elif self.model_check is None:
                    self.induction = self.induction.extend(more, self.rng, agreement=self.settings.refit_agreement)
                else:  # a transferred model: checked against all of the new plant's labels so far
                    self.induction = self.induction.extend(more, self.rng, agreement=0.0)
                    if not self.induction.agreement(self.induction.model) >= self.model_check:
                        self.induction = self.induction.relearned(self.rng)
                self.samples = self.induction.samples
        self._sampled = len(self.traces)
        induced = self.induction.model
        if self.model is None or model_changes(self.model, induced, self.settings.boundary_tolerance):
            self.model = induced
        space = self._space_for(self.model)
        if space != self.space:
            self.space = space
            self.transitions = TransitionTable(failed=dict(self.transitions.failed))
            self._abstracted = 0
        self._abstract_evidence()
        self._fit_fields()
        self._fit_linear_hold()

    def _fit_linear_hold(self) -> None:
        """The goal's regulator (:mod:`qreason.linearhold`), where the goal holds a chain no plan covers."""
        assert self.samples is not None and self.space is not None
        chains, planned = self.chains(), self.space.planned or self.task.domain.names
        periods = {c.position: c.period for c in chains if c.period is not None}
        needed = needs_linear_hold(self.task.domain.goal, planned, chains)
        self._blas = self._blas or (blas_libraries() if needed else None)  # found once (reading /proc: ms)
        self.linear_hold = (fit_linear_hold(self.task, self.samples, chains, planned, periods, self.linear_hold,
                                            blas=self._blas) if needed else None)

    def _abstract_evidence(self) -> None:
        """Abstract the episodes not yet abstracted (a source run's first) into observed transitions."""
        assert self.space is not None
        domain, controls = self.task.domain, list(self.task.domain.controls)
        evidence, prior = self.prior_traces + self.traces, len(self.prior_traces)
        neutral = np.array([c.neutral for c in controls])
        batch = []
        for k in range(self._abstracted, len(evidence)):
            trace, first = evidence[k], evidence[k].held_from_start  # the steps held from the start: no evidence
            if first < len(trace.rewards):
                applied = applied_controls(trace.controls, self.settings.execution.delay_steps if k >= prior
                                           else self.prior_delay_steps, neutral)
                batch.append((trace.observations[first:], self.prior_dt_s if k < prior else domain.dt_s,
                              applied[first:]))
        for steps in abstract_traces(self.space, batch, controls):  # in one array: a new space abstracts all
            self.transitions.add_steps(steps)
        self._abstracted = len(evidence)

    def _space_for(self, model: QualitativeModel) -> StateSpace:
        """The state space of ``model`` with the discovered switching landmarks added."""
        domain = self.task.domain
        space = StateSpace.from_domain(domain, model, circular=self._circular,
                                       planned=planned_variables(domain, model))
        for sw in self.switches:
            space = space.with_landmark(sw.variable, sw.value)
        return space

    def _fit_fields(self) -> None:
        """The reachable-acceleration field of every planned chain, and the top speeds seen."""
        domain, control, samples = self.task.domain, self.task.domain.controls[0], self.samples
        assert samples is not None
        for chain in self.chains(planned_only=True):
            pos, vel = chain.position, chain.velocity
            var = domain.variable(pos)
            bounds = (var.low, var.high) if var.low is not None and var.high is not None else None
            self._field_sums[pos] = FieldSums.brought_up(  # the field from the new samples only
                self._field_sums.get(pos), samples[pos], samples[chain.acceleration], samples[control.name],
                (control.low, control.high), chain.period, bounds)
            self.fields[pos] = self._field_sums[pos].field()
            done, top = self._speeds_seen.get(vel, (0, -np.inf))  # a running max over the traces: exact
            top = max([top] + [float(np.abs(t.observations[:, domain.names.index(vel)]).max())
                               for t in self.traces[done:]])
            self.top_speeds[vel], self._speeds_seen[vel] = top, (len(self.traces), top)

    # -- the parts the episode uses -------------------------------------------------------------
    def situation(self) -> str:
        """The self-contained facts of the current situation (``transitions.lp``)."""
        if self.space is None:
            raise InputError("no situation yet: run the experimentation episodes first")
        return situation_facts(self.space, self.model, self.transitions)

    def planner(self) -> Planner:
        """A planner loaded with the current state space, model and observed transitions.

        Failures are kept as evidence (with counts) in :attr:`transitions` and in
        ``transitions.lp``, but the loop gives them to the planner only as bars for the episode
        in which they happened (soft negative evidence): a permanent bar cuts the goal off.
        """
        assert self.space is not None
        return self._planners.grounded_for(self.space, self.model, self.transitions.observed)

    def _kept_planner(self) -> KeptPlanner:
        """The loop's planner, grounded again only where the situation changes more than names (shipped rules)."""
        me = weakref.ref(self)  # no reference cycle: a finished learner's clingo controls go at once

        def build(space: StateSpace, model: QualitativeModel | None, observed: TransitionTable) -> Planner:
            learner = me()
            assert learner is not None
            return make_planner(learner.settings, space, model, observed, time_limit=learner.time_limit)

        return KeptPlanner(build, relabel=self.settings.rules_dir is None)

    def _plans_source(self) -> CachedPlans:
        assert self.space is not None
        return self._planners.plans_for(self.space, self.model, self.transitions.observed)

    def chains(self, planned_only: bool = False) -> list[Chain]:
        """The derivative chain of every induced acceleration, with its period once discovered circular
        (``planned_only``: those plans are made over; the goal's regulator holds the others)."""
        planned = self.space.planned if planned_only and self.space is not None else None
        return [c for c in chains(self.task, self._circular) if planned is None or c.position in planned]

    def executor(self) -> Executor:
        """The executor with the current acceleration fields and top speeds."""
        return make_executor(self.task, self.settings.execution, self._circular, self.fields, self.top_speeds)

    @property
    def execution(self) -> ExecutionSettings:
        """The execution settings with every time put in the domain's own time (:meth:`ExecutionSettings.resolved`)."""
        return self.settings.execution.resolved(self.task.domain.dt_s)
