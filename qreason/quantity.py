"""A variable's quantity space: its landmarks and the qualitative values they make.

Each observed variable gets a :class:`QuantitySpace`: its landmarks (the model's region
boundaries, the initial and goal values, the ends of its range; for a velocity ``0`` and the
symbolic ``min`` and ``max``) and the qualitative values they make, the landmarks themselves
(points) and the open intervals between them (:class:`QValue`). Numbers are shown in degrees for
a variable whose unit is ``rad`` (or ``rad/...``) and in the variable's own unit otherwise; a
velocity's ``0`` is ``zero`` and its intervals ``min..0`` and ``0..max`` are ``neg`` and ``pos``.
:class:`~qreason.statespace.StateSpace` is their product.

>>> qs = QuantitySpace("x", "m", (-1.0, 0.0, 1.0), -1.0, 1.0, band=0.01)
>>> [v.label for v in qs.values()]
['-1', '-1..0', '0', '0..1', '1']
>>> qs.locate(0.5).label
'0..1'
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from qreason.errors import InputError

__all__ = ["QValue", "QuantitySpace", "display_scale", "display_unit", "show_value", "dedupe", "SAME"]

SAME = 1e-9  # landmarks closer than this (internal units) are one landmark


def display_scale(unit: str) -> float:
    """The factor from internal values to shown numbers: degrees for ``rad`` and ``rad/...``.

    :param unit: the variable's unit.
    """
    return 180.0 / math.pi if unit == "rad" or unit.startswith("rad/") else 1.0


def display_unit(unit: str) -> str:
    """The unit numbers are shown in: ``deg`` for ``rad``, ``deg/s`` for ``rad/s``, else ``unit``."""
    return "deg" + unit[3:] if display_scale(unit) != 1.0 else unit


def show_value(x: float, unit: str, decimals: int = 2) -> str:
    """``x`` (internal units) as every explanation shows a number: display units, ``decimals`` decimals
    with trailing zeros dropped (the state names' rounding), and the unit: ``-165.8 deg``."""
    return f"{_fmt(x * display_scale(unit), decimals)} {display_unit(unit)}".rstrip()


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
        if any(b - a < SAME for a, b in itertools.pairwise(marks)):
            raise InputError(f"{self.variable}: landmarks closer than {SAME}: {marks}")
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
        return self._values[self.locate_at(x)]

    def locate_at(self, x: float) -> int:
        """:meth:`locate` as the index into :meth:`values`."""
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
        return out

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
        if any(abs(x - m) < SAME for m in self.landmarks):
            return self
        return replace(self, landmarks=(*self.landmarks, x))


def dedupe(marks: Iterable[float]) -> list[float]:
    """``marks`` sorted, with any two closer than :data:`SAME` kept as one."""
    out: list[float] = []
    for m in sorted(marks):
        if not out or m - out[-1] >= SAME:
            out.append(m)
    return out
