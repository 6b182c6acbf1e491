"""A run folder's writes: a summary at every checkpoint, and a final write the disk refuses never
leaves a folder that looks finished."""

from __future__ import annotations

import errno
import json
import os

from qreason.cli import main


def _summary(run):
    return json.loads((run / "summary.json").read_text(encoding="utf-8"))


def test_an_interrupted_run_has_a_summary_of_every_episode_so_far(tmp_path, monkeypatch):
    """Stopped after its 3rd episode (the final write never happens): summary.json says so."""
    from qreason import runfolder

    def stopped(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(runfolder, "write_run", stopped)
    run = tmp_path / "run"
    assert main(["train", "--episodes", "3", "--out", str(run), "--no-progress"]) == 130
    summary = _summary(run)
    assert summary["complete"] is False and summary["episodes"] == 3 and len(summary["episode_rewards"]) == 3


def test_a_full_disk_at_the_final_write_is_one_line_and_the_folder_never_looks_finished(tmp_path, capsys,
                                                                                        monkeypatch):
    from qreason import io

    real = os.replace

    def full(src, dst):
        if str(dst).endswith("learning_curve.png"):
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(src, dst)

    monkeypatch.setattr(io.os, "replace", full)
    run = tmp_path / "run"
    assert main(["train", "--episodes", "3", "--out", str(run), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "learning_curve.png: No space left on device" in err, err
    assert _summary(run)["complete"] is False
    assert not list(run.glob(".learning_curve*"))  # no temporary file left
    monkeypatch.setattr(io.os, "replace", real)
    # space freed: resume finishes the run from its checkpoint without running an episode again
    assert main(["train", "--resume", str(run), "--no-progress"]) == 0
    summary = _summary(run)
    assert summary["complete"] is True and summary["episodes"] == 3 and (run / "learning_curve.png").is_file()


def test_explain_on_a_folder_without_a_checkpoint_does_not_name_resume(tmp_path, capsys):
    assert main(["explain", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--resume" not in err and "explain takes such a folder" in err, err
