"""What a run can start from besides its task: the qualitative knowledge carried over from another run.

:class:`StartingKnowledge` is the record :meth:`qreason.learner.Learner.from_knowledge` takes; the
transfer (:mod:`qreason.transfer`) fills it from a finished run. It is plain data: nothing here
computes.

>>> StartingKnowledge(model=None).experimentation
0
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from qreason.acceleration import AccelerationField
from qreason.model import QualitativeModel
from qreason.records import EpisodeTrace, Pair
from qreason.switching import SwitchingLandmark

__all__ = ["StartingKnowledge"]


@dataclass
class StartingKnowledge:
    """Qualitative knowledge a run starts from.

    :param model: the qualitative model (regions and constraints).
    :param circular: the variables known to be circular.
    :param evidence: episodes of another plant, kept as evidence of transitions only (abstracted
        over whatever state space the run has), oldest first.
    :param evidence_dt_s: their step time.
    :param evidence_delay_steps: their plant's actuator delay (their transitions' actions are the
        controls applied, :func:`~qreason.delay.applied_controls`).
    :param failed: failure counts of transitions (negative evidence).
    :param switches: switching landmarks, their tuners as they should start.
    :param remembered: the episode of the plan that worked.
    :param fields: reachable-acceleration fields for the first episode (re-fitted after it).
    :param top_speeds: the top speeds seen.
    :param model_check: the model stands while at least this share of the new plant's labels
        agree with it (``None``: the model is refined as in any run).
    :param retry_shortest: the first planned episode tries the planner's shortest plans first.
    :param experimentation: experimentation episodes before the first plan.
    :param origin: where the knowledge came from (the transfer report's ``source``).
    """

    model: QualitativeModel | None
    circular: set[str] = field(default_factory=set)
    evidence: list[EpisodeTrace] = field(default_factory=list)
    evidence_dt_s: float | None = None
    evidence_delay_steps: int = 0
    failed: dict[Pair, int] = field(default_factory=dict)
    switches: list[SwitchingLandmark] = field(default_factory=list)
    remembered: EpisodeTrace | None = None
    fields: dict[str, AccelerationField] = field(default_factory=dict)
    top_speeds: dict[str, float] = field(default_factory=dict)
    model_check: float | None = None
    retry_shortest: bool = False
    experimentation: int = 0
    origin: dict[str, Any] | None = None
