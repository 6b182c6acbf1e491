"""The goal of a task: a state to reach and hold (``held``), or a region to enter (``reach``).

A *held* goal names a value for some variables (:attr:`~qreason.domain.Domain.goal`); the
episode reaches it and stays there. A *reach* goal is a region given by thresholds on some
variables (:attr:`~qreason.domain.Domain.reach`, e.g. ``x >= 0.45``, the others free); the
episode succeeds the first time it enters the region and ends there (gymnasium's
MountainCarContinuous-v0 terminates there itself). A variable a goal leaves out is free, but
for the velocity of a held position, which is held at zero (:func:`held_values`).

The planner's goal is a set of qualitative states (:func:`goal_states`): for a held goal those
whose named variables have the goal values' qualitative values, for a reach goal those whose
named variables lie wholly inside the region (a landmark on a threshold counts as inside).

>>> from qreason.domain import Domain, Variable
>>> d = Domain((Variable("x", "m", -1.2, 0.6, band=0.01), Variable("v", "m/s", band=0.001)),
...            (("x", "v"), ("v", "a")), reach={"x": (0.45, math.inf)})
>>> in_region(d.reach, d.names, [0.5, -0.01]), in_region(d.reach, d.names, [0.44, 0.02])
(True, False)
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence

import numpy as np

from qreason.domain import Domain
from qreason.quantity import QValue
from qreason.samples import wrap_float
from qreason.statespace import QualitativeState, StateSpace

__all__ = ["Region", "in_region", "in_band", "region_rows", "value_inside", "goal_states", "held_values"]

#: variable -> (lowest, highest) value of a reach goal's region (either may be infinite)
Region = Mapping[str, tuple[float, float]]


def in_region(region: Region, names: Sequence[str], row: Sequence[float] | np.ndarray) -> bool:
    """Whether one numeric state (one value per variable of ``names``) lies in the region."""
    for name, (low, high) in region.items():
        x = float(row[names.index(name)])
        if not low <= x <= high:
            return False
    return True


def region_rows(region: Region, names: Sequence[str], rows: np.ndarray) -> np.ndarray:
    """For each row of ``rows`` (``(T, k)``), whether it lies in the region (NaN rows never do)."""
    rows = np.asarray(rows, dtype=float)
    inside = np.ones(len(rows), dtype=bool)
    for name, (low, high) in region.items():
        col = rows[:, list(names).index(name)]
        inside &= (col >= low) & (col <= high)
    return inside


def value_inside(v: QValue, low: float, high: float) -> bool:
    """Whether all of qualitative value ``v`` lies within ``[low, high]`` (a landmark: its value)."""
    return low <= v.lo and v.hi <= high


def held_values(domain: Domain) -> dict[str, float]:
    """A held goal's values, with the velocity of every held position that the goal leaves out at
    zero: a position is held at rest (a pendulum held at the top "at any speed" would whirl)."""
    out = dict(domain.goal)
    for x, y in domain.derivatives:
        if x in domain.goal and y not in out and y in domain.names:
            out[y] = 0.0
    return out


def goal_states(space: StateSpace, domain: Domain) -> frozenset[str]:
    """The names of the qualitative states that are the goal (see the module docstring).

    :param space: the state space (its landmarks include the goal values and the region's thresholds).
    :param domain: the domain (its ``goal`` values or ``reach`` region).
    """
    held = held_values(domain)
    choices: list[list[QValue]] = []
    for qs in space.spaces:
        if qs.variable in domain.reach:
            low, high = domain.reach[qs.variable]
            choices.append([v for v in qs.values() if value_inside(v, low, high)])
        elif qs.variable in held:
            choices.append([qs.locate(float(held[qs.variable]))])
        else:  # free
            choices.append(list(qs.values()))
    return frozenset(QualitativeState(values).name for values in itertools.product(*choices))


def in_band(band: Sequence[tuple[int, float, float, float]], x: np.ndarray) -> bool:
    """Whether the observation ``x`` lies within ``band``: ``(column, goal value, limit, period or 0)``
    per variable, ``|x[column] - goal| <= limit`` (the short way round where there is a period)."""
    for i, goal, limit, period in band:
        d = float(x[i]) - goal
        if period:
            d = wrap_float(d, period)
        if abs(d) > limit:
            return False
    return True
