"""Tuning the switching landmark: bisection on a qualitative outcome against Nelder-Mead on the reward.

Run: ``python examples/bench_tuning.py --seeds 10 --episodes 40`` (``--quick`` for CI).

Both start from the same learner state: the episode after the landmark was discovered. Bisection
is qreason's own (``did the plan reach the goal with no failed step?``, no reward used);
Nelder-Mead (scipy) minimises minus the episode reward over ``u`` in [0, 1], one episode per
evaluation, starting at ``u = 0.5`` with a 0.25 simplex step, then keeps the best ``u`` found.
Columns: episodes until the method settles (bisection: converged; Nelder-Mead: its last
evaluation, at most all of them), how many of them score below -1.75, the mean reward of the
last 10 episodes, the best episode reward seen.
"""

from __future__ import annotations

import argparse
import copy
import statistics

from scipy.optimize import minimize

from qreason.domains import get_task
from qreason.learner import Learner, LearnerSettings
from qreason.switching import Bisection


def _discovered(seed: int, limit: int = 12) -> Learner | None:
    learner = Learner(get_task("cartpole"), LearnerSettings(seed=seed))
    while learner.episode < limit:
        learner.run_episode()
        if learner.switches:
            return learner
    return None


def bisection(learner: Learner, episodes: int) -> dict:
    """Let the learner tune as it does by default."""
    rewards = []
    settle = None
    sw = learner.switches[0]
    for k in range(episodes):
        rewards.append(learner.run_episode().reward)
        if settle is None and sw.tuner.converged:
            settle = k + 1
    settle = settle or episodes
    return {"settle": settle, "bad": sum(r < -1.75 for r in rewards[:settle]), "rewards": rewards}


def nelder_mead(learner: Learner, episodes: int) -> dict:
    """Nelder-Mead on the episode reward; the best u found is used for the remaining episodes."""
    sw = learner.switches[0]
    rewards: list[float] = []

    def episode_at(u: float) -> float:
        sw.tuner = Bisection(good=u, bad=u, tolerance=1.0, backoff=0.0)  # a fixed u, no tuning
        r = learner.run_episode().reward
        rewards.append(r)
        return r

    def loss(x: list[float]) -> float:
        u = min(max(float(x[0]), 0.0), 1.0)
        return -episode_at(u) if len(rewards) < episodes else 0.0

    result = minimize(loss, x0=[0.5], method="Nelder-Mead",
                      options={"initial_simplex": [[0.5], [0.75]], "xatol": 0.01, "fatol": 1e-4,
                               "maxfev": episodes})
    settle = len(rewards)
    best = min(max(float(result.x[0]), 0.0), 1.0)
    while len(rewards) < episodes:
        episode_at(best)
    return {"settle": settle, "bad": sum(r < -1.75 for r in rewards[:settle]), "rewards": rewards}


def main() -> None:
    """Run both methods from the same learner states and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--episodes", type=int, default=40, help="episodes after the discovery")
    parser.add_argument("--quick", action="store_true", help="1 seed x 12 episodes (CI)")
    args = parser.parse_args()
    if args.quick:
        args.seeds, args.episodes = 1, 12
    rows = {"bisection (qualitative outcome)": [], "Nelder-Mead (episode reward)": []}
    for seed in range(args.seeds):
        start = _discovered(seed)
        if start is None:
            continue
        state = start.state()  # the same learner twice (a clingo control cannot be copied: rebuilt)
        rows["bisection (qualitative outcome)"].append(
            bisection(Learner.from_state(get_task("cartpole"), copy.deepcopy(state)), args.episodes))
        rows["Nelder-Mead (episode reward)"].append(
            nelder_mead(Learner.from_state(get_task("cartpole"), copy.deepcopy(state)), args.episodes))
    print(f"tuning the switching landmark, {args.seeds} seeds, {args.episodes} episodes after its discovery\n")
    print("| method | runs | episodes to settle (mean / max) | of them below -1.75 (mean / max) "
          "| mean reward of the last 10 episodes | best episode reward |")
    print("|---|---|---|---|---|---|")
    for name, runs in rows.items():
        if not runs:
            continue
        settle = [r["settle"] for r in runs]
        bad = [r["bad"] for r in runs]
        last = [x for r in runs for x in r["rewards"][-10:]]
        best = max(x for r in runs for x in r["rewards"])
        print(f"| {name} | {len(runs)} | {statistics.mean(settle):.1f} / {max(settle)} | "
              f"{statistics.mean(bad):.1f} / {max(bad)} | {statistics.mean(last):.3f} | {best:.3f} |")


if __name__ == "__main__":
    main()
