"""The settings of qualitative induction, and the inputs they name.

:class:`InductionSettings` says which variables are actions (``x``), dependents (``y``) and
conditions (``c``), which are circular, and how Padé (:class:`qreason.pade.PadeOptions`) and the
region classifier (:class:`TreeOptions`) work; :func:`make_settings` builds them, :func:`validate`
checks samples against them (:mod:`qreason.regions` induces from them).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from qreason.defaults import TREE_CCP_ALPHA
from qreason.errors import InputError
from qreason.pade import PadeOptions
from qreason.samples import Samples, wrap

__all__ = ["MIN_SAMPLES", "InductionSettings", "TreeOptions", "input_names", "make_settings", "tube_inputs",
           "validate"]

#: Fewest samples induction accepts.
MIN_SAMPLES = 20


@dataclass(frozen=True)
class TreeOptions:
    """Settings of the region classifier.

    :param ccp_alpha: cost-complexity pruning strength (on the Gini impurity).
    :param min_samples_leaf: the smallest leaf, as a fraction of the labelled samples.
    :param max_depth: the deepest tree (``None``: unlimited).
    :param max_samples: fit the tree on at most this many labelled samples, taken evenly over
        the sample order (``None``: all); bounds the cost of refining a long run's model.
    """

    ccp_alpha: float = TREE_CCP_ALPHA
    min_samples_leaf: float = 0.005
    max_depth: int | None = None
    max_samples: int | None = None

    def __post_init__(self) -> None:
        if not (self.ccp_alpha >= 0 and math.isfinite(self.ccp_alpha)):
            raise InputError(f"ccp_alpha must be a finite number >= 0, got {self.ccp_alpha!r}")
        if not (0 <= self.min_samples_leaf < 0.5):
            raise InputError(f"min_samples_leaf is a fraction in [0, 0.5), got {self.min_samples_leaf!r}")


@dataclass(frozen=True)
class InductionSettings:
    """Everything :func:`induce_full` was asked for, so that a refinement repeats it.

    :param x: the action variables.
    :param y: the dependent variables.
    :param c: the conditional variables.
    :param circular: circular variable -> its period.
    :param units: variable -> unit, for the text (circular variables of period ``2 pi``
        default to ``rad``).
    :param pade: tube regression settings.
    :param tree: region classifier settings.
    :param groups: the column of group ids for Padé's group exclusion (``None``: none).
    """

    x: tuple[str, ...]
    y: tuple[str, ...]
    c: tuple[str, ...]
    circular: Mapping[str, float] = field(default_factory=dict)
    units: Mapping[str, str] = field(default_factory=dict)
    pade: PadeOptions = field(default_factory=PadeOptions)
    tree: TreeOptions = field(default_factory=TreeOptions)
    groups: str | None = None


def validate(samples: Samples, settings: InductionSettings) -> None:
    for role, names in (("x", settings.x), ("y", settings.y), ("c", settings.c)):
        if not names:
            raise InputError(f"name at least one {role} variable")
        if len(set(names)) != len(names):
            raise InputError(f"{role} variables are repeated: {', '.join(names)}")
    overlap = set(settings.y) & (set(settings.x) | set(settings.c))
    if overlap:
        raise InputError(f"{', '.join(sorted(overlap))} cannot be both dependent and an input")
    for name, period in settings.circular.items():
        if not (isinstance(period, int | float) and math.isfinite(period) and period > 0):
            raise InputError(f"the period of circular variable {name!r} must be positive, got {period!r}")
    samples.require(list(settings.x) + list(settings.y) + list(settings.c))
    samples.require(settings.circular)
    if settings.groups is not None:
        samples.require([settings.groups], varying=False)
    need = max(MIN_SAMPLES, settings.pade.k + 2)
    if len(samples) < need:
        raise InputError(f"too few samples: {len(samples)}; induction needs at least {need}")


def input_names(settings: InductionSettings) -> list[str]:
    """The tube regression's inputs: the actions, then the conditional variables."""
    return list(dict.fromkeys(list(settings.x) + list(settings.c)))


def tube_inputs(samples: Samples, settings: InductionSettings) -> np.ndarray:
    """The ``(n, d)`` inputs of tube regression, circular ones wrapped."""
    inputs = input_names(settings)
    matrix = samples.matrix(inputs)
    for j, name in enumerate(inputs):
        period = settings.circular.get(name)
        if period is not None:
            matrix[:, j] = wrap(matrix[:, j], period)
    return matrix


def make_settings(
    x: Sequence[str],
    y: Sequence[str],
    c: Sequence[str],
    circular: Mapping[str, float] | Sequence[str] | None = None,
    **options: object,
) -> InductionSettings:
    """Build :class:`InductionSettings`; ``circular`` may be names (period ``2 pi``) or a mapping.

    :param x: the action variables.
    :param y: the dependent variables.
    :param c: the conditional variables.
    :param circular: the circular variables.
    :param options: ``units``, ``pade``, ``tree``, ``groups`` (``None`` values take defaults).
    """
    if circular is None:
        periods: dict[str, float] = {}
    elif isinstance(circular, Mapping):
        periods = {str(k): float(v) for k, v in circular.items()}
    else:
        periods = {str(k): 2 * math.pi for k in circular}
    settings = InductionSettings(tuple(x), tuple(y), tuple(c), periods)
    given = {k: v for k, v in options.items() if v is not None}
    if "units" in given:
        given["units"] = dict(given["units"])  # type: ignore[call-overload]
    return replace(settings, **given)  # type: ignore[arg-type]
