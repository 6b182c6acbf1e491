"""Abstraction of numeric traces into the observed qualitative transitions.

:func:`abstract_trace` cuts every time step of a trace into sub-steps (a position follows the
quadratic fixed by its velocity at both ends, corrected to end on the next sample; other
variables a straight line), so that no landmark is skipped, and returns the transitions between
consecutive qualitative states with the qualitative action in force.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence

import numpy as np

from qreason.domain import ControlVariable, Domain
from qreason.errors import InputError
from qreason.goal import goal_states
from qreason.records import EpisodeTrace
from qreason.statespace import StateSpace, as_trace
from qreason.transitions import Action

__all__ = ["abstract_trace", "executed_path"]

log = logging.getLogger(__name__)

def _interpolate(
    space: StateSpace, x0: np.ndarray, x1: np.ndarray, delta: np.ndarray, dt_s: float, m: int
) -> np.ndarray:
    """``(steps, m, k)`` sub-step values after each of ``steps`` samples (the last is the next sample)."""
    tau = (np.arange(1, m + 1) / m)[None, :]
    out = np.empty((len(x0), m, x0.shape[1]))
    for j, name in enumerate(space.names):
        k = space._index(space.derivative_of(name))
        if k is None:
            out[:, :, j] = x0[:, j, None] + tau * delta[:, j, None]
        else:
            v0, v1 = x0[:, k, None], x1[:, k, None]
            quad = dt_s * (v0 * tau + (v1 - v0) * tau**2 / 2)
            out[:, :, j] = x0[:, j, None] + quad + tau * (delta[:, j, None] - dt_s * (v0 + v1) / 2)
    return out


def _indices(space: StateSpace, values: np.ndarray) -> np.ndarray:
    """Value indices (last axis: variables) of numeric states."""
    return np.stack([qs.locate_index(values[..., j]) for j, qs in enumerate(space.spaces)], axis=-1)


def _skips(space: StateSpace, seq: np.ndarray) -> np.ndarray:
    """For index sequences ``(steps, m + 1, k)``: whether two sub-states of a step are not neighbours."""
    bad = np.zeros(seq.shape[0], dtype=bool)
    for j, qs in enumerate(space.spaces):
        d = np.abs(np.diff(seq[:, :, j], axis=1))
        ok = d <= 1
        if qs.circular:
            ok |= d == len(qs.values()) - 1
        bad |= ~ok.all(axis=1)
    return bad


def abstract_trace(
    space: StateSpace,
    trace: np.ndarray,
    dt_s: float,
    controls: np.ndarray | None = None,
    control_vars: Sequence[ControlVariable] = (),
    substeps: int = 10,
    max_substeps: int = 1000,
) -> list[tuple[str, str, Action]]:
    """The observed transitions of a numeric trace: ``(from, to, action in force)``, in time order.

    Every step is cut into ``substeps`` sub-steps (more, up to ``max_substeps``, where the
    qualitative states of two sub-steps are still not neighbours). A position with an observed
    velocity follows the quadratic with that velocity at both ends (corrected to end on the
    next sample); other variables a straight line. A circular variable moves the short way
    round; a jump across the range of a variable not (yet) circular breaks the trace there.

    :param space: the state space.
    :param trace: ``(n, k)`` numeric states, one column per variable of ``space``.
    :param dt_s: the time between two samples.
    :param controls: ``(n - 1, m)`` (or ``(n, m)``) control values, row ``i`` in force from sample
        ``i`` to ``i + 1``; ``None`` records the empty action.
    :param control_vars: the ``m`` control variables (they turn values into directions).
    :param substeps: sub-steps per time step to start with.
    :param max_substeps: the most sub-steps tried.
    """
    trace = as_trace(trace, len(space.spaces))
    n = len(trace) - 1
    if controls is not None:
        controls = np.asarray(controls, dtype=float).reshape(len(controls), -1)
        if controls.shape[1] != len(control_vars) or len(controls) < n:
            raise InputError(f"controls must have shape ({n}, {len(control_vars)}), got {controls.shape}")
    if n < 1:
        return []
    x0, x1 = trace[:-1], trace[1:]
    delta = x1 - x0
    broken = np.zeros(n, dtype=bool)
    for j, qs in enumerate(space.spaces):
        span = qs.high - qs.low
        if math.isfinite(span):
            jump = np.abs(delta[:, j]) > span / 2
            if qs.circular:
                delta[jump, j] -= np.copysign(span, delta[jump, j])
            else:
                broken |= jump
    if broken.any():
        log.debug(
            "%d steps jump across a range that is not circular: the trace breaks there", int(broken.sum())
        )
    start = _indices(space, x0)
    first = np.concatenate([start[:, None, :], _indices(space, _interpolate(space, x0, x1, delta, dt_s, substeps))],
                           axis=1)  # (n, substeps + 1, k): every step's sub-states at the first resolution
    finer: dict[int, np.ndarray] = {}  # the steps that needed more sub-steps: their sub-states
    todo = np.flatnonzero(_skips(space, first) & ~broken)
    m = substeps
    while len(todo) and m < max_substeps:
        m = min(m * 4, max_substeps)
        sub = _indices(space, _interpolate(space, x0[todo], x1[todo], delta[todo], dt_s, m))
        full = np.concatenate([start[todo, None, :], sub], axis=1)
        finer.update(zip(todo.tolist(), full, strict=True))
        todo = todo[_skips(space, full)]
    moved = (first[:, 1:] != first[:, :-1]).any(axis=2).any(axis=1)  # a step whose state changes
    moved[list(finer)] = True
    moved &= ~broken
    labels = [[v.label for v in qs.values()] for qs in space.spaces]
    names: dict[tuple[int, ...], str] = {}

    def name(idx: tuple[int, ...]) -> str:
        if idx not in names:
            names[idx] = "/".join(labels[j][i] for j, i in enumerate(idx))
        return names[idx]

    out: list[tuple[str, str, Action]] = []
    for i in np.flatnonzero(moved).tolist():
        seq = finer.get(i)
        if seq is None:
            seq = first[i]
        changes = np.flatnonzero((seq[1:] != seq[:-1]).any(axis=1))
        if not len(changes):
            continue
        action = Action()
        if controls is not None:
            dirs = zip(control_vars, controls[i], strict=True)
            action = Action(tuple((c.name, c.direction(float(u))) for c, u in dirs))
        for c in changes.tolist():
            out.append((name(tuple(seq[c].tolist())), name(tuple(seq[c + 1].tolist())), action))
    return out


def executed_path(
    space: StateSpace, domain: Domain, trace: EpisodeTrace, allow_loops: bool = True
) -> tuple[list[str], list[str]] | None:
    """The loop-free qualitative path of an episode from its start to its first arrival at the goal.

    :param allow_loops: cut loops out of the path (``False``: an episode that visited a state twice
        on its way has no clean path, ``None``).
    :returns: the states and the qualitative action in force on each step, or ``None`` when the
        episode never reached the goal.
    """
    goals = goal_states(space, domain)
    steps = abstract_trace(space, trace.observations, domain.dt_s, trace.controls, list(domain.controls))
    if not steps:
        return None
    states: list[str] = [steps[0][0]]
    actions: list[str] = []
    for _, dst, action in steps:
        if dst in states:  # a loop: cut back to the first visit
            if not allow_loops:
                return None
            k = states.index(dst)
            states, actions = states[: k + 1], actions[:k]
        else:
            states.append(dst)
            actions.append(str(action))
        if dst in goals:
            return states, actions
    return None
