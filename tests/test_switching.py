"""Tests of landmark discovery, the plan that worked, and bisection on a qualitative outcome."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qreason.domains import get_task
from qreason.explain import explain
from qreason.learner import Learner, LearnerSettings
from qreason.records import PlanRecord
from qreason.situation import situation_facts
from qreason.switching import Bisection, SwitchingLandmark, caught_at_goal, straight_into_goal


@pytest.mark.parametrize("threshold", [0.13, 0.5, 0.871, 0.99])
def test_bisection_converges_on_a_known_threshold(threshold):
    tuner = Bisection(good=0.0, bad=1.0, tolerance=0.01)
    for _ in range(20):
        if tuner.converged:
            break
        u = tuner.value
        tuner.record(u, passed=u <= threshold)
    assert tuner.converged and tuner.tuning_trials == tuner.probes <= 7  # log2(1 / 0.01)
    assert threshold - 0.01 <= tuner.value <= threshold  # the last known good, never past it


def test_bisection_margin_and_backoff_in_use():
    tuner = Bisection(good=0.0, bad=1.0, tolerance=0.05, margin=0.1, backoff=0.02)
    while not tuner.converged:
        tuner.record(tuner.value, tuner.value <= 0.6)
    good = tuner.good
    assert tuner.value == pytest.approx(good - 0.1)
    tuner.record(tuner.value, passed=False)  # a failure in use (noise): back off
    assert tuner.good == pytest.approx(good - 0.02)


def test_reopened_bisection_rechecks_the_tuned_value_first():
    tuned = Bisection(good=0.0, bad=1.0, tolerance=0.02)
    while not tuned.converged:
        tuned.record(tuned.value, tuned.value <= 0.7)
    again = tuned.reopen()
    assert not again.converged and again.value == pytest.approx(tuned.value) and again.history == []
    again.record(again.value, passed=True)  # still good on the changed plant: the old bracket stands
    assert again.converged and again.tuning_trials == 1 and again.value == pytest.approx(tuned.value)
    moved = tuned.reopen(margin=0.05)
    assert moved.value == pytest.approx(tuned.good - 0.05)  # the new run's safety margin
    moved = tuned.reopen()
    while not moved.converged:  # on the changed plant only u <= 0.3 works: bisect again from origin
        moved.record(moved.value, moved.value <= 0.3)
    assert 0.28 <= moved.value <= 0.3 and moved.tuning_trials <= 7


def test_switching_landmark_value_and_reason():
    sw = SwitchingLandmark("theta", math.radians(-94.4), -math.pi, math.radians(-90.0), ("a", "b"))
    assert sw.at(0.0) == pytest.approx(math.radians(-94.4))
    assert sw.at(1.0) == pytest.approx(-math.pi)
    assert sw.value == pytest.approx(sw.at(0.5))
    text = sw.reason("rad")
    assert "switch at theta = -137.2 deg" in text and "a -> b failed" in text and "-94.4 deg" in text


@pytest.fixture(scope="module")
def discovered() -> Learner:
    learner = Learner(get_task("cartpole"), LearnerSettings(seed=0))
    for _ in range(4):
        learner.run_episode()
    return learner


def test_split_happens_when_a_step_turns_short(discovered):
    assert len(discovered.switches) == 1
    sw = discovered.switches[0]
    assert sw.variable == "theta" and not sw.in_band  # turned inside the interval: the plan is kept as it went
    first = discovered.summaries[3].plans[0]
    assert tuple(first["failed"]) == sw.failed
    assert sw.turn == pytest.approx(first["failed_values"][0])
    lo, hi = sorted((sw.far_end, sw.aimed))
    assert lo < sw.turn < hi  # the turn lies inside the interval, short of the aimed landmark
    assert discovered.memory.remembered is discovered.traces[3]  # the episode whose plans reached the goal


def test_split_never_happens_otherwise(discovered):
    space = discovered.space
    names = [v.label for v in space.space("theta").values()]
    low = names[2]  # the landmark near -90
    overshoot = PlanRecord(0, {}, "failed", (f"0..{names[-3]}/neg", "0/zero"), failed_into="0/neg",
                           failed_values=[0.01, -1.0])
    stuck = PlanRecord(0, {}, "stuck", (f"{names[1]}/pos", f"{low}/pos"), failed_into=f"{names[1]}/pos",
                       failed_values=[-2.0, 0.5])
    success = PlanRecord(0, {}, "goal")
    into_other = PlanRecord(0, {}, "failed", (f"{names[1]}/pos", f"{low}/pos"), failed_into=f"{names[1]}/neg",
                            failed_values=[-2.0, -0.5])
    for record in (overshoot, stuck, success, into_other):
        assert discovered.memory.turned_short(discovered.space, discovered.task.domain, record) is None
    short = PlanRecord(0, {}, "failed", (f"{names[1]}/pos", f"{low}/pos"), failed_into=f"{names[1]}/zero",
                       failed_values=[-1.65, 0.1])
    assert discovered.memory.turned_short(discovered.space, discovered.task.domain, short) is not None
    plain = Learner(get_task("cartpole"), LearnerSettings(seed=0, discover_landmarks=False))
    for _ in range(5):
        plain.run_episode()
    assert plain.switches == []


def test_remembered_plan_is_re_expressed_over_the_refined_space(discovered):
    plan = discovered.preferred_plan()
    sw = discovered.switches[0]
    label = discovered.space.space("theta").label(sw.value, sw.value)
    assert plan[0] == "-180/zero" and plan[-1] == "0/zero"
    assert f"{label}/pos" in plan  # the plan now passes the new landmark ...
    assert any(s.endswith("/zero") and label in s.split("/")[0] for s in plan)  # ... and turns past it
    space = discovered.space
    for a, b in zip(plan, plan[1:], strict=False):
        sa, sb = space.parse_state(a), space.parse_state(b)
        assert all(x == y or y in qs.neighbours(x) for qs, x, y in zip(space.spaces, sa.values, sb.values,
                                                                       strict=True))


def test_landmark_appears_in_facts_and_explain(discovered):
    sw = discovered.switches[0]
    label = discovered.space.space("theta").label(sw.value, sw.value)
    facts = situation_facts(discovered.space, discovered.model, discovered.transitions)
    assert f'point("theta","{label}")' in facts
    text = explain(discovered).text()
    assert "Landmarks discovered while learning" in text and f"switch at theta = {math.degrees(sw.value):.1f}" in text


def test_tuning_reaches_near_optimal_reward_without_using_rewards():
    learner = Learner(get_task("cartpole"), LearnerSettings(seed=0))
    for _ in range(16):
        learner.run_episode()
    sw = learner.switches[0]
    assert sw.tuner.converged and sw.tuner.tuning_trials <= 10
    assert sw.tuner.probes == 16 - 4  # one trial per planned episode after the discovery
    late = [s.reward for s in learner.summaries[-3:]]
    assert np.mean(late) > -1.45  # the plain loop scores about -1.75; the bound is about -1.40
    assert all(s.balanced for s in learner.summaries[3:])


def test_an_overshoot_caught_at_the_goal_is_not_a_failed_step(discovered):
    goal = "0/zero"
    plan = discovered.preferred_plan()
    overshoot = PlanRecord(0, {"states": plan}, "failed", (plan[-2], goal), failed_into="0/pos",
                           failed_values=[0.0, 0.5])
    assert caught_at_goal(discovered.space, overshoot)
    short = PlanRecord(0, {"states": plan}, "failed", (plan[-2], goal), failed_into=plan[-2].split("/")[0] + "/zero",
                       failed_values=[-0.3, 0.0])
    assert caught_at_goal(discovered.space, short)  # at rest just short of the goal: caught by one more step
    away = next(v.label for v in discovered.space.space("theta").values() if v.is_point and v.lo > 1.0)  # ~90 deg
    fell = PlanRecord(0, {"states": plan}, "failed", (plan[-2], goal), failed_into=f"{away}/pos",
                      failed_values=[1.5, 0.5])
    elsewhere = PlanRecord(0, {"states": plan}, "failed", (plan[1], plan[2]), failed_into="0/pos",
                           failed_values=[0.0, 0.5])
    assert not caught_at_goal(discovered.space, fell)  # fell back, far from the goal
    assert not caught_at_goal(discovered.space, elsewhere)  # not the last step
    assert not caught_at_goal(discovered.space, PlanRecord(0, {"states": plan}, "goal"))


def test_the_remembered_plan_goes_straight_into_the_goal(discovered):
    plan = discovered.preferred_plan()
    goal = plan[-1]
    edges = discovered.planner().knowledge(goal).edges
    assert (plan[-2], goal) in edges
    assert not any((s, goal) in edges for s in plan[:-2])  # cut at the first state with a way in
    dawdle = [*plan[:-1], plan[-2].split("/")[0] + "/zero", goal]
    assert straight_into_goal(dawdle, edges) == plan


def test_reopened_bisection_keeps_its_direction_when_the_margin_fails():
    tuned = Bisection(good=0.03, bad=0.04, tolerance=0.02)  # converged close to the known-good end
    assert tuned.converged
    again = tuned.reopen(margin=0.05)
    assert again.value == 0.0  # the margin would move it past the known-good end, u = 0: it stops there
    again.record(again.value, passed=False)
    assert again.converged and again.good == 0.0 and again.bad > again.good  # still bad on the high side
    assert again.value == 0.0  # in use: the margin, towards the good side, bounded by u = 0
    again.record(again.value, passed=False)  # a failure in use backs off towards the good side too
    assert again.good == 0.0  # but never below u = 0 (issue 15: the switching point left its interval)


def test_the_tuner_never_leaves_its_bounds():
    """Failures in use back the switching point off towards the known-good end, but never past it: u
    below 0 would put the switching point beyond the landmark it splits."""
    from qreason.switching import Bisection

    tuner = Bisection(tolerance=0.02, margin=0.05)
    for passed in (True, False, True, False, False, True, False):  # bisect until converged
        tuner.record(tuner.value, passed)
        if tuner.converged:
            break
    for _ in range(200):  # then fail in use, again and again
        assert 0.0 <= tuner.value <= 1.0
        tuner.record(tuner.value, False)
    assert tuner.value == 0.0 and tuner.good == 0.0
    mirrored = Bisection(good=1.0, bad=0.0, tolerance=0.5, margin=0.2)
    assert mirrored.converged is False and 0.0 <= mirrored.value <= 1.0
    for _ in range(100):
        mirrored.record(mirrored.value, not mirrored.converged)
        assert 0.0 <= mirrored.value <= 1.0 and 0.0 <= mirrored.good <= 1.0
    reopened = tuner.reopen(margin=0.3)
    assert reopened.value == 0.0  # the re-check of the tuned value stays inside too


def _swing_space(switch_deg: float | None):
    """The cart-pole's space (theta circular) with the model's boundaries and a switching landmark."""
    from qreason.statespace import StateSpace

    space = StateSpace.from_domain(get_task("cartpole").domain).with_circular(["theta"])
    for deg in (-90.0, 90.0) if switch_deg is None else (-90.0, 90.0, switch_deg):
        space = space.with_landmark("theta", math.radians(deg))
    return space


def _switch(turn_deg: float, switch_deg: float, far_deg: float) -> SwitchingLandmark:
    turn, far = math.radians(turn_deg), math.radians(far_deg)
    u = (math.radians(switch_deg) - turn) / (far - turn)
    return SwitchingLandmark("theta", turn, far, math.radians(90.0 if turn_deg > 0 else -90.0), ("a", "b"),
                             Bisection(good=u, bad=u + 0.001))


@pytest.mark.parametrize("sign", [1, -1])
def test_the_remembered_swing_turns_between_its_switching_point_and_the_landmark_aimed_at(sign):
    from qreason.switching import through_switch

    space = _swing_space(sign * 146.0)
    sw = _switch(sign * 91.2, sign * 146.0, sign * 180.0)
    assert math.isclose(sw.value, math.radians(sign * 146.0))

    def at(deg: float, v: float) -> str:
        return space.locate([math.radians(sign * deg), sign * v]).name

    toward, back = -1.0, 1.0  # the swing away from hanging (towards 146, then 120) and back
    start, end = [at(180, 0.0), at(180, toward), at(160, toward)], [at(180, back), at(-170, back), at(-90, back)]
    right = start + [at(146, toward), at(120, toward), at(120, 0.0), at(120, back), at(146, back), at(160, back)] + end
    at_point = start + [at(146, toward), at(146, 0.0), at(146, back), at(160, back)] + end
    assert through_switch(space, sw, at_point) == right  # turned at the switching point: past it
    short = start + [at(160, 0.0), at(160, back)] + end  # turned before the switching point
    assert through_switch(space, sw, short) == right
    in_band = start + [at(146, toward), at(120, toward), at(90, toward), at(90, 0.0), at(90, back),
                       at(120, back), at(146, back), at(160, back)] + end  # stopped in the aimed landmark's band
    assert through_switch(space, sw, in_band) == right
    assert through_switch(space, sw, right) == right  # already between: as it was
    ends_turning = start + [at(160, 0.0), at(160, back)]
    assert through_switch(space, sw, ends_turning) == ends_turning  # ends in the turn: nothing to come back through
    coming_back = [at(146, back), at(146, 0.0), at(146, toward), at(160, toward), at(180, toward)] + end[1:]
    assert through_switch(space, sw, coming_back) == coming_back  # a stop reached moving back is not the swing
    looped = at_point + [at(120, 0.0)]
    assert through_switch(space, sw, looped) == looped  # the rewrite would visit a state twice


@pytest.mark.parametrize("into", [False, True])  # the failed step: leaving the landmark, or the one into it
@pytest.mark.parametrize("sign", [1, -1])  # -1: the interval 90..180 deg, its far end the range's end across the wrap
def test_a_swing_stopping_in_the_band_short_of_its_landmark_splits_the_interval_before_it(sign, into):
    """``landmark -> next interval`` or ``interval -> landmark`` ending at ``landmark/zero``: the push
    from rest at the bottom reached the aimed landmark's band and turned there (short of it, or just
    past it inside the band)."""
    from qreason.switching import turned_short

    space, domain = _swing_space(None), get_task("cartpole").domain
    band = domain.variable("theta").band

    def at(deg: float, v: float) -> str:
        return space.locate([math.radians(sign * deg), sign * v]).name

    def record(turn_deg: float, start: list[str] | None = None) -> PlanRecord:
        """A swing from rest at the bottom that left -90 deg moving up, then stopped inside its band."""
        states = (start or [at(-180, 0.0), at(-180, 1.0)]) + [at(-120, 1.0), at(-90, 1.0), at(-60, 1.0), at(0, 0.0)]
        failed = (at(-120, 1.0), at(-90, 1.0)) if into else (at(-90, 1.0), at(-60, 1.0))
        return PlanRecord(0, {"states": states}, "failed", failed, failed_into=at(-90, 0.0),
                          failed_values=[math.radians(sign * turn_deg), 0.0], reached=len(states) - 3 - into)

    sw = turned_short(space, domain, record(-91.2))
    assert sw is not None and sw.variable == "theta" and sw.in_band
    assert (sw.turn, sw.aimed, sw.far_end) == pytest.approx(
        (math.radians(-91.2 * sign), math.radians(-90.0 * sign), -math.pi * sign))
    for u in (sw.tuner.low, sw.tuner.value, sw.tuner.good):  # every switching point clear of the aimed band
        assert sw.tuner.low <= u and abs(sw.at(u) - sw.aimed) >= 2 * band - 1e-12
    assert abs(sw.at(sw.tuner.low) - sw.aimed) == pytest.approx(2 * band)  # and no further than it must be
    reopened = sw.tuner.reopen()  # a transferred landmark whose value fails on the new plant
    reopened.record(reopened.value, passed=False)
    assert reopened.good >= sw.tuner.low and reopened.value >= sw.tuner.low
    past = turned_short(space, domain, record(-88.8))  # stopped inside the band, just past the landmark
    assert past is not None and past.in_band
    for u in (past.tuner.low, past.tuner.value, past.tuner.good):  # still split on the interval's side
        assert (past.at(u) - past.aimed) * (past.far_end - past.aimed) > 0
        assert abs(past.at(u) - past.aimed) >= 2 * band - 1e-12
    assert turned_short(space, domain, record(-87.5)) is None  # stopped beyond the band: not in it
    momentum = [at(150, 0.0), at(150, 1.0), at(180, 1.0)]  # the swing came over the bottom from the other side
    assert turned_short(space, domain, record(-91.2, momentum)) is None
    far = PlanRecord(0, {}, "failed", (at(-90, 1.0), at(-60, 1.0)), failed_into=at(-60, 0.0),
                     failed_values=[math.radians(-60.0 * sign), 0.0])
    assert turned_short(space, domain, far) is None  # reached the next interval: nothing turned short


def test_a_swing_stopping_in_the_band_of_the_bottom_landmark_across_the_wrap():
    """The aimed landmark is the range's end (-180 = 180 deg): distances go the short way round."""
    from qreason.switching import turned_short

    space, domain = _swing_space(None), get_task("cartpole").domain

    def at(deg: float, v: float) -> str:
        return space.locate([math.radians(deg), v]).name

    def record(turn_deg: float) -> PlanRecord:  # from rest at -90 deg down towards -180, stopped in its band
        states = [at(-90, 0.0), at(-90, -1.0), at(-120, -1.0), at(-180, -1.0), at(170, -1.0), at(0, 0.0)]
        return PlanRecord(0, {"states": states}, "failed", (at(-180, -1.0), at(170, -1.0)),
                          failed_into=at(-180, 0.0), failed_values=[math.radians(turn_deg), 0.0], reached=3)

    sw = turned_short(space, domain, record(-179.5))
    assert sw is not None
    assert (sw.turn, sw.far_end) == pytest.approx((math.radians(-179.5), math.radians(-90.0)))
    assert abs(abs(sw.aimed) - math.pi) < 1e-12
    assert all(-math.pi < sw.at(u) < math.radians(-90.0) for u in (sw.tuner.low, sw.tuner.value, sw.tuner.bad))
    assert turned_short(space, domain, record(179.5)) is not None  # just past the bottom, inside its band
    assert turned_short(space, domain, record(177.5)) is None  # beyond the band


def test_the_bottom_landmark_approached_from_the_other_side_of_the_wrap():
    from qreason.switching import turned_short

    space, domain = _swing_space(None), get_task("cartpole").domain

    def at(deg: float, v: float) -> str:
        return space.locate([math.radians(deg), v]).name

    states = [at(90, 0.0), at(90, 1.0), at(120, 1.0), at(180, 1.0), at(-170, 1.0), at(0, 0.0)]
    record = PlanRecord(0, {"states": states}, "failed", (at(180, 1.0), at(-170, 1.0)), failed_into=at(180, 0.0),
                        failed_values=[math.radians(179.5), 0.0], reached=3)
    sw = turned_short(space, domain, record)
    assert sw is not None
    assert (sw.turn, sw.far_end) == pytest.approx((math.radians(179.5), math.radians(90.0)))
    assert all(math.radians(90.0) < sw.at(u) < math.pi for u in (sw.tuner.low, sw.tuner.value, sw.tuner.bad))


def test_an_arrival_caught_in_the_hold_band_is_an_arrival_of_the_executed_path(discovered):
    """A swing that passes the goal state too fast inside its hold band (a capture) arrived: its path
    ends in the goal the plan aimed at, cut before the step that passed; without the capture it
    never entered the goal state, and there is no path."""
    from dataclasses import replace

    from qreason.abstraction import executed_path
    from qreason.goal import goal_states

    space, domain = discovered.space, discovered.task.domain
    (goal,) = goal_states(space, domain)
    t = np.arange(40) * domain.dt_s
    theta = -0.6 + 1.5 * t  # rising at 1.5 rad/s through the top, never stopping there
    observations = np.stack([theta, np.full_like(theta, 1.5)], axis=1)
    controls = np.full((len(t) - 1, 1), 100.0)
    passed = int(np.argmax(theta > 0))  # the first observation past the top
    aimed = {"states": [space.locate(observations[0]).name, goal], "actions": [], "assumed": []}
    record = PlanRecord(0, aimed, "goal", captured=passed)
    trace = discovered.traces[-1]
    caught = replace(trace, observations=observations, controls=controls, plans=[record], failures=[])
    states, actions = executed_path(space, domain, caught, allow_loops=False)
    assert states[-1] == goal and states[-2] == space.locate(observations[passed - 1]).name
    assert len(actions) == len(states) - 1 and actions[-1] == actions[-2]
    assert all(s != goal for s in states[:-1])
    uncaught = replace(caught, plans=[replace(record, captured=None)])
    assert executed_path(space, domain, uncaught) is None
    # the action of the path's last step is the one applied in the step that passed (braking here)
    braked = controls.copy()
    braked[passed - 1] = -100.0
    _, braked_actions = executed_path(space, domain, replace(caught, controls=braked))
    assert braked_actions[-1] != actions[-1] and braked_actions[:-1] == actions[:-1]
    # passed on the very first step: the path is the start and the goal
    first = PlanRecord(0, aimed, "goal", captured=1)
    at_once = replace(caught, observations=observations[passed - 1:], controls=controls[passed - 1:], plans=[first])
    assert executed_path(space, domain, at_once) == ([space.locate(observations[passed - 1]).name, goal],
                                                       [actions[-1]])


def test_on_a_short_track_a_caught_arrival_discovers_the_switching_landmark():
    """On the +-1 m track the first planned swing-ups are caught in the hold band and never rest
    exactly at the top (the cart is braked short of the wall meanwhile): the capture is what lets
    the switching landmark be discovered there, and the tuned swing-up then succeeds."""
    from qreason.description import domain_settings

    task = get_task("cartpole-track-short")
    learner = Learner(task, domain_settings(task, LearnerSettings(seed=100)))
    for _ in range(10):
        learner.run_episode()
    assert learner.switches and learner.memory.remembered is not None
    assert any(p["captured"] is not None for s in learner.summaries for p in s.plans)
    assert any(s.balanced for s in learner.summaries[6:])
