"""Episodes the plant ends early (gymnasium's ``terminated``): they stop there, nothing after the end is
observed or learned from, the reward is measured over the task's length, and the run folder says so."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from qreason.domain import ControlVariable, Domain, Variable
from qreason.domains import get_task
from qreason.errors import InputError
from qreason.experiment import chains_of, episode_samples, experiment, random_episode
from qreason.task import Task

DT_S = 0.05
TRACK_M = 1.0
WORST = -5.0


class CartOnTrack:
    """``p_ddot = u``; leaving ``|p| <= TRACK_M`` ends the episode (terminated), after which it is not stepped."""

    def __init__(self) -> None:
        self.p = self.v = 0.0
        self.terminated = False
        self.steps_after_end = 0

    def reset(self, rng: np.random.Generator) -> np.ndarray:
        self.p, self.v, self.terminated = 0.0, 0.0, False
        return np.array([self.p, self.v])

    def step(self, controls: np.ndarray) -> tuple[np.ndarray, float]:
        if self.terminated:
            self.steps_after_end += 1
        u = float(controls[0])
        self.p += self.v * DT_S + 0.5 * u * DT_S**2
        self.v += u * DT_S
        self.terminated = abs(self.p) > TRACK_M
        return np.array([self.p, self.v]), -abs(self.p)


def _task(**changes) -> Task:
    domain = Domain((Variable("p", "m", -2.0, 2.0, band=0.01), Variable("p_dot", "m/s", band=0.01)),
                    (("p", "p_dot"), ("p_dot", "p_ddot")), (ControlVariable("u", "N", -4.0, 4.0),),
                    initial={"p": 0.0, "p_dot": 0.0}, goal={"p": 0.5, "p_dot": 0.0}, dt_s=DT_S)
    task = Task("track", domain, CartOnTrack, ("p_ddot",), ("p", "p_dot"), episode_steps=400,
                experiment_hold_s=(10 * DT_S, 40 * DT_S), success_steps=20, success_tolerance={"p": 0.1},
                terminated_step_reward=WORST)
    return dataclasses.replace(task, **changes)


def _ending_seed(task: Task) -> tuple[int, int]:
    """A seed whose random experiment leaves the track, and after how many steps."""
    for seed in range(50):
        trace, _ = random_episode(task, CartOnTrack(), np.random.default_rng(seed))
        if trace.terminated:
            return seed, len(trace.rewards)
    raise AssertionError("no random episode left the track")


def test_a_random_episode_stops_where_the_plant_ends_it():
    task = _task()
    seed, steps = _ending_seed(task)
    plant = CartOnTrack()
    trace, segments = random_episode(task, plant, np.random.default_rng(seed))
    assert trace.terminated and steps < task.episode_steps
    assert trace.controls.shape == (steps, 1) and trace.observations.shape == (steps + 1, 2)
    assert len(segments) == steps and plant.steps_after_end == 0
    assert abs(trace.observations[-1, 0]) > TRACK_M >= np.abs(trace.observations[:-1, 0]).max()


def test_no_sample_comes_from_after_the_end():
    task = _task()
    seed, steps = _ending_seed(task)
    trace, _ = random_episode(task, CartOnTrack(), np.random.default_rng(seed))
    s = episode_samples(task, trace, 0, chains_of(task))
    assert len(s) == steps - 1 and s["step"].max() == steps - 1
    np.testing.assert_allclose(s["p_ddot"], s["u"], atol=1e-7)  # no frozen steps faking a stop
    short = dataclasses.replace(trace, controls=trace.controls[:1], rewards=trace.rewards[:1],
                                observations=trace.observations[:2])
    assert len(episode_samples(task, short, 0, chains_of(task))) == 0  # ended after one step: no sample
    many = experiment(task, np.random.default_rng(seed), 3)
    assert len(many) < 3 * (task.episode_steps - 1)


def test_the_reward_counts_the_steps_left_and_an_end_is_a_failure_or_a_success():
    task = _task()
    rewards = np.full(100, -1.0)
    assert task.episode_reward(rewards, ended=True) == pytest.approx((100 * -1.0 + 300 * WORST) / 400)
    assert task.episode_reward(rewards, ended=False) == -1.0
    assert dataclasses.replace(task, terminated_step_reward=None).episode_reward(rewards, ended=True) == -1.0
    at_goal = np.tile([0.5, 0.0], (401, 1))
    assert task.success(at_goal) and not task.success(at_goal, ended=True)
    assert dataclasses.replace(task, termination="success").success(np.zeros((10, 2)), ended=True)
    with pytest.raises(InputError, match="termination"):
        dataclasses.replace(task, termination="maybe")


def test_a_learner_records_the_end_and_keeps_learning(tmp_path):
    from qreason.learner import Learner, LearnerSettings
    from qreason.runfolder import write_run

    task = _task()
    seed, steps = _ending_seed(task)
    learner = Learner(task, LearnerSettings(seed=seed, experimentation=3, discover_landmarks=False))
    summaries = [learner.run_episode() for _ in range(5)]
    first = summaries[0]
    assert first.terminated and first.steps == steps and not first.balanced
    assert first.reward == pytest.approx(task.episode_reward(learner.traces[0].rewards, ended=True))
    assert learner.model is not None
    assert all(len(t.rewards) == s.steps for t, s in zip(learner.traces, summaries, strict=True))
    planned = [s for s in summaries if s.kind == "planned"]
    assert planned and all(p["outcome"] in ("goal", "failed", "stuck", "episode_end", "terminated")
                           for s in planned for p in s.plans)
    summary = write_run(learner, tmp_path, 1.0, {"domain": "track"}, figures=False)
    assert summary["terminated"] == [s.terminated for s in summaries]
    data = np.load(tmp_path / "trajectories.npz")
    assert data["controls"].shape == (5, task.episode_steps, 1)
    assert data["steps"][0] == steps and bool(data["terminated"][0])
    assert np.isnan(data["controls"][0, steps:]).all() and not np.isnan(data["controls"][0, :steps]).any()
    assert json.loads((tmp_path / "summary.json").read_text())["terminated"][0] is True


def test_a_planned_episode_stops_where_the_plant_ends_it():
    from qreason.episode import run_planned_episode
    from qreason.model import QualitativeModel
    from qreason.plans import Plan, PlanStep
    from qreason.records import ExecutionSettings
    from qreason.statespace import StateSpace

    task = _task()
    space = StateSpace.from_domain(task.domain)

    class OnePlan:
        def plans(self, init, goal, depth, *, barred=()):
            a, b = init, "0..0.5/pos"
            steps = (PlanStep(a, b, "u:inc"), PlanStep(b, "0.5/pos", "u:inc"), PlanStep("0.5/pos", goal, "u:dec"))
            return [Plan(steps)]

    class FullPush:
        def decide(self, values, goal, signs, controls, time_left_s=None):
            from types import SimpleNamespace

            return SimpleNamespace(controls={"u": 4.0})  # never brakes: off the track after about 0.7 s

    plant = CartOnTrack()
    trace = run_planned_episode(task, space, QualitativeModel(regions=[]), OnePlan(), FullPush(),  # type: ignore[arg-type]
                                ExecutionSettings(), np.random.default_rng(0), plant=plant)
    assert trace.terminated and len(trace.rewards) < task.episode_steps and plant.steps_after_end == 0
    assert abs(trace.observations[-1, 0]) > TRACK_M
    assert trace.plans[-1].outcome == "terminated"
    assert math.isclose(trace.controls[-1, 0], 4.0)


def test_a_description_says_what_an_end_is(tmp_path):
    from qreason.domains import shipped_path

    text = shipped_path("cartpole").read_text(encoding="utf-8")
    good = tmp_path / "ends.toml"
    good.write_text(text.replace('tolerance = { theta = "radians(10)" }',
                                 'tolerance = { theta = "radians(10)" }\nterminated = "success"\n'
                                 'terminated_step_reward = "-(pi**2 + 0.1 * (2 * pi)**2)"'), encoding="utf-8")
    task = get_task(str(good))
    assert task.termination == "success" and task.terminated_step_reward == pytest.approx(-13.8175, abs=1e-4)
    assert get_task("cartpole").termination == "failure" and get_task("cartpole").terminated_step_reward is None
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace('tolerance = { theta = "radians(10)" }',
                                'tolerance = { theta = "radians(10)" }\nterminated = "maybe"'), encoding="utf-8")
    with pytest.raises(InputError, match="success.terminated: expected one of failure, success"):
        get_task(str(bad))


def test_an_episode_held_from_its_start_to_its_end_abstracts_none_of_its_steps():
    """Begun inside the goal's hold band, held (here by an executor that only pushes) until the plant
    ends it: every step run counts as held from the start, so the learner abstracts none of them."""
    from qreason.episode import run_planned_episode
    from qreason.model import QualitativeModel
    from qreason.records import ExecutionSettings
    from qreason.statespace import StateSpace

    task = _task(hold_exit={"p": 0.6})  # the start, p = 0, lies 0.5 from the goal: inside

    class NoPlan:
        def plans(self, init, goal, depth, *, barred=()):
            raise AssertionError("an episode begun in the hold band plans nothing")

    class FullPush:
        def decide(self, values, goal, signs, controls, time_left_s=None):
            from types import SimpleNamespace

            return SimpleNamespace(controls={"u": 4.0})

    trace = run_planned_episode(task, StateSpace.from_domain(task.domain), QualitativeModel(regions=[]),
                                NoPlan(), FullPush(), ExecutionSettings(), np.random.default_rng(0),  # type: ignore[arg-type]
                                plant=CartOnTrack())
    assert trace.terminated and trace.plans == [] and len(trace.rewards) < task.episode_steps
    assert trace.held_from_start == len(trace.rewards)
