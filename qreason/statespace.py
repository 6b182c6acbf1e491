"""The qualitative state space: the product of the variables' quantity spaces, and its states.

Each observed variable has a :class:`~qreason.quantity.QuantitySpace` (its landmarks and the
qualitative values they make). A :class:`QualitativeState` holds one value per variable and reads
as in the paper: ``-180..-90/zero``, ``0/zero``, ``90..180/pos`` (brackets optional on input).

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

import itertools
import logging
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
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
from qreason.quantity import SAME, QuantitySpace, QValue, dedupe

__all__ = ["QualitativeState", "StateSpace", "as_trace", "planned_variables"]

log = logging.getLogger(__name__)


@dataclass(frozen=True, order=True)
class QualitativeState:
    """One qualitative value per variable, in the state space's variable order.

    :param values: the values.
    """

    values: tuple[QValue, ...]

    @cached_property
    def name(self) -> str:
        """The text form, e.g. ``-180..-90/zero`` (computed once: it is compared at every control step)."""
        return "/".join(v.label for v in self.values)

    def __str__(self) -> str:
        return self.name


@dataclass(frozen=True)
class StateSpace:
    """The product of the variables' quantity spaces, with the domain's chains and controls.

    :param spaces: one quantity space per observed variable, in column order.
    :param derivatives: ``(x, y)`` pairs meaning ``x' = y`` (``y`` may be unobserved).
    :param controls: the control variable names.
    :param planned: the variables plans are made over (``None``: every one; see :func:`planned_variables`).
    """

    spaces: tuple[QuantitySpace, ...]
    derivatives: tuple[tuple[str, str], ...] = ()
    controls: tuple[str, ...] = ()
    planned: tuple[str, ...] | None = None
    __transient__ = ("_located", "_parsed")  # the states met and read: not part of a saved state

    # -- construction --------------------------------------------------------------------------
    @classmethod
    def from_domain(
        cls, domain: Domain, model: QualitativeModel | None = None, circular: Iterable[str] = (),
        planned: Iterable[str] | None = None,
    ) -> StateSpace:
        """Landmarks from the model's boundaries, the initial and goal values and the range ends.

        :param domain: the variables, chains, controls, initial and goal values.
        :param model: the induced model whose region boundaries become landmarks.
        :param circular: variables already known to be circular.
        :param planned: the variables plans are made over (default: every one;
            :func:`planned_variables`). Any other has one qualitative value, ``min..max`` (no
            landmark, not circular), so that plans neither name nor wait for it; the ends of a
            bounded range are kept off by the executor's guard (:mod:`qreason.guard`).
        """
        velocities = set(domain.velocities())
        planned = set(domain.names if planned is None else planned)
        circular = set(circular) & planned
        spaces = []
        for var in domain.variables:
            marks = set(model.boundaries(var.name)) if model is not None else set()
            marks.update(v[var.name] for v in (domain.initial, domain.goal) if var.name in v)
            marks.update(b for b in domain.reach.get(var.name, ()) if math.isfinite(b))  # a reach goal's thresholds
            if var.name not in planned:
                spaces.append(QuantitySpace(var.name, var.unit, (), velocity=var.name in velocities, band=var.band))
                continue
            if var.name in velocities:
                marks.add(0.0)
                low, high = -math.inf, math.inf
            else:
                low = -math.inf if var.low is None else var.low
                high = math.inf if var.high is None else var.high
                marks.update(b for b in (low, high) if math.isfinite(b))
            spaces.append(QuantitySpace(var.name, var.unit, tuple(dedupe(marks)), low, high,
                                        velocity=var.name in velocities, band=var.band))
        kept = tuple(n for n in domain.names if n in planned)
        space = cls(tuple(spaces), tuple(domain.derivatives), tuple(c.name for c in domain.controls),
                    None if kept == domain.names else kept)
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
                marks = [m for m in qs.landmarks if m < qs.high - SAME] + [qs.high]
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
        trace = as_trace(trace, len(self.spaces))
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
        at = tuple([qs.locate_at(x) for qs, x in zip(self.spaces, values, strict=True)])
        located = self.__dict__.setdefault("_located", {})  # one object per state met: its name made once
        state = located.get(at)
        if state is None:
            state = located[at] = QualitativeState(tuple(qs.values()[i] for qs, i in zip(self.spaces, at, strict=True)))
        return state

    def parse_state(self, text: str) -> QualitativeState:
        """The state named ``text`` (``-180..-90/zero`` or ``[-180..-90/zero]``).

        :param text: the name.
        :raises InputError: wrong number of parts or an unknown value.
        """
        parsed = self.__dict__.setdefault("_parsed", {})  # names read before (plans name few states, often)
        state = parsed.get(text)
        if state is None:
            parts = text.strip().strip("[]").split("/")
            if len(parts) != len(self.spaces):
                raise InputError(f"state {text!r} needs {len(self.spaces)} parts ({'/'.join(self.names)})")
            state = parsed[text] = QualitativeState(tuple(qs.parse(p) for qs, p in zip(self.spaces, parts,
                                                                                        strict=True)))
        return state

    def moved_on(self, src: str, dst: str) -> bool:
        """Whether some position has a different value in ``dst`` than in ``src`` (not stopped short)."""
        a, b = self.parse_state(src), self.parse_state(dst)
        return any(x != y for name, x, y in zip(self.names, a.values, b.values, strict=True)
                   if self.derivative_of(name) in self.names)  # positions whose velocity is observed

    def adjacent(self, a: QualitativeState, b: QualitativeState) -> bool:
        """Whether every variable keeps its value or moves to a neighbouring one from ``a`` to ``b``."""
        return all(x == y or y in qs.neighbours(x) for qs, x, y in zip(self.spaces, a.values, b.values, strict=True))

    def period_of(self, name: str) -> float:
        """The period of a circular variable (distances go the short way round), else 0."""
        qs = self.space(name)
        return float(qs.period) if qs.circular and qs.period else 0.0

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


def planned_variables(domain: Domain, model: QualitativeModel | None) -> tuple[str, ...]:
    """The variables plans are made over: every chain (position and velocity) the model's regions
    depend on or a reach goal's region names, and every variable in no chain; every variable when
    no region depends on any chain.

    A chain no region is conditioned on behaves the same (qualitatively) wherever it is, e.g. the
    cart of a cart-pole, whose induced ``x_ddot = Q+(F)`` holds everywhere: planning over its values
    would multiply the states without adding a distinction the model makes, and a plan would fail
    whenever it drifts differently. Its goal values are reached and held at the goal (the hold
    covers every goal variable, :mod:`qreason.linearhold`) and the ends of a bounded range are kept
    off by the guard (:mod:`qreason.guard`).

    :param domain: the variables and chains.
    :param model: the induced model (``None``: nothing induced yet, every variable).
    """
    conditioned = {name for region in (model.regions if model is not None else ())
                   for name in region.conditions}
    chains = [(x, y) for x, y in domain.derivatives if x in domain.names and y in domain.names]
    in_chain = {v for pair in chains for v in pair}
    used = {v for pair in chains if set(pair) & conditioned for v in pair}
    if not used:
        return domain.names
    used |= {v for pair in chains if set(pair) & set(domain.reach) for v in pair}  # a region is planned into
    return tuple(n for n in domain.names if n in used or n not in in_chain)


def _within(v: QValue, low: float | None, high: float | None) -> bool:
    """Whether all of value ``v`` satisfies ``low <= x < high`` (wrapping when ``low > high``)."""
    lo = -math.inf if low is None else low
    hi = math.inf if high is None else high

    def plain(a: float, b: float) -> bool:
        return (a <= v.lo and v.hi < b) if v.is_point else (a <= v.lo and v.hi <= b)

    if lo > hi:
        return plain(lo, math.inf) or plain(-math.inf, hi)
    return plain(lo, hi)


def as_trace(trace: np.ndarray, k: int) -> np.ndarray:
    """``trace`` as a finite ``(n, k)`` float array; :class:`InputError` for another shape or NaN."""
    trace = np.asarray(trace, dtype=float)
    if trace.ndim != 2 or trace.shape[1] != k:
        raise InputError(f"a trace must have shape (n, {k}), got {trace.shape}")
    if not np.isfinite(trace).all():
        raise InputError("a trace holds NaN or infinite values")
    return trace
