"""Plans drawn over the qualitative state space, like the paper's Figures 3 and 4.

The first variable's values run along x, the other variables' values make the rows (for an
angle and its rate: the angle on x, rows neg / zero / pos). Every state is a dot; the plans'
steps are arrows, the first (shortest) plan bold with its actions written on it, the others
light; a step resting on a hypothesis is dashed. A step across a circular variable's wrap
leaves one side of the grid and comes back in on the other.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Sequence
from pathlib import Path

from matplotlib.axes import Axes
from matplotlib.figure import Figure

from qreason.io import atomic_savefig
from qreason.plans import Plan, PlanStep

__all__ = ["plot_plans"]


def _grid(variables: Sequence[str], values: dict[str, list[str]]) -> tuple[dict[str, tuple[int, int]], list[str]]:
    """State name -> (column, row), and the row labels."""
    xs = values[variables[0]]
    rows = list(itertools.product(*(values[v] for v in variables[1:])))
    where = {}
    for r, rest in enumerate(rows):
        for c, x in enumerate(xs):
            where["/".join((x, *rest))] = (c, r)
    return where, ["/".join(rest) for rest in rows]


def _arrow(ax: Axes, step: PlanStep, where: dict[str, tuple[int, int]], ncols: int, **style: object) -> None:
    (x0, y0), (x1, y1) = where[step.src], where[step.dst]
    props = {
        "arrowstyle": "-|>",
        "shrinkA": 7,
        "shrinkB": 7,
        "linestyle": "--" if step.assumed else "-",
        **style,
    }
    if abs(x1 - x0) <= 1:
        ax.annotate("", (x1, y1), (x0, y0), arrowprops={**props, "connectionstyle": "arc3,rad=0.12"})
        return
    # across the wrap: out through one side of the grid, in through the other
    side = 1 if x0 > x1 else -1
    ym = (y0 + y1) / 2
    ax.annotate("", (x0 + 0.5 * side, ym), (x0, y0), arrowprops={**props, "arrowstyle": "-", "shrinkB": 0})
    ax.annotate("", (x1, y1), (x1 - 0.5 * side, ym), arrowprops={**props, "shrinkA": 0})


def plans_figure(
    plans: Sequence[Plan],
    variables: Sequence[str],
    values: dict[str, list[str]],
    title: str = "",
) -> Figure:
    """``plans`` drawn over the state grid.

    :param plans: the plans, the one to emphasise first (canonical order: the shortest).
    :param variables: the variables in state-name order (the first one runs along x).
    :param values: per variable, its value names from the lowest up.
    :param title: a title for the figure.
    """
    where, row_labels = _grid(variables, values)
    ncols, nrows = len(values[variables[0]]), len(row_labels)
    fig = Figure(figsize=(max(6.0, 1.25 * ncols + 1.5), max(2.5, 1.3 * nrows + 1.2)))
    ax = fig.subplots()
    ax.scatter([c for c, _ in where.values()], [r for _, r in where.values()], s=60, color="0.82", zorder=1)
    for plan in plans[1:]:
        for step in plan.steps:
            _arrow(ax, step, where, ncols, color="tab:blue", alpha=0.35, lw=1.0)
    if plans:
        first = plans[0]
        for step in first.steps:
            _arrow(ax, step, where, ncols, color="tab:red", lw=2.2)
            moving = [p for p in step.action.split(",") if p and not p.endswith(":std")]
            if moving:
                (x0, y0), (x1, y1) = where[step.src], where[step.dst]
                if abs(x1 - x0) > 1:
                    x1 = x0 + (0.5 if x0 > x1 else -0.5)  # type: ignore[assignment]
                ax.text(
                    (x0 + x1) / 2,
                    (y0 + y1) / 2 + 0.12,
                    ",".join(moving),
                    fontsize=8,
                    ha="center",
                    color="darkred",
                    zorder=4,
                )
        c, r = where[first.states[0]]
        ax.scatter([c], [r], s=160, color="tab:green", zorder=3, label=f"start {first.states[0]}")
        c, r = where[first.states[-1]]
        ax.scatter(
            [c],
            [r],
            s=220,
            marker="*",
            color="gold",
            edgecolor="k",
            zorder=3,
            label=f"goal {first.states[-1]}",
        )
        ax.plot([], [], color="tab:red", lw=2.2, label=f"shortest plan ({len(first)} steps)")
        if len(plans) > 1:
            ax.plot([], [], color="tab:blue", alpha=0.5, label=f"{len(plans) - 1} more plans")
        if any(s.assumed for p in plans for s in p.steps):
            ax.plot([], [], color="k", ls="--", label="assumed step (hypothesis)")
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=3, fontsize=8, frameon=False)
    ax.set_xticks(range(ncols), values[variables[0]], rotation=30, fontsize=8)
    ax.set_yticks(range(nrows), row_labels, fontsize=8)
    ax.set_xlabel(variables[0])
    ax.set_ylabel("/".join(variables[1:]))
    ax.set_xlim(-0.8, ncols - 0.2)
    ax.set_ylim(-0.6, nrows - 0.4)
    ax.grid(alpha=0.2)
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


def plot_plans(
    plans: Sequence[Plan],
    variables: Sequence[str],
    values: dict[str, list[str]],
    path: str | os.PathLike[str],
    title: str = "",
) -> Path:
    """Draw :func:`plans_figure` to ``path`` (atomically; the format from the suffix)."""
    return atomic_savefig(plans_figure(plans, variables, values, title), path, dpi=120)
