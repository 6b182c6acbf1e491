"""The executor and the planner of a learned situation, built the same way for training and for use.

:class:`~qreason.learner.Learner` (which keeps learning) and :class:`~qreason.controller.Controller`
(which only acts) both turn what was learned into the two working parts of an episode here, so a
controller loaded from a file acts exactly as the learner that wrote it.

>>> # executor = make_executor(task, settings.execution, circular, fields, top_speeds)
>>> # planner = make_planner(settings, space, model, observed)
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from qreason.acceleration import AccelerationField
from qreason.executor import Chain, ControlTranslation, Executor
from qreason.experiment import chains_of
from qreason.model import QualitativeModel
from qreason.planner import Planner
from qreason.records import ExecutionSettings, LearnerSettings
from qreason.samples import Samples
from qreason.situation import situation_facts
from qreason.statespace import StateSpace
from qreason.task import Task
from qreason.timelimit import TimeLimit
from qreason.transitions import TransitionTable

__all__ = ["chains", "hold_supported", "make_executor", "make_planner"]

#: Samples per bin the smooth hold waits for around the goal (the acceleration field's own minimum).
HOLD_SUPPORT_SAMPLES = 20


def chains(task: Task, circular: Iterable[str]) -> list[Chain]:
    """The derivative chain of every induced acceleration, with its period for a circular position."""
    domain = task.domain
    return chains_of(task, {n: span for n in circular if (span := domain.variable(n).span) is not None})


def make_executor(task: Task, execution: ExecutionSettings, circular: Iterable[str],
                  fields: Mapping[str, AccelerationField], top_speeds: Mapping[str, float]) -> Executor:
    """The reactive executor over the acceleration ``fields`` and the ``top_speeds`` seen.

    :param execution: the execution settings (times resolved or not: resolved here).
    :param circular: the variables known to be circular.
    """
    domain = task.domain
    rate = execution.rate_per_step
    controls = {c.name: ControlTranslation(c.low, c.high, rate, least=c.effort != "none") for c in domain.controls}
    max_time_s = execution.resolved(domain.dt_s).max_time_s
    assert max_time_s is not None
    return Executor(chains(task, circular), controls, dict(fields), dict(top_speeds), max_time_s)


def make_planner(settings: LearnerSettings, space: StateSpace, model: QualitativeModel | None,
                 observed: TransitionTable, rules: Sequence[str] | None = None,
                 time_limit: TimeLimit | None = None) -> Planner:
    """A planner loaded with the state space, the model and the observed transitions.

    :param settings: ``transitions`` (``observed``: no continuity hypotheses) and ``rules_dir``.
    :param rules: rule texts that replace ``settings.rules_dir``'s files.
    :param time_limit: the limit on each grounding and solving call (default: none).
    """
    constants = {"hyp_scope": "none"} if settings.transitions == "observed" else {}
    planner = Planner(rules_dir=settings.rules_dir if rules is None else None, constants=constants, rules=rules,
                      time_limit=time_limit or TimeLimit())
    planner.add_facts(situation_facts(space, model, observed))
    return planner


def hold_supported(task: Task, samples: Samples | None, fields: Mapping[str, AccelerationField],
                   planned: Sequence[Chain]) -> bool:
    """Whether a run's own samples know the goal's neighbourhood well enough for a smooth hold.

    The smooth hold asks the acceleration field for small controls at the goal; its samples are
    left out of the field (closed-loop data). So it waits until this plant's samples within a
    bin and a half of every goal position number three bins' worth and span at least half the
    control's range: until then (the first planned episodes from scratch, the first one after a
    transfer, whose field is the source's) the goal is held at full scale, and those samples
    are what the field learns the goal's neighbourhood from.

    :param samples: the run's induction samples (``None``: none yet).
    :param fields: position -> acceleration field.
    :param planned: the chains plans are made over.
    """
    if samples is None or not len(samples):
        return False
    domain = task.domain
    control = domain.controls[0]
    for chain in planned:
        goal, field_ = domain.goal.get(chain.position), fields.get(chain.position)
        if goal is None:
            continue
        if field_ is None:
            return False
        d = samples[chain.position] - goal
        if chain.period is not None:
            d = (d + chain.period / 2) % chain.period - chain.period / 2
        near = np.abs(d) <= 1.5 * field_.bin_width
        u = samples[control.name][near]
        if near.sum() < 3 * HOLD_SUPPORT_SAMPLES or np.ptp(u) < 0.5 * (control.high - control.low):
            return False
    return True
