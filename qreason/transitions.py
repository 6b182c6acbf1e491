"""Observed transitions between qualitative states, with counts and actions, and failed ones.

A :class:`TransitionTable` is the learner's memory of how the world moved: for every pair of
state names ``(S, T)`` how often ``S -> T`` was seen under each qualitative :class:`Action`
(the direction of every control variable in force while it happened), and how often it was
tried in a plan and failed (negative evidence). It is written to ASP as ``observed/4`` and
``failed/3`` facts (read by ``asp/evidence.lp``) and to JSON; tables merge by adding counts.

States are keyed by their names (``"-180..-90/zero"``), the form shared by ASP, JSON and plots.
When a landmark later splits an interval, :meth:`TransitionTable.renamed` maps old names to new.

>>> t = TransitionTable()
>>> t.add("-180/zero", "-180/pos", Action.parse("F:dec"))
>>> t.add_failure("-180..-90/zero", "-90/zero")
>>> print(t.to_facts(), end="")
failed("-180..-90/zero","-90/zero",1).
observed("-180/zero","-180/pos","F:dec",1).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import clingo

from qreason.errors import InputError
from qreason.facts import Failed, Observed, emit, load_symbols, select
from qreason.io import atomic_write_json, atomic_write_text
from qreason.records import Pair

__all__ = ["DIRECTIONS", "Action", "TransitionTable"]

DIRECTIONS = ("inc", "dec", "std")


@dataclass(frozen=True, order=True)
class Action:
    """A qualitative action: a direction (``inc``, ``dec``, ``std``) for each control variable.

    :param dirs: ``(control, direction)`` pairs, sorted by control name.
    """

    dirs: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        for control, direction in self.dirs:
            if direction not in DIRECTIONS:
                raise InputError(
                    f"action on {control}: direction must be one of {DIRECTIONS}, got {direction!r}"
                )
        object.__setattr__(self, "dirs", tuple(sorted(self.dirs)))

    @classmethod
    def of(cls, directions: Mapping[str, str]) -> Action:
        """The action from a control -> direction mapping.

        :param directions: e.g. ``{"F": "inc"}``.
        """
        return cls(tuple(directions.items()))

    @classmethod
    def parse(cls, text: str) -> Action:
        """Read ``"F:dec"`` or ``"F:dec,G:std"`` (``""`` is the empty action of a control-less domain).

        :param text: the action's text form.
        """
        pairs = []
        for part in filter(None, (p.strip() for p in text.split(","))):
            control, sep, direction = part.partition(":")
            if not sep or not control.strip():
                raise InputError(f"malformed action {text!r}; write it like 'F:inc' or 'F:dec,G:std'")
            pairs.append((control.strip(), direction.strip()))
        return cls(tuple(pairs))

    def direction(self, control: str) -> str:
        """The direction of ``control`` (``std`` if the action does not name it).

        :param control: the control variable's name.
        """
        return dict(self.dirs).get(control, "std")

    def __str__(self) -> str:
        return ",".join(f"{c}:{d}" for c, d in self.dirs)





@dataclass
class TransitionTable:
    """Counts of observed and of failed transitions, keyed by ``(from, to)`` state names.

    :param observed: pair -> action -> how often the pair was seen with that action in force.
    :param failed: pair -> how often the pair was tried in a plan and did not happen.
    """

    observed: dict[Pair, dict[Action, int]] = field(default_factory=dict)
    failed: dict[Pair, int] = field(default_factory=dict)

    # -- updates -------------------------------------------------------------------------------
    def add(self, src: str, dst: str, action: Action = Action(), count: int = 1) -> None:
        """Record that ``src -> dst`` was seen ``count`` more times under ``action``.

        :param src: the state left.
        :param dst: the state entered.
        :param action: the qualitative action in force.
        :param count: how many observations to add (>= 1).
        """
        _check(src, dst, count)
        per_action = self.observed.setdefault((src, dst), {})
        per_action[action] = per_action.get(action, 0) + count

    def add_failure(self, src: str, dst: str, count: int = 1) -> None:
        """Record that ``src -> dst`` was tried in a plan and failed ``count`` more times.

        :param src: the state the plan step started from.
        :param dst: the state it should have reached.
        :param count: how many failures to add (>= 1).
        """
        _check(src, dst, count)
        self.failed[(src, dst)] = self.failed.get((src, dst), 0) + count

    def add_steps(self, steps: Iterable[tuple[str, str, Action]]) -> int:
        """Record a sequence of observed steps (e.g. from :func:`qreason.abstraction.abstract_trace`).

        :param steps: ``(src, dst, action)`` triples.
        :returns: how many steps were recorded.
        """
        n = 0
        for src, dst, action in steps:
            self.add(src, dst, action)
            n += 1
        return n

    def update(self, other: TransitionTable) -> None:
        """Add every count of ``other`` to this table (in place).

        :param other: the table to merge in, e.g. one episode's observations.
        """
        for (src, dst), per_action in other.observed.items():
            for action, count in per_action.items():
                self.add(src, dst, action, count)
        for (src, dst), count in other.failed.items():
            self.add_failure(src, dst, count)

    def merged(self, other: TransitionTable) -> TransitionTable:
        """A new table holding the counts of both.

        :param other: the table to merge with.
        """
        out = self.copy()
        out.update(other)
        return out

    def copy(self) -> TransitionTable:
        """An independent copy."""
        return TransitionTable({p: dict(a) for p, a in self.observed.items()}, dict(self.failed))

    def renamed(self, mapping: Callable[[str], Iterable[str]]) -> TransitionTable:
        """The table with every state name replaced by the names ``mapping`` gives (all pairs kept).

        Used when a landmark splits an interval: an old state maps to the new states it covers.
        A pair that maps onto itself (``S -> S``) is dropped.

        :param mapping: old name -> the new names.
        """
        out = TransitionTable()
        for (src, dst), per_action in self.observed.items():
            for new_src in mapping(src):
                for new_dst in mapping(dst):
                    if new_src != new_dst:
                        for action, count in per_action.items():
                            out.add(new_src, new_dst, action, count)
        for (src, dst), count in self.failed.items():
            for new_src in mapping(src):
                for new_dst in mapping(dst):
                    if new_src != new_dst:
                        out.add_failure(new_src, new_dst, count)
        return out

    # -- queries -------------------------------------------------------------------------------
    def count(self, src: str, dst: str) -> int:
        """How often ``src -> dst`` was seen, over all actions.

        :param src: the state left.
        :param dst: the state entered.
        """
        return sum(self.observed.get((src, dst), {}).values())

    def counts(self) -> dict[Pair, int]:
        """How often each observed transition was seen, over all actions."""
        return {pair: sum(actions.values()) for pair, actions in self.observed.items()}

    def failures(self, src: str, dst: str) -> int:
        """How often ``src -> dst`` failed.

        :param src: the state the plan step started from.
        :param dst: the state it should have reached.
        """
        return self.failed.get((src, dst), 0)

    def pairs(self) -> list[Pair]:
        """The observed pairs, sorted."""
        return sorted(self.observed)

    def states(self) -> list[str]:
        """Every state name the table mentions, sorted."""
        return sorted({s for pair in (*self.observed, *self.failed) for s in pair})

    def __len__(self) -> int:
        return len(self.observed)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, TransitionTable):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    # -- ASP -----------------------------------------------------------------------------------
    def facts(self) -> list[Observed | Failed]:
        """The table as typed facts (``observed/4``, ``failed/3``)."""
        out: list[Observed | Failed] = [
            Observed(src, dst, str(action), count)
            for (src, dst), per_action in self.observed.items()
            for action, count in per_action.items()
        ]
        out.extend(Failed(src, dst, count) for (src, dst), count in self.failed.items())
        return out

    def to_facts(self) -> str:
        """The table as ASP facts, sorted, one a line."""
        return emit(self.facts())

    @classmethod
    def from_symbols(cls, symbols: Iterable[clingo.Symbol]) -> TransitionTable:
        """Read the ``observed/4`` and ``failed/3`` atoms among ``symbols`` (others are ignored).

        :param symbols: clingo symbols, e.g. from :func:`qreason.facts.load_symbols`.
        """
        symbols = list(symbols)
        table = cls()
        for fact in select(symbols, Observed):
            table.add(fact.src, fact.dst, Action.parse(fact.action), fact.count)
        for failed in select(symbols, Failed):
            table.add_failure(failed.src, failed.dst, failed.count)
        return table

    @classmethod
    def from_facts(cls, text: str) -> TransitionTable:
        """Parse ASP text holding ``observed/4`` and ``failed/3`` facts.

        :param text: the program text.
        """
        return cls.from_symbols(load_symbols(text=text))

    def save_facts(self, path: str | os.PathLike[str]) -> Path:
        """Write the facts to ``path`` atomically.

        :param path: the ``.lp`` file to write.
        """
        return atomic_write_text(path, self.to_facts())

    # -- JSON ----------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The JSON document, rows sorted (equal tables give equal documents).

        ``{"observed": [{"from", "to", "action", "count"}, ...], "failed": [{"from", "to", "count"}, ...]}``
        """
        observed = [
            {"from": s, "to": t, "action": str(a), "count": n}
            for (s, t), per_action in sorted(self.observed.items())
            for a, n in sorted(per_action.items())
        ]
        failed = [{"from": s, "to": t, "count": n} for (s, t), n in sorted(self.failed.items())]
        return {"observed": observed, "failed": failed}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TransitionTable:
        """Read :meth:`to_dict`'s form; :class:`InputError` names what is malformed.

        :param data: the parsed JSON document.
        """
        table = cls()
        try:
            for row in data.get("observed", []):
                table.add(row["from"], row["to"], Action.parse(row.get("action", "")), int(row["count"]))
            for row in data.get("failed", []):
                table.add_failure(row["from"], row["to"], int(row["count"]))
        except (KeyError, TypeError, AttributeError) as exc:
            raise InputError(f"transitions JSON: malformed row ({exc})") from exc
        return table

    def save_json(self, path: str | os.PathLike[str]) -> Path:
        """Write the JSON form to ``path`` atomically.

        :param path: the ``.json`` file to write.
        """
        return atomic_write_json(path, self.to_dict())

    @classmethod
    def load_json(cls, path: str | os.PathLike[str]) -> TransitionTable:
        """Read a table saved by :meth:`save_json`.

        :param path: the ``.json`` file.
        """
        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
        except FileNotFoundError as exc:
            raise InputError(f"transitions file {path} not found") from exc
        except json.JSONDecodeError as exc:
            raise InputError(
                f"transitions file {path} is not valid JSON (line {exc.lineno}): {exc.msg}"
            ) from exc
        return cls.from_dict(data)


def _check(src: str, dst: str, count: int) -> None:
    if not (isinstance(src, str) and isinstance(dst, str)) or src == dst:
        raise InputError(f"a transition joins two different state names, got {src!r} -> {dst!r}")
    if not (isinstance(count, int) and count >= 1):
        raise InputError(f"a transition count must be an integer >= 1, got {count!r}")
