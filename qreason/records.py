"""The plain records passed between the layers: settings, plan records, episode traces, summaries.

This is the ground floor of the learner: the modules that fill these records (the episode loop,
the abstraction, the switching-landmark bookkeeping, the learner, the domain descriptions) all
import them from here, and this module imports nothing above :mod:`qreason.errors` and
:mod:`qreason.defaults`.

>>> settings = LearnerSettings(seed=3, execution=ExecutionSettings(depth=8))
>>> settings.experiment_limit, settings.execution.depth
(6, 8)
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from qreason.defaults import DEPTH, MAX_TIME_STEPS, STUCK_STEPS, SWITCH_TOLERANCE, TREE_CCP_ALPHA
from qreason.errors import InputError

#: How a plan is chosen among the planner's candidates (:attr:`ExecutionSettings.plan_choice`).
PLAN_CHOICES = ("shortest", "uniform", "reliable")

#: How a reached goal is held (:attr:`ExecutionSettings.hold`).
HOLDS = ("smooth", "bang-bang")
#: How the field's swing turns a pump's swings (:attr:`ExecutionSettings.pump`).
PUMPS = ("single", "search")

__all__ = ["EXPERIMENT_MODES", "HOLDS", "Goal", "Pair", "TRANSITION_MODES", "ExecutionSettings", "LearnerSettings",
           "PlanRecord", "EpisodeTrace", "EpisodeSummary"]

#: A transition between two qualitative states, by their names: ``("-180/zero", "-180/pos")``.
Pair = tuple[str, str]
#: a planning goal: one qualitative state's name, or a set of them (a goal that leaves variables free)
Goal = str | frozenset[str]

#: The values of :attr:`LearnerSettings.transitions`.
TRANSITION_MODES = ("hypotheses", "observed")
#: How experimentation episodes choose their controls (:attr:`LearnerSettings.experiments`).
EXPERIMENT_MODES = ("random", "informed")


@dataclass(frozen=True)
class ExecutionSettings:
    """Settings of plan execution.

    :param depth: plans have 1..depth steps.
    :param plan_choice: ``shortest`` (uniform among the shortest plans), ``uniform`` (uniform
        among all plans up to ``depth``, the paper's choice) or ``reliable`` (uniform among the
        plans of least expected cost: a step costs one, plus ``failure_cost_steps`` times the share
        of its tries that failed so far, :func:`~qreason.plans.cheapest`).
    :param failure_cost_steps: what a failed step costs, in plan steps, to the ``reliable`` choice
        (the re-plan from wherever the system went instead).
    :param lookahead: aim at the goal itself once it is at most this many plan steps ahead.
    :param stuck_s: a plan step that takes longer than this counts as failed (``None``:
        :data:`~qreason.defaults.STUCK_STEPS` control periods of the domain, see :meth:`resolved`).
    :param rate_per_step: the control's change per step (``None``: bang-bang).
    :param max_time_s: infinite time estimates are capped here in eq. (1) (``None``:
        :data:`~qreason.defaults.MAX_TIME_STEPS` control periods of the domain).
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
    :param swing_by_field: on the goal's circular positions, read off the acceleration field which
        way round a swing goes and when it turns (:mod:`qreason.swingway`): an episode begun where
        the goal is in reach the shorter way is held from the start; where neither way is, the
        plans that push first the way whose swing ends higher; a swing the field says turns short,
        where the other way is in reach sooner, turns now (``turned``, no failure counted); a step
        still on its way by the field is not stuck. For random starts, where no one plan is kept
        and tuned (Pendulum-v1, README).
    :param pump: with ``swing_by_field``, how a pump's swings are turned: ``single`` (each swing
        pushed on until it turns by itself, or turned early where the goal is then in reach
        straight back: the earliest such turn) or ``search`` (each swing turned where the goal is
        reached soonest, for a way straight back or for another pump: dynamic programming over the
        swings' rest points, :mod:`qreason.pump`; where the push is weak against gravity, a heavy
        cart's, it pumps the way the optimal control does).
    :param hold: how the goal is held once reached: ``smooth`` (the control the acceleration
        field says brings position and speed to the goal together, critically damped; where that
        control lies beyond the limits, the qualitative action at full scale: no full-scale
        chattering at the goal) or ``bang-bang`` (the qualitative action at full scale throughout,
        as the rest of the plan).
    :param delay_steps: the plant applies each control this many control periods after it is
        commanded (an actuator's lag, :mod:`qreason.delay`): induction and the observed transitions
        pair accelerations with the control applied, the goal's hold decides on the state its
        control will first act in; the plan's steps still act on the observation (0: none).
    :param explore_repeats: a plan step that fails this many times within one episode traps it
        (re-planning keeps choosing it): the episode explores from that failure on, as a trapped
        run does (``LearnerSettings.explore_after``; 0: never; ``None``, the default: the domain's
        value, else never; on the cart-pole rig it made two seeds in twenty worse, see the README).
    """

    depth: int = DEPTH
    plan_choice: str = "shortest"
    failure_cost_steps: float = 6.0
    lookahead: int = 2
    stuck_s: float | None = None
    rate_per_step: float | None = None
    max_time_s: float | None = None
    bars_last: str = "episode"
    bar_creeping: bool = False
    capture: bool = True
    swing_by_field: bool = False
    pump: str = "single"
    hold: str = "smooth"
    delay_steps: int = 0
    explore_repeats: int | None = None

    def __post_init__(self) -> None:
        if self.explore_repeats is not None and (isinstance(self.explore_repeats, bool) or not isinstance(
                self.explore_repeats, int) or self.explore_repeats < 0):
            raise InputError(f"explore_repeats must be a whole number >= 0 (0: never), got {self.explore_repeats!r}")
        if self.hold not in HOLDS:
            raise InputError(f"hold must be one of {', '.join(HOLDS)}, got {self.hold!r}")
        if self.pump not in PUMPS:
            raise InputError(f"pump must be one of {', '.join(PUMPS)}, got {self.pump!r}")
        if self.bars_last not in ("episode", "next_step"):
            raise InputError(f"bars_last must be episode or next_step, got {self.bars_last!r}")
        if self.plan_choice not in PLAN_CHOICES:
            raise InputError(f"plan choice must be one of {', '.join(PLAN_CHOICES)}, got {self.plan_choice!r}")
        if not (isinstance(self.failure_cost_steps, (int, float)) and not isinstance(self.failure_cost_steps, bool)
                and math.isfinite(self.failure_cost_steps) and self.failure_cost_steps >= 0):
            raise InputError(f"failure_cost_steps must be a number of plan steps >= 0, got {self.failure_cost_steps!r}")
        if self.depth < 1:
            raise InputError(f"depth must be >= 1, got {self.depth}")
        if isinstance(self.delay_steps, bool) or not isinstance(self.delay_steps, int) or self.delay_steps < 0:
            raise InputError(f"delay_steps must be a whole number of control periods >= 0, got {self.delay_steps!r}")
        for name in ("stuck_s", "max_time_s"):
            value = getattr(self, name)
            if value is not None and not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise InputError(f"{name} must be a positive number of seconds, got {value!r}")

    def resolved(self, dt_s: float) -> ExecutionSettings:
        """These settings with every time left open put in the domain's own time (``dt_s`` a step).

        :param dt_s: the domain's control period.
        """
        return replace(self, stuck_s=STUCK_STEPS * dt_s if self.stuck_s is None else self.stuck_s,
                       max_time_s=MAX_TIME_STEPS * dt_s if self.max_time_s is None else self.max_time_s)


@dataclass(frozen=True)
class LearnerSettings:
    """Settings of a training run.

    :param seed: seeds the run's one ``numpy.random.Generator``.
    :param experimentation: random experimentation episodes before the first plan.
    :param transitions: ``hypotheses`` (observed transitions plus the continuity hypotheses
        into the goal) or ``observed`` (observed transitions only, nothing deduced).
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
    :param tree_ccp_alpha: the regions' tree's cost-complexity pruning (on the Gini impurity): a
        split is kept only where it lowers the impurity by at least this much (0.03: under force
        noise, Padé labels flipped by the noise split off small spurious regions at 0.01).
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
    :param sensor_noise: ``(variable, standard deviation)`` pairs (internal units; a mapping is
        accepted): the sensors are this noisy, and every observation goes through a Kalman filter
        on its chain first (:mod:`qreason.estimator`); empty: observations are used as they are.
    :param estimate_delay: estimate the actuator's delay from the experiments
        (:func:`~qreason.experiment.estimate_delay`) and use it as ``execution.delay_steps``.
    :param explore_after: a planned episode explores from where the plans fail (random controls,
        :mod:`qreason.exploration`) once this many planned episodes in a row have failed to
        succeed and one step failed in each of them (0: never).
    :param experiments: how an experimentation episode chooses its controls: ``random`` (the
        paper's: random values held for random durations) or ``informed`` (the same schedule, but
        after its first second each control step pushes along the motion of the first chain, with
        the sign of the control's effect measured on the episode's own samples so far: it pumps
        energy into the chain, which then sweeps its whole range and both sides of every region
        boundary; :func:`~qreason.experiment.random_episode`).
    :param alternate_experiments: an experimentation episode whose random schedule would start
        pushing the same way as the previous one's is mirrored about the neutral control (as
        likely, and it starts the other way). Random schedules drawn independently start the
        same way in a quarter of the runs of three episodes, and then the departure from the
        start state the other way is never observed: every plan has to begin with a swing the
        wrong way and back. Mirroring observes both departures, and both sides of a symmetric
        system.
    """

    seed: int = 0
    experimentation: int = 3
    transitions: str = "hypotheses"
    execution: ExecutionSettings = field(default_factory=ExecutionSettings)
    rules_dir: str | None = None
    boundary_tolerance: float = math.radians(5.0)
    discover_landmarks: bool = True
    switch_tolerance: float = SWITCH_TOLERANCE
    switch_margin: float = 0.0
    max_tree_samples: int | None = 12000
    tree_ccp_alpha: float = TREE_CCP_ALPHA
    refit_agreement: float | None = 0.98
    drop_switch_samples: bool = False
    max_experimentation: int | None = None
    support_gap: float = math.radians(20.0)
    alternate_experiments: bool = True
    experiments: str = "random"
    explore_after: int = 2
    sensor_noise: tuple[tuple[str, float], ...] = ()
    estimate_delay: bool = False

    @property
    def experiment_limit(self) -> int:
        """The most experimentation episodes (``max_experimentation``, or its default)."""
        return self.max_experimentation if self.max_experimentation is not None else max(6, self.experimentation)

    def __post_init__(self) -> None:
        if self.transitions not in TRANSITION_MODES:
            raise InputError(f"transitions must be one of {TRANSITION_MODES}, got {self.transitions!r}")
        if self.experimentation < 1:
            raise InputError("at least one experimentation episode is needed to induce a model")
        if self.experiments not in EXPERIMENT_MODES:
            raise InputError(f"experiments must be one of {', '.join(EXPERIMENT_MODES)}, got {self.experiments!r}")
        if isinstance(self.sensor_noise, Mapping):  # a description's table
            object.__setattr__(self, "sensor_noise", tuple(sorted(self.sensor_noise.items())))
        try:
            noise = tuple((str(n), float(sd)) for n, sd in self.sensor_noise)
        except (TypeError, ValueError):
            raise InputError(f"sensor_noise must map variables to standard deviations, got {self.sensor_noise!r}") \
                from None
        if any(not (math.isfinite(sd) and sd > 0) for _, sd in noise):
            raise InputError(f"sensor_noise: every standard deviation must be a positive number, got {noise}")
        object.__setattr__(self, "sensor_noise", noise)
        if self.explore_after < 0:
            raise InputError(f"explore_after must be >= 0 (0: never explore), got {self.explore_after}")
        if not (isinstance(self.tree_ccp_alpha, (int, float)) and math.isfinite(self.tree_ccp_alpha)
                and self.tree_ccp_alpha >= 0):
            raise InputError(f"tree_ccp_alpha must be a finite number >= 0, got {self.tree_ccp_alpha!r}")
        if self.max_experimentation is not None and self.max_experimentation < self.experimentation:
            raise InputError(f"max_experimentation ({self.max_experimentation}) must be at least experimentation "
                             f"({self.experimentation})")


@dataclass
class PlanRecord:
    """A plan chosen during an episode and how it ended.

    :param step: the control step at which it was chosen.
    :param plan: the plan's states, actions and assumed marks.
    :param outcome: ``goal``, ``failed``, ``stuck``, ``episode_end``, ``terminated`` (the plant
        ended the episode) or ``turned`` (``ExecutionSettings.swing_by_field``).
    :param failed: the transition that failed, if any.
    :param reached: how many of its steps were carried out.
    :param candidates: how many plans it was chosen from (0: a remembered plan, not a search).
    :param failed_into: the state the system went to instead, when a step failed.
    :param failed_values: the numeric state (one value per variable) when the failure was seen.
    :param captured: where the goal was reached by a capture, the observation index of the step that
        passed the goal state inside its hold band (too fast to stop in it; the hold braked it back);
        ``None``: the goal state itself was entered, or the goal was not reached.
    """

    step: int
    plan: dict
    outcome: str = "episode_end"
    failed: Pair | None = None
    reached: int = 0
    candidates: int = 0
    failed_into: str | None = None
    failed_values: list[float] | None = None
    captured: int | None = None


@dataclass
class EpisodeTrace:
    """What an episode did.

    :param controls: ``(T, m)`` applied control values.
    :param observations: ``(T + 1, k)`` observed states.
    :param rewards: ``(T,)`` the plant's rewards (performance only).
    :param plans: the plans chosen, in order.
    :param failures: the transitions that failed, in order.
    :param kind: ``planned`` or ``experiment``.
    :param terminated: the plant ended the episode after ``T`` steps, fewer than the task's
        ``episode_steps`` or as many (the arrays hold only the steps run).
    :param true_observations: ``(T + 1, k)`` the true states, where the plant's observations are
        noisy and it reports the truth beside them (``None``: the observations are the truth).
        Performance is measured on them; the learner never sees them.
    :param held: ``(T,)`` whether each step's control came from the smooth hold of the goal
        (``None``: no step did); the acceleration field leaves those samples out.
    :param explored_at: the control step from which a planned episode explored (random controls
        from where its plans kept failing, :mod:`qreason.exploration`); ``None``: it did not.
    :param explored_from: the plan step whose failure it explored from.
    :param readings: ``(T + 1, k)`` the sensors' raw readings where a state estimator turned them into
        ``observations`` (:mod:`qreason.estimator`); ``None``: the observations are the readings.
    :param held_from_start: how many steps from the start the goal was held because the episode
        began within its hold band (no plan was made); the learner abstracts no transitions from
        them: they are the regulator's, in states no plan chose, and an interval's transitions seen
        there (a pendulum righted from 9 deg) do not hold across the interval.
    """

    controls: np.ndarray
    observations: np.ndarray
    rewards: np.ndarray
    plans: list[PlanRecord] = field(default_factory=list)
    failures: list[Pair] = field(default_factory=list)
    kind: str = "planned"
    terminated: bool = False
    true_observations: np.ndarray | None = None
    held: np.ndarray | None = None
    explored_at: int | None = None
    explored_from: Pair | None = None
    readings: np.ndarray | None = None
    held_from_start: int = 0

    def end_at(self, steps: int, terminated: bool = True) -> None:
        """The episode ended after ``steps`` steps: keep only those.

        :param terminated: the plant ended it (``False``: the learner did, at a reach goal).
        """
        self.controls, self.rewards = self.controls[:steps], self.rewards[:steps]
        self.observations = self.observations[: steps + 1]
        if self.true_observations is not None:
            self.true_observations = self.true_observations[: steps + 1]
        if self.held is not None:
            self.held = self.held[:steps]
        if self.readings is not None:
            self.readings = self.readings[: steps + 1]
        self.terminated = terminated

    @property
    def measured(self) -> np.ndarray:
        """The states performance is measured on: the true ones where known, else the observations."""
        return self.true_observations if self.true_observations is not None else self.observations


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
    :param terminated: the plant ended the episode early (see :attr:`EpisodeTrace.terminated`).
    :param steps: the control steps run.
    :param gym_return: a gymnasium plant's return for the episode (the sum of its rewards, as
        gymnasium scores it; ``None`` for another plant). Recorded, never used to learn.
    :param explored_at: the control step from which the episode explored (:attr:`EpisodeTrace.explored_at`).
    """

    episode: int
    kind: str
    reward: float
    balanced: bool
    plans: list[dict] = field(default_factory=list)
    failures: list[Pair] = field(default_factory=list)
    wall_time_s: float = 0.0
    terminated: bool = False
    steps: int = 0
    gym_return: float | None = None
    explored_at: int | None = None
