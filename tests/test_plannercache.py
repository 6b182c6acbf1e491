"""The loop's planner kept across a moved landmark (qreason.plannercache) and the batched abstraction."""

from __future__ import annotations

import json
import math
import re
import shutil
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest

import qreason.plannercache as plannercache
from qreason.abstraction import abstract_trace, abstract_traces
from qreason.assembly import make_planner
from qreason.domains import get_task
from qreason.errors import InputError
from qreason.learner import Learner, LearnerSettings
from qreason.planner import Planner
from qreason.plannercache import KeptPlanner, RelabelledPlanner, relabelling
from qreason.plans import Plan, PlanStep
from qreason.situation import situation_facts
from qreason.statespace import StateSpace
from qreason.transitions import TransitionTable


@pytest.fixture(scope="module")
def tuned() -> Learner:
    """A cart-pole learner just past its switching landmark's discovery (seed 0, 6 episodes)."""
    learner = Learner(get_task("cartpole"), LearnerSettings(seed=0))
    while not learner.switches:
        learner.run_episode()
        assert learner.episode < 20, "no switching landmark discovered"
    return learner


def _moved(learner: Learner, by_rad: float) -> StateSpace:
    """The learner's space with its switching landmark moved by ``by_rad``."""
    sw = learner.switches[0]
    assert learner.model is not None
    base = StateSpace.from_domain(learner.task.domain, learner.model, circular=learner._circular,
                                  planned=learner.space.planned if learner.space else None)
    return base.with_landmark(sw.variable, sw.value + by_rad)


def _observed(learner: Learner, space: StateSpace) -> TransitionTable:
    table = TransitionTable()
    controls = list(learner.task.domain.controls)
    for t in learner.traces:
        table.add_steps(abstract_trace(space, t.observations, learner.task.domain.dt_s, t.controls, controls))
    return table


def test_relabelling_maps_the_moved_landmark_and_nothing_else(tuned: Learner) -> None:
    old, new = _moved(tuned, 0.0), _moved(tuned, math.radians(0.5))
    names = relabelling(old, new, tuned.model)
    assert names is not None and set(names) == {s.name for s in new.states()}
    assert set(names.values()) == {s.name for s in old.states()}
    renamed = {a: b for a, b in names.items() if a != b}
    moved = [v for v in new.space(tuned.switches[0].variable).values() if v.label not in
             {u.label for u in old.space(tuned.switches[0].variable).values()}]
    assert len(moved) == 3  # the landmark and the intervals on its two sides
    labels = {v.label for v in moved}
    assert all(set(a.split("/")) & labels for a in renamed)  # only states on the moved values are renamed
    assert len(renamed) == 3 * len(new.space(new.names[1]).values())
    assert relabelling(old, old, tuned.model) == {s.name: s.name for s in old.states()}


def test_relabelling_refuses_a_different_space(tuned: Learner) -> None:
    old = _moved(tuned, 0.0)
    sw = tuned.switches[0]
    crossed = _moved(tuned, -sw.value - math.radians(10.0) if sw.value > 0 else -sw.value + math.radians(10.0))
    assert relabelling(old, crossed, tuned.model) is None  # past 0 deg: other regions, other signs
    more = old.with_landmark(sw.variable, sw.value + math.radians(3.0))
    assert relabelling(old, more, tuned.model) is None  # one value more


def _reordering(learner: Learner) -> float:
    """A move of the switching landmark, between the same neighbours, after which its names sort elsewhere."""
    sw = learner.switches[0]
    old = _moved(learner, 0.0)
    marks = sorted(old.space(sw.variable).landmarks)
    k = min(range(len(marks)), key=lambda i: abs(marks[i] - sw.value))
    for frac in np.linspace(0.05, 0.95, 19):
        by = marks[k - 1] + frac * (marks[k + 1] - marks[k - 1]) - sw.value
        names = relabelling(old, _moved(learner, by), learner.model)
        if names is not None and [names[n] for n in sorted(names)] != sorted(names.values()):
            return float(by)
    raise AssertionError("no move between the neighbours reorders the names")


@pytest.mark.parametrize("where", ["near", "reordered"])
def test_relabelled_planner_answers_as_a_planner_grounded_afresh(tuned: Learner, where: str) -> None:
    by = math.radians(0.7) if where == "near" else _reordering(tuned)
    old, new = _moved(tuned, 0.0), _moved(tuned, by)
    names = relabelling(old, new, tuned.model)
    assert names is not None
    base = make_planner(tuned.settings, old, tuned.model, TransitionTable())
    base.set_seen(_observed(tuned, old).observed)
    relabelled = RelabelledPlanner(base, names)
    table = _observed(tuned, new)
    relabelled.set_seen(table.observed)
    fresh = make_planner(tuned.settings, new, tuned.model, table)
    goal = new.locate([0.0, 0.0]).name
    known, expected = relabelled.knowledge(goal), fresh.knowledge(goal)
    assert known == expected and list(known.edges) == list(expected.edges)  # the same order too
    starts = [new.locate([-math.pi, 0.0]).name, *sorted({s for s, _ in table.observed})[:6]]
    some_bar = sorted(table.observed)[:2]
    for init in starts:
        for barred in ([], some_bar):
            assert relabelled.plans(init, goal, 8, barred=barred) == fresh.plans(init, goal, 8, barred=barred)
    assert any(len(relabelled.plans(init, goal, 8)) > 1 for init in starts)


def test_set_seen_unsees_and_refuses_observed_facts(tuned: Learner) -> None:
    space = tuned.space
    assert space is not None
    table = _observed(tuned, space)
    goal = space.locate([0.0, 0.0]).name
    planner = make_planner(tuned.settings, space, tuned.model, TransitionTable())
    planner.set_seen(table.observed)
    everything = planner.knowledge(goal).edges
    pair = next(p for p, (_, hyp) in everything.items() if not hyp)
    planner.set_seen(set(table.observed) - {pair})
    assert pair not in planner.knowledge(goal).edges or planner.knowledge(goal).edges[pair][1]
    planner.set_seen(table.observed)
    assert planner.knowledge(goal).edges == everything
    with_facts = make_planner(tuned.settings, space, tuned.model, table)
    with pytest.raises(RuntimeError, match="cannot be unseen"):
        with_facts.set_seen(set(table.observed) - {pair})


def test_kept_planner_grounds_only_for_a_different_space(tuned: Learner) -> None:
    kept = KeptPlanner(lambda space, model, observed: make_planner(tuned.settings, space, model, observed))
    old = _moved(tuned, 0.0)
    kept.plans_for(old, tuned.model, _observed(tuned, old).observed)
    goal = old.locate([0.0, 0.0]).name
    for k in (1, 2):  # moved twice: a relabelled planner relabelled again
        new = _moved(tuned, math.radians(0.3 * k))
        table = _observed(tuned, new)
        plans = kept.plans_for(new, tuned.model, table.observed)
        fresh = make_planner(tuned.settings, new, tuned.model, table)
        assert isinstance(plans.planner, RelabelledPlanner)
        assert plans.planner.knowledge(goal) == fresh.knowledge(goal)
        init = new.locate([-math.pi, 0.0]).name
        assert plans.plans(init, goal, 10) == fresh.plans(init, goal, 10)
        assert kept.grounded_for(new, tuned.model, table.observed).knowledge(goal) == fresh.knowledge(goal)
    assert (kept.grounded, kept.relabelled) == (1, 2)
    more = old.with_landmark(tuned.switches[0].variable, tuned.switches[0].value + math.radians(3.0))
    assert isinstance(kept.plans_for(more, tuned.model, _observed(tuned, more).observed).planner, Planner)
    assert (kept.grounded, kept.relabelled) == (2, 2)


def test_a_run_plans_the_same_without_the_relabelling(monkeypatch: pytest.MonkeyPatch) -> None:
    def run() -> tuple[list[dict], int]:
        learner = Learner(get_task("cartpole"), LearnerSettings(seed=4))
        out = [asdict(learner.run_episode()) for _ in range(12)]
        for s in out:
            s.pop("wall_time_s")
        return out, learner._planners.relabelled

    kept, relabelled = run()
    assert relabelled >= 3  # the tuning episodes moved the landmark
    monkeypatch.setattr(plannercache, "relabelling", lambda old, new, model: None)
    fresh, none = run()
    assert none == 0 and fresh == kept


def test_abstract_traces_equals_one_trace_at_a_time(tuned: Learner) -> None:
    space, controls = tuned.space, list(tuned.task.domain.controls)
    assert space is not None
    rng = np.random.default_rng(3)
    batch = [(t.observations, 0.02, t.controls) for t in tuned.traces[:4]]
    batch.append((tuned.traces[0].observations[:1], 0.02, None))  # one sample: no step
    batch.append((tuned.traces[1].observations[::3], 0.06, None))  # another step time, no controls
    noisy = tuned.traces[2].observations + rng.normal(0.0, 0.05, tuned.traces[2].observations.shape)
    batch.append((noisy, 0.02, tuned.traces[2].controls))
    one = [abstract_trace(space, obs, dt, ctl, controls if ctl is not None else ()) for obs, dt, ctl in batch]
    assert abstract_traces(space, [(o, d, c) for o, d, c in batch[:4]], controls) == one[:4]
    for b, expected in zip(batch[4:], one[4:], strict=True):
        assert abstract_traces(space, [b], controls if b[2] is not None else ()) == [expected]
    assert one[4] == [] and all(one[k] for k in (0, 5, 6))


def test_relabelled_planner_sorts_in_the_new_names(tuned: Learner) -> None:
    """Any renaming (here the states shuffled) answers as a planner grounded on the renamed facts, order included."""
    space = tuned.space
    assert space is not None
    table = _observed(tuned, space)
    states = sorted(s.name for s in space.states())
    shuffled = dict(zip(states, np.random.default_rng(5).permutation(states).tolist(), strict=True))
    text = re.sub(r'"([^"]*)"', lambda m: f'"{shuffled.get(m.group(1), m.group(1))}"',
                  situation_facts(space, tuned.model, table))
    fresh, base = Planner(constants={"hyp_scope": "all"}), Planner(constants={"hyp_scope": "all"})  # many plans
    fresh.add_facts(text)
    base.add_facts(situation_facts(space, tuned.model, TransitionTable()))
    base.set_seen(table.observed)
    relabelled = RelabelledPlanner(base, {new: old for old, new in shuffled.items()})
    goal = shuffled[space.locate([0.0, 0.0]).name]
    reordered = 0
    for init in sorted(shuffled.values())[::4]:
        plans = relabelled.plans(init, goal, 6)
        assert plans == fresh.plans(init, goal, 6)
        up = [Plan(tuple(PlanStep(shuffled[s.src], shuffled[s.dst], s.action, s.assumed) for s in p.steps))
              for p in base.plans({v: k for k, v in shuffled.items()}[init], space.locate([0.0, 0.0]).name, 6)]
        reordered += up != plans
    assert reordered  # the base planner's order is not the new names' order: the answers were sorted again
    known = relabelled.knowledge(goal)
    assert list(known.edges.items()) == list(fresh.knowledge(goal).edges.items())


def test_abstract_traces_in_chunks_equals_one_array(tuned: Learner, monkeypatch: pytest.MonkeyPatch) -> None:
    import qreason.abstraction as abstraction

    space, controls = tuned.space, list(tuned.task.domain.controls)
    assert space is not None
    batch = [(t.observations, 0.02, t.controls) for t in tuned.traces]
    whole = abstract_traces(space, batch, controls)
    chunks = []
    real = abstraction._abstract_chunk
    monkeypatch.setattr(abstraction, "CHUNK_STEPS", 450)  # a chunk ends after the second trace of 299 steps
    monkeypatch.setattr(abstraction, "_abstract_chunk", lambda *a: chunks.append(len(a[1])) or real(*a))
    assert abstract_traces(space, batch, controls) == whole
    assert sum(chunks) == len(batch) and len(chunks) == -(-len(batch) // 2)


def _synthetic() -> list[tuple[StateSpace, list[tuple[np.ndarray, float, np.ndarray | None]]]]:
    """Seeded random traces over two spaces (the inputs of ``tests/golden/abstraction.json``)."""
    from qreason.domain import Domain, Variable

    cart = get_task("cartpole").domain
    s1 = (StateSpace.from_domain(cart).with_circular(["theta"]).with_landmark("theta", math.radians(-93.2))
          .with_landmark("theta", math.radians(146.0)))
    d = Domain((Variable("x", "m", -1.0, 1.0, band=0.01), Variable("x_dot", "m/s", band=0.1)),
               (("x", "x_dot"),), initial={"x": 0.0}, goal={"x": 0.5})
    s2 = StateSpace.from_domain(d).with_landmark("x", -0.4)
    rng = np.random.default_rng(2024)
    out = []
    for space, scale, span in ((s1, (0.15, 0.6), math.pi), (s2, (0.05, 0.4), 1.0)):
        traces = []
        for k in range(6):
            n = int(rng.integers(1, 120)) if k else 1
            x = np.cumsum(rng.normal(0, scale[0], n)) + rng.uniform(-span, span)
            x = (x + span) % (2 * span) - span if space is s1 else np.clip(x, -1.0, 1.0)
            if space is s2 and n > 5:
                x[n // 2] = -x[n // 2 - 1]  # a jump across the range: the trace breaks there
            v = rng.normal(0, scale[1], n)
            ctl = rng.uniform(-100, 100, (n, 1)) if k % 2 else None
            traces.append((np.stack([x, v], axis=1), float(rng.choice([0.02, 0.05])), ctl))
        out.append((space, traces))
    return out


def test_abstraction_matches_the_golden_transitions() -> None:
    """The batched abstraction makes the transitions the one-trace abstraction made (golden, all at once too)."""
    golden = json.loads((Path(__file__).parent / "golden" / "abstraction.json").read_text())
    controls = list(get_task("cartpole").domain.controls)
    for (space, traces), expected in zip(_synthetic(), golden, strict=True):
        for (obs, dt, ctl), want in zip(traces, expected, strict=True):
            got = abstract_trace(space, obs, dt, ctl, controls if ctl is not None else ())
            assert [[a, b, str(act)] for a, b, act in got] == want
        with_controls = [(o, d, c) for o, d, c in traces if c is not None]
        batch = abstract_traces(space, with_controls, controls)
        assert [[[a, b, str(act)] for a, b, act in t] for t in batch] == [
            w for (_, _, c), w in zip(traces, expected, strict=True) if c is not None]
    assert sum(len(t) for g in golden for t in g) > 500


def test_edited_rules_plan_with_their_observed_facts(tmp_path: Path) -> None:
    """With edited rules the loop's planner is loaded with observed/4 (the rules may read counts): no relabelling."""
    from qreason.rules import rule_files

    rules = tmp_path / "rules"
    rules.mkdir()
    for f in rule_files(None):
        shutil.copy(f, rules / f.name)
    evidence = rules / "evidence.lp"
    text = evidence.read_text()
    assert "seen(S,T) :- observed(S,T,_,N), N > 0." in text
    evidence.write_text(text.replace("observed(S,T,_,N), N > 0.", "observed(S,T,_,N), N > 3."))
    learner = Learner(get_task("cartpole"), LearnerSettings(seed=0, rules_dir=str(rules)))
    for _ in range(10):
        learner.run_episode()
    assert learner._planners.relabelled == 0 and not learner._planners.relabel
    space = learner.space
    assert space is not None
    goal = space.locate([0.0, 0.0]).name
    loop = learner._plans_source().planner
    fresh = make_planner(learner.settings, space, learner.model,
                         TransitionTable(observed={p: dict(a) for p, a in learner.transitions.observed.items()}))
    assert loop.knowledge(goal) == fresh.knowledge(goal)
    rare = [p for p, a in learner.transitions.observed.items() if sum(a.values()) <= 3]
    assert rare and not set(rare) & set(fresh.knowledge(goal).edges)  # the edit is in force


def test_relabelled_planner_reads_names_leniently(tuned: Learner) -> None:
    old, new = _moved(tuned, 0.0), _moved(tuned, math.radians(0.7))
    names = relabelling(old, new, tuned.model)
    assert names is not None
    base = make_planner(tuned.settings, old, tuned.model, TransitionTable())
    relabelled = RelabelledPlanner(base, names)
    table = _observed(tuned, new)
    relabelled.set_seen(table.observed)
    init, goal = new.locate([-math.pi, 0.0]).name, new.locate([0.0, 0.0]).name
    lenient = "[" + init.replace("zero", "0").replace("-180", "-180.00") + "]"
    assert relabelled.plans(lenient, goal, 8) == relabelled.plans(init, goal, 8)
    assert relabelled.plans(init, goal, 8, barred=[("nowhere", "nothing")]) == relabelled.plans(init, goal, 8)
    with pytest.raises(InputError, match="unknown state"):
        relabelled.plans("nowhere/zero", goal, 8)


def test_a_finished_learner_is_freed_without_the_cycle_collector() -> None:
    """The kept planner holds no reference back to its learner: a run's clingo controls go with it."""
    import gc
    import weakref

    learner = Learner(get_task("cartpole"), LearnerSettings(seed=1))
    for _ in range(5):
        learner.run_episode()
    ref = weakref.ref(learner)
    enabled = gc.isenabled()
    gc.disable()
    try:
        del learner
        assert ref() is None
    finally:
        if enabled:
            gc.enable()
