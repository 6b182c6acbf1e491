"""One episode against time: every variable and every control, units on every axis, a reference beside it."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from qreason.domain import Domain
from qreason.io import atomic_savefig
from qreason.quantity import display_scale, display_unit
from qreason.reference import Reference

__all__ = ["episode_figure", "plot_episode", "break_wraps"]


def break_wraps(t: np.ndarray, y: np.ndarray, span: float | None) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` with a NaN gap where ``y`` jumps by more than half of ``span``, a wrapped variable
    crossing its cut (``span`` 360 for degrees), so no line crosses the plot; ``None``: no wrap."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    if span is None:
        return t, y
    jumps = np.flatnonzero(np.abs(np.diff(y)) > span / 2)
    return np.insert(t, jumps + 1, np.nan), np.insert(y, jumps + 1, np.nan)


def _axis_label(name: str, unit: str) -> str:
    shown = display_unit(unit)
    return f"{name} [{shown}]" if shown else name


def episode_figure(observations: np.ndarray, controls: np.ndarray, domain: Domain, *,
                   reference: Reference | None = None, reward: float | None = None, title: str = "",
                   wrapped: Sequence[str] = ()) -> Figure:
    """A panel per variable and per control against time (s), in display units (degrees for radians).

    :param observations: the episode's observations, ``(T + 1, k)`` in the domain's variable order.
    :param controls: the controls applied, ``(T, m)``, drawn as steps over each period.
    :param domain: names, units and the control period.
    :param reference: a trajectory drawn dashed beside it (e.g. the optimal-control bound).
    :param reward: the episode's reward, for the legend.
    :param wrapped: the circular variables (no line drawn across their wrap).
    """
    obs = np.asarray(observations, dtype=float)
    u = np.asarray(controls, dtype=float).reshape(len(obs) - 1, -1)
    dt = domain.dt_s
    t = np.arange(len(obs)) * dt
    rows = len(domain.variables) + len(domain.controls)
    fig = Figure(figsize=(8, 1.9 * rows + 0.8))
    axes = np.atleast_1d(fig.subplots(rows, 1, sharex=True))
    learned = "learned episode" + (f" (reward {reward:.4f})" if reward is not None else "")
    shown = "" if reference is None else reference.label + (
        f" (reward {reference.reward:.4f})" if reference.reward is not None else "")
    for ax, (j, var) in zip(axes, enumerate(domain.variables), strict=False):
        k = display_scale(var.unit)
        span = var.high - var.low if var.name in wrapped and var.low is not None and var.high is not None else None
        ax.plot(*break_wraps(t, obs[:, j] * k, None if span is None else span * k), color="tab:blue", lw=1.2,
                label=learned)
        if reference is not None and var.name in reference.variables:
            ref = reference.variables[var.name] * k
            ax.plot(*break_wraps(np.arange(len(ref)) * reference.dt_s, ref, None if span is None else span * k),
                    color="0.35", ls="--", lw=1.0, label=shown)
        ax.set_ylabel(_axis_label(var.name, var.unit))
        ax.grid(alpha=0.3)
    for ax, (j, c) in zip(axes[len(domain.variables):], enumerate(domain.controls), strict=True):
        ax.step(t[:-1], u[:, j], where="post", color="tab:red", lw=1.0, label=learned)
        if reference is not None and c.name in reference.controls:
            ref = reference.controls[c.name]
            ax.step(np.arange(len(ref)) * reference.dt_s, ref, where="post", color="0.35", ls="--", lw=1.0,
                    label=shown)
        ax.set_ylim(c.low - 0.05 * (c.high - c.low), c.high + 0.05 * (c.high - c.low))
        ax.set_ylabel(_axis_label(c.name, c.unit))
        ax.grid(alpha=0.3)
    axes[0].legend(loc="lower right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    if title:
        axes[0].set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


def plot_episode(observations: np.ndarray, controls: np.ndarray, domain: Domain, path: str | os.PathLike[str], *,
                 reference: Reference | None = None, reward: float | None = None, title: str = "",
                 wrapped: Sequence[str] = ()) -> Path:
    """Draw :func:`episode_figure` to ``path`` (atomically; the format from the suffix)."""
    fig = episode_figure(observations, controls, domain, reference=reference, reward=reward, title=title,
                         wrapped=wrapped)
    return atomic_savefig(fig, path, dpi=110)
