"""Benchmark of transfer: a run on the paper's cart-pole seeds runs on changed plants.

Run: ``python examples/bench_transfer.py --seeds 20 --jobs 2`` (``--quick`` for CI; ``--experiments
informed`` for source and scratch runs with one informed experimentation episode; ``--seed-start S``
for seeds ``S .. S + seeds - 1``, to report seeds nobody developed on).

For every seed: a source run on the paper's plant (``--source-episodes``, default 60), then on each
changed plant a transferred run (``qreason train --init-from``: the source's model, state space,
landmarks, plan and transition evidence; no experimentation; the shortest plans tried once in the
first episode), the same with ``--keep-plan`` (the source's plan and landmark from the first
episode, re-checked) and a run from scratch (3 experimentation episodes, then the loop). The plants are the issue's:

* ``long``: pole 2x longer, pole 0.5 kg, cart 5 kg (``pole_length_m=2,pole_mass_kg=0.5,cart_mass_kg=5``);
* ``short``: pole 0.5x as long (``pole_length_m=0.5``) with the speed cap scaled with the pole's
  natural speed, ``sqrt(g / l)``: 2 pi * sqrt(2) = 8.886 rad/s. With the paper's cap of 2 pi rad/s
  a 0.5 m pole cannot reach upright at all: ``qreason bound --params pole_length_m=0.5`` reports
  every start infeasible, and no method balances it.

Columns per plant and method: runs balanced within 2 episodes; first balanced episode (median /
worst); seeds where the transfer balanced no later than from scratch; mean reward of the second
half of the episodes; runs whose qualitative model is unchanged from the source (regions and
constraints equal, boundaries within 5 deg: for the transfer the model in use at its end, for the
scratch run the model induced on the changed plant); runs whose preferred plan has the source's
shape; runs that kept the switching landmark (it is dropped when the shortest plans reach the goal
on the new plant), and its re-check and re-bisection cost (trials, mean / worst).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
from concurrent.futures import ProcessPoolExecutor

PLANTS = {
    "long": {"pole_length_m": 2.0, "pole_mass_kg": 0.5, "cart_mass_kg": 5.0},
    "short": {"pole_length_m": 0.5, "max_speed_rad_s": 2 * math.pi * math.sqrt(2.0)},
}


def _run(learner, episodes: int) -> dict:
    for _ in range(episodes):
        learner.run_episode()
    rewards = [s.reward for s in learner.summaries]
    balanced = [s.balanced for s in learner.summaries]
    return {"rewards": rewards, "balanced": balanced,
            "first": next((i + 1 for i, b in enumerate(balanced) if b), None)}


def one_seed(seed: int, source_episodes: int, transfer_episodes: int, scratch_episodes: int,
             experiments: str = "random") -> dict:
    """The source run, then per plant the transferred and the scratch run, of one seed (the source and
    the scratch runs with ``experiments``: ``random``, the paper's three episodes, or ``informed``, one)."""
    from qreason.checkpoint import through_file
    from qreason.domains import get_task
    from qreason.learner import Learner, LearnerSettings
    from qreason.model import model_changes
    from qreason.transfer import transfer_learner, transfer_report

    own = {"experiments": experiments, "experimentation": 1} if experiments == "informed" else {}
    source = Learner(get_task("cartpole"), LearnerSettings(seed=seed, **own))
    _run(source, source_episodes)
    state = source.state()
    out = {"seed": seed, "plants": {}}
    tol = source.settings.boundary_tolerance
    for name, plant in PLANTS.items():
        task = get_task("cartpole", plant)
        out["plants"][name] = {}
        for method, retry in (("transfer", True), ("transfer --keep-plan", False)):
            moved = transfer_learner({"domain": "cartpole", "plant": {}}, through_file(state), task,
                                     LearnerSettings(seed=seed), "source", retry_shortest=retry)
            transfer = _run(moved, transfer_episodes)
            report = transfer_report(moved)
            out["plants"][name][method] = {
                **transfer, "model_unchanged": report["model_unchanged"], "plan_unchanged": report["plan_unchanged"],
                "trials": [m["trials"] for m in report["landmarks"]], "dropped": len(report["landmarks_dropped"]),
                "landmarks_deg": [(math.degrees(m["source_value"]), math.degrees(m["value"]))
                                  for m in report["landmarks"]],
            }
        fresh = Learner(task, LearnerSettings(seed=seed, **own))
        scratch = _run(fresh, scratch_episodes)
        out["plants"][name]["scratch"] = {**scratch,
                                          "model_unchanged": not model_changes(source.model, fresh.model, tol)}
    return out


def _late(rewards: list[float]) -> float:
    return statistics.fmean(rewards[len(rewards) // 2:])


def table(results: list[dict]) -> str:
    """The Markdown table of the results."""
    lines = ["| plant | method | balanced within 2 episodes | first balanced (median / worst) | "
             "no later than scratch | late mean reward | model unchanged | plan unchanged | "
             "landmark kept / trials (mean / worst) |",
             "|---|---|---|---|---|---|---|---|---|"]
    n = len(results)
    for name in PLANTS:
        for method in ("transfer", "transfer --keep-plan", "scratch"):
            runs = [r["plants"][name][method] for r in results]
            firsts = [r["first"] for r in runs]
            known = sorted(f for f in firsts if f is not None)
            never = n - len(known)
            median = statistics.median(known) if known else "-"
            worst = "never" if never else (max(known) if known else "-")
            within = sum(1 for f in firsts if f is not None and f <= 2)
            late = statistics.fmean(_late(r["rewards"]) for r in runs)
            unchanged = sum(1 for r in runs if r["model_unchanged"])
            if method != "scratch":
                scratch = [r["plants"][name]["scratch"]["first"] for r in results]
                faster = sum(1 for t, s in zip(firsts, scratch, strict=True)
                             if t is not None and (s is None or t <= s))
                plan = f"{sum(1 for r in runs if r['plan_unchanged'])}/{n}"
                trials = [t for r in runs for t in r["trials"]]
                kept = sum(1 for r in runs if not r["dropped"])
                cost = f"{kept}/{n} / " + (f"{statistics.fmean(trials):.1f} / {max(trials)}" if trials else "-")
                ahead = f"{faster}/{n}"
            else:
                plan, cost, ahead = "-", "-", "-"
            lines.append(f"| {name} | {method} | {within}/{n} | {median} / {worst} | {ahead} | {late:.3f} | "
                         f"{unchanged}/{n} | {plan} | {cost} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    """Parse the arguments, run the seeds, print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--seed-start", type=int, default=0, help="the first seed (seeds S .. S + seeds - 1)")
    parser.add_argument("--source-episodes", type=int, default=60)
    parser.add_argument("--transfer-episodes", type=int, default=10)
    parser.add_argument("--scratch-episodes", type=int, default=20)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--json", default=None, help="also write the per-seed results here")
    parser.add_argument("--quick", action="store_true", help="2 seeds, short runs (a smoke test for CI)")
    parser.add_argument("--experiments", choices=("random", "informed"), default="random",
                        help="the source and scratch runs' experiments (informed: one episode, issue 18)")
    args = parser.parse_args()
    if args.seed_start < 0:
        parser.error(f"--seed-start must be >= 0, got {args.seed_start}")
    if args.quick:
        args.seeds, args.source_episodes, args.transfer_episodes, args.scratch_episodes = 2, 8, 2, 5
    jobs = [(s, args.source_episodes, args.transfer_episodes, args.scratch_episodes, args.experiments)
            for s in range(args.seed_start, args.seed_start + args.seeds)]
    with ProcessPoolExecutor(args.jobs) as pool:
        results = list(pool.map(one_seed, *zip(*jobs, strict=True)))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(results, fh)
    print(f"transfer from the paper's cart-pole ({args.source_episodes} episodes per source run), "
          f"seeds {args.seed_start}-{args.seed_start + args.seeds - 1}: {args.transfer_episodes} transferred episodes, "
          f"{args.scratch_episodes} from scratch\n")
    print(table(results), end="")


if __name__ == "__main__":
    main()
