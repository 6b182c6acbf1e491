"""``qreason bench``: sweep algorithms x seeds (locally or on Ray) and draw the paper's Figure 5."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from qreason.cli.options import check_episodes
from qreason.errors import InputError

DEFAULT_DOMAIN = "cartpole"  # qreason.bench.DEFAULT_DOMAIN, without importing the sweep at start-up


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``bench`` parser."""
    p = sub.add_parser(
        "bench",
        help="run a benchmark sweep (algorithms x seeds) and draw figure5.png and table.md",
        description="Run every (algorithm, seed) pair as an independent job; results are appended to "
        "OUT/results.jsonl as each finishes, so a stopped sweep resumes where it stopped: the same "
        "command runs only the missing jobs. Lines a killed process left torn in results.jsonl are dropped "
        "(counted on stderr) and their jobs run again. Ctrl-C stops at once, keeps every finished result "
        "and exits 130. Then draw OUT/figure5.png (mean episode reward with a 95% band, the optimal-control "
        "bound) and OUT/table.md.",
    )
    p.add_argument("--algos", default="qualitative,ddpg",
                   help="comma-separated: qualitative, qualitative-plain, observed-only, ddpg "
                   "(default: qualitative,ddpg)")
    p.add_argument("--domain", default="cartpole", metavar="NAME|FILE.toml",
                   help="the domain every job runs on (default: cartpole, the paper's); e.g. cartpole-track. DDPG "
                   "runs on the domain's own plant, reward, termination and success (qreason.baselines.taskenv)")
    p.add_argument("--runs", type=int, default=20, help="seeds per algorithm (20)")
    p.add_argument("--seed-start", type=int, default=0, metavar="S",
                   help="the first seed: seeds S .. S + runs - 1 (0); e.g. 100 for seeds never developed on")
    p.add_argument("--episodes", type=int, default=200, help="episodes per run (200)")
    p.add_argument("--jobs", type=int, default=2, metavar="N",
                   help="parallel jobs, >= 1 (2); never more worker processes than jobs left to run or CPUs "
                   "(os.cpu_count()); each job runs in a worker process")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (resumed if it holds results)")
    p.add_argument("--backend", choices=["local", "ray"], default="local", help="local processes or Ray tasks")
    p.add_argument("--address", default=None, help="a Ray cluster to join (ray://host:port); default: a local one")
    p.add_argument("--bound", type=float, default=None,
                   help="the optimal-control bound to draw (default: OUT/bound.json, else solved once with CasADi)")
    p.add_argument("--no-bound", action="store_true", help="draw no bound")
    p.set_defaults(func=run)


def _bound(args: argparse.Namespace, out: Path) -> float | None:
    """The bound to draw: --bound, OUT/bound.json when solved for this domain, else solved once (a
    cart-pole domain: its plant and end condition, as ``qreason bound --domain``; another: none)."""
    if args.no_bound:
        return None
    if args.bound is not None:
        return args.bound
    cached = out / "bound.json"
    if cached.is_file():
        try:
            data = json.loads(cached.read_text(encoding="utf-8"))
            value = float(data["bound"])
            solved_for = data.get("domain", DEFAULT_DOMAIN)  # None: solved for a changed plant
        except (ValueError, KeyError, TypeError, AttributeError, UnicodeDecodeError) as exc:
            raise InputError(f"{cached} is not a bound file ({type(exc).__name__}: {exc}); delete it to solve the "
                             "bound again, or pass --bound X or --no-bound") from exc
        if not math.isfinite(value):
            raise InputError(f"{cached}: the bound {value} is not finite; delete the file to solve it again")
        if solved_for == args.domain:
            return value
    from qreason.cli.bound import domain_plant, parse_params
    from qreason.io import atomic_write_json
    from sim.bound import EndCondition, optimal_bound

    try:
        kwargs, limits, last_s = domain_plant(args.domain)
    except InputError:
        if args.domain == DEFAULT_DOMAIN:
            raise
        return None  # not the cart-pole simulator: no bound to solve
    params = parse_params([f"{k}={v}" for k, v in kwargs.items()])
    end = None
    if limits and last_s is not None:
        end = EndCondition(max(1, min(params.episode_steps, int(round(last_s / params.dt_s)))), limits)
    result = optimal_bound(params, n_starts=3, end=end)
    atomic_write_json(cached, {**result.to_json(), "domain": args.domain})
    return result.bound


def run(args: argparse.Namespace) -> int:
    """Sweep, then report; exit 130 (one line on stderr) on Ctrl-C, keeping the finished results."""
    from tqdm import tqdm

    from qreason.bench import (
        ALGORITHMS,
        RANDOM_REWARD,
        load_results,
        missing_jobs,
        record_domain,
        repair_results,
        report,
        sweep,
    )
    from qreason.domains import get_task
    from qreason.io import ensure_dir

    algos = [a.strip() for a in args.algos.split(",") if a.strip()]
    if not algos:
        raise InputError("--algos names no algorithm")
    for algo in algos:
        if algo not in ALGORITHMS:
            raise InputError(f"unknown algorithm {algo!r} in --algos; choose from {', '.join(ALGORITHMS)}")
    for name in ("runs", "jobs"):
        if getattr(args, name) < 1:
            raise InputError(f"--{name} must be >= 1, got {getattr(args, name)}")
    check_episodes(args.episodes)
    check_episodes(args.runs, "--runs")
    if args.seed_start < 0:
        raise InputError(f"--seed-start must be >= 0, got {args.seed_start}")
    get_task(args.domain)  # an unknown domain or a bad description: one line now, not in every worker
    out = ensure_dir(args.out)
    other = sorted({record_domain(r) for r in load_results(out)} - {args.domain})
    if other:
        raise InputError(f"{out} holds results of the domain {other[0]!r}; give --domain {other[0]} or another --out")
    results_path = out / "results.jsonl"
    total = len(algos) * args.runs

    def kept() -> int:
        return total - len(missing_jobs(algos, args.runs, args.episodes, load_results(out), args.domain,
                                        args.seed_start))

    bar = None
    try:
        dropped = repair_results(out)
        if dropped:
            print(f"qreason bench: dropped {dropped} bad line(s) (torn, unreadable or repeated) from "
                  f"{results_path}; missing jobs are run again", file=sys.stderr)
        # disable=None: no bar when stderr is not a terminal (a log file, a pipe)
        bar = tqdm(total=total, initial=kept(), unit="job", desc="bench", dynamic_ncols=True, disable=None)

        def progress(record: dict) -> None:
            late = record["rewards"][len(record["rewards"]) // 2 :]
            bar.set_postfix_str(f"{record['algo']} seed {record['seed']}: late mean {sum(late) / len(late):.3f}")
            bar.update(1)

        results = sweep(algos, args.runs, args.episodes, out, args.jobs, args.backend, args.address, progress,
                        domain=args.domain, seed_start=args.seed_start)
        bar.close()
        seeds = range(args.seed_start, args.seed_start + args.runs)
        results = [r for r in results if r["algo"] in algos and r["episodes"] == args.episodes
                   and r["seed"] in seeds and record_domain(r) == args.domain]
        random_reward = RANDOM_REWARD if args.domain == DEFAULT_DOMAIN else None
        table = report(results, out, bound=_bound(args, out), random_reward=random_reward)
    except KeyboardInterrupt:
        if bar is not None:
            bar.close()
        n = kept()
        todo = f"resume the {total - n} missing job(s)" if n < total else "write the table"
        print(f"qreason bench: interrupted; kept {n} of {total} results in {results_path}; "
              f"run the same command again to {todo}", file=sys.stderr)
        return 130
    print(table, end="")
    print(f"wrote {out / 'figure5.png'}, {out / 'table.md'} and {results_path}")
    return 0
