"""Tests of the controller you can take away (qreason.controller) and `qreason export` / `qreason evaluate`."""

from __future__ import annotations

import copy
import hashlib
import json
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import sim  # noqa: F401  (registers sim:CartPoleSwingUp-v0)
from qreason import Controller
from qreason.cli import main
from qreason.description import domain_settings
from qreason.domains import get_task
from qreason.errors import InputError
from qreason.learner import Learner, LearnerSettings


@pytest.fixture(scope="module")
def cartpole_run(tmp_path_factory):
    """A 60-episode run on the paper's cart-pole and its exported controller."""
    out = tmp_path_factory.mktemp("ctl") / "run"
    assert main(["train", "--episodes", "60", "--seed", "0", "--out", str(out), "--no-progress"]) == 0
    assert main(["export", str(out), "--out", str(out.parent / "controller.npz")]) == 0
    return out, out.parent / "controller.npz"


def _gym_episode(controller, env, seed: int) -> list[float]:
    """The README's plain gymnasium loop, one episode: its step rewards."""
    obs, _ = env.reset(seed=seed)
    done, start, rewards = False, True, []
    while not done:
        action, _ = controller.predict(obs, episode_start=start)
        start = False
        obs, reward, terminated, truncated, _ = env.step(action)
        rewards.append(reward)
        done = terminated or truncated
    return rewards


def _gym_loop(controller, env_id: str, episodes: int, seed: int = 0) -> list[float]:
    """The plain loop over ``episodes``: the mean step reward of each."""
    env = gym.make(env_id)
    return [float(np.mean(_gym_episode(controller, env, seed + e))) for e in range(episodes)]


def test_an_exported_controller_scores_the_runs_late_mean_in_a_gymnasium_loop(cartpole_run):
    run, exported = cartpole_run
    summary = json.loads((run / "summary.json").read_text())
    late = float(np.mean(summary["episode_rewards"][30:]))
    scores = _gym_loop(Controller.load(exported), "sim:CartPoleSwingUp-v0", 20)
    assert abs(np.mean(scores) - late) <= 0.005, (np.mean(scores), late)


def test_save_load_round_trip_gives_the_same_actions(cartpole_run, tmp_path):
    run, exported = cartpole_run
    a, b = Controller.load(run), Controller.load(exported)
    b.save(tmp_path / "again.npz")
    c = Controller.load(tmp_path / "again.npz")
    rng = np.random.default_rng(3)
    observations = np.column_stack([rng.uniform(-np.pi, np.pi, 200), rng.uniform(-8, 8, 200)])
    for obs in observations:
        u = a.act(obs)
        np.testing.assert_array_equal(u, b.act(obs))
        np.testing.assert_array_equal(u, c.act(obs))


def test_evaluation_learns_nothing_and_changes_no_file(cartpole_run, capsys):
    run, exported = cartpole_run
    before = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in run.iterdir() if p.is_file()}
    assert main(["evaluate", str(run), "--episodes", "3", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["episodes"] == 3 and len(result["rewards"]) == 3 and result["success_rate"] == 1.0
    lo, hi = result["interval95"]
    assert lo <= result["mean_reward"] <= hi
    after = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in run.iterdir() if p.is_file()}
    assert before == after
    controller = Controller.load(exported)
    knowledge = copy.deepcopy(controller.knowledge)
    for _ in range(2):
        controller.run_episode()
    assert controller.knowledge["observed"].observed == knowledge["observed"].observed
    assert controller.knowledge["model"] == knowledge["model"] and controller.knowledge["space"] == knowledge["space"]


def test_the_controller_reproduces_the_learners_next_episode():
    """Same knowledge, same generator state, same plant: the frozen controller's episode is the learner's."""
    for domain, episodes in (("pendulum", 8), ("cartpole", 14)):
        task = get_task(domain)
        learner = Learner(task, domain_settings(task, LearnerSettings(seed=2)))
        for _ in range(episodes):
            learner.run_episode()
        controller = Controller.from_learner(learner, {"domain": domain, "plant": {}})
        result, _ = controller.run_episode(rng=copy.deepcopy(learner.rng), deterministic=False)
        assert result.reward == learner.run_episode().reward, domain


def test_predict_takes_a_batch_and_episode_starts_per_environment(cartpole_run):
    _, exported = cartpole_run
    controller, single = Controller.load(exported), Controller.load(exported)
    obs = np.array([[-np.pi, 0.0], [-np.pi, 0.0]])
    actions, state = controller.predict(obs, episode_start=np.array([True, True]))
    assert actions.shape == (2, 1) and actions.dtype == np.float32 and state is None
    np.testing.assert_array_equal(actions[0], single.predict(obs[0], episode_start=True)[0])
    with pytest.raises(InputError, match="takes 2"):
        controller.predict(np.zeros(4))


def test_a_controller_file_loads_in_a_fresh_process(cartpole_run):
    _, exported = cartpole_run
    code = (f"import numpy as np; from qreason import Controller; c = Controller.load({str(exported)!r}); "
            "print(float(c.act(np.array([-np.pi, 0.0]))[0]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert float(out.stdout) == float(Controller.load(exported).act(np.array([-np.pi, 0.0]))[0])


def test_export_and_evaluate_refuse_bad_input_in_one_line(cartpole_run, tmp_path, capsys):
    run, exported = cartpole_run
    cases = [
        (["export", str(tmp_path / "none"), "--out", str(tmp_path / "c.npz")], "neither a run folder"),
        (["export", str(run), "--out", str(tmp_path / "missing" / "c.npz")], "does not exist"),
        (["evaluate", str(run / "summary.json")], "not a readable qreason state file"),
        (["evaluate", str(run / "checkpoint.npz")], "not a controller"),
        (["evaluate", str(exported), "--episodes", "0"], "--episodes must be from 1 to 1,000,000"),
        (["evaluate", str(exported), "--domain", "pendulum"], "act in a domain like it"),
    ]
    for argv, message in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip()
        assert message in err and "\n" not in err, (argv, err)
    assert not (tmp_path / "c.npz").exists()


def test_a_pendulum_controller_in_a_plain_gymnasium_loop_is_the_evaluated_one(tmp_path):
    """Pendulum-v1 raw observations (cos, sin, speed) are mapped by the description's expressions: the
    plain loop on the start `qreason evaluate` draws gives exactly its episode."""
    task = get_task("pendulum")
    learner = Learner(task, domain_settings(task, LearnerSettings(seed=1)))
    for _ in range(8):
        learner.run_episode()
    Controller.from_learner(learner, {"domain": "pendulum", "plant": {}}).save(tmp_path / "p.npz")
    controller = Controller.load(tmp_path / "p.npz")
    assert controller.settings.execution.swing_by_field  # the field's swing travels with the file
    for k in range(3):
        evaluated, trace = controller.run_episode(rng=np.random.default_rng(k))
        rng = np.random.default_rng(k)
        seed = int(rng.integers(0, 2**31 - 1))  # the start the evaluation's plant drew
        controller.rng = rng  # where no plan exists, the same random control as the evaluation's
        rewards = _gym_episode(controller, gym.make("Pendulum-v1"), seed)
        assert len(rewards) == len(trace.rewards) == 200
        assert evaluated.gym_return == pytest.approx(sum(rewards), abs=1e-9)
        assert evaluated.reward == pytest.approx(float(np.mean(rewards)), abs=1e-12)


def test_explain_reads_an_exported_controller_without_its_run(cartpole_run, tmp_path, capsys):
    _, exported = cartpole_run
    moved = tmp_path / "elsewhere.npz"
    moved.write_bytes(exported.read_bytes())  # no run folder next to it
    assert main(["explain", str(moved)]) == 0
    out = capsys.readouterr().out
    assert "as the controller remembers it" in out and "In control terms:" in out and "theta_ddot = Q+(F)" in out
    assert main(["explain", str(moved), "--format", "json", "--draw", str(tmp_path / "plans.png")]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["plan"]["states"][0] == "-180/zero" and doc["plan"]["states"][-1] == "0/zero"
    assert doc["episode"] is None and doc["phases"] and (tmp_path / "plans.png").stat().st_size > 1000


def test_a_controller_files_description_is_data_its_plant_never_built(tmp_path, capsys):
    """A file from someone else carries a description naming `os:system` as its plant factory: loading,
    acting and explaining run nothing; evaluating on that plant is refused in one line."""
    from qreason.checkpoint import ALLOWED
    from qreason.domains import shipped_path
    from qreason.safestate import load_state, save_state

    desc = tmp_path / "mine.toml"
    desc.write_text(shipped_path("cartpole").read_text().replace('name = "cartpole"', 'name = "mine"'))
    run = tmp_path / "run"
    assert main(["train", "--domain", str(desc), "--episodes", "4", "--out", str(run), "--no-progress"]) == 0
    assert main(["export", str(run), "--out", str(tmp_path / "c.npz")]) == 0
    data = load_state(tmp_path / "c.npz", kind="controller", allowed=ALLOWED)
    marker = tmp_path / "ran"
    data["meta"]["description"] = data["meta"]["description"].replace(
        'factory = "sim.plant:CartPolePlant"', f'factory = "os:system"\nkwargs = {{ command = "touch {marker}" }}'
    ).replace('render = "sim.plant:render_cartpole"', 'render = "os:system"')
    assert "os:system" in data["meta"]["description"]
    save_state(tmp_path / "evil.npz", data, kind="controller", allowed=ALLOWED)  # a valid checksum: forged well
    controller = Controller.load(tmp_path / "evil.npz")
    assert controller.act(np.array([-np.pi, 0.0])).shape == (1,)
    assert main(["explain", str(tmp_path / "evil.npz")]) == 0
    capsys.readouterr()
    assert main(["evaluate", str(tmp_path / "evil.npz"), "--episodes", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert "no installed package registers" in err and "os:system" in err and "--trust" in err and "\n" not in err
    assert not marker.exists()
    # with a description the user trusts, the same file evaluates
    assert main(["evaluate", str(tmp_path / "evil.npz"), "--episodes", "1", "--domain", str(desc)]) == 0


def test_a_reliable_controller_chooses_as_the_learner_and_deterministically_the_first_of_the_cheapest(tmp_path):
    """The failure counts travel in the controller's file: its deterministic choice is the first of the
    cheapest plans (not the first shortest), its random one draws among them."""
    from qreason.plans import Plan, PlanStep

    task = get_task("pendulum")
    learner = Learner(task, domain_settings(task, LearnerSettings(seed=1)))
    for _ in range(4):
        learner.run_episode()
    learner.transitions.add_failure("s", "g", 9)  # a pair no plan of the run has: only the choice reads it
    Controller.from_learner(learner, {"domain": "pendulum", "plant": {}}).save(tmp_path / "p.npz")
    controller = Controller.load(tmp_path / "p.npz")
    assert controller.execution.plan_choice == "reliable"

    def plan(*states):
        return Plan(tuple(PlanStep(a, b, "u:inc") for a, b in zip(states[:-1], states[1:], strict=True)))

    straight, round_ = plan("s", "g"), plan("s", "r", "g")
    rng = np.random.default_rng(0)
    assert controller._chooser(True)([straight, round_], rng) is round_
    assert controller._chooser(False)([straight, round_], rng) is round_
    assert controller._chooser(True)([plan("s", "t", "g"), round_], rng).states == ("s", "t", "g")
