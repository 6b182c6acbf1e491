"""Benchmark on gymnasium's own Pendulum-v1: seeds x episodes of the loop, a grid dynamic-programming
optimum on the same starts, the published RL returns, as a Markdown table.

Run: ``python examples/bench_pendulum.py`` (20 seeds x 40 episodes, gymnasium's random starts; a
few minutes on one core; ``--seeds 4 --episodes 10`` for a quick look).

- **qreason**: ``qreason train --domain pendulum`` (the shipped ``pendulum.toml``), one run per
  seed. A run *succeeds* in an episode when ``|theta| <= 10 deg`` over the episode's last 2.5 s;
  the table gives by which planned episode every run first succeeded, the share of late episodes
  (the second half) that succeeded, and the late mean return: the mean over runs of the mean over
  late episodes of Pendulum-v1's return (the sum of its own 200 rewards).
- **Grid DP optimum**: finite-horizon (200 steps) value iteration on a ``theta x theta_dot`` grid
  of Pendulum-v1's exact dynamics and reward (bilinear interpolation, periodic in theta), then the
  greedy policy of the time-varying value functions run on the true dynamics from the *same start
  states* as the late episodes; its mean return is the reference (an achievable return, so a lower
  bound on the optimum that tightens with the grid). Below the table: the gap to it per late episode,
  by the start's angle from upright (where the return is lost).
- **RL Baselines3 Zoo** (``benchmark.md``, not re-run here): the published mean returns of the
  tuned agents on Pendulum-v1.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

import numpy as np

G, MAX_SPEED, MAX_TORQUE, DT, STEPS = 10.0, 8.0, 2.0, 0.05, 200
ZOO = {"TD3": -151.9, "DDPG": -152.1, "SAC": -157.0, "PPO": -172.2}


# -- the loop ------------------------------------------------------------------------------------------
class _RecordingPlant:
    """The task's plant, remembering the environment's exact start state of every episode."""

    def __init__(self, plant) -> None:
        self.plant, self.starts = plant, []

    def reset(self, rng: np.random.Generator) -> np.ndarray:
        obs = self.plant.reset(rng)
        self.starts.append(np.array(self.plant.env.unwrapped.state, dtype=float))
        return obs

    def step(self, controls: np.ndarray):
        return self.plant.step(controls)


def one_run(seed: int, episodes: int, pump: str = "single") -> dict:
    """Train one seed (the description's settings, the field's pump ``pump``); return its returns,
    successes, episode kinds, start states and CPU time."""
    from qreason.domainfile import domain_settings
    from qreason.domains import get_task
    from qreason.learner import Learner, LearnerSettings

    task = get_task("pendulum")
    plant = _RecordingPlant(task.make_plant())
    task = dataclasses.replace(task, make_plant=lambda: plant)
    settings = domain_settings(task, LearnerSettings(seed=seed))
    learner = Learner(task, dataclasses.replace(settings, execution=dataclasses.replace(settings.execution, pump=pump)))
    start = time.process_time()
    kinds, success, returns, cpu = [], [], [], []
    for _ in range(episodes):
        t0 = time.process_time()
        s = learner.run_episode()
        cpu.append(time.process_time() - t0)
        kinds.append(s.kind)
        success.append(s.balanced)
        returns.append(float(np.sum(learner.traces[-1].rewards)))
    return {"seed": seed, "kinds": kinds, "success": success, "returns": returns, "starts": plant.starts,
            "cpu_s": time.process_time() - start, "episode_cpu_s": cpu}


# -- the grid dynamic-programming optimum ------------------------------------------------------------------
def _step(th: np.ndarray, w: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pendulum-v1's step (g = 10, m = l = 1): next theta, next theta_dot, the reward of the step."""
    u = np.clip(u, -MAX_TORQUE, MAX_TORQUE)
    reward = -(((th + math.pi) % (2 * math.pi) - math.pi) ** 2 + 0.1 * w**2 + 0.001 * u**2)
    w2 = np.clip(w + (3 * G / 2 * np.sin(th) + 3.0 * u) * DT, -MAX_SPEED, MAX_SPEED)
    return th + w2 * DT, w2, reward


class GridDP:
    """Finite-horizon value iteration on a periodic ``theta`` x clipped ``theta_dot`` grid.

    :param n_theta: grid points over ``[-pi, pi)``.
    :param n_speed: grid points over ``[-8, 8]``.
    :param n_actions: torques, evenly spaced over ``[-2, 2]``.
    """

    def __init__(self, n_theta: int = 401, n_speed: int = 321, n_actions: int = 41) -> None:
        self.th = -math.pi + 2 * math.pi * np.arange(n_theta) / n_theta
        self.w = np.linspace(-MAX_SPEED, MAX_SPEED, n_speed)
        self.u = np.linspace(-MAX_TORQUE, MAX_TORQUE, n_actions)
        th, w, u = np.meshgrid(self.th, self.w, self.u, indexing="ij")
        th2, w2, self.reward = _step(th, w, u)
        self.index, self.weight = self._interpolation(th2, w2)
        self.values: list[np.ndarray] = []

    def _interpolation(self, th: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flat indices ``(..., 4)`` and bilinear weights of the grid cells holding ``(th, w)``."""
        nt, nw = len(self.th), len(self.w)
        x = (th + math.pi) / (2 * math.pi) * nt
        i0 = np.floor(x).astype(np.int64)
        fx = x - i0
        i0, i1 = i0 % nt, (i0 + 1) % nt
        y = np.clip((w + MAX_SPEED) / (2 * MAX_SPEED) * (nw - 1), 0, nw - 1 - 1e-9)
        j0 = np.floor(y).astype(np.int64)
        fy = y - j0
        index = np.stack([i0 * nw + j0, i0 * nw + j0 + 1, i1 * nw + j0, i1 * nw + j0 + 1], axis=-1)
        weight = np.stack([(1 - fx) * (1 - fy), (1 - fx) * fy, fx * (1 - fy), fx * fy], axis=-1)
        return index.astype(np.int32), weight.astype(np.float32)

    def solve(self, steps: int = STEPS) -> GridDP:
        """``values[k]``: the best return of the remaining ``k`` steps, ``k = 0..steps``."""
        v = np.zeros(len(self.th) * len(self.w), dtype=np.float32)
        self.values = [v]
        for _ in range(steps):
            q = self.reward + np.einsum("...k,...k->...", v[self.index], self.weight)
            v = q.max(axis=-1).ravel().astype(np.float32)
            self.values.append(v)
        return self

    def returns(self, starts: np.ndarray) -> np.ndarray:
        """The return of the greedy time-varying policy over ``STEPS`` true steps from each start."""
        th, w = starts[:, 0].astype(float), starts[:, 1].astype(float)
        total = np.zeros(len(th))
        steps = len(self.values) - 1
        for t in range(steps):
            v = self.values[steps - t - 1]
            th2, w2, r = _step(th[:, None], w[:, None], self.u[None, :])
            index, weight = self._interpolation(th2, w2)
            best = np.argmax(r + np.einsum("...k,...k->...", v[index], weight), axis=1)
            th, w, reward = _step(th, w, self.u[best])
            total += reward
        return total


def check_against_gymnasium(start: np.ndarray, torques: np.ndarray) -> float:
    """The largest one-step difference (state or reward) between this module's step and gymnasium's
    Pendulum-v1 along one run of ``torques`` from ``start``."""
    import gymnasium as gym

    env = gym.make("Pendulum-v1").unwrapped
    env.reset(seed=0)
    env.state = np.array(start, dtype=float)
    worst = 0.0
    for u in torques:
        th, w = np.array([env.state[0]]), np.array([env.state[1]])
        _, reward, *_ = env.step(np.array([u], dtype=np.float32))
        th, w, mine = _step(th, w, np.array([float(np.float32(u))]))
        worst = max(worst, abs(float(mine[0]) - reward), float(np.abs(env.state - [th[0], w[0]]).max()))
    return worst


# -- the table ---------------------------------------------------------------------------------------------
def main() -> None:
    """Run the benchmark and print the Markdown table."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=20, help="runs (seeds 0..N-1; 20)")
    parser.add_argument("--seed-start", "--first-seed", dest="first_seed", type=int, default=0,
                        help="the first seed (0); e.g. 100 for seeds never developed on")
    parser.add_argument("--episodes", type=int, default=40, help="episodes per run, 3 random ones first (40)")
    parser.add_argument("--pump", choices=("single", "search"), default="single",
                        help="how the field's swing turns a pump's swings (the description's single; README)")
    parser.add_argument("--grid", default="401x321x41", help="DP grid: theta x theta_dot x torques (401x321x41)")
    args = parser.parse_args()
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    runs = []
    for seed in seeds:
        run = one_run(seed, args.episodes, args.pump)
        runs.append(run)
        late = run["returns"][args.episodes // 2 :]
        print(f"seed {seed}: late mean return {np.mean(late):.1f}, {run['cpu_s']:.1f} s CPU", flush=True)
    half = args.episodes // 2
    first_ok = []
    for run in runs:
        planned = [ok for ok, kind in zip(run["success"], run["kinds"], strict=True) if kind == "planned"]
        first_ok.append(next((i + 1 for i, ok in enumerate(planned) if ok), None))
    late_returns = [float(np.mean(r["returns"][half:])) for r in runs]
    late_success = np.mean([np.mean(r["success"][half:]) for r in runs])
    by = [f for f in first_ok if f is not None]
    nt, nw, na = (int(x) for x in args.grid.split("x"))
    t0 = time.process_time()
    dp = GridDP(nt, nw, na).solve()
    starts = np.array([s for r in runs for s in r["starts"][half:]])
    best = dp.returns(starts)
    optimum = float(np.mean(best))
    dp_s = time.process_time() - t0
    gap = check_against_gymnasium(starts[0], np.random.default_rng(0).uniform(-2, 2, STEPS))
    planned_cpu = np.median([c for r in runs for c, k in zip(r["episode_cpu_s"], r["kinds"], strict=True)
                             if k == "planned"])
    command = "python examples/bench_pendulum.py" + (
        "" if (args.seeds, args.first_seed, args.episodes) == (20, 0, 40) else
        f" --seeds {args.seeds} --seed-start {args.first_seed} --episodes {args.episodes}")
    print()
    print(f"Pendulum-v1, {len(runs)} seeds x {args.episodes} episodes (3 random, then planned), gymnasium's "
          f"random starts; late = episodes {half + 1}-{args.episodes}; `{command}`")
    print()
    print("| controller | runs succeeding | first success (planned episode) | late success | late mean return |")
    print("|---|---|---|---|---|")
    worst = max(by) if len(by) == len(runs) else "never"
    print(f"| **qreason** (`pendulum.toml`) | {len(by)} / {len(runs)} | "
          f"median {int(np.median(by)) if by else '-'}, worst {worst} | {100 * late_success:.1f} % | "
          f"**{np.mean(late_returns):.1f}** (runs {min(late_returns):.0f} .. {max(late_returns):.0f}) |")
    print(f"| grid DP optimum, same {len(starts)} starts ({nt}x{nw} grid, {na} torques) | - | - | - | "
          f"{optimum:.1f} |")
    for name, value in ZOO.items():
        print(f"| {name} (RL Baselines3 Zoo, published) | - | - | - | {value:.1f} |")
    print()
    late = np.array([x for r in runs for x in r["returns"][half:]])
    print(f"The gap to the DP on the same starts: {np.mean(best - late):.1f} per late episode; by the start's "
          "angle from upright (Pendulum-v1 starts at rest within 1 rad/s):")
    print()
    print("| start, deg from upright | late episodes | mean gap to the DP | its part of the mean gap |")
    print("|---|---|---|---|")
    angle = np.degrees(np.abs((starts[:, 0] + math.pi) % (2 * math.pi) - math.pi))
    for lo in range(0, 180, 30):
        inside = (angle >= lo) & ((angle < lo + 30) | (lo + 30 == 180))
        if inside.any():
            print(f"| {lo}-{lo + 30} | {int(inside.sum())} | {np.mean((best - late)[inside]):.1f} | "
                  f"{np.sum((best - late)[inside]) / len(late):.1f} |")
    print()
    print(f"Median CPU time of a planned episode (refinement included): {1000 * planned_cpu:.0f} ms; a run "
          f"{np.median([r['cpu_s'] for r in runs]):.1f} s; the DP {dp_s:.0f} s (its step matches gymnasium's "
          f"to {gap:.1e}).")


if __name__ == "__main__":
    main()
