"""gymnasium's Pendulum-v1 from its shipped description, end to end, and with other observation
conventions (clockwise, degrees) that differ in the description only."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qreason.domainfile import domain_settings, load_task
from qreason.domains import get_task, shipped_domains
from qreason.learner import Learner, LearnerSettings

PENDULUM = shipped_domains()["pendulum"].read_text(encoding="utf-8")


def _train(task, seed: int, episodes: int) -> Learner:
    learner = Learner(task, domain_settings(task, LearnerSettings(seed=seed)))
    for _ in range(episodes):
        learner.run_episode()
    return learner


def _variant(tmp_path, name: str, replacements: list[tuple[str, str]]):
    text = PENDULUM.replace('name = "pendulum"', f'name = "{name}"')
    for old, new in replacements:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    path = tmp_path / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    return load_task(path)


@pytest.fixture(scope="module")
def standard() -> Learner:
    return _train(get_task("pendulum"), 0, 5)


def _signs(learner: Learner) -> set[int]:
    return {c.sign for r in learner.model.regions for c in r.constraints}


def test_pendulum_trains_end_to_end(standard):
    kinds = [s.kind for s in standard.summaries]
    assert kinds == ["experiment"] * 3 + ["planned"] * 2
    assert len(standard.model.regions) == 1 and _signs(standard) == {1}  # theta_ddot = Q+(u) everywhere
    assert standard.circular == {"theta"}  # discovered from a trace that wraps
    assert any(s.balanced for s in standard.summaries[3:])  # by the second planned episode
    assert not any(s.balanced for s in standard.summaries[:3])  # random torques never hold it up
    returns = [float(np.sum(t.rewards)) for t in standard.traces]
    assert max(returns[:3]) < -400 and max(returns[3:]) > -300
    starts = {tuple(t.observations[0]) for t in standard.traces}
    assert len(starts) == 5  # gymnasium's random starts, seeded


def test_the_start_is_abstracted_from_the_first_observation(standard):
    space = standard.space
    assert [v.label for v in space.space("theta").values()] == ["-180", "-180..0", "0", "0..180"]
    first = standard.summaries[3].plans[0]["plan"]["states"][0]
    assert first == space.locate(standard.traces[3].observations[0]).name


@pytest.mark.parametrize(
    ("name", "replacements", "sign"),
    [
        ("clockwise", [('observe = "atan2(obs[1], obs[0])"', 'observe = "atan2(-obs[1], obs[0])"'),
                       ('observe = "obs[2]"', 'observe = "-obs[2]"')], -1),
        ("degrees", [('observe = "atan2(obs[1], obs[0])"', 'observe = "degrees(atan2(obs[1], obs[0]))"'),
                     ('unit = "rad"\n', 'unit = "deg"\n'), ('low = "-pi"', "low = -180"), ('high = "pi"', "high = 180"),
                     ('band = "radians(4)"', "band = 4"), ('unit = "rad/s"', 'unit = "deg/s"'),
                     ('observe = "obs[2]"', 'observe = "degrees(obs[2])"'), ("band = 0.15", 'band = "degrees(0.15)"'),
                     ("speed_limit = 8.0", 'speed_limit = "degrees(8)"'),
                     ('hold_exit = { theta = "radians(15)", theta_dot = 2.0 }',
                      'hold_exit = { theta = 15, theta_dot = "degrees(2)" }'),
                     ('tolerance = { theta = "radians(10)" }', "tolerance = { theta = 10 }")], 1),
    ],
)
def test_another_observation_convention_works_by_changing_the_description_only(tmp_path, standard, name,
                                                                                  replacements, sign):
    learner = _train(_variant(tmp_path, name, replacements), 0, 5)
    assert _signs(learner) == {sign}  # clockwise: a positive torque decreases theta_ddot
    assert learner.circular == {"theta"}
    assert any(s.balanced for s in learner.summaries[3:])
    # the same physical runs: the learner is symmetric in the convention. Every qualitative choice is
    # the same; the smooth hold's control is continuous in the fitted field, whose least squares round
    # differently in another unit or sign, so returns agree to 1e-4 (bang-bang: to the last digits)
    mine = [float(np.sum(t.rewards)) for t in learner.traces]
    theirs = [float(np.sum(t.rewards)) for t in standard.traces]
    assert mine == pytest.approx(theirs, rel=1e-4)
    assert [s.kind for s in learner.summaries] == [s.kind for s in standard.summaries]
    assert [len(s.plans) for s in learner.summaries] == [len(s.plans) for s in standard.summaries]
    if name == "degrees":
        assert math.isclose(learner.space.space("theta").high, 180.0)


def test_the_descriptions_execution_settings_are_used():
    task = get_task("pendulum")
    settings = domain_settings(task, LearnerSettings())
    assert settings.execution.stuck_s == 1.0 and settings.execution.bars_last == "next_step"
    assert settings.execution.bar_creeping and not settings.discover_landmarks and settings.execution.swing_by_field


# -- the two execution settings Pendulum-v1 needed (defaults: the cart-pole's behaviour) ---------------------
class _Script:
    """A plant that reports scripted observations (theta, theta_dot), then stays at the last one."""

    def __init__(self, observations):
        self.observations, self.t = [np.array(o) for o in observations], 0

    def reset(self, rng):
        self.t = 0
        return self.observations[0]

    def step(self, controls):
        self.t = min(self.t + 1, len(self.observations) - 1)
        return self.observations[self.t], 0.0


class _Planner:
    """Answers scripted plans in turn and records the bars of every query."""

    def __init__(self, plans, refuse_creeping=False, repeat_last=False):
        from qreason.plans import Plan, PlanStep

        self.plans_left = [Plan(tuple(PlanStep(a, b, "u:std") for a, b in zip(p, p[1:], strict=False)))
                           for p in plans]
        self.queries: list[set] = []
        self.refuse_creeping = refuse_creeping
        self.repeat_last = repeat_last  # a query the same as the one before gets the same answer (a cache)
        self.last: tuple | None = None

    def plans(self, init, goal, depth, barred=()):
        if self.repeat_last and self.last is not None and self.last[0] == (init, set(barred)):
            return self.last[1]
        self.queries.append(set(barred))
        if self.refuse_creeping and ("-180..0/zero", "0/zero") in set(barred):
            return []
        answer = [self.plans_left.pop(0)] if self.plans_left else []
        self.last = ((init, set(barred)), answer)
        return answer


class _Executor:
    def decide(self, values, goal, signs, controls, time_left_s=None):
        from types import SimpleNamespace

        return SimpleNamespace(controls={"u": 0.0})


def _episode(settings, planner, observations):
    import dataclasses

    from qreason.episode import run_planned_episode
    from qreason.model import QualitativeModel
    from qreason.statespace import StateSpace

    task = dataclasses.replace(get_task("pendulum"), episode_steps=6, make_plant=lambda: _Script(observations))
    space = StateSpace.from_domain(task.domain, circular=["theta"])
    return run_planned_episode(task, space, QualitativeModel(regions=[]), planner, _Executor(), settings,
                               np.random.default_rng(0))


S1, S2 = "-180..0/pos", "-180..0/zero"
SCRIPT = [(-1.5, 0.5), (-1.5, 0.0), (-1.5, 0.5), (-1.5, 0.0), (-1.5, 0.0), (-1.5, 0.0), (-1.5, 0.0)]


@pytest.mark.parametrize("bars_last", ["episode", "next_step"])
def test_bars_last_the_episode_or_until_the_next_successful_step(bars_last):
    from qreason.records import ExecutionSettings

    a, b = (S1, "0/pos"), (S1, "0..180/pos")
    planner = _Planner([[S1, "0/pos", "0/zero"], [S2, S1, "0..180/pos", "0..180/zero", "0/zero"],
                        [S2, "0/zero"]])
    trace = _episode(ExecutionSettings(bars_last=bars_last), planner, SCRIPT)
    assert trace.failures == [a, b]
    assert planner.queries[1] == {a}
    assert planner.queries[2] == ({a, b} if bars_last == "episode" else {b})  # lifted after S2 -> S1


def test_creeping_transitions_are_barred_softly():
    from qreason.records import ExecutionSettings
    from qreason.statespace import StateSpace
    from qreason.targets import creeping_transitions

    space = StateSpace.from_domain(get_task("pendulum").domain, circular=["theta"])
    creeping = creeping_transitions(space)
    assert (S2, "0/zero") in creeping and (S2, "-180/zero") in creeping and ("0..180/zero", "0/zero") in creeping
    assert all(src.endswith("/zero") and dst.endswith("/zero") for src, dst in creeping) and len(creeping) == 4
    planner = _Planner([[S1, "0/pos", "0/zero"]], refuse_creeping=True)
    _episode(ExecutionSettings(bar_creeping=True), planner, SCRIPT[:1])
    assert creeping <= planner.queries[0] and planner.queries[1] == set()  # no plan left: asked without bars
    plain = _Planner([[S1, "0/pos", "0/zero"]])
    _episode(ExecutionSettings(), plain, SCRIPT[:1])
    assert plain.queries[0] == set()


class _StartAt:
    """Pendulum-v1, every episode started at ``start`` (theta, theta_dot) instead of gymnasium's draw."""

    def __init__(self, plant) -> None:
        self.plant, self.start = plant, (0.0, 0.0)

    def reset(self, rng: np.random.Generator) -> np.ndarray:
        self.plant.reset(rng)  # gymnasium's own reset, then its state replaced
        env = self.plant.env
        env.unwrapped.state = np.array(self.start, dtype=float)
        raw = np.array([math.cos(self.start[0]), math.sin(self.start[0]), self.start[1]], dtype=np.float32)
        self.plant._last = np.asarray(env.observation(raw), dtype=float)  # what the plant observes there
        return self.plant._last.copy()

    def step(self, controls: np.ndarray):
        return self.plant.step(controls)

    @property
    def episode_return(self) -> float:
        return self.plant.episode_return


@pytest.fixture(scope="module")
def started_at() -> tuple[Learner, _StartAt]:
    import dataclasses

    task = get_task("pendulum")
    plant = _StartAt(task.make_plant())
    task = dataclasses.replace(task, make_plant=lambda: plant)
    learner = Learner(task, domain_settings(task, LearnerSettings(seed=0)))
    for _ in range(5):
        plant.start = tuple(float(v) for v in np.random.default_rng(len(learner.traces)).uniform([-3, -1], [3, 1]))
        learner.run_episode()
    return learner, plant


def test_an_episode_begun_within_the_hold_band_is_held_and_teaches_no_transitions(started_at):
    """A pendulum started 9 deg from upright, falling away slowly, is caught by the goal's hold (the
    plan would have gone down and round, -128 against -0.3); the held steps give no transitions:
    seen in the interval they cross near the top, they do not hold across it."""
    learner, plant = started_at
    before = learner.transitions.copy()
    plant.start = (math.radians(-9.0), -0.23)
    summary = learner.run_episode()
    trace = learner.traces[-1]
    assert summary.plans == [] and trace.held_from_start == len(trace.rewards) == 200
    assert summary.balanced and summary.gym_return > -5.0
    assert learner.transitions == before
    from qreason.explain import path_taken

    assert path_taken(learner, len(learner.traces)) is None  # explain shows no plan for it: it had none


def test_a_hold_from_the_start_that_is_lost_plans_and_its_steps_from_then_on_are_evidence(started_at):
    """Started within the hold band but moving away too fast to be held (14 deg, 1.9 rad/s: full
    torque brakes it at 2.4 rad/s^2 only): held until it leaves the band, then planned; the steps
    from there on are abstracted as in any episode."""
    learner, plant = started_at
    before = learner.transitions.copy()
    plant.start = (math.radians(14.0), 1.9)
    summary = learner.run_episode()
    trace = learner.traces[-1]
    assert 0 < trace.held_from_start < 40 and summary.plans
    assert summary.plans[0]["step"] == trace.held_from_start
    assert sum(learner.transitions.counts().values()) > sum(before.counts().values())  # observed, not failed


def test_an_episode_begun_outside_the_hold_band_plans_from_its_first_step(started_at):
    learner, plant = started_at
    plant.start = (math.radians(120.0), 0.0)
    summary = learner.run_episode()
    assert learner.traces[-1].held_from_start == 0 and summary.plans[0]["step"] == 0


def test_the_reliable_choice_takes_the_way_round_where_the_straight_push_keeps_failing():
    """Pendulum-v1 chooses its plans reliably (its description): from a slow swing near the bottom the
    one-step plan straight up is the shortest, but with its failures counted the first plan avoids it."""
    import dataclasses

    task = get_task("pendulum")
    plant = _StartAt(task.make_plant())
    task = dataclasses.replace(task, make_plant=lambda: plant)
    settings = domain_settings(task, LearnerSettings(seed=0))
    assert settings.execution.plan_choice == "reliable"
    firsts = {}
    for choice in ("shortest", "reliable"):
        learner = Learner(task, dataclasses.replace(settings, execution=dataclasses.replace(
            settings.execution, plan_choice=choice, swing_by_field=False)))  # the choice alone, no field's way
        for k in range(4):
            plant.start = tuple(float(v) for v in np.random.default_rng(k).uniform([-3, -1], [3, 1]))
            learner.run_episode()
        learner.transitions.add_failure("0..180/neg", "0/zero", 20)  # as twenty slow swings found
        plant.start = (math.radians(165.0), -0.3)
        firsts[choice] = learner.run_episode().plans[0]["plan"]["states"]
    assert firsts["shortest"] == ["0..180/neg", "0/zero"]
    assert firsts["reliable"][0] == "0..180/neg" and ("0/zero" not in firsts["reliable"][:2])
