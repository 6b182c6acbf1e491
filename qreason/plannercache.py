"""The learning loop's planner, kept: answers remembered, grounding kept when a landmark moves.

:class:`CachedPlans` remembers a planner's answers until its situation changes (the same query
recurs every episode). :class:`KeptPlanner` holds the loop's planner and grounds a new one only
when the situation changes in more than names.

A switching landmark tuned by bisection moves every few episodes (``-93.2`` becomes ``-92.7``):
the state space gets new value names (``-165.8..-93.2`` becomes ``-165.8..-92.7``), but while the
landmark stays between the same neighbours it has the same values in the same order, the same
points, signs and region memberships: only names change, and grounding the rules again for it
(and reading its knowledge atoms back) would give the same program up to the names.
:func:`relabelling` finds that correspondence (``None`` when the spaces differ in anything but
names); :class:`RelabelledPlanner` answers for the new space through the planner grounded for
the old one, translating names at its edges and sorting its answers in the new names' canonical
order, so that its plans, their order and the knowledge equal a planner grounded afresh (tested;
not a truncated answer, ``max_plans``, whose plans are the ones clingo met first).
The observed transitions of the new space (every trace abstracted again) are set as externals
(:meth:`~qreason.planner.Planner.set_seen`), so the loop's planners carry no ``observed/4`` facts.

>>> from qreason.domain import Domain, Variable
>>> d = Domain((Variable("x", "m", -1.0, 1.0, band=0.01), Variable("x_dot", "m/s", band=0.1)),
...            (("x", "x_dot"),), initial={"x": 0.0}, goal={"x": 0.5})
>>> a, b = (StateSpace.from_domain(d).with_landmark("x", m) for m in (0.2, 0.3))
>>> relabelling(a, b, None)["0.3..0.5/neg"]
'0.2..0.5/neg'
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Mapping

from qreason.errors import InputError
from qreason.facts import Fact
from qreason.model import QualitativeModel
from qreason.planner import Planner, normal_name
from qreason.plans import Knowledge, Plan, PlanStep, Timing
from qreason.records import Goal, Pair
from qreason.statespace import StateSpace
from qreason.transitions import Action, TransitionTable

__all__ = ["CachedPlans", "KeptPlanner", "RelabelledPlanner", "relabelling"]


def relabelling(old: StateSpace, new: StateSpace, model: QualitativeModel | None) -> dict[str, str] | None:
    """New state name -> old state name when ``new`` is ``old`` with values renamed, else ``None``.

    The two spaces must have the same variables, chains and controls, the same number of values
    per variable, and the same facts (``StateSpace.facts``: points, signs, circularity, the
    regions' ``inside``) once the new names are read as the old ones. A renamed value whose name
    is also another variable's value, a variable's or a control's name is not renamed (``None``):
    the facts could not tell which one is meant.

    :param old: the space a planner was grounded for.
    :param new: the space now.
    :param model: the model both are planned with.
    """
    if (old.names != new.names or old.derivatives != new.derivatives or old.controls != new.controls
            or old.planned != new.planned):
        return None
    labels: dict[str, str] = {}  # new value name -> old, the values that changed name
    for a, b in zip(old.spaces, new.spaces, strict=True):
        va, vb = a.values(), b.values()
        if len(va) != len(vb) or a.circular != b.circular:
            return None
        for x, y in zip(va, vb, strict=True):
            if x.label != y.label and labels.setdefault(y.label, x.label) != x.label:
                return None  # one new name for two old ones
    others = {v.label for qs in (*old.spaces, *new.spaces) for v in qs.values()}
    others -= set(labels) | set(labels.values())
    reserved = {*old.names, *old.controls}
    if (set(labels) | set(labels.values())) & (others | reserved):
        return None
    states = {s.name: "/".join(labels.get(v.label, v.label) for v in s.values) for s in new.states()}
    names = {**labels, **states}
    renamed = {_renamed(f, names) for f in new.facts(model)}
    return states if renamed == set(old.facts(model)) else None


def _renamed(fact: Fact, names: Mapping[str, str]) -> Fact:
    """``fact`` with every string argument that ``names`` maps replaced."""
    changes = {f.name: names[v] for f in dataclasses.fields(fact)
               if isinstance(v := getattr(fact, f.name), str) and v in names}
    return dataclasses.replace(fact, **changes) if changes else fact


class RelabelledPlanner:
    """A planner grounded for one state space, answering in the names of a renamed one.

    :param planner: the grounded planner (its situation loaded without ``observed/4``).
    :param names: current state name -> the planner's name (every state).
    """

    def __init__(self, planner: Planner, names: Mapping[str, str]) -> None:
        self.base = planner
        self._down = dict(names)
        self._normal: dict[tuple[str, ...], str] | None = None
        self._up = {b: a for a, b in self._down.items()}
        if len(self._up) != len(self._down):
            raise ValueError("a relabelling must be one to one")

    @property
    def timing(self) -> Timing:
        """The base planner's timing of the last query."""
        return self.base.timing

    def _to_base(self, name: str) -> str:
        """The base planner's name of the state ``name`` denotes (as leniently as :meth:`Planner.resolve`)."""
        found = self._down.get(name) or self._down.get("".join(name.split()).strip("[]"))
        if found is None:
            if self._normal is None:
                self._normal = {normal_name(s): s for s in self._down}
            current = self._normal.get(normal_name("".join(name.split()).strip("[]")))
            if current is None:
                raise InputError(f"unknown state {name!r}; the {len(self._down)} states are named like "
                                 f"{', '.join(sorted(self._down)[:6])}, ...")
            found = self._down[current]
        return found

    def _barred(self, barred: Iterable[Pair]) -> list[Pair]:
        """Barred pairs in the base planner's names (a pair naming no state bars nothing, as in :class:`Planner`)."""
        return [(self._down[s], self._down[t]) for s, t in barred if s in self._down and t in self._down]

    def _goal(self, goal: Goal) -> Goal:
        if isinstance(goal, str):
            return self._to_base(goal)
        return frozenset(self._down[g] for g in goal if g in self._down)

    def _pair_up(self, pair: Pair) -> Pair:
        return self._up[pair[0]], self._up[pair[1]]

    def set_seen(self, pairs: Iterable[Pair]) -> None:
        """Make exactly ``pairs`` (current names) the observed transitions."""
        self.base.set_seen((self._to_base(s), self._to_base(t)) for s, t in pairs)

    def knowledge(self, goal: Goal, barred: Iterable[Pair] = ()) -> Knowledge:
        """:meth:`~qreason.planner.Planner.knowledge` in the current names (sorted as the planner sorts)."""
        known = self.base.knowledge(self._goal(goal), self._barred(barred))
        up = self._pair_up
        edges = {up(p): info for p, info in known.edges.items()}
        return Knowledge({p: edges[p] for p in sorted(edges)}, tuple(sorted(map(up, known.rejected))),
                         tuple(sorted(map(up, known.refuted))))

    def plans(self, init: str, goal: Goal, depth: int, *, barred: Iterable[Pair] = (),
              max_plans: int | None = None) -> list[Plan]:
        """:meth:`~qreason.planner.Planner.plans` in the current names, in their canonical order (a truncated
        answer, ``max_plans``, holds the plans clingo met first, which depends on the names: not exact)."""
        found = self.base.plans(self._to_base(init), self._goal(goal), depth,
                                barred=self._barred(barred),
                                max_plans=max_plans)
        up = self._up
        out = [Plan(tuple(PlanStep(up[s.src], up[s.dst], s.action, s.assumed) for s in p.steps)) for p in found]
        out.sort(key=Plan.sort_key)
        return out

    def relabelled(self, names: Mapping[str, str]) -> RelabelledPlanner:
        """This planner for a space renamed again: ``names`` maps its names to this one's current names."""
        return RelabelledPlanner(self.base, {new: self._down[cur] for new, cur in names.items()})


class KeptPlanner:
    """The learning loop's planner: grounded once per situation, kept while a situation changes only names.

    :param build: grounds a planner for a state space, a model and the observed transitions
        (loaded as ``observed/4`` facts).
    :param relabel: keep a planner across spaces that differ only in names, the observed
        transitions set as externals (its situations are loaded without ``observed/4``). Only
        for the shipped rules, which read ``observed/4`` only for ``seen/2`` and compare names
        only for equality; with edited rules (``False``) every situation is grounded with its
        ``observed/4`` facts and new observations are added as externals (:meth:`Planner.update`).
    """

    def __init__(self, build: Callable[[StateSpace, QualitativeModel | None, TransitionTable], Planner],
                 relabel: bool = True) -> None:
        self._build = build
        self.relabel = relabel
        self.planner: Planner | RelabelledPlanner | None = None
        self._key: tuple[StateSpace, QualitativeModel | None] | None = None
        self._cache: CachedPlans | None = None
        self._seen: frozenset[Pair] | None = None
        self._exact: tuple[tuple, Planner] | None = None  # a planner grounded for the renamed space (explain)
        self.grounded = 0  # planners grounded, for the benchmarks
        self.relabelled = 0  # situations answered by a planner grounded before

    def plans_for(self, space: StateSpace, model: QualitativeModel | None,
                  observed: Mapping[Pair, Mapping[Action, int]]) -> CachedPlans:
        """The planner for ``space`` and ``model`` with exactly ``observed`` seen, behind an answer cache.

        :param space: the state space now.
        :param model: the model now.
        :param observed: the transitions observed in it (pair -> action -> count).
        """
        key = (space, model)
        if (self.relabel and self.planner is not None and self._key is not None and key != self._key
                and model == self._key[1]):
            names = relabelling(self._key[0], space, model)
            if names is not None:
                current = self.planner
                self.planner = (current.relabelled(names) if isinstance(current, RelabelledPlanner)
                                else RelabelledPlanner(current, names))
                self._key, self._cache, self._seen = key, CachedPlans(self.planner), None
                self.relabelled += 1
        if self.planner is None or key != self._key:
            table = TransitionTable() if self.relabel else _table(observed)
            self.planner = self._build(space, model, table)
            self._key, self._cache = key, CachedPlans(self.planner)
            self._seen = None if self.relabel else frozenset(observed)
            self.grounded += 1
        seen = frozenset(observed)
        assert self._cache is not None
        if seen != self._seen:
            if self.relabel:
                self.planner.set_seen(seen)
            else:  # observations are never unseen in one space: the new ones become externals
                assert isinstance(self.planner, Planner)  # edited rules: never relabelled
                self.planner.update(_table(observed))
            self._cache.clear()
            self._seen = seen
        return self._cache

    def grounded_for(self, space: StateSpace, model: QualitativeModel | None,
                     observed: Mapping[Pair, Mapping[Action, int]]) -> Planner:
        """A :class:`~qreason.planner.Planner` of the situation (the loop's own, unless it answers
        through a relabelling: then one grounded for it, with its ``observed/4``, kept while it stands).

        :param space: the state space now.
        :param model: the model now.
        :param observed: the transitions observed in it.
        """
        loop = self.plans_for(space, model, observed).planner
        if isinstance(loop, Planner):
            return loop
        key = (space, model, frozenset(observed))
        if self._exact is None or self._exact[0] != key:
            self._exact = (key, self._build(space, model, _table(observed)))
        return self._exact[1]


def _table(observed: Mapping[Pair, Mapping[Action, int]]) -> TransitionTable:
    """A transition table of the observed counts (a copy)."""
    return TransitionTable(observed={p: dict(a) for p, a in observed.items()})


class CachedPlans:
    """Remembers a planner's answers until its situation changes (the same query recurs every episode)."""

    def __init__(self, planner: Planner | RelabelledPlanner) -> None:
        self.planner = planner
        self._answers: dict[tuple, list[Plan]] = {}

    def plans(self, init: str, goal: Goal, depth: int, *, barred: Iterable[Pair] = ()) -> list[Plan]:
        """:meth:`Planner.plans`, from memory when asked the same before."""
        key = (init, goal, depth, tuple(sorted(barred)))
        if key not in self._answers:
            self._answers[key] = self.planner.plans(init, goal, depth, barred=barred)
        return self._answers[key]

    def clear(self) -> None:
        """Forget every answer (the situation changed)."""
        self._answers.clear()
