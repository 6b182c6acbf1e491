"""Speed of the learning loop: CPU and wall time of a training episode, one process.

Run: ``python examples/bench_speed.py --seeds 3 --episodes 60`` on an otherwise idle machine.
Prints the median and the 90th percentile of a planned episode (planning with clingo, execution
at 50 Hz and refinement included) and of a whole run, against the 6 s an episode takes in real time.
"""

from __future__ import annotations

import argparse
import statistics
import time

from qreason.domains import get_task
from qreason.learner import Learner, LearnerSettings


def main() -> None:
    """Time every episode of a few seeded runs and print a Markdown table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--episodes", type=int, default=60)
    args = parser.parse_args()
    wall, cpu, runs = [], [], []
    for seed in range(args.seeds):
        learner = Learner(get_task("cartpole"), LearnerSettings(seed=seed))
        start = time.perf_counter()
        for _ in range(args.episodes):
            w0, c0 = time.perf_counter(), time.process_time()
            summary = learner.run_episode()
            if summary.kind == "planned":
                wall.append(time.perf_counter() - w0)
                cpu.append(time.process_time() - c0)
        runs.append(time.perf_counter() - start)

    def pct(xs: list[float], q: float) -> float:
        return sorted(xs)[min(len(xs) - 1, int(q * len(xs)))]

    print(f"cart-pole, {args.seeds} seeds x {args.episodes} episodes, one process\n")
    print("| measure | median | 90th percentile | real time per episode |")
    print("|---|---|---|---|")
    print(f"| planned episode, wall | {1e3 * statistics.median(wall):.1f} ms | {1e3 * pct(wall, 0.9):.1f} ms | 6 s |")
    print(f"| planned episode, CPU | {1e3 * statistics.median(cpu):.1f} ms | {1e3 * pct(cpu, 0.9):.1f} ms | |")
    print(f"| run of {args.episodes} episodes, wall | {statistics.median(runs):.2f} s | {max(runs):.2f} s (max) | |")


if __name__ == "__main__":
    main()
