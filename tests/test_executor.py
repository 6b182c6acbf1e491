"""Tests of the reactive executor on small systems it knows nothing about."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qreason.acceleration import AccelerationField
from qreason.executor import Chain, ControlTranslation, Executor, StepGoal

DT = 0.02


def _field(accel, period=None, lo=-10.0, hi=10.0, u=1.0):
    rng = np.random.default_rng(0)
    x = rng.uniform(-math.pi, math.pi, 2000) if period else rng.uniform(lo, hi, 2000)
    ctrl = rng.uniform(-u, u, 2000)
    return AccelerationField.fit(x, accel(x, ctrl), ctrl, (-u, u), period=period, bins=36)


def _run(executor, accel, goal, x, v, steps, signs, period=None):
    u = 0.0
    xs = []
    for _ in range(steps):
        d = executor.decide({"x": x, "v": v}, goal, signs, {"u": u})
        u = d.controls["u"]
        # semi-implicit Euler of the true system, 4 sub-steps
        for _ in range(4):
            v += accel(x, u) * DT / 4
            x += v * DT / 4
        if period:
            x = (x + period / 2) % period - period / 2
        xs.append(x)
    return x, v, np.array(xs)


def test_double_integrator_reaches_and_stops_at_target():
    def accel(x, u):
        return 2.0 * u

    ex = Executor([Chain("x", "v", "a")], {"u": ControlTranslation(-1.0, 1.0)}, {"x": _field(accel)}, {"v": 3.0})
    goal = StepGoal(positions={"x": (5.0, +1)}, velocities={"v": 0.0})
    x, v, _ = _run(ex, accel, goal, 0.0, 0.0, 300, {("a", "u"): 1})
    assert x == pytest.approx(5.0, abs=0.1)
    assert abs(v) < 0.3


def test_negative_constraint_sign_reverses_the_action():
    def accel(x, u):
        return -2.0 * u

    ex = Executor([Chain("x", "v", "a")], {"u": ControlTranslation(-1.0, 1.0)}, {"x": _field(accel)}, {"v": 3.0})
    goal = StepGoal(positions={"x": (-4.0, -1)}, velocities={"v": 0.0})
    x, _, _ = _run(ex, accel, goal, 0.0, 0.0, 300, {("a", "u"): -1})
    assert x == pytest.approx(-4.0, abs=0.1)


def test_holds_an_unstable_equilibrium():
    """Upright pendulum theta'' = 15 sin(theta) + 30 u: the hold goal (0, 0) keeps it up."""

    def accel(x, u):
        return 15.0 * np.sin(x) + 30.0 * u

    period = 2 * math.pi
    ex = Executor(
        [Chain("x", "v", "a", period)],
        {"u": ControlTranslation(-1.0, 1.0)},
        {"x": _field(accel, period)},
        {"v": 6.0},
    )
    hold = {"positions": {"x": (0.0, 0)}, "velocities": {"v": 0.0}}
    _, _, xs = _run(ex, accel, StepGoal(**hold), 0.2, 0.0, 500, {("a", "u"): 1}, period)
    assert np.max(np.abs(xs[100:])) < math.radians(3)


def test_bang_bang_and_rate_translation():
    bang = ControlTranslation(-100.0, 100.0)
    assert bang.next_value(0.0, +1) == 100.0 and bang.next_value(50.0, -1) == -100.0
    assert bang.next_value(30.0, 0) == 30.0
    slow = ControlTranslation(-100.0, 100.0, rate_per_step=25.0)
    assert slow.next_value(90.0, +1) == 100.0  # saturated
    assert slow.next_value(-80.0, +1) == 25.0  # reversal jumps through zero
    no_jump = ControlTranslation(-100.0, 100.0, rate_per_step=25.0, jump_through_zero=False)
    assert no_jump.next_value(-80.0, +1) == -55.0


def test_decision_records_terms_and_scores():
    def accel(x, u):
        return 2.0 * u

    ex = Executor([Chain("x", "v", "a")], {"u": ControlTranslation(-1.0, 1.0)}, {"x": _field(accel)}, {"v": 3.0})
    d = ex.decide({"x": 0.0, "v": 0.0}, StepGoal(positions={"x": (5.0, +1)}), {("a", "u"): 1}, {"u": 0.0})
    assert str(d.action) == "u:inc" and d.controls == {"u": 1.0}
    assert d.terms[0].variable == "x" and d.terms[0].e < 0  # below the target: negative e
    assert d.scores[max(d.scores, key=d.scores.get)] > 0
    assert len(d.scores) == 3


def test_smooth_hold_balances_an_unstable_equilibrium_without_chattering():
    """An inverted pendulum near its top (a = 9 sin x + 5 u): held by the field's control for the
    critically damped acceleration, it settles without a sign change of u once near, with little u."""

    def accel(x, u):
        return 9.0 * np.sin(x) + 5.0 * u

    field_ = _field(accel, period=2 * math.pi, u=1.0)
    ex = Executor([Chain("x", "v", "a", 2 * math.pi)], {"u": ControlTranslation(-1.0, 1.0)}, {"x": field_},
                  {"v": 3.0})
    goal = StepGoal(positions={"x": (0.0, 0)}, velocities={"v": 0.0})
    band = math.radians(2)
    t_hold = ex.hold_time_s(goal, {"x": band}, DT)
    reach = min(field_.reachable(0.0, 1), field_.reachable(0.0, -1))
    assert t_hold == pytest.approx(max(math.sqrt(2 * band / reach), 2 * DT))
    x, v, us = 0.15, -0.4, []
    for _ in range(300):
        held = ex.hold({"x": x, "v": v}, goal, t_hold)
        u = held["u"] if held is not None else ex.decide({"x": x, "v": v}, goal, {("a", "u"): 1},
                                                         {"u": 0.0}).controls["u"]
        assert -1.0 <= u <= 1.0
        us.append(u)
        for _ in range(4):
            v += accel(x, u) * DT / 4
            x += v * DT / 4
    assert abs(x) < 1e-3 and abs(v) < 1e-3
    us = np.array(us)
    flips = np.sum(np.sign(us[1:]) * np.sign(us[:-1]) < 0)
    assert flips <= 0.1 * len(us) and np.median(np.abs(us)) < 0.2
    # the control is the field's for the asked acceleration: at the goal at rest, the drift's cancel
    assert ex.hold({"x": 0.0, "v": 0.0}, goal, t_hold)["u"] == pytest.approx(0.0, abs=0.02)
    assert ex.hold({"x": 0.5, "v": 2.0}, goal, t_hold) is None  # beyond the limits: full scale decides
    # no smooth hold where the field cannot hold the goal or there is more than one position target
    weak = Executor([Chain("x", "v", "a", 2 * math.pi)], {"u": ControlTranslation(-1.0, 1.0)},
                    {"x": _field(lambda x, u: 9.0 + 0.1 * u, period=2 * math.pi)}, {"v": 3.0})
    assert weak.hold_time_s(goal, {"x": band}, DT) is None
    assert ex.hold_time_s(StepGoal(positions={}, velocities={"v": 0.0}), {"x": band}, DT) is None


def test_the_default_run_holds_the_top_smoothly_and_no_worse_than_bang_bang():
    from dataclasses import replace

    from qreason.domains import get_task
    from qreason.learner import Learner, LearnerSettings

    def run(hold: str):
        settings = LearnerSettings(seed=5)
        settings = replace(settings, execution=replace(settings.execution, hold=hold))
        learner = Learner(get_task("cartpole"), settings)
        for _ in range(14):
            learner.run_episode()
        trace = learner.traces[-1]
        theta = np.angle(np.exp(1j * trace.measured[:-1, 0]))
        inside = np.abs(theta) <= math.radians(15)
        force = trace.controls[inside, 0]
        flips = np.sum(np.sign(force[1:]) * np.sign(force[:-1]) < 0)
        return learner.summaries[-1], flips / len(force), float(np.median(np.abs(force)))

    smooth, smooth_flips, smooth_force = run("smooth")
    bang, bang_flips, bang_force = run("bang-bang")
    assert smooth.balanced and bang.balanced
    assert smooth_flips <= 0.10 and smooth_force <= 20.0
    assert bang_flips > 0.3 and bang_force == 100.0  # what it replaces
    assert smooth.reward >= bang.reward


def test_the_smooth_holds_samples_are_left_out_of_induction_and_the_field():
    from qreason.domains import get_task
    from qreason.learner import Learner, LearnerSettings

    learner = Learner(get_task("cartpole"), LearnerSettings(seed=3))
    for _ in range(6):
        learner.run_episode()
    held = learner.traces[-1].held
    assert held is not None and held.sum() > 100  # most of a balanced episode is the hold
    assert all(t.held is None for t in learner.traces[:3])  # experiments never hold
    last = learner.samples["episode"] == 5
    steps = learner.samples["step"][last].astype(int)
    assert len(steps) and not held[steps].any() and not held[steps - 1].any()
    assert len(steps) < len(held) - held.sum()  # the differencing and the step after each hold lose a few more
    control = learner.task.domain.controls[0]
    samples = learner.samples
    expected = AccelerationField.fit(samples["theta"], samples["theta_ddot"], samples["F"],
                                     (control.low, control.high), period=learner.fields["theta"].period)
    got = learner.fields["theta"]  # added episode by episode: the same lines up to rounding
    assert got.counts == expected.counts
    np.testing.assert_allclose(got.b0, expected.b0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(got.b1, expected.b1, rtol=0, atol=1e-9)


def test_a_control_that_costs_effort_is_scaled_to_the_least_share_that_keeps_the_step_on_time():
    def accel(x, u):
        return 2.0 * u

    field_ = {"x": _field(accel)}
    goal = StepGoal(positions={"x": (5.0, +1)})
    full = Executor([Chain("x", "v", "a")], {"u": ControlTranslation(-1.0, 1.0)}, field_, {"v": 3.0})
    least = Executor([Chain("x", "v", "a")], {"u": ControlTranslation(-1.0, 1.0, least=True)}, field_, {"v": 3.0})
    state = {"x": 0.0, "v": 0.0}
    assert full.decide(state, goal, {("a", "u"): 1}, {"u": 0.0}).controls["u"] == 1.0
    share = least.least_share(state, goal)
    assert 0.0 < share < 1.0
    assert least.decide(state, goal, {("a", "u"): 1}, {"u": 0.0}).controls["u"] == pytest.approx(share)
    # on time: no more than EFFORT_SLOWDOWN times the full-scale estimate, and a tenth less would be late
    from qreason.executor import EFFORT_SLOWDOWN

    t_full = least.step_time(state, goal)
    assert least.step_time(state, goal, share) <= EFFORT_SLOWDOWN * t_full
    assert share == 0.1 or least.step_time(state, goal, round(share - 0.1, 1)) > EFFORT_SLOWDOWN * t_full


def test_the_least_share_keeps_the_step_within_the_time_it_has_left_before_it_counts_as_stuck():
    def accel(x, u):
        return 2.0 * u

    least = Executor([Chain("x", "v", "a")], {"u": ControlTranslation(-1.0, 1.0, least=True)},
                     {"x": _field(accel)}, {"v": 3.0})
    goal, state = StepGoal(positions={"x": (5.0, +1)}), {"x": 0.0, "v": 0.0}
    relaxed = least.least_share(state, goal)
    t_full = least.step_time(state, goal)
    assert relaxed < 1.0 and least.least_share(state, goal, math.inf) == relaxed
    left = 0.5 * (t_full + least.step_time(state, goal, relaxed))  # less than the relaxed share needs
    pressed = least.least_share(state, goal, left)
    assert relaxed < pressed and least.step_time(state, goal, pressed) <= left
    assert least.least_share(state, goal, 0.9 * t_full) == 1.0  # late even at full scale: all of it
    decided = least.decide(state, goal, {("a", "u"): 1}, {"u": 0.0}, time_left_s=0.9 * t_full)
    assert decided.controls["u"] == 1.0


def test_a_step_out_of_reach_gets_the_full_control_even_when_it_costs():
    def accel(x, u):  # gravity beats full force beyond x = 1: a hill the control cannot climb from rest
        return 1.0 * u - 2.0 * np.clip(x, 0.0, None)

    ex = Executor([Chain("x", "v", "a")], {"u": ControlTranslation(-1.0, 1.0, least=True)},
                  {"x": _field(accel, lo=-1.0, hi=4.0)}, {"v": 3.0})
    goal = StepGoal(positions={"x": (3.0, +1)})
    assert math.isinf(ex.step_time({"x": 0.0, "v": 0.0}, goal))
    assert ex.least_share({"x": 0.0, "v": 0.0}, goal) == 1.0
    assert ex.decide({"x": 0.0, "v": 0.0}, goal, {("a", "u"): 1}, {"u": 0.0}).controls["u"] == 1.0


def test_the_least_share_keeps_a_rate_limit_and_needs_a_neutral_zero():
    from qreason.domain import ControlVariable
    from qreason.errors import InputError

    def accel(x, u):
        return 2.0 * u

    ex = Executor([Chain("x", "v", "a")], {"u": ControlTranslation(-1.0, 1.0, rate_per_step=0.1, least=True)},
                  {"x": _field(accel)}, {"v": 3.0})
    goal, state = StepGoal(positions={"x": (5.0, +1)}), {"x": 0.0, "v": 0.0}
    share = ex.least_share(state, goal)
    u = 0.0
    for _ in range(30):  # ramps at the rate, up to the share of the limit, not to share x the ramp
        u = ex.decide(state, goal, {("a", "u"): 1}, {"u": u}).controls["u"]
    assert u == pytest.approx(share)
    with pytest.raises(InputError, match="effort is scaled about a neutral 0"):
        ControlVariable("u", "", 1.0, 3.0, neutral=2.0, effort="quadratic")


def test_the_least_share_moves_a_rate_limited_control_down_at_its_rate_too():
    tr = ControlTranslation(-1.0, 1.0, rate_per_step=0.1, least=True)
    assert tr.toward(1.0, +1, 0.1) == pytest.approx(0.9)  # towards 0.1, one rate step at a time
    assert tr.toward(0.15, +1, 0.1) == pytest.approx(0.1)
    assert tr.toward(-0.5, +1, 0.3) == pytest.approx(0.1)  # a reversal starts from 0
    assert ControlTranslation(-1.0, 1.0, least=True).toward(-1.0, +1, 0.2) == pytest.approx(0.2)
    assert tr.toward(0.7, 0, 0.1) == pytest.approx(0.7)  # std keeps it
    with pytest.raises(ValueError, match="scaled about 0"):
        ControlTranslation(1.0, 3.0, least=True)


def test_effort_is_refused_on_a_domain_with_several_controls():
    from qreason.domain import ControlVariable, Domain, Variable
    from qreason.errors import InputError

    controls = (ControlVariable("u", "", -1.0, 1.0, effort="quadratic"), ControlVariable("w", "", -1.0, 1.0))
    with pytest.raises(InputError, match="effort is supported for a domain with one control"):
        Domain((Variable("x"), Variable("v")), (("x", "v"), ("v", "a")), controls)
