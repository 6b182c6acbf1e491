"""Action priorities, paper eqs. (1)-(3), and the kinematic time estimates they are built on.

For the current plan step each variable that must change has a *target* and a time estimate
``e_i`` to reach it; optional numerical constraints (``lo < x < hi``) have a normalised position
``e_i`` in ``(-1, 1)``. With

    f(e) = sum_targets e_i^2 / 2 + sum_constraints ((1 + e_i)^-1 (1 - e_i)^-1 - 1)      (1)

the priority of a qualitative action ``A`` with qualitative effects ``E`` (``inc -> 1``,
``std -> 0``, ``dec -> -1`` on each variable) is ``Q(A) = -grad f . E`` (2, 3).

Sign convention (it makes eq. 3 point the right way): a target's ``e_i`` is *signed*, positive
when the variable lies above its target (it must decrease), so that the qualitative direction of
the variable is also the direction of ``e_i``: an action that decreases a variable lying above
its target lowers ``f``. A constraint's ``e_i = 2 (x - lo) / (hi - lo) - 1``.

Times come from the reachable-acceleration field (:mod:`qreason.acceleration`): accelerate as
hard as the field allows towards the target, never faster than the top speed seen, stop first
when moving away; infinite when the field says the target cannot be reached from here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from qreason.acceleration import AccelerationField
from qreason.defaults import MAX_TIME_S

__all__ = [
    "Term",
    "QualitativeAction",
    "time_to_position",
    "time_to_velocity",
    "turn_point",
    "objective",
    "gradient",
    "priority",
    "best_action",
    "action_effects",
]

_DIRECTIONS = {"inc": 1, "std": 0, "dec": -1}


@dataclass(frozen=True)
class Term:
    """One term of eq. (1).

    :param variable: the variable it concerns.
    :param e: the signed time estimate (target) or the normalised position (constraint).
    :param kind: ``"target"`` or ``"constraint"``.
    """

    variable: str
    e: float
    kind: str = "target"


@dataclass(frozen=True, order=True)
class QualitativeAction:
    """Directions of change of the control variables, e.g. ``{"F": "inc"}`` as a sorted tuple."""

    directions: tuple[tuple[str, str], ...]

    @classmethod
    def of(cls, **directions: str) -> QualitativeAction:
        """``QualitativeAction.of(F="inc")``."""
        for name, d in directions.items():
            if d not in _DIRECTIONS:
                raise ValueError(f"direction of {name} must be inc, std or dec, got {d!r}")
        return cls(tuple(sorted(directions.items())))

    def direction(self, control: str) -> int:
        """``+1``, ``0`` or ``-1`` for the control's direction."""
        return _DIRECTIONS[dict(self.directions).get(control, "std")]

    @property
    def rank(self) -> int:
        """How many controls the action changes."""
        return sum(1 for _, d in self.directions if d != "std")

    def __str__(self) -> str:
        return ",".join(f"{c}:{d}" for c, d in self.directions)


def action_effects(
    action: QualitativeAction,
    constraint_signs: Mapping[tuple[str, str], int],
    chains: Sequence[tuple[str, str, str]],
) -> dict[str, int]:
    """The qualitative effects ``E`` of an action, propagated along the derivative chains.

    :param constraint_signs: ``(dependent, control) -> +1/-1`` in the current region
        (``theta_ddot = Q+(F)`` gives ``("theta_ddot", "F"): 1``).
    :param chains: ``(position, velocity, acceleration)`` triples, e.g.
        ``("theta", "theta_dot", "theta_ddot")``.
    :returns: variable -> direction; an acceleration pushed both ways by different controls
        is ambiguous and gets 0 (as in QActor). Relative effects (Šoberl and Bratko 2017): a
        change of the acceleration changes the velocity and the position the same way.
    """
    effects: dict[str, int] = {}
    for position, velocity, acceleration in chains:
        pushes = {
            sign * action.direction(control)
            for (dependent, control), sign in constraint_signs.items()
            if dependent == acceleration and action.direction(control) != 0
        }
        direction = pushes.pop() if len(pushes) == 1 else 0
        for name in (acceleration, velocity, position):
            effects[name] = direction
    return effects


def _walk_at(low: float, width: float, bins: int, circular: bool, x: float, direction: int) -> tuple[int, float]:
    """The bin holding ``x`` when moving in ``direction``, and the distance to that bin's far edge, on a
    field's grid given as numbers (``low``, bin ``width``, ``bins``, circular or not)."""
    rel = (x - low) / width
    k = math.floor(rel)
    frac = rel - k
    if direction < 0 and frac <= 1e-12:  # on an edge, moving down: the bin below
        k, frac = k - 1, 1.0
    b = k % bins if circular else min(max(k, 0), bins - 1)
    if not circular and (k < 0 or k >= bins):
        return b, math.inf  # beyond the ends: the end bin's line holds all the way
    edge = (1.0 - frac) if direction > 0 else frac
    return b, max(edge * width, 1e-12)


def time_to_position(
    field: AccelerationField,
    position: float,
    velocity: float,
    distance: float,
    direction: int,
    top_speed: float,
    max_time_s: float = MAX_TIME_S,
) -> float:
    """Time to travel ``distance`` (>= 0) in ``direction`` from ``(position, velocity)``.

    Accelerate as hard as the field allows towards the target, cruise at ``top_speed``; when
    moving away, stop first (the stopping distance is added to the way). ``inf`` when the motion
    would turn before the target, or when it cannot stop within ``max_time_s``. The field's
    acceleration is constant within a bin, so the way is walked bin by bin with exact
    constant-acceleration kinematics.
    """
    if distance <= 0.0:
        return 0.0
    table = field.reachable_table(direction)
    limit = field.period if field.period is not None else math.inf
    grid = (field.low, field.bin_width, field.bins, field.period is not None)
    v = direction * velocity  # speed towards the target; negative when moving away
    x = position
    t = 0.0
    if v < 0.0:  # stopping phase: moving away at speed -v, decelerating at the reachable rate
        away = -v
        travelled = 0.0
        while away > 0.0:
            b, edge = _walk_at(*grid, x, -direction)
            a = table[b]
            if a > 0.0 and away * away <= 2.0 * a * edge:
                stop = away * away / (2.0 * a)
                t += away / a
                travelled += stop
                x -= direction * stop
                away = 0.0
                break
            if not math.isfinite(edge):
                return math.inf  # beyond the range's end and never stopping
            v2 = away * away - 2.0 * a * edge
            nxt = min(math.sqrt(v2), top_speed)
            t += 2.0 * edge / (away + nxt)
            travelled += edge
            x -= direction * edge
            away = nxt
            if t > max_time_s or travelled > limit:
                return math.inf
        distance += travelled
        v = 0.0
    v = min(v, top_speed)
    remaining = distance
    while remaining > 1e-12:
        b, edge = _walk_at(*grid, x, direction)
        step = min(edge, remaining)
        a = table[b]
        v2 = v * v + 2.0 * a * step
        if v2 <= 0.0:
            return math.inf
        v_next = math.sqrt(v2)
        if v_next > top_speed:  # reach the top speed inside this bin, then cruise
            if v >= top_speed or a <= 0.0:
                t += step / top_speed
            else:
                accel_way = (top_speed * top_speed - v * v) / (2.0 * a)
                t += (top_speed - v) / a + (step - accel_way) / top_speed
            v = top_speed
        else:
            t += 2.0 * step / (v + v_next)
            v = v_next
        x += direction * step
        remaining -= step
        if t > max_time_s:
            return math.inf
    return t


def turn_point(
    field: AccelerationField,
    position: float,
    velocity: float,
    direction: int,
    top_speed: float,
    max_time_s: float = MAX_TIME_S,
) -> tuple[float, float]:
    """Where and when a motion in ``direction`` turns, pushed on as hard as the field allows.

    ``(time, position)`` of the point where the speed towards ``direction`` falls to zero (a
    circular position wrapped into its range), walked bin by bin as :func:`time_to_position`
    walks (beyond a linear range's end its end bin's line holds); ``(inf, nan)`` when it never
    turns within ``max_time_s`` or one period, or goes beyond a linear range's end speeding up.
    """
    v, x, t, travelled = min(direction * velocity, top_speed), position, 0.0, 0.0
    if v <= 0.0:
        return 0.0, position
    table = field.reachable_table(direction)
    limit = field.period if field.period is not None else math.inf
    grid = (field.low, field.bin_width, field.bins, field.period is not None)
    while t <= max_time_s and travelled <= limit:
        b, edge = _walk_at(*grid, x, direction)
        a = table[b]
        if a < 0.0 and v * v <= -2.0 * a * edge:  # turns inside this bin
            x += direction * v * v / (-2.0 * a)
            if field.period is not None:
                x = field.low + (x - field.low) % field.period
            return t + v / -a, x
        if not math.isfinite(edge):
            break
        v_next = min(math.sqrt(v * v + 2.0 * a * edge), top_speed)
        t += 2.0 * edge / (v + v_next)
        travelled += edge
        x += direction * edge
        v = v_next
    return math.inf, math.nan


def time_to_velocity(field: AccelerationField, position: float, velocity: float, target: float) -> float:
    """Time to change the velocity from ``velocity`` to ``target`` at the reachable acceleration here.

    ``inf`` when no control accelerates the needed way at this position.
    """
    change = target - velocity
    if change == 0.0:
        return 0.0
    a = field.reachable(position, 1 if change > 0 else -1)
    return math.inf if a <= 0.0 else abs(change) / a


def objective(current: float, target: float, time_s: float, max_time_s: float = MAX_TIME_S) -> float:
    """The signed ``e_i`` of a target: ``+time`` when ``current`` lies above ``target``.

    Infinite times are capped at ``max_time_s`` so that the gradient stays finite.
    """
    t = min(time_s, max_time_s)
    return t if current > target else -t if current < target else 0.0


def gradient(terms: Sequence[Term]) -> dict[str, float]:
    """``df/de_i`` of eq. (1) for each term, keyed by variable (terms on one variable add up)."""
    grad: dict[str, float] = {}
    for term in terms:
        if term.kind == "target":
            g = term.e
        elif term.kind == "constraint":
            e = term.e
            g = math.copysign(1e12, e) if abs(e) >= 1.0 else 2.0 * e / (1.0 - e * e) ** 2
        else:
            raise ValueError(f"term kind must be 'target' or 'constraint', got {term.kind!r}")
        grad[term.variable] = grad.get(term.variable, 0.0) + g
    return grad


def priority(effects: Mapping[str, int], terms: Sequence[Term]) -> float:
    """``Q(A) = -grad f . E`` (eq. 3) for the effects ``E`` of one action."""
    return -sum(g * effects.get(name, 0) for name, g in gradient(terms).items())


def best_action(
    actions: Sequence[QualitativeAction],
    effects_of: Mapping[QualitativeAction, Mapping[str, int]],
    terms: Sequence[Term],
) -> tuple[QualitativeAction, dict[QualitativeAction, float]]:
    """The action of highest priority and every action's priority.

    Ties are broken deterministically: the action that changes more controls first (QActor's
    rank), then the action's text.
    """
    scores = {a: priority(effects_of[a], terms) for a in actions}
    best = min(actions, key=lambda a: (-scores[a], -a.rank, str(a)))
    return best, scores
