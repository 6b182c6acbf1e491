"""Which way round a swing goes, and when it turns, read off the reachable-acceleration field.

On a circular position (an angle) the goal's value can be reached either way round, and the
qualitative state does not say how much energy a swing has: from a slow start near the bottom a
plan up the side the pendulum moves to is as short as one that first swings through the bottom,
and a swing that will turn short looks like one that will not. The field knows:
:func:`~qreason.priority.time_to_position` says how long pushing as hard as the field allows takes
each way round (``inf``: the motion turns short), :func:`~qreason.priority.turn_point` where a
swing pushed on turns. Where ``ExecutionSettings.swing_by_field`` is set, :class:`SwingWay` reads
the field on :data:`FINE_BINS` times finer bins (:meth:`~qreason.acceleration.AccelerationField.refined`:
near the top of a torque-limited pendulum the reachable acceleration changes sign inside a bin)
for four decisions of a planned episode:

- **catch**: an episode that begins where the goal's value is in reach the shorter way, no faster
  than the hold band's speeds (moving away: stopped before the bottom), is held from its first
  step, as one begun inside the hold band is, and for as long as that holds (a catch the plans
  may never have observed: a pendulum at rest 23 deg from upright that full torque just rights);
- **pump**: where neither way is in reach, the plans kept are those whose first move of the
  position goes the way whose swing ends nearer the goal's value (:func:`swing_end`): through the
  bottom rather than up the near side;
- **turn**: a swing going on the way the field says is out of reach, where the other way is in
  reach sooner than after the swing has turned by itself, turns now: the plan step in force ends
  as ``turned`` (barred, no failure counted) and a plan is made from there. What a pump's
  switching landmark learns by tuning, at every control step, for starts no one plan serves. One
  swing's turns until the goal is reached (each step once, in the state of the first turn): a
  turned swing that turns short again proves the field wrong;
- **on its way**: a plan step that has taken longer than the stuck limit is not ended while the
  field says the swing still reaches the goal's value the way it moves (a slow last climb).

A position on a line is left alone: there the way back does not lead to the same value.

>>> # way = SwingWay(space, executor, goal_hold(task, space.planned), task.hold_exit)
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from qreason.acceleration import AccelerationField
from qreason.executor import Chain, Executor, StepGoal
from qreason.plans import Plan
from qreason.priority import time_to_position, turn_point
from qreason.records import Pair
from qreason.statespace import StateSpace
from qreason.targets import step_goal

__all__ = ["SwingWay", "swing_end", "stop_distance", "FINE_BINS"]

#: the field is read on this many times finer bins, its lines interpolated between bin centres
FINE_BINS = 5


def swing_end(field: AccelerationField, position: float, velocity: float, direction: int, top_speed: float,
              max_time_s: float = 20.0, steps_per_bin: int = 4) -> float | None:
    """Where a swing pushed in ``direction`` as hard as the field allows turns: moving the other
    way it stops first, then it goes on until its speed that way falls to zero again (a circular
    position wrapped into its range). ``None`` where it goes a whole period without turning (over
    the top); ``nan`` where it neither turns nor goes over within ``max_time_s``. Integrated in
    sub-steps of about ``1 / steps_per_bin`` of a bin.

    >>> # swing_end(field, math.radians(170), 0.1, +1, 8.0)   # through the bottom: ends near -120 deg
    """
    table = field.reachable_table(direction)
    x, w, t, travelled = position, direction * velocity, 0.0, 0.0  # w: the speed towards direction
    limit = field.period if field.period is not None else math.inf
    moved_on = w > 0.0
    while travelled < limit:
        if t >= max_time_s:
            return math.nan
        dt = field.bin_width / steps_per_bin / max(abs(w), 0.5)
        before, w = w, min(w + table[field.bin_of(x)] * dt, top_speed)
        if w > 0.0:
            moved_on = True
        elif moved_on:
            x += direction * before * before / (2.0 * (before - w) / dt)  # the rest of the way to the turn
            break
        step = 0.5 * (before + w) * dt  # constant acceleration over the sub-step
        x += direction * step
        travelled += abs(step)
        t += dt
    else:
        return None
    if field.period is not None:
        x = field.low + (x - field.low) % field.period
    return x


def stop_distance(field: AccelerationField, position: float, velocity: float, direction: int, top_speed: float,
                  max_time_s: float = 10.0, steps_per_bin: int = 4) -> float:
    """How far a motion against ``direction`` goes before the field's push in ``direction`` stops it
    (0 where it does not move against it; ``inf`` where it is not stopped within ``max_time_s``)."""
    x, w, t, travelled = position, -direction * velocity, 0.0, 0.0  # w: the speed against direction
    table = field.reachable_table(direction)
    while w > 0.0:
        if t > max_time_s:
            return math.inf
        dt = field.bin_width / steps_per_bin / max(w, 0.5)
        before = w
        w = min(w - table[field.bin_of(x)] * dt, max(before, top_speed))
        step = 0.5 * (before + w) * dt if w > 0.0 else before * before / (2.0 * (before - w) / dt)
        x -= direction * step
        travelled += step
        t += dt
    return travelled


class SwingWay:
    """The field's way round for a held goal's circular positions (see the module docstring).

    :param space: the state space the plans are named in.
    :param executor: the executor (its fields, top speeds and time cap).
    :param hold: the goal's hold (:func:`~qreason.targets.goal_hold`): the values to reach.
    :param hold_exit: the goal's hold band (``task.hold_exit``): a catch arrives no faster than its
        speeds (a swing arriving fast is no catch: the hold could not stop it at the top).
    """

    def __init__(self, space: StateSpace, executor: Executor, hold: StepGoal,
                 hold_exit: Mapping[str, float] | None = None) -> None:
        self.space, self.executor, self.hold = space, executor, hold
        self.speed_limits = {name: limit for name, limit in (hold_exit or {}).items() if name in hold.velocities}
        self.chains: dict[str, tuple[Chain, float, AccelerationField]] = {}  # position -> chain, target, fine field
        for name, (target, _) in hold.positions.items():
            chain = executor.chain_of(name)
            if chain is not None and chain.period is not None and chain.position in executor.fields:
                self.chains[name] = (chain, target, executor.fields[chain.position].refined(FINE_BINS))
        self._steps: dict[Pair, StepGoal] = {}

    def _time(self, name: str, x: float, v: float, direction: int) -> float:
        """The field's time from ``(x, v)`` to the goal's value of ``name`` going ``direction``."""
        chain, target, fine = self.chains[name]
        return time_to_position(fine, x, v, chain.distance(x, target, direction), direction,
                                self.executor.top_speeds[chain.velocity], self.executor.max_time_s)

    def ways(self, values: Mapping[str, float]) -> dict[str, list[tuple[float, float, int]]]:
        """Both ways round to the goal's value of every circular position from the numeric
        ``values``, as ``(distance, time, direction)``, the shorter first (``inf``: out of reach)."""
        out = {}
        for name, (chain, target, _) in self.chains.items():
            x, v = values[name], values[chain.velocity]
            out[name] = sorted((chain.distance(x, target, d), self._time(name, x, v, d), d) for d in (1, -1))
        return out

    def step(self, pair: Pair) -> StepGoal:
        """The executor's targets of the plan step ``pair`` (cached)."""
        goal = self._steps.get(pair)
        if goal is None:
            goal = self._steps[pair] = step_goal(self.space, *pair)
        return goal

    def direction(self, plan: Plan, name: str) -> int:
        """The way ``plan`` first moves the position ``name`` (``+1``, ``-1``; 0: it never does)."""
        for src, dst in zip(plan.states[:-1], plan.states[1:], strict=True):
            way = self.step((src, dst)).positions.get(name, (0.0, 0))[1]
            if way:
                return way
        return 0

    def catch(self, values: Mapping[str, float]) -> bool:
        """Whether the field says every circular position of the goal is in reach the shorter way, at
        speeds within the hold band's; moving away, stopped before it is half way round (one
        stopped only past the bottom is no catch)."""
        if any(abs(values[name] - self.hold.velocities[name]) > limit for name, limit in self.speed_limits.items()):
            return False
        ways = self.ways(values)
        for name, ((dist, time_s, d), _) in ways.items():
            chain, _, fine = self.chains[name]
            v = values[chain.velocity]
            assert chain.period is not None  # self.chains holds circular positions only
            if not math.isfinite(time_s) or (d * v < 0.0 and dist + stop_distance(
                    fine, values[name], v, d, self.executor.top_speeds[chain.velocity]) > 0.5 * chain.period):
                return False
        return bool(ways)

    def pump(self, candidates: Sequence[Plan], values: Mapping[str, float]) -> list[Plan]:
        """The candidates whose first move goes the way a pump should start (:meth:`pump_way`), for
        every circular position neither way in reach; all of them where none goes that way."""
        kept = list(candidates)
        for name, ways in self.ways(values).items():
            if any(math.isfinite(t) for _, t, _ in ways):
                continue
            way = self.pump_way(values, name)
            going = [p for p in kept if self.direction(p, name) == way]
            if going:
                kept = going
        return kept

    def pump_way(self, values: Mapping[str, float], name: str) -> int:
        """The way to push first where neither way reaches the goal's value: the one whose swing
        ends nearer to it (higher up), pushed as hard as the field allows (:func:`swing_end`)."""
        chain, target, fine = self.chains[name]
        top = self.executor.top_speeds[chain.velocity]
        best, way = math.inf, 0
        for d in (1, -1):
            end = swing_end(fine, values[name], values[chain.velocity], d, top, self.executor.max_time_s)
            if end is not None and math.isnan(end):
                continue  # no answer that way within the time cap
            # a swing that does not turn within a period goes over the goal's value
            left = 0.0 if end is None else min(chain.distance(end, target, 1), chain.distance(end, target, -1))
            if left < best:
                best, way = left, d
        return way

    def on_way(self, values: Mapping[str, float]) -> bool:
        """Whether the field says every circular position of the goal reaches its value the way it moves."""
        for name, (chain, _, _) in self.chains.items():
            v = values[chain.velocity]
            if v == 0.0 or not math.isfinite(self._time(name, values[name], v, 1 if v > 0 else -1)):
                return False
        return bool(self.chains)

    def turns(self, pair: Pair, values: Mapping[str, float]) -> bool:
        """Whether the swing along plan step ``pair`` should turn now: on some circular position the
        step travels the way the position moves, the field says the goal's value is out of reach
        that way, and in reach the other way (braking first) sooner than after the swing has turned
        by itself (:func:`~qreason.priority.turn_point`, then back from rest)."""
        step = self.step(pair)
        for name, (chain, _, fine) in self.chains.items():
            x, v = values[name], values[chain.velocity]
            moving = 1 if v > 0.0 else -1 if v < 0.0 else 0
            if moving == 0 or step.positions.get(name, (0.0, 0))[1] != moving:
                continue
            if math.isfinite(self._time(name, x, v, moving)):
                continue
            back = self._time(name, x, v, -moving)
            if not math.isfinite(back):
                continue
            turn_s, turn_x = turn_point(fine, x, v, moving, self.executor.top_speeds[chain.velocity],
                                        self.executor.max_time_s)
            if math.isfinite(turn_s) and back < turn_s + self._time(name, turn_x, 0.0, -moving):
                return True
        return False
