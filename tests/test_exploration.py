"""Exploration when planning is stuck (qreason.exploration): when to explore, what the episode does, and the
trapped run it frees."""

from __future__ import annotations

import numpy as np
import pytest

from qreason.domains import get_task
from qreason.errors import InputError
from qreason.exploration import repeated_failure
from qreason.learner import Learner, LearnerSettings
from qreason.records import EpisodeTrace

A, B, C = ("90.3..180/neg", "90.3/neg"), ("0..90.3/neg", "0/zero"), ("-180/zero", "90.3..180/zero")


def _trace(kind="planned", failures=(), explored_at=None) -> EpisodeTrace:
    trace = EpisodeTrace(np.zeros((3, 1)), np.zeros((4, 2)), np.zeros(3), kind=kind, failures=list(failures))
    trace.explored_at = explored_at
    return trace


def test_repeated_failure_needs_a_step_failing_in_unsuccessful_planned_episodes_in_a_row():
    stuck = [_trace("experiment"), _trace(failures=[A, B]), _trace(failures=[A])]
    assert repeated_failure(stuck, [False] * 3, after=2) == A
    assert repeated_failure(stuck[:2] + [_trace(failures=[C, B, A])], [False] * 3, after=2) == B  # first in the last
    assert repeated_failure(stuck, [False] * 3, after=3) is None  # the experiment is not a planned episode
    assert repeated_failure(stuck, [False] * 3, after=0) is None  # 0: never
    assert repeated_failure(stuck, [False, True, False], after=2) is None  # one of them succeeded
    assert repeated_failure(stuck[:2] + [_trace(failures=[C])], [False] * 3, after=2) is None  # failed elsewhere
    assert repeated_failure(stuck[:2] + [_trace()], [False] * 3, after=2) is None  # nothing failed
    explored = [_trace(failures=[A], explored_at=40), _trace(failures=[A])]
    assert repeated_failure(explored, [False] * 2, after=2) is None  # an exploration answers the ones before it
    assert repeated_failure(explored + [_trace(failures=[A])], [False] * 3, after=2) == A


def test_explore_after_must_not_be_negative():
    with pytest.raises(InputError, match="explore_after"):
        LearnerSettings(explore_after=-1)


def _run(seed: int, episodes: int, **settings) -> Learner:
    learner = Learner(get_task("cartpole"), LearnerSettings(seed=seed, **settings))
    for _ in range(episodes):
        learner.run_episode()
    return learner


def test_a_trapped_run_explores_where_its_plans_fail_and_reaches_the_goal():
    """Seed 168's three experiments hardly reached the upper half on the negative side, so the model's
    boundary there is far off and the one known way up is a direct push that turns short: without
    exploration every planned episode fails at the same step and none balances."""
    trapped = _run(168, 10, explore_after=0)
    planned = [t for t in trapped.traces if t.kind == "planned"]
    assert len(planned) == 7 and not any(s.balanced for s in trapped.summaries)
    assert len({t.failures[0] for t in planned}) == 1  # the same step fails first in every episode
    theta = np.concatenate([t.observations[:, 0] for t in trapped.traces[:3]])
    assert np.mean((theta > -np.pi / 2) & (theta < 0)) < 0.02  # the experiments saw one side only

    learner = _run(168, 10)
    explored = [s.episode for s in learner.summaries if s.explored_at is not None]
    assert explored == [6]  # after two planned episodes failing the same way
    assert learner.summaries[6].balanced and all(s.balanced for s in learner.summaries[6:])
    # the episode followed its plan until the repeated failure, then random controls, no plan after it
    trace = learner.traces[5]
    at = trace.explored_at
    assert planned[0].failures[0] in trace.failures
    assert all(p.step < at for p in trace.plans)
    assert trace.controls[at, 0] == -100.0 and trace.controls[at - 1, 0] > 0  # the other way first, at full scale
    held = trace.held if trace.held is not None else np.zeros(len(trace.controls), dtype=bool)
    explored = trace.controls[at:, 0][~held[at:]]
    assert set(np.unique(explored[:100])) == {-100.0, 100.0}  # random holds at the control's limits


def test_exploration_is_counted_in_the_run_folder(tmp_path):
    from qreason.runfolder import summary_of

    learner = _run(168, 7)
    summary = summary_of(learner, 0.0, {})
    assert summary["explorations"] == 1 and summary["explored_episodes"] == [6]
    from qreason.explain import explain

    explained = explain(learner)
    pair = learner.traces[5].explored_from
    assert pair is not None and pair in learner.traces[4].failures and pair in learner.traces[3].failures
    assert explained.explored == [explained.explored[0]] and explained.explored[0].startswith(
        f"episode 6: {pair[0]} -> {pair[1]} had failed")
    assert "Explored where the plans kept failing:" in explained.text()


def test_a_remembered_plan_that_fails_the_same_way_every_episode_is_explored_from_too():
    """A remembered plan can trap a run as surely as the planner's: seed 215 on the track tunes its
    switching point to a swing-up that reaches the goal in a state the hold loses, and the same
    episode then repeats to the bit. Two such episodes in a row and the next explores from where
    they failed, following the remembered plan until then; after a few explorations the run
    succeeds again. (Without exploring from the remembered plan it fails every episode to the end.)"""
    from qreason.description import domain_settings

    task = get_task("cartpole-track")
    learner = Learner(task, domain_settings(task, LearnerSettings(seed=215)))
    for _ in range(30):
        learner.run_episode()
    summaries = learner.summaries
    explored = [s.episode for s in summaries if s.explored_at is not None]
    assert explored and explored[0] > 7
    # not while the switching point is being tuned (its trials fail by design): only once it is in use
    assert learner.switches and explored[0] > learner.experiment_episodes + learner.switches[0].tuner.tuning_trials
    first = explored[0] - 1  # its index
    assert not summaries[first - 1].balanced and not summaries[first - 2].balanced
    assert summaries[first].plans[0]["candidates"] == 0  # it began on the remembered plan
    assert all(s.balanced for s in summaries[-3:])
