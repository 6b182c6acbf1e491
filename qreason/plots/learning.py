"""Learning curves and episode strips of a training run."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from qreason.io import atomic_savefig

__all__ = ["plot_learning_curve", "plot_episode_strip"]


def learning_curve_figure(
    episode_rewards: Sequence[float],
    balanced: Sequence[bool],
    experimentation_episodes: int = 0,
    references: dict[str, float] | None = None,
    title: str = "",
    success_label: str = "balanced",
) -> Figure:
    """Episode reward against episode; balanced episodes filled, the others hollow.

    :param experimentation_episodes: the first episodes of random experimentation (shaded).
    :param references: label -> reward drawn as horizontal lines (e.g. the optimal bound).
    :param success_label: what a successful episode is called in the legend (``reached`` for a reach goal).
    """
    rewards = np.asarray(episode_rewards, dtype=float)
    episodes = np.arange(1, len(rewards) + 1)
    ok = np.asarray(balanced, dtype=bool)
    fig = Figure(figsize=(8, 4))
    ax = fig.subplots()
    if experimentation_episodes:
        ax.axvspan(0.5, experimentation_episodes + 0.5, color="0.92", label="experimentation")
    ax.plot(episodes, rewards, color="tab:blue", lw=1.0)
    ax.scatter(episodes[ok], rewards[ok], color="tab:blue", s=18, label=success_label, zorder=3)
    ax.scatter(episodes[~ok], rewards[~ok], facecolors="white", edgecolors="tab:blue", s=18,
               label=f"not {success_label}", zorder=3)
    for i, (label, value) in enumerate(sorted((references or {}).items())):
        ax.axhline(value, color=f"C{i + 2}", ls="--", lw=1.0, label=f"{label} ({value:.3f})")
    ax.set_xlabel("episode")
    ax.set_ylabel("episode reward (mean of step rewards)")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return fig


def plot_learning_curve(
    episode_rewards: Sequence[float],
    balanced: Sequence[bool],
    path: str | os.PathLike[str],
    experimentation_episodes: int = 0,
    references: dict[str, float] | None = None,
    title: str = "",
    success_label: str = "balanced",
) -> Path:
    """Draw :func:`learning_curve_figure` to ``path`` (atomically; the format from the suffix)."""
    return atomic_savefig(learning_curve_figure(episode_rewards, balanced, experimentation_episodes, references,
                                                title, success_label), path, dpi=110)


def episode_strip_figure(frames: Sequence[np.ndarray], times_s: Sequence[float]) -> Figure:
    """A row of rendered frames with their times (a still 'film strip' of an episode)."""
    n = len(frames)
    fig = Figure(figsize=(1.6 * n, 1.6))
    axes = fig.subplots(1, n)
    for ax, frame, t in zip(np.atleast_1d(axes), frames, times_s, strict=True):
        ax.imshow(frame)
        ax.set_title(f"{t:.1f} s", fontsize=8)
        ax.axis("off")
    fig.tight_layout()
    return fig


def plot_episode_strip(frames: Sequence[np.ndarray], times_s: Sequence[float], path: str | os.PathLike[str]) -> Path:
    """Draw :func:`episode_strip_figure` to ``path`` (atomically; the format from the suffix)."""
    return atomic_savefig(episode_strip_figure(frames, times_s), path, dpi=100)
