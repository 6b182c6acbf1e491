"""Typed ASP facts: small frozen dataclasses to and from :class:`clingo.Symbol`, emitted sorted.

Every class here is one predicate. Its fields map to the arguments in order: a ``str`` field
is a quoted ASP string (names like ``"F"`` or ``"-180..-90/zero"`` would otherwise be variables
or not terms at all), a :class:`Const` field an ASP constant (``inc``, ``neg``), an ``int``
field a number. The predicates themselves are documented in the headers of the ``asp/*.lp``
files that read or derive them.

>>> str(Observed("-180/zero", "-180/pos", "F:dec", 3))
'observed("-180/zero","-180/pos","F:dec",3).'
>>> Label.from_symbol(Label("a", "b", "F", Const("inc")).to_symbol()).direction
'inc'
"""

from __future__ import annotations

import dataclasses
import os
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, TypeVar, get_type_hints

import clingo

from qreason.errors import InputError

__all__ = [
    "Const",
    "Fact",
    "VariableF",
    "QValueF",
    "PointF",
    "CircularF",
    "SignF",
    "DerivF",
    "ControlF",
    "StateF",
    "StateValueF",
    "InsideF",
    "Observed",
    "Failed",
    "Bar",
    "Init",
    "Goal",
    "Move",
    "Edge",
    "Assumed",
    "Label",
    "Rejected",
    "Refuted",
    "emit",
    "load_symbols",
    "select",
]

F = TypeVar("F", bound="Fact")


class Const(str):
    """An ASP constant (a lower-case identifier such as ``inc``), written without quotes."""

    __slots__ = ()


def _to_term(value: Any, kind: type) -> clingo.Symbol:
    if kind is int:
        return clingo.Number(int(value))
    if kind is Const:
        return clingo.Function(str(value))
    return clingo.String(str(value))


def _from_term(sym: clingo.Symbol, kind: type, where: str) -> Any:
    # go straight for the accessor the field needs (clingo raises RuntimeError on a wrong one)
    try:
        if kind is int:
            return sym.number
        if kind is str:
            try:
                return sym.string
            except RuntimeError:
                if sym.arguments:  # a constant (no arguments) is accepted where a name is expected
                    raise
                return sym.name
        if not sym.arguments:
            return Const(sym.name)
    except RuntimeError:
        pass
    raise InputError(f"{where}: argument {sym} is not a {kind.__name__}")


_FLAT = re.compile(r'"([^"\\]*)"|(-?\d+)|([a-z_][A-Za-z0-9_]*)')


def _parse_flat(text: str, predicate: str, fields: tuple[tuple[str, type], ...]) -> list[Any] | None:
    """Read ``p("a",1,c)`` from its text form (one clingo call instead of several per argument).

    ``None`` when the text is anything but a flat term of plain strings, numbers and constants
    (escapes, nested terms): the caller then takes the slow, general way.
    """
    if not (text.startswith(predicate + "(") and text.endswith(")")):
        return None
    body, out, pos = text[len(predicate) + 1 : -1], [], 0
    for _, kind in fields:
        match = _FLAT.match(body, pos)
        if match is None:
            return None
        string, number, const = match.groups()
        if kind is str and string is not None:
            out.append(string)
        elif kind is int and number is not None:
            out.append(int(number))
        elif kind is Const and const is not None:
            out.append(Const(const))
        else:
            return None
        pos = match.end() + 1
        if pos <= len(body) and body[pos - 1] != ",":
            return None
    return out if pos == len(body) + 1 else None


_FIELDS: dict[type, tuple[tuple[str, type], ...]] = {}  # a cache: a fact class's fields never change


def _fields(cls: type) -> tuple[tuple[str, type], ...]:
    found = _FIELDS.get(cls)
    if found is None:
        hints = get_type_hints(cls, globals())
        found = _FIELDS[cls] = tuple((f.name, hints[f.name]) for f in dataclasses.fields(cls))
    return found


@dataclass(frozen=True, order=True)
class Fact:
    """Base of the typed facts; subclasses set ``predicate`` and declare their arguments."""

    predicate: ClassVar[str] = ""

    def to_symbol(self) -> clingo.Symbol:
        """The fact as a clingo symbol."""
        return clingo.Function(
            self.predicate, [_to_term(getattr(self, n), k) for n, k in _fields(type(self))]
        )

    @classmethod
    def from_symbol(cls: type[F], sym: clingo.Symbol) -> F:
        """Read a fact of this predicate back; :class:`InputError` if name, arity or a type differ.

        :param sym: the symbol, e.g. from a model or a parsed fact file.
        """
        fields = _fields(cls)
        fast = _parse_flat(str(sym), cls.predicate, fields)
        if fast is not None:
            return cls(*fast)
        try:
            name, args = sym.name, sym.arguments
        except RuntimeError:
            name, args = "", []
        if name != cls.predicate or len(args) != len(fields):
            raise InputError(f"{sym} is not a {cls.predicate}/{len(fields)} fact")
        return cls(*(_from_term(a, k, cls.predicate) for a, (_, k) in zip(args, fields, strict=True)))

    def __str__(self) -> str:
        return f"{self.to_symbol()}."


@dataclass(frozen=True, order=True)
class VariableF(Fact):
    """``variable(V,I)``: ``V`` is the ``I``-th component of a state name."""

    predicate: ClassVar[str] = "variable"
    name: str
    index: int


@dataclass(frozen=True, order=True)
class QValueF(Fact):
    """``qvalue(V,I,X)``: ``X`` is the ``I``-th qualitative value of ``V``, counting up from 0."""

    predicate: ClassVar[str] = "qvalue"
    variable: str
    index: int
    value: str


@dataclass(frozen=True, order=True)
class PointF(Fact):
    """``point(V,X)``: value ``X`` of ``V`` is a landmark."""

    predicate: ClassVar[str] = "point"
    variable: str
    value: str


@dataclass(frozen=True, order=True)
class CircularF(Fact):
    """``circular(V)``: ``V``'s last value wraps around to its first."""

    predicate: ClassVar[str] = "circular"
    variable: str


@dataclass(frozen=True, order=True)
class SignF(Fact):
    """``sign(V,X,Sg)``: every number in value ``X`` of ``V`` has sign ``Sg`` (neg, zero, pos)."""

    predicate: ClassVar[str] = "sign"
    variable: str
    value: str
    sign: Const


@dataclass(frozen=True, order=True)
class DerivF(Fact):
    """``deriv(V,W)``: ``W`` is the time derivative of ``V``."""

    predicate: ClassVar[str] = "deriv"
    variable: str
    derivative: str


@dataclass(frozen=True, order=True)
class ControlF(Fact):
    """``control(C)``: ``C`` is a control variable."""

    predicate: ClassVar[str] = "control"
    name: str


@dataclass(frozen=True, order=True)
class StateF(Fact):
    """``state(S)``: ``S`` is a qualitative state."""

    predicate: ClassVar[str] = "state"
    state: str


@dataclass(frozen=True, order=True)
class StateValueF(Fact):
    """``state_value(S,V,X)``: state ``S`` has value ``X`` for ``V``."""

    predicate: ClassVar[str] = "state_value"
    state: str
    variable: str
    value: str


@dataclass(frozen=True, order=True)
class InsideF(Fact):
    """``inside(R,V,X)``: value ``X`` of ``V`` satisfies region ``R``'s condition on ``V``."""

    predicate: ClassVar[str] = "inside"
    region: int
    variable: str
    value: str


@dataclass(frozen=True, order=True)
class Observed(Fact):
    """``observed(S,T,A,N)``: ``S -> T`` was seen ``N`` times with qualitative action ``A`` in force."""

    predicate: ClassVar[str] = "observed"
    src: str
    dst: str
    action: str
    count: int


@dataclass(frozen=True, order=True)
class Failed(Fact):
    """``failed(S,T,N)``: ``S -> T`` was tried in a plan and failed ``N`` times."""

    predicate: ClassVar[str] = "failed"
    src: str
    dst: str
    count: int


@dataclass(frozen=True, order=True)
class Bar(Fact):
    """``bar(S,T)``: ``S -> T`` is barred for the current query (soft negative evidence)."""

    predicate: ClassVar[str] = "bar"
    src: str
    dst: str


@dataclass(frozen=True, order=True)
class Init(Fact):
    """``init(S)``: the plan starts in ``S``."""

    predicate: ClassVar[str] = "init"
    state: str


@dataclass(frozen=True, order=True)
class Goal(Fact):
    """``goal(S)``: the plan ends in ``S``."""

    predicate: ClassVar[str] = "goal"
    state: str


@dataclass(frozen=True, order=True)
class Move(Fact):
    """``move(S,T,K)``: step ``K`` of a plan goes from ``S`` to ``T``."""

    predicate: ClassVar[str] = "move"
    src: str
    dst: str
    step: int


@dataclass(frozen=True, order=True)
class Edge(Fact):
    """``edge(S,T)``: plans may use ``S -> T``."""

    predicate: ClassVar[str] = "edge"
    src: str
    dst: str


@dataclass(frozen=True, order=True)
class Assumed(Fact):
    """``assumed(S,T)``: the edge ``S -> T`` rests on a hypothesis, not on an observation."""

    predicate: ClassVar[str] = "assumed"
    src: str
    dst: str


@dataclass(frozen=True, order=True)
class Label(Fact):
    """``label(S,T,C,D)``: control ``C`` must move in direction ``D`` to produce ``S -> T``."""

    predicate: ClassVar[str] = "label"
    src: str
    dst: str
    control: str
    direction: Const


@dataclass(frozen=True, order=True)
class Rejected(Fact):
    """``rejected(S,T)``: ``S -> T`` was seen but breaks continuity or a derivative constraint."""

    predicate: ClassVar[str] = "rejected"
    src: str
    dst: str


@dataclass(frozen=True, order=True)
class Refuted(Fact):
    """``refuted(S,T)``: a hypothesis ``S -> T`` that was tried and failed; no longer assumed."""

    predicate: ClassVar[str] = "refuted"
    src: str
    dst: str


def _sort_key(fact: Fact) -> tuple[Any, ...]:
    return (fact.predicate, tuple(getattr(fact, n) for n, _ in _fields(type(fact))))


def emit(facts: Iterable[Fact]) -> str:
    """The facts as ASP text, one a line, sorted by predicate then arguments, duplicates dropped.

    :param facts: any typed facts.
    """
    unique = sorted(set(facts), key=_sort_key)
    return "".join(f"{f}\n" for f in unique)


def load_symbols(paths: Sequence[str | os.PathLike[str]] = (), text: str = "") -> list[clingo.Symbol]:
    """Every atom of fact files (and extra text), grounded alone; rules in them are evaluated too.

    :param paths: the ``.lp`` files to read.
    :param text: more program text.
    :raises InputError: a file is missing or malformed (the message names file and line).
    """
    messages: list[str] = []
    ctl = clingo.Control(["--warn=none"], logger=lambda _code, msg: messages.append(msg))
    try:
        for path in paths:
            if not os.path.isfile(path):
                raise InputError(f"facts file {path} not found")
            ctl.load(os.fspath(path))
        if text:
            ctl.add("base", [], text)
        ctl.ground([("base", [])])
    except RuntimeError as exc:
        first = messages[0].splitlines()[0] if messages else str(exc)
        raise InputError(f"cannot read facts: {first}") from exc
    return sorted(a.symbol for a in ctl.symbolic_atoms if a.is_fact)


def select(symbols: Iterable[clingo.Symbol], cls: type[F]) -> list[F]:
    """The symbols of ``cls``'s predicate (name and arity), as ``cls`` instances, sorted.

    :param symbols: symbols of any predicates.
    :param cls: the fact class to pick.
    """
    arity = len(_fields(cls))
    return sorted(cls.from_symbol(s) for s in symbols if s.match(cls.predicate, arity))
