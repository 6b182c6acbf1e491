"""End-to-end tests of the learning loop on the cart-pole (the model is induced, not given)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qreason.domains import get_task
from qreason.episode import run_planned_episode
from qreason.errors import InputError
from qreason.learner import Learner, LearnerSettings
from qreason.records import ExecutionSettings
from qreason.targets import step_goal
from sim.plant import CartPolePlant


def _train(seed: int, episodes: int, **settings) -> Learner:
    learner = Learner(get_task("cartpole"), LearnerSettings(seed=seed, **settings))
    for _ in range(episodes):
        learner.run_episode()
    return learner


@pytest.fixture(scope="module")
def trained() -> Learner:
    return _train(0, 5)


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 9])
def test_balances_in_the_first_planned_episode(seed):
    learner = _train(seed, 4)
    kinds = [s.kind for s in learner.summaries]
    assert kinds == ["experiment"] * 3 + ["planned"]
    assert learner.summaries[-1].balanced
    assert learner.summaries[-1].reward > -3.0  # random forces score about -8.4
    assert not any(s.balanced for s in learner.summaries[:3])


def test_model_is_induced_with_two_regions(trained):
    model = trained.model
    assert len(model.regions) == 2
    assert model.relevant == ["theta"]
    signs = {c.sign for r in model.regions for c in r.constraints}
    assert signs == {1, -1}
    up = model.region_of({"theta": 0.0, "theta_dot": 0.0})
    assert up.constraint_sign("theta_ddot", "F") == 1
    assert trained.circular == {"theta"}


def test_failed_transition_leads_to_the_swinging_plan(trained):
    """The paper's Figure 3: the direct swing fails for lack of momentum; a re-plan swings back."""
    first_planned = next(s for s in trained.summaries if s.kind == "planned")
    plans = first_planned.plans
    assert plans[0]["outcome"] in ("failed", "stuck")
    failed = tuple(plans[0]["failed"])
    later = plans[1]["plan"]["states"]
    pairs = list(zip(later, later[1:], strict=False))
    assert failed not in pairs  # barred for the rest of the episode
    assert any(p["outcome"] == "goal" for p in plans[1:])
    assert failed in first_planned.failures
    assert trained.transitions.failures(*failed) >= 1  # recorded as negative evidence


def test_executor_holds_the_balanced_state_for_10_s(trained):
    """From the balanced state (inside the goal's bands), the goal's own plan keeps |theta| < 10 deg for 10 s."""
    task = get_task("cartpole")

    class NearlyUp(CartPolePlant):
        def reset(self, rng):
            state = self.pole.reset(theta_rad=math.radians(1.5), theta_dot_rad_s=0.2)
            return np.array([state[2], state[3]])

    long_task = type(task)(**{**task.__dict__, "episode_steps": 500, "make_plant": NearlyUp})
    trace = run_planned_episode(
        long_task, trained.space, trained.model, trained.planner(), trained.executor(), ExecutionSettings(),
        np.random.default_rng(0),
    )
    assert trace.plans == []  # it starts in the goal state and holds it: no plan is needed
    assert np.max(np.abs(np.degrees(trace.observations[:, 0]))) < 10.0


def test_step_goal_targets(trained):
    space = trained.space
    names = [v.label for v in space.space("theta").values()]
    low_mark = names[2]  # the landmark near -90 degrees
    goal = step_goal(space, f"{names[1]}/pos", f"{low_mark}/pos")
    (target, direction), = goal.positions.values()
    assert direction == 1 and math.degrees(target) == pytest.approx(float(low_mark), abs=0.01)
    assert not goal.velocities  # the velocity keeps its sign
    turn = step_goal(space, f"{names[3]}/pos", f"{names[3]}/zero")
    assert turn.velocities == {"theta_dot": 0.0} and not turn.positions


def test_same_seed_same_run():
    a, b = _train(5, 4), _train(5, 4)
    assert [s.reward for s in a.summaries] == [s.reward for s in b.summaries]
    assert [s.plans for s in a.summaries] == [s.plans for s in b.summaries]
    c = _train(6, 4)
    assert [s.reward for s in a.summaries] != [s.reward for s in c.summaries]


def test_observed_only_variant_uses_observed_transitions_only():
    learner = _train(0, 4, transitions="observed")
    for s in learner.summaries[3:]:
        for p in s.plans:
            assert not any(p["plan"]["assumed"])


def test_state_round_trip_continues_identically():
    a = _train(2, 4)
    b = Learner.from_state(get_task("cartpole"), _train(2, 3).state())
    b.run_episode()
    assert [s.reward for s in a.summaries] == [s.reward for s in b.summaries]


def test_experiments_on_while_a_region_boundary_is_unsupported():
    """When random episodes leave a side of the state space unvisited, the tree puts a region boundary
    anywhere in the unsampled gap; experimenting on until every boundary has samples near it places
    it where the constraint changes. The example is seed 13 under 20 N force noise: three episodes
    never lift the pole past -75 deg on one side, the Q+/Q- boundary lands at -15 deg in a 170 deg
    gap; a fourth and a fifth episode bring it near -90 deg and the first planned episode balances,
    while held to three experiments the run does not."""

    task = get_task("cartpole", {"force_noise_n": 20.0})
    adaptive = Learner(task, LearnerSettings(seed=13))
    fixed = Learner(task, LearnerSettings(seed=13, max_experimentation=3))
    for _ in range(6):
        adaptive.run_episode()
    for _ in range(5):
        fixed.run_episode()
    assert [s.kind for s in adaptive.summaries] == ["experiment"] * 5 + ["planned"]
    assert adaptive.experiment_episodes == 5
    assert all(gap <= math.radians(20) for _, _, gap in adaptive.induction.boundary_support())
    assert min(abs(math.degrees(b) + 90) for b in adaptive.model.boundaries("theta")) < 5
    assert adaptive.summaries[-1].balanced
    assert [s.kind for s in fixed.summaries] == ["experiment"] * 3 + ["planned"] * 2
    assert max(gap for _, _, gap in fixed.induction.boundary_support()) > math.radians(90)
    assert not any(s.balanced for s in fixed.summaries)


def test_max_experimentation_must_cover_the_experimentation():
    from qreason.errors import InputError

    with pytest.raises(InputError, match="max_experimentation"):
        LearnerSettings(experimentation=4, max_experimentation=3)
    assert LearnerSettings(experimentation=8).experiment_limit == 8
    assert LearnerSettings().experiment_limit == 6
    from dataclasses import replace

    assert replace(LearnerSettings(), experimentation=8).experiment_limit == 8  # the default follows


def test_a_swing_past_the_goal_inside_the_hold_band_is_caught():
    """A swing that passes the goal state a little too fast, but inside the hold band (15 deg, 2 rad/s),
    counts as reaching the goal and the hold brakes it back; without that capture its last step
    fails and the re-plan from just past the top goes the long way round. The example is seed 0 on a
    0.7 m pole, whose first planned swing-up arrives too fast: caught it balances, uncaught it does not."""
    from dataclasses import replace

    task = get_task("cartpole", {"pole_length_m": 0.7})
    settings = LearnerSettings(seed=0)
    caught = Learner(task, settings)
    for _ in range(4):
        caught.run_episode()
    assert caught.summaries[-1].balanced
    assert any(p["outcome"] == "goal" for p in caught.summaries[-1].plans)
    loose = Learner(task, replace(settings, execution=replace(settings.execution, capture=False)))
    for _ in range(4):
        loose.run_episode()
    assert not loose.summaries[-1].balanced
    into_goal = [p for p in loose.summaries[-1].plans if p["failed"] and p["failed"][1] == "0/zero"]
    assert len(into_goal) >= 3  # missed the goal again and again, re-planning each time


def test_experiments_alternate_the_first_push():
    """Each random schedule that would start the same way as the previous one is mirrored, so both
    departures from the start state are observed; the draws themselves are unchanged. The example
    is seed 9 under 20 N noise, whose three schedules all push right first."""
    from dataclasses import replace


    task = get_task("cartpole", {"force_noise_n": 20.0})
    settings = LearnerSettings(seed=9)
    alternating = Learner(task, settings)
    plain = Learner(task, replace(settings, alternate_experiments=False))
    for _ in range(3):
        alternating.run_episode()
        plain.run_episode()
    firsts = [np.sign(t.controls[0, 0]) for t in alternating.traces]
    assert firsts[0] != firsts[1] and firsts[1] != firsts[2]
    assert len({np.sign(t.controls[0, 0]) for t in plain.traces}) == 1  # all three push the same way
    # a mirrored schedule is the same schedule, sign flipped: the random draws are unchanged
    for a, b in zip(alternating.traces, plain.traces, strict=True):
        assert np.allclose(np.abs(a.controls), np.abs(b.controls))


def test_state_round_trip_keeps_the_incremental_fields():
    """A run continued from its state refits its fields from the saved sums: after more episodes its
    fields, labels and plans are those of the run that was never stopped."""
    a = _train(1, 8)
    b = Learner.from_state(get_task("cartpole"), _train(1, 5).state())
    for _ in range(3):
        b.run_episode()
    assert a.fields == b.fields
    assert np.array_equal(a.induction.labels, b.induction.labels)
    assert [s.plans for s in a.summaries] == [s.plans for s in b.summaries]


def test_a_learner_state_pickles_without_its_caches():
    """A state sent to another process (a pool, ray) pickles; the caches stay behind and are rebuilt."""
    import pickle

    a = _train(2, 5)
    b = Learner.from_state(get_task("cartpole"), pickle.loads(pickle.dumps(a.state())))
    assert b.induction.index is None and "_buffer" not in b.samples.__dict__
    a.run_episode()
    b.run_episode()
    assert a.summaries[-1].reward == b.summaries[-1].reward


def test_one_informed_experiment_and_the_first_plan_balances():
    learner = _train(0, 2, experiments="informed", experimentation=1)
    assert [s.kind for s in learner.summaries] == ["experiment", "planned"]
    assert learner.summaries[1].balanced


def test_experiments_must_be_random_or_informed():
    with pytest.raises(InputError, match="experiments must be one of random, informed"):
        LearnerSettings(experiments="pumped")
