"""Discovered switching landmarks, tuned by bisection on a qualitative outcome (no reward used).

When a planned transition fails because the motion *turned short* of the landmark it aimed at
(the position stayed in its interval and the velocity went to zero, e.g. the pole stops at
-94.4 deg on its way to -90 deg), the interval is split by a new landmark

    x_s = turn + u (far_end - turn),   0 <= u <= 1,

between the turning point and the interval's far end. Re-expressed over the refined state
space, the plan that worked (push, fail, swing back, reach the goal) becomes "push until x_s,
then brake": the unchanged executor switches the force at the new landmark. ``u = 0`` is the
plan as it was executed (known good); ``u = 1`` switches at once (known bad). The switching
point is tuned across episodes by bisection on *did the plan reach the goal with no failed
step?* — a qualitative outcome, bracketed by a known-good and a known-bad value.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from qreason.defaults import SWITCH_TOLERANCE
from qreason.domain import Domain
from qreason.errors import InputError
from qreason.quantity import show_value
from qreason.records import EpisodeTrace, PlanRecord
from qreason.statespace import StateSpace

__all__ = ["SwitchingLandmark", "Bisection", "turned_short", "caught_at_goal", "trial_passed", "straight_into_goal"]


@dataclass
class Bisection:
    """Bisection on a pass/fail outcome between a known-good and a known-bad value.

    :param good: a value known to pass.
    :param bad: a value known to fail.
    :param tolerance: stop when ``|bad - good|`` is below this.
    :param margin: once converged, use ``good`` moved this far towards the known-good side
        (a safety margin under noise).
    :param backoff: after a failure in use (converged), move ``good`` this far back.
    :param low: no value tried or used lies below this (a switching point's ``u``: 0, the plan as
        it was executed).
    :param high: nor above this (``u = 1``: the interval's far end).
    """

    good: float = 0.0
    bad: float = 1.0
    tolerance: float = SWITCH_TOLERANCE
    margin: float = 0.0
    backoff: float = 0.02
    low: float = 0.0
    high: float = 1.0
    history: list[tuple[float, bool]] = field(default_factory=list)
    tuning_trials: int = 0
    origin: float = 0.0
    recheck: bool = False
    bad_side: float = 1.0

    @property
    def converged(self) -> bool:
        """Whether the bracket is narrower than the tolerance (and no re-check is pending)."""
        return not self.recheck and abs(self.bad - self.good) < self.tolerance

    def reopen(self, margin: float | None = None) -> Bisection:
        """A fresh tuner for a changed plant, starting from this one's result.

        The next trial re-checks the value in use. If it passes, the old bracket stands (tuned
        again at the cost of that one trial); if it fails, bisection starts again between the
        original known-good end (``origin``) and the failed value, on the same side as before (a
        value that failed on the known-good side of ``origin``, through a safety margin, leaves
        ``origin`` itself, tuned).

        :param margin: the new tuner's safety margin (default: this one's).
        """
        side = 1.0 if self.bad >= self.good else -1.0
        return Bisection(good=self.good, bad=self.bad, tolerance=self.tolerance,
                         margin=self.margin if margin is None else margin, backoff=self.backoff,
                         low=self.low, high=self.high, origin=self.origin, recheck=True, bad_side=side)

    @property
    def value(self) -> float:
        """The value to try next (the midpoint), or the one to use once converged."""
        if self.converged or self.recheck:
            toward_good = -1.0 if self.bad > self.good else 1.0
            return self._bounded(self.good + toward_good * self.margin)
        return self._bounded(0.5 * (self.good + self.bad))

    def _bounded(self, x: float) -> float:
        return min(max(x, self.low), self.high)

    def record(self, value: float, passed: bool) -> None:
        """Learn from one trial of ``value``."""
        self.history.append((value, passed))
        if self.recheck:
            self.recheck = False
            self.tuning_trials += 1
            if not passed:
                if (value - self.origin) * self.bad_side > 0:
                    self.good, self.bad = self.origin, value
                else:  # failed at or beyond the known-good end: nothing better to try than that end
                    self.good, self.bad = self.origin, self.origin + self.bad_side * 0.5 * self.tolerance
            return
        if not self.converged:
            self.tuning_trials += 1
        if self.converged:
            if not passed:  # a failure in use: back off towards the known-good side
                step = -self.backoff if self.bad > self.good else self.backoff
                self.good = self._bounded(self.good + step)
            return
        if passed:
            self.good = value
        else:
            self.bad = value

    @property
    def probes(self) -> int:
        """How many trials were made, in tuning and in use."""
        return len(self.history)


@dataclass
class SwitchingLandmark:
    """A landmark discovered where a transition failed short of its target.

    :param variable: the position variable it splits.
    :param turn: where the motion turned (the failed try's turning point).
    :param far_end: the end of the interval away from the landmark aimed at.
    :param aimed: the landmark the failed step aimed at.
    :param failed: the transition that failed, in the state names of the time.
    :param tuner: the bisection on ``u``.
    :param transferred: carried over from another run (``--init-from``), not discovered here.
    """

    variable: str
    turn: float
    far_end: float
    aimed: float
    failed: tuple[str, str]
    tuner: Bisection = field(default_factory=Bisection)
    transferred: bool = False

    def at(self, u: float) -> float:
        """The landmark's value for the execution parameter ``u``."""
        return self.turn + u * (self.far_end - self.turn)

    @property
    def value(self) -> float:
        """The landmark's value now (the one being tried, or the tuned one)."""
        return self.at(self.tuner.value)

    def reason(self, unit: str = "") -> str:
        """Why the landmark exists, in words."""
        def show(x: float) -> str:
            return show_value(x, unit)

        trials = self.tuner.tuning_trials
        state = (f"tuned in {trials} {'episode' if trials == 1 else 'episodes'}" if self.tuner.converged
                 else f"being tuned ({self.tuner.tuning_trials} trials so far)")
        return (
            f"switch at {self.variable} = {show(self.value)}: a landmark discovered where "
            f"{self.failed[0]} -> {self.failed[1]} failed, the motion turning at {show(self.turn)} "
            f"short of {show(self.aimed)}; the plan that then worked pushes until here and brakes. "
            f"Switching later (towards {show(self.far_end)}) the plan fails; {state}."
        )


def turned_short(space: StateSpace, domain: Domain, record: PlanRecord, tolerance: float = SWITCH_TOLERANCE,
                 margin: float = 0.0) -> SwitchingLandmark | None:
    """A switching landmark if ``record`` failed because the motion turned short of its landmark.

    Only ``interval -> landmark`` ending at ``interval/zero`` counts: the swing stopped inside the
    interval, and the plan that then worked turns there. (A swing that turns within a landmark's
    band leaves a plan that asks to reach the landmark; a switching point below it would not
    change what the executor does, so nothing is split.) ``None`` too when the interval left
    between the turn and its far end is too narrow to hold a landmark clear of both bands.

    :param space: the state space the record's states are named in.
    :param domain: the domain (its derivative chains and bands).
    :param record: a plan's record from an episode.
    :param tolerance: the new landmark's bisection tolerance on ``u``.
    :param margin: its safety margin once tuned.
    """
    if record.failed is None or record.failed_into is None or record.failed_values is None:
        return None
    try:
        src, dst, into = (space.parse_state(n) for n in (*record.failed, record.failed_into))
    except InputError:
        return None
    names = list(space.names)
    for chain_pos, chain_vel in domain.derivatives:
        if chain_pos not in names or chain_vel not in names:
            continue
        i, j = names.index(chain_pos), names.index(chain_vel)
        if into.values[j].sign != "zero":
            continue
        interval, aimed = src.values[i], dst.values[i]
        if interval.is_point or not aimed.is_point or into.values[i] != interval:
            continue
        turn = record.failed_values[i]
        far_end = interval.lo if abs(aimed.lo - interval.hi) < abs(aimed.lo - interval.lo) else interval.hi
        span = abs(far_end - turn)
        band = domain.variable(chain_pos).band
        if span <= 4 * band:
            return None
        tuner = Bisection(tolerance=tolerance, margin=margin, bad=1.0 - 2.0 * band / span)  # clear of the far band
        return SwitchingLandmark(chain_pos, turn, far_end, aimed.lo, record.failed, tuner)
    return None


def caught_at_goal(space: StateSpace, record: PlanRecord) -> bool:
    """Whether ``record``'s one failed step was its last, into a neighbour of the goal.

    The swing arrived next to the goal instead of in it: with more speed than the goal's band
    allows (``0/pos`` instead of ``0/zero``), or at rest just short of it. When the next plan, one
    step, catches it (:func:`trial_passed`), the swing-up reached the goal and the switching point
    the bisection tunes did not fail; counting it as a failure drove the bisection the wrong way.
    """
    states = record.plan.get("states", [])
    if record.outcome != "failed" or record.failed is None or record.failed_into is None or len(states) < 2:
        return False
    if tuple(record.failed) != (states[-2], states[-1]):
        return False
    try:
        into, goal = space.parse_state(record.failed_into), space.parse_state(states[-1])
    except InputError:
        return False
    return all(x == y or y in qs.neighbours(x) for qs, x, y in zip(space.spaces, into.values, goal.values,
                                                                  strict=True))


def trial_passed(space: StateSpace, trace: EpisodeTrace) -> bool:
    """The bisection's outcome of an episode that followed the remembered plan: did that plan reach
    the goal with no failed step (a last step caught at the goal by one more counts as reached)?"""
    if not trace.plans:
        return False
    first = trace.plans[0]
    if first.candidates != 0:  # not the remembered plan: the episode did not start where it does
        return False
    if first.outcome == "goal":
        return True
    following = trace.plans[1] if len(trace.plans) > 1 else None
    return (caught_at_goal(space, first) and following is not None and following.outcome == "goal"
            and len(following.plan.get("states", [])) == 2)


def straight_into_goal(states: list[str], edges: Mapping[tuple[str, str], object]) -> list[str]:
    """``states`` cut short at the first state with a usable transition straight into the goal.

    The way an episode went often dawdles before the goal (it came to rest just below the top and
    crept in); a remembered plan that asks for the dawdle counts every straight arrival as a
    failed step, and the bisection tuning on it learns nothing.

    :param states: a path, its last state the goal.
    :param edges: the planner's usable transitions for that goal (``Knowledge.edges``).
    """
    goal = states[-1]
    for k, state in enumerate(states[:-2]):
        if (state, goal) in edges:
            return [*states[: k + 1], goal]
    return states
