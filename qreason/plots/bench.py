"""The paper's Figure 5: mean episode reward against episode, per algorithm, with a 95% band."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from qreason.io import atomic_savefig

__all__ = ["plot_figure5"]

_COLOURS = {
    "qualitative": "tab:red",
    "qualitative-plain": "tab:orange",
    "observed-only": "tab:purple",
    "ddpg": "tab:blue",
}


def figure5_figure(curves: dict[str, np.ndarray], bound: float | None = None) -> Figure:
    """Draw each algorithm's mean curve (runs x episodes) with its 95% interval, and the bound.

    :param curves: algorithm -> episode rewards, one row per run.
    :param bound: the optimal-control bound (a dashed line), if known.
    """
    fig = Figure(figsize=(8, 4.5))
    ax = fig.subplots()
    for algo, rows in curves.items():
        mean = rows.mean(axis=0)
        half = 1.96 * rows.std(axis=0, ddof=1) / np.sqrt(rows.shape[0]) if rows.shape[0] > 1 else 0 * mean
        x = np.arange(1, mean.size + 1)
        colour = _COLOURS.get(algo)
        ax.plot(x, mean, color=colour, lw=1.4, label=f"{algo} ({rows.shape[0]} runs)")
        ax.fill_between(x, mean - half, mean + half, color=colour, alpha=0.2, lw=0)
    if bound is not None:
        ax.axhline(bound, color="black", ls="--", lw=1.0, label=f"optimal-control bound ({bound:.3f})")
    ax.set_xlabel("episode")
    ax.set_ylabel("episode reward (mean of 300 step rewards)")
    ax.set_title("Mean episode reward with a 95% interval (the paper's Figure 5)")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    return fig


def plot_figure5(curves: dict[str, np.ndarray], path: str | os.PathLike[str], bound: float | None = None) -> Path:
    """Draw :func:`figure5_figure` to ``path`` (atomically; the format from the suffix)."""
    return atomic_savefig(figure5_figure(curves, bound), path, dpi=110)
