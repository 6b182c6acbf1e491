"""The qualitative state space: landmarks, qualitative values, states, and abstraction of traces.

Each observed variable gets a :class:`QuantitySpace`: its landmarks (the model's region
boundaries, the initial and goal values, the ends of its range; for a velocity ``0`` and the
symbolic ``min`` and ``max``) and the qualitative values they make, the landmarks themselves
(points) and the open intervals between them. A :class:`QualitativeState` holds one value per
variable and reads as in the paper: ``-180..-90/zero``, ``0/zero``, ``90..180/pos`` (brackets
optional on input). Numbers are shown in degrees for a variable whose unit is ``rad`` (or
``rad/...``) and in the variable's own unit otherwise; a velocity's ``0`` is ``zero`` and its
intervals ``min..0`` and ``0..max`` are ``neg`` and ``pos``.

A variable is circular only once a trace has been seen to wrap across its range
(:meth:`StateSpace.discover_circular`); its upper end is then the same landmark as its lower
end. Landmarks can be added at any time (:meth:`StateSpace.with_landmark`); nothing here
assumes a fixed list.

:func:`qreason.abstraction.abstract_trace` turns a numeric trace into the observed qualitative
transitions, with sub-step interpolation so that no landmark is skipped.

>>> from qreason.domain import Domain, Variable
>>> d = Domain((Variable("x", "m", -1.0, 1.0, band=0.01), Variable("x_dot", "m/s", band=0.1)),
...            (("x", "x_dot"),), initial={"x": 0.0}, goal={"x": 0.5})
>>> space = StateSpace.from_domain(d)
>>> [v.label for v in space.space("x").values()]
['-1', '-1..0', '0', '0..0.5', '0.5', '0.5..1', '1']
>>> str(space.locate([0.25, -0.3]))
'0..0.5/neg'
"""

from __future__ import annotations

import bisect
import itertools
import logging
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from qreason.domain import Domain
from qreason.errors import InputError
from qreason.facts import (
    CircularF,
    Const,
    ControlF,
    DerivF,
    Fact,
    InsideF,
    PointF,
    QValueF,
    SignF,
    StateF,
    StateValueF,
    VariableF,
    emit,
)
from qreason.model import QualitativeModel

__all__ = ["QValue", "QuantitySpace", "QualitativeState", "StateSpace", "display_scale"]

log = logging.getLogger(__name__)
_SAME = 1e-9  # landmarks closer than this (internal units) are one landmark


def display_scale(unit: str) -> float:
    """The factor from internal values to shown numbers: degrees for ``rad`` and ``rad/...``.

    :param unit: the variable's unit.
    """
    return 180.0 / math.pi if unit == "rad" or unit.startswith("rad/") else 1.0


def _fmt(x: float, decimals: int = 2) -> str:
    if math.isinf(x):
        return "max" if x > 0 else "min"
    text = f"{x:.{decimals}f}".rstrip("0").rstrip(".")
    return "0" if text == "-0" else text


@dataclass(frozen=True, order=True)
class QValue:
    """A qualitative value: a landmark (``lo == hi``) or the open interval ``(lo, hi)``.

    Equality and order use the numbers only; ``label`` is the text form.

    :param lo: the lower end in internal units (``-inf`` for the symbolic ``min``).
    :param hi: the upper end (``inf`` for ``max``).
    :param label: the name shown and parsed (``-180..-90``, ``zero``, ``pos``).
    """

    lo: float
    hi: float
    label: str = field(default="", compare=False)

    @property
    def is_point(self) -> bool:
        """Whether the value is a landmark."""
        return self.lo == self.hi

    @property
    def sign(self) -> str | None:
        """``neg``, ``zero`` or ``pos`` when every number in the value has that sign, else ``None``."""
        if self.is_point and self.lo == 0.0:
            return "zero"
        if self.hi <= 0.0:
            return "neg"
        if self.lo >= 0.0:
            return "pos"
        return None


@dataclass(frozen=True)
class QuantitySpace:
    """The ordered qualitative values of one variable.

    :param variable: the variable's name.
    :param unit: its unit (only used to show numbers).
    :param landmarks: the finite landmarks, sorted, in internal units; a finite range end is one.
    :param low: the lower end of the range (``-inf``: the symbolic ``min``, not a value).
    :param high: the upper end (``inf``: ``max``).
    :param circular: whether ``high`` is the same point as ``low`` (the last value wraps to the first).
    :param velocity: name ``0`` ``zero`` and the intervals ``min..0``, ``0..max`` ``neg``, ``pos``.
    :param band: a number within ``band`` of a landmark is at the landmark.
    """

    variable: str
    unit: str
    landmarks: tuple[float, ...]
    low: float = -math.inf
    high: float = math.inf
    circular: bool = False
    velocity: bool = False
    band: float = 0.0

    def __post_init__(self) -> None:
        marks = sorted(set(self.landmarks))
        if any(b - a < _SAME for a, b in itertools.pairwise(marks)):
            raise InputError(f"{self.variable}: landmarks closer than {_SAME}: {marks}")
        object.__setattr__(self, "landmarks", tuple(marks))
        if self.circular and not (
            self.landmarks and self.landmarks[0] == self.low and self.landmarks[-1] == self.high
        ):
            raise InputError(
                f"{self.variable}: a circular variable needs both finite range ends as landmarks"
            )

    @property
    def period(self) -> float | None:
        """``high - low`` for a circular variable, else ``None``."""
        return self.high - self.low if self.circular else None

    @cached_property
    def _decimals(self) -> int:
        k = display_scale(self.unit)
        for decimals in range(2, 9):
            shown = {_fmt(m * k, decimals) for m in self.landmarks}
            if len(shown) == len(self.landmarks):
                return decimals
        raise InputError(f"{self.variable}: landmarks too close to tell apart: {self.landmarks}")

    def label(self, lo: float, hi: float) -> str:
        """The text form of the value ``(lo, hi)`` (``lo == hi`` for a landmark).

        Numbers get 2 decimals, more only where two landmarks would otherwise read the same.

        :param lo: lower end, internal units.
        :param hi: upper end.
        """
        if self.velocity:
            if lo == hi == 0.0:
                return "zero"
            if (lo, hi) == (-math.inf, 0.0):
                return "neg"
            if (lo, hi) == (0.0, math.inf):
                return "pos"
        k, n = display_scale(self.unit), self._decimals
        return _fmt(lo * k, n) if lo == hi else f"{_fmt(lo * k, n)}..{_fmt(hi * k, n)}"

    @cached_property
    def _values(self) -> tuple[QValue, ...]:
        ends = list(self.landmarks)
        if self.low == -math.inf:
            ends.insert(0, -math.inf)
        if self.high == math.inf:
            ends.append(math.inf)
        out: list[QValue] = []
        for i, a in enumerate(ends):
            if math.isfinite(a) and not (self.circular and i == len(ends) - 1):
                out.append(QValue(a, a, self.label(a, a)))
            if i + 1 < len(ends):
                out.append(QValue(a, ends[i + 1], self.label(a, ends[i + 1])))
        return tuple(out)

    def values(self) -> list[QValue]:
        """Every value, from the lowest up (for a circular variable, starting at ``low``)."""
        return list(self._values)

    def neighbours(self, value: QValue) -> list[QValue]:
        """The values next to ``value`` (below and above; across the wrap when circular).

        :param value: one of :meth:`values`.
        """
        vals = self.values()
        i = vals.index(value)
        out = [vals[j] for j in (i - 1, i + 1) if 0 <= j < len(vals)]
        if self.circular and len(vals) > 2 and i in (0, len(vals) - 1):
            out.append(vals[-1] if i == 0 else vals[0])
        return out

    def parse(self, text: str) -> QValue:
        """The value named ``text`` (``-90``, ``-180..-90``, ``zero``, ``0``, ``neg``, ``min..0``).

        :param text: the name; numbers may be written with more digits (``-90.00``).
        :raises InputError: no such value.
        """
        key = self._normalise(text)
        for v in self.values():
            if key in (v.label, self._normalise(v.label)):
                return v
        if self.circular and key == _fmt(self.high * display_scale(self.unit), self._decimals):
            return self.values()[0]
        known = ", ".join(v.label for v in self.values())
        raise InputError(f"{self.variable} has no qualitative value {text!r}; known: {known}")

    def _normalise(self, text: str) -> str:
        aliases = {"zero": "0", "neg": "min..0", "pos": "0..max"} if self.velocity else {}
        text = aliases.get(text.strip(), text.strip())
        parts = []
        for part in text.split(".."):
            part = part.strip()
            try:
                parts.append(_fmt(float(part), self._decimals))
            except ValueError:
                parts.append(part)
        return "..".join(parts)

    def locate(self, x: float) -> QValue:
        """The value a number falls in: a landmark within ``band``, else the interval around it.

        :param x: the number, internal units (wrapped into the range when circular, clipped to a
            finite range otherwise).
        """
        x = float(x)  # the scalar path of locate_index, without numpy's per-call overhead
        if self.circular:
            x = self.low + (x - self.low) % (self.high - self.low)
        else:
            x = min(max(x, self.low), self.high)
        marks, band = self.landmarks, self.band
        n, offset = len(marks), 1 if self.low == -math.inf else 0
        i = bisect.bisect_left(marks, x)
        out = 2 * i + offset - 1
        if n:
            below, above = min(max(i - 1, 0), n - 1), min(i, n - 1)
            d_below, d_above = abs(x - marks[below]), abs(x - marks[above])
            at_below = i > 0 and d_below <= band
            at_above = i < n and d_above <= band
            at_below = at_below and (not at_above or d_below <= d_above)  # the nearer; a tie goes lower
            at_above = at_above and not at_below
            if at_above:
                out = 0 if self.circular and above == n - 1 else 2 * above + offset
            elif at_below:
                out = 2 * below + offset
        return self._values[out]

    def locate_index(self, x: np.ndarray) -> np.ndarray:
        """:meth:`locate` for many numbers at once, as indices into :meth:`values`.

        :param x: numbers, internal units, any shape.
        """
        x = np.asarray(x, dtype=float)
        x = (
            self.low + np.mod(x - self.low, self.high - self.low)
            if self.circular
            else np.clip(x, self.low, self.high)
        )
        marks = np.asarray(self.landmarks)
        n, offset = len(marks), 1 if self.low == -math.inf else 0
        i = np.searchsorted(marks, x, side="left")
        out = 2 * i + offset - 1
        if n:
            below, above = np.clip(i - 1, 0, n - 1), np.clip(i, 0, n - 1)
            d_below, d_above = np.abs(x - marks[below]), np.abs(x - marks[above])
            at_below = (i > 0) & (d_below <= self.band)
            at_above = (i < n) & (d_above <= self.band)
            at_below &= ~at_above | (d_below <= d_above)  # the nearer landmark; a tie goes to the lower
            at_above &= ~at_below
            out = np.where(at_above, 2 * above + offset, out)
            out = np.where(at_below, 2 * below + offset, out)
            if self.circular:  # the top end is the bottom landmark
                out = np.where(at_above & (above == n - 1), 0, out)
        return out

    def with_landmark(self, x: float) -> QuantitySpace:
        """This space with one more landmark (an interval splits in three values).

        :param x: the new landmark, internal units, inside the range.
        """
        if not self.low <= x <= self.high:
            raise InputError(f"{self.variable}: landmark {x} lies outside [{self.low}, {self.high}]")
        if any(abs(x - m) < _SAME for m in self.landmarks):
            return self
        return replace(self, landmarks=(*self.landmarks, x))


@dataclass(frozen=True, order=True)
class QualitativeState:
    """One qualitative value per variable, in the state space's variable order.

    :param values: the values.
    """

    values: tuple[QValue, ...]

    @property
    def name(self) -> str:
        """The text form, e.g. ``-180..-90/zero``."""
        return "/".join(v.label for v in self.values)

    def __str__(self) -> str:
        return self.name


@dataclass(frozen=True)
class StateSpace:
    """The product of the variables' quantity spaces, with the domain's chains and controls.

    :param spaces: one quantity space per observed variable, in column order.
    :param derivatives: ``(x, y)`` pairs meaning ``x' = y`` (``y`` may be unobserved).
    :param controls: the control variable names.
    """

    spaces: tuple[QuantitySpace, ...]
    derivatives: tuple[tuple[str, str], ...] = ()
    controls: tuple[str, ...] = ()

    # -- construction --------------------------------------------------------------------------
    @classmethod
    def from_domain(
        cls, domain: Domain, model: QualitativeModel | None = None, circular: Iterable[str] = ()
    ) -> StateSpace:
        """Landmarks from the model's boundaries, the initial and goal values and the range ends.

        :param domain: the variables, chains, controls, initial and goal values.
        :param model: the induced model whose region boundaries become landmarks.
        :param circular: variables already known to be circular.
        """
        velocities = set(domain.velocities())
        circular = set(circular)
        spaces = []
        for var in domain.variables:
            marks = set(model.boundaries(var.name)) if model is not None else set()
            marks.update(v[var.name] for v in (domain.initial, domain.goal) if var.name in v)
            if var.name in velocities:
                marks.add(0.0)
                low, high = -math.inf, math.inf
            else:
                low = -math.inf if var.low is None else var.low
                high = math.inf if var.high is None else var.high
                marks.update(b for b in (low, high) if math.isfinite(b))
            spaces.append(QuantitySpace(var.name, var.unit, tuple(_dedupe(marks)), low, high,
                                        velocity=var.name in velocities, band=var.band))
        space = cls(tuple(spaces), tuple(domain.derivatives), tuple(c.name for c in domain.controls))
        return space.with_circular(circular) if circular else space

    def with_circular(self, names: Iterable[str]) -> StateSpace:
        """This space with the named variables circular (their range ends one landmark).

        :param names: variables with a finite range.
        """
        names = set(names)
        spaces = []
        for qs in self.spaces:
            if qs.variable in names and not qs.circular:
                if not (math.isfinite(qs.low) and math.isfinite(qs.high)):
                    raise InputError(f"{qs.variable} has no finite range, so it cannot be circular")
                marks = [m for m in qs.landmarks if m < qs.high - _SAME] + [qs.high]
                qs = replace(qs, landmarks=tuple(marks), circular=True)
            spaces.append(qs)
        return replace(self, spaces=tuple(spaces))

    def with_landmark(self, variable: str, x: float) -> StateSpace:
        """This space with a landmark added to ``variable``.

        :param variable: the variable's name.
        :param x: the landmark, internal units.
        """
        return replace(
            self, spaces=tuple(qs.with_landmark(x) if qs.variable == variable else qs for qs in self.spaces)
        )

    def discover_circular(self, trace: np.ndarray) -> StateSpace:
        """Mark circular every finite-range variable the trace is seen to wrap across.

        A wrap is one time step that jumps more than half the range while the jump, taken the
        short way round, is under a quarter of the range and (when the variable's derivative is
        observed) goes the way that derivative points.

        :param trace: ``(n, k)`` numeric states, one column per variable.
        """
        trace = _as_trace(trace, len(self.spaces))
        found = []
        for j, qs in enumerate(self.spaces):
            if qs.circular or not (math.isfinite(qs.low) and math.isfinite(qs.high)):
                continue
            span = qs.high - qs.low
            step = np.diff(trace[:, j])
            short = step - np.sign(step) * span
            ok = (np.abs(step) > span / 2) & (np.abs(short) < span / 4)
            k = self._index(self.derivative_of(qs.variable))
            if k is not None:
                v = trace[:-1, k] + trace[1:, k]
                ok &= np.sign(v) == np.sign(short)
            if ok.any():
                log.info("%s wraps across its range at sample %d: circular", qs.variable, int(np.argmax(ok)))
                found.append(qs.variable)
        return self.with_circular(found) if found else self

    # -- queries -------------------------------------------------------------------------------
    @property
    def names(self) -> tuple[str, ...]:
        """The variable names, in column order."""
        return tuple(qs.variable for qs in self.spaces)

    def space(self, variable: str) -> QuantitySpace:
        """The quantity space of ``variable``.

        :param variable: the variable's name.
        """
        for qs in self.spaces:
            if qs.variable == variable:
                return qs
        raise InputError(f"unknown variable {variable!r}; known: {', '.join(self.names)}")

    def derivative_of(self, variable: str | None) -> str | None:
        """The name of ``variable``'s derivative, if a chain gives one.

        :param variable: the variable's name.
        """
        return next((y for x, y in self.derivatives if x == variable), None)

    def _index(self, variable: str | None) -> int | None:
        return self.names.index(variable) if variable in self.names else None

    def states(self) -> list[QualitativeState]:
        """Every state, sorted."""
        return [QualitativeState(vals) for vals in itertools.product(*(qs.values() for qs in self.spaces))]

    def locate(self, values: Sequence[float] | np.ndarray | Mapping[str, float]) -> QualitativeState:
        """The qualitative state of a numeric state.

        :param values: one number per variable, in column order, or a name -> number mapping.
        """
        if isinstance(values, Mapping):
            values = [values[n] for n in self.names]
        if len(values) != len(self.spaces):
            raise InputError(f"a numeric state needs {len(self.spaces)} values ({', '.join(self.names)})")
        return QualitativeState(tuple(qs.locate(float(x)) for qs, x in zip(self.spaces, values, strict=True)))

    def parse_state(self, text: str) -> QualitativeState:
        """The state named ``text`` (``-180..-90/zero`` or ``[-180..-90/zero]``).

        :param text: the name.
        :raises InputError: wrong number of parts or an unknown value.
        """
        parts = text.strip().strip("[]").split("/")
        if len(parts) != len(self.spaces):
            raise InputError(f"state {text!r} needs {len(self.spaces)} parts ({'/'.join(self.names)})")
        return QualitativeState(tuple(qs.parse(p) for qs, p in zip(self.spaces, parts, strict=True)))

    # -- ASP -----------------------------------------------------------------------------------
    def facts(self, model: QualitativeModel | None = None) -> list[Fact]:
        """The space as typed facts (see ``asp/space.lp`` and ``asp/physics.lp``).

        :param model: if given, also ``inside(R,V,X)``: which values satisfy region ``R``'s condition.
        """
        out: list[Fact] = [DerivF(x, y) for x, y in self.derivatives]
        out.extend(ControlF(c) for c in self.controls)
        for i, qs in enumerate(self.spaces):
            out.append(VariableF(qs.variable, i))
            if qs.circular:
                out.append(CircularF(qs.variable))
            for k, v in enumerate(qs.values()):
                out.append(QValueF(qs.variable, k, v.label))
                if v.is_point:
                    out.append(PointF(qs.variable, v.label))
                if v.sign is not None and not (qs.circular and v.is_point and v.lo == qs.low):
                    out.append(SignF(qs.variable, v.label, Const(v.sign)))
        for state in self.states():
            out.append(StateF(state.name))
            pairs = zip(self.spaces, state.values, strict=True)
            out.extend(StateValueF(state.name, qs.variable, v.label) for qs, v in pairs)
        if model is not None:
            out.extend(self._inside(model))
        return out

    def _inside(self, model: QualitativeModel) -> list[InsideF]:
        out = []
        for r, region in enumerate(model.regions, start=1):
            for name, (low, high) in region.conditions.items():
                if name not in self.names:
                    log.warning("region %d is conditioned on %s, which is not a state variable", r, name)
                    continue
                qs = self.space(name)
                for v in qs.values():
                    # a circular variable's lowest point is also its highest: test both readings
                    same = (
                        [v, QValue(qs.high, qs.high)]
                        if qs.circular and v.is_point and v.lo == qs.low
                        else [v]
                    )
                    if any(_within(u, low, high) for u in same):
                        out.append(InsideF(r, name, v.label))
        return out

    def to_facts(self, model: QualitativeModel | None = None) -> str:
        """:meth:`facts` as sorted ASP text.

        :param model: see :meth:`facts`.
        """
        return emit(self.facts(model))


def _within(v: QValue, low: float | None, high: float | None) -> bool:
    """Whether all of value ``v`` satisfies ``low <= x < high`` (wrapping when ``low > high``)."""
    lo = -math.inf if low is None else low
    hi = math.inf if high is None else high

    def plain(a: float, b: float) -> bool:
        return (a <= v.lo and v.hi < b) if v.is_point else (a <= v.lo and v.hi <= b)

    if lo > hi:
        return plain(lo, math.inf) or plain(-math.inf, hi)
    return plain(lo, hi)


def _dedupe(marks: Iterable[float]) -> list[float]:
    out: list[float] = []
    for m in sorted(marks):
        if not out or m - out[-1] >= _SAME:
            out.append(m)
    return out


def _as_trace(trace: np.ndarray, k: int) -> np.ndarray:
    trace = np.asarray(trace, dtype=float)
    if trace.ndim != 2 or trace.shape[1] != k:
        raise InputError(f"a trace must have shape (n, {k}), got {trace.shape}")
    if not np.isfinite(trace).all():
        raise InputError("a trace holds NaN or infinite values")
    return trace
