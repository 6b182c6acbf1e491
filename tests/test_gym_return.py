"""Gymnasium's return (the sum of its rewards) beside the episode mean, for every gymnasium domain."""

from __future__ import annotations

import json

import numpy as np

from qreason.cli import main


def test_a_gymnasium_run_records_the_return_of_every_episode(tmp_path, capsys):
    run = tmp_path / "pend"
    assert main(["train", "--domain", "pendulum", "--episodes", "4", "--out", str(run), "--no-progress"]) == 0
    assert "gymnasium return of the second half" in capsys.readouterr().out
    summary = json.loads((run / "summary.json").read_text(encoding="utf-8"))
    with np.load(run / "trajectories.npz") as data:
        sums = [float(np.nansum(r[:n])) for r, n in zip(data["rewards"], data["steps"], strict=True)]
    assert summary["gym_returns"] is not None and len(summary["gym_returns"]) == 4
    assert np.allclose(summary["gym_returns"], sums)
    assert all(r < 0 for r in summary["gym_returns"])  # Pendulum-v1's rewards are costs


def test_another_plant_has_no_gymnasium_return(tmp_path, capsys):
    run = tmp_path / "cp"
    assert main(["train", "--episodes", "3", "--out", str(run), "--no-progress"]) == 0
    assert "gymnasium return" not in capsys.readouterr().out
    assert json.loads((run / "summary.json").read_text(encoding="utf-8"))["gym_returns"] is None
