"""Trapped runs: many seeds, each trained until its first success, with and without exploration when stuck.

Run: ``python examples/bench_trapped.py --seeds 1000 --seed-start 0 --episodes 12 --jobs 2``
(``--quick`` for CI: 4 seeds from 168, 10 episodes; ``--domain``, ``--plant KEY=VALUE,...`` for
another system or plant).

A run is *trapped* when its plans keep failing the same way: on the paper's plant a few seeds in a
hundred (issue 15). Each run learns from scratch and stops at its first successful episode (the
domain's ``[success]``), at most ``--episodes``; with ``--explore-after 0`` and the default (2)
side by side. Columns: runs that succeeded by episode 10; first success (median / worst); runs with
no success within ``--episodes``; the runs that explored and the explorations in all; the
experimentation episodes (median / most). The seeds that differ are listed under the table.
"""

from __future__ import annotations

import argparse
import statistics
from concurrent.futures import ProcessPoolExecutor


def run_one(domain: str, plant: dict | None, seed: int, episodes: int, explore_after: int) -> dict:
    """One run from scratch until its first success (at most ``episodes``), on one BLAS thread."""
    from threadpoolctl import threadpool_limits

    from qreason.description import domain_settings
    from qreason.domains import get_task
    from qreason.learner import Learner, LearnerSettings

    task = get_task(domain, plant)
    learner = Learner(task, domain_settings(task, LearnerSettings(seed=seed, explore_after=explore_after)))
    first = None
    with threadpool_limits(limits=1):
        for _ in range(episodes):
            if learner.run_episode().balanced:
                first = learner.episode
                break
    explored = [s.episode for s in learner.summaries if s.explored_at is not None]
    return {"seed": seed, "first": first, "explored": explored, "experiments": learner.experiment_episodes}


def row(label: str, runs: list[dict], episodes: int) -> str:
    """One Markdown table row."""
    firsts = [r["first"] for r in runs]
    known = [f for f in firsts if f is not None]
    first = f"{statistics.median(known):g} / {'never' if None in firsts else max(known)}" if known else "never"
    by_10 = sum(f is not None and f <= 10 for f in firsts)
    explored = [r for r in runs if r["explored"]]
    experiments = [r["experiments"] for r in runs]
    return (f"| {label} | {len(runs)} | {by_10}/{len(runs)} | {first} | {firsts.count(None)} | "
            f"{len(explored)} ({sum(len(r['explored']) for r in runs)}) | "
            f"{statistics.median(experiments):g} / {max(experiments)} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--domain", default="cartpole")
    parser.add_argument("--plant", default=None, metavar="KEY=VALUE,...", help="plant overrides, e.g. force_noise_n=20")
    parser.add_argument("--seeds", type=int, default=100)
    parser.add_argument("--seed-start", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=12)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--quick", action="store_true", help="CI: 4 seeds from 168, 10 episodes")
    args = parser.parse_args()
    if args.quick:
        args.seeds, args.seed_start, args.episodes = 4, 168, 10
    if args.seeds < 1 or args.episodes < 1 or args.jobs < 1 or args.seed_start < 0:
        parser.error("--seeds >= 1, --episodes >= 1, --jobs >= 1 and --seed-start >= 0")
    from qreason.domains import parse_plant
    from qreason.errors import InputError

    try:
        plant = parse_plant(args.plant) if args.plant else None
    except InputError as exc:
        parser.error(str(exc))
    seeds = range(args.seed_start, args.seed_start + args.seeds)
    results = {}
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for explore_after in (0, 2):
            jobs = [pool.submit(run_one, args.domain, plant, s, args.episodes, explore_after) for s in seeds]
            results[explore_after] = [j.result() for j in jobs]
    print(f"{args.domain}{' ' + args.plant if args.plant else ''}, seeds {seeds[0]}-{seeds[-1]}, "
          f"each until its first success (at most {args.episodes} episodes)\n")
    print("| exploration when stuck | runs | success by episode 10 | first success (median / worst) | "
          f"no success in {args.episodes} | runs that explored (explorations) | experiments (median / most) |")
    print("|---|---|---|---|---|---|---|")
    print(row("none (`--explore-after 0`)", results[0], args.episodes))
    print(row("after 2 planned episodes failing at one step (default)", results[2], args.episodes))
    changed = [(a, b) for a, b in zip(results[0], results[2], strict=True) if a["first"] != b["first"]]
    if changed:
        print("\nseeds that differ (first success without -> with):",
              ", ".join(f"{a['seed']}: {a['first'] or 'never'} -> {b['first'] or 'never'}" for a, b in changed))


if __name__ == "__main__":
    main()
