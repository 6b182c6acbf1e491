"""``qreason evaluate (RUN_DIR | FILE)``: run the learned controller frozen, report the reward with a 95% interval."""

from __future__ import annotations

import argparse
import json
import math

from qreason.cli.options import add_trust, check_episodes
from qreason.errors import InputError


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``evaluate`` parser."""
    p = sub.add_parser(
        "evaluate",
        help="run a learned controller for N episodes, learning nothing; the mean reward with a 95%% interval",
        description="Run the controller of a training run (or an exported file) for N episodes on the domain's "
        "plant (or a changed one), frozen: nothing is learned and nothing in RUN_DIR changes. Prints the mean "
        "episode reward with a 95%% t-interval, the success rate, and gymnasium's return for a gymnasium domain.",
    )
    p.add_argument("source", metavar="RUN_DIR|FILE", help="a `qreason train` run folder or a `qreason export` file")
    p.add_argument("--episodes", type=int, default=20, help="evaluation episodes (default: 20)")
    p.add_argument("--domain", default=None, help="act in this domain (shipped name or FILE.toml) instead")
    p.add_argument("--plant", default=None, metavar="FIELD=VALUE,...", help="a changed plant (as `train --plant`)")
    p.add_argument("--seed", type=int, default=0, help="seeds the plant's starts and any random choice (default 0)")
    p.add_argument("--stochastic", action="store_true",
                   help="choose among equally short new plans at random (seeded), as training does; "
                   "default: always the first in the canonical order")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    add_trust(p)
    p.set_defaults(func=run)


def interval95(values: list[float]) -> tuple[float, float] | None:
    """The 95% t-interval of the mean of ``values`` (``None`` for fewer than two)."""
    from scipy import stats

    n = len(values)
    if n < 2:
        return None
    mean = sum(values) / n
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))
    half = float(stats.t.ppf(0.975, n - 1)) * sd / math.sqrt(n)
    return mean - half, mean + half


def run(args: argparse.Namespace) -> int:
    """Evaluate and print."""
    import numpy as np

    from qreason.controller import Controller
    from qreason.domains import parse_plant

    check_episodes(args.episodes)
    if args.seed < 0:
        raise InputError(f"--seed must be >= 0, got {args.seed}")
    plant = parse_plant(args.plant) if args.plant else None
    controller = Controller.load(args.source, plant=plant, domain=args.domain, seed=args.seed,
                                 trust=args.trust)
    rng = np.random.default_rng(args.seed)
    results = [controller.run_episode(rng=rng, deterministic=not args.stochastic)[0] for _ in range(args.episodes)]
    rewards = [r.reward for r in results]
    mean = sum(rewards) / len(rewards)
    ci = interval95(rewards)
    returns = [r.gym_return for r in results if r.gym_return is not None]
    out = {
        "source": args.source, "domain": controller.task.name, "episodes": len(results), "seed": args.seed,
        "mean_reward": mean, "interval95": list(ci) if ci else None,
        "success_rate": sum(r.success for r in results) / len(results),
        "terminated": sum(r.terminated for r in results),
        "rewards": rewards,
        "gym_return_mean": sum(returns) / len(returns) if len(returns) == len(results) else None,
        "gym_return_interval95": list(c) if len(returns) == len(results) and (c := interval95(returns)) else None,
    }
    if args.json:
        print(json.dumps(out))
        return 0
    shown = f"[{ci[0]:.4f}, {ci[1]:.4f}]" if ci else "n/a (one episode)"
    line = (f"{controller.task.name}: {len(results)} episodes, mean reward {mean:.4f}, 95% interval {shown}, "
            f"success {sum(r.success for r in results)}/{len(results)}")
    if out["terminated"]:
        line += f", ended by the plant {out['terminated']}"
    if out["gym_return_mean"] is not None:
        g = out["gym_return_interval95"]
        line += f"; gymnasium return {out['gym_return_mean']:.2f}" + (f" [{g[0]:.2f}, {g[1]:.2f}]" if g else "")
    print(line)
    return 0
