"""Plot of the optimal swing-up: angle, angular speed and force of the optimal-control bound."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from qreason.io import atomic_savefig
from qreason.plots.episode import break_wraps

if TYPE_CHECKING:
    from sim.bound import BoundResult

__all__ = ["plot_bound"]


def bound_figure(result: BoundResult) -> Figure:
    """The optimal trajectory: three panels against time.

    Top: ``theta`` (deg, wrapped) of the solver and of the simulator's replay of the same forces,
    the upright band and the swing-up time. Middle: ``theta_dot`` (deg/s) with the speed limit.
    Bottom: the force (N) as a step function with the force limit.

    :param result: the bound from :func:`sim.bound.optimal_bound`.
    """
    params = result.params
    t = result.time_s
    band = result.upright_tolerance_deg
    fig = Figure(figsize=(8, 7))
    axes = fig.subplots(3, 1, sharex=True)

    ax = axes[0]
    for theta, style in (
        (result.theta_rad, {"color": "tab:blue", "lw": 1.4, "label": "solver"}),
        (result.replay_theta_rad, {"color": "black", "lw": 0.9, "ls": "--", "label": "simulator replay"}),
    ):
        deg = np.degrees(theta)
        ax.plot(*break_wraps(t, deg, 360.0), **style)
    ax.axhspan(-band, band, color="tab:green", alpha=0.12, label=f"|theta| <= {band:g} deg")
    if result.swing_up_time_s is not None:
        for a in axes:
            a.axvline(result.swing_up_time_s, color="tab:green", lw=0.9, ls=":")
        ax.annotate(
            f"upright from {result.swing_up_time_s:.2f} s",
            (result.swing_up_time_s, 100),
            xytext=(6, 0),
            textcoords="offset points",
            fontsize=9,
            color="tab:green",
        )
    ax.set_ylabel("theta [deg]")
    ax.set_ylim(-185, 185)
    ax.set_yticks([-180, -90, 0, 90, 180])
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)

    ax = axes[1]
    cap_deg = math.degrees(params.max_speed_rad_s)
    ax.plot(t, np.degrees(result.theta_dot_rad_s), color="tab:green", lw=1.2)
    for sign in (-1, 1):
        ax.axhline(sign * cap_deg, color="tab:gray", lw=0.8, ls="--")
    ax.set_ylabel("theta_dot [deg/s]")
    ax.grid(alpha=0.3)

    ax = axes[2]
    ax.step(t[:-1], result.forces_n, where="post", color="tab:red", lw=1.0)
    for sign in (-1, 1):
        ax.axhline(sign * params.force_limit_n, color="tab:gray", lw=0.8, ls="--")
    ax.set_ylabel("F [N]")
    ax.set_xlabel("time [s]")
    ax.grid(alpha=0.3)

    plural = "s" if len(result.starts) != 1 else ""
    axes[0].set_title(
        f"optimal swing-up: episode reward {result.bound:.4f} "
        f"(best of {len(result.starts)} start{plural}; replay {result.replay_reward:.4f})",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def plot_bound(result: BoundResult, path: str | os.PathLike[str]) -> Path:
    """Draw :func:`bound_figure` to ``path`` (atomically; the format from the suffix)."""
    return atomic_savefig(bound_figure(result), path, dpi=110)
