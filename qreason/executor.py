"""Reactive execution of one qualitative plan step: targets, priorities, numeric control.

At every control step the executor looks at the numeric state and the current plan step's
:class:`StepGoal` (the landmark each position must reach and in which direction, the velocity
each velocity must take), estimates the time ``e_i`` to each target from the reachable-
acceleration field, scores every qualitative action ``A`` by ``Q(A) = -grad f . E``
(:mod:`qreason.priority`) with the effects ``E`` propagated through the current region's
constraints and the derivative chains, and translates the best action into a control value
(:class:`ControlTranslation`).

Nothing here knows what the variables mean; the learner builds the goals from the plan.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

from qreason.acceleration import AccelerationField
from qreason.defaults import MAX_TIME_S
from qreason.priority import (
    QualitativeAction,
    Term,
    action_effects,
    best_action,
    objective,
    time_to_position,
    time_to_velocity,
)

__all__ = ["Chain", "StepGoal", "ControlTranslation", "Decision", "Executor", "EFFORT_SLOWDOWN"]

#: a control that costs effort is scaled down only as far as the step's time estimate grows at most
#: this many times over the estimate at full scale
EFFORT_SLOWDOWN = 3.0


@dataclass(frozen=True)
class Chain:
    """A derivative chain ``position' = velocity``, ``velocity' = acceleration``.

    :param period: the period of a circular position (``2 pi`` for an angle), else ``None``.
    """

    position: str
    velocity: str
    acceleration: str
    period: float | None = None

    def shortest(self, current: float, target: float) -> tuple[float, int]:
        """``(distance, direction)`` of the shorter way from ``current`` to ``target``."""
        d = target - current
        if self.period is not None:
            d = (d + self.period / 2.0) % self.period - self.period / 2.0
        return abs(d), (1 if d > 0 else -1 if d < 0 else 0)

    def distance(self, current: float, target: float, direction: int) -> float:
        """How far ``target`` lies from ``current`` going in ``direction`` (>= 0; wraps on a circle)."""
        d = direction * (target - current)
        if self.period is not None:
            d %= self.period
            if d > self.period - 1e-12:
                d = 0.0
        return max(d, 0.0)


@dataclass(frozen=True)
class StepGoal:
    """What the current plan step asks of the variables.

    :param positions: position variable -> ``(target value, direction)``; direction ``+1`` or
        ``-1`` is the way the plan step travels, ``0`` means the shorter way, recomputed at every
        step (holding a goal: an overshoot is corrected by coming back).
    :param velocities: velocity variable -> target value.
    """

    positions: Mapping[str, tuple[float, int]] = field(default_factory=dict)
    velocities: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class ControlTranslation:
    """How a qualitative direction becomes a control value (one control variable).

    :param low: the control's lower limit.
    :param high: the control's upper limit.
    :param rate_per_step: the change per control step; the default (the whole range) is
        bang-bang: ``inc`` goes straight to ``high``.
    :param jump_through_zero: on a reversal (``inc`` while the control is negative, or ``dec``
        while positive) start from 0, so that a slow rate still reverses at once.
    :param least: using the control costs effort: apply the least share of it that keeps the plan
        step on time (:meth:`Executor.decide`).
    """

    low: float
    high: float
    rate_per_step: float | None = None
    jump_through_zero: bool = True
    least: bool = False

    def __post_init__(self) -> None:
        if self.least and not self.low < 0.0 < self.high:
            raise ValueError(f"a control that costs effort is scaled about 0: its range [{self.low}, {self.high}] "
                             "must hold 0")

    def toward(self, current: float, direction: int, share: float) -> float:
        """:meth:`next_value` towards ``share`` of the limit in ``direction`` (the least control that
        does the job): bang-bang goes straight there, a rate-limited control moves there at its rate
        (down as well as up); ``std`` keeps the control as :meth:`next_value` does."""
        if direction == 0 or share >= 1.0:
            return self.next_value(current, direction)
        limit = (self.high if direction > 0 else self.low) * share
        if self.rate_per_step is None:
            return limit
        start = current
        if self.jump_through_zero and current * direction < 0:
            start = 0.0
        step = min(max(limit - start, -self.rate_per_step), self.rate_per_step)
        return min(max(start + step, self.low), self.high)

    def next_value(self, current: float, direction: int) -> float:
        """The control after one step in ``direction`` (``+1``, ``0`` or ``-1``) from ``current``."""
        if direction == 0:
            return min(max(current, self.low), self.high)
        rate = self.rate_per_step if self.rate_per_step is not None else self.high - self.low
        start = current
        if self.jump_through_zero and current * direction < 0 and self.low <= 0.0 <= self.high:
            start = 0.0
        return min(max(start + direction * rate, self.low), self.high)


@dataclass(frozen=True)
class Decision:
    """One control step's choice, kept for explanation and tests.

    :param action: the qualitative action chosen.
    :param controls: the numeric control values applied.
    :param scores: every action's priority.
    :param terms: the terms of eq. (1) the scores were computed from.
    """

    action: QualitativeAction
    controls: dict[str, float]
    scores: dict[QualitativeAction, float]
    terms: tuple[Term, ...]


class Executor:
    """Chooses and translates qualitative actions towards a :class:`StepGoal`.

    :param chains: the derivative chains of the domain.
    :param controls: control variable -> :class:`ControlTranslation`.
    :param fields: position variable -> its :class:`AccelerationField`.
    :param top_speeds: velocity variable -> the largest speed seen (the cruise speed).
    :param max_time_s: infinite time estimates are capped here inside eq. (1).
    """

    def __init__(
        self,
        chains: list[Chain],
        controls: Mapping[str, ControlTranslation],
        fields: Mapping[str, AccelerationField],
        top_speeds: Mapping[str, float],
        max_time_s: float = MAX_TIME_S,
    ) -> None:
        self.chains = list(chains)
        self.controls = dict(controls)
        self.fields = dict(fields)
        self.top_speeds = dict(top_speeds)
        self.max_time_s = max_time_s
        names = sorted(self.controls)
        self.actions = [
            QualitativeAction.of(**dict(zip(names, combo, strict=True)))
            for combo in itertools.product(("inc", "std", "dec"), repeat=len(names))
        ]
        self._chain_of = {c.position: c for c in self.chains} | {c.velocity: c for c in self.chains}
        self._effects: dict[tuple, dict[QualitativeAction, dict[str, int]]] = {}
        self._scaled: dict[tuple[str, float], AccelerationField] = {}

    def chain_of(self, name: str) -> Chain | None:
        """The chain a position or velocity belongs to (``None``: neither)."""
        return self._chain_of.get(name)

    def terms(self, values: Mapping[str, float], goal: StepGoal) -> list[Term]:
        """The terms of eq. (1) for ``goal`` from the numeric state ``values``."""
        out: list[Term] = []
        cap = self.max_time_s
        for name, (target, direction) in sorted(goal.positions.items()):
            chain, x, v, dist, direction = self._way(values, name, target, direction)
            if dist == 0.0:
                continue
            t = time_to_position(
                self.fields[chain.position], x, v, dist, direction, self.top_speeds[chain.velocity], cap
            )
            out.append(Term(name, -direction * min(t, cap)))
        for name, target in sorted(goal.velocities.items()):
            chain = self._chain_of[name]
            x, v = values[chain.position], values[name]
            if v == target:
                continue
            out.append(Term(name, objective(v, target, time_to_velocity(self.fields[chain.position], x, v, target),
                                            cap)))
        return out

    def _way(self, values: Mapping[str, float], name: str, target: float,
             direction: int) -> tuple[Chain, float, float, float, int]:
        """A position target's chain, position, velocity, distance and direction (0: the shorter way)."""
        chain = self._chain_of[name]
        x, v = values[chain.position], values[chain.velocity]
        if direction == 0:
            dist, direction = chain.shortest(x, target)
        else:
            dist = chain.distance(x, target, direction)
        return chain, x, v, dist, direction

    def hold_time_s(self, goal: StepGoal, bands: Mapping[str, float], dt_s: float) -> float | None:
        """The time scale of a smooth hold of ``goal``: how long a full push needs to cross the goal's band.

        ``sqrt(2 band / A)``, ``A`` the acceleration the field can give towards the goal either
        way at the goal value, at least five control periods (the discrete loop stays well damped).
        ``None`` when the hold cannot be smooth: more than one control, not exactly one position
        target, no field, or a goal the control cannot hold (``A <= 0``).
        """
        if len(self.controls) != 1 or len(goal.positions) != 1:
            return None
        (name, (target, _)), = goal.positions.items()
        chain = self._chain_of.get(name)
        if chain is None or chain.position not in self.fields:
            return None
        field_ = self.fields[chain.position]
        reach = min(field_.reachable(target, +1), field_.reachable(target, -1))
        band = bands.get(name, 0.0)
        if not reach > 0 or not band > 0:
            return None
        return max(math.sqrt(2.0 * band / reach), 5.0 * dt_s)

    def hold_error(self, values: Mapping[str, float], goal: StepGoal) -> float:
        """The signed distance of the held position from its goal value, the short way (``x - target``)."""
        (name, (target, _)), = goal.positions.items()
        chain = self._chain_of[name]
        dist, direction = chain.shortest(values[chain.position], target)
        return -direction * dist

    def hold(self, values: Mapping[str, float], goal: StepGoal, time_s: float,
             integral: float = 0.0) -> dict[str, float] | None:
        """The controls of a smooth hold: the field's control for a critically damped acceleration.

        With ``e`` the signed distance to the goal position the shorter way (:meth:`hold_error`),
        ``v`` the speed's distance to its goal value and ``I`` the integral of ``e`` over the hold
        so far, the acceleration asked for is ``-(3 v / T + 3 e / T^2 + I / T^3)``: a triple pole
        at ``-1/T`` (``T`` = ``time_s``), so position and speed settle on the goal without
        overshoot in a few ``T``, and the integral takes out what the field's line gets wrong
        there (a biased fit would otherwise leave the position resting off its goal). The control
        is the one the field's line (interpolated between bins) says gives that acceleration: the
        least control that does the job.

        :param integral: ``I``, kept by the caller over the hold (in position units times seconds).

        :returns: the controls, or ``None`` where the asked acceleration lies beyond the control's
            limits (far from the goal, or arriving fast): there the qualitative action at full scale
            (:meth:`decide`, whose time estimates brake in time) does better than a clipped one.
        """
        (name, _), = goal.positions.items()
        chain = self._chain_of[name]
        x, v = values[chain.position], values[chain.velocity]
        error = self.hold_error(values, goal)
        speed = v - goal.velocities.get(chain.velocity, 0.0)
        wanted = -(3.0 * speed / time_s + 3.0 * error / time_s**2 + integral / time_s**3)
        b0, b1 = self.fields[chain.position].smooth_line(x)
        (control, tr), = self.controls.items()
        if abs(b1) < 1e-12:
            return None
        u = (wanted - b0) / b1
        return {control: u} if tr.low <= u <= tr.high else None

    def decide(
        self,
        values: Mapping[str, float],
        goal: StepGoal,
        constraint_signs: Mapping[tuple[str, str], int],
        current_controls: Mapping[str, float],
        time_left_s: float = math.inf,
    ) -> Decision:
        """Choose the qualitative action of highest priority and translate it into controls.

        :param values: the numeric state (every chain's position and velocity).
        :param constraint_signs: ``(acceleration, control) -> +1/-1`` of the current region.
        :param current_controls: the control values now in force.
        :param time_left_s: the time the plan step has left before it counts as stuck: a control
            that costs effort is not scaled down so far that the step would take longer.
        """
        terms = self.terms(values, goal)
        key = tuple(sorted(constraint_signs.items()))
        effects = self._effects.get(key)
        if effects is None:  # one region's effects, computed once
            chains = [(c.position, c.velocity, c.acceleration) for c in self.chains]
            effects = {a: action_effects(a, constraint_signs, chains) for a in self.actions}
            self._effects[key] = effects
        action, scores = best_action(self.actions, effects, terms)
        controls = {
            name: tr.next_value(current_controls.get(name, 0.0), action.direction(name))
            for name, tr in self.controls.items()
        }
        if any(tr.least and action.direction(name) for name, tr in self.controls.items()):
            share = self.least_share(values, goal, time_left_s)
            if share < 1.0:  # the least share: the same action towards limits scaled about 0 (rate limits kept)
                controls = {name: (tr.toward(current_controls.get(name, 0.0), action.direction(name), share)
                                   if tr.least else u) for (name, tr), u in zip(self.controls.items(),
                                                                                controls.values(), strict=True)}
        return Decision(action, controls, scores, tuple(terms))

    def step_time(self, values: Mapping[str, float], goal: StepGoal, share: float = 1.0) -> float:
        """The time the field says the slowest of ``goal``'s targets takes with the controls at
        ``share`` of their range (``inf``: some target is out of reach)."""
        worst = 0.0
        for name, (target, direction) in goal.positions.items():
            chain, x, v, dist, direction = self._way(values, name, target, direction)
            field_ = self._field_at(chain.position, share)
            worst = max(worst, time_to_position(field_, x, v, dist, direction, self.top_speeds[chain.velocity],
                                                self.max_time_s))
        for name, target in goal.velocities.items():
            chain = self._chain_of[name]
            field_ = self._field_at(chain.position, share)
            worst = max(worst, time_to_velocity(field_, values[chain.position], values[name], target))
        return worst

    def least_share(self, values: Mapping[str, float], goal: StepGoal, time_left_s: float = math.inf) -> float:
        """The least share of the controls' range (in tenths) that keeps the plan step on time.

        On time: the field's estimate of the step's time (:meth:`step_time`) at that share is at
        most :data:`EFFORT_SLOWDOWN` times the estimate at full scale, and within ``time_left_s``
        (the step would count as stuck after that: a car crawling up to the flag at 0.7 of its
        force is still on its way when the stuck limit ends the step). A step out of reach even
        at full scale (a swing that must turn first), or not in time even then, gets the full range.
        """
        full = self.step_time(values, goal)
        if not math.isfinite(full) or full >= time_left_s:
            return 1.0
        allowed = min(EFFORT_SLOWDOWN * full, time_left_s)
        for tenths in range(1, 10):
            if self.step_time(values, goal, tenths / 10) <= allowed:
                return tenths / 10
        return 1.0

    def _field_at(self, position: str, share: float) -> AccelerationField:
        """The position's field with the controls limited to ``share`` of their range (cached)."""
        field_ = self.fields[position]
        if share == 1.0:
            return field_
        key = (position, share)
        scaled = self._scaled.get(key)
        if scaled is None:
            scaled = self._scaled[key] = replace(field_, u_low=field_.u_low * share, u_high=field_.u_high * share)
        return scaled

