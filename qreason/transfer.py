"""Transfer: start a run on a changed plant from a finished run's qualitative knowledge.

``qreason train --init-from RUN_DIR`` builds its learner with :func:`transfer_learner`. What
carries over is what the qualitative level says and the physics keeps while only its numbers
change (a longer pole, a heavier cart):

* the qualitative **model** (regions and constraints) and the variables found circular;
* the **state space** built from them, with the **switching landmarks** discovered by the source
  (their tuners re-opened: the first trial re-checks the tuned point, a failure starts the
  bisection again, see :meth:`qreason.switching.Bisection.reopen`);
* the **transitions**: the source's episodes are kept as evidence and abstracted, with the new
  ones, over whatever state space the run has (so a later split re-expresses them too), and the
  failure counts;
* the **plan that worked**, re-expressed over the current state space and preferred — after
  one try of the planner's shortest plans in the first episode: the evidence that they fail (why
  the landmark exists) came from the source plant. If that episode reaches the goal by a
  loop-free way shorter than the remembered plan, with no step turning short of its landmark,
  the landmarks are dropped and that episode
  becomes the plan that worked (a 2 m pole on a 5 kg cart swings straight up);
  ``--keep-plan`` skips the try.

What is re-learned on the new plant: the execution parameters (the reachable-acceleration fields
and top speeds are fitted on the new plant's samples from its first episode on; the source's
serve that first episode only) and the switching points. The model is *checked* after every
episode: Padé labels the new plant's samples (they alone), and the transferred model stands while
at least :data:`MODEL_CHECK` of the labelled samples carry the constraints it gives at their
place; otherwise the regions are learned again from the new plant's labels, and a model that
then differs (regions, constraints, a boundary beyond 5 deg) replaces it. :func:`transfer_report`
says what happened.

>>> # source = load_checkpoint("runs/cartpole-seed0")
>>> # learner = transfer_learner(*source, target_task, LearnerSettings(seed=1), "runs/cartpole-seed0")
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from qreason.domains import get_task
from qreason.errors import InputError
from qreason.knowledge import StartingKnowledge
from qreason.learner import Learner
from qreason.model import QualitativeModel, model_changes
from qreason.records import LearnerSettings
from qreason.statespace import StateSpace
from qreason.task import Task

__all__ = ["MODEL_CHECK", "compatibility_problems", "plan_shape", "transfer_learner", "transfer_report"]

#: A transferred model stands while at least this share of the new plant's labelled samples agree
#: with it. Lower than the loop's own 0.98: the new plant's samples come from planned episodes,
#: whose forces follow the state, and a tree fitted on them alone moves the boundaries by up to
#: 15 deg (measured on the 2 m pole) while 93-100% of their labels agree with the source model.
MODEL_CHECK = 0.9


def _same_number(a: float | None, b: float | None) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-9)


def compatibility_problems(source: Task, target: Task) -> list[str]:
    """Why a run of ``source`` cannot seed a run of ``target``, one reason each (empty: it can).

    The two must agree on everything qualitative: the variables (names, order, units, ranges),
    the derivative chains, the control variables (names and units; their limits may change),
    the induced and conditional variables, and the initial and goal values. Numbers of the plant
    (its physics, control limits, step time, speed caps, bands) may differ: that is the point.
    """
    a, b = source.domain, target.domain
    problems = []
    if a.names != b.names:
        problems.append(f"variables {list(a.names)} vs {list(b.names)}")
    else:
        for va, vb in zip(a.variables, b.variables, strict=True):
            if va.unit != vb.unit:
                problems.append(f"variable {va.name}: unit {va.unit!r} vs {vb.unit!r}")
            if not (_same_number(va.low, vb.low) and _same_number(va.high, vb.high)):
                problems.append(f"variable {va.name}: range [{va.low}, {va.high}] vs [{vb.low}, {vb.high}]")
    if tuple(a.derivatives) != tuple(b.derivatives):
        problems.append(f"derivative chains {list(a.derivatives)} vs {list(b.derivatives)}")
    ca = [(c.name, c.unit) for c in a.controls]
    cb = [(c.name, c.unit) for c in b.controls]
    if ca != cb:
        problems.append(f"controls {ca} vs {cb}")
    if tuple(source.dependents) != tuple(target.dependents):
        problems.append(f"induced variables {list(source.dependents)} vs {list(target.dependents)}")
    if tuple(source.conditional) != tuple(target.conditional):
        problems.append(f"conditional variables {list(source.conditional)} vs {list(target.conditional)}")
    for which, ga, gb in (("initial", a.initial, b.initial), ("goal", a.goal, b.goal)):
        if set(ga) != set(gb) or any(not _same_number(ga[k], gb[k]) for k in ga):
            problems.append(f"{which} values {dict(ga)} vs {dict(gb)}")
    if set(a.reach) != set(b.reach) or any(not (_same_number(a.reach[k][0], b.reach[k][0]) and _same_number(
            a.reach[k][1], b.reach[k][1])) for k in a.reach):
        problems.append(f"reach regions {dict(a.reach)} vs {dict(b.reach)}")
    return problems


def plan_shape(space: StateSpace, plan: list[str] | None) -> list[list[int]] | None:
    """A plan as the positions of its states' values in their quantity spaces.

    Two plans have the same shape when they visit the same qualitative values in the same order,
    even if a landmark's number moved (a re-tuned switching point, a region boundary that shifted
    a little): ``-180..-165.8/pos`` and ``-180..-160.3/pos`` are both the first interval, moving up.
    """
    if plan is None:
        return None
    shape = []
    for name in plan:
        state = space.parse_state(name)
        shape.append([space.space(v).values().index(q) for v, q in zip(space.names, state.values, strict=True)])
    return shape


def _source_task(meta: dict[str, Any], folder: str) -> Task:
    """The source run's task, for its domain and knowledge only: its plant is never built.

    The source folder is someone else's data: ``--trust`` (meant for the new run's description)
    does not extend to it, so a description copy that names unregistered code is read without
    its ``[plant]``.
    """
    from qreason.domainfile import load_description
    from qreason.domains import shipped_domains

    domain = str(meta["domain"])
    if domain in shipped_domains():
        return get_task(domain, meta.get("plant"))
    return load_description(domain).safe_task(meta.get("plant"), f"--init-from {folder}: the source run's plant is "
                                              "not built (its description names code no installed package registers)")


def transfer_learner(
    meta: dict[str, Any], state: dict[str, Any], target: Task, settings: LearnerSettings, folder: str,
    model_check: float = MODEL_CHECK, retry_shortest: bool = True,
) -> Learner:
    """A learner for ``target`` that starts from a finished run's qualitative knowledge.

    :param meta: the source run's checkpoint metadata (its domain, plant, episodes).
    :param state: the source learner's state (:meth:`Learner.state`).
    :param target: the task to learn now (the changed plant).
    :param settings: the new run's settings (its seed, margins, ...).
    :param folder: the source run folder (recorded in the report).
    :param model_check: the transferred model stands while at least this share of the new plant's
        Padé-labelled samples carry the constraints it gives at their place.
    :param retry_shortest: the first episode follows the planner's shortest plans instead of the
        remembered one (the evidence that they fail came from the source plant); if the episode
        reaches the goal by a loop-free way shorter than the remembered plan with no step turning
        short of its landmark, the switching landmarks are dropped and that episode becomes the
        plan that worked. ``False``: keep the plan and landmarks, re-checked (``--keep-plan``).
    :raises InputError: the source has no model yet, or its domain is not compatible.
    """
    if state.get("model") is None or state.get("space") is None:
        raise InputError(f"{folder}: the run has no model yet; --init-from needs a run past its experimentation")
    source_task = _source_task(meta, folder)
    problems = compatibility_problems(source_task, target)
    if problems:
        raise InputError(f"--init-from {folder}: its domain {meta['domain']!r} does not match {target.name!r} "
                         f"({'; '.join(problems)}); transfer needs the same variables, chains, controls and goal")
    source = Learner.from_state(source_task, state)
    if source.prior_traces and not math.isclose(source.prior_dt_s, source_task.domain.dt_s):
        raise InputError(f"--init-from {folder}: the run was itself transferred from a plant with another step "
                         "time; transfer from its source instead")
    assert source.space is not None and source.model is not None
    source_plan = source.preferred_plan()
    origin = {
        "folder": str(folder),
        "domain": meta["domain"],
        "plant": meta.get("plant") or {},
        "seed": source.settings.seed,
        "episodes": source.episode,
        "model": source.model.to_dict(),
        "plan": source_plan,
        "plan_shape": plan_shape(source.space, source_plan),
        "values_per_variable": [len(source.space.space(v).values()) for v in source.space.names],
        "landmarks": [{"variable": sw.variable, "value": sw.value, "u": sw.tuner.value} for sw in source.switches],
    }
    knowledge = StartingKnowledge(
        model=source.model,
        circular=source.circular,
        evidence=list(source.prior_traces) + list(source.traces),
        evidence_dt_s=source_task.domain.dt_s,
        evidence_delay_steps=source.settings.execution.delay_steps,
        failed=dict(source.transitions.failed),
        switches=[dataclasses.replace(sw, tuner=sw.tuner.reopen(margin=settings.switch_margin), transferred=True)
                  for sw in source.switches],
        remembered=source.memory.remembered,
        fields=dict(source.fields),
        top_speeds=dict(source.top_speeds),
        model_check=model_check,
        retry_shortest=retry_shortest and bool(source.switches),
        experimentation=0,
        origin=origin,
    )
    return Learner.from_knowledge(target, settings, knowledge)


def transfer_report(learner: Learner) -> dict[str, Any]:
    """What a transferred run kept and changed (``transfer.json``).

    ``model_unchanged`` compares the source's model with the one in use at the end (regions,
    constraints, boundaries within the tolerance), ``model_changes`` says what differs, and
    ``label_agreement`` is the share of the new plant's Padé-labelled samples that carry the
    source model's constraints at their place; ``plan_unchanged``
    compares the plan that worked in the source with the one preferred now (both as state
    sequences); ``shortest_retry`` says how the first episode's try of the shortest plans ended
    (``worked``: the switching landmarks were dropped, listed in ``landmarks_dropped``; ``failed``;
    ``null``: not tried); ``landmarks`` gives each switching point, before (``source_value``,
    ``null`` for one discovered on this plant) and after, with the trials its re-check and
    re-bisection cost.
    """
    origin = learner.transferred_from
    if origin is None:
        raise InputError("the run was not started with --init-from; it has no transfer report")
    source_model = QualitativeModel.from_dict(origin["model"])
    tolerance = learner.settings.boundary_tolerance
    changes = model_changes(source_model, learner.model, tolerance) if learner.model is not None else None
    share = learner.induction.agreement(source_model) if learner.induction is not None else None
    plan = learner.preferred_plan()  # kept up to date by the learner: read, not computed
    assert learner.space is not None
    before = iter(origin["landmarks"])
    landmarks = []
    for sw in learner.switches:  # the transferred ones keep their order; any other was discovered here
        source_value = next(before)["value"] if sw.transferred else None
        landmarks.append({"variable": sw.variable, "source_value": source_value, "value": sw.value,
                          "u": sw.tuner.value, "tuned": sw.tuner.converged, "trials": sw.tuner.tuning_trials,
                          "history": sw.tuner.history, "transferred": sw.transferred})
    first = next((s.episode for s in learner.summaries if s.balanced), None)
    return {
        "source": {k: origin[k] for k in ("folder", "domain", "plant", "seed", "episodes")},
        "boundary_tolerance": tolerance,
        "model_unchanged": None if changes is None else not changes,
        "model_changes": changes,
        "model": learner.model.to_text() if learner.model is not None else None,
        "label_agreement": None if share is None or math.isnan(share) else share,
        "model_check": learner.model_check,
        "source_plan": origin["plan"],
        "plan": plan,
        "plan_unchanged": None if plan is None or origin["plan"] is None else (
            plan_shape(learner.space, plan) == origin["plan_shape"]
            and [len(learner.space.space(v).values()) for v in learner.space.names] == origin["values_per_variable"]
        ),
        "first_balanced_episode": first,
        "shortest_retry": learner.memory.shortest_retry,
        "landmarks": landmarks,
        "landmarks_dropped": [{"variable": sw.variable, "value": sw.value} for sw in learner.memory.dropped],
    }
