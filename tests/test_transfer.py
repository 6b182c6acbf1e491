"""Transfer (``--init-from``): what a changed plant keeps, what it re-learns, and what it refuses."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from qreason.acceleration import FieldSums
from qreason.checkpoint import through_file
from qreason.domains import get_task
from qreason.errors import InputError
from qreason.learner import Learner, LearnerSettings
from qreason.transfer import compatibility_problems, plan_shape, transfer_learner, transfer_report
from sim.cartpole import CartPoleParams
from sim.plant import CartPolePlant

LONG = {"pole_length_m": 2.0, "pole_mass_kg": 0.5, "cart_mass_kg": 5.0}
SHORT = {"pole_length_m": 0.5, "max_speed_rad_s": 8.886}  # the speed cap scaled with sqrt(g / l)
META = {"domain": "cartpole", "plant": {}}


@pytest.fixture(scope="module")
def source() -> Learner:
    """A source run whose switching landmark is tuned (seed 0 on the paper's plant: discovered in episode 4)."""
    learner = Learner(get_task("cartpole"), LearnerSettings(seed=0))
    for _ in range(12):
        learner.run_episode()
    assert learner.switches and learner.switches[0].tuner.converged
    return learner


def _state(learner: Learner) -> dict:
    return through_file(learner.state())  # what a checkpoint gives back


def _transfer(source: Learner, plant: dict, episodes: int, seed: int = 7, retry_shortest: bool = True) -> Learner:
    learner = transfer_learner(META, _state(source), get_task("cartpole", plant), LearnerSettings(seed=seed), "src",
                               retry_shortest=retry_shortest)
    for _ in range(episodes):
        learner.run_episode()
    return learner


@pytest.mark.parametrize("plant", [LONG, SHORT], ids=["long-heavy", "short"])
def test_kept_plan_balances_in_the_first_episode_with_model_and_landmark(source, plant):
    learner = _transfer(source, plant, 3, retry_shortest=False)
    assert [s.kind for s in learner.summaries] == ["planned"] * 3  # no experimentation
    assert all(s.balanced for s in learner.summaries)
    report = transfer_report(learner)
    assert report["model_unchanged"] is True and report["model_changes"] == []
    assert report["label_agreement"] >= 0.9
    assert report["plan_unchanged"] is True and report["plan"] == report["source_plan"]
    assert report["first_balanced_episode"] == 1 and report["shortest_retry"] is None
    (mark,) = report["landmarks"]
    assert mark["trials"] == 1 and mark["tuned"]  # re-checked once, passed: the old bracket stands
    assert mark["value"] == pytest.approx(source.switches[0].value)


def test_the_landmark_is_rechecked_on_the_new_plant_s_fields_not_the_source_s(source):
    """The first episode on a changed plant runs on the source's acceleration fields: whatever it does
    is no trial of the switching point here. The re-check waits for the first episode on fields
    fitted on this plant's samples."""
    learner = _transfer(source, SHORT, 1, retry_shortest=False)
    (mark,) = learner.switches
    assert mark.tuner.recheck and mark.tuner.history == []  # the reopened tuner: no trial yet
    learner.run_episode()
    assert not mark.tuner.recheck and len(mark.tuner.history) == 1


def test_the_long_pole_swings_straight_up_and_drops_the_landmark(source):
    learner = _transfer(source, LONG, 2)
    report = transfer_report(learner)
    assert report["shortest_retry"] == "worked" and report["landmarks"] == []
    assert [m["value"] for m in report["landmarks_dropped"]] == [pytest.approx(source.switches[0].value)]
    assert report["plan_unchanged"] is False and len(report["plan"]) < len(report["source_plan"])
    assert report["model_unchanged"] is True
    assert all(s.balanced for s in learner.summaries)
    assert learner.summaries[1].plans[0]["outcome"] == "goal"  # the new plan that worked, followed
    assert learner.summaries[1].reward > -1.0  # the swing-up without the back-swing (-1.44 with it)


def test_the_short_pole_still_needs_the_landmark(source):
    learner = _transfer(source, SHORT, 2)
    report = transfer_report(learner)
    assert report["shortest_retry"] == "failed" and len(report["landmarks"]) == 1
    assert report["plan_unchanged"] is True
    assert learner.summaries[1].balanced and learner.summaries[1].plans[0]["outcome"] == "goal"


def test_execution_parameters_are_relearned_on_the_new_plant(source):
    learner = transfer_learner(META, _state(source), get_task("cartpole", LONG), LearnerSettings(seed=7), "src")
    before = learner.fields["theta"]
    assert before == source.fields["theta"]  # the source's serve the first episode only
    learner.run_episode()
    after = learner.fields["theta"]
    assert sum(after.counts) <= len(learner.samples) * 36  # fitted on the new plant's samples alone
    assert set(learner.samples["episode"]) == {0.0}
    # the field is the one of the new plant's samples alone (one episode: most of its bins borrow)
    samples, period = learner.samples, 2 * np.pi
    alone = FieldSums.brought_up(None, samples["theta"], samples["theta_ddot"], samples["F"], (-100.0, 100.0), period)
    assert after == alone.field() and after != before
    # the 2 m pole on a 5 kg cart: the same force gain
    assert max(abs(b) for b in after.b1) == pytest.approx(max(abs(b) for b in before.b1), rel=0.25)
    speeds = np.abs(learner.traces[0].observations[:, 1]).max()
    assert learner.top_speeds["theta_dot"] == pytest.approx(speeds)


def test_source_transitions_are_evidence_before_any_new_episode(source):
    learner = transfer_learner(META, _state(source), get_task("cartpole", LONG), LearnerSettings(seed=7), "src")
    assert learner.episode == 0 and learner.prior_traces
    observed = set(learner.transitions.observed)
    assert observed == set(source.transitions.observed)  # the same space, the same evidence
    domain = learner.task.domain
    start, goal = (learner.space.locate([values[n] for n in domain.names]).name
                   for values in (domain.initial, domain.goal))
    assert learner.planner().plans(start, goal, 12)  # a plan from hanging down to upright, at once


class _ReversedForce(CartPolePlant):
    """A plant whose actuator is wired the other way round: the model's signs no longer hold."""

    def step(self, controls: np.ndarray) -> tuple[np.ndarray, float]:
        return super().step(-np.asarray(controls, dtype=float))


def test_a_contradicted_model_is_replaced(source):
    task = dataclasses.replace(get_task("cartpole"), make_plant=lambda: _ReversedForce(CartPoleParams()))
    assert compatibility_problems(source.task, task) == []  # nothing in the description tells
    learner = transfer_learner(META, _state(source), task, LearnerSettings(seed=3), "src")
    learner.run_episode()
    learner.run_episode()
    report = transfer_report(learner)
    assert report["label_agreement"] < 0.5  # the new plant's labels say the opposite
    assert report["model_unchanged"] is False and report["model_changes"]
    upright = learner.model.region_of({"theta": 0.0, "theta_dot": 0.0})
    assert str(upright.constraints[0]) == "theta_ddot = Q-(F)"


def test_incompatible_domains_are_refused(source):
    pendulum = get_task("pendulum")
    problems = compatibility_problems(source.task, pendulum)
    assert any("controls" in p for p in problems)
    with pytest.raises(InputError, match="does not match"):
        transfer_learner(META, _state(source), pendulum, LearnerSettings(), "src")
    moved_goal = dataclasses.replace(source.task, domain=dataclasses.replace(
        source.task.domain, goal={"theta": math.radians(10), "theta_dot": 0.0}))
    assert any(p.startswith("goal values") for p in compatibility_problems(source.task, moved_goal))
    assert compatibility_problems(source.task, get_task("cartpole", LONG)) == []


def test_a_run_without_a_model_cannot_seed_a_transfer():
    young = Learner(get_task("cartpole"), LearnerSettings(seed=0))
    young.run_episode()  # experimentation only
    with pytest.raises(InputError, match="no model yet"):
        transfer_learner(META, _state(young), get_task("cartpole"), LearnerSettings(), "young")


def test_plan_shape_ignores_where_a_landmark_sits(source):
    plan = source.preferred_plan()
    shape = plan_shape(source.space, plan)
    moved = source.space.with_landmark("theta", source.switches[0].value)  # already there: same space
    assert plan_shape(moved, plan) == shape
    assert len(shape) == len(plan) and shape[0] != shape[-1]
    assert plan_shape(source.space, None) is None


def test_transfer_is_seeded(source):
    a = _transfer(source, LONG, 2, seed=5)
    b = _transfer(source, LONG, 2, seed=5)
    assert [s.reward for s in a.summaries] == [s.reward for s in b.summaries]
    np.testing.assert_array_equal(a.traces[-1].controls, b.traces[-1].controls)


def test_report_tells_transferred_dropped_and_new_landmarks_apart(source):
    from qreason.switching import SwitchingLandmark

    learner = _transfer(source, LONG, 1)  # the straight swing-up: the landmark is dropped
    found = SwitchingLandmark("theta", 2.0, 3.0, 1.6, ("a", "b"))  # as if discovered here later
    learner.switches.append(found)
    report = transfer_report(learner)
    assert [m["value"] for m in report["landmarks_dropped"]] == [pytest.approx(source.switches[0].value)]
    (mark,) = report["landmarks"]
    assert mark["transferred"] is False and mark["source_value"] is None
