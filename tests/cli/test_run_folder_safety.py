"""What a run folder protects against (issue 17): overwriting, two writers, resume with other settings,
a moved folder, an edited description."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

from qreason.cli import main
from qreason.domains import shipped_path


def _err(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    return err


def test_an_existing_run_is_never_overwritten_silently(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--episodes", "4", "--out", str(out), "--no-progress"]) == 0
    (out / "transfer.json").write_text("{}")  # what an older run of another kind left
    before = (out / "summary.json").read_text()
    assert main(["train", "--episodes", "4", "--seed", "1", "--out", str(out), "--no-progress"]) == 2
    assert "already holds a run" in _err(capsys) and (out / "summary.json").read_text() == before
    (out / "notes.txt").write_text("mine")
    assert main(["train", "--episodes", "4", "--seed", "1", "--out", str(out), "--overwrite", "--no-progress"]) == 0
    assert json.loads((out / "summary.json").read_text())["seed"] == 1
    assert not (out / "transfer.json").exists()  # the old run's files went first
    assert (out / "notes.txt").read_text() == "mine"  # what is not a run file stays


def test_two_processes_never_write_one_folder(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (out / ".qreason.lock").write_text(f"{holder.pid}\n")  # a live writer
        assert main(["train", "--episodes", "4", "--out", str(out), "--no-progress"]) == 2
        assert f"pid {holder.pid}" in _err(capsys) and not (out / "summary.json").exists()
    finally:
        holder.kill()
        holder.wait()
    # its process gone (stopped by kill -9): the stale lock is taken over, and released at the end
    assert main(["train", "--episodes", "4", "--out", str(out), "--no-progress"]) == 0
    assert not (out / ".qreason.lock").exists()


def test_resume_refuses_options_that_would_change_the_run(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--episodes", "4", "--out", str(out), "--no-progress"]) == 0
    for extra in (["--depth", "-5"], ["--seed", "3"], ["--plant", "pole_length_m=2"], ["--hold", "bang-bang"],
                  ["--domain", "pendulum"]):
        assert main(["train", "--resume", str(out), *extra, "--no-progress"]) == 2
        err = _err(capsys)
        assert extra[0] in err and "own settings" in err, err
    assert main(["train", "--resume", str(out), "--episodes", "5", "--no-progress"]) == 0


def test_a_moved_run_resumes_and_explains_from_its_own_description(tmp_path, capsys):
    desc = tmp_path / "mine.toml"
    desc.write_text(shipped_path("cartpole").read_text().replace('name = "cartpole"', 'name = "mine"')
                    .replace('file = "cartpole-reference.json"', f'file = "{shipped_path("cartpole").parent}/'
                             'cartpole-reference.json"'))
    out = tmp_path / "a" / "run"
    whole = tmp_path / "whole"
    assert main(["train", "--domain", str(desc), "--episodes", "5", "--out", str(whole), "--no-progress"]) == 0
    assert main(["train", "--domain", str(desc), "--episodes", "4", "--out", str(out), "--no-progress"]) == 0
    assert (out / "domain.toml").read_text() == desc.read_text()
    moved = tmp_path / "b" / "run"
    shutil.move(str(out.parent), str(tmp_path / "b"))
    desc.write_text(desc.read_text().replace("episode_steps = 300", "episode_steps = 200"))  # edited since
    assert main(["train", "--resume", str(moved), "--episodes", "5", "--no-progress"]) == 0
    assert (json.loads((moved / "summary.json").read_text())["episode_rewards"]
            == json.loads((whole / "summary.json").read_text())["episode_rewards"])  # the run's own copy
    assert main(["explain", str(moved)]) == 0
    capsys.readouterr()
    (moved / "domain.toml").write_text((moved / "domain.toml").read_text() + "\n# edited\n")
    assert main(["train", "--resume", str(moved), "--episodes", "6", "--no-progress"]) == 2
    assert "was edited after the run started" in _err(capsys)


def test_a_facts_file_with_a_script_is_refused_and_runs_nothing(tmp_path, capsys):
    marker = tmp_path / "ran"
    for language, body in (("python", f'open("{marker}", "w").write("x")'),
                           ("lua", f'io.open("{marker}", "w"):write("x")')):
        facts = tmp_path / f"evil-{language}.lp"
        facts.write_text(f"#script ({language})\n{body}\n#end.\nstate(\"a\").\n")
        assert main(["plan", "--facts", str(facts), "--from", "a", "--to", "a", "--depth", "2"]) == 2
        assert "a #script block; scripts in facts and rules are never run" in _err(capsys)
    assert not marker.exists()
