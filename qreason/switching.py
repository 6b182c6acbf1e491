"""Discovered switching landmarks, tuned by bisection on a qualitative outcome (no reward used).

When a planned transition fails because the motion *turned short* of the landmark it aimed at
(the position stayed in its interval, or in the landmark's band short of it, and the velocity
went to zero, e.g. the pole stops at -94.4 deg on its way to -90 deg), the interval is split by a
new landmark

    x_s = turn + u (far_end - turn),   0 <= u <= 1,

between the turning point and the interval's far end. Re-expressed over the refined state
space, the plan that worked (push, fail, swing back, reach the goal) becomes "push until x_s,
then brake": the unchanged executor switches the force at the new landmark. ``u = 0`` is the
plan as it was executed (known good); ``u = 1`` switches at once (known bad). The switching
point is tuned across episodes by bisection on *did the plan reach the goal with no failed
step?* — a qualitative outcome, bracketed by a known-good and a known-bad value.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from qreason.defaults import SWITCH_TOLERANCE
from qreason.domain import Domain
from qreason.errors import InputError
from qreason.quantity import QValue, show_value
from qreason.records import EpisodeTrace, PlanRecord
from qreason.samples import wrap_float
from qreason.statespace import QualitativeState, StateSpace

__all__ = ["SwitchingLandmark", "Bisection", "turned_short", "caught_at_goal", "trial_passed", "straight_into_goal",
           "through_switch"]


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
    :param in_band: discovered where a swing stopped inside the aimed landmark's band, short of it
        (the remembered plan's swing is then put between the switching point and that landmark,
        :func:`through_switch`).
    """

    variable: str
    turn: float
    far_end: float
    aimed: float
    failed: tuple[str, str]
    tuner: Bisection = field(default_factory=Bisection)
    transferred: bool = False
    in_band: bool = False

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

    ``interval -> landmark`` ending at ``interval/zero`` counts: the swing stopped inside the
    interval, and the plan that then worked turns there. So does ``landmark -> next interval``
    ending at ``landmark/zero`` with the turn on the interval's side of the landmark or inside its
    band past it, and ``interval -> landmark`` ending at ``landmark/zero``, for a swing
    that started at rest at the interval's far end: it stopped inside the landmark's band, short
    of it (its switching points are kept two bands clear of the landmark, and the remembered plan
    turns between them, :func:`through_switch`). ``None`` too when the interval left between the
    turn and its far end is too narrow to hold a landmark clear of both bands.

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
        in_band = False
        if src.values[i].is_point and not dst.values[i].is_point and into.values[i] == src.values[i]:
            # left the landmark's band the far way? no: stopped inside it, short of the landmark
            qs = space.spaces[i]
            others = [v for v in qs.neighbours(src.values[i]) if v != dst.values[i]]
            if len(others) != 1:
                continue
            interval, aimed, in_band = others[0], src.values[i], True
        elif not src.values[i].is_point and dst.values[i].is_point and into.values[i] == dst.values[i]:
            in_band = True  # interval -> landmark ending at landmark/zero: stopped inside the aimed band
        if interval.is_point or not aimed.is_point or (into.values[i] != interval and not in_band):
            continue
        qs = space.spaces[i]
        period = qs.high - qs.low if qs.circular else math.inf

        def wrap(d: float, period: float = period) -> float:  # a difference the short way round
            return wrap_float(d, period) if abs(d) > period / 2 else d  # (unchanged bits inside half a period)

        # the interval's end away from the landmark aimed at (a circular range's ends are one landmark)
        far_end = interval.lo if abs(wrap(aimed.lo - interval.hi)) < abs(wrap(aimed.lo - interval.lo)) else interval.hi
        turn = far_end + wrap(record.failed_values[i] - far_end)  # on the interval's side of the wrap
        band = domain.variable(chain_pos).band
        if in_band and not ((wrap(turn - aimed.lo) * wrap(far_end - aimed.lo) > 0 or abs(wrap(turn - aimed.lo)) <= band)
                            and _swing_from_rest(space, record, i, j, interval, far_end)):
            continue  # turned beyond the landmark's band, or a swing that did not start at rest at the far end
        span = abs(far_end - turn)
        if span <= 4 * band:
            return None
        short = wrap(turn - aimed.lo) * math.copysign(1.0, wrap(far_end - aimed.lo))  # < 0: turned past it
        low = max((2.0 * band - short) / span, 0.0) if in_band else 0.0  # clear of its band
        tuner = Bisection(tolerance=tolerance, margin=margin, good=low, low=low, origin=low,
                          bad=1.0 - 2.0 * band / span)  # clear of the far band
        return SwitchingLandmark(chain_pos, turn, far_end, aimed.lo, record.failed, tuner, in_band=in_band)
    return None


def _swing_from_rest(space: StateSpace, record: PlanRecord, i: int, j: int, interval: QValue, far_end: float) -> bool:
    """Whether the plan's swing into its failed step started at rest at the interval's far end.

    A swing that stopped inside a landmark's band is split only when the interval before the
    landmark held the whole swing (it started there at rest): pushed from rest, it is the push
    that a switching point can cut short for a better swing back. A swing that entered the
    interval with momentum from further away is not split there.
    """
    states = [space.parse_state(n) for n in record.plan.get("states", [])]
    k = record.reached if record.reached is not None else -1
    if not 0 < k < len(states):
        return False
    qs = space.spaces[i]
    period = qs.high - qs.low if qs.circular else math.inf  # a circular range's ends are one landmark
    for state in reversed(states[:k]):
        x, v = state.values[i], state.values[j]
        at_far = x.is_point and min(abs(x.lo - far_end), abs(abs(x.lo - far_end) - period)) < 1e-9
        if not (x == interval or at_far):
            return False
        if at_far and v.sign == "zero":
            return True
    return False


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


def through_switch(space: StateSpace, switch: SwitchingLandmark, states: list[str]) -> list[str]:
    """``states`` with the swing that ``switch`` splits turning past it, not at it or before it.

    A switching landmark means "push until here, then brake": the motion passes it and turns in
    the interval beyond (on the side of its ``turn``). The remembered plan is the way an earlier
    episode went, re-expressed over the current space; when the landmark has moved since (the
    bisection tries another switching point), that episode's turn can fall within the landmark's
    band or short of it, and the plan then asks the motion to stop *at* the switching point (or
    before): the executor counts the swing that passes it as a failed step, and the bisection a
    failure, whatever the switching point. The first such turn is put in the interval beyond
    (``x_s/neg x_s/zero x_s/pos`` becomes ``x_s/neg beyond/neg beyond/zero beyond/pos x_s/pos``;
    a turn short of it passes through ``x_s`` both ways); ``states`` is returned as it is when
    the swing already turns beyond, when no state names the landmark, or when the rewrite would
    visit a state twice.

    :param space: the current state space (``switch`` is one of its landmarks).
    :param switch: the switching landmark.
    :param states: a plan's states, first to last.
    """
    names = list(space.names)
    velocity = space.derivative_of(switch.variable)
    if switch.variable not in names or velocity not in names or len(states) < 3:
        return states
    i, j = names.index(switch.variable), names.index(velocity)
    qs = space.spaces[i]
    values, k = qs.values(), qs.locate_at(switch.value)
    side = -1 if switch.turn < switch.value else 1  # the way to the interval beyond
    if not values[k].is_point or not (qs.circular or 0 <= k + side < len(values) and 0 <= k - side < len(values)):
        return states
    point, beyond, before = values[k], values[(k + side) % len(values)], values[(k - side) % len(values)]
    aimed = values[(k + 2 * side) % len(values)]
    if not aimed.is_point or abs(aimed.lo - switch.aimed) > qs.band:
        aimed = beyond  # the interval beyond reaches past the landmark aimed at: no turn there to move
    toward = "neg" if side < 0 else "pos"
    parsed = [space.parse_state(s) for s in states]
    for a in range(1, len(parsed) - 1):
        here = parsed[a].values
        if here[i] not in (point, before, aimed) or here[j].sign != "zero" or parsed[a - 1].values[j].sign != toward:
            continue
        r0, r1 = a, a
        while r0 > 0 and parsed[r0 - 1].values[i] == here[i]:
            r0 -= 1
        while r1 < len(parsed) - 1 and parsed[r1 + 1].values[i] == here[i]:
            r1 += 1
        if r1 == len(parsed) - 1:
            return states  # the plan ends in the turn: nothing to come back through
        first, last = parsed[r0], parsed[r1]
        turn = [_with(s, i, beyond) for s in parsed[r0 : r1 + 1]]
        if here[i] == aimed:  # turned within the band of the landmark aimed at: short of it, in the interval
            middle = turn
        elif here[i] == point:  # passing the switching point both ways
            middle = [first, *turn, last]
        else:
            middle = [first, _with(first, i, point), *turn, _with(last, i, point), last]
        joined = [*parsed[:r0], *middle, *parsed[r1 + 1:]]
        out = [s.name for n, s in enumerate(joined) if n == 0 or s != joined[n - 1]]
        return out if len(set(out)) == len(out) else states
    return states


def _with(state: QualitativeState, i: int, value: QValue) -> QualitativeState:
    """``state`` with its ``i``-th value replaced."""
    return QualitativeState((*state.values[:i], value, *state.values[i + 1:]))
