"""Benchmark of the ASP planner: ground + solve, multi-shot re-planning, growth with depth and size.

Prints markdown tables:

1. all plans up to depth 12 from ``-180/zero`` to ``0/zero`` on the cart-pole's 24 states and on
   a 3x finer space (theta landmarks every 30 deg: 72 states), for two transition sets: what 30
   simulated episodes of random exploration observed, and every transition the physics rules
   allow (the dense upper bound of "every transition observed"). "cold" is a fresh Planner
   (load the rules, ground, solve); "re-plan" adds the last episode's facts to a planner that
   already planned (multi-shot: externals only, nothing grounded again) and plans again;
2. how plans and time grow with the depth d = 4..20.

Run from the repository root::

    /work/venv/bin/python examples/bench_planner.py           # about a minute
    /work/venv/bin/python examples/bench_planner.py --quick   # a smoke run
    python examples/bench_planner.py --domain cartpole-track --seeds 3 --episodes 60  # a learned space
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from qreason.abstraction import abstract_trace  # noqa: E402
from qreason.planner import Planner  # noqa: E402
from qreason.situation import situation_facts  # noqa: E402
from qreason.statespace import StateSpace  # noqa: E402
from qreason.transitions import Action, TransitionTable  # noqa: E402
from sim.cartpole import CartPole  # noqa: E402
from tests.domains import cartpole_domain, cartpole_model  # noqa: E402

START, GOAL = "-180/zero", "0/zero"
MAX_PLANS = 60_000  # a cell stops enumerating here
CELL_BUDGET_S = 12.0  # the depth sweep stops growing d once a cell took longer


def episodes(space: StateSpace, n: int, seed: int) -> tuple[StateSpace, list[TransitionTable]]:
    """``n`` episodes of random forces (held 20-500 ms) from the initial state, one table each."""
    rng, pole, domain = np.random.default_rng(seed), CartPole(), cartpole_domain()
    traces = []
    for _ in range(n):
        forces, t = np.empty(300), 0
        while t < 300:
            hold = max(1, round(rng.uniform(0.02, 0.5) / domain.dt_s))
            forces[t : t + hold] = rng.uniform(-100, 100)
            t += hold
        traces.append((pole.rollout(forces)[:, 2:4], forces))
        space = space.discover_circular(traces[-1][0])
    tables = []
    for trace, forces in traces:
        table = TransitionTable()
        table.add_steps(abstract_trace(space, trace, domain.dt_s, forces[:, None], domain.controls))
        tables.append(table)
    return space, tables


def allowed(space: StateSpace) -> list[tuple[str, str]]:
    """Every transition the physics rules allow (``cand/2``)."""
    planner = Planner()
    planner.add_facts(situation_facts(space, cartpole_model(), TransitionTable()))
    return [(s.arguments[0].string, s.arguments[1].string) for s in planner.facts_of("cand", 2)]


def split_allowed(space: StateSpace, seed: int) -> list[TransitionTable]:
    """The allowed transitions as 30 'episodes' (random disjoint parts)."""
    pairs = allowed(space)
    order = np.random.default_rng(seed).permutation(len(pairs))
    tables = [TransitionTable() for _ in range(30)]
    for i, k in enumerate(order):
        tables[i % 30].add(*pairs[k], Action.parse("F:std"))
    return tables


def planner_for(space: StateSpace, tables: list[TransitionTable]) -> Planner:
    planner = Planner()
    planner.add_facts(situation_facts(space, cartpole_model(), TransitionTable()))
    for table in tables:
        planner.update(table)
    return planner


def cold(space: StateSpace, tables: list[TransitionTable], depth: int, repeats: int) -> tuple[str, int, bool]:
    """Best / median ms of a fresh planner's first query (load + ground + solve), the plan count."""
    text = situation_facts(space, cartpole_model(), merge(tables))
    times, cpu = [], []
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        planner = Planner()
        planner.add_facts(text)
        plans = planner.plans(START, GOAL, depth, max_plans=MAX_PLANS)
        times.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    return _ms(times, cpu), len(plans), planner.timing.truncated


def replan(space: StateSpace, tables: list[TransitionTable], depth: int, repeats: int) -> str:
    """Best / median ms of update(last episode) + plans() on a planner that planned before it."""
    times, cpu = [], []
    for _ in range(repeats):
        planner = planner_for(space, tables[:-1])
        planner.plans(START, GOAL, depth, max_plans=MAX_PLANS)
        start, start_cpu = time.perf_counter(), time.process_time()
        planner.update(tables[-1])
        planner.plans(START, GOAL, depth, max_plans=MAX_PLANS)
        times.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    return _ms(times, cpu)


def _ms(times: list[float], cpu: list[float]) -> str:
    """``wall best / wall median (CPU best) ms``."""
    return f"{1e3 * min(times):.1f} / {1e3 * statistics.median(times):.1f} ({1e3 * min(cpu):.1f}) ms"


def n_small(space: StateSpace, tables: list[TransitionTable]) -> bool:
    """Whether a depth-12 query is cheap enough to repeat (under 5000 plans)."""
    planner = planner_for(space, tables)
    planner.plans(START, GOAL, 12, max_plans=5_000)
    return not planner.timing.truncated


def merge(tables: list[TransitionTable]) -> TransitionTable:
    out = TransitionTable()
    for table in tables:
        out.update(table)
    return out


def learned(domain: str, seeds: range, episodes: int, repeats: int) -> None:
    """The planner on the space a run learned: per seed, after ``episodes`` episodes of ``qreason train``,
    its states, observed transitions, usable edges, the plans from the initial state to the goal at
    the run's depth, a fresh planner's first query and a re-plan after the last episode's facts."""
    from qreason.assembly import make_planner
    from qreason.domains import get_task
    from qreason.goal import goal_states
    from qreason.learner import Learner, LearnerSettings

    print(f"## The planner on the space a `{domain}` run learned ({episodes} episodes; times: wall best / "
          f"median of {repeats} (CPU best))\n")
    print("| seed | planned variables | states | observed transitions | usable edges (with assumed) | plans (d) | "
          "cold: load + ground + solve | re-plan after the last episode (multi-shot) |")
    print("|---|---|---|---|---|---|---|---|")
    for seed in seeds:
        learner = Learner(get_task(domain), LearnerSettings(seed=seed))
        for _ in range(episodes):
            learner.run_episode()
        space, model, settings = learner.space, learner.model, learner.settings
        assert space is not None
        domain_ = learner.task.domain
        start = space.locate([domain_.initial[n] for n in space.names]).name
        goal = goal_states(space, domain_)
        depth = settings.execution.depth
        observed = TransitionTable(observed={p: dict(a) for p, a in learner.transitions.observed.items()})
        before = TransitionTable(observed={p: dict(a) for p, a in observed.observed.items()
                                           if p not in _last_pairs(learner)})
        times, cpu, n = [], [], 0
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            n = len(make_planner(settings, space, model, observed).plans(start, goal, depth))
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        re_times, re_cpu = [], []
        for _ in range(repeats):
            planner = make_planner(settings, space, model, before)
            planner.plans(start, goal, depth)
            t0, c0 = time.perf_counter(), time.process_time()
            planner.update(observed)
            planner.plans(start, goal, depth)
            re_times.append(time.perf_counter() - t0)
            re_cpu.append(time.process_time() - c0)
        edges = len(make_planner(settings, space, model, observed).knowledge(goal).edges)
        planned = ", ".join(space.planned or space.names)
        print(f"| {seed} | {planned} | {len(space.states())} | {len(observed.observed)} | {edges} | {n} ({depth}) | "
              f"{_ms(times, cpu)} | {_ms(re_times, re_cpu)} |")


def _last_pairs(learner: object) -> set[tuple[str, str]]:
    """The transitions only the run's last episode observed."""
    space, trace = learner.space, learner.traces[-1]  # type: ignore[attr-defined]
    domain = learner.task.domain  # type: ignore[attr-defined]
    last = TransitionTable()
    last.add_steps(abstract_trace(space, trace.observations, domain.dt_s, trace.controls, domain.controls))
    earlier = TransitionTable()
    for t in learner.traces[:-1]:  # type: ignore[attr-defined]
        earlier.add_steps(abstract_trace(space, t.observations, domain.dt_s, t.controls, domain.controls))
    return set(last.observed) - set(earlier.observed)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats and depths")
    parser.add_argument("--domain", help="instead: the planner on the space a run of this shipped domain learned")
    parser.add_argument("--seeds", type=int, default=3, help="with --domain: runs (3)")
    parser.add_argument("--seed-start", type=int, default=0, help="with --domain: the first seed (0)")
    parser.add_argument("--episodes", type=int, default=60, help="with --domain: episodes per run (60)")
    args = parser.parse_args()
    repeats = 2 if args.quick else 7
    if args.domain is not None:
        if args.seeds < 1 or args.episodes < 4 or args.seed_start < 0:
            parser.error("--seeds >= 1, --episodes >= 4 and --seed-start >= 0")
        learned(args.domain, range(args.seed_start, args.seed_start + args.seeds), args.episodes, repeats)
        return
    depths = [4, 8, 12] if args.quick else list(range(4, 21, 2))

    base = StateSpace.from_domain(cartpole_domain(), cartpole_model())
    start = time.perf_counter()
    space24, explored24 = episodes(base, 30, seed=0)
    abstraction_s = time.perf_counter() - start
    finer = space24
    for deg in (-150, -120, -60, -30, 30, 60, 120, 150):
        finer = finer.with_landmark("theta", math.radians(deg))
    explored72 = episodes(finer, 30, seed=0)[1]  # the same episodes, abstracted into the finer space
    cases = {
        ("24", "explored"): (space24, explored24),
        ("24", "all allowed"): (space24, split_allowed(space24, 1)),
        ("72", "explored"): (finer, explored72),
        ("72", "all allowed"): (finer, split_allowed(finer, 1)),
    }

    print(f"clingo planner benchmark (one thread; {'quick' if args.quick else 'full'} run)\n")
    print(f"30 simulated episodes abstracted in {abstraction_s:.2f} s (sub-step interpolation included)\n")
    print("## All plans up to depth 12, -180/zero to 0/zero\n")
    print(f"Times: wall-clock best / median of {repeats} runs, and in brackets the best CPU time of the")
    print("process (one thread: what the wall clock reads on an idle machine).\n")
    head = ["states", "observed transitions", "usable edges (with assumed)", "plans",
            "cold: load + ground + solve", "re-plan after one more episode (multi-shot)"]  # fmt: skip
    print("| " + " | ".join(head) + " |")
    print("|---|---|---|---|---|---|")
    for (size, kind), (space, tables) in cases.items():
        ms, n, cut = cold(space, tables, 12, repeats if n_small(space, tables) else 1)
        re_ms = replan(space, tables, 12, repeats) if n < 5_000 else "-"
        edges = len(planner_for(space, tables).knowledge(GOAL).edges)
        plans = f">{n}" if cut else str(n)
        print(f"| {size} | {kind}: {len(merge(tables))} | {edges} | {plans} | {ms} | {re_ms} |")

    print("\n## Growth with the depth d (one plans() call on a planner that already answered smaller d)\n")
    print("| d | " + " | ".join(f"{s} states, {k}: plans / ms" for s, k in cases) + " |")
    print("|---|" + "---|" * len(cases))
    stopped = dict.fromkeys(cases, False)
    planners = {key: planner_for(*value) for key, value in cases.items()}
    for depth in depths:
        cells = []
        for key, planner in planners.items():
            if stopped[key]:
                cells.append("-")
                continue
            start = time.perf_counter()
            plans = planner.plans(START, GOAL, depth, max_plans=MAX_PLANS)
            took = time.perf_counter() - start
            count = f">{len(plans)}" if planner.timing.truncated else str(len(plans))
            cells.append(f"{count} / {1e3 * took:.1f}" if took < 10 else f"{count} / {took:.1f} s")
            stopped[key] = took > CELL_BUDGET_S or planner.timing.truncated
        print(f"| {depth} | " + " | ".join(cells) + " |")
    print(f"\n('-': not run, the previous depth took over {CELL_BUDGET_S:.0f} s or hit {MAX_PLANS} plans)")


if __name__ == "__main__":
    main()
