"""Plot of one episode: theta, theta_dot and the force against time."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from qreason.io import atomic_savefig

__all__ = ["plot_trajectory"]


def trajectory_figure(
    time_s: np.ndarray,
    theta_rad: np.ndarray,
    theta_dot_rad_s: np.ndarray,
    force_n: np.ndarray,
    title: str = "",
) -> Figure:
    """Three stacked panels: angle in degrees, angular speed in deg/s, force in N.

    :param time_s: times of the observed states (``T + 1`` values).
    :param theta_rad: observed angles (``T + 1``), wrapped to ``(-pi, pi]``.
    :param theta_dot_rad_s: observed angular speeds (``T + 1``).
    :param force_n: applied forces (``T``), drawn as a step function over each period.
    """
    fig = Figure(figsize=(8, 6.5))
    axes = fig.subplots(3, 1, sharex=True)
    axes[0].plot(time_s, np.degrees(theta_rad), color="tab:blue", lw=1.2)
    axes[0].set_ylabel("theta [deg]")
    axes[0].set_ylim(-185, 185)
    axes[0].set_yticks([-180, -90, 0, 90, 180])
    axes[0].grid(alpha=0.3)
    axes[1].plot(time_s, np.degrees(theta_dot_rad_s), color="tab:green", lw=1.2)
    axes[1].set_ylabel("theta_dot [deg/s]")
    axes[1].grid(alpha=0.3)
    axes[2].step(time_s[:-1], force_n, where="post", color="tab:red", lw=1.0)
    axes[2].set_ylabel("F [N]")
    axes[2].set_xlabel("time [s]")
    axes[2].grid(alpha=0.3)
    if title:
        axes[0].set_title(title)
    fig.tight_layout()
    return fig


def plot_trajectory(
    time_s: np.ndarray,
    theta_rad: np.ndarray,
    theta_dot_rad_s: np.ndarray,
    force_n: np.ndarray,
    path: str | os.PathLike[str],
    title: str = "",
) -> Path:
    """Draw :func:`trajectory_figure` to ``path`` (atomically; the format from the suffix)."""
    return atomic_savefig(trajectory_figure(time_s, theta_rad, theta_dot_rad_s, force_n, title), path, dpi=110)
