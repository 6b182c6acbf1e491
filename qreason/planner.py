"""The ASP planner: clingo enumerates every qualitative plan up to depth d.

:class:`Planner` loads the rule files (``asp/*.lp``, or an edited copy with ``rules_dir``) and
the facts of a situation (:func:`qreason.situation.situation_facts`: the state space, the model, the
transitions), grounds them once, and answers :meth:`Planner.plans` queries. The encoding is
time-indexed and stops at the goal, so every simple path is exactly one answer set; its time
steps are program parts grounded once each as deeper plans are asked for (multi-shot). New
observations, failures and bars only flip externals (:meth:`Planner.update`), so nothing is
grounded again after an episode. Plans come back canonically sorted (shortest first, then by
their state names), independent of clingo's model order; :func:`qreason.plans.choose_plan` picks one
uniformly at random through the caller's generator (all plans are enumerated first, so the
choice is exactly uniform over every plan up to the depth).

Typical use by a learner::

    planner = Planner()
    planner.add_facts(situation_facts(space, model, TransitionTable()))
    planner.update(table)                               # after every episode
    plans = planner.plans("-180/zero", "0/zero", 12, barred=failed_this_episode)
    plan = choose_plan(plans, rng)
"""

from __future__ import annotations

import contextlib
import logging
import os
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import clingo

from qreason.errors import InputError
from qreason.facts import Assumed, Edge, Fact, Label, QValueF, Refuted, Rejected, VariableF, select
from qreason.plans import Knowledge, Plan, PlanStep, Timing
from qreason.programcheck import check_program_file, lex_check
from qreason.records import Goal, Pair
from qreason.rules import rule_files
from qreason.timelimit import TimeLimit
from qreason.transitions import TransitionTable

__all__ = ["Planner"]

log = logging.getLogger(__name__)

_ALL = ("edge", "assumed", "label", "rejected", "refuted")
_PLAN = ("edge", "assumed", "label")  # enough to label plan steps
_KNOWLEDGE: dict[str, tuple[type[Fact], int]] = {
    "edge": (Edge, 2),
    "assumed": (Assumed, 2),
    "label": (Label, 4),
    "rejected": (Rejected, 2),
    "refuted": (Refuted, 2),
}


@dataclass(eq=False)
class Planner:
    """clingo, loaded with the rules and a situation, answering plan queries (multi-shot).

    :param rules_dir: the folder of ``.lp`` rules (``None``: the shipped ``asp/``).
    :param facts: fact files to load (self-contained situations, see :func:`write_situation`).
    :param constants: ``#const`` overrides, e.g. ``{"hyp_scope": "all"}``.
    :param rules: the rules as program texts, instead of ``rules_dir``'s files (an exported
        controller carries the rules it was trained with).
    :param time_limit: a wall-clock limit on each grounding and solving call
        (:class:`~qreason.timelimit.TimeLimit`; default: none).
    """

    rules_dir: str | os.PathLike[str] | None = None
    facts: Sequence[str | os.PathLike[str]] = ()
    constants: dict[str, str] = field(default_factory=dict)
    rules: Sequence[str] | None = None
    time_limit: TimeLimit = field(default_factory=TimeLimit)
    timing: Timing = field(default_factory=Timing, init=False)

    def __post_init__(self) -> None:
        self._rules = rule_files(self.rules_dir) if self.rules is None else []
        self._files = [Path(p) for p in self.facts]
        self._texts: list[str] = list(self.rules or [])
        self._ctl: clingo.Control | None = None
        self._messages: list[str] = []
        self._depth = 0
        self._ground_s = 0.0  # all grounding so far
        self._true: set[clingo.Symbol] = set()
        self._pending: list[TransitionTable] = []
        self._states: dict[str, None] = {}
        self._cands: dict[str, list[tuple[clingo.Symbol, bool, Any]]] = {}
        self._moves: dict[clingo.Symbol, tuple[int, str, str]] = {}
        self._version = 0  # bumped by update(): cached knowledge is stale
        self._known: tuple[Any, tuple[str, ...], Knowledge] | None = None
        self._external: dict[clingo.Symbol, bool] = {}  # is the atom an external?
        self._discontinuous: set[Pair] = set()  # observed through update(), no continuous/2 pair
        self._query: dict[str, set[clingo.Symbol]] = {}  # the query externals now true, per kind
        self._normal: dict[tuple[str, ...], str] | None = None  # normalised name -> state name
        self._seen_facts: set[clingo.Symbol] | None = None  # seen/2 facts of the program (set_seen)

    # -- loading -------------------------------------------------------------------------------
    def load(self, path: str | os.PathLike[str]) -> None:
        """Add a fact file (only before the first query).

        :param path: the ``.lp`` file.
        """
        self._before_ground("load")
        self._files.append(Path(path))

    def add_facts(self, text: str) -> None:
        """Add program text, e.g. :func:`situation_facts` (only before the first query).

        :param text: ASP facts (or rules).
        """
        self._before_ground("add_facts")
        self._texts.append(text)

    def update(self, table: TransitionTable) -> None:
        """Make every transition of ``table`` seen and every failure in it persistent (externals).

        Cheap after grounding: nothing is grounded again. Transitions are never unseen.

        :param table: observations (the whole table or one episode's).
        """
        if self._ctl is None:
            self._pending.append(table.copy())
            return
        for src, dst in [*table.observed, *table.failed]:
            for name in (src, dst):
                if name not in self._states:
                    raise InputError(f"transition {src} -> {dst}: unknown state {name!r}")
        self._version += 1
        for src, dst in table.observed:
            sym = clingo.Function("seen", [clingo.String(src), clingo.String(dst)])
            if not self._assign(sym, True) and not self._is_fact(sym):
                # no external: the rules' continuous/2 does not hold for the pair, it can never be used
                log.info("observed %s -> %s breaks continuity: rejected", src, dst)
                self._discontinuous.add((src, dst))
        for src, dst in table.failed:
            self._assign(clingo.Function("failure", [clingo.String(src), clingo.String(dst)]), True)

    def set_seen(self, pairs: Iterable[Pair]) -> None:
        """Make exactly ``pairs`` the observed transitions (externals set true, every other ``seen/2`` false).

        For a planner whose facts hold no ``observed/4`` (those cannot be unseen): a learner whose
        state space was re-abstracted keeps its grounding (:mod:`qreason.plannercache`).

        :param pairs: the observed ``(src, dst)`` transitions.
        """
        ctl = self._control()
        wanted = set(pairs)
        for src, dst in wanted:
            for name in (src, dst):
                if name not in self._states:
                    raise InputError(f"transition {src} -> {dst}: unknown state {name!r}")
        self._version += 1
        syms = {clingo.Function("seen", [clingo.String(s), clingo.String(t)]): (s, t) for s, t in wanted}
        if self._seen_facts is None:
            self._seen_facts = {a.symbol for a in ctl.symbolic_atoms.by_signature("seen", 2) if a.is_fact}
        if self._seen_facts - syms.keys():
            raise RuntimeError(f"{min(self._seen_facts - syms.keys())} is a fact of the loaded program: it "
                               "cannot be unseen (load the situation without observed/4)")
        for sym in [s for s in self._true if s.name == "seen" and s not in syms]:
            ctl.assign_external(sym, False)
            self._true.discard(sym)
        self._discontinuous = {pair for sym, pair in syms.items()
                               if not self._assign(sym, True) and not self._is_fact(sym)}

    def _before_ground(self, what: str) -> None:
        if self._ctl is not None:
            raise RuntimeError(f"Planner.{what}: the program is already grounded; make a new Planner")

    def _control(self) -> clingo.Control:
        if self._ctl is not None:
            return self._ctl
        args = ["--models=0", "--warn=none", *(f"--const={k}={v}" for k, v in sorted(self.constants.items()))]
        ctl = clingo.Control(args, logger=lambda _code, msg: self._messages.append(msg))
        start = time.perf_counter()
        try:
            for path in [*self._rules, *self._files]:
                if path.is_dir():
                    raise InputError(f"facts file {path} is a folder; give a .lp file (rules folders go to --rules)")
                if not path.is_file():
                    raise InputError(f"facts file {path} " + ("is not a regular file; give a .lp file"
                                                               if path.exists() else "not found"))
                check_program_file(path)  # before clingo sees it (qreason.programcheck)
                ctl.load(str(path))
            for text in self._texts:
                lex_check(text, "<block>")
                ctl.add("base", [], text)
            with self.time_limit.grounding("the rules and facts"):
                ctl.ground([("base", [])])
        except RuntimeError as exc:
            raise InputError(f"cannot load the program: {self._first_message(exc)}") from exc
        self._ctl = ctl
        self._states = {
            a.symbol.arguments[0].string: None for a in ctl.symbolic_atoms.by_signature("state", 1)
        }
        self._ground_s += time.perf_counter() - start
        for table in self._pending:
            self.update(table)
        self._pending.clear()
        return ctl

    def _first_message(self, exc: Exception) -> str:
        lines = [line.strip() for msg in self._messages for line in msg.splitlines() if "error" in line]
        return lines[0] if lines else " ".join(str(exc).split())

    def _ground(self, depth: int) -> None:
        ctl = self._control()
        if depth > self._depth:
            start = time.perf_counter()
            with self.time_limit.grounding(f"plan steps {self._depth + 1}..{depth}"):
                ctl.ground([("step", [clingo.Number(k)]) for k in range(self._depth + 1, depth + 1)])
            self._ground_s += time.perf_counter() - start
            self._depth = depth

    def _assign(self, sym: clingo.Symbol, value: bool) -> bool:
        """Set an external atom (skipped when it has that value already); whether it is an external."""
        if (sym in self._true) == value:
            return True
        external = self._external.get(sym)
        if external is None:
            atom = self._control().symbolic_atoms[sym]
            external = self._external[sym] = atom is not None and atom.is_external
        if external:  # else: a fact already, or a pair the rules never use
            self._control().assign_external(sym, value)
            (self._true.add if value else self._true.discard)(sym)
        return external

    def _is_fact(self, sym: clingo.Symbol) -> bool:
        atom = self._control().symbolic_atoms[sym]
        return atom is not None and atom.is_fact

    def _set_all(self, kind: str, wanted: set[clingo.Symbol]) -> None:
        """Make exactly ``wanted`` true among the query externals of one kind (init, goal, bar, query)."""
        current = self._query.setdefault(kind, set())
        for sym in current - wanted:
            self._assign(sym, False)
        for sym in wanted - current:
            self._assign(sym, True)
        self._query[kind] = set(wanted)

    # -- queries -------------------------------------------------------------------------------
    def states(self) -> list[str]:
        """Every state name of the loaded situation, sorted."""
        self._control()
        return sorted(self._states)

    def facts_of(self, name: str, arity: int) -> list[clingo.Symbol]:
        """The atoms of ``name/arity`` that grounding made facts (e.g. ``cand/2``, ``label/4``), sorted.

        :param name: the predicate name.
        :param arity: its arity.
        """
        atoms = self._control().symbolic_atoms.by_signature(name, arity)
        return sorted(a.symbol for a in atoms if a.is_fact)

    def layout(self) -> tuple[list[str], dict[str, list[str]]]:
        """The variable order of state names and, per variable, its values from the lowest up."""
        symbols = [
            a.symbol for a in self._control().symbolic_atoms if a.symbol.name in ("variable", "qvalue")
        ]
        variables = [v.name for v in sorted(select(symbols, VariableF), key=lambda v: v.index)]
        values = {
            v: [q.value for q in sorted(select(symbols, QValueF)) if q.variable == v] for v in variables
        }
        return variables, values

    def resolve(self, text: str) -> str:
        """The state name ``text`` denotes (square brackets optional); :class:`InputError` if none.

        :param text: e.g. ``-180/zero``, ``[-180/zero]`` or ``-180.0/0`` (numbers and the
            ``zero``/``neg``/``pos`` aliases of ``0``/``min..0``/``0..max`` are compared as such).
        """
        self._control()
        name = "".join(text.split()).strip("[]")
        if name in self._states:
            return name
        if self._normal is None:
            self._normal = {normal_name(s): s for s in self._states}
        if normal_name(name) in self._normal:
            return self._normal[normal_name(name)]
        some = ", ".join(sorted(self._states)[:6])
        raise InputError(f"unknown state {text!r}; the {len(self._states)} states are named like {some}, ...")

    def knowledge(self, goal: Goal, barred: Iterable[Pair] = ()) -> Knowledge:
        """The usable transitions for a goal (with actions and assumed marks), rejected, refuted.

        :param goal: the goal state's name, or a set of them (a goal that leaves variables free).
        :param barred: transitions barred for this query (soft negative evidence).
        """
        self._ground(max(self._depth, 1))
        goal, barred = self._resolve_goal(goal), frozenset(barred)
        known = self._cached(goal, barred, _ALL)
        if known is not None:
            return known
        self._set_query(None, goal, 0, barred)
        with contextlib.closing(self.time_limit.models(self._control())) as models:
            for model in models:  # exactly one: without init nothing is chosen
                return self._read(model, goal, barred, _ALL)
        raise RuntimeError("the rules have no answer set without a query; check the edited rules")

    def _resolve_goal(self, goal: Goal) -> Goal:
        """A goal's state name resolved, or a set of them (names no loaded state has are no goal)."""
        if isinstance(goal, str):
            return self.resolve(goal)
        self._control()
        return frozenset(g for g in goal if g in self._states)

    def _cached(self, goal: Goal, barred: frozenset[Pair], wanted: tuple[str, ...]) -> Knowledge | None:
        if self._known is not None:
            key, read, known = self._known
            if key == (goal, barred, self._version) and set(wanted) <= set(read):
                return known
        return None

    def _read(
        self, model: clingo.Model, goal: Goal, barred: frozenset[Pair], wanted: tuple[str, ...]
    ) -> Knowledge:
        """The knowledge atoms true in ``model`` (they do not depend on init or depth), cached."""
        true: dict[str, list[Any]] = {name: [] for name in _KNOWLEDGE}
        for name in wanted:
            true[name] = [
                fact for sym, is_fact, fact in self._candidates(name) if is_fact or model.contains(sym)
            ]
        labels: dict[Pair, list[str]] = {}
        for lab in sorted(true["label"]):
            labels.setdefault((lab.src, lab.dst), []).append(f"{lab.control}:{lab.direction}")
        hyps = {(a.src, a.dst) for a in true["assumed"]}
        edges = {}
        for e in sorted(true["edge"]):
            edges[(e.src, e.dst)] = (",".join(labels.get((e.src, e.dst), [])), (e.src, e.dst) in hyps)
        rejected = tuple(sorted({(r.src, r.dst) for r in true["rejected"]} | self._discontinuous))
        refuted = tuple(sorted((r.src, r.dst) for r in true["refuted"]))
        known = Knowledge(edges, rejected, refuted)
        self._known = ((goal, barred, self._version), wanted, known)
        return known

    def _candidates(self, name: str) -> list[tuple[clingo.Symbol, bool, Any]]:
        """The ground atoms of a knowledge predicate, whether each is a fact, its decoded form."""
        if name not in self._cands:
            cls, arity = _KNOWLEDGE[name]
            atoms = self._control().symbolic_atoms.by_signature(name, arity)
            self._cands[name] = [(a.symbol, a.is_fact, cls.from_symbol(a.symbol)) for a in atoms]
        return self._cands[name]

    def _move(self, sym: clingo.Symbol) -> tuple[int, str, str]:
        """``move(S,T,K)`` as ``(K, S, T)``, decoded once per symbol."""
        out = self._moves.get(sym)
        if out is None:
            args = sym.arguments
            out = self._moves[sym] = (args[2].number, args[0].string, args[1].string)
        return out

    def _set_query(self, init: str | None, goal: Goal, depth: int, barred: Iterable[Pair]) -> None:
        def sym(name: str, *args: str | int) -> clingo.Symbol:
            return clingo.Function(
                name, [clingo.Number(a) if isinstance(a, int) else clingo.String(a) for a in args]
            )

        self._set_all("init", {sym("init", init)} if init is not None else set())
        self._set_all("goal", {sym("goal", g) for g in ([goal] if isinstance(goal, str) else goal)})
        self._set_all("bar", {sym("bar", s, t) for s, t in barred})
        self._set_all("query", {sym("query", depth)} if depth else set())

    def plans(
        self, init: str, goal: Goal, depth: int, *, barred: Iterable[Pair] = (), max_plans: int | None = None
    ) -> list[Plan]:
        """Every plan from ``init`` to ``goal`` with 1..``depth`` steps, canonically sorted.

        :param init: the initial state's name (brackets optional).
        :param goal: the goal state's name, or a set of them: a plan ends at the first it enters.
        :param depth: the most steps a plan may take (>= 1); more than the states less one asks
            for nothing more (a simple path visits each state once) and is capped there, so a huge
            depth costs no grounding.
        :param barred: transitions not to use in this query (soft negative evidence; the caller
            retries without them when no plan remains).
        :param max_plans: stop after this many plans (``timing.truncated`` tells; the list is then
            not the whole set and its order not canonical over it).
        :returns: the plans; empty when there is none (or ``init == goal``: a simple path never returns).
        """
        if not isinstance(depth, int) or depth < 1:
            raise InputError(f"depth must be an integer >= 1, got {depth!r}")
        self._control()
        depth = min(depth, max(1, len(self._states) - 1))  # a simple path has at most one step fewer than states
        grounded = self._ground_s
        self._ground(depth)
        start = time.perf_counter()
        init, goal, barred = self.resolve(init), self._resolve_goal(goal), frozenset(barred)
        self._set_query(init, goal, depth, barred)
        known = self._cached(goal, barred, _PLAN)
        steps = None if known is None else self._plan_steps(known)
        move = self._move
        found: list[Plan] = []
        truncated = False
        with contextlib.closing(self.time_limit.models(self._control())) as models:  # closed on any exit
            for model in models:
                if steps is None:  # the edges are the same in every model: read them from the first
                    steps = self._plan_steps(self._read(model, goal, barred, _PLAN))
                path = sorted(move(sym) for sym in model.symbols(shown=True))
                found.append(Plan(tuple(steps[(src, dst)] for _, src, dst in path)))
                if max_plans is not None and len(found) >= max_plans:
                    truncated = True
                    break
        found.sort(key=Plan.sort_key)
        self.timing = Timing(self._ground_s - grounded, time.perf_counter() - start, len(found), truncated)
        return found

    @staticmethod
    def _plan_steps(known: Knowledge) -> dict[Pair, PlanStep]:
        return {pair: PlanStep(*pair, *info) for pair, info in known.edges.items()}


_ALIASES = {"zero": "0", "neg": "min..0", "pos": "0..max"}


def normal_name(name: str) -> tuple[str, ...]:
    """A state name with numbers and the velocity aliases in one spelling, for lenient lookup."""
    out = []
    for part in name.split("/"):
        tokens = []
        for token in _ALIASES.get(part, part).split(".."):
            try:
                tokens.append(repr(round(float(token), 6) + 0.0))
            except ValueError:
                tokens.append(token)
        out.append("..".join(tokens))
    return tuple(out)
