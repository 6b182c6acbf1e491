"""The learning loop: experiment, induce, abstract, plan, execute, feed back, every episode.

>>> # from sim.domains import get_task
>>> # learner = Learner(get_task("cartpole"), LearnerSettings(seed=0))
>>> # for _ in range(10): print(learner.run_episode())

The first ``experimentation`` episodes apply random forces of random durations. After each of
them, and after every later episode, the learner refines what it knows from all observations:
the qualitative model (Padé + tree; a re-induced model replaces the old one only if its regions
or constraints differ, or a boundary moved by more than ``boundary_tolerance``), the state
space (landmarks from the model, the initial and goal values; circularity discovered from the
traces), the observed transitions, and the reachable-acceleration field. Each planned episode
then follows qualitative plans (:mod:`qreason.episode`). No reward is used for learning: it is
recorded as the performance measure only.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from qreason.abstraction import abstract_trace, executed_path
from qreason.acceleration import AccelerationField
from qreason.episode import EpisodeTrace, ExecutionSettings, PlanRecord, run_planned_episode
from qreason.errors import InputError
from qreason.executor import Chain, ControlTranslation, Executor
from qreason.model import QualitativeModel, model_changes
from qreason.planner import Planner, situation_facts
from qreason.regions import Induction, TreeOptions, induce_full, make_settings
from qreason.samples import Samples, random_schedule, samples_from_positions
from qreason.statespace import StateSpace
from qreason.switching import SwitchingLandmark, straight_into_goal, trial_passed, turned_short
from qreason.task import Task
from qreason.transitions import TransitionTable

__all__ = ["LearnerSettings", "EpisodeSummary", "Learner"]

log = logging.getLogger(__name__)

TRANSITION_MODES = ("hypotheses", "observed")


@dataclass(frozen=True)
class LearnerSettings:
    """Settings of a training run.

    :param seed: seeds the run's one ``numpy.random.Generator``.
    :param experimentation: random experimentation episodes before the first plan.
    :param transitions: ``hypotheses`` (observed transitions plus the continuity hypotheses
        into the goal) or ``observed`` (the paper's literal variant: observed transitions only).
    :param execution: plan execution settings (depth, plan choice, lookahead, ...).
    :param rules_dir: an edited copy of the ASP rules (``None``: the shipped ones).
    :param boundary_tolerance: a re-induced model replaces the current one when a region
        boundary moved further than this (radians for angles), or its structure changed.
    :param discover_landmarks: split an interval where a plan turned short of its landmark, keep
        the plan that worked and tune the switching point by bisection (:mod:`qreason.switching`).
    :param switch_tolerance: bisection stops when the bracket on ``u`` is narrower than this.
    :param switch_margin: once tuned, switch this much (in ``u``) on the safe side (noise).
    :param max_tree_samples: the regions' tree is fitted on at most this many labelled samples,
        spread evenly over the run (every sample is still labelled by Padé).
    :param refit_agreement: after an episode, the regions are learned again only when fewer than
        this share of the new samples' labels agree with the current model (``None``: always).
    :param drop_switch_samples: leave out every sample whose acceleration straddles a control
        switch (``u_{k-1} != u_k``): its averaged control is not the one that produced it (on a
        plant whose acceleration follows the current control alone, e.g. Pendulum-v1).
    :param max_experimentation: experiment on, one random episode at a time up to this many in
        all, while a region boundary of the induced model lies in a gap of the labelled samples
        wider than ``support_gap`` (the tree put it where no sample says where the constraint
        changes); equal to ``experimentation``: never more; ``None``: 6, or ``experimentation`` if
        that is more.
    :param support_gap: the widest such gap still counted as support (units of the conditional
        variable; radians for angles).
    :param alternate_experiments: an experimentation episode whose random schedule would start
        pushing the same way as the previous one's is mirrored about the neutral control (as
        likely, and it starts the other way): the departures from the start state both ways are
        observed, and so are both sides of a symmetric system. Without it, seed 9 under 20 N noise
        pushed right first in all three experiments, and every plan had to begin with a swing the
        other way and back.
    """

    seed: int = 0
    experimentation: int = 3
    transitions: str = "hypotheses"
    execution: ExecutionSettings = field(default_factory=ExecutionSettings)
    rules_dir: str | None = None
    boundary_tolerance: float = math.radians(5.0)
    discover_landmarks: bool = True
    switch_tolerance: float = 0.02
    switch_margin: float = 0.0
    max_tree_samples: int | None = 12000
    refit_agreement: float | None = 0.98
    drop_switch_samples: bool = False
    max_experimentation: int | None = None
    support_gap: float = math.radians(20.0)
    alternate_experiments: bool = True

    @property
    def experiment_limit(self) -> int:
        """The most experimentation episodes (``max_experimentation``, or its default)."""
        return self.max_experimentation if self.max_experimentation is not None else max(6, self.experimentation)

    def __post_init__(self) -> None:
        if self.transitions not in TRANSITION_MODES:
            raise InputError(f"transitions must be one of {TRANSITION_MODES}, got {self.transitions!r}")
        if self.experimentation < 1:
            raise InputError("at least one experimentation episode is needed to induce a model")
        if self.max_experimentation is not None and self.max_experimentation < self.experimentation:
            raise InputError(f"max_experimentation ({self.max_experimentation}) must be at least experimentation "
                             f"({self.experimentation})")
        if self.execution.plan_choice not in ("shortest", "uniform"):
            raise InputError(f"plan choice must be shortest or uniform, got {self.execution.plan_choice!r}")
        if self.execution.depth < 1:
            raise InputError(f"depth must be >= 1, got {self.execution.depth}")


@dataclass
class EpisodeSummary:
    """One episode's outcome.

    :param episode: 1-based episode number.
    :param kind: ``experiment`` or ``planned``.
    :param reward: the episode reward (mean of the step rewards).
    :param balanced: whether the task's success criterion held.
    :param plans: the plans chosen and how each ended.
    :param failures: the failed transitions.
    :param wall_time_s: the episode's wall time, refinement included.
    """

    episode: int
    kind: str
    reward: float
    balanced: bool
    plans: list[dict] = field(default_factory=list)
    failures: list[tuple[str, str]] = field(default_factory=list)
    wall_time_s: float = 0.0


class _CachedPlans:
    """Remembers a planner's answers until its situation changes (the same query recurs every episode)."""

    def __init__(self, planner: Planner) -> None:
        self.planner = planner
        self._answers: dict[tuple, list] = {}

    def plans(self, init: str, goal: str, depth: int, *, barred: Iterable[tuple[str, str]] = ()) -> list:
        """:meth:`Planner.plans`, from memory when asked the same before."""
        key = (init, goal, depth, tuple(sorted(barred)))
        if key not in self._answers:
            self._answers[key] = self.planner.plans(init, goal, depth, barred=barred)
        return self._answers[key]

    def clear(self) -> None:
        """Forget every answer (the situation changed)."""
        self._answers.clear()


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
        self.summaries: list[EpisodeSummary] = []
        self._planner: Planner | None = None
        self._planner_key: tuple | None = None
        self._cache: _CachedPlans | None = None
        self._cached_pairs: set[tuple[str, str]] = set()
        self._abstracted = 0  # traces already abstracted into self.transitions
        self._circular: set[str] = set()
        self._plant = task.make_plant()
        self.switches: list[SwitchingLandmark] = []
        self.remembered: EpisodeTrace | None = None  # the episode of the plan that worked
        self._trial_u = 0.0
        self._preferred: list[str] | None = None
        self._preferred_key: tuple | None = None
        self.experiment_episodes = self.settings.experimentation
        self.model_check: float | None = None  # a transferred model stands while this share of labels agree
        self.transferred_from: dict[str, Any] | None = None  # where a transferred start came from
        self.prior_traces: list[EpisodeTrace] = []  # a source run's episodes: evidence of transitions only
        self.prior_dt_s = self.task.domain.dt_s  # their step time
        self.dropped_switches: list[SwitchingLandmark] = []  # transferred landmarks a shorter way made needless
        self.retry_shortest = False  # next planned episode: the shortest plans first, not the remembered one
        self.shortest_retry: str | None = None  # how that try ended: "worked" or "failed"

    # -- checkpoints ---------------------------------------------------------------------------
    _TRANSIENT = ("task", "_planner", "_planner_key", "_plant", "_cache", "_cached_pairs")

    def state(self) -> dict[str, Any]:
        """Everything needed to continue the run (the random generator's state included).

        The task (which holds the plant factory) and the planner (a clingo control) are not
        part of it: :meth:`from_state` takes the task again and rebuilds the planner.
        """
        return {k: v for k, v in self.__dict__.items() if k not in self._TRANSIENT}

    @classmethod
    def from_state(cls, task: Task, state: dict[str, Any]) -> Learner:
        """A learner continuing from :meth:`state` on ``task``."""
        settings = state["settings"]
        for name, old in (("alternate_experiments", False), ("max_experimentation", settings.experimentation)):
            if name not in settings.__dict__:  # a checkpoint from before the field: keep the run as it was
                object.__setattr__(settings, name, old)
        if "capture" not in settings.execution.__dict__:
            object.__setattr__(settings.execution, "capture", False)
        learner = cls(task, settings)
        learner.__dict__.update(state)
        if isinstance(learner.remembered, int):  # checkpoints before 0.2 kept an episode index
            learner.remembered = learner.traces[learner.remembered]
        return learner

    @property
    def circular(self) -> set[str]:
        """The variables discovered to be circular."""
        return set(self._circular)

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
            preferred = None if self.retry_shortest else self.preferred_plan()
            used_preferred = preferred is not None
            if self.switches:
                self._trial_u = self.switches[0].tuner.value
            trace = run_planned_episode(
                self.task, self.space, self.model, self._plans_source(), self.executor(),  # type: ignore[arg-type]
                self.settings.execution, self.rng, plant=self._plant, preferred=preferred,
            )
        self._feedback(trace)
        if trace.kind == "planned" and self.retry_shortest:
            self._after_shortest_retry(trace)
        elif trace.kind == "planned":
            self._learn_switch(trace, used_preferred)
        if self.episode >= self.experiment_episodes:
            self.refine()
            if self.episode == self.experiment_episodes and self._needs_more_experiments():
                self.experiment_episodes += 1
        summary = EpisodeSummary(
            episode=self.episode,
            kind=trace.kind,
            reward=float(np.mean(trace.rewards)),
            balanced=bool(self.task.success(trace.observations)),
            plans=[asdict(p) for p in trace.plans],
            failures=list(trace.failures),
            wall_time_s=time.perf_counter() - start,
        )
        self.summaries.append(summary)
        return summary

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
        """One episode of random forces held for random durations."""
        domain = self.task.domain
        steps = self.task.episode_steps
        limits = [(c.low, c.high) for c in domain.controls]
        plant = self._plant
        obs = [np.asarray(plant.reset(self.rng), dtype=float)]
        forces = np.empty((steps, len(limits)))
        previous = [t.controls[0] for t in self.traces if t.kind == "experiment"][-1:]
        for j, (lo, hi) in enumerate(limits):
            scale = max(abs(lo), abs(hi))
            f, _ = random_schedule(self.rng, 1, steps, domain.dt_s, scale, self.task.experiment_hold_s)
            schedule = f[0]
            neutral = domain.controls[j].neutral
            if (self.settings.alternate_experiments and previous
                    and np.sign(schedule[0] - neutral) == np.sign(previous[0][j] - neutral)):
                schedule = 2 * neutral - schedule  # mirrored: as likely, and it starts the other way
            forces[:, j] = np.clip(schedule, lo, hi)
        rewards = np.empty(steps)
        for t in range(steps):
            nxt, rewards[t] = plant.step(forces[t])
            obs.append(np.asarray(nxt, dtype=float))
        return EpisodeTrace(forces, np.array(obs), rewards, kind="experiment")

    # -- feedback and refinement ---------------------------------------------------------------
    def _episode_samples(self, trace: EpisodeTrace, episode: int) -> Samples:
        """Induction samples of one episode: per chain, action, position, velocity, acceleration."""
        domain = self.task.domain
        names = domain.names
        columns: dict[str, np.ndarray] = {}
        for chain in self.chains():
            for j, control in enumerate(domain.controls):
                part = samples_from_positions(
                    trace.observations[:, names.index(chain.position)], trace.controls[:, j], domain.dt_s,
                    chain.period, self.task.speed_limits.get(chain.velocity), action_name=control.name,
                    position_name=chain.position,
                )
                columns.update(part.columns)
        if self.settings.drop_switch_samples:
            k = columns["step"].astype(int)
            same = np.all(trace.controls[k - 1] == trace.controls[k], axis=1)
            columns = {n: c[same] for n, c in columns.items()}
        columns["episode"] = np.full(len(next(iter(columns.values()))), float(episode))
        return Samples(columns)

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
        parts = [self._episode_samples(tr, first + e) for e, tr in enumerate(traces)]
        return Samples({n: np.concatenate([p[n] for p in parts]) for n in parts[0].names})

    def refine(self) -> None:
        """Refine the model with the new samples, rebuild the state space if it changed, abstract the
        new traces into transitions, refit the acceleration field.

        The model is induced from every sample so far: the first time (and whenever the
        variables' topology changed) from scratch, afterwards incrementally
        (:meth:`~qreason.regions.Induction.extend`: only the new samples are labelled, the
        regions are learned again from all labels).
        """
        domain = self.task.domain
        periods = {n: domain.variable(n).span for n in sorted(self._circular)}
        units = {v.name: v.unit for v in domain.variables}
        settings = make_settings(
            [c.name for c in domain.controls], list(self.task.dependents), list(self.task.conditional),
            periods, units=units, tree=TreeOptions(max_samples=self.settings.max_tree_samples),
        )
        if self.induction is None or self.induction.settings != settings:
            self.samples = self._samples_of(self.traces, 0)
            self.induction = induce_full(self.samples, settings, self.rng)
            transferred = self.model_check is not None and self.model is not None
            if transferred and self.induction.agreement(self.model) >= self.model_check:  # type: ignore[operator]
                self.induction = self.induction.with_model(self.model)  # the evidence agrees: keep it
        else:
            done = int(self.samples["episode"].max()) + 1 if self.samples is not None else 0
            if done < len(self.traces):
                more = self._samples_of(self.traces[done:], done)
                if self.model_check is None:
                    self.induction = self.induction.extend(more, self.rng, agreement=self.settings.refit_agreement)
                else:  # a transferred model: checked against all of the new plant's labels so far
                    self.induction = self.induction.extend(more, self.rng, agreement=0.0)
                    if not self.induction.agreement(self.induction.model) >= self.model_check:
                        self.induction = self.induction.relearned(self.rng)
                self.samples = self.induction.samples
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

    def _abstract_evidence(self) -> None:
        """Abstract the episodes not yet abstracted (a source run's first) into observed transitions."""
        assert self.space is not None
        domain = self.task.domain
        controls = list(domain.controls)
        evidence = self.prior_traces + self.traces
        for k in range(self._abstracted, len(evidence)):
            trace = evidence[k]
            dt_s = self.prior_dt_s if k < len(self.prior_traces) else domain.dt_s
            self.transitions.add_steps(abstract_trace(self.space, trace.observations, dt_s, trace.controls, controls))
        self._abstracted = len(evidence)

    def _space_for(self, model: QualitativeModel) -> StateSpace:
        """The state space of ``model`` with the discovered switching landmarks added."""
        space = StateSpace.from_domain(self.task.domain, model, circular=self._circular)
        for sw in self.switches:
            space = space.with_landmark(sw.variable, sw.value)
        return space

    # -- landmark discovery and the plan that worked ---------------------------------------------
    def preferred_plan(self) -> list[str] | None:
        """The plan that worked, re-expressed over the current state space (``None``: none yet)."""
        if self.remembered is None or self.space is None:
            return None
        known = self._preferred_key
        if known is None or known[0] is not self.remembered or known[1] != self.space:
            path = executed_path(self.space, self.task.domain, self.remembered)
            self._preferred = (straight_into_goal(path[0], self.planner().knowledge(path[0][-1]).edges)
                               if path is not None else None)
            self._preferred_key = (self.remembered, self.space)
        return self._preferred

    def _learn_switch(self, trace: EpisodeTrace, used_preferred: bool) -> None:
        """Discover a switching landmark where a plan turned short, or tune the one there is."""
        reached = any(p.outcome == "goal" for p in trace.plans)
        if self.switches:
            sw = self.switches[0]
            passed = used_preferred and self.space is not None and trial_passed(self.space, trace)
            if used_preferred:
                sw.tuner.record(self._trial_u, passed)
                log.info("switch %s at u=%.3f: %s", sw.variable, self._trial_u, "passed" if passed else "failed")
            if passed and not sw.tuner.converged:  # tuned: the plan that worked stays the one remembered
                self.remembered = trace
            return
        if not (self.settings.discover_landmarks and reached and self.space is not None):
            return
        if executed_path(self.space, self.task.domain, trace, allow_loops=False) is None:
            return  # the way to the goal went round in circles: not a plan worth keeping
        for record in trace.plans:
            found = self._turned_short(record)
            if found is not None:
                self.switches.append(found)
                self.remembered = trace
                log.info("discovered a switching landmark on %s: %s", found.variable, found.reason())
                return

    def _after_shortest_retry(self, trace: EpisodeTrace) -> None:
        """A transferred run tried the planner's shortest plans once (the evidence that they fail came
        from another plant). If the episode reached the goal by a loop-free way shorter than the
        remembered plan, and no step on the way turned short of its landmark (the failure a
        switching landmark answers), the landmarks are not needed here and that episode becomes
        the plan that worked; otherwise everything stays."""
        self.retry_shortest = False
        remembered = self.preferred_plan()
        path = executed_path(self.space, self.task.domain, trace, allow_loops=False) if self.space else None
        worked = (path is not None and (remembered is None or len(path[0]) < len(remembered))
                  and all(self._turned_short(record) is None for record in trace.plans))
        self.shortest_retry = "worked" if worked else "failed"
        if worked and self.switches:
            log.info("a shorter way reached the goal on this plant: dropping %d switching landmark(s)",
                     len(self.switches))
            self.dropped_switches = list(self.switches)
            self.switches = []
            self.remembered = trace

    def _turned_short(self, record: PlanRecord) -> SwitchingLandmark | None:
        """:func:`~qreason.switching.turned_short` with this run's space, domain and tuning settings."""
        assert self.space is not None
        return turned_short(self.space, self.task.domain, record, self.settings.switch_tolerance,
                            self.settings.switch_margin)

    def _fit_fields(self) -> None:
        """The reachable-acceleration field of every chain, and the top speeds seen."""
        domain = self.task.domain
        assert self.samples is not None
        control = domain.controls[0]
        for chain in self.chains():
            pos, vel = chain.position, chain.velocity
            var = domain.variable(pos)
            bounds = (var.low, var.high) if var.low is not None and var.high is not None else None
            self.fields[pos] = AccelerationField.fit(
                self.samples[pos], self.samples[chain.acceleration], self.samples[control.name],
                (control.low, control.high), period=chain.period, bounds=bounds,
            )
            speeds = np.concatenate([np.abs(t.observations[:, domain.names.index(vel)]) for t in self.traces])
            self.top_speeds[vel] = float(speeds.max())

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
        observed = TransitionTable(observed={p: dict(a) for p, a in self.transitions.observed.items()})
        key = (self.space, self.model)  # equal spaces and models give the same facts
        if self._planner is None or key != self._planner_key:
            constants = {"hyp_scope": "none"} if self.settings.transitions == "observed" else {}
            planner = Planner(rules_dir=self.settings.rules_dir, constants=constants)
            planner.add_facts(situation_facts(self.space, self.model, observed))
            self._planner, self._planner_key = planner, key
            self._cache = _CachedPlans(planner)
            self._cached_pairs = set(observed.observed)
        elif set(observed.observed) != self._cached_pairs:
            # same space and model, new observations: flipped as externals (multi-shot), no re-grounding
            self._planner.update(observed)
            self._cache.clear()
            self._cached_pairs = set(observed.observed)
        return self._planner

    def _plans_source(self) -> _CachedPlans:
        self.planner()
        return self._cache

    def chains(self) -> list[Chain]:
        """The derivative chain of every induced acceleration, with its period once discovered circular."""
        domain = self.task.domain
        out = []
        for dep in self.task.dependents:
            vel = self.task.velocity_of(dep)
            pos = self.task.position_of(vel)
            out.append(Chain(pos, vel, dep, domain.variable(pos).span if pos in self._circular else None))
        return out

    def executor(self) -> Executor:
        """The executor with the current acceleration fields and top speeds."""
        domain = self.task.domain
        chains = self.chains()
        rate = self.settings.execution.rate_per_step
        controls = {c.name: ControlTranslation(c.low, c.high, rate) for c in domain.controls}
        return Executor(chains, controls, self.fields, self.top_speeds, self.settings.execution.max_time_s)
