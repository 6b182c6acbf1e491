"""Experiments on any plant: random episodes, their samples, mirrored schedules, and the CLI's --collect."""

from __future__ import annotations

import math

import numpy as np

from qreason.domain import ControlVariable, Domain, Variable
from qreason.domains import get_task
from qreason.experiment import Pump, chains_of, episode_samples, experiment, random_episode
from qreason.samples import wrap
from qreason.task import Task

DT_S = 0.05


class DoubleIntegrator:
    """``p_ddot = u`` exactly, observed as ``(p, p_dot)``; ``p`` wraps when ``period`` is given."""

    def __init__(self, period: float | None = None) -> None:
        self.period = period
        self.p = self.v = 0.0

    def reset(self, rng: np.random.Generator) -> np.ndarray:
        self.p = self.v = 0.0
        return np.array([0.0, 0.0])

    def step(self, controls: np.ndarray) -> tuple[np.ndarray, float]:
        u = float(controls[0])
        self.p += self.v * DT_S + 0.5 * u * DT_S**2
        self.v += u * DT_S
        p = float(wrap(self.p, self.period)) if self.period else self.p
        return np.array([p, self.v]), -abs(p)


def _task(period: float | None = None, steps: int = 120) -> Task:
    low, high = (-math.pi, math.pi) if period else (None, None)
    domain = Domain((Variable("p", "m", low, high, band=0.01), Variable("p_dot", "m/s", band=0.01)),
                    (("p", "p_dot"), ("p_dot", "p_ddot")), (ControlVariable("u", "N", -2.0, 2.0),),
                    initial={"p": 0.0, "p_dot": 0.0}, goal={"p": 1.0, "p_dot": 0.0}, dt_s=DT_S)
    return Task("double", domain, lambda: DoubleIntegrator(period), ("p_ddot",), ("p", "p_dot"),
                episode_steps=steps, experiment_hold_s=(DT_S, 10 * DT_S))


def test_experiment_on_a_generic_plant_recovers_the_acceleration():
    s = experiment(_task(2 * math.pi), np.random.default_rng(1), episodes=4, circular=["p"])
    assert set(s.names) == {"u", "p", "p_dot", "p_ddot", "segment", "step", "episode"}
    assert len(s) == 4 * 119
    # p_ddot = u exactly, even at switches, because the averaged control is paired with it
    np.testing.assert_allclose(s["p_ddot"], s["u"], atol=1e-7)
    assert set(np.unique(s["episode"])) == {0.0, 1.0, 2.0, 3.0}
    first = s.take(s["episode"] == 0)["segment"]
    later = s.take(s["episode"] == 1)["segment"]
    assert later.min() > first.max()  # segment ids are unique over the episodes


def test_more_episodes_extend_the_same_experiment():
    task = _task()
    short = experiment(task, np.random.default_rng(7), 3)
    longer = experiment(task, np.random.default_rng(7), 5)
    first = longer.take(longer["episode"] < 3)
    for name in short.names:
        np.testing.assert_array_equal(first[name], short[name])


def test_the_wrap_is_differenced_the_short_way_only_when_circular():
    task = _task(period=2 * math.pi, steps=300)
    trace, _ = random_episode(task, DoubleIntegrator(2 * math.pi), np.random.default_rng(3))
    wrapped = episode_samples(task, trace, 0, chains_of(task, {"p": 2 * math.pi}))
    linear = episode_samples(task, trace, 0, chains_of(task))
    assert np.abs(wrapped["p_dot"]).max() < 10  # the largest speed two seconds of 2 N can reach
    if np.abs(np.diff(trace.observations[:, 0])).max() > math.pi:  # the trace did wrap
        assert np.abs(linear["p_dot"]).max() > 50


def test_a_mirrored_schedule_starts_the_other_way_with_the_same_draws():
    task = _task()
    plain, _ = random_episode(task, DoubleIntegrator(), np.random.default_rng(5))
    previous = plain.controls[0]
    again, _ = random_episode(task, DoubleIntegrator(), np.random.default_rng(5), previous, alternate=True)
    np.testing.assert_allclose(again.controls, -plain.controls)
    kept, _ = random_episode(task, DoubleIntegrator(), np.random.default_rng(5), -previous, alternate=True)
    np.testing.assert_array_equal(kept.controls, plain.controls)


def test_the_cartpole_experiment_is_the_learners_experimentation():
    from qreason.learner import Learner, LearnerSettings

    task = get_task("cartpole")
    samples = experiment(task, np.random.default_rng(4), 2, circular=["theta"])
    learner = Learner(task, LearnerSettings(seed=4, alternate_experiments=False))
    learner.run_episode()
    learner.run_episode()
    for k, trace in enumerate(learner.traces):
        mine = samples.take(samples["episode"] == k)
        theirs = episode_samples(task, trace, k, chains_of(task, {"theta": 2 * math.pi}))
        np.testing.assert_array_equal(mine["theta_ddot"], theirs["theta_ddot"])


class TwoCarts:
    """Two double integrators driven by one control; the first one's speed saturates at ``CAP``."""

    CAP = 0.3

    def reset(self, rng: np.random.Generator) -> np.ndarray:
        self.s = np.zeros(4)  # p, p_dot, r, r_dot
        return self.s.copy()

    def step(self, controls: np.ndarray) -> tuple[np.ndarray, float]:
        u = float(controls[0])
        p, v, r, w = self.s
        v_new = float(np.clip(v + u * DT_S, -self.CAP, self.CAP))
        self.s = np.array([p + 0.5 * (v + v_new) * DT_S, v_new, r + w * DT_S + 0.5 * u * DT_S**2, w + u * DT_S])
        return self.s.copy(), 0.0


def test_two_chains_one_with_a_speed_limit_keep_their_columns_aligned():
    variables = tuple(Variable(n, "m" if len(n) == 1 else "m/s", band=0.01) for n in ("p", "p_dot", "r", "r_dot"))
    domain = Domain(variables, (("p", "p_dot"), ("p_dot", "p_ddot"), ("r", "r_dot"), ("r_dot", "r_ddot")),
                    (ControlVariable("u", "N", -2.0, 2.0),), initial={"p": 0.0}, goal={"p": 1.0}, dt_s=DT_S)
    task = Task("two", domain, TwoCarts, ("p_ddot", "r_ddot"), ("p", "r"), speed_limits={"p_dot": TwoCarts.CAP},
                episode_steps=200, experiment_hold_s=(DT_S, 20 * DT_S))
    trace, _ = random_episode(task, TwoCarts(), np.random.default_rng(2))
    s = episode_samples(task, trace, 0, chains_of(task))
    assert 0 < len(s) < 199  # some samples touched the cap, and they are gone from every column
    assert np.all(np.abs(s["p_dot"]) < 0.97 * TwoCarts.CAP)
    np.testing.assert_allclose(s["r_ddot"], s["u"], atol=1e-7)  # the free cart's samples stay true
    exact = np.abs(s["p_ddot"] - s["u"]) < 1e-7  # the capped cart's, but for a step that saturates part-way
    assert exact.mean() > 0.9


def test_derivative_names_are_free():
    from qreason.learner import Learner, LearnerSettings

    domain = Domain((Variable("x", "m", -1.0, 1.0, band=0.01), Variable("velocity", "m/s", band=0.01)),
                    (("x", "velocity"), ("velocity", "acceleration")), (ControlVariable("u", "N", -2.0, 2.0),),
                    initial={"x": 0.0, "velocity": 0.0}, goal={"x": 0.5, "velocity": 0.0}, dt_s=DT_S)
    task = Task("free", domain, DoubleIntegrator, ("acceleration",), ("x", "velocity"), episode_steps=120,
                experiment_hold_s=(DT_S, 10 * DT_S))
    trace, _ = random_episode(task, DoubleIntegrator(), np.random.default_rng(0))
    s = episode_samples(task, trace, 0, chains_of(task))
    assert {"x", "velocity", "acceleration", "u"} <= set(s.names)
    np.testing.assert_allclose(s["acceleration"], s["u"], atol=1e-7)
    learner = Learner(task, LearnerSettings(seed=0, discover_landmarks=False))
    for _ in range(3):
        learner.run_episode()
    assert learner.model is not None
    constraints = {(c.dependent, c.action, c.sign) for r in learner.model.regions for c in r.constraints}
    assert constraints == {("acceleration", "u", 1)}


def test_an_informed_experiment_swings_the_pole_high_on_both_sides():
    """Pumping with the measured sign swings the hanging pole high on both sides: past +-90 deg, where the
    force's effect changes sign (the boundary a random episode often leaves without samples); with half
    the held values pumped, in most episodes, and in more than random schedules of the same seeds."""
    task = get_task("cartpole")

    def both_sides(observations: np.ndarray) -> bool:
        theta = np.degrees(wrap(observations[:, 0], 2 * math.pi))
        return bool(np.any((theta > 0) & (theta < 90)) and np.any((theta < 0) & (theta > -90)))

    one_sided = informed_both = 0
    for seed in range(8):
        trace, segments = random_episode(task, task.make_plant(), np.random.default_rng(seed), informed=True)
        informed_both += both_sides(trace.observations)
        random, _ = random_episode(task, task.make_plant(), np.random.default_rng(seed))
        one_sided += not both_sides(random.observations)
        assert len(segments) == len(trace.controls) and segments[-1] > 0
        assert np.all(np.abs(trace.controls) <= 100.0)
        assert len(np.unique(np.round(np.abs(trace.controls[60:, 0]), 6))) > 5  # the magnitudes still vary
    assert one_sided >= 2  # random schedules of the same seeds leave a side unvisited now and then
    assert informed_both >= 6 and informed_both > 8 - one_sided


def test_an_informed_experiment_pumps_only_a_share_of_its_held_values():
    """After the warm-up the pumped force's sign is the motion's times the measured effect; the held
    values left as drawn give the other sign at the same kind of state (both signs of the force while
    the pole moves the same way), which Padé needs to tell the force's effect from the state's."""
    from qreason.experiment import PUMP_SHARE

    task = get_task("cartpole")
    shares = []
    for seed in range(6):
        trace, _ = random_episode(task, task.make_plant(), np.random.default_rng(seed), informed=True)
        force, speed = trace.controls[60:, 0], trace.observations[60:-1, 1]
        moving = np.sign(speed) != 0
        along = np.sign(force[moving]) == -np.sign(speed[moving])  # hanging: pushing against the motion pumps
        shares.append(along.mean())
        assert 0.0 < along.mean() < 1.0  # both signs while moving either way
    assert 0.6 < float(np.mean(shares)) < 0.95 and PUMP_SHARE < 1.0  # mostly pumping, not always


def _integrator(limits: tuple[float, float] = (-1.0, 1.0), neutral: float = 0.0, steps: int = 300) -> Task:
    """A double integrator ``x'' = u`` at 50 Hz, the task the pump's tests drive."""
    domain = Domain((Variable("x", "m", band=0.01), Variable("x_dot", "m/s", band=0.01)),
                    (("x", "x_dot"), ("x_dot", "x_ddot")),
                    (ControlVariable("u", "N", limits[0], limits[1], neutral=neutral),),
                    initial={"x": 0.0, "x_dot": 0.0}, goal={"x": 0.5, "x_dot": 0.0}, dt_s=0.02)
    return Task("integrator", domain, DoubleIntegrator, ("x_ddot",), ("x", "x_dot"), episode_steps=steps)


def _pumped(gain: float, limits: tuple[float, float] = (-1.0, 1.0), neutral: float = 0.0,
            steps: int = 200) -> tuple[list[float], list[float]]:
    """Speeds of a double integrator ``v' = gain (u - neutral)`` driven by :class:`Pump` (dt 0.02 s), and
    the controls."""
    task = _integrator(limits, neutral, steps)
    rng = np.random.default_rng(0)
    state = np.array([0.0, 0.0])
    pump = Pump(task, state)
    speeds, controls = [], []
    for t in range(steps):
        u = pump.control(t, state, float(rng.uniform(*limits)))
        state = state + 0.02 * np.array([state[1], gain * (u - neutral)])
        pump.step(u, state)
        speeds.append(abs(state[1]))
        controls.append(u)
    return speeds, controls


def test_the_pump_pushes_along_the_motion_whichever_sign_the_control_has():
    for gain in (2.0, -2.0):
        speeds, _ = _pumped(gain)
        assert speeds[-1] > 0.5 * 2.0 * 0.02 * (200 - 50)  # accelerating nearly all the time after the warm-up


def test_the_pump_keeps_the_limits_and_the_neutral_control():
    """A control in [0, 4] about 2 is pumped about 2 and never leaves its range."""
    speeds, controls = _pumped(2.0, limits=(0.0, 4.0), neutral=2.0)
    assert min(controls) >= 0.0 and max(controls) <= 4.0
    assert speeds[-1] > 0.5 * 2.0 * 0.02 * (200 - 50)


def test_a_velocity_the_plant_resets_does_not_turn_the_pump_round():
    """Once pumped, the control depends on the motion, and a velocity the plant resets (a car stopped
    at a wall) would read as the control's effect: only the warm-up's steps measure it."""
    task = _integrator()
    pump = Pump(task, np.zeros(2))
    v = 0.0
    for t in range(pump.after):  # the warm-up: the velocity rises with the control
        u = 1.0 if t % 2 else -1.0
        assert pump.control(t, np.array([0.0, v]), u) == u
        v += 0.01 * u
        pump.step(u, np.array([0.0, v]))
    t = pump.after
    assert pump.control(t, np.array([0.0, 1.0]), -0.5) == 0.5  # moving +: pushed +
    pump.step(0.5, np.array([0.0, -5.0]))  # the wall throws it back: dv = -6 under a positive push
    assert pump.control(t + 1, np.array([0.0, -5.0]), 0.5) == -0.5  # moving -: pushed -, the sign unchanged


def test_a_reading_that_is_not_finite_leaves_the_pump_measuring():
    task = _integrator()
    pump = Pump(task, np.zeros(2))
    v = 0.0
    for t in range(pump.after):
        u = 1.0 if t % 2 else -1.0
        v += 0.01 * u
        pump.step(u, np.array([0.0, math.nan if t == 5 else v]))
    assert pump.control(pump.after, np.array([0.0, 1.0]), -0.5) == 0.5
