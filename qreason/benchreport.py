"""The report of a benchmark sweep: the paper's Figure 5 and a Markdown table (:func:`report`).

>>> # table = report(load_results("runs/bench"), "runs/bench", bound=-1.396)
"""

from __future__ import annotations

import os
import statistics
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["RANDOM_REWARD", "ALGORITHM_ORDER", "report"]

#: The mean episode reward of uniformly random forces on the cart-pole (the "0%" of the table).
RANDOM_REWARD = -8.38
#: The order algorithms are listed in (the names of :data:`qreason.bench.ALGORITHMS`).
ALGORITHM_ORDER = ("qualitative", "qualitative-plain", "observed-only", "ddpg")


def _curves(results: list[dict[str, Any]], algo: str) -> np.ndarray:
    rows = [r["rewards"] for r in results if r["algo"] == algo]
    n = min(len(r) for r in rows)
    return np.array([r[:n] for r in rows])


def _first_reaching(curve: np.ndarray, level: float) -> int | None:
    hits = np.flatnonzero(curve >= level)
    return int(hits[0]) + 1 if hits.size else None


def report(results: list[dict[str, Any]], out: str | os.PathLike[str], bound: float | None = None,
           level_episode: int = 150, random_reward: float | None = RANDOM_REWARD) -> str:
    """Write ``figure5.png`` and ``table.md`` for the results; return the table.

    :param bound: the optimal-control bound, drawn as a line and used as the table's "100%".
    :param level_episode: DDPG's mean reward at this episode is the level the others must reach.
    :param random_reward: the mean episode reward of random controls (the table's "0%"; ``None``:
        not known for this domain, no percentage).
    """
    from qreason.io import atomic_write_text
    from qreason.plots.bench import plot_figure5

    algos = [a for a in ALGORITHM_ORDER if any(r["algo"] == a for r in results)]
    curves = {a: _curves(results, a) for a in algos}
    ddpg = curves.get("ddpg")
    levels: dict[str, float] = {}
    if ddpg is not None and ddpg.shape[1] >= 1:
        mean = ddpg.mean(axis=0)
        at = min(level_episode, mean.size)
        levels[f"DDPG ep. {at}"] = float(mean[max(0, at - 10) : at].mean())  # its mean over episodes at-9..at
        levels["DDPG last"] = float(mean[-10:].mean())
    head = ["algorithm", "runs", "episodes"] + [f"reaches {k} ({v:.3f})" for k, v in levels.items()] + [
        "first balanced (median / worst)", "final mean reward (last 10%)", "random -> bound", "wall time / run",
        "env steps / run"]
    rows = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for algo in algos:
        runs = [r for r in results if r["algo"] == algo]
        curve = curves[algo].mean(axis=0)
        firsts = [next((i + 1 for i, b in enumerate(r["balanced"]) if b), None) for r in runs]
        known = [f for f in firsts if f is not None]
        first = f"{statistics.median(known):g} / {'never' if None in firsts else max(known)}" if known else "never"
        tail = max(1, curve.size // 10)
        final = float(curve[-tail:].mean())
        frac = "-"
        if bound is not None and random_reward is not None:
            frac = f"{100 * (final - random_reward) / (bound - random_reward):.1f}%"
        reach = [str(_first_reaching(curve, v) or "never") for v in levels.values()]
        wall = statistics.mean(r["wall_time_s"] for r in runs)
        steps = statistics.mean(r["env_steps"] for r in runs)
        rows.append("| " + " | ".join([algo, str(len(runs)), str(curve.size), *reach, first, f"{final:.3f}", frac,
                                        f"{wall:.1f} s", f"{steps:,.0f}"]) + " |")
    table = "\n".join(rows) + "\n"
    folder = Path(out)
    atomic_write_text(folder / "table.md", table)
    plot_figure5(curves, folder / "figure5.png", bound=bound)
    return table
