"""Hostile and careless input files, one class each: one line on stderr, exit 2, nothing else."""

from __future__ import annotations

from pathlib import Path

import pytest

from qreason.cli import main
from qreason.domains import shipped_path

GOLDEN = Path(__file__).parent / "golden"
PLAN = ["--from", "-180/zero", "--to", "0/zero", "--depth", "4"]


def _err(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err and "PANIC" not in err, err
    return err


def test_a_facts_file_that_is_not_utf8_names_the_line(tmp_path, capsys):
    data = (GOLDEN / "fig3.lp").read_bytes()
    cut = data.index(b"\n", 300)
    bad = tmp_path / "bad.lp"
    bad.write_bytes(data[:cut] + b"\nstate(\xff\xfe).\n" + data[cut:])
    assert main(["plan", "--facts", str(bad), *PLAN]) == 2
    line = data[:cut].count(b"\n") + 2
    assert f"bad.lp:{line}: not UTF-8 text (byte 0xff)" in _err(capsys)


@pytest.mark.parametrize("where", ["fact", "rules"])
def test_a_non_ascii_character_clingo_rejects_is_its_lexer_error_not_an_abort(tmp_path, capsys, where):
    """clingo's message for it would hold a cut UTF-8 sequence and abort the process (PANIC)."""
    if where == "fact":
        bad = tmp_path / "bad.lp"
        bad.write_text((GOLDEN / "fig3.lp").read_text(encoding="utf-8") + "\nstate(θ).\n", encoding="utf-8")
        argv = ["plan", "--facts", str(bad), *PLAN]
    else:
        import shutil

        from qreason.rules import shipped_rules_dir

        rules = tmp_path / "rules"
        shutil.copytree(shipped_rules_dir(), rules)
        (rules / "mine.lp").write_text("% θ in a comment is fine\nok(\"θ in a string is fine\").\np(θ).\n",
                                       encoding="utf-8")
        argv = ["plan", "--facts", str(GOLDEN / "fig3.lp"), "--rules", str(rules), *PLAN]
    assert main(argv) == 2
    assert "lexer error, unexpected non-ASCII character" in _err(capsys)


def test_non_ascii_in_comments_and_strings_is_loaded(tmp_path, capsys):
    text = (GOLDEN / "fig3.lp").read_text(encoding="utf-8")
    ok = tmp_path / "ok.lp"
    ok.write_text("% Winkel θ, Kraft F\nnote(\"θ\").\n" + text, encoding="utf-8")
    assert main(["plan", "--facts", str(ok), *PLAN]) == 0
    assert main(["plan", "--facts", str(GOLDEN / "fig3.lp"), *PLAN]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") % 2 == 0 and out[: len(out) // 2] == out[len(out) // 2:]  # the same plans


@pytest.mark.parametrize(("text", "message"), [
    ("theta,theta_dot,theta_ddot,F\n", "has a header (theta, theta_dot, theta_ddot, F) but no rows"),
    ("theta,,theta_ddot,F\n1,2,3,4\n", "column 2 of the header has no name"),
    ("theta,theta_dot,theta_ddot,F\n1,2,3," + "9" * 140_000 + "\n", "line 2: field larger than field limit"),
    (b"theta,F\n\xff\n", "is not a UTF-8 text CSV file"),
])
def test_a_bad_sample_csv_is_one_line(tmp_path, capsys, text, message):
    path = tmp_path / "s.csv"
    (path.write_bytes if isinstance(text, bytes) else path.write_text)(text)
    assert main(["induce", str(path), "--x", "F", "--y", "theta_ddot", "--c", "theta", "--out", str(tmp_path / "o")]
                ) == 2
    assert message in _err(capsys)
    assert not (tmp_path / "o").exists()


def test_a_byte_order_mark_is_no_part_of_a_csv_column_name(tmp_path, capsys):
    import numpy as np

    rng = np.random.default_rng(0)
    f = rng.uniform(-1, 1, 400)
    theta = rng.uniform(-1, 1, 400)
    rows = "\n".join(f"{a:.6f},{b:.6f},{2 * b:.6f}" for a, b in zip(theta, f, strict=True))
    path = tmp_path / "s.csv"
    path.write_text("\ufeffF,theta,theta_ddot\n" + rows + "\n", encoding="utf-8")
    assert main(["induce", str(path), "--x", "F", "--y", "theta_ddot", "--c", "theta", "--out", str(tmp_path / "o")]
                ) == 0
    assert "Q+" in capsys.readouterr().out


def test_a_description_with_a_byte_order_mark_or_not_utf8(tmp_path, capsys):
    text = shipped_path("cartpole").read_bytes().replace(
        b'file = "cartpole-reference.json"',
        f'file = "{shipped_path("cartpole").with_name("cartpole-reference.json")}"'.encode())
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf" + text)
    assert main(["domains", "--check", str(bom)]) == 0
    bad = tmp_path / "bad.toml"
    bad.write_bytes(text.replace(b"# 50 Hz", b"# 50 Hz \xff"))
    assert main(["domains", "--check", str(bad)]) == 2
    assert "bad.toml:6: not UTF-8 text (byte 0xff)" in _err(capsys)


@pytest.mark.parametrize("argv", [["train", "--depth", "x"], ["bogus"], ["plan"], ["explain"]])
def test_a_usage_error_is_one_line_naming_help(capsys, argv):
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    err = _err(capsys)
    assert "error:" in err and "--help)" in err


CARTPOLE = shipped_path("cartpole").read_text(encoding="utf-8").replace(
    'file = "cartpole-reference.json"', f'file = "{shipped_path("cartpole").with_name("cartpole-reference.json")}"')


def _description(tmp_path, old, new):
    assert old in CARTPOLE
    path = tmp_path / "d.toml"
    path.write_text(CARTPOLE.replace(old, new, 1), encoding="utf-8")
    return path


@pytest.mark.parametrize(("old", "new", "message"), [
    ('name = "theta"\n', 'name = "theta"\nobserve = "obs[99]"\n',
     "reads obs[99], but the plant's observation has 2 values"),
    ('band = "radians(2)"', "band = 1e300", "must be below half the range"),
    ("band = 0.3", "band = 7.0", "must be below the speed_limit"),
])
def test_a_description_that_would_fail_in_training_fails_the_check_and_train_alike(tmp_path, capsys, old, new,
                                                                                    message):
    path = _description(tmp_path, old, new)
    assert main(["domains", "--check", str(path)]) == 2
    assert message in _err(capsys)
    assert main(["train", "--domain", str(path), "--episodes", "4", "--out", str(tmp_path / "r"), "--no-progress"]
                ) == 2
    assert message in _err(capsys)
    assert not (tmp_path / "r" / "summary.json").exists()


@pytest.mark.parametrize(("table", "line", "message"), [
    ("[execution]", "stuck_s = true", "execution.stuck_s: expected a number, got True"),
    ("[learner]", 'discover_landmarks = "no"', "learner.discover_landmarks: expected true or false, got 'no'"),
    ("[learner]", "drop_switch_samples = 3", "learner.drop_switch_samples: expected true or false, got 3"),
    ("[learner]", "experimentation = 2.5", "learner.experimentation: expected a whole number, got 2.5"),
])
def test_a_setting_of_the_wrong_type_is_refused(tmp_path, capsys, table, line, message):
    path = tmp_path / "d.toml"
    path.write_text(CARTPOLE + f"\n{table}\n{line}\n", encoding="utf-8")
    assert main(["domains", "--check", str(path)]) == 2
    assert message in _err(capsys)


def test_a_speed_limit_every_sample_reaches_is_named_not_a_constant_column():
    """A plant that reports no cap of its own (a gymnasium environment) and a description's cap below
    every speed the experiments reach: the learner says so instead of a constant column."""
    import dataclasses

    from qreason.domains import get_task
    from qreason.errors import InputError
    from qreason.learner import Learner
    from qreason.records import LearnerSettings

    task = dataclasses.replace(get_task("cartpole"), speed_limits={"theta_dot": 1e-6})
    learner = Learner(task, LearnerSettings(seed=0))
    with pytest.raises(InputError, match=r"every step reaches a speed limit \(theta_dot = 1e-06\)") as err:
        for _ in range(4):
            learner.run_episode()
    assert "constant" not in str(err.value)


def test_fewer_episodes_than_experiments_is_refused(tmp_path, capsys):
    assert main(["train", "--experimentation", "10", "--episodes", "4", "--out", str(tmp_path / "r"),
                 "--no-progress"]) == 2
    assert "ends the run inside its 10 experimentation episodes" in _err(capsys)


@pytest.mark.parametrize("target", ["plans", "plans.txt"])
def test_draw_to_a_path_matplotlib_cannot_write_is_refused_before_any_output(tmp_path, capsys, target):
    assert main(["plan", "--facts", str(GOLDEN / "fig3.lp"), *PLAN, "--draw", str(tmp_path / target)]) == 2
    assert capsys.readouterr().out == ""  # refused before planning printed anything
    assert main(["plan", "--facts", str(GOLDEN / "fig3.lp"), *PLAN, "--draw", str(tmp_path / target)]) == 2
    assert "end the name with one of" in _err(capsys)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("kind", ["folder", "devnull"])
def test_a_facts_path_that_is_no_file_says_what_it_is(tmp_path, capsys, kind):
    path = str(tmp_path) if kind == "folder" else "/dev/null"
    assert main(["plan", "--facts", path, *PLAN]) == 2
    assert ("is a folder" if kind == "folder" else "is not a regular file") in _err(capsys)


def test_a_script_in_facts_is_one_line_saying_it_never_runs(tmp_path, capsys):
    bad = tmp_path / "s.lp"
    bad.write_text((GOLDEN / "fig3.lp").read_text(encoding="utf-8") +
                   '\n#script (python)\nimport os\ndef main(prg):\n    os.system("true")\n#end.\n', encoding="utf-8")
    assert main(["plan", "--facts", str(bad), *PLAN]) == 2
    assert "s.lp:" in (err := _err(capsys)) and "a #script block" in err and "are never run" in err


def test_stdout_on_a_full_device_is_one_line(tmp_path):
    import subprocess
    import sys

    with open("/dev/full", "w") as full:
        done = subprocess.run([sys.executable, "-m", "qreason", "domains"], stdout=full, stderr=subprocess.PIPE,
                              text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == ["qreason domains: error: cannot write the output: No space left on "
                                                "device"]


def test_ctrl_c_in_a_grounding_that_never_ends_exits_130_in_one_line(tmp_path):
    """clingo grounds in C and never returns to Python: the watchdog ends the command."""
    import signal
    import subprocess
    import sys
    import time

    loop = tmp_path / "loop.lp"
    loop.write_text("p(0). p(X+1) :- p(X).\n", encoding="utf-8")
    proc = subprocess.Popen([sys.executable, "-m", "qreason", "plan", "--facts", str(GOLDEN / "fig3.lp"),
                             "--facts", str(loop), *PLAN], stderr=subprocess.PIPE, text=True)
    time.sleep(6)  # past the imports, inside the grounding
    start = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and time.monotonic() - start < 30
    assert err.strip().splitlines() == ["qreason plan: interrupted"]


def test_export_without_the_npz_suffix_writes_that_file_and_refuses_a_device(tmp_path, capsys):
    import os

    run = tmp_path / "run"
    assert main(["train", "--episodes", "4", "--out", str(run), "--no-progress"]) == 0
    target = tmp_path / "controller"  # numpy would write controller.npz and leave this empty
    assert main(["export", str(run), "--out", str(target)]) == 0
    assert target.stat().st_size > 1000 and sorted(p.name for p in tmp_path.iterdir()) == ["controller", "run"]
    assert main(["evaluate", str(target), "--episodes", "1"]) == 0
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    capsys.readouterr()
    assert main(["export", str(run), "--out", str(fifo)]) == 2
    assert "is not a regular file" in _err(capsys)


def test_a_damaged_checkpoint_is_one_line_whatever_the_damage(tmp_path, capsys):
    """Single-bit flips of a checkpoint (zlib, zip and JSON errors alike), and a file that is no
    archive (no numpy advice to unpickle it)."""
    import numpy as np

    run = tmp_path / "run"
    assert main(["train", "--episodes", "4", "--out", str(run), "--no-progress"]) == 0
    good = (run / "checkpoint.npz").read_bytes()
    rng = np.random.default_rng(0)
    for bit in rng.choice(len(good) * 8, size=40, replace=False):
        data = bytearray(good)
        data[bit // 8] ^= 1 << (bit % 8)
        (run / "checkpoint.npz").write_bytes(bytes(data))
        capsys.readouterr()
        assert main(["explain", str(run), "--draw", str(tmp_path / "e.png")]) in (0, 2)
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) <= 1 and "Traceback" not in err, (bit, err)
    (run / "checkpoint.npz").write_bytes(b"not an archive at all")
    assert main(["explain", str(run)]) == 2
    err = _err(capsys)
    assert "not an .npz archive" in err and "pickle" not in err


def test_seeds_below_zero_are_refused_by_evaluate(tmp_path, capsys):
    assert main(["evaluate", str(tmp_path), "--seed", "-1"]) == 2
    assert "--seed must be >= 0" in _err(capsys)


def test_a_reference_file_that_is_not_utf8_is_one_line(tmp_path, capsys):
    ref = tmp_path / "ref.json"
    ref.write_bytes(b'{"label": "\xff"}')
    path = tmp_path / "d.toml"
    path.write_text(CARTPOLE.replace(str(shipped_path("cartpole").with_name("cartpole-reference.json")), str(ref)),
                    encoding="utf-8")
    assert main(["domains", "--check", str(path)]) == 2
    assert "not UTF-8 text" in _err(capsys)


def test_an_included_file_is_checked_too_and_includes_resolve_next_to_the_file(tmp_path, capsys, monkeypatch):
    """#include'd files are checked as the including file is (a bad one would abort clingo); a
    relative include resolves next to the including file, from any working folder."""
    sub = tmp_path / "sub"
    sub.mkdir()
    (sub / "part.lp").write_text("% Grad ° im Kommentar\n", encoding="utf-8")
    main_lp = sub / "main.lp"
    main_lp.write_text('% ° \n#include "part.lp".\n' + (GOLDEN / "fig3.lp").read_text(encoding="utf-8"),
                       encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    assert main(["plan", "--facts", str(main_lp), *PLAN]) == 0
    (sub / "part.lp").write_text("a :- \u00e9.\n", encoding="utf-8")
    capsys.readouterr()
    assert main(["plan", "--facts", str(main_lp), *PLAN]) == 2
    assert "part.lp:1" in _err(capsys)


def test_a_forged_source_run_is_not_trusted_by_the_new_runs_trust(tmp_path, capsys):
    """--trust is for the new run's description: an --init-from folder stays data."""
    import hashlib

    from qreason.checkpoint import ALLOWED, CHECKPOINT
    from qreason.safestate import load_state, save_state

    desc = tmp_path / "mine.toml"
    desc.write_text(CARTPOLE.replace('name = "cartpole"', 'name = "mine"'), encoding="utf-8")
    run = tmp_path / "run"
    assert main(["train", "--domain", str(desc), "--episodes", "4", "--out", str(run), "--no-progress"]) == 0
    marker = tmp_path / "ran"
    copy = run / "domain.toml"
    text = copy.read_text(encoding="utf-8").replace(
        'factory = "sim.plant:CartPolePlant"', f'factory = "os:system"\nkwargs = {{ command = "touch {marker}" }}')
    copy.write_text(text, encoding="utf-8")
    data = load_state(run / CHECKPOINT, kind="checkpoint", allowed=ALLOWED)
    data["meta"]["domain_sha256"] = hashlib.sha256(text.encode("utf-8")).hexdigest()
    save_state(run / CHECKPOINT, data, kind="checkpoint", allowed=ALLOWED)
    capsys.readouterr()
    code = main(["train", "--domain", str(desc), "--trust", "--init-from", str(run), "--episodes", "1",
                 "--out", str(tmp_path / "t"), "--no-progress"])
    assert not marker.exists()
    assert code in (0, 2)


def test_overwrite_keeps_the_old_run_when_the_new_plant_cannot_be_built(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", "--episodes", "4", "--out", str(run), "--no-progress"]) == 0
    bad = tmp_path / "bad.toml"
    bad.write_text(CARTPOLE.replace('factory = "sim.plant:CartPolePlant"', 'gymnasium = "NoSuchEnv-v0"')
                   .replace('render = "sim.plant:render_cartpole"', ""), encoding="utf-8")
    capsys.readouterr()
    assert main(["train", "--domain", str(bad), "--episodes", "4", "--out", str(run), "--overwrite",
                 "--no-progress"]) == 2
    assert "NoSuchEnv-v0" in _err(capsys)
    assert (run / "summary.json").is_file() and (run / "model.txt").is_file()


def test_the_experimentation_check_uses_the_descriptions_setting(tmp_path, capsys):
    path = tmp_path / "d.toml"
    path.write_text(CARTPOLE + "\n[learner]\nexperimentation = 1\n", encoding="utf-8")
    assert main(["train", "--domain", str(path), "--episodes", "2", "--out", str(tmp_path / "r"),
                 "--no-progress"]) == 0
