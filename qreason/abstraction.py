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
from qreason.statespace import QualitativeState, StateSpace, as_trace
from qreason.transitions import Action

__all__ = ["abstract_trace", "abstract_traces", "executed_path", "states_passed"]

log = logging.getLogger(__name__)

def _interpolate(
    space: StateSpace, x0: np.ndarray, x1: np.ndarray, delta: np.ndarray, dt_s: float | np.ndarray, m: int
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
    return abstract_traces(space, [(trace, dt_s, controls)], control_vars, substeps, max_substeps)[0]


def states_passed(space: StateSpace, obs: np.ndarray, nxt: np.ndarray, here: QualitativeState,
                  there: QualitativeState, dt_s: float) -> list[str]:
    """The states passed from the observation ``obs`` (in ``here``) to ``nxt`` (in ``there``) in one
    control step: ``there`` itself where it neighbours ``here``, else the states a landmark skipped
    within the step lies between (interpolated, :func:`abstract_trace`)."""
    if space.adjacent(here, there):
        return [there.name]
    passed = [dst for _, dst, _ in abstract_trace(space, np.vstack([obs, nxt]), dt_s)]
    return passed or [there.name]


def abstract_traces(
    space: StateSpace,
    traces: Sequence[tuple[np.ndarray, float, np.ndarray | None]],
    control_vars: Sequence[ControlVariable] = (),
    substeps: int = 10,
    max_substeps: int = 1000,
) -> list[list[tuple[str, str, Action]]]:
    """:func:`abstract_trace` of several traces at once (their steps in one array: the same result, faster).

    The traces go in chunks of about :data:`CHUNK_STEPS` steps, so that a long run's history
    abstracted again takes bounded memory.

    :param traces: ``(trace, dt_s, controls)`` per trace, as :func:`abstract_trace` takes them.
    """
    out: list[list[tuple[str, str, Action]]] = []
    start, steps = 0, 0
    for k, (trace, _, _) in enumerate(traces):
        steps += max(len(trace) - 1, 0)
        if steps >= CHUNK_STEPS or k == len(traces) - 1:
            out += _abstract_chunk(space, traces[start : k + 1], control_vars, substeps, max_substeps)
            start, steps = k + 1, 0
    return out


#: Steps abstracted in one array by :func:`abstract_traces` (about 40 MB of sub-states at most).
CHUNK_STEPS = 20_000


def _abstract_chunk(
    space: StateSpace,
    traces: Sequence[tuple[np.ndarray, float, np.ndarray | None]],
    control_vars: Sequence[ControlVariable],
    substeps: int,
    max_substeps: int,
) -> list[list[tuple[str, str, Action]]]:
    """:func:`abstract_traces` of traces abstracted in one array."""
    parts, dts, ctrls, offsets = [], [], [], [0]
    for trace, dt_s, controls in traces:
        trace = as_trace(trace, len(space.spaces))
        n = max(len(trace) - 1, 0)
        if controls is not None:
            controls = np.asarray(controls, dtype=float).reshape(len(controls), -1)
            if controls.shape[1] != len(control_vars) or len(controls) < n:
                raise InputError(f"controls must have shape ({n}, {len(control_vars)}), got {controls.shape}")
        parts.append(trace)
        dts.append(np.full(n, float(dt_s)))
        ctrls.append(controls)
        offsets.append(offsets[-1] + n)
    out: list[list[tuple[str, str, Action]]] = [[] for _ in traces]
    if offsets[-1] == 0:
        return out
    x0 = np.concatenate([t[:-1] for t in parts if len(t) > 1])
    x1 = np.concatenate([t[1:] for t in parts if len(t) > 1])
    dt = np.concatenate(dts)[:, None]  # (steps, 1): broadcast over the sub-steps
    owner = np.repeat(np.arange(len(traces)), np.diff(offsets))  # the trace of every step
    delta = x1 - x0
    broken = np.zeros(len(x0), dtype=bool)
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
    first = np.concatenate([start[:, None, :], _indices(space, _interpolate(space, x0, x1, delta, dt, substeps))],
                           axis=1)  # (n, substeps + 1, k): every step's sub-states at the first resolution
    finer: dict[int, np.ndarray] = {}  # the steps that needed more sub-steps: their sub-states
    todo = np.flatnonzero(_skips(space, first) & ~broken)
    m = substeps
    while len(todo) and m < max_substeps:
        m = min(m * 4, max_substeps)
        sub = _indices(space, _interpolate(space, x0[todo], x1[todo], delta[todo], dt[todo], m))
        full = np.concatenate([start[todo, None, :], sub], axis=1)
        finer.update(zip(todo.tolist(), full, strict=True))
        todo = todo[_skips(space, full)]
    # every change between two consecutive sub-states, in time order: (step, from, to)
    change = (first[:, 1:] != first[:, :-1]).any(axis=2)  # (n, substeps)
    change[list(finer)] = False
    change[broken] = False
    rows, cols = np.nonzero(change)
    src, dst = [first[rows, cols]], [first[rows, cols + 1]]
    steps = [rows]
    for i, seq in finer.items():  # never a broken step: those are not refined
        c = np.flatnonzero((seq[1:] != seq[:-1]).any(axis=1))
        src.append(seq[c])
        dst.append(seq[c + 1])
        steps.append(np.full(len(c), i))
    step = np.concatenate(steps)
    order = np.argsort(step, kind="stable")
    step, src_at, dst_at = step[order], np.concatenate(src)[order], np.concatenate(dst)[order]
    labels = [[v.label for v in qs.values()] for qs in space.spaces]
    names: dict[tuple[int, ...], str] = {}

    def name(idx: tuple[int, ...]) -> str:
        if idx not in names:
            names[idx] = "/".join(labels[j][i] for j, i in enumerate(idx))
        return names[idx]

    actions: dict[tuple[str, ...], Action] = {}  # one object per qualitative action met
    for i, a, b in zip(step.tolist(), map(tuple, src_at.tolist()), map(tuple, dst_at.tolist()), strict=True):
        t = int(owner[i])
        action, controls = Action(), ctrls[t]
        if controls is not None:
            dirs = tuple(c.direction(float(u)) for c, u in zip(control_vars, controls[i - offsets[t]], strict=True))
            action = actions.get(dirs) or actions.setdefault(
                dirs, Action(tuple((c.name, d) for c, d in zip(control_vars, dirs, strict=True))))
        out[t].append((name(a), name(b), action))
    return out


def executed_path(
    space: StateSpace, domain: Domain, trace: EpisodeTrace, allow_loops: bool = True
) -> tuple[list[str], list[str]] | None:
    """The loop-free qualitative path of an episode from its start to its first arrival at the goal.

    An arrival by a capture (:attr:`PlanRecord.captured <qreason.records.PlanRecord>`: the goal
    state passed too fast, inside its hold band, and the hold braked the motion back) is an arrival
    too: when the episode's first arrival was one, its path is cut before the step that passed and
    ends in the goal state the plan aimed at. Without that, an episode whose arrival was caught and
    never came to rest exactly in the goal state (on a short track the hold keeps the pole near
    the top while the cart is braked) would have no path, and what worked in it would not be kept;
    or the path would run on to a later arrival, after the hold was lost, with its loops cut out.

    :param allow_loops: cut loops out of the path (``False``: an episode that visited a state twice
        on its way has no clean path, ``None``).
    :returns: the states and the qualitative action in force on each step, or ``None`` when the
        episode never reached the goal.
    """
    goals = goal_states(space, domain)
    first = next((p for p in trace.plans if p.outcome == "goal"), None)  # the executor's first arrival
    captured = (first.captured if first is not None and first.captured is not None
                and first.plan.get("states", [None])[-1] in goals else None)
    if captured is None:
        walked = _walk(space, domain, trace.observations, trace.controls, goals, allow_loops)
        return (walked[0], walked[1]) if walked is not None and walked[2] else None
    assert first is not None
    walked = _walk(space, domain, trace.observations[:captured], trace.controls[: captured - 1], goals, allow_loops)
    if walked is None:
        return None
    states, actions, arrived = walked
    if arrived:
        return states, actions
    passing = trace.controls[captured - 1]  # the step that passed the goal state: caught, as it went
    action = Action(tuple((c.name, c.direction(float(u))) for c, u in zip(domain.controls, passing, strict=True)))
    return states + [first.plan["states"][-1]], actions + [str(action)]


def _walk(space: StateSpace, domain: Domain, observations: np.ndarray, controls: np.ndarray,
          goals: frozenset[str], allow_loops: bool) -> tuple[list[str], list[str], bool] | None:
    """The loop-free path of these steps up to their first goal state (or their end), its actions, and
    whether it arrived; ``None`` when they loop where no loop is allowed."""
    steps = abstract_trace(space, observations, domain.dt_s, controls, list(domain.controls)) if len(controls) else []
    states: list[str] = [steps[0][0] if steps else space.locate(np.asarray(observations[0], dtype=float)).name]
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
            return states, actions, True
    return states, actions, False
