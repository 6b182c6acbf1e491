"""``model.png``: the samples coloured by their Padé label, and the induced regions (paper, Figure 2).

Top panel: every sample over the first two conditional variables (or, with one conditional
variable, that variable against the first dependent), coloured by its label (grey: no
significant label). Bottom panel: the regions of the model over the same axes, each coloured
by its constraints and annotated with them. Angles (unit ``rad``) are drawn in degrees; a region
that wraps across +-180 degrees is drawn as its two parts.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Patch, Rectangle

from qreason.io import atomic_savefig
from qreason.model import QualitativeModel, VariableInfo

if TYPE_CHECKING:
    from qreason.regions import Induction

__all__ = ["model_figure", "plot_model"]

_COLOURS = ["tab:blue", "tab:red", "tab:green", "tab:orange", "tab:purple", "tab:brown", "tab:pink"]


def _to_plot(values: np.ndarray | float, info: VariableInfo) -> np.ndarray | float:
    return np.degrees(values) if info.unit == "rad" else values


def _axis_label(name: str, info: VariableInfo) -> str:
    if info.unit == "rad":
        return f"{name} (deg)"
    return f"{name} ({info.unit})" if info.unit else name


def _spans(model: QualitativeModel, name: str, data_range: tuple[float, float]) -> list:
    """Per region, the list of ``(low, high)`` pieces it covers along ``name`` (plot units)."""
    info = model.variables.get(name, VariableInfo())
    out = []
    for region in model.regions:
        low, high = region.conditions.get(name, (None, None))
        if info.period is not None:
            half = 0.5 * info.period
            lo = -half if low is None else low
            hi = half if high is None else high
            pieces = [(lo, half), (-half, hi)] if lo > hi else [(lo, hi)]
        else:
            lo = data_range[0] if low is None else max(low, data_range[0])
            hi = data_range[1] if high is None else min(high, data_range[1])
            pieces = [(lo, hi)] if lo < hi else []
        out.append([(float(_to_plot(a, info)), float(_to_plot(b, info))) for a, b in pieces])
    return out


def model_figure(induction: Induction) -> Figure:
    """Draw the samples and the regions of an induction; returns the matplotlib figure.

    :param induction: the result of :func:`qreason.regions.induce_full`.
    """
    from qreason.regions import label_names

    model, samples, settings = induction.model, induction.samples, induction.settings
    c_names = list(settings.c)
    x_name = c_names[0]
    y_name = c_names[1] if len(c_names) > 1 else settings.y[0]
    x_info = model.variables.get(x_name, VariableInfo())
    y_info = model.variables.get(y_name, VariableInfo())
    xs = np.asarray(_to_plot(samples[x_name], x_info))
    ys = np.asarray(_to_plot(samples[y_name], y_info))
    names = label_names(induction.classes)
    colour = {cons: _COLOURS[i % len(_COLOURS)] for i, cons in enumerate(induction.classes)}

    fig = Figure(figsize=(8.0, 8.0))
    top, bottom = fig.subplots(2, 1, sharex=True)
    unlabelled = induction.labels < 0
    top.scatter(xs[unlabelled], ys[unlabelled], s=4, c="lightgrey", label="no significant sign")
    for i, cons in enumerate(induction.classes):
        mask = induction.labels == i
        top.scatter(xs[mask], ys[mask], s=4, c=colour[cons], label=f"{names[i]} ({int(mask.sum())})")
    top.set_ylabel(_axis_label(y_name, y_info))
    pairs = ", ".join(f"d{y}/d{x}" for x in settings.x for y in settings.y)
    top.set_title(f"{len(samples)} samples, coloured by the sign of {pairs}")
    top.legend(loc="upper right", fontsize=8, markerscale=3)

    x_range = (float(samples[x_name].min()), float(samples[x_name].max()))
    y_range = (float(samples[y_name].min()), float(samples[y_name].max()))
    x_spans = _spans(model, x_name, x_range)
    y_spans = _spans(model, y_name, y_range) if y_name in c_names else [
        [(float(_to_plot(y_range[0], y_info)), float(_to_plot(y_range[1], y_info)))]
    ] * len(model.regions)
    handles = []
    for region, xsp, ysp in zip(model.regions, x_spans, y_spans, strict=True):
        col = colour.get(region.constraints, "lightgrey")
        for x0, x1 in xsp:
            for y0, y1 in ysp:
                bottom.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor=col, alpha=0.35,
                                           edgecolor="black", linewidth=0.8))
        if xsp and ysp:
            x0, x1 = max(xsp, key=lambda s: s[1] - s[0])
            y0, y1 = max(ysp, key=lambda s: s[1] - s[0])
            text = "\n".join(str(c) for c in region.constraints) or "no constraint"
            bottom.text(0.5 * (x0 + x1), 0.5 * (y0 + y1), text, ha="center", va="center", fontsize=8)
        handles.append(Patch(facecolor=col, alpha=0.35, edgecolor="black",
                             label=f"if {model.condition_text(region)}"))
    for info, setter, (lo, hi) in ((x_info, bottom.set_xlim, x_range), (y_info, bottom.set_ylim, y_range)):
        if info.period is not None:
            half = float(_to_plot(0.5 * info.period, info))
            setter(-half, half)
        else:
            pad = 0.02 * (hi - lo)
            setter(float(_to_plot(lo - pad, info)), float(_to_plot(hi + pad, info)))
    bottom.set_xlabel(_axis_label(x_name, x_info))
    bottom.set_ylabel(_axis_label(y_name, y_info))
    relevant = ", ".join(model.relevant) or "none"
    bottom.set_title(f"{len(model.regions)} operating regions (variables that matter: {relevant})")
    bottom.legend(handles=handles, loc="upper right", fontsize=7)
    if x_info.unit == "rad":
        bottom.set_xticks(np.arange(-180, 181, 45 if math.isclose(x_info.period or 0, 2 * math.pi) else 30))
    fig.tight_layout()
    return fig


def plot_model(induction: Induction, path: str | os.PathLike[str]) -> Path:
    """Draw :func:`model_figure` to ``path`` (atomically).

    :param induction: the result of :func:`qreason.regions.induce_full`.
    :param path: the output file (``model.png``).
    """
    return atomic_savefig(model_figure(induction), path, dpi=120)
