"""The plain records: settings checked on construction, and every time default in the domain's own time."""

from __future__ import annotations

import math

import pytest

from qreason.defaults import MAX_TIME_STEPS, STUCK_STEPS
from qreason.errors import InputError
from qreason.records import ExecutionSettings, LearnerSettings


@pytest.mark.parametrize("dt_s", [0.02, 0.05, 1.0])
def test_open_times_are_counted_in_control_periods(dt_s):
    resolved = ExecutionSettings().resolved(dt_s)
    assert resolved.stuck_s == pytest.approx(STUCK_STEPS * dt_s)
    assert resolved.max_time_s == pytest.approx(MAX_TIME_STEPS * dt_s)
    assert round(resolved.stuck_s / dt_s) == STUCK_STEPS  # 100 steps whatever the step is


def test_the_cartpole_keeps_its_seconds():
    resolved = ExecutionSettings().resolved(0.02)
    assert resolved.stuck_s == 2.0 and resolved.max_time_s == 20.0  # exactly what they were in seconds


def test_times_given_stay_and_bad_ones_are_refused():
    given = ExecutionSettings(stuck_s=3.0, max_time_s=7.0).resolved(1.0)
    assert (given.stuck_s, given.max_time_s) == (3.0, 7.0)
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(InputError, match="stuck_s"):
            ExecutionSettings(stuck_s=bad)
    with pytest.raises(InputError, match="plan choice"):
        ExecutionSettings(plan_choice="best")
    with pytest.raises(InputError, match="depth"):
        ExecutionSettings(depth=0)
    with pytest.raises(InputError, match="transitions"):
        LearnerSettings(transitions="some")


def test_a_plant_whose_step_is_one_uses_step_scaled_defaults():
    import dataclasses

    import numpy as np

    from qreason.domains import get_task
    from qreason.episode import PlannedEpisode
    from qreason.learner import Learner
    from qreason.model import QualitativeModel
    from qreason.statespace import StateSpace

    task = get_task("cartpole")
    slow = dataclasses.replace(task, domain=dataclasses.replace(task.domain, dt_s=1.0))
    space = StateSpace.from_domain(slow.domain)
    episode = PlannedEpisode(slow, space, QualitativeModel(regions=[]), None, None,  # type: ignore[arg-type]
                             ExecutionSettings(), np.random.default_rng(0))
    assert episode.stuck_steps == STUCK_STEPS
    assert Learner(slow).execution.max_time_s == MAX_TIME_STEPS * 1.0
