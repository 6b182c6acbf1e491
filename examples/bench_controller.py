"""Benchmark: a controller taken away from its run and driven through a plain gymnasium loop.

For each seed: train ``--episodes`` episodes, export the controller to a file
(:meth:`qreason.Controller.save`), load it back in the same process, and run ``--eval`` episodes
of the gymnasium environment (``sim:CartPoleSwingUp-v0`` for ``cartpole``, ``Pendulum-v1`` for
``pendulum``) with nothing but ``env.reset``/``controller.predict``/``env.step``. Prints per seed
the run's late mean (episodes 31-60) and the gymnasium loop's mean step reward with its 95%
t-interval, and their difference, then the means over the seeds; ``--json FILE`` keeps the rows.

    python examples/bench_controller.py --domain cartpole --seed-start 0 --seeds 5
    python examples/bench_controller.py --domain pendulum --seed-start 100 --seeds 5
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import sim  # noqa: F401  (registers sim:CartPoleSwingUp-v0)
from qreason import Controller
from qreason.cli.evaluate import interval95
from qreason.description import domain_settings
from qreason.domains import get_task
from qreason.learner import Learner, LearnerSettings

ENVS = {"cartpole": "sim:CartPoleSwingUp-v0", "pendulum": "Pendulum-v1"}


def one_seed(domain: str, seed: int, episodes: int, evaluations: int) -> dict:
    """Train, export, load, and run the gymnasium loop for one seed."""
    task = get_task(domain)
    learner = Learner(task, domain_settings(task, LearnerSettings(seed=seed)))  # the description's settings, as train
    for _ in range(episodes):
        learner.run_episode()
    rewards = [s.reward for s in learner.summaries]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "controller.npz"
        Controller.from_learner(learner, {"domain": domain, "plant": {}}).save(path)
        controller = Controller.load(path)
    env = gym.make(ENVS[domain])
    means, returns, balanced_steps, sign_changes, forces = [], [], 0, 0, []
    start = time.perf_counter()
    steps = 0
    for e in range(evaluations):
        obs, _ = env.reset(seed=10_000 * seed + e)
        done, first, step_rewards, last_u = False, True, [], 0.0
        while not done:
            action, _ = controller.predict(obs, episode_start=first)
            first = False
            obs, reward, terminated, truncated, _ = env.step(action)
            step_rewards.append(float(reward))
            done = terminated or truncated
            steps += 1
            theta = float(np.arctan2(obs[1], obs[0])) if domain == "pendulum" else float(obs[0])
            if abs(theta) <= np.radians(15):  # inside the hold band: the balanced part
                u = float(action[0])
                balanced_steps += 1
                sign_changes += int(np.sign(u) != np.sign(last_u) and last_u != 0.0 and u != 0.0)
                forces.append(abs(u))
            last_u = float(action[0])
        means.append(float(np.mean(step_rewards)))
        returns.append(float(np.sum(step_rewards)))
    per_step_ms = 1000 * (time.perf_counter() - start) / steps
    late = float(np.mean(rewards[30:])) if len(rewards) > 30 else float(np.mean(rewards[len(rewards) // 2 :]))
    ci = interval95(means)
    return {"seed": seed, "late": late, "loop": float(np.mean(means)), "loop_ci": ci,
            "return": float(np.mean(returns)), "diff": float(np.mean(means)) - late,
            "sign_changes_per_balanced_step": sign_changes / balanced_steps if balanced_steps else None,
            "median_abs_control_balanced": float(np.median(forces)) if forces else None,
            "predict_ms_per_step": per_step_ms}


def main() -> None:
    """Run the benchmark and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--domain", choices=sorted(ENVS), default="cartpole")
    parser.add_argument("--seed-start", type=int, default=0)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--episodes", type=int, default=60)
    parser.add_argument("--eval", type=int, default=20)
    parser.add_argument("--json", default=None, help="write the rows to this file")
    args = parser.parse_args()
    rows = [one_seed(args.domain, s, args.episodes, args.eval)
            for s in range(args.seed_start, args.seed_start + args.seeds)]
    print(f"| {args.domain} seed | run's late mean | gymnasium loop ({args.eval} ep) | 95% interval | diff | "
          "gym return | sign changes / balanced step | median abs control balanced | predict ms/step |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        ci = r["loop_ci"]
        shown = f"[{ci[0]:.4f}, {ci[1]:.4f}]" if ci else "-"
        sc = r["sign_changes_per_balanced_step"]
        mf = r["median_abs_control_balanced"]
        print(f"| {r['seed']} | {r['late']:.4f} | {r['loop']:.4f} | {shown} | {r['diff']:+.4f} | {r['return']:.1f} | "
              f"{'-' if sc is None else f'{sc:.3f}'} | {'-' if mf is None else f'{mf:.3g}'} | "
              f"{r['predict_ms_per_step']:.3f} |")
    late = np.mean([r["late"] for r in rows])
    loop = np.mean([r["loop"] for r in rows])
    returns = np.mean([r["return"] for r in rows])
    print(f"| mean | {late:.4f} | {loop:.4f} | | {loop - late:+.4f} | {returns:.1f} | | | |")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
