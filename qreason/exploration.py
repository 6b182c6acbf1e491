"""Exploration when planning is stuck: the known plans keep failing the same way.

Failures are soft evidence: a failed step is barred for the rest of its episode, and bars are
dropped when they leave no plan. So when every known way to the goal runs through a step the
plant cannot make (a swing that always turns short because the experiments never showed the
pump that would give it the energy), the same plan comes back episode after episode and fails
at the same step: the run is trapped, and planning alone cannot free it. What it lacks is
evidence from where the plans fail.

:func:`repeated_failure` says when a run is trapped: the last ``after`` planned episodes (since
the last exploration) all failed to succeed, and one step failed in each of them (the plans before
it may differ: a plan chosen among equals may fail earlier on its own way). The next planned
episode is then an *exploration* (:class:`~qreason.episode.PlannedEpisode`'s
``explore_at``): it follows its plan until that step fails, and from there applies random
controls held for random durations (the experimentation's own scheme, ``task.experiment_hold_s``),
the first one on the other side of the neutral control from the one that failed (what the plan
did not try), until the goal is reached or the episode ends. Its samples refine the model and its
transitions reach the planner like every other episode's.

>>> # at = repeated_failure(traces, [s.balanced for s in summaries], after=2)
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from qreason.domain import ControlVariable
from qreason.records import EpisodeTrace, Pair

__all__ = ["repeated_failure", "random_control"]


def repeated_failure(traces: Sequence[EpisodeTrace], succeeded: Sequence[bool], after: int) -> Pair | None:
    """A step that failed in each of the last ``after`` planned episodes, none a success; else ``None``.

    Only the planned episodes since the last experiment or exploration count (an exploration
    answers the episodes before it: ``after`` more must fail the same way before the next). Of
    several such steps, the one that failed first in the last episode.

    :param traces: the run's episodes, in order.
    :param succeeded: whether each episode met the task's success criterion (same order).
    :param after: how many episodes in a row (0: never explore).
    """
    if after <= 0 or len(traces) < after:
        return None
    last = list(zip(list(traces)[-after:], list(succeeded)[-after:], strict=True))
    if any(t.kind != "planned" or t.explored_at is not None or ok or not t.failures for t, ok in last):
        return None
    common = set.intersection(*(set(t.failures) for t, _ in last))
    return next((pair for pair in last[-1][0].failures if pair in common), None)


def random_control(rng: np.random.Generator, controls: Sequence[ControlVariable], current: np.ndarray, exploring: bool,
                   opposite: bool = False) -> np.ndarray:
    """A random control, to be held for a random time.

    With no plan at all (``exploring`` false), uniform over each control's range; while exploring,
    each control at one of its limits (the qualitative actions the executor applies, at full scale:
    what a plan can reproduce), chosen at random, or (``opposite``) the limit on the other side of
    the neutral value from the control in force, ``current`` (what the failed plan did not do).
    """
    if not exploring:
        return np.array([rng.uniform(c.low, c.high) for c in controls])
    if opposite:
        return np.array([c.low if u > c.neutral else c.high if u < c.neutral else rng.choice([c.low, c.high])
                         for c, u in zip(controls, current.tolist(), strict=True)])
    return np.array([rng.choice([c.low, c.high]) for c in controls])
