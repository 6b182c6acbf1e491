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
  position goes the way whose pump arrives soonest (:meth:`SwingWay.pump_time`: each swing pushed
  on, or turned early where the way back then arrives soonest): from a start at rest off the
  bottom, often a back-swing up the side it is on rather than the swing through the bottom that
  ends higher. Where no plan goes that way from rest, plans that first set it moving that way;
  where neither way arrives within the time cap, the way whose swing ends nearer the goal's value
  (:func:`swing_end`);
- **turn**: a swing going on the way the field says is out of reach, where the other way is in
  reach sooner than after the swing has turned by itself and the plans have a way on without the
  step, turns now: the plan step in force ends as ``turned`` (barred, no failure counted) and a
  plan is made from there. What a pump's switching landmark learns by tuning, at every control
  step, for starts no one plan serves. One swing's turns until the goal is reached (each step
  once, in the state of the first turn): a turned swing that turns short again proves the field wrong;
- **on its way**: a plan step that has taken longer than the stuck limit is not ended while the
  field says the swing still reaches the goal's value the way it moves (a slow last climb).

With ``ExecutionSettings.pump = "search"`` the pump and the turn ask :class:`~qreason.pump.PumpSearch`
instead: each swing is turned where the goal's value is reached soonest, for a way straight back
or for another pump (dynamic programming over the swings' rest points), the plans kept go the way
that arrives soonest also where a way is in reach, and a swing turned may be turned again once it
swings back (each of a pump's swings); ``single``, the default, is the rule above.

A position on a line is left alone: there the way back does not lead to the same value.

>>> # way = SwingWay(space, executor, goal_hold(task, space.planned), task.hold_exit)
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence

from qreason.acceleration import AccelerationField
from qreason.executor import Chain, Executor, StepGoal
from qreason.plans import Plan, PlanStep
from qreason.priority import time_to_position, turn_point
from qreason.pump import PUMP_SWINGS, PumpSearch, swing_path
from qreason.records import PUMPS, Pair
from qreason.statespace import QualitativeState, StateSpace
from qreason.targets import step_goal

__all__ = ["SwingWay", "swing_end", "stop_distance", "FINE_BINS"]

#: the field is read on this many times finer bins, its lines interpolated between bin centres
FINE_BINS = 5
#: ``single``: a swing is tried turned every this many of its sub-steps on the learner's own bins,
#: then every fourth one around the soonest on the fine field (:meth:`SwingWay.pump_time`)
CHECK_EVERY = 16


def swing_end(field: AccelerationField, position: float, velocity: float, direction: int, top_speed: float,
              max_time_s: float = 20.0, steps_per_bin: int = 4) -> float | None:
    """Where a swing pushed in ``direction`` as hard as the field allows turns (:func:`swing_path`).
    ``None`` where it goes a whole period without turning (over the top); ``nan`` where it neither
    turns nor goes over within ``max_time_s``.

    >>> # swing_end(field, math.radians(170), 0.1, +1, 8.0)   # through the bottom: ends near -120 deg
    """
    t, w = 0.0, direction * velocity
    for t, x, w in swing_path(field, position, velocity, direction, top_speed, max_time_s, steps_per_bin):
        if w == 0.0 and t > 0.0:
            return x
    return math.nan if t >= max_time_s else None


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
                 hold_exit: Mapping[str, float] | None = None, mode: str = "single") -> None:
        if mode not in PUMPS:
            raise ValueError(f"pump must be one of {', '.join(PUMPS)}, got {mode!r}")
        self.space, self.executor, self.hold, self.mode = space, executor, hold, mode
        self.speed_limits = {name: limit for name, limit in (hold_exit or {}).items() if name in hold.velocities}
        self.chains: dict[str, tuple[Chain, float, AccelerationField]] = {}  # position -> chain, target, fine field
        for name, (target, _) in hold.positions.items():
            chain = executor.chain_of(name)
            if chain is not None and chain.period is not None and chain.position in executor.fields:
                self.chains[name] = (chain, target, executor.fields[chain.position].refined(FINE_BINS))
        self._steps: dict[Pair, StepGoal] = {}
        self._pumps: dict[str, PumpSearch] = {}
        self._turned_moving: dict[str, int] = {}  # the way the position moved where it was last turned

    def _time(self, name: str, x: float, v: float, direction: int, within_s: float | None = None,
              coarse: bool = False) -> float:
        """The field's time from ``(x, v)`` to the goal's value of ``name`` going ``direction``
        (``inf`` beyond ``within_s``, by default the executor's time cap), on the fine field, or on
        the learner's own bins where ``coarse``."""
        chain, target, fine = self.chains[name]
        cap = self.executor.max_time_s if within_s is None else min(within_s, self.executor.max_time_s)
        return time_to_position(self.executor.fields[chain.position] if coarse else fine, x, v,
                                chain.distance(x, target, direction), direction,
                                self.executor.top_speeds[chain.velocity], cap)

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

    def pump(self, candidates: Sequence[Plan], values: Mapping[str, float], current: str = "",
             plans_from: Callable[[str], Sequence[Plan]] | None = None) -> list[Plan]:
        """The candidates whose first move goes the way that arrives soonest, straight there or pumped
        (:meth:`pump_way`), for every circular position. Where none goes that way and the position is
        at rest in ``current`` (the shortest plans all swing through the bottom first; the back-swing
        up the side a start is on is a longer path in the state space), the plans that set it moving
        that way and go on as ``plans_from`` that state plans, moving it that way first too; all the
        candidates where there are none."""
        kept = list(candidates)
        in_reach = self.ways(values) if self.mode == "single" else {}  # the search keeps the soonest way
        for name in self.chains:
            if any(math.isfinite(t) for _, t, _ in in_reach.get(name, ())):
                continue  # single: a way in reach, the plans go as they please
            way = self.pump_way(values, name)
            going = [p for p in kept if self.direction(p, name) == way]
            if not going and plans_from is not None and way:
                start = self._set_moving(current, self.chains[name][0].velocity, way)
                if start is not None:
                    going = [Plan((PlanStep(current, start, ""), *p.steps)) for p in plans_from(start)
                             if self.direction(p, name) == way]
            if going:
                kept = going
        return kept

    def _set_moving(self, current: str, velocity: str, way: int) -> str | None:
        """The state next to ``current`` where ``velocity``, at rest there, has its neighbouring value
        ``way`` (``None``: not at rest, or no value that way)."""
        state, qs = self.space.parse_state(current), self.space.space(velocity)
        column, values = self.space.names.index(velocity), qs.values()
        i = values.index(state.values[column]) + way
        if state.values[column].sign != "zero" or not 0 <= i < len(values):
            return None
        return QualitativeState((*state.values[:column], values[i], *state.values[column + 1:])).name

    def pump_way(self, values: Mapping[str, float], name: str) -> int:
        """The way to push first where neither way reaches the goal's value: the one whose pump
        brings it there soonest (:meth:`pump_time`); where neither does within the time cap, the
        one whose swing ends nearer to it (higher up), pushed as hard as the field allows
        (:func:`swing_end`)."""
        up = self.pump_time(values, name, 1)
        down = self.pump_time(values, name, -1, up)  # only sooner counts
        if math.isfinite(up) or math.isfinite(down):
            return -1 if down < up else 1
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

    def pump_time(self, values: Mapping[str, float], name: str, direction: int, within_s: float = math.inf) -> float:
        """The field's soonest arrival at the goal's value of ``name`` by a pump that pushes first in
        ``direction`` (``inf``: not within the time cap; only arrivals sooner than ``within_s`` are
        looked for). ``single`` (:attr:`mode`): each of up to :data:`PUMP_SWINGS` swings pushed on
        until it turns by itself, or turned early where the goal's value is then in reach straight
        back; ``search``: each swing turned where that arrives soonest, for a way straight back or
        for another pump (:class:`~qreason.pump.PumpSearch`). A back-swing up the side a start is
        already on can beat one through the bottom that ends higher."""
        if self.mode == "single":
            return self._single_pump_time(values, name, direction, within_s)
        chain = self.chains[name][0]
        best = self._pump(name).soonest(values[name], values[chain.velocity], direction, within_s)
        return best if best < within_s else math.inf

    def _single_pump_time(self, values: Mapping[str, float], name: str, direction: int,
                          within_s: float = math.inf) -> float:
        """``single``: the field's soonest arrival at the goal's value of ``name`` by a pump that pushes first in
        ``direction``: each of up to :data:`PUMP_SWINGS` swings pushed on until it turns by itself,
        or turned early (braking, then the other way as hard as the field allows) where the goal's
        value is then in reach soonest (``inf``: not within the time cap). A back-swing up the side
        a start is already on can beat one through the bottom that ends higher: the way back from
        it is the one that arrives. Only arrivals sooner than ``within_s`` are looked for (``inf`` where
        there is none)."""
        chain, _, fine = self.chains[name]
        top, cap = self.executor.top_speeds[chain.velocity], self.executor.max_time_s
        x, v, d, start = values[name], values[chain.velocity], direction, 0.0
        best = min(self._time(name, x, v, d, within_s), within_s)
        for _ in range(PUMP_SWINGS):
            path = []
            for point in swing_path(fine, x, v, d, top, cap - start):
                path.append(point)
                if start + point[0] >= best:
                    break
            going = [p for p in path if p[2] > 0.0]  # the points where the swing could turn
            # the soonest on the learner's own bins, then every fourth point around it on the fine field
            _, k = self._turned(name, going, range(0, len(going), CHECK_EVERY), d, best - start, coarse=True)
            if k >= 0:
                arrival, _ = self._turned(name, going, range(max(0, k - CHECK_EVERY + 4), k + CHECK_EVERY, 4), d,
                                          best - start)
                best = min(best, start + arrival)
            t, at, w = path[-1] if path else (0.0, x, d * v)
            if w != 0.0 or t == 0.0 or start + t >= best:
                break  # over the top, out of time, or no sooner this way: no further swing
            start, x, v, d = start + t, at, 0.0, -d
            best = min(best, start + self._time(name, x, 0.0, d, best - start))
        return best if best < within_s else math.inf

    def _turned(self, name: str, points: Sequence[tuple[float, float, float]], tried: Iterable[int], direction: int,
                within_s: float, coarse: bool = False) -> tuple[float, int]:
        """The soonest arrival at the goal's value of ``name`` turning at one of the ``tried`` points
        of a swing (``(time, position, speed towards direction)``), braking then going the other
        way, and that point's index (``within_s`` and -1 where none arrives sooner)."""
        best, at = within_s, -1
        for i in tried:
            if i >= len(points):
                break
            t, x, w = points[i]
            if t < best:
                arrival = t + self._time(name, x, direction * w, -direction, best - t, coarse)
                if arrival < best:
                    best, at = arrival, i
        return best, at

    def _pump(self, name: str) -> PumpSearch:
        """The pump search of ``name`` on the fine field (made once: the field is the episode's)."""
        pump = self._pumps.get(name)
        if pump is None:
            chain, target, fine = self.chains[name]
            pump = self._pumps[name] = PumpSearch(
                fine, target, lambda x, v, d, within: self._time(name, x, v, d, within),
                self.executor.top_speeds[chain.velocity], self.executor.max_time_s)
        return pump

    def on_way(self, values: Mapping[str, float]) -> bool:
        """Whether the field says every circular position of the goal reaches its value the way it moves."""
        for name, (chain, _, _) in self.chains.items():
            v = values[chain.velocity]
            if v == 0.0 or not math.isfinite(self._time(name, values[name], v, 1 if v > 0 else -1)):
                return False
        return bool(self.chains)

    def turns(self, pair: Pair, values: Mapping[str, float]) -> bool:
        """Whether the swing along plan step ``pair`` should turn now: on some circular position the
        step travels the way the position moves, and (``search``) turning now, pushing the other way
        and pumping on from where the swing comes to rest, arrives at the goal's value no later than
        pushing on does, straight there or turned later (:class:`~qreason.pump.PumpSearch`);
        ``single``: :meth:`_single_turns`."""
        if self.mode == "single":
            return self._single_turns(pair, values)
        for name, x, v, moving in self._travelled(pair, values):
            pump = self._pump(name)
            now = pump.turned_now(x, v, moving)
            if math.isfinite(now) and pump.soonest(x, v, moving, now, any_sooner=True) >= now:
                self._turned_moving = {name: moving}
                return True
        return False

    def _travelled(self, pair: Pair, values: Mapping[str, float]) -> Iterator[tuple[str, float, float, int]]:
        """The circular positions that plan step ``pair`` travels the way they move, as ``(name,
        position, velocity, the way it moves)``."""
        step = self.step(pair)
        for name, (chain, _, _) in self.chains.items():
            x, v = values[name], values[chain.velocity]
            moving = 1 if v > 0.0 else -1 if v < 0.0 else 0
            if moving != 0 and step.positions.get(name, (0.0, 0))[1] == moving:
                yield name, x, v, moving

    def swung_back(self, values: Mapping[str, float]) -> bool:
        """Whether the position last turned (:meth:`turns`) now moves the other way: that swing is
        over, and the next one may be turned once more (a pump turns each of its swings)."""
        back = bool(self._turned_moving) and all(
            values[self.chains[name][0].velocity] * moving < 0.0 for name, moving in self._turned_moving.items())
        if back:
            self._turned_moving = {}
        return back

    def _single_turns(self, pair: Pair, values: Mapping[str, float]) -> bool:
        """``single``: whether the swing along plan step ``pair`` should turn now: on some circular
        position the step travels the way the position moves, the field says the goal's value is out of reach
        that way, and in reach the other way (braking first) sooner than after the swing has turned
        by itself (:func:`~qreason.priority.turn_point`, then back from rest)."""
        for name, x, v, moving in self._travelled(pair, values):
            chain, _, fine = self.chains[name]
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
