"""Speed of the learning loop: CPU and wall time of a training episode, one process.

Run: ``python examples/bench_speed.py --seeds 3 --episodes 60`` on an otherwise idle machine.
Prints the median and the 90th percentile of a planned episode (planning with clingo, execution
at 50 Hz and refinement included) and of a whole run, against the 6 s an episode takes in real time.
``--episodes 1000`` (with ``--seed-start S``) adds, by episode range, the median CPU time of a
planned episode as a ratio to the simulator floor of the same process (its own controls replayed
on a fresh plant: the cost of simulating the same steps) and the resident memory at the range's
end (issue 18: at most 10x the floor over episodes 21-150; episodes 901-1000 within 1.2x of 21-40).
``--startup`` instead times the command line's start (``qreason --help``, ``qreason --version``,
``import qreason.learner``) against the interpreter's own (``python -c pass``), each the median
of ``--repeats`` fresh processes.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import time

from qreason.domains import get_task
from qreason.learner import Learner, LearnerSettings


def main() -> None:
    """Time every episode of a few seeded runs and print a Markdown table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--seed-start", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=60)
    parser.add_argument("--startup", action="store_true", help="time the command line's start instead")
    parser.add_argument("--repeats", type=int, default=7, help="fresh processes per --startup measure (7)")
    args = parser.parse_args()
    if args.startup:
        startup(args.repeats)
        return
    if args.seeds < 1 or args.episodes < 4 or args.seed_start < 0:
        parser.error("--seeds >= 1, --episodes >= 4 and --seed-start >= 0")
    wall, cpu, runs = [], [], []
    tuned: list[float] = []  # ratios of the planned episodes begun while a switching landmark was tuned
    steady: list[float] = []  # and of the others
    ratios: dict[tuple[int, int], list[float]] = {r: [] for r in RANGES if r[0] <= args.episodes}
    memory: dict[tuple[int, int], float] = {}
    for seed in range(args.seed_start, args.seed_start + args.seeds):
        learner = Learner(get_task("cartpole"), LearnerSettings(seed=seed))
        start = time.perf_counter()
        for _ in range(args.episodes):
            tuning = any(not sw.tuner.converged for sw in learner.switches)
            w0, c0 = time.perf_counter(), time.process_time()
            summary = learner.run_episode()
            if summary.kind == "planned":
                wall.append(time.perf_counter() - w0)
                cpu.append(time.process_time() - c0)
                ratio = cpu[-1] / simulator_floor(learner)
                (tuned if tuning else steady).append(ratio)
                for (a, b), xs in ratios.items():
                    if a <= summary.episode <= b:
                        xs.append(ratio)
            for r in ratios:
                if summary.episode == min(r[1], args.episodes):
                    memory[r] = max(memory.get(r, 0.0), resident_mib())
        runs.append(time.perf_counter() - start)

    def pct(xs: list[float], q: float) -> float:
        return sorted(xs)[min(len(xs) - 1, int(q * len(xs)))]

    print(f"cart-pole, {args.seeds} seeds x {args.episodes} episodes, one process\n")
    print("| measure | median | 90th percentile | real time per episode |")
    print("|---|---|---|---|")
    print(f"| planned episode, wall | {1e3 * statistics.median(wall):.1f} ms | {1e3 * pct(wall, 0.9):.1f} ms | 6 s |")
    print(f"| planned episode, CPU | {1e3 * statistics.median(cpu):.1f} ms | {1e3 * pct(cpu, 0.9):.1f} ms | |")
    print(f"| run of {args.episodes} episodes, wall | {statistics.median(runs):.2f} s | {max(runs):.2f} s (max) | |")
    if args.episodes > 60:
        print("\n| episodes | planned episodes | CPU / simulator floor (median) | resident memory at the end (max) |")
        print("|---|---|---|---|")
        for (a, b), xs in ratios.items():
            if xs:
                print(f"| {a}-{min(b, args.episodes)} | {len(xs)} | {statistics.median(xs):.1f}x | "
                      f"{memory.get((a, b), 0.0):.0f} MiB |")
        steady_21_150 = ratios.get((21, 40), []) + ratios.get((41, 150), [])
        if steady_21_150:
            print(f"| 21-{min(150, args.episodes)} (the issue's steady state) | {len(steady_21_150)} | "
                  f"{statistics.median(steady_21_150):.1f}x | |")
        if tuned and steady:
            print(f"| while a switching landmark is tuned | {len(tuned)} | {statistics.median(tuned):.1f}x "
                  f"({statistics.median(tuned) / statistics.median(steady):.2f}x the other planned episodes) | |")
        first, last = ratios.get((21, 40)), ratios.get((901, 1000))
        if first and last:
            growth = statistics.median(last) / statistics.median(first)
            print(f"\nepisodes 901-1000 against 21-40 (medians): {growth:.2f}x")


#: The episode ranges of the ratio table.
RANGES = ((4, 20), (21, 40), (41, 150), (151, 500), (501, 900), (901, 1000))


def simulator_floor(learner: Learner) -> float:
    """CPU seconds to simulate the last episode's steps again: its controls replayed on a fresh plant."""
    import numpy as np

    trace = learner.traces[-1]
    plant = learner.task.make_plant()
    t0 = time.process_time()
    plant.reset(np.random.default_rng(0))
    for u in trace.controls:
        plant.step(u)
    return max(time.process_time() - t0, 1e-6)


def resident_mib() -> float:
    """The process's resident memory now (``/proc/self/statm``; elsewhere the peak, from ``resource``)."""
    try:
        with open("/proc/self/statm") as f:
            pages = int(f.read().split()[1])
        import os

        return pages * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError, IndexError):
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def startup(repeats: int) -> None:
    """Print the median wall time of fresh processes: the interpreter, --help, --version, the learner's import."""
    script = shutil.which("qreason") or str(__import__("pathlib").Path(sys.executable).with_name("qreason"))
    cases = [("`python -c pass` (the interpreter alone)", [sys.executable, "-c", "pass"]),
             ("`qreason --help`", [script, "--help"]),
             ("`qreason --version`", [script, "--version"]),
             ("`import qreason`", [sys.executable, "-c", "import qreason"]),
             ("`import qreason.learner`", [sys.executable, "-c", "import qreason.learner"])]
    print(f"start-up, median of {repeats} fresh processes\n")
    print("| command | wall | over the interpreter |")
    print("|---|---|---|")
    base = None
    for label, argv in cases:
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            subprocess.run(argv, stdout=subprocess.DEVNULL, check=True)
            times.append(time.perf_counter() - t0)
        median = statistics.median(times)
        base = median if base is None else base
        print(f"| {label} | {1e3 * median:.0f} ms | {1e3 * (median - base):+.0f} ms |")


if __name__ == "__main__":
    main()
