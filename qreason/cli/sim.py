"""``qreason sim``: run one episode of the cart-pole with a simple policy and write it out."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from qreason.errors import InputError
from qreason.io import atomic_write_text, ensure_dir

_COLUMNS = ("t_s", "x_m", "x_dot_m_s", "theta_rad", "theta_dot_rad_s", "force_n", "reward")


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``sim`` parser."""
    p = sub.add_parser(
        "sim",
        help="run one cart-pole episode (zero or random force) and write its trajectory",
        description="Run one 300-step episode of the cart-pole from hanging down and write "
        "trajectory.csv (named columns) and trajectory.png (theta, theta_dot and F against time).",
    )
    p.add_argument("--policy", choices=["zero", "random"], default="random",
                   help="zero: F = 0 N; random: a uniform force in [-100, 100] N each step (default)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random policy (default 0)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the episode, write the files, print a one-line summary."""
    from qreason.plots.trajectory import plot_trajectory
    from sim.cartpole import CartPole

    if args.seed < 0:
        raise InputError(f"--seed must be >= 0, got {args.seed}")
    out = ensure_dir(args.out)
    pole = CartPole()
    import numpy as np

    rng = np.random.default_rng(args.seed)
    steps = pole.params.episode_steps
    limit = pole.params.force_limit_n
    forces = np.zeros(steps) if args.policy == "zero" else rng.uniform(-limit, limit, size=steps)

    start = time.perf_counter()
    rows = np.zeros((steps + 1, len(_COLUMNS)))
    rows[0, 1:5] = pole.reset()
    for k in range(steps):
        _, _, r = pole.step(forces[k])
        rows[k + 1, 1:5] = pole.state
        rows[k + 1, 6] = r
        rows[k, 5] = forces[k]
    wall_s = time.perf_counter() - start
    rows[:, 0] = np.arange(steps + 1) * pole.params.dt_s
    rows[steps, 5] = np.nan  # no force is applied after the last state
    rows[0, 6] = np.nan  # no step reached the start state

    lines = [",".join(_COLUMNS)]
    lines += [",".join(f"{v:.10g}" for v in row) for row in rows]
    csv_path = atomic_write_text(Path(out) / "trajectory.csv", "\n".join(lines) + "\n")
    episode_reward = float(np.mean(rows[1:, 6]))
    png_path = plot_trajectory(
        rows[:, 0], rows[:, 3], rows[:, 4], forces, Path(out) / "trajectory.png",
        title=f"policy {args.policy}, seed {args.seed}: episode reward {episode_reward:.3f}",
    )
    print(f"policy {args.policy} seed {args.seed}: {steps} steps in {wall_s * 1e3:.1f} ms, "
          f"episode reward {episode_reward:.4f} (mean of {steps} step rewards)")
    print(f"wrote {csv_path} and {png_path}")
    return 0
