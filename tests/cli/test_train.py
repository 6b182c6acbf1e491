"""Tests of ``qreason train``: the run folder, resume, determinism, bad arguments."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from qreason.cli import main
from sim.cartpole import CartPole


def _summary(folder) -> dict:
    data = json.loads((folder / "summary.json").read_text())
    for key in ("wall_time_s", "episode_wall_times_s"):
        data.pop(key)
    return data


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "a"
    assert main(["train", "--episodes", "5", "--seed", "0", "--out", str(out), "--no-progress"]) == 0
    return out


def test_run_folder_has_every_file(run_dir):
    for name in ("summary.json", "model.json", "model.txt", "model.lp", "model.png", "transitions.lp",
                 "plans.jsonl", "trajectories.npz", "learning_curve.png", "episode_last.png", "episode_strip.png",
                 "checkpoint.npz"):
        assert (run_dir / name).stat().st_size > 0, name
    summary = json.loads((run_dir / "summary.json").read_text())
    assert len(summary["episode_rewards"]) == len(summary["balanced"]) == 5
    assert summary["first_balanced_episode"] == 4  # the first planned episode
    assert summary["seed"] == 0 and summary["wall_time_s"] > 0 and summary["experimentation_episodes"] == 3
    assert "Q+(F)" in summary["model"]
    assert not [p for p in run_dir.iterdir() if p.name.startswith(".")]  # no temporary files left


def test_trajectories_replay_through_the_simulator(run_dir):
    data = np.load(run_dir / "trajectories.npz")
    controls, obs = data["controls"], data["observations"]
    assert controls.shape == (5, 300, 1) and obs.shape == (5, 301, 2)
    summary = json.loads((run_dir / "summary.json").read_text())
    pole = CartPole()
    for e in range(5):
        states = pole.rollout(controls[e, :, 0])
        np.testing.assert_allclose(states[:, 2:], obs[e], atol=1e-9)
        r = -(states[1:, 2] ** 2 + 0.1 * states[1:, 3] ** 2)
        assert np.mean(r) == pytest.approx(summary["episode_rewards"][e])


def test_plans_jsonl_and_transitions_replay_with_qreason_plan(run_dir, capsys):
    plans = [json.loads(line) for line in (run_dir / "plans.jsonl").read_text().splitlines()]
    assert plans and all(p["outcome"] in ("goal", "failed", "stuck", "episode_end") for p in plans)
    assert any(p["outcome"] == "goal" for p in plans)
    first = plans[0]["plan"]["states"]
    capsys.readouterr()
    code = main(["plan", "--facts", str(run_dir / "transitions.lp"), "--from", first[0], "--to", first[-1],
                 "--depth", "12"])
    assert code == 0
    assert first[-1] in capsys.readouterr().out


def test_same_seed_same_summary(run_dir, tmp_path):
    out = tmp_path / "b"
    assert main(["train", "--episodes", "5", "--seed", "0", "--out", str(out), "--no-progress"]) == 0
    assert _summary(out) == _summary(run_dir)


def test_resume_equals_uninterrupted(run_dir, tmp_path):
    out = tmp_path / "c"
    assert main(["train", "--episodes", "3", "--seed", "0", "--out", str(out), "--no-progress"]) == 0
    assert main(["train", "--resume", str(out), "--episodes", "5", "--no-progress"]) == 0
    assert _summary(out) == _summary(run_dir)
    np.testing.assert_array_equal(np.load(out / "trajectories.npz")["controls"],
                                  np.load(run_dir / "trajectories.npz")["controls"])


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--episodes", "-2"], "--episodes"),
        (["--domain", "nope"], "unknown domain"),
        (["--depth", "0"], "--depth"),
    ],
)
def test_bad_arguments_are_one_line_errors(tmp_path, capsys, args, message):
    assert main(["train", *args, "--out", str(tmp_path / "x"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err


def test_unwritable_out_and_bad_rules_and_bad_resume(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["train", "--out", str(blocker / "sub"), "--no-progress"]) == 2
    rules = tmp_path / "rules"
    rules.mkdir()
    (rules / "broken.lp").write_text("this is not asp(.\n")
    assert main(["train", "--rules", str(rules), "--out", str(tmp_path / "y"), "--no-progress"]) == 2
    assert main(["train", "--resume", str(tmp_path / "none"), "--no-progress"]) == 2
    errs = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(errs) == 3
    assert "broken.lp" in errs[1]


def test_explain_prints_model_plan_and_way_back(run_dir, capsys):
    assert main(["explain", str(run_dir)]) == 0
    out = capsys.readouterr().out
    assert "theta_ddot = Q+(F)" in out and "increasing F will" in out
    followed = out.split("The plan the controller follows", 1)[1].splitlines()[1]
    assert followed.strip().startswith("-180/zero") and followed.strip().endswith("0/zero")
    back = [line.strip() for line in out.split("After an overshoot", 1)[1].splitlines() if "from " in line]
    assert len(back) == 8  # every state around the goal
    assert all(line.endswith("0/zero") or line.endswith("no plan") for line in back)
    assert any(line.endswith("0/zero") for line in back)
    assert (run_dir / "explain.png").stat().st_size > 1000


def test_explain_missing_run_is_one_line_error(tmp_path, capsys):
    assert main(["explain", str(tmp_path)]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_noisy_plant_run_resumes_identically(tmp_path):
    args = ["--plant", "force_noise_n=20,start_offset_rad=0.01", "--switch-margin", "0.05", "--no-progress"]
    whole, part = tmp_path / "whole", tmp_path / "part"
    assert main(["train", "--episodes", "5", "--out", str(whole), *args]) == 0
    assert main(["train", "--episodes", "4", "--out", str(part), *args]) == 0
    assert main(["train", "--resume", str(part), "--episodes", "5", "--no-progress"]) == 0
    assert _summary(part) == _summary(whole)
    quiet = tmp_path / "quiet"
    assert main(["train", "--episodes", "5", "--out", str(quiet), "--no-progress"]) == 0
    assert _summary(quiet)["episode_rewards"][3:] != _summary(whole)["episode_rewards"][3:]  # the noise acts


@pytest.mark.parametrize(("args", "message"), [
    (["--plant", "bogus=1"], "FIELD=VALUE"),
    (["--plant", "pole_mass_kg=-1"], "pole_mass_kg"),
    (["--plant", "pole_mass_kg=2", "--domain", "pendulum"], "unexpected keyword argument 'pole_mass_kg'"),
    (["--switch-margin", "1.5"], "--switch-margin"),
])
def test_bad_plant_arguments(tmp_path, capsys, args, message):
    assert main(["train", *args, "--out", str(tmp_path / "x"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err


def test_init_from_transfers_to_a_changed_plant(run_dir, tmp_path, capsys):
    out = tmp_path / "long"
    capsys.readouterr()
    assert main(["train", "--init-from", str(run_dir), "--plant", "pole_length_m=2,pole_mass_kg=0.5,cart_mass_kg=5",
                 "--episodes", "2", "--seed", "1", "--out", str(out), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert f"transfer from {run_dir}: model unchanged yes" in printed and "plan unchanged no" in printed
    assert "a shorter way reached the goal here, turning short nowhere: dropped the switching landmark theta" in printed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["kinds"] == ["planned", "planned"] and summary["first_balanced_episode"] == 1
    assert summary["init_from"] == str(run_dir)
    report = json.loads((out / "transfer.json").read_text())
    assert report["source"]["folder"] == str(run_dir) and report["source"]["episodes"] == 5
    assert report["model_unchanged"] and report["plan"][-1] == "0/zero" and report["shortest_retry"] == "worked"
    assert len(report["plan"]) < len(report["source_plan"]) and report["landmarks"] == []
    assert main(["explain", str(out)]) == 0
    explained = capsys.readouterr().out
    assert f"Transferred:\n  from {run_dir} (cartpole, seed 0, 5 episodes" in explained
    assert "the model is unchanged; the plan is changed" in explained and "not needed on this plant" in explained
    kept = tmp_path / "kept"
    assert main(["train", "--init-from", str(run_dir), "--plant", "pole_length_m=2,pole_mass_kg=0.5,cart_mass_kg=5",
                 "--keep-plan", "--episodes", "2", "--out", str(kept), "--no-progress"]) == 0
    kept_line = capsys.readouterr().out  # whether the kept plan's landmark passes its re-check: tests/test_transfer.py
    assert re.search(r"plan unchanged (yes|no); theta switch -?\d+\.\d deg -> -?\d+\.\d deg \(\d+ trials?\)", kept_line)
    # the transferred run resumes like any other
    assert main(["train", "--resume", str(out), "--episodes", "3", "--no-progress"]) == 0
    assert len(json.loads((out / "summary.json").read_text())["episode_rewards"]) == 3


def test_init_from_refuses_what_cannot_transfer(run_dir, tmp_path, capsys):
    capsys.readouterr()
    assert main(["train", "--init-from", str(run_dir), "--domain", "pendulum", "--out", str(tmp_path / "p"),
                 "--no-progress"]) == 2
    assert main(["train", "--init-from", str(tmp_path / "none"), "--out", str(tmp_path / "q"), "--no-progress"]) == 2
    assert main(["train", "--init-from", str(run_dir), "--resume", str(run_dir), "--no-progress"]) == 2
    assert main(["train", "--keep-plan", "--out", str(tmp_path / "k"), "--no-progress"]) == 2
    errs = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(errs) == 4 and "--keep-plan goes with --init-from" in errs[3]
    assert "does not match 'pendulum'" in errs[0] and "controls" in errs[0]
    assert "--init-from takes such a folder" in errs[1]
    assert "give only one of them" in errs[2]
    assert not (tmp_path / "p").exists()


def test_init_from_never_writes_into_its_source(run_dir, tmp_path, monkeypatch, capsys):
    import hashlib

    digest = hashlib.md5((run_dir / "checkpoint.npz").read_bytes()).hexdigest()
    assert main(["train", "--init-from", str(run_dir), "--out", str(run_dir), "--no-progress"]) == 2
    assert "is the --init-from run itself" in capsys.readouterr().err
    monkeypatch.chdir(tmp_path)
    assert main(["train", "--init-from", str(run_dir), "--episodes", "1", "--no-progress"]) == 0
    assert (tmp_path / "runs" / f"cartpole-seed0-from-{run_dir.name}" / "transfer.json").is_file()
    assert hashlib.md5((run_dir / "checkpoint.npz").read_bytes()).hexdigest() == digest


def test_delay_steps_takes_a_whole_number_or_auto(tmp_path, capsys):
    for bad in ("²", "-1", "1.5", "soon"):
        assert main(["train", "--episodes", "4", "--delay-steps", bad, "--out", str(tmp_path / "r")]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and "--delay-steps takes a whole number" in err
    assert not (tmp_path / "r").exists()


def test_sensor_noise_takes_name_number_pairs(tmp_path, capsys):
    for bad, words in (("theta=abc", "--sensor-noise: theta needs a number"), ("theta", "is not FIELD=VALUE"),
                       ("theta=-1", "positive"), ("x=0.1", "not a variable of the domain")):
        assert main(["train", "--episodes", "4", "--sensor-noise", bad, "--out", str(tmp_path / "r")]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and words in err, err
    assert not (tmp_path / "r").exists()


def test_informed_experiments_from_the_command_line(tmp_path):
    """``--experiments informed`` takes one experimentation episode unless told otherwise, and says so."""
    out = tmp_path / "informed"
    assert main(["train", "--episodes", "3", "--seed", "0", "--experiments", "informed", "--out", str(out),
                 "--no-progress"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["kinds"] == ["experiment", "planned", "planned"] and summary["experimentation_episodes"] == 1
    assert summary["settings"]["experiments"] == "informed" and summary["settings"]["experimentation"] == 1
    assert summary["first_balanced_episode"] == 2


@pytest.mark.parametrize("learner, flags, experimentation", [
    ('experiments = "informed"', [], 1),  # the description's informed experiments: one, as from the CLI
    ('experimentation = 5', ["--experiments", "informed"], 5),  # the description's count stands
])
def test_informed_experiments_from_a_description(tmp_path, learner, flags, experimentation):
    from qreason.domains import shipped_path

    text = shipped_path("cartpole").read_text() + f"\n[learner]\n{learner}\n"
    path = tmp_path / "cartpole-informed.toml"
    path.write_text(text)
    out = tmp_path / "run"
    assert main(["train", "--domain", str(path), "--episodes", str(experimentation + 1), "--seed", "0",
                 "--out", str(out), "--no-progress", *flags]) == 0
    settings = json.loads((out / "summary.json").read_text())["settings"]
    assert settings["experiments"] == "informed" and settings["experimentation"] == experimentation


def test_the_fields_swing_from_the_command_line(tmp_path):
    """``--swing-by-field`` (off by default on the cart-pole) reaches the run's settings and its plans."""
    out, plain = tmp_path / "swing", tmp_path / "plain"
    for folder, flags in ((out, ["--swing-by-field"]), (plain, [])):
        assert main(["train", "--episodes", "6", "--seed", "1", "--plant", "start_offset_rad=0.3", "--out",
                     str(folder), "--no-progress", *flags]) == 0
    on, off = (json.loads((f / "summary.json").read_text()) for f in (out, plain))
    assert on["settings"]["execution"]["swing_by_field"] and not off["settings"]["execution"]["swing_by_field"]
    assert on["episode_rewards"] != off["episode_rewards"]  # the planned episodes differ


def test_the_trees_pruning_from_the_command_line_and_a_description(tmp_path):
    """``--ccp-alpha`` reaches the run's settings and the induced regions (a pruning so strong that no
    split is worth it leaves one region); a description sets its own; a bad value is refused."""
    from pathlib import Path

    import qreason.domains
    from qreason.description import domain_settings
    from qreason.domains import get_task
    from qreason.records import LearnerSettings

    models = {}
    for name, flags in (("pruned", ["--ccp-alpha", "0.5"]), ("plain", [])):
        out = tmp_path / name
        assert main(["train", "--episodes", "3", "--seed", "0", "--out", str(out), "--no-progress", *flags]) == 0
        summary, model = (json.loads((out / f).read_text()) for f in ("summary.json", "model.json"))
        models[name] = (summary["settings"]["tree_ccp_alpha"], len(model["regions"]))
    assert models["pruned"] == (0.5, 1) and models["plain"][0] == 0.03 and models["plain"][1] >= 2
    rig_text = (Path(qreason.domains.__file__).parent / "cartpole-rig.toml").read_text(encoding="utf-8")
    assert "tree_ccp_alpha = 0.03" in rig_text
    described = tmp_path / "rig-0.05.toml"
    described.write_text(rig_text.replace("tree_ccp_alpha = 0.03", "tree_ccp_alpha = 0.05"), encoding="utf-8")
    rig = get_task(described, trust=True)
    assert domain_settings(rig, LearnerSettings()).tree_ccp_alpha == 0.05
    assert domain_settings(rig, LearnerSettings(tree_ccp_alpha=0.02)).tree_ccp_alpha == 0.02  # said: it wins
    assert main(["train", "--ccp-alpha", "-1", "--out", str(tmp_path / "bad"), "--no-progress"]) == 2
    assert not (tmp_path / "bad").exists()
