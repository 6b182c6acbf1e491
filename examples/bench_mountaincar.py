"""Benchmark on gymnasium's own MountainCarContinuous-v0: seeds x episodes of the loop, a grid
dynamic-programming optimum on the same starts, the published RL returns, as a Markdown table.

Run: ``python examples/bench_mountaincar.py`` (20 seeds x 30 episodes, gymnasium's random starts,
2 processes; ``--seed-start 100`` for seeds never developed on; ``--quick`` for a look in seconds).

- **qreason**: ``qreason train --domain mountaincar`` (the shipped ``mountaincar.toml``: a *reach*
  goal, ``x >= 0.45`` moving right, the environment's own termination), one run per seed. The
  table gives how many runs reached the flag in their first planned episode, the late (episodes
  16-30) mean return (gymnasium's: the sum of its rewards, +100 at the flag, -0.1 force^2 per
  step), the mean return of each run's random experiments beside that of its planned episodes,
  and the runs whose planned episodes did worse on average than their experiments.
- **Grid DP optimum**: value iteration on an ``x x v`` grid of the environment's exact dynamics and
  reward (bilinear interpolation; the flag region terminal), its greedy policy run on the true
  dynamics from the *same start states* as the late episodes: an achievable return, so a lower
  bound on the optimum that tightens with the grid.
- **RL Baselines3 Zoo** (``benchmark.md``, not re-run here) and the one-line ``force = sign(v)``
  controller (run here from the same starts, full force and half).
"""

from __future__ import annotations

import argparse
import math
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

POWER, MAX_SPEED, LOW_X, HIGH_X, GOAL_X, STEPS = 0.0015, 0.07, -1.2, 0.6, 0.45, 999
ZOO = {"SAC": 94.7, "TD3": 93.5, "PPO": 88.3}


def one_run(seed: int, episodes: int) -> dict:
    """Train one seed; return its returns, episode kinds, successes, start states and CPU time."""
    import dataclasses

    from qreason.domainfile import domain_settings
    from qreason.domains import get_task
    from qreason.learner import Learner, LearnerSettings

    task = get_task("mountaincar")
    starts: list[np.ndarray] = []
    plant = task.make_plant()

    class Recording:
        def reset(self, rng: np.random.Generator) -> np.ndarray:
            obs = plant.reset(rng)
            starts.append(np.array(plant.env.unwrapped.state, dtype=float))
            return obs

        def step(self, controls: np.ndarray):
            return plant.step(controls)

        @property
        def terminated(self) -> bool:
            return plant.terminated

    recording = Recording()
    task = dataclasses.replace(task, make_plant=lambda: recording)
    learner = Learner(task, domain_settings(task, LearnerSettings(seed=seed)))
    start = time.process_time()
    kinds, success, returns = [], [], []
    for _ in range(episodes):
        s = learner.run_episode()
        kinds.append(s.kind)
        success.append(s.balanced)
        returns.append(float(np.sum(learner.traces[-1].rewards)))
    return {"seed": seed, "kinds": kinds, "success": success, "returns": returns, "starts": starts,
            "cpu_s": time.process_time() - start}


def _step(x: np.ndarray, v: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """MountainCarContinuous-v0's step: next x, next v, whether it ends at the flag, its reward."""
    force = np.clip(u, -1.0, 1.0)
    v2 = np.clip(v + force * POWER - 0.0025 * np.cos(3 * x), -MAX_SPEED, MAX_SPEED)
    x2 = np.clip(x + v2, LOW_X, HIGH_X)
    v2 = np.where((x2 == LOW_X) & (v2 < 0), 0.0, v2)
    done = (x2 >= GOAL_X) & (v2 >= 0)
    return x2, v2, done, np.where(done, 100.0, 0.0) - 0.1 * u**2


class GridDP:
    """Value iteration (no discount; the flag terminal) on an ``x`` x ``v`` grid, bilinear interpolation."""

    def __init__(self, n_x: int = 451, n_v: int = 451, n_actions: int = 41, step_cost: float = 1e-3) -> None:
        self.x = np.linspace(LOW_X, HIGH_X, n_x)
        self.v = np.linspace(-MAX_SPEED, MAX_SPEED, n_v)
        self.u = np.linspace(-1.0, 1.0, n_actions)
        x, v, u = np.meshgrid(self.x, self.v, self.u, indexing="ij")
        x2, v2, self.done, self.reward = _step(x, v, u)
        self.step_cost = step_cost
        self.reward = self.reward - step_cost  # a tie-break: undiscounted, waiting would cost nothing
        self.index, self.weight = self._interpolation(x2, v2)
        self.value = np.zeros(n_x * n_v)

    def _interpolation(self, x: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        nx, nv = len(self.x), len(self.v)
        a = np.clip((x - LOW_X) / (HIGH_X - LOW_X) * (nx - 1), 0, nx - 1 - 1e-9)
        b = np.clip((v + MAX_SPEED) / (2 * MAX_SPEED) * (nv - 1), 0, nv - 1 - 1e-9)
        i, j = np.floor(a).astype(np.int64), np.floor(b).astype(np.int64)
        fa, fb = a - i, b - j
        index = np.stack([i * nv + j, i * nv + j + 1, (i + 1) * nv + j, (i + 1) * nv + j + 1], axis=-1)
        weight = np.stack([(1 - fa) * (1 - fb), (1 - fa) * fb, fa * (1 - fb), fa * fb], axis=-1)
        return index.astype(np.int32), weight

    def solve(self, sweeps: int = STEPS) -> GridDP:
        """At most ``sweeps`` Bellman sweeps (the episode's length), until the values stop changing."""
        for _ in range(sweeps):
            q = self.reward + np.where(self.done, 0.0, np.einsum("...k,...k->...", self.value[self.index], self.weight))
            new = q.max(axis=-1).ravel()
            if np.max(np.abs(new - self.value)) < 1e-9:
                break
            self.value = new
        return self

    def policy(self, x: float, v: float) -> float:
        """The greedy force at one true state."""
        x2, v2, done, r = _step(np.full(len(self.u), x), np.full(len(self.u), v), self.u)
        index, weight = self._interpolation(x2, v2)
        q = r - self.step_cost + np.where(done, 0.0, np.einsum("...k,...k->...", self.value[index], weight))
        return float(self.u[int(np.argmax(q))])


def returns_from(starts: np.ndarray, policy) -> np.ndarray:
    """The return of ``policy(x, v)`` over at most 999 true steps from each start."""
    out = []
    for x0, v0 in starts:
        x, v, total = np.array([x0]), np.array([v0]), 0.0
        for _ in range(STEPS):
            u = np.array([policy(float(x[0]), float(v[0]))])
            x, v, done, r = _step(x, v, u)
            total += float(r[0])
            if done[0]:
                break
        out.append(total)
    return np.array(out)


def check_against_gymnasium(start: np.ndarray, forces: np.ndarray) -> float:
    """The largest one-step difference (state or reward) between this module's step and gymnasium's."""
    import gymnasium as gym

    env = gym.make("MountainCarContinuous-v0").unwrapped
    env.reset(seed=0)
    env.state = np.array(start, dtype=float)
    worst = 0.0
    for u in forces:
        x, v = np.array([env.state[0]]), np.array([env.state[1]])
        _, reward, terminated, *_ = env.step(np.array([u], dtype=np.float32))
        x, v, _, mine = _step(x, v, np.array([float(np.float32(u))]))
        worst = max(worst, abs(float(mine[0]) - reward), float(np.abs(env.state - [x[0], v[0]]).max()))
        if terminated:
            break
    return worst


def main() -> None:
    """Run the benchmark and print the Markdown table."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=20, help="runs (20)")
    parser.add_argument("--seed-start", type=int, default=0, help="the first seed (0); 100 for unseen seeds")
    parser.add_argument("--episodes", type=int, default=30, help="episodes per run, 3 random ones first (30)")
    parser.add_argument("--jobs", type=int, default=2, help="parallel runs (2)")
    parser.add_argument("--grid", default="201x201x21", help="DP grid: x x v x forces (201x201x21)")
    parser.add_argument("--quick", action="store_true", help="2 seeds x 6 episodes, a coarse grid (a smoke test)")
    args = parser.parse_args()
    if args.quick:
        args.seeds, args.episodes, args.grid, args.jobs = 2, 6, "101x101x11", 1
    seeds = list(range(args.seed_start, args.seed_start + args.seeds))
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        runs = list(pool.map(one_run, seeds, [args.episodes] * len(seeds)))
    late_from = min(15, args.episodes // 2)
    first_ok, worse, planned_mean, random_mean = [], [], [], []
    for run in runs:
        planned = [(ok, r) for ok, r, k in zip(run["success"], run["returns"], run["kinds"], strict=True)
                   if k == "planned"]
        randoms = [r for r, k in zip(run["returns"], run["kinds"], strict=True) if k != "planned"]
        first_ok.append(bool(planned) and planned[0][0])
        planned_mean.append(float(np.mean([r for _, r in planned])))
        random_mean.append(float(np.mean(randoms)))
        if planned_mean[-1] < random_mean[-1]:
            worse.append(run["seed"])
        print(f"seed {run['seed']}: late mean return {np.mean(run['returns'][late_from:]):.2f}, planned "
              f"{planned_mean[-1]:.2f} vs random {random_mean[-1]:.2f}, {run['cpu_s']:.1f} s CPU", flush=True)
    late = [float(np.mean(r["returns"][late_from:])) for r in runs]
    starts = np.array([s for r in runs for s in r["starts"][late_from:]])
    nx, nv, na = (int(x) for x in args.grid.split("x"))
    t0 = time.process_time()
    dp = GridDP(nx, nv, na).solve()
    optimum = float(np.mean(returns_from(starts, dp.policy)))
    dp_s = time.process_time() - t0
    sign_full = float(np.mean(returns_from(starts, lambda x, v: math.copysign(1.0, v) if v else 1.0)))
    sign_half = float(np.mean(returns_from(starts, lambda x, v: math.copysign(0.5, v) if v else 0.5)))
    gap = check_against_gymnasium(starts[0], np.random.default_rng(0).uniform(-1, 1, STEPS))
    command = "python examples/bench_mountaincar.py" + (" --quick" if args.quick else "" if (
        args.seeds, args.seed_start, args.episodes) == (20, 0, 30) else
        f" --seeds {args.seeds} --seed-start {args.seed_start} --episodes {args.episodes}")
    print()
    print(f"MountainCarContinuous-v0, seeds {seeds[0]}-{seeds[-1]} x {args.episodes} episodes (3 random, then "
          f"planned), gymnasium's random starts; late = episodes {late_from + 1}-{args.episodes}; `{command}`")
    print()
    print("| controller | flag in the first planned episode | late mean return | planned vs random (mean) | "
          "runs planned worse than random |")
    print("|---|---|---|---|---|")
    print(f"| **qreason** (`mountaincar.toml`) | {sum(first_ok)} / {len(runs)} | **{np.mean(late):.2f}** (runs "
          f"{min(late):.1f} .. {max(late):.1f}) | {np.mean(planned_mean):.2f} vs {np.mean(random_mean):.2f} | "
          f"{len(worse)} {worse if worse else ''} |")
    print(f"| grid DP optimum, same {len(starts)} starts ({nx}x{nv} grid, {na} forces) | - | {optimum:.2f} | - | - |")
    print(f"| force = sign(v), same starts | - | {sign_full:.2f} | - | - |")
    print(f"| force = 0.5 sign(v), same starts | - | {sign_half:.2f} | - | - |")
    for name, value in ZOO.items():
        print(f"| {name} (RL Baselines3 Zoo, published) | - | {value:.1f} | - | - |")
    print()
    print(f"A run's CPU time: median {np.median([r['cpu_s'] for r in runs]):.1f} s; the DP {dp_s:.0f} s (its step "
          f"matches gymnasium's to {gap:.1e}).")


if __name__ == "__main__":
    main()
