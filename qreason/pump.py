"""A pump's soonest arrival, by dynamic programming over the points where its swings turn.

A swing that reaches the goal's value neither way is pumped: pushed one way as hard as the
reachable-acceleration field allows, turned somewhere (pushed the other way, which brakes it) or
left to turn by itself, and so on, until a swing arrives. Where each swing should turn is a
shortest-path problem over the points where the swings come to rest. With ``V(x, d)`` the soonest
arrival from rest at ``x`` pushed first in direction ``d``,

    V(x, d) = min( arrive(x, d),  min over the points p of the swing pushed on from x:
                                  t_p + stop_p + V(x_p, -d) )

where ``arrive`` is the field's time straight to the goal's value
(:func:`~qreason.priority.time_to_position`), ``t_p`` the time to ``p`` pushed on, ``stop_p`` the
time the push the other way takes to stop the swing, at ``x_p`` (at the swing's own turn
``stop_p = 0``). A swing may be turned early *for another pump*, not only for a way straight back:
a heavy cart's pole, whose push is weak, first swings 20 deg, then 75 deg the other way, then
up (the optimal control's pattern; the rule "turn where the way back then arrives" swings 50 deg
first and arrives later).

``V`` is computed once per field, on a grid of rest points (the field's bin edges), for both
directions at once with numpy: each swing walked bin by bin with exact constant-acceleration
kinematics (the field's line is constant within a bin, as in
:func:`~qreason.priority.time_to_position`), tried turned at every :data:`TURN_EVERY` bin edges,
each turn's stop walked the same way, then :data:`PUMP_SWINGS` rounds of the recursion (inside
the grid a rest point takes its nearest one's value). A query from a state in mid-swing walks that
swing alone on the grid's values, interpolated, and the way straight there walked from the rest
point itself (near the edge of reach a degree decides).

Soonest is not always best: on the paper's cart-pole from an offset start the soonest back-swing
is a bigger one than the earliest turn that arrives (``single``), and its faster swing scores
about 0.15 worse on the reward, which counts the speed too (README). So ``search`` is a setting
(``ExecutionSettings.pump``) for a push weak against gravity, and ``single`` the default.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

import numpy as np

from qreason.acceleration import AccelerationField

__all__ = ["PumpSearch", "swing_path", "wrapped", "PUMP_SWINGS", "TURN_EVERY"]

#: the swings a pump's arrival is looked ahead for
PUMP_SWINGS = 4
#: a swing is tried turned at every this many of the field's bin edges
TURN_EVERY = 2
#: a position this close to a bin edge (in bins) is on it
ON_EDGE = 1e-9

#: ``arrive(x, v, direction, within_s)``: the field's time to the goal's value (``inf``: out of reach)
Arrive = Callable[[float, float, int, float], float]


def swing_path(field: AccelerationField, position: float, velocity: float, direction: int, top_speed: float,
               max_time_s: float = 20.0, steps_per_bin: int = 4) -> Iterator[tuple[float, float, float]]:
    """The points a swing pushed in ``direction`` as hard as the field allows passes, as ``(time,
    position, speed towards direction)`` after every sub-step of about ``1 / steps_per_bin`` of a
    bin (a circular position wrapped into its range): moving the other way it stops first, then it
    goes on until its speed that way falls to zero again; that turn is the last point, with speed
    ``0.0``. The walk ends without one where it goes a whole period (over the top) or ``max_time_s``.

    >>> # [x for _, x, w in swing_path(field, math.radians(170), 0.0, +1, 8.0) if w == 0.0]  # the turn
    """
    table = field.reachable_table(direction)
    x, w, t, travelled = position, direction * velocity, 0.0, 0.0  # w: the speed towards direction
    limit = field.period if field.period is not None else math.inf
    moved_on = w > 0.0
    while travelled < limit and t < max_time_s:
        dt = field.bin_width / steps_per_bin / max(abs(w), 0.5)
        before, w = w, min(w + table[field.bin_of(x)] * dt, top_speed)
        if w > 0.0:
            moved_on = True
        elif moved_on:  # the rest of the way to the turn, at this sub-step's deceleration
            rate = (before - w) / dt
            yield t + before / rate, wrapped(field, x + direction * before * before / (2.0 * rate)), 0.0
            return
        step = 0.5 * (before + w) * dt  # constant acceleration over the sub-step
        x += direction * step
        travelled += abs(step)
        t += dt
        yield t, wrapped(field, x), w


def wrapped(field: AccelerationField, x: float) -> float:
    """``x`` wrapped into a circular field's range (as it is on a linear one)."""
    return x if field.period is None else field.low + (x - field.low) % field.period


class PumpSearch:
    """The soonest arrival of a pump on one circular position (see the module docstring).

    :param field: the reachable-acceleration field the swings are walked on (circular).
    :param target: the goal's value of the position.
    :param arrive: the field's time straight to the goal's value (:func:`~qreason.priority.time_to_position`).
    :param top_speed: the velocity's top speed.
    :param max_time_s: the time cap (later is no arrival).
    :param swings: the most swings looked ahead.
    :param every: a swing is tried turned at every this many bin edges.
    """

    def __init__(self, field: AccelerationField, target: float, arrive: Arrive, top_speed: float,
                 max_time_s: float, swings: int = PUMP_SWINGS, every: int = TURN_EVERY) -> None:
        if field.period is None:
            raise ValueError("a pump swings a circular position")
        self.field, self.target, self.arrive = field, target, arrive
        self.top, self.cap, self.swings, self.every = top_speed, max_time_s, swings, every
        self._tables = {d: np.asarray(field.reachable_table(d), dtype=float) for d in (1, -1)}
        self._pumped: dict[int, dict[int, np.ndarray]] | None = None  # swings -> direction -> grid

    # -- the grid of rest points ----------------------------------------------------------------
    def value(self, x: float, direction: int, swings: int | None = None) -> float:
        """``V(x, direction)``: the soonest arrival from rest at ``x`` pushed first in ``direction``
        with at most ``swings`` swings (default :attr:`swings`): straight there (walked from ``x``
        itself: near the edge of reach a degree decides), or pumped (the grid's value, interpolated
        between its two nearest rest points where both arrive)."""
        k = self.swings if swings is None else swings
        if k < 1:
            return math.inf
        if k == 1:
            return self.arrive(x, 0.0, direction, self.cap)
        if self._pumped is None:
            self._pumped = self._grid()
        field, pumped = self.field, self._pumped[min(k, self.swings)][direction]
        rel = (x - field.low) / field.bin_width
        i = math.floor(rel)
        frac, a, b = rel - i, float(pumped[i % field.bins]), float(pumped[(i + 1) % field.bins])
        by_grid = a + frac * (b - a) if math.isfinite(a) and math.isfinite(b) else (a if frac < 0.5 else b)
        return min(self.arrive(x, 0.0, direction, min(by_grid, self.cap)), by_grid)

    def _walk_at(self, x: np.ndarray, direction: int) -> tuple[np.ndarray, np.ndarray]:
        """Each ``x``'s bin moving ``direction`` and the way to its far edge; a position within
        :data:`ON_EDGE` bins of an edge is on it (a walk that stepped to an edge lands a rounding
        error short of it, and would take a step of nothing into the bin it just left)."""
        field = self.field
        rel = (x - field.low) / field.bin_width
        near = np.round(rel)
        rel = np.where(np.abs(rel - near) <= ON_EDGE, near, rel)
        k = np.floor(rel)
        frac = rel - k
        if direction < 0:
            on_edge = frac <= 0.0
            k, frac = np.where(on_edge, k - 1, k), np.where(on_edge, 1.0, frac)
        edge = (1.0 - frac) if direction > 0 else frac
        return k.astype(int) % field.bins, np.maximum(edge * field.bin_width, 1e-12)

    def _walk_one(self, x: float, direction: int) -> tuple[int, float]:
        """:meth:`_walk_at` for one position."""
        field = self.field
        rel = (x - field.low) / field.bin_width
        if abs(rel - round(rel)) <= ON_EDGE:
            rel = float(round(rel))
        k = math.floor(rel)
        frac = rel - k
        if direction < 0 and frac <= 0.0:
            k, frac = k - 1, 1.0
        edge = (1.0 - frac) if direction > 0 else frac
        return k % field.bins, max(edge * field.bin_width, 1e-12)

    def _grid(self) -> dict[int, dict[int, np.ndarray]]:
        """The soonest arrival by a pump of at most ``k`` swings from rest at every bin edge, both
        ways, for ``k = 2 .. swings`` (``inf``: none)."""
        field, n = self.field, self.field.bins
        assert field.period is not None
        rest = field.low + field.bin_width * np.arange(n)
        arrive, turns, ends = {}, {}, {}
        for d in (1, -1):
            arrive[d], turns[d], ends[d] = self._swings_from(rest, d)
        def nearest(x: np.ndarray) -> np.ndarray:  # the grid's rest point nearest each position
            return np.round((np.nan_to_num(x, nan=0.0) - field.low) / field.bin_width).astype(int) % n

        values = dict(arrive)
        out: dict[int, dict[int, np.ndarray]] = {}
        for k in range(2, self.swings + 1):
            later, pumped = {}, {}  # by a pump alone, turned once or more
            for d in (1, -1):
                t, stop_t, stop_x = turns[d]
                end_t, end_x = ends[d]
                back = values[-d]
                turned = t + stop_t + back[nearest(stop_x)]
                best = np.min(np.where(np.isfinite(turned), turned, np.inf), axis=1, initial=np.inf)
                ended = np.where(end_t > 0.0, end_t + back[nearest(end_x)], np.inf)
                pumped[d] = np.minimum(best, np.nan_to_num(ended, nan=np.inf, posinf=np.inf))
                pumped[d] = np.where(pumped[d] <= self.cap, pumped[d], np.inf)
                later[d] = np.minimum(arrive[d], pumped[d])
            values, out[k] = later, pumped
        return out

    def _swings_from(self, rest: np.ndarray, d: int) -> tuple[np.ndarray, tuple, tuple]:
        """From rest at each of ``rest`` pushed ``d``: the arrival straight there, the turn
        candidates ``(t, stop time, stop position)`` (``(len(rest), J)``), the swing's own turn."""
        field = self.field
        period = float(field.period)  # type: ignore[arg-type]
        table = self._tables[d]
        n = len(rest)
        x, v, t = rest.copy(), np.zeros(n), np.zeros(n)
        travelled, left = np.zeros(n), ((self.target - rest) * d) % period
        arrive, end_t, end_x = np.where(left <= 0.0, 0.0, np.inf), np.zeros(n), np.full(n, np.nan)
        alive = left > 0.0  # at rest on the goal's value: arrived
        cand_t, cand_x, cand_v = [], [], []
        for step in range(field.bins + 1):
            if not alive.any():
                break
            b, edge = self._walk_at(x, d)
            a = table[b]
            rem = left - travelled
            reach = alive & (rem <= edge)
            v2r = v * v + 2.0 * a * np.minimum(rem, edge)
            hit = reach & (v2r > 0.0)
            with np.errstate(divide="ignore", invalid="ignore"):
                arrive = np.where(hit, t + 2.0 * rem / (v + np.minimum(np.sqrt(np.maximum(v2r, 0.0)), self.top)),
                                  arrive)
            v2 = v * v + 2.0 * a * edge
            turning = alive & ~hit & (v2 <= 0.0)
            with np.errstate(divide="ignore", invalid="ignore"):
                end_t = np.where(turning, t + v / -a, end_t)
                end_x = np.where(turning, x + d * v * v / (-2.0 * a), end_x)
            alive &= ~(hit | turning)
            v_next = np.minimum(np.sqrt(np.maximum(v2, 0.0)), self.top)
            with np.errstate(divide="ignore", invalid="ignore"):
                dt = 2.0 * edge / (v + v_next)
            t = np.where(alive, t + dt, t)
            x = np.where(alive, x + d * edge, x)
            travelled = np.where(alive, travelled + edge, travelled)
            v = np.where(alive, v_next, v)
            alive &= (t <= self.cap) & (travelled < period)
            if step % self.every == self.every - 1:
                cand_t.append(np.where(alive, t, np.inf))
                cand_x.append(x.copy())
                cand_v.append(np.where(alive, v, 0.0))
        if not cand_t:
            empty = np.full((n, 1), np.inf)
            return arrive, (empty, empty, empty), (end_t, end_x)
        ct, cx, cv = (np.stack(c, axis=1) for c in (cand_t, cand_x, cand_v))
        stop_t, stop_x = self._stops(cx.ravel(), cv.ravel(), d)
        return arrive, (ct, stop_t.reshape(ct.shape), stop_x.reshape(ct.shape)), (end_t, end_x)

    def _stops(self, x: np.ndarray, w: np.ndarray, d: int) -> tuple[np.ndarray, np.ndarray]:
        """Where and when swings at ``x`` moving ``d`` at speed ``w`` come to rest pushed ``-d`` (``inf``: not)."""
        field = self.field
        brake = self._tables[-d]  # the acceleration towards -d: it decelerates a motion towards d
        t, x = np.zeros_like(x), x.copy()
        stop_t, stop_x = np.full_like(x, np.inf), x.copy()
        moving = w > 0.0
        stop_t = np.where(moving, stop_t, np.where(np.isfinite(w), 0.0, np.inf))
        travelled = np.zeros_like(x)
        for _ in range(field.bins // 2 + 1):
            if not moving.any():
                break
            b, edge = self._walk_at(x, d)
            a = -brake[b]
            v2 = w * w + 2.0 * a * edge
            stops = moving & (v2 <= 0.0)
            with np.errstate(divide="ignore", invalid="ignore"):
                stop_t = np.where(stops, t + w / -a, stop_t)
                stop_x = np.where(stops, x + d * w * w / (-2.0 * a), stop_x)
            moving &= ~stops
            w_next = np.minimum(np.sqrt(np.maximum(v2, 0.0)), max(self.top, 0.0))
            with np.errstate(divide="ignore", invalid="ignore"):
                t = np.where(moving, t + 2.0 * edge / (w + w_next), t)
            x = np.where(moving, x + d * edge, x)
            travelled = np.where(moving, travelled + edge, travelled)
            w = np.where(moving, w_next, w)
            moving &= (t <= self.cap) & (travelled < 0.5 * float(field.period))  # type: ignore[arg-type]
        return stop_t, stop_x

    # -- a query in mid-swing -------------------------------------------------------------------
    def soonest(self, x: float, v: float, direction: int, within_s: float = math.inf, *,
                any_sooner: bool = False, swings: int | None = None) -> float:
        """The soonest arrival from ``(x, v)`` pushed first in ``direction``: straight there, or the
        swing turned at one of its bin edges ahead (the first :attr:`every` edges on: turning now is
        :meth:`turned_now`) or at its own turn, and pumped on from where it stops (``within_s`` where
        nothing arrives sooner; ``inf`` past the time cap). ``any_sooner``: the first arrival found
        sooner than ``within_s`` is returned (enough to know that there is one); ``swings``: at
        most this many swings, the one under way included (default :attr:`swings`)."""
        best = self._soonest(x, v, direction, within_s, any_sooner, self.swings if swings is None else swings)
        return best if best <= self.cap else math.inf

    def _soonest(self, x: float, v: float, direction: int, within_s: float, any_sooner: bool, k: int) -> float:
        best = min(self.arrive(x, v, direction, within_s), within_s)
        if (any_sooner and best < within_s) or k <= 1:
            return best
        if direction * v < 0.0:  # moving the other way: stopped first, then pumped from rest there
            stop = self.stop(x, -direction * v, -direction)
            return best if stop is None else min(best, stop[0] + self.value(stop[1], direction, k))
        for i, (t, at, w) in enumerate(self._pushed(x, direction * v, direction)):
            if t >= best:
                break
            if w > 0.0:
                if (i + 1) % self.every:
                    continue
                stop = self.stop(at, w, direction)
                if stop is not None:
                    best = min(best, t + stop[0] + self.value(stop[1], -direction, k - 1))
            elif t > 0.0:  # its own turn, at rest there
                best = min(best, t + self.value(at, -direction, k - 1))
            if any_sooner and best < within_s:
                break
        return best

    def turned_now(self, x: float, v: float, moving: int, swings: int | None = None) -> float:
        """The soonest arrival turning the swing now: pushed the other way from ``(x, v)`` (moving
        ``moving``), stopped, then pumped from rest there (at most ``swings`` swings in all, the
        one under way included)."""
        k = self.swings if swings is None else swings
        stop = self.stop(x, moving * v, moving) if k > 1 else None
        best = math.inf if stop is None else stop[0] + self.value(stop[1], -moving, k - 1)
        return best if best <= self.cap else math.inf

    def _pushed(self, x: float, v: float, d: int) -> Iterator[tuple[float, float, float]]:
        """A swing from ``x`` at speed ``v >= 0`` towards ``d`` pushed on: ``(time, position, speed)``
        at each bin edge it passes, and its turn with speed ``0.0`` (none over a period or the cap)."""
        field, table = self.field, self._tables[d]
        t = travelled = 0.0
        period = float(field.period)  # type: ignore[arg-type]
        while t <= self.cap and travelled < period:
            b, edge = self._walk_one(x, d)
            a = float(table[b])
            v2 = v * v + 2.0 * a * edge
            if v2 <= 0.0:
                yield (t + v / -a, wrapped(field, x + d * v * v / (-2.0 * a)), 0.0) if a < 0.0 else (t, x, 0.0)
                return
            v_next = min(math.sqrt(v2), self.top)
            t += 2.0 * edge / (v + v_next)
            x, v = x + d * edge, v_next
            travelled += edge
            yield t, wrapped(field, x), v

    def stop(self, x: float, speed: float, moving: int) -> tuple[float, float] | None:
        """``(time, position)`` where a swing at ``x`` moving ``moving`` at ``speed`` comes to rest,
        pushed the other way as hard as the field allows (``None``: not within the time cap or a period)."""
        field, brake = self.field, self._tables[-moving]
        t = travelled = 0.0
        period = float(field.period)  # type: ignore[arg-type]
        while speed > 0.0:
            b, edge = self._walk_one(x, moving)
            a = -float(brake[b])  # the acceleration towards ``moving`` while pushed the other way
            v2 = speed * speed + 2.0 * a * edge
            if v2 <= 0.0:
                return t + speed / -a, wrapped(field, x + moving * speed * speed / (-2.0 * a))
            v_next = min(math.sqrt(v2), max(self.top, speed))
            t += 2.0 * edge / (speed + v_next)
            x, speed = x + moving * edge, v_next
            travelled += edge
            if t > self.cap or travelled >= 0.5 * period:
                return None  # not stopped within half a way round: over the top
        return t, wrapped(field, x)
