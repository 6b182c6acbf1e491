"""Goal kinds: a reach goal (a region entered ends the episode, a success) and goals that leave variables free."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from qreason.domain import ControlVariable, Domain, Variable
from qreason.domainfile import description_from_text
from qreason.domains import get_task, shipped_path
from qreason.errors import InputError
from qreason.goal import goal_states, in_region, region_rows
from qreason.learner import Learner, LearnerSettings
from qreason.statespace import StateSpace
from qreason.targets import region_goal
from qreason.task import Task

DT_S = 0.05


class Slider:
    """``p_ddot = u - 0.5 p_dot`` on a frictional rail; it never ends an episode itself."""

    def __init__(self) -> None:
        self.p = self.v = 0.0

    def reset(self, rng: np.random.Generator) -> np.ndarray:
        self.p, self.v = 0.0, 0.0
        return np.array([self.p, self.v])

    def step(self, controls: np.ndarray) -> tuple[np.ndarray, float]:
        u = float(np.clip(controls[0], -2.0, 2.0))
        self.v += (u - 0.5 * self.v) * DT_S
        self.p = float(np.clip(self.p + self.v * DT_S, -1.0, 1.0))
        return np.array([self.p, self.v]), -abs(self.p - 0.5)


def _task(goal: dict | None = None, reach: dict | None = None, **fields) -> Task:
    domain = Domain((Variable("p", "m", -1.0, 1.0, band=0.01), Variable("w", "m/s", band=0.02)),
                    (("p", "w"), ("w", "acc")), (ControlVariable("u", "N", -2.0, 2.0),),
                    initial={"p": 0.0, "w": 0.0}, goal=goal or {}, reach=reach or {}, dt_s=DT_S)
    return Task("slider", domain, Slider, ("acc",), ("p", "w"), episode_steps=300,
                experiment_hold_s=(5 * DT_S, 20 * DT_S), **fields)


def _learn(task: Task, episodes: int, seed: int = 0) -> Learner:
    learner = Learner(task, LearnerSettings(seed=seed, experimentation=3, discover_landmarks=False))
    for _ in range(episodes):
        learner.run_episode()
    return learner


def test_the_goal_states_of_a_region_and_of_a_goal_that_leaves_a_variable_free():
    reach = _task(reach={"p": (0.5, math.inf)}).domain
    space = StateSpace.from_domain(reach)
    assert 0.5 in space.space("p").landmarks  # the threshold is a landmark
    states = goal_states(space, reach)
    assert states == {f"{p}/{w}" for p in ("0.5", "0.5..1", "1") for w in ("neg", "zero", "pos")}
    held = _task(goal={"p": 0.5}).domain  # w left out: a held position is held at rest
    assert goal_states(StateSpace.from_domain(held), held) == {"0.5/zero"}
    full = _task(goal={"p": 0.5, "w": 0.0}).domain
    assert goal_states(StateSpace.from_domain(full), full) == {"0.5/zero"}
    assert in_region(reach.reach, reach.names, [0.5, -1.0]) and not in_region(reach.reach, reach.names, [0.49, 1.0])
    assert region_rows(reach.reach, reach.names, np.array([[0.2, 0], [0.7, 0], [np.nan, 0]])).tolist() == [
        False, True, False]


def test_a_step_into_the_region_aims_only_at_what_the_region_asks():
    domain = _task(reach={"p": (0.5, math.inf), "w": (0.0, math.inf)}).domain
    space = StateSpace.from_domain(domain)
    goal = region_goal(space, domain.reach, "0..0.5/pos")
    assert goal.positions == {"p": (0.5 + 1.5 * 0.01, 1)} and goal.velocities == {}  # just past: no braking
    assert region_goal(space, domain.reach, "0.5..1/neg").velocities["w"] > 0  # inside on p, w must turn
    assert region_goal(space, domain.reach, "0.5..1/neg").positions == {}


def test_a_reach_goal_ends_the_episode_there_and_counts_as_a_success():
    task = _task(reach={"p": (0.5, math.inf)})
    learner = _learn(task, 6)
    planned = [(t, s) for t, s in zip(learner.traces, learner.summaries, strict=True) if s.kind == "planned"]
    assert planned
    for trace, summary in planned:
        assert summary.balanced and not trace.terminated  # the learner ended it, the plant did not
        assert len(trace.rewards) < task.episode_steps and trace.observations[-1, 0] >= 0.5
        assert (trace.observations[:-1, 0] < 0.5).all()  # ended the first time the region was entered
        assert trace.plans[-1].outcome == "goal"
    assert not task.success(np.array([[0.0, 0.0], [0.4, 0.1]]))
    assert task.success(np.array([[0.0, 0.0], [0.6, 0.1], [0.4, 0.0]]))


def test_a_held_goal_that_leaves_a_variable_free_plans_and_holds():
    task = _task(goal={"p": 0.5}, success_steps=60, success_tolerance={"p": 0.05}, hold_exit={"p": 0.1})
    learner = _learn(task, 6)
    planned = [s for s in learner.summaries if s.kind == "planned"]
    assert planned and all(s.balanced for s in planned)
    assert all(len(t.rewards) == task.episode_steps for t in learner.traces)  # a held goal runs to the end
    assert abs(learner.traces[-1].observations[-1, 0] - 0.5) < 0.05


def test_mountaincar_reaches_the_flag_in_its_first_planned_episode():
    task = get_task("mountaincar")
    assert task.domain.reach == {"x": (0.45, math.inf), "v": (0.0, math.inf)}
    learner = _learn(task, 4, seed=3)
    trace, summary = learner.traces[-1], learner.summaries[-1]
    assert summary.kind == "planned" and summary.balanced and trace.terminated
    assert trace.observations[-1, 0] >= 0.45 and len(trace.rewards) < task.episode_steps
    assert float(np.sum(trace.rewards)) > 80  # +100 at the flag, less the force spent


REACH = shipped_path("mountaincar").read_text(encoding="utf-8")
REGION = "region = { x = [0.45, inf], v = [0.0, inf] }"


@pytest.mark.parametrize(("old", "new", "message"), [
    (REGION, "region = { y = [0.45, inf] }", "goal.region.y: unknown variable"),
    (REGION, "region = { x = [0.7, inf] }", "goal.region.x: [0.7, inf] lies outside the range [-1.2, 0.6] of x"),
    (REGION, "region = { x = [0.5, 0.4] }", "goal.region.x: need lowest < highest"),
    (REGION, 'region = { x = ["-inf", inf] }', "one of them finite"),
    (REGION, "region = { x = 0.45 }", "goal.region.x: expected [lowest, highest]"),
    (REGION, "region = {}", "goal.region: expected a table"),
    (REGION, REGION + "\nvalues = { x = 0.45 }", "goal.values: unknown field"),
    (REGION, REGION + "\n[success]\nlast_s = 5", "success.last_s: a reach goal succeeds when"),
    ('kind = "reach"', 'kind = "pass"', "goal.kind: expected one of held, reach"),
])
def test_a_reach_goal_is_validated_when_loaded(old, new, message):
    assert old in REACH
    with pytest.raises(InputError) as err:
        description_from_text(REACH.replace(old, new, 1))
    assert message in str(err.value)


def test_a_held_goal_names_its_free_variables_nowhere_else():
    text = shipped_path("cartpole").read_text(encoding="utf-8")
    partial = text.replace("values = { theta = 0.0, theta_dot = 0.0 }", "values = { theta = 0.0 }")
    with pytest.raises(InputError, match="goal.hold_exit.theta_dot: theta_dot has no goal value"):
        description_from_text(partial)
    partial = partial.replace('hold_exit = { theta = "radians(15)", theta_dot = 2.0 }', 'hold_exit = { theta = 0.3 }')
    assert description_from_text(partial).domain.goal == {"theta": 0.0}


def test_a_step_failing_again_and_again_in_one_episode_makes_it_explore():
    from qreason.episode import run_planned_episode
    from qreason.model import QualitativeModel
    from qreason.plans import Plan, PlanStep
    from qreason.records import ExecutionSettings

    task = _task(reach={"p": (0.5, math.inf)})
    space = StateSpace.from_domain(task.domain)

    class Impossible:  # the only plan: reach the region moving down (the rail's far end is the other way)
        def plans(self, init, goal, depth, *, barred=()):
            return [Plan((PlanStep(init, "0.5..1/neg", "u:dec"),))]

    class Push:
        def decide(self, values, goal, signs, controls, time_left_s=None):
            from types import SimpleNamespace

            return SimpleNamespace(controls={"u": -2.0})

    def run(repeats: int):
        settings = ExecutionSettings(explore_repeats=repeats, stuck_s=10 * DT_S)
        return run_planned_episode(task, space, QualitativeModel(regions=[]), Impossible(), Push(),  # type: ignore[arg-type]
                                   settings, np.random.default_rng(1))

    never = run(0)
    assert never.explored_at is None and len(never.failures) > 4 and (never.observations[:, 0] < 0.5).all()
    trapped = run(4)
    assert trapped.explored_at is not None and trapped.explored_from == trapped.failures[-1]
    assert trapped.failures.count(trapped.explored_from) == 4  # explored from that step's fourth failure
    assert all(trapped.failures[:-1].count(f) < 4 for f in trapped.failures[:-1])
    assert set(np.unique(trapped.controls[trapped.explored_at:, 0])) <= {-2.0, 2.0}  # the limits, at random
    with pytest.raises(InputError, match="explore_repeats"):
        ExecutionSettings(explore_repeats=-1)


def test_mountaincar_spends_less_than_full_force_where_less_keeps_the_step_on_time():
    task = get_task("mountaincar")
    assert task.domain.controls[0].effort == "quadratic"
    learner = _learn(task, 5, seed=4)
    planned = [t for t, s in zip(learner.traces, learner.summaries, strict=True) if s.kind == "planned"]
    forces = np.abs(np.concatenate([t.controls[:, 0] for t in planned]))
    assert np.mean(forces < 0.95) > 0.2  # a good part of the way at a fraction of the limit
    assert all(s.balanced for s in learner.summaries if s.kind == "planned")


def test_a_step_under_reduced_force_is_pressed_before_it_counts_as_stuck():
    """The least force is chosen within the time the step has left before it counts as stuck. Before,
    seed 418's second planned episode crawled up the hill at a fraction of the force and the step was
    ended as stuck short of the flag (in the benchmark it then explored and never reached it: -91.6)."""
    learner = _learn(get_task("mountaincar"), 5, seed=418)
    second = learner.summaries[4]
    assert second.kind == "planned" and second.balanced
    assert all(p["outcome"] != "stuck" for s in learner.summaries for p in s.plans)


def test_explore_repeats_is_off_unless_the_domain_or_the_command_line_sets_it(tmp_path, capsys):
    from qreason.cli import main
    from qreason.domainfile import domain_settings
    from qreason.records import ExecutionSettings

    assert domain_settings(get_task("cartpole"), LearnerSettings()).execution.explore_repeats is None  # never
    assert domain_settings(get_task("mountaincar"), LearnerSettings()).execution.explore_repeats == 3
    off = LearnerSettings(execution=ExecutionSettings(explore_repeats=0))  # --explore-repeats 0 wins
    assert domain_settings(get_task("mountaincar"), off).execution.explore_repeats == 0
    assert main(["train", "--explore-repeats", "-1", "--episodes", "3", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip()
    assert "--explore-repeats must be >= 0" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "r").exists()


def test_a_region_below_a_threshold_is_entered_and_a_region_counts_however_the_plant_ends():
    task = _task(reach={"p": (-math.inf, -0.5)})
    assert region_goal(StateSpace.from_domain(task.domain), task.domain.reach, "-0.5..0/neg").positions == {
        "p": (-0.5 - 1.5 * 0.01, -1)}
    learner = _learn(task, 5)
    planned = [t for t, s in zip(learner.traces, learner.summaries, strict=True) if s.kind == "planned"]
    assert planned and all(t.observations[-1, 0] <= -0.5 and len(t.rewards) < task.episode_steps for t in planned)
    inside, outside = np.array([[0.0, 0.0], [-0.6, 0.0]]), np.array([[0.0, 0.0], [-0.4, 0.0]])
    for termination in ("failure", "success"):
        ended = dataclasses.replace(task, termination=termination)
        assert ended.success(inside, ended=True) and not ended.success(outside, ended=True)


def test_a_region_on_a_chain_the_model_does_not_condition_on_is_still_planned():
    from qreason.model import Constraint, QualitativeModel
    from qreason.model import Region as ModelRegion
    from qreason.statespace import planned_variables

    held = get_task("cartpole-track").domain
    model = QualitativeModel(regions=[ModelRegion({"theta": (-1.6, 1.6)}, (Constraint("theta_ddot", "F", 1),))])
    assert set(planned_variables(held, model)) == {"theta", "theta_dot"}  # the cart: held by the regulator
    reach = dataclasses.replace(held, goal={}, reach={"x": (1.0, math.inf)})
    assert set(planned_variables(reach, model)) == {"theta", "theta_dot", "x", "x_dot"}
    space = StateSpace.from_domain(reach, model, planned=planned_variables(reach, model))
    assert goal_states(space, reach)


def test_a_controller_stops_pushing_once_its_region_is_entered(tmp_path):
    from qreason.controller import Controller

    task = get_task("mountaincar")
    learner = _learn(task, 4, seed=3)
    controller = Controller.from_learner(learner, {"domain": "mountaincar", "plant": {}})
    env = task.make_plant()
    obs = env.reset(np.random.default_rng(7))
    controller.reset()
    for _ in range(task.episode_steps):
        u = controller.act(obs)
        if controller.reached():
            break
        obs, _ = env.step(u)
    assert controller.reached() and obs[0] >= 0.45
    assert controller.act(obs).tolist() == [0.0]  # done: the neutral control


def test_a_reach_goal_ends_at_its_region_not_at_a_wall_to_keep_off():
    from qreason.guard import walls_of

    task = get_task("mountaincar")
    assert task.termination == "success"  # a reach goal's plant ends the episode at the goal by default
    failing = dataclasses.replace(task, termination="failure")  # its other ends would be fail states...
    assert walls_of(failing) == []  # ...but x is the region's: the guard must not keep the car off the flag
    held = get_task("cartpole-track")
    assert [w.position for w in walls_of(held)] == ["x"]


def test_a_transfer_between_different_regions_is_refused():
    from qreason.transfer import compatibility_problems

    source = get_task("mountaincar")
    target = dataclasses.replace(source, domain=dataclasses.replace(source.domain, reach={"x": (-math.inf, -1.0)}))
    assert compatibility_problems(source, source) == []
    assert any("reach regions" in p for p in compatibility_problems(source, target))

