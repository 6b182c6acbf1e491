"""Benchmark of the cart-pole on a finite track (several state variables): seeds x episodes, a Markdown table.

Run: ``python examples/bench_track.py --domain cartpole-track --seeds 20 --episodes 60 --seed-start 100 --jobs 2``
(``--quick`` for CI: 1 seed, 12 episodes).

Each run learns the domain from scratch (``qreason train --domain NAME``). Columns: runs in which
no episode after the experimentation left the track (terminated); runs that reached success (the
domain's ``[success]``: pole within 10 deg and cart within 0.5 m of the centre over the last 2 s,
never off the track) by episode 10; first success (median / worst); the mean episode reward of the
late episodes (the second half: 31-60 of 60) and the share of them that succeeded; the median
largest ``|x|`` over the last 2 s of the late episodes; the median CPU time of a planned episode
(one process per run, one BLAS thread); the wall time of a whole run.
"""

from __future__ import annotations

import argparse
import statistics
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np


def run_one(domain: str, seed: int, episodes: int) -> dict:
    """One run from scratch, on one BLAS thread (as ``qreason bench`` runs its jobs); what the table needs of it."""
    from threadpoolctl import threadpool_limits

    from qreason.description import domain_settings
    from qreason.domains import get_task
    from qreason.learner import Learner, LearnerSettings

    task = get_task(domain)
    learner = Learner(task, domain_settings(task, LearnerSettings(seed=seed)))
    start = time.perf_counter()
    rewards, success, ended, cpu, end_x = [], [], [], [], []
    names = task.domain.names
    with threadpool_limits(limits=1):
        for _ in range(episodes):
            t0 = time.process_time()
            s = learner.run_episode()
            if s.kind == "planned":
                cpu.append(time.process_time() - t0)
            rewards.append(s.reward)
            success.append(s.balanced)
            ended.append(s.terminated and s.kind == "planned")
            measured = learner.traces[-1].measured
            end_x.append(float(np.abs(measured[-task.success_steps:, names.index("x")]).max()))
    return {"seed": seed, "rewards": rewards, "success": success, "ended": ended, "cpu_s": cpu, "end_x": end_x,
            "experiments": learner.experiment_episodes, "wall_s": time.perf_counter() - start}


def table(domain: str, runs: list[dict], episodes: int) -> str:
    """The Markdown table of one domain's runs."""
    late = slice(episodes // 2, episodes)
    firsts = [next((i + 1 for i, ok in enumerate(r["success"]) if ok), None) for r in runs]
    known = [f for f in firsts if f is not None]
    first = f"{statistics.median(known):g} / {'never' if None in firsts else max(known)}" if known else "never"
    on_track = sum(not any(r["ended"]) for r in runs)
    by_10 = sum(f is not None and f <= 10 for f in firsts)
    late_reward = statistics.mean(statistics.mean(r["rewards"][late]) for r in runs)
    late_success = statistics.mean(statistics.mean(r["success"][late]) for r in runs)
    end_x = statistics.median(x for r in runs for x in r["end_x"][late])
    cpu = statistics.median(c for r in runs for c in r["cpu_s"]) * 1000
    wall = statistics.mean(r["wall_s"] for r in runs)
    head = ("| domain | seeds | never off the track after the experiments | success by episode 10 | first success "
            f"(median / worst) | late mean reward ({episodes // 2 + 1}-{episodes}) | late success | "
            "late max abs(x), last 2 s (median) | planned episode CPU (median) | wall time / run |")
    seeds = f"{runs[0]['seed']}-{runs[-1]['seed']}"
    row = (f"| {domain} | {seeds} | {on_track}/{len(runs)} | {by_10}/{len(runs)} | {first} | {late_reward:.3f} | "
           f"{100 * late_success:.0f}% | {end_x:.2f} m | {cpu:.0f} ms | {wall:.1f} s |")
    return "\n".join([head, "|" + "---|" * (head.count("|") - 1), row]) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--domain", default="cartpole-track", help="a shipped domain or a description file")
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--seed-start", type=int, default=0, help="the first seed (seeds S .. S + seeds - 1)")
    parser.add_argument("--episodes", type=int, default=60)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--quick", action="store_true", help="1 seed, 12 episodes (CI)")
    args = parser.parse_args()
    if args.quick:
        args.seeds, args.episodes = 1, 12
    if args.seeds < 1 or args.episodes < 2 or args.jobs < 1 or args.seed_start < 0:
        parser.error("--seeds >= 1, --episodes >= 2, --jobs >= 1 and --seed-start >= 0")
    seeds = range(args.seed_start, args.seed_start + args.seeds)
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        runs = list(pool.map(run_one, [args.domain] * len(seeds), seeds, [args.episodes] * len(seeds)))
    print(table(args.domain, runs, args.episodes), end="")


if __name__ == "__main__":
    main()
