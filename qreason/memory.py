"""The plan that worked and the switching landmarks: what the learner remembers between episodes.

When a planned episode reached the goal after a step that *turned short* of its landmark
(:func:`~qreason.switching.turned_short`), the interval is split by a switching landmark and the
episode becomes the plan that worked; every later planned episode follows it first, re-expressed
over the current state space (:attr:`PlanMemory.preferred`), and the switching point is tuned by
bisection on whether that plan reached the goal with no failed step. A transferred run may first
try the planner's shortest plans once (:attr:`PlanMemory.retry_shortest`): if they reach the goal
by a shorter way, turning short nowhere, the landmarks are dropped.

>>> memory = PlanMemory(discover=True)
>>> memory.switches, memory.preferred
([], None)
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from qreason.abstraction import executed_path
from qreason.defaults import SWITCH_TOLERANCE
from qreason.domain import Domain
from qreason.records import EpisodeTrace, Pair, PlanRecord
from qreason.statespace import StateSpace
from qreason.switching import SwitchingLandmark, straight_into_goal, through_switch, trial_passed, turned_short

__all__ = ["PlanMemory"]

log = logging.getLogger(__name__)

#: The planner's usable transitions into a goal state (``Planner.knowledge(goal).edges``).
EdgesInto = Callable[[str], Mapping[Pair, object]]


@dataclass
class PlanMemory:
    """The remembered plan and the switching landmarks of one run.

    :param discover: discover switching landmarks where a plan turned short (``discover_landmarks``).
    :param tolerance: a new landmark's bisection tolerance on ``u``.
    :param margin: its safety margin once tuned.
    :param switches: the switching landmarks (the first is the one tuned).
    :param remembered: the episode of the plan that worked (``None``: none yet).
    :param preferred: that plan re-expressed over the current state space (kept up to date by
        :meth:`update_preferred`; ``None``: none).
    :param trial_u: the switching point tried in the episode under way.
    :param retry_shortest: the next planned episode tries the planner's shortest plans first.
    :param shortest_retry: how that try ended: ``worked``, ``failed`` (``None``: not tried).
    :param dropped: transferred landmarks that a shorter way made needless.
    """

    discover: bool = True
    tolerance: float = SWITCH_TOLERANCE
    margin: float = 0.0
    switches: list[SwitchingLandmark] = field(default_factory=list)
    remembered: EpisodeTrace | None = None
    preferred: list[str] | None = None
    trial_u: float = 0.0
    retry_shortest: bool = False
    shortest_retry: str | None = None
    dropped: list[SwitchingLandmark] = field(default_factory=list)
    _preferred_key: tuple | None = None

    def update_preferred(self, space: StateSpace | None, domain: Domain, edges_into: EdgesInto) -> list[str] | None:
        """Re-express the remembered plan over ``space`` (once per space), cut at its first state with
        a usable transition straight into the goal; returns :attr:`preferred`.

        :param space: the current state space (``None``: nothing remembered yet).
        :param domain: the domain (its goal, step time and controls).
        :param edges_into: the planner's usable transitions into a goal state.
        """
        if self.remembered is None or space is None:
            self.preferred = None
            return None
        known = self._preferred_key
        if known is None or known[0] is not self.remembered or known[1] != space:
            path = executed_path(space, domain, self.remembered)
            states = path[0] if path is not None else None
            if states is not None and self.switches and self.switches[0].in_band:  # the swing turns past
                states = through_switch(space, self.switches[0], states)  # its switching point, short of the aimed
            self.preferred = straight_into_goal(states, edges_into(states[-1])) if states is not None else None
            self._preferred_key = (self.remembered, space)
        return self.preferred

    @property
    def tuned(self) -> bool:
        """Whether the remembered plan is in use: its switching point tuned (or none to tune). While it
        is tuned, its trials fail by design, and a failure is no sign of a trap."""
        return not self.switches or self.switches[0].tuner.converged

    def plan_for_episode(self) -> list[str] | None:
        """The plan the next planned episode follows first (``None``: search), and its switching point set."""
        if self.switches:
            self.trial_u = self.switches[0].tuner.value
        return None if self.retry_shortest else self.preferred

    def after_episode(self, trace: EpisodeTrace, used_preferred: bool, space: StateSpace | None,
                      domain: Domain) -> None:
        """Learn from a planned episode: the outcome of a shortest-plans try, or of the remembered plan.

        :param trace: the episode.
        :param used_preferred: whether it started by following :attr:`preferred`.
        :param space: the state space it ran in.
        :param domain: the domain.
        """
        if trace.held_from_start and not trace.plans:
            return  # held from its start within the goal's hold band: no plan was tried
        used_preferred = used_preferred and bool(trace.plans) and trace.plans[0].candidates == 0  # followed it
        if self.retry_shortest:
            self._after_shortest_retry(trace, space, domain)
        else:
            self._learn_switch(trace, used_preferred, space, domain)

    def turned_short(self, space: StateSpace, domain: Domain, record: PlanRecord) -> SwitchingLandmark | None:
        """:func:`~qreason.switching.turned_short` with this memory's tuning settings."""
        return turned_short(space, domain, record, self.tolerance, self.margin)

    def _learn_switch(self, trace: EpisodeTrace, used_preferred: bool, space: StateSpace | None,
                      domain: Domain) -> None:
        """Discover a switching landmark where a plan turned short, or tune the one there is."""
        reached = any(p.outcome == "goal" for p in trace.plans)
        if self.switches:
            sw = self.switches[0]
            passed = used_preferred and space is not None and trial_passed(space, trace)
            if used_preferred:
                sw.tuner.record(self.trial_u, passed)
                log.info("switch %s at u=%.3f: %s", sw.variable, self.trial_u, "passed" if passed else "failed")
            if passed and not sw.tuner.converged:  # tuned: the plan that worked stays the one remembered
                self.remembered = trace
            return
        if not (self.discover and reached and space is not None):
            return
        if executed_path(space, domain, trace, allow_loops=False) is None:
            return  # the way to the goal went round in circles: not a plan worth keeping
        for record in trace.plans:
            found = self.turned_short(space, domain, record)
            if found is not None:
                self.switches.append(found)
                self.remembered = trace
                log.info("discovered a switching landmark on %s: %s", found.variable, found.reason())
                return

    def _after_shortest_retry(self, trace: EpisodeTrace, space: StateSpace | None, domain: Domain) -> None:
        """A transferred run tried the planner's shortest plans once (the evidence that they fail came
        from another plant). If the episode reached the goal by a loop-free way shorter than the
        remembered plan, and no step on the way turned short of its landmark (the failure a
        switching landmark answers), the landmarks are not needed here and that episode becomes
        the plan that worked; otherwise everything stays."""
        self.retry_shortest = False
        remembered = self.preferred
        path = executed_path(space, domain, trace, allow_loops=False) if space is not None else None
        worked = (space is not None and path is not None and (remembered is None or len(path[0]) < len(remembered))
                  and all(self.turned_short(space, domain, record) is None for record in trace.plans))
        self.shortest_retry = "worked" if worked else "failed"
        if worked and self.switches:
            log.info("a shorter way reached the goal on this plant: dropping %d switching landmark(s)",
                     len(self.switches))
            self.dropped = list(self.switches)
            self.switches = []
            self.remembered = trace
