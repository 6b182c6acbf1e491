"""``qreason bench``: sweep algorithms x seeds (locally or on Ray) and draw the paper's Figure 5."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from qreason.errors import InputError


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``bench`` parser."""
    p = sub.add_parser(
        "bench",
        help="run a benchmark sweep (algorithms x seeds) and draw figure5.png and table.md",
        description="Run every (algorithm, seed) pair as an independent job; results are appended to "
        "OUT/results.jsonl as each finishes, so a stopped sweep resumes where it stopped. Then draw "
        "OUT/figure5.png (mean episode reward with a 95%% band, the optimal-control bound) and OUT/table.md.",
    )
    p.add_argument("--algos", default="qualitative,ddpg",
                   help="comma-separated: qualitative, qualitative-plain, observed-only, ddpg "
                   "(default: qualitative,ddpg)")
    p.add_argument("--runs", type=int, default=20, help="seeds per algorithm (20)")
    p.add_argument("--episodes", type=int, default=200, help="episodes per run (200)")
    p.add_argument("--jobs", type=int, default=2, help="parallel jobs (2)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (resumed if it holds results)")
    p.add_argument("--backend", choices=["local", "ray"], default="local", help="local processes or Ray tasks")
    p.add_argument("--address", default=None, help="a Ray cluster to join (ray://host:port); default: a local one")
    p.add_argument("--bound", type=float, default=None,
                   help="the optimal-control bound to draw (default: OUT/bound.json, else solved once with CasADi)")
    p.add_argument("--no-bound", action="store_true", help="draw no bound")
    p.set_defaults(func=run)


def _bound(args: argparse.Namespace, out: Path) -> float | None:
    if args.no_bound:
        return None
    if args.bound is not None:
        return args.bound
    cached = out / "bound.json"
    if cached.is_file():
        return float(json.loads(cached.read_text())["bound"])
    from qreason.io import atomic_write_json
    from sim.bound import optimal_bound

    result = optimal_bound(n_starts=3)
    atomic_write_json(cached, result.to_json())
    return result.bound


def run(args: argparse.Namespace) -> int:
    """Sweep, then report."""
    from tqdm import tqdm

    from qreason.bench import load_results, report, sweep
    from qreason.io import ensure_dir

    algos = [a.strip() for a in args.algos.split(",") if a.strip()]
    if not algos:
        raise InputError("--algos names no algorithm")
    out = ensure_dir(args.out)
    done = len(load_results(out))
    total = len(algos) * args.runs
    bar = tqdm(total=total, initial=min(done, total), unit="job", desc="bench", dynamic_ncols=True)

    def progress(record: dict) -> None:
        late = record["rewards"][len(record["rewards"]) // 2 :]
        bar.set_postfix_str(f"{record['algo']} seed {record['seed']}: late mean {sum(late) / len(late):.3f}")
        bar.update(1)

    results = sweep(algos, args.runs, args.episodes, out, args.jobs, args.backend, args.address, progress)
    bar.close()
    results = [r for r in results if r["algo"] in algos and r["episodes"] == args.episodes and r["seed"] < args.runs]
    table = report(results, out, bound=_bound(args, out))
    print(table, end="")
    print(f"wrote {out / 'figure5.png'}, {out / 'table.md'} and {out / 'results.jsonl'}")
    return 0
