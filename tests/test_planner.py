"""The ASP planner: golden plan sets, each rule's effect, multi-shot updates, and a property test.

``pytest --update-golden`` rewrites ``tests/golden/`` (fact files and expected plans); review the
rewrite with ``git diff tests/golden/``.
"""

from __future__ import annotations

import itertools
import random
import shutil
from collections import deque
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from qreason.cli import main
from qreason.errors import InputError, NoPlanError
from qreason.io import atomic_write_text
from qreason.planner import Planner
from qreason.plans import Plan, choose_plan
from qreason.rules import shipped_rules_dir
from qreason.situation import situation_facts, write_situation
from qreason.transitions import Action, TransitionTable
from tests.domains import (
    FIG3,
    FIG3_FAILED,
    FIG4_FAILED,
    GOLDEN_CASES,
    cartpole_model,
    cartpole_space,
    golden_situations,
    transition_table,
)

GOLDEN = Path(__file__).parent / "golden"
START, GOAL = "-180/zero", "0/zero"
STUCK = "-180..-89.94/zero"  # where the short swing-up plan of Figure 3 fails


@pytest.fixture
def update_golden(request: pytest.FixtureRequest) -> bool:
    return bool(request.config.getoption("--update-golden"))


def _mutated_rules(tmp_path: Path, file: str, old: str, new: str) -> Path:
    """A copy of the shipped rules with one rule edited (the edit must apply)."""
    folder = tmp_path / "rules"
    shutil.copytree(shipped_rules_dir(), folder, ignore=shutil.ignore_patterns("__*"))
    text = (folder / file).read_text()
    assert old in text, f"{old!r} not in {file}"
    (folder / file).write_text(text.replace(old, new))
    return folder


def _bfs_paths(edges: set[tuple[str, str]], init: str, goal: str, depth: int) -> list[tuple[str, ...]]:
    """Every simple path init -> goal of 1..depth edges, by breadth-first search (independent of ASP)."""
    succ: dict[str, list[str]] = {}
    for a, b in sorted(edges):
        succ.setdefault(a, []).append(b)
    found, queue = [], deque([(init,)])
    while queue:
        path = queue.popleft()
        if len(path) > depth:
            continue
        for nxt in succ.get(path[-1], []):
            if nxt in path:
                continue
            if nxt == goal:
                found.append((*path, nxt))
            else:
                queue.append((*path, nxt))
    return sorted(found, key=lambda p: (len(p), p))


# -- golden files -----------------------------------------------------------------------------------
def test_golden_fact_files_match_the_writer(update_golden: bool) -> None:
    for name, text in golden_situations().items():
        path = GOLDEN / name
        if update_golden:
            atomic_write_text(path, text)
        assert path.read_text() == text, f"{path} differs from situation_facts(); run pytest --update-golden"


@pytest.mark.parametrize("case", GOLDEN_CASES, ids=[c[0] for c in GOLDEN_CASES])
def test_golden_plans(case: tuple, update_golden: bool, capsys: pytest.CaptureFixture[str]) -> None:
    name, facts, init, goal, depth = case
    query = ["--from", init, "--to", goal, "--depth", str(depth)]
    code = main(["plan", *[a for f in facts for a in ("--facts", str(GOLDEN / f))], *query])
    out = capsys.readouterr().out
    shown = " ".join([*(f"--facts tests/golden/{f}" for f in facts), *query])
    got = f"# qreason plan {shown}\n# exit {code}\n{out}"
    path = GOLDEN / f"{name}.plans"
    if update_golden:
        atomic_write_text(path, got)
    assert got == path.read_text(), f"plans of {name} changed; run pytest --update-golden and review the diff"


def test_figure3_story() -> None:
    """The short plan creeps through the failing step; after the failure only the swing remains."""
    before = Planner(facts=[GOLDEN / "fig3.lp"]).plans(START, GOAL, 12)
    assert FIG3_FAILED in zip(before[0].states, before[0].states[1:], strict=False)
    after = Planner(facts=[GOLDEN / "fig3.lp", GOLDEN / "fig3_failed.lp"]).plans(STUCK, GOAL, 12)
    assert after and all(FIG3_FAILED not in zip(p.states, p.states[1:], strict=False) for p in after)
    assert len(after[0]) > len(before[0])
    swing = after[0].states
    assert "-180/neg" in swing and "93.53..180/neg" in swing and "-180/pos" in swing  # both ways across -180
    assert after[0].steps[-1].assumed and not any(s.assumed for s in after[0].steps[:-1])


def test_figure4_story() -> None:
    before = Planner(facts=[GOLDEN / "fig4.lp"]).plans("93.53/neg", GOAL, 6)
    assert before[0].states == ("93.53/neg", "0..93.53/neg", GOAL)
    after = Planner(facts=[GOLDEN / "fig4.lp", GOLDEN / "fig4_failed.lp"]).plans("-89.94..0/neg", GOAL, 6)
    assert [p.states for p in after] == [("-89.94..0/neg", "-89.94..0/zero", "-89.94..0/pos", GOAL)]
    assert [s.action for s in after[0].steps] == ["F:inc", "F:inc", "F:dec"]


def test_no_plan_raises_through_choose(tmp_path: Path) -> None:
    planner = Planner(facts=[GOLDEN / "noplan.lp"])
    assert planner.plans(START, GOAL, 12) == []
    with pytest.raises(NoPlanError):
        choose_plan([], np.random.default_rng(0))


# -- each rule matters: the check holds with the shipped rules and fails with the rule edited ---------
def _wrap_used(rules: Path | None) -> bool:
    plans = Planner(rules, facts=[GOLDEN / "fig3.lp", GOLDEN / "fig3_failed.lp"]).plans(STUCK, GOAL, 12)
    return any(("-180/neg", "93.53..180/neg") in zip(p.states, p.states[1:], strict=False) for p in plans)


def _bar_respected(rules: Path | None) -> bool:
    planner = Planner(rules, facts=[GOLDEN / "fig3.lp"])
    free = planner.plans(STUCK, GOAL, 12)
    barred = planner.plans(STUCK, GOAL, 12, barred=[FIG3_FAILED])
    uses = [any(e == FIG3_FAILED for e in zip(p.states, p.states[1:], strict=False)) for p in barred]
    return len(barred) < len(free) and not any(uses)


def _refuted_dropped(rules: Path | None) -> bool:
    planner = Planner(rules, facts=[GOLDEN / "fig4.lp", GOLDEN / "fig4_failed.lp"])
    knowledge = planner.knowledge(GOAL)
    return FIG4_FAILED not in knowledge.edges and FIG4_FAILED in knowledge.refuted


def _inconsistent_rejected(rules: Path | None) -> bool:
    # theta rises to -89.94 while theta_dot is neg at both ends: impossible
    table = transition_table([*FIG3, ("-180..-89.94/neg", "-89.94/neg", "F:std")])
    planner = Planner(rules)
    planner.add_facts(situation_facts(cartpole_space(), cartpole_model(), table))
    knowledge = planner.knowledge(GOAL)
    pair = ("-180..-89.94/neg", "-89.94/neg")
    return pair in knowledge.rejected and pair not in knowledge.edges


def _jump_rejected(rules: Path | None) -> bool:
    # theta_dot cannot go from pos to neg without passing zero; theta cannot leap from -180 to 0
    leap = ("-180/pos", "-180/neg")
    table = transition_table([*FIG3, leap + ("F:std",), (START, GOAL, "F:std")])
    planner = Planner(rules)
    planner.add_facts(situation_facts(cartpole_space(), cartpole_model(), table))
    knowledge = planner.knowledge(GOAL)
    return {leap, (START, GOAL)} <= set(knowledge.rejected) and leap not in knowledge.edges


def _labels_right(rules: Path | None) -> bool:
    table = transition_table([(START, "-180/pos", "F:dec"), (GOAL, "0/pos", "F:std")])
    planner = Planner(rules)
    planner.add_facts(situation_facts(cartpole_space(), cartpole_model(), table))
    edges = planner.knowledge("0/pos").edges
    # near the bottom theta_ddot = Q-(F): raising theta_dot needs F down; near the top Q+: F up
    return edges[(START, "-180/pos")][0] == "F:dec" and edges[(GOAL, "0/pos")][0] == "F:inc"


def _four_goal_hypotheses(rules: Path | None) -> bool:
    planner = Planner(rules, facts=[GOLDEN / "noplan.lp"])
    expected = {("-89.94..0/pos", GOAL), ("0..93.53/neg", GOAL), ("0/pos", GOAL), ("0/neg", GOAL)}
    return set(planner.knowledge(GOAL).assumed()) == expected


RULES = [
    (
        "wrap",
        _wrap_used,
        "space.lp",
        "next(V,X,Y) :- circular(V), last(V,I), I > 1, qvalue(V,I,X), qvalue(V,0,Y).",
        "",
    ),
    ("soft bar", _bar_respected, "evidence.lp", "not dropped(S,T), not bar(S,T).", "not dropped(S,T)."),
    ("refuted", _refuted_dropped, "hypotheses.lp", "not seen(S,T), not failure(S,T).", "not seen(S,T)."),
    (
        "consistency",
        _inconsistent_rejected,
        "physics.lp",
        "cand(S,T) :- continuous(S,T), not inconsistent(S,T).",
        "cand(S,T) :- continuous(S,T).",
    ),
    (
        "continuity",
        _jump_rejected,
        "physics.lp",
        "continuous(S,T) :- pair(S,T), not jump(S,T).",
        "continuous(S,T) :- pair(S,T).",
    ),
    ("labels", _labels_right, "physics.lp", "label(S,T,C,D) :- need(S,T,C,D), not conflict(S,T,C).", ""),
    (
        "strict hypotheses",
        _four_goal_hypotheses,
        "hypotheses.lp",
        "possible(S,T) :- cand(S,T), not unsupported(S,T).",
        "possible(S,T) :- cand(S,T).",
    ),
]


@pytest.mark.parametrize("rule", RULES, ids=[r[0] for r in RULES])
def test_rule_is_needed(rule: tuple, tmp_path: Path) -> None:
    _, check, file, old, new = rule
    assert check(None), "the behaviour fails with the shipped rules"
    assert not check(_mutated_rules(tmp_path, file, old, new)), "the behaviour survives deleting its rule"


# -- the Planner API ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def fig3_planner() -> Planner:
    return Planner(facts=[GOLDEN / "fig3.lp"])


def test_plans_are_canonical_and_labelled(fig3_planner: Planner) -> None:
    plans = fig3_planner.plans(START, GOAL, 12)
    assert [p.sort_key() for p in plans] == sorted(p.sort_key() for p in plans)
    edges = fig3_planner.knowledge(GOAL).edges
    for plan in plans:
        assert (
            plan.states[0] == START and plan.states[-1] == GOAL and len(set(plan.states)) == len(plan.states)
        )
        for step in plan.steps:
            assert (step.action, step.assumed) == edges[(step.src, step.dst)]
        assert GOAL not in plan.states[:-1]


def test_order_does_not_depend_on_fact_order(tmp_path: Path) -> None:
    lines = (GOLDEN / "fig3.lp").read_text().splitlines()
    random.Random(3).shuffle(lines)
    (tmp_path / "shuffled.lp").write_text("\n".join(lines) + "\n")
    a = Planner(facts=[GOLDEN / "fig3.lp"]).plans(START, GOAL, 12)
    b = Planner(facts=[tmp_path / "shuffled.lp"]).plans(START, GOAL, 12)
    assert a == b and len(a) > 1


def test_depth_bounds_length_and_bad_queries(fig3_planner: Planner) -> None:
    all_plans = fig3_planner.plans(START, GOAL, 12)
    short = fig3_planner.plans(START, GOAL, 5)
    assert short == [p for p in all_plans if len(p) <= 5] and short
    assert fig3_planner.plans(GOAL, GOAL, 12) == []  # a simple path never returns to its start
    with pytest.raises(InputError, match="depth"):
        fig3_planner.plans(START, GOAL, 0)
    with pytest.raises(InputError, match="unknown state"):
        fig3_planner.plans("-180/zeroo", GOAL, 3)
    assert fig3_planner.plans("[-180/zero]", "[0/zero]", 12) == all_plans
    assert fig3_planner.plans("-180.0/0", "0.00/zero", 12) == all_plans  # number spellings, aliases


def test_multishot_update_equals_a_fresh_planner() -> None:
    space, model = cartpole_space(), cartpole_model()
    first, second = transition_table(FIG3[:-3]), transition_table(FIG3[-3:])
    planner = Planner()
    planner.add_facts(situation_facts(space, model, TransitionTable()))
    planner.update(first)
    before = planner.plans(START, GOAL, 12)
    planner.update(second)
    after = planner.plans(START, GOAL, 12)
    assert planner.timing.ground_s == 0.0  # nothing grounded again
    fresh = Planner()
    fresh.add_facts(situation_facts(space, model, first.merged(second)))
    assert after == fresh.plans(START, GOAL, 12) and len(after) > len(before)


def test_failures_update_refutes_a_hypothesis() -> None:
    planner = Planner(facts=[GOLDEN / "fig4.lp"])
    assert FIG4_FAILED in planner.knowledge(GOAL).edges
    failed = TransitionTable()
    failed.add_failure(*FIG4_FAILED)
    planner.update(failed)
    assert FIG4_FAILED in planner.knowledge(GOAL).refuted and FIG4_FAILED not in planner.knowledge(GOAL).edges
    with pytest.raises(InputError, match="unknown state"):
        planner.update(transition_table([("nowhere/zero", GOAL, "F:inc")]))


def test_bars_last_one_query(fig3_planner: Planner) -> None:
    free = fig3_planner.plans(START, GOAL, 12)
    barred = fig3_planner.plans(START, GOAL, 12, barred=[FIG3_FAILED])
    assert len(barred) < len(free)
    assert fig3_planner.plans(START, GOAL, 12) == free


def test_constants_choose_the_hypotheses(tmp_path: Path) -> None:
    none = Planner(facts=[GOLDEN / "fig3.lp"], constants={"hyp_scope": "none"}).knowledge(GOAL)
    everything = Planner(facts=[GOLDEN / "fig3.lp"], constants={"hyp_scope": "all"}).knowledge(GOAL)
    default = Planner(facts=[GOLDEN / "fig3.lp"]).knowledge(GOAL)
    assert none.assumed() == [] and set(default.assumed()) < set(everything.assumed())
    failed = TransitionTable()
    failed.add_failure(*FIG3_FAILED, count=2)
    failed.save_facts(tmp_path / "failed.lp")  # persistent evidence only, no bar
    facts = [GOLDEN / "fig3.lp", tmp_path / "failed.lp"]
    assert FIG3_FAILED in Planner(facts=facts).knowledge(GOAL).edges  # kept by default
    dropped = Planner(facts=facts, constants={"failed_observed": "drop"}).knowledge(GOAL)
    assert FIG3_FAILED not in dropped.edges


def test_choose_plan_is_uniform_and_seeded(fig3_planner: Planner) -> None:
    plans = fig3_planner.plans(START, GOAL, 12)
    draws = [choose_plan(plans, rng) for rng in [np.random.default_rng(7)] for _ in range(3000)]
    again = [choose_plan(plans, rng) for rng in [np.random.default_rng(7)] for _ in range(3000)]
    assert draws == again
    counts = np.array([sum(d is p for d in draws) for p in plans])
    expected = len(draws) / len(plans)
    assert ((counts - expected) ** 2 / expected).sum() < 25  # chi-square, 5 dof: p < 1e-4 if uniform


def test_max_plans_truncates(fig3_planner: Planner) -> None:
    plans = fig3_planner.plans(START, GOAL, 12, max_plans=2)
    assert len(plans) == 2 and fig3_planner.timing.truncated


def test_bad_rules_and_facts(tmp_path: Path) -> None:
    bad = _mutated_rules(tmp_path, "plan.lp", "#show move/3.", "#show move/3\nbroken(.")
    with pytest.raises(InputError, match=r"plan\.lp:\d+"):
        Planner(bad, facts=[GOLDEN / "fig3.lp"]).plans(START, GOAL, 3)
    with pytest.raises(InputError, match="not found"):
        Planner(facts=[tmp_path / "missing.lp"]).states()
    with pytest.raises(InputError):
        Planner(tmp_path / "nowhere")


def test_write_situation_is_self_contained(tmp_path: Path) -> None:
    path = write_situation(
        tmp_path / "transitions.lp", cartpole_space(), cartpole_model(), transition_table(FIG3)
    )
    planner = Planner(facts=[path])
    assert len(planner.states()) == 24
    assert planner.plans(START, GOAL, 12) == Planner(facts=[GOLDEN / "fig3.lp"]).plans(START, GOAL, 12)
    variables, values = planner.layout()
    assert variables == ["theta", "theta_dot"] and values["theta_dot"] == ["neg", "zero", "pos"]


# -- property: the plan set is every simple path, found independently ---------------------------------
@pytest.fixture(scope="module")
def plan_only_rules(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("plan_only")
    shutil.copy(shipped_rules_dir() / "plan.lp", folder / "plan.lp")
    return folder


@st.composite
def graphs(draw: st.DrawFn) -> tuple[list[str], set[tuple[str, str]], str, str, int]:
    n = draw(st.integers(2, 7))
    nodes = [f"n{i}" for i in range(n)]
    pairs = [(a, b) for a, b in itertools.product(nodes, nodes) if a != b]
    edges = set(draw(st.lists(st.sampled_from(pairs), max_size=len(pairs))))
    return nodes, edges, draw(st.sampled_from(nodes)), draw(st.sampled_from(nodes)), draw(st.integers(1, 6))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(graphs())
def test_plans_are_all_simple_paths(plan_only_rules: Path, graph: tuple) -> None:
    nodes, edges, init, goal, depth = graph
    planner = Planner(plan_only_rules)
    facts = [f'state("{s}").' for s in nodes] + [f'edge("{a}","{b}").' for a, b in sorted(edges)]
    planner.add_facts("\n".join(facts))
    plans = planner.plans(init, goal, depth)
    assert [p.states for p in plans] == _bfs_paths(edges, init, goal, depth)


@settings(max_examples=12, deadline=None)
@given(st.lists(st.lists(st.integers(0, 10_000), max_size=8), min_size=1, max_size=3), st.integers(3, 9))
def test_incremental_updates_match_bfs_over_the_derived_edges(batches: list[list[int]], depth: int) -> None:
    """Random observations arriving in batches (multi-shot) against BFS over the rules' edges."""
    space = cartpole_space()
    names = [s.name for s in space.states()]
    planner = Planner()
    planner.add_facts(situation_facts(space, cartpole_model(), TransitionTable()))
    for batch in batches:
        table = TransitionTable()
        for k in batch:
            src, dst = names[k % 24], names[(k // 24) % 24]
            if src != dst:
                table.add(src, dst, Action.parse("F:std"))
        planner.update(table)
        plans = planner.plans(START, GOAL, depth)
        edges = set(planner.knowledge(GOAL).edges)
        assert [p.states for p in plans] == _bfs_paths(edges, START, GOAL, depth)
        assert all(isinstance(p, Plan) for p in plans)


def test_discontinuous_update_is_rejected() -> None:
    planner = Planner(facts=[GOLDEN / "fig3.lp"])
    planner.plans(START, GOAL, 3)
    planner.update(transition_table([(START, GOAL, "F:std"), ("-180/pos", "-180/neg", "F:std")]))
    rejected = planner.knowledge(GOAL).rejected
    assert (START, GOAL) in rejected and ("-180/pos", "-180/neg") in rejected  # leaps over a value
    assert planner.plans(START, GOAL, 1) == []


def test_cached_plans_answer_from_memory_until_cleared(fig3_planner: Planner) -> None:
    from qreason.plannercache import CachedPlans

    calls = []

    class Counting:
        def plans(self, init, goal, depth, *, barred=()):
            calls.append((init, goal, depth, tuple(barred)))
            return fig3_planner.plans(init, goal, depth, barred=barred)

    cache = CachedPlans(Counting())  # type: ignore[arg-type]
    first = cache.plans(START, GOAL, 12)
    assert first and cache.plans(START, GOAL, 12) is first and len(calls) == 1
    step = first[0].steps[0]
    cache.plans(START, GOAL, 12, barred=[(step.src, step.dst)])
    assert len(calls) == 2
    cache.clear()
    cache.plans(START, GOAL, 12)
    assert len(calls) == 3


def test_a_depth_beyond_the_states_is_capped(fig3_planner: Planner) -> None:
    n = len(fig3_planner.states())
    every = fig3_planner.plans(START, GOAL, n - 1)
    huge = fig3_planner.plans(START, GOAL, 100_000)
    assert [p.states for p in huge] == [p.states for p in every] and every
    assert max(len(p) for p in huge) <= n - 1
