"""The swing's way round from the acceleration field (qreason.swingway): the fine field, where a swing
turns and ends, the catch, the pump's first push, the turn, the slow last climb; and in episodes of
gymnasium's Pendulum-v1 on one trained learner, with the setting on and off."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from qreason.acceleration import AccelerationField
from qreason.domainfile import domain_settings
from qreason.domains import get_task
from qreason.executor import Chain, ControlTranslation, Executor, StepGoal
from qreason.learner import Learner, LearnerSettings
from qreason.priority import turn_point
from qreason.statespace import StateSpace
from qreason.swingway import SwingWay, stop_distance, swing_end
from tests.test_pendulum import _StartAt

R = math.radians
BINS = 36


def _pendulum_field() -> AccelerationField:
    """Pendulum-v1's own acceleration, 15 sin(theta) + 3 u, on the learner's 10 deg bins."""
    width = 2 * math.pi / BINS
    centres = [-math.pi + (k + 0.5) * width for k in range(BINS)]
    return AccelerationField(-math.pi, width, tuple(15 * math.sin(c) for c in centres), (3.0,) * BINS,
                             (100,) * BINS, -2.0, 2.0, 2 * math.pi)


@pytest.fixture(scope="module")
def way() -> SwingWay:
    executor = Executor([Chain("theta", "theta_dot", "theta_ddot", 2 * math.pi)], {"u": ControlTranslation(-2.0, 2.0)},
                        {"theta": _pendulum_field()}, {"theta_dot": 8.0}, 20.0)
    space = StateSpace.from_domain(get_task("pendulum").domain, circular=["theta"])
    return SwingWay(space, executor, StepGoal(positions={"theta": (0.0, 0)}, velocities={"theta_dot": 0.0}))


def _at(deg: float, speed: float) -> dict[str, float]:
    return {"theta": R(deg), "theta_dot": speed}


def test_the_fine_field_changes_sign_near_where_full_torque_just_holds_against_gravity():
    """15 sin(theta) = 6 at 23.6 deg: on 10 deg bins the whole bin 20..30 deg says the torque loses."""
    coarse = _pendulum_field()
    fine = coarse.refined(5)
    assert fine.bins == 5 * BINS and fine.bin_width == pytest.approx(coarse.bin_width / 5)
    assert all(coarse.reachable(R(d), -1) < 0 for d in (21, 23, 25, 29))
    assert fine.reachable(R(21), -1) > 0 and fine.reachable(R(23), -1) > 0
    assert fine.reachable(R(24.5), -1) < 0 and fine.reachable(R(26), -1) < 0
    assert fine.line(R(25)) == coarse.line(R(25))  # at a coarse bin's centre the line is its own
    assert coarse.refined(1) is coarse


def test_turn_point_is_exact_under_a_constant_deceleration():
    line = AccelerationField(0.0, 1.0, (-2.0,) * 10, (0.0,) * 10, (100,) * 10, -1.0, 1.0)
    t, x = turn_point(line, 0.5, 3.0, +1, 100.0)
    assert t == pytest.approx(1.5) and x == pytest.approx(0.5 + 9.0 / 4.0)
    assert turn_point(line, 0.5, -3.0, +1, 100.0) == (0.0, 0.5)  # already moving the other way
    speeding = AccelerationField(0.0, 1.0, (2.0,) * 10, (0.0,) * 10, (100,) * 10, -1.0, 1.0)
    t, x = turn_point(speeding, 0.5, 1.0, +1, 100.0)
    assert t == math.inf and math.isnan(x)


def test_a_swing_from_near_the_bottom_pushed_through_it_ends_higher(way):
    """At rest 10 deg from hanging: pushed up the near side it turns about 38 deg up; pushed through
    the bottom (gravity and torque together) it ends about 60 deg up the other side: the pump starts there."""
    fine = _pendulum_field().refined(5)
    near = swing_end(fine, R(170), 0.0, -1, 8.0)
    through = swing_end(fine, R(170), 0.0, +1, 8.0)
    assert near is not None and through is not None
    assert 130 < math.degrees(near) < 150
    assert -135 < math.degrees(through) < -105
    assert way.pump_way(_at(170, 0.0), "theta") == +1
    assert way.pump_way(_at(152, -0.65), "theta") == +1  # moving slowly up the near side: turn back
    assert way.pump_way(_at(-152, 0.65), "theta") == -1  # the mirror image


def test_the_catch_is_the_shorter_way_in_reach(way):
    assert way.catch(_at(21, 0.0)) and way.catch(_at(-23, 0.0))  # full torque just rights it
    assert not way.catch(_at(26, 0.0))  # gravity wins there at rest
    assert way.catch(_at(26, -1.0))  # moving up fast enough
    assert not way.catch(_at(14, 1.9))  # moving away: stopped only past the bottom, which is no catch
    arriving_fast = _at(100, -8.0)  # in reach, but faster than the hold band's 2 rad/s: over the top
    assert not SwingWay(way.space, way.executor, way.hold, {"theta": R(15), "theta_dot": 2.0}).catch(arriving_fast)
    assert way.catch(arriving_fast)  # (without the band's speeds it would count)
    assert not way.catch(_at(150, 0.0))


def test_stop_distance_and_swing_end_on_a_constant_field():
    line = AccelerationField(0.0, 1.0, (-2.0,) * 10, (0.0,) * 10, (100,) * 10, -1.0, 1.0)  # pushes down
    assert stop_distance(line, 5.0, 3.0, -1, 100.0) == pytest.approx(9.0 / 4.0, rel=0.02)  # v^2 / 2a
    assert stop_distance(line, 5.0, -3.0, -1, 100.0) == 0.0  # not moving against the push
    assert math.isnan(swing_end(line, 5.0, 0.0, -1, 100.0, max_time_s=1.0))  # speeding up: no end in time
    flat = AccelerationField(-math.pi, 2 * math.pi / 8, (0.0,) * 8, (1.0,) * 8, (9,) * 8, -1.0, 1.0, 2 * math.pi)
    assert swing_end(flat, 0.0, 0.0, +1, 100.0) is None  # pushed round a whole period: over the top
    end = swing_end(_pendulum_field().refined(5), R(170), 0.0, +1, 8.0)
    assert end is not None and -math.pi <= end < math.pi  # wrapped into the range


def test_a_swing_turns_where_it_cannot_make_it_on_but_can_back(way):
    step = ("-180..0/pos", "0/pos")
    assert way.turns(step, _at(-163, 5.0))  # short of the top on; back round in reach
    assert not way.turns(step, _at(-163, 3.0))  # neither way: no turn (the pump goes on)
    assert not way.turns(step, _at(-163, 7.0))  # it makes it on
    assert not way.turns(("-180..0/neg", "-180/neg"), _at(-163, 5.0))  # a step the other way: not this swing's


def test_a_slow_last_climb_is_still_on_its_way(way):
    assert way.on_way(_at(-25, 0.45))
    assert not way.on_way(_at(150, -0.5)) and not way.on_way(_at(-40, 1.0)) and not way.on_way(_at(-25, 0.0))


def test_positions_on_a_line_are_left_alone():
    executor = Executor([Chain("x", "x_dot", "x_ddot")], {"u": ControlTranslation(-1.0, 1.0)},
                        {"x": AccelerationField(0.0, 1.0, (0.0,) * 4, (1.0,) * 4, (9,) * 4, -1.0, 1.0)},
                        {"x_dot": 1.0})
    space = StateSpace.from_domain(get_task("pendulum").domain, circular=["theta"])
    linear = SwingWay(space, executor, StepGoal(positions={"x": (3.0, 0)}))
    assert linear.chains == {} and not linear.catch({"x": 2.9, "x_dot": 0.0})
    assert not linear.on_way({"x": 1.0, "x_dot": 1.0})


# -- in episodes: one learner trained on random starts, the same episode with the setting on and off --------
def _trained() -> tuple[Learner, _StartAt]:
    task = get_task("pendulum")
    plant = _StartAt(task.make_plant())
    task = dataclasses.replace(task, make_plant=lambda: plant)
    learner = Learner(task, domain_settings(task, LearnerSettings(seed=0)))
    assert learner.settings.execution.swing_by_field  # pendulum.toml sets it
    for _ in range(5):
        plant.start = tuple(float(v) for v in np.random.default_rng(len(learner.traces)).uniform([-3, -1], [3, 1]))
        learner.run_episode()
    return learner, plant


def _episode(start: tuple[float, float], on: bool):
    learner, plant = _trained()
    learner.settings = dataclasses.replace(learner.settings, execution=dataclasses.replace(
        learner.settings.execution, swing_by_field=on))
    plant.start = (R(start[0]), start[1])
    before = learner.transitions.copy()
    summary = learner.run_episode()
    return summary, learner.traces[-1], learner.transitions == before


@pytest.mark.parametrize("start", [(22.0, 0.0), (-23.0, 0.0)])
def test_a_start_full_torque_can_right_is_caught_and_held_instead_of_going_round(start):
    summary, trace, unchanged = _episode(start, on=True)
    assert summary.plans == [] and trace.held_from_start == 200 and unchanged  # held: no transitions from it
    assert summary.balanced and summary.gym_return > -10
    off, _, _ = _episode(start, on=False)
    assert off.plans and off.gym_return < -100  # the plan went down and round


@pytest.mark.parametrize("start", [(152.0, -0.65), (-168.0, 0.16), (165.0, -0.3)])
def test_a_slow_start_near_the_bottom_pumps_with_fewer_half_swings(start):
    summary, trace, _ = _episode(start, on=True)
    outcomes = [p["outcome"] for p in summary.plans]
    assert "turned" in outcomes and summary.balanced
    assert len(trace.failures) == sum(o in ("failed", "stuck") for o in outcomes)  # a turn is no failure
    off, _, _ = _episode(start, on=False)
    assert "turned" not in [p["outcome"] for p in off.plans]
    assert summary.gym_return > off.gym_return + 20


class _AlwaysTurn:
    """A SwingWay that says every swing should turn (and nothing else)."""

    def __init__(self, space, executor, hold, hold_exit=None, mode="single") -> None:
        self.asked = 0

    def turns(self, pair, values) -> bool:
        self.asked += 1
        return True

    def swung_back(self, values) -> bool:  # the single turn's rule: no swing ever ends
        return False

    def pump(self, candidates, values, *plans_from):
        return list(candidates)

    def catch(self, values) -> bool:
        return False

    def on_way(self, values) -> bool:
        return False


def test_one_turn_until_the_goal_a_swing_turned_that_turns_short_again_is_not_turned_again(monkeypatch):
    """Each step is turned once, while the system stays in the state of the first turn (re-planning
    there may pick another plan the same way); once it has left that state, no turn until the goal,
    also where it comes back to it."""
    import qreason.episode
    from qreason.records import ExecutionSettings
    from tests.test_pendulum import S1, S2, _Planner
    from tests.test_pendulum import _episode as scripted_episode

    monkeypatch.setattr(qreason.episode, "SwingWay", _AlwaysTurn)
    planner = _Planner([[S1, "0/pos", "0/zero"], [S1, "0..180/pos", "0/zero"], [S1, "0/pos", "0/zero"],
                        [S2, S1, "0..180/neg", "0/zero"], [S1, "0/zero"], [S1, "0/zero"]], repeat_last=True)
    script = [(-1.5, 0.5), (-1.5, 0.5), (-1.5, 0.0), (-1.5, 0.5), (-1.5, 0.5), (-1.5, 0.5), (-1.5, 0.5)]
    trace = scripted_episode(ExecutionSettings(swing_by_field=True), planner, script)
    outcomes = [p.outcome for p in trace.plans]
    assert outcomes[:3] == ["turned", "turned", "failed"]  # two steps turned in S1; the third plan's step
    # was turned already; then S1 -> S2 off that plan
    assert trace.plans[3].plan["states"][:2] == [S2, S1] and outcomes[3] != "turned"  # back in S1: no turn
    assert "turned" not in outcomes[3:] and trace.failures == [(S1, "0/pos")]
    assert planner.queries[1] == {(S1, "0/pos")}  # the turned step is barred for the next plan


class _TurnEachSwing(_AlwaysTurn):
    """Every swing should turn, and every step is a new swing (the search's pump: each swing turned)."""

    def swung_back(self, values) -> bool:
        return True


def test_a_swing_that_swung_back_may_be_turned_again(monkeypatch):
    """As above, but the way says the swing turned has swung back: once the system leaves the state of
    the first turn, the next plan's step may be turned too (the search turns each swing of a pump)."""
    import qreason.episode
    from qreason.records import ExecutionSettings
    from tests.test_pendulum import S1, S2, _Planner
    from tests.test_pendulum import _episode as scripted_episode

    monkeypatch.setattr(qreason.episode, "SwingWay", _TurnEachSwing)
    planner = _Planner([[S1, "0/pos", "0/zero"], [S1, "0..180/pos", "0/zero"], [S1, "0/pos", "0/zero"],
                        [S2, S1, "0..180/neg", "0/zero"], [S1, "0/zero"], [S1, "0/zero"]], repeat_last=True)
    script = [(-1.5, 0.5), (-1.5, 0.5), (-1.5, 0.0), (-1.5, 0.5), (-1.5, 0.5), (-1.5, 0.5), (-1.5, 0.5)]
    outcomes = [p.outcome for p in scripted_episode(ExecutionSettings(swing_by_field=True, pump="search"), planner,
                                                    script).plans]
    assert outcomes[:2] == ["turned", "turned"] and "turned" in outcomes[3:]  # turned again after leaving S1


@pytest.mark.parametrize("way, times", [(_AlwaysTurn, 1), (_TurnEachSwing, 2)])
def test_a_step_turned_in_a_swing_that_swung_back_may_be_turned_again(monkeypatch, way, times):
    """The same step, planned again after the system left the state of its turn: turned once more where
    the swing has swung back since (the steps turned are forgotten with the swing), not otherwise."""
    import qreason.episode
    from qreason.records import ExecutionSettings
    from tests.test_pendulum import S1, S2, _Planner
    from tests.test_pendulum import _episode as scripted_episode

    monkeypatch.setattr(qreason.episode, "SwingWay", way)
    planner = _Planner([[S1, "0/pos", "0/zero"], [S1, "0..180/pos", "0/zero"], [S1, "0/pos", "0/zero"],
                        [S2, S1, "0/pos", "0/zero"], [S1, "0/pos", "0/zero"], [S1, "0/zero"]], repeat_last=True)
    script = [(-1.5, 0.5), (-1.5, 0.5), (-1.5, 0.0), (-1.5, 0.5), (-1.5, 0.5), (-1.5, 0.5), (-1.5, 0.5)]
    plans = scripted_episode(ExecutionSettings(swing_by_field=True, pump="search"), planner, script).plans
    turned = [p.plan["states"][:2] for p in plans if p.outcome == "turned"]
    assert turned.count([S1, "0/pos"]) == times


def test_a_turn_at_the_first_step_plans_instead_of_following_the_remembered_plan_again(monkeypatch):
    import qreason.episode
    from qreason.episode import run_planned_episode
    from qreason.model import QualitativeModel
    from qreason.records import ExecutionSettings
    from tests.test_pendulum import S1, _Executor, _Planner, _Script

    monkeypatch.setattr(qreason.episode, "SwingWay", _AlwaysTurn)
    task = dataclasses.replace(get_task("pendulum"), episode_steps=2, make_plant=lambda: _Script([(-1.5, 0.5)] * 3))
    space = StateSpace.from_domain(task.domain, circular=["theta"])
    planner = _Planner([[S1, "0..180/pos", "0/zero"], [S1, "0/zero"]], repeat_last=True)
    trace = run_planned_episode(task, space, QualitativeModel(regions=[]), planner, _Executor(),
                                ExecutionSettings(swing_by_field=True), np.random.default_rng(0),
                                preferred=[S1, "0/pos", "0/zero"])
    assert trace.plans[0].candidates == 0 and trace.plans[0].outcome == "turned"  # the remembered plan, turned
    assert trace.plans[1].candidates == 1 and trace.plans[1].plan["states"] == [S1, "0..180/pos", "0/zero"]


def test_no_turn_where_no_plan_goes_on_without_the_step(monkeypatch):
    """The field says turn, but the plans know no way on without the step (a model whose transitions
    have not seen the way back yet): the step goes on, as the plan says, and no turn is recorded."""
    import qreason.episode
    from qreason.episode import run_planned_episode
    from qreason.model import QualitativeModel
    from qreason.records import ExecutionSettings
    from tests.test_pendulum import S1, _Executor, _Planner, _Script

    class _NoWayOn(_Planner):
        def plans(self, init, goal, depth, barred=()):
            return [] if (S1, "0/pos") in set(barred) else super().plans(init, goal, depth, barred)

    monkeypatch.setattr(qreason.episode, "SwingWay", _AlwaysTurn)
    task = dataclasses.replace(get_task("pendulum"), episode_steps=2, make_plant=lambda: _Script([(-1.5, 0.5)] * 3))
    space = StateSpace.from_domain(task.domain, circular=["theta"])
    trace = run_planned_episode(task, space, QualitativeModel(regions=[]), _NoWayOn([[S1, "0/pos", "0/zero"]] * 3),
                                _Executor(), ExecutionSettings(swing_by_field=True), np.random.default_rng(0))
    assert trace.plans and "turned" not in [p.outcome for p in trace.plans]
    assert trace.plans[0].plan["states"] == [S1, "0/pos", "0/zero"] and not trace.failures


# -- the pump's soonest arrival: a push strong enough for one back-swing (the cart-pole's regime) -------------
STRONG = 15.0  # the push's gain, times cos(theta) as a cart's push on a pole: one back-swing needed


def _strong_way() -> SwingWay:
    """15 sin(theta) + 15 cos(theta) u, |u| <= 1: a cart-pole's pole (the push strongest at the bottom and
    the top, none at horizontal): no direct climb from the bottom, one back-swing is enough."""
    width = 2 * math.pi / BINS
    centres = [-math.pi + (k + 0.5) * width for k in range(BINS)]
    field = AccelerationField(-math.pi, width, tuple(15 * math.sin(c) for c in centres),
                              tuple(STRONG * math.cos(c) for c in centres), (100,) * BINS, -1.0, 1.0, 2 * math.pi)
    executor = Executor([Chain("theta", "theta_dot", "theta_ddot", 2 * math.pi)], {"u": ControlTranslation(-1.0, 1.0)},
                        {"theta": field}, {"theta_dot": 100.0}, 20.0)
    space = StateSpace.from_domain(get_task("pendulum").domain, circular=["theta"])
    return SwingWay(space, executor, StepGoal(positions={"theta": (0.0, 0)}, velocities={"theta_dot": 0.0}))


def _soonest_by_simulation(start_deg: float, first: int) -> float:
    """Brute force on the true dynamics: push ``first`` for tau, then the other way until upright; the
    soonest arrival over tau (semi-implicit Euler, 2 ms; ``inf``: upright before turning, or never)."""
    dt, best = 0.002, math.inf
    for tau in np.arange(0.0, 2.0, 0.02):
        theta, omega, t, u = R(start_deg), 0.0, 0.0, first
        while t < min(best, 5.0):
            if t >= tau:
                u = -first
            omega += (15 * math.sin(theta) + u * STRONG * abs(math.cos(theta))) * dt
            before, theta = theta, (theta + omega * dt + math.pi) % (2 * math.pi) - math.pi
            t += dt
            if abs(theta) < 1.0 and before * theta <= 0.0:  # crossed upright
                best = t if u == -first else best
                break
    return best


@pytest.mark.parametrize("start_deg", [160.0, 170.0, -165.0])
def test_a_start_off_the_bottom_back_swings_up_its_own_side_when_that_arrives_sooner(start_deg):
    """At rest 15-20 deg off the bottom the swing through the bottom ends higher (the old rule's choice),
    but the back-swing up the side the start is on, turned early, is upright sooner: the true
    dynamics say so too, and the field's arrival times are within 1% of theirs."""
    way = _strong_way()
    at = _at(start_deg, 0.0)
    assert not any(math.isfinite(t) for _, t, _ in way.ways(at)["theta"])  # no direct climb either way
    own = -1 if start_deg > 0 else +1  # up the side it is on: away from the bottom
    chain, target, fine = way.chains["theta"]
    ends = {d: swing_end(fine, at["theta"], 0.0, d, 100.0) for d in (1, -1)}
    left = {d: min(chain.distance(e, target, 1), chain.distance(e, target, -1)) for d, e in ends.items()}
    assert left[-own] < left[own]  # through the bottom ends nearer the top ...
    assert way.pump_way(at, "theta") == own  # ... but the back-swing arrives sooner
    for d in (1, -1):
        assert way.pump_time(at, "theta", d) == pytest.approx(_soonest_by_simulation(start_deg, d), rel=0.01)
    assert _soonest_by_simulation(start_deg, own) < _soonest_by_simulation(start_deg, -own)
    assert way.pump_time(at, "theta", -own, within_s=0.5) == math.inf  # nothing sooner than 0.5 s


def test_the_pump_sets_a_start_at_rest_moving_its_way_where_no_plan_does():
    """The shortest plans from rest all swing through the bottom first; the pump's way is up the near
    side: the plans kept set the position moving that way, then go on as the planner plans from there."""
    from qreason.plans import Plan, PlanStep

    way = _strong_way()
    through = Plan((PlanStep("0..180/zero", "0..180/pos", "u:inc"), PlanStep("0..180/pos", "-180/pos", "u:inc"),
                    PlanStep("-180/pos", "-180..0/pos", "u:inc"), PlanStep("-180..0/pos", "0/zero", "u:dec")))
    climb = Plan((PlanStep("0..180/neg", "0/zero", "u:dec"),))
    asked: list[str] = []

    def plans_from(state: str) -> list[Plan]:
        asked.append(state)
        return [climb, through] if state == "0..180/neg" else []

    kept = way.pump([through], _at(160, 0.0), "0..180/zero", plans_from)
    assert asked == ["0..180/neg"]
    assert [p.states for p in kept] == [("0..180/zero", "0..180/neg", "0/zero")]  # the one that goes that way
    assert way.pump([through], _at(160, 0.0)) == [through]  # no planner to ask: the candidates
    assert way.pump([through], _at(160, 0.3), "0..180/pos", plans_from) == [through]  # moving: not from rest
    assert way.pump([through], _at(170, 0.0), "0..180/zero", lambda s: [through]) == [through]  # none that way
