"""How often the actuator's delay is estimated right from the experiments (``--delay-steps auto``).

Run: ``python examples/bench_delay_estimate.py --seeds 10 --seed-start 100`` (``--quick`` for CI:
2 seeds, delays 0 and 1, the clean plant only).

For every delay (0, 1, 2 control periods) on the paper's plant, clean and on a noisy rig (1 deg
and 0.05 rad/s of sensor noise through the state estimator, 20 N of force noise), each seed runs
its three random experiments and :func:`qreason.experiment.estimate_delay` picks the delay that
explains their accelerations best. The table counts the right answers and lists the wrong ones.
"""

from __future__ import annotations

import argparse
import math
from collections import Counter

from qreason.domains import get_task
from qreason.experiment import estimate_delay
from qreason.learner import Learner, LearnerSettings

NOISE = {"theta": math.radians(1.0), "theta_dot": 0.05}
RIG = {"observation_noise_rad": math.radians(1.0), "observation_noise_rad_s": 0.05, "force_noise_n": 20.0}


def estimate(seed: int, delay: int, noisy: bool) -> int:
    """The delay estimated from one seed's three experiments."""
    plant = {"action_delay_steps": delay, **(RIG if noisy else {})}
    learner = Learner(get_task("cartpole", plant), LearnerSettings(seed=seed, sensor_noise=NOISE if noisy else ()))
    for _ in range(3):
        learner.run_episode()
    return estimate_delay(learner.task, learner.traces[:3], learner.chains(), estimated=noisy)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--seed-start", type=int, default=100)
    parser.add_argument("--quick", action="store_true", help="CI: 2 seeds, delays 0 and 1, the clean plant")
    args = parser.parse_args()
    if args.seeds < 1 or args.seed_start < 0:
        parser.error("--seeds >= 1 and --seed-start >= 0")
    delays, conditions = ((0, 1), (False,)) if args.quick else ((0, 1, 2), (False, True))
    seeds = range(args.seed_start, args.seed_start + (2 if args.quick else args.seeds))
    print(f"cart-pole, seeds {seeds[0]}-{seeds[-1]}, the delay estimated from 3 experiments\n")
    print("| plant | delay (steps) | estimated right | wrong estimates |")
    print("|---|---|---|---|")
    for noisy in conditions:
        for delay in delays:
            found = Counter(estimate(s, delay, noisy) for s in seeds)
            wrong = ", ".join(f"{d}: {n}x" for d, n in sorted(found.items()) if d != delay) or "none"
            label = "rig (sensor noise, estimator, 20 N)" if noisy else "clean"
            print(f"| {label} | {delay} | {found[delay]}/{len(seeds)} | {wrong} |")


if __name__ == "__main__":
    main()
