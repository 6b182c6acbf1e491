"""Fail states kept off: a bounded position is braked before it reaches the end of its range.

A position whose range is bounded (``topology = "bounded"``: finite ``low`` and ``high``, not
circular) in a task whose terminated episodes are failures has walls at its range ends: the plant
ends the episode there (the cart-pole's track). :class:`Guard` keeps every such position off its
walls, in the random experiments and in planned episodes alike: at each control step it takes the
distance the position needs to stop at the deceleration the control can give, and when that
distance (plus one control period of travel and a margin of :data:`WALL_MARGIN_BANDS` bands) reaches
the wall it moves towards, it overrides the control with the limit that brakes, until the velocity has turned.

Which limit brakes, and how hard, is the position's qualitative model ``v' = Q+(u)`` (or ``Q-``)
measured as a line: :class:`Response` fits ``v' = a + b u`` by least squares to every step seen so
far (its sign is the constraint's sign; ``a + b u`` at the braking limit the deceleration; through
the origin while only one force has been seen), and is updated at every step, so the first
experiment is guarded from its second step on.

>>> # guard = Guard.of(task, traces); override = guard.check(obs)   # None: leave the control be
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from qreason.records import EpisodeTrace
from qreason.task import Task

__all__ = ["WALL_MARGIN_BANDS", "Wall", "Response", "Guard", "walls_of"]

#: The guard stops a position this many landmark bands short of its wall.
WALL_MARGIN_BANDS = 2.0
#: The stopping distance is taken this much longer than the line's deceleration says (its error).
STOP_SAFETY = 1.5
#: The line has a slope of its own once the forces seen spread this share of the control's range.
MIN_SPREAD = 0.1


@dataclass(frozen=True)
class Wall:
    """A bounded position whose range ends are fail states.

    :param position: the position variable.
    :param velocity: its velocity.
    :param i: the position's column in observations.
    :param j: the velocity's column.
    :param low: the lower end.
    :param high: the upper end.
    :param margin: how far short of an end the guard stops it.
    """

    position: str
    velocity: str
    i: int
    j: int
    low: float
    high: float
    margin: float


def walls_of(task: Task) -> list[Wall]:
    """The walls of ``task``: every bounded chain position, when a terminated episode is a failure
    (not one a reach goal's region names: the episode is meant to end that way)."""
    domain = task.domain
    if task.termination != "failure":
        return []
    names = domain.names
    out = []
    for x, v in domain.derivatives:
        if x not in names or v not in names or x in task.measure_wrapped or x in domain.reach:
            continue
        var = domain.variable(x)
        if var.low is None or var.high is None or not (math.isfinite(var.low) and math.isfinite(var.high)):
            continue
        out.append(Wall(x, v, names.index(x), names.index(v), var.low, var.high, WALL_MARGIN_BANDS * var.band))
    return out


@dataclass(frozen=True)
class Response:
    """The least-squares line ``v' = a + b u`` of one velocity against one control, as running sums.

    :param n: samples.
    :param su: sum of ``u``.
    :param suu: sum of ``u^2``.
    :param sa: sum of ``v'``.
    :param sua: sum of ``u v'``.
    """

    n: float = 0.0
    su: float = 0.0
    suu: float = 0.0
    sa: float = 0.0
    sua: float = 0.0

    def add(self, u: np.ndarray, acc: np.ndarray) -> Response:
        """The line with more samples."""
        u, acc = np.asarray(u, dtype=float).ravel(), np.asarray(acc, dtype=float).ravel()
        ok = np.isfinite(u) & np.isfinite(acc)
        u, acc = u[ok], acc[ok]
        return Response(self.n + len(u), self.su + float(u.sum()), self.suu + float(u @ u),
                        self.sa + float(acc.sum()), self.sua + float(u @ acc))

    @property
    def line(self) -> tuple[float, float] | None:
        """``(a, b)``; while every control seen was the same ``u0 != 0`` (the first held force of the
        first experiment), the line through the origin ``b = mean(v') / u0``; ``None`` before any
        step, or when every control seen was 0."""
        return _line(self.n, self.su, self.suu, self.sa, self.sua)


def _line(n: float, su: float, suu: float, sa: float, sua: float,
          min_spread: float = 0.0) -> tuple[float, float] | None:
    """The least-squares line from its sums (see :attr:`Response.line`); through the origin while
    the controls seen spread less than ``min_spread`` (their standard deviation): a slope between
    two nearly equal forces is whatever else moved the velocity meanwhile."""
    det = n * suu - su**2
    if n >= 2 and det > 1e-12 * max(1.0, n * suu) and math.sqrt(det) / n >= min_spread:
        b = (n * sua - su * sa) / det
        return (sa - b * su) / n, b
    if n >= 1 and suu > 0:  # one force (or nearly) so far: the line through the origin (the sign is known)
        return 0.0, sua / suu
    return None


@dataclass
class Guard:
    """Keeps every :class:`Wall`'s position off its ends (see the module docstring).

    :param walls: the walls.
    :param low: the control's lower limit (the guard acts on the first control).
    :param high: its upper limit.
    :param dt_s: the control period.
    :param responses: position -> its :class:`Response` fitted to whole traces (:meth:`learn`); the
        steps added one at a time (:meth:`step`) go to running sums on top of it (:meth:`line`).
    :param braking: position -> the control braking it now and the way it was heading (until its
        velocity turns).
    :param overrides: control steps overridden since the episode began.
    """

    walls: list[Wall]
    low: float
    high: float
    dt_s: float
    responses: dict[str, Response] = field(default_factory=dict)
    braking: dict[str, tuple[float, int]] = field(default_factory=dict)
    overrides: int = 0
    _sums: dict[str, list[float]] = field(default_factory=dict, init=False, repr=False, compare=False)
    _lines: dict[str, tuple[float, float] | None] = field(default_factory=dict, init=False, repr=False,
                                                          compare=False)

    @classmethod
    def of(cls, task: Task, traces: Sequence[EpisodeTrace] = ()) -> Guard:
        """The guard of ``task`` with the lines fitted to ``traces`` (this run's episodes so far)."""
        control = task.domain.controls[0]
        guard = cls(walls_of(task), control.low, control.high, task.domain.dt_s)
        for trace in traces:
            guard.learn(trace.observations, trace.controls[:, 0])
        return guard

    @property
    def active(self) -> bool:
        """Whether there is a wall to keep off."""
        return bool(self.walls)

    def learn(self, observations: np.ndarray, controls: np.ndarray) -> None:
        """Add the steps of a trace (``(T + 1, k)`` observations, ``(T,)`` first controls) to the lines."""
        if not self.walls or len(observations) < 2:
            return
        n = len(observations) - 1
        for w in self.walls:
            acc = np.diff(observations[:, w.j]) / self.dt_s
            base = self.responses.get(w.position) or Response()
            sums = self._sums.pop(w.position, None)  # steps added one at a time: folded in first
            if sums is not None:
                base = Response(*sums)
            self.responses[w.position] = base.add(controls[:n], acc)
            self._lines.pop(w.position, None)

    def step(self, obs: np.ndarray, u: float, nxt: np.ndarray) -> None:
        """Add one step (``obs`` -> ``nxt`` under control ``u``) to the lines (plain floats: a per-step path)."""
        u = float(u)
        if not math.isfinite(u):
            return
        for w in self.walls:
            acc = (float(nxt[w.j]) - float(obs[w.j])) / self.dt_s
            if not math.isfinite(acc):
                continue
            sums = self._sums.get(w.position)
            if sums is None:
                r = self.responses.get(w.position) or Response()
                sums = self._sums[w.position] = [r.n, r.su, r.suu, r.sa, r.sua]
            sums[0] += 1.0
            sums[1] += u
            sums[2] += u * u
            sums[3] += acc
            sums[4] += u * acc
            self._lines.pop(w.position, None)

    def line(self, position: str) -> tuple[float, float] | None:
        """The braking line ``(a, b)`` of ``position`` from every step seen (``None``: no slope yet)."""
        if position not in self._lines:
            sums = self._sums.get(position)
            if sums is None:
                r = self.responses.get(position) or Response()
                sums = [r.n, r.su, r.suu, r.sa, r.sua]
            n, su, suu, sa, sua = sums
            self._lines[position] = _line(n, su, suu, sa, sua, min_spread=MIN_SPREAD * (self.high - self.low))
        return self._lines[position]

    def check(self, obs: np.ndarray) -> float | None:
        """The control that brakes a position heading into a wall, or ``None`` (leave the control be).

        The wall is the one the position moves towards (the sign of its velocity), wherever it is:
        a cart crossing the middle at speed heads for the far end.
        """
        out: float | None = None
        for w in self.walls:
            x, v = float(obs[w.i]), float(obs[w.j])
            line = self.line(w.position)
            if line is None:
                continue
            a, b = line
            heading = 1 if v > 0 else -1 if v < 0 else 0
            if w.position in self.braking:
                brake, was = self.braking[w.position]
                if heading == was:  # still heading in: keep braking until the velocity turns
                    out = brake if out is None else out
                    continue
                del self.braking[w.position]
            if heading == 0:
                continue
            brake = self.low if b * heading > 0 else self.high  # the limit whose v' opposes v
            decel = -heading * (a + b * brake)
            room = (w.high - x if heading > 0 else x - w.low) - w.margin
            travel = abs(v) * self.dt_s
            stop = STOP_SAFETY * v * v / (2.0 * decel) if decel > 0 else math.inf
            if room <= stop + travel:
                self.braking[w.position] = (brake, heading)
                out = brake if out is None else out
        if out is not None:
            self.overrides += 1
        return out

    def fresh(self) -> Guard:
        """This guard at the start of an episode (its lines kept, steps added one at a time dropped,
        nothing braking)."""
        return replace(self, responses=dict(self.responses), braking={}, overrides=0)
