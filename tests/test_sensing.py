"""Noisy sensors: the learner sees the readings, success and the run folder are measured on the truth."""

from __future__ import annotations

import math

import numpy as np

from qreason.domains import get_task
from qreason.learner import Learner, LearnerSettings
from qreason.runfolder import write_run


def test_success_is_measured_on_the_true_state_and_both_trajectories_are_kept(tmp_path):
    task = get_task("cartpole", {"observation_noise_rad": math.radians(1.0), "observation_noise_rad_s": 0.05,
                                 "action_delay_steps": 1})
    learner = Learner(task, LearnerSettings(seed=0))
    summaries = [learner.run_episode() for _ in range(5)]
    for trace, summary in zip(learner.traces, summaries, strict=True):
        assert trace.true_observations is not None and trace.true_observations.shape == trace.observations.shape
        assert not np.array_equal(trace.true_observations, trace.observations)
        assert summary.balanced == task.success(trace.true_observations)
    write_run(learner, tmp_path, 1.0, {"domain": "cartpole"}, figures=False)
    data = np.load(tmp_path / "trajectories.npz")
    assert data["true_observations"].shape == data["observations"].shape
    plain = Learner(get_task("cartpole"), LearnerSettings(seed=0))
    plain.run_episode()
    assert plain.traces[0].true_observations is None  # a noise-free plant: the observations are the truth
    write_run(plain, tmp_path / "plain", 1.0, {"domain": "cartpole"}, figures=False)
    assert "true_observations" not in np.load(tmp_path / "plain" / "trajectories.npz").files
