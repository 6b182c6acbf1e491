"""Actuator delay (qreason.delay): the controls applied, the state predicted through the controls in flight,
and the learner told of the delay on a delayed plant."""

from __future__ import annotations

import numpy as np
import pytest

from qreason.acceleration import AccelerationField
from qreason.delay import DelayPredictor, applied_controls
from qreason.errors import InputError
from qreason.executor import Chain
from qreason.records import ExecutionSettings


def test_applied_controls_are_the_commanded_ones_later_and_neutral_before():
    commanded = np.array([[1.0, 10.0], [2.0, 20.0], [3.0, 30.0]])
    assert applied_controls(commanded, 0, np.zeros(2)) is commanded
    assert applied_controls(commanded, 2, np.array([0.0, 5.0])).tolist() == [[0.0, 5.0], [0.0, 5.0], [1.0, 10.0]]
    assert applied_controls(commanded, 5, np.zeros(2)).tolist() == [[0.0, 0.0]] * 3


def _field(b0: float, b1: float, period: float | None = None) -> AccelerationField:
    low = -np.pi if period else -10.0
    return AccelerationField(low=low, bin_width=(2 * np.pi if period else 20.0) / 4, b0=(b0,) * 4, b1=(b1,) * 4,
                             counts=(100,) * 4, u_low=-1.0, u_high=1.0, period=period)


def test_the_predictor_carries_the_state_through_the_controls_in_flight():
    chain = Chain("x", "v", "a")
    dt = 0.1
    pred = DelayPredictor(2, dt, ("x", "v"), [chain], {"x": _field(0.0, 2.0)}, np.zeros(1))
    assert pred.predict(np.array([1.0, 0.5])).tolist() == pytest.approx([1.0 + 0.5 * 0.2, 0.5])  # neutral in flight
    pred.sent(np.array([1.0]))  # now in flight: 0, 1 (a = 0, then a = 2)
    x, v = 1.0 + 0.5 * dt, 0.5
    x, v = x + v * dt + 0.5 * 2.0 * dt**2, v + 2.0 * dt
    assert pred.predict(np.array([1.0, 0.5])).tolist() == pytest.approx([x, v])
    pred.sent(np.array([-1.0]))
    pred.sent(np.array([-1.0]))  # only the last two are in flight
    x, v = 0.0 + 0.0 - 0.5 * 2.0 * dt**2, -2.0 * dt
    x, v = x + v * dt - 0.5 * 2.0 * dt**2, v - 2.0 * dt
    assert pred.predict(np.array([0.0, 0.0])).tolist() == pytest.approx([x, v])


def test_a_circular_position_stays_in_its_range_and_a_variable_without_a_field_as_observed():
    chain = Chain("theta", "omega", "alpha", period=2 * np.pi)
    pred = DelayPredictor(1, 0.1, ("theta", "omega", "y"), [chain], {"theta": _field(0.0, 0.0, 2 * np.pi)},
                          np.zeros(1))
    theta, omega, y = pred.predict(np.array([np.pi - 0.05, 1.0, 7.0]))
    assert theta == pytest.approx(-np.pi + 0.05) and omega == 1.0 and y == 7.0


def test_delay_steps_must_be_a_whole_number_of_periods():
    for bad in (-1, 1.5, True):
        with pytest.raises(InputError, match="delay_steps"):
            ExecutionSettings(delay_steps=bad)


def test_induction_samples_pair_each_acceleration_with_the_control_applied():
    from qreason.domains import get_task
    from qreason.experiment import chains_of, episode_samples
    from qreason.records import EpisodeTrace

    task = get_task("cartpole")
    steps = 12
    controls = np.arange(steps, dtype=float)[:, None]
    trace = EpisodeTrace(controls, np.cumsum(np.ones((steps + 1, 2)), axis=0) * 0.01, np.zeros(steps))
    chains = chains_of(task, {})
    plain = episode_samples(task, trace, 0, chains)
    late = episode_samples(task, trace, 0, chains, delay_steps=2)
    # sample k averages the controls over its two steps: commanded k-1 and k; applied two steps later
    k = plain["step"].astype(int)
    assert plain["F"].tolist() == (k - 0.5).tolist()
    applied = np.concatenate([[0.0, 0.0], np.arange(steps - 2, dtype=float)])  # the neutral 0 before the first
    assert late["F"].tolist() == (0.5 * (applied[k - 1] + applied[k])).tolist()


def _hold_force(delay_told: int) -> float:
    from dataclasses import replace

    from qreason.domains import get_task
    from qreason.learner import Learner, LearnerSettings

    settings = LearnerSettings(seed=100)
    settings = replace(settings, execution=replace(settings.execution, delay_steps=delay_told))
    learner = Learner(get_task("cartpole", {"action_delay_steps": 2}), settings)
    summaries = [learner.run_episode() for _ in range(14)]
    balanced = [t for s, t in zip(summaries[-8:], learner.traces[-8:], strict=True) if s.balanced][-3:]
    assert len(balanced) == 3  # the hold is compared where it held
    forces = [np.abs(t.controls[t.held, 0]) for t in balanced if t.held is not None]
    return float(np.median(np.concatenate(forces)))


def test_told_of_a_two_step_delay_the_hold_settles_instead_of_ringing():
    assert _hold_force(2) < 0.5 * _hold_force(0)


@pytest.mark.parametrize("delay", [0, 2])
def test_the_delay_is_estimated_from_the_experiments(delay):
    from qreason.domains import get_task
    from qreason.experiment import estimate_delay
    from qreason.learner import Learner, LearnerSettings

    task = get_task("cartpole", {"action_delay_steps": delay, "force_noise_n": 20.0})
    learner = Learner(task, LearnerSettings(seed=7, estimate_delay=True))
    for _ in range(4):
        learner.run_episode()
    assert learner.delay_estimate == delay and learner.settings.execution.delay_steps == delay
    experiments = learner.traces[:3]
    assert estimate_delay(task, experiments, learner.chains()) == delay
    assert estimate_delay(task, experiments, learner.chains(), max_steps=0) == 0  # only 0 considered


def test_the_hold_samples_are_left_out_where_the_hold_s_control_was_applied():
    from qreason.experiment import without_hold
    from qreason.records import EpisodeTrace
    from qreason.samples import Samples

    held = np.zeros(10, dtype=bool)
    held[4:6] = True  # commanded by the hold at steps 4 and 5
    trace = EpisodeTrace(np.zeros((10, 1)), np.zeros((11, 2)), np.zeros(10), held=held)
    samples = Samples({"step": np.arange(1, 10, dtype=float), "F": np.zeros(9)})
    assert without_hold(samples, trace)["step"].tolist() == [1, 2, 3, 7, 8, 9]
    assert without_hold(samples, trace, delay_steps=2)["step"].tolist() == [1, 2, 3, 4, 5, 9]  # applied at 6, 7


def test_a_transfer_abstracts_the_source_s_episodes_with_the_source_s_delay():
    from dataclasses import replace

    from qreason.domains import get_task
    from qreason.learner import Learner, LearnerSettings
    from qreason.transfer import transfer_learner

    settings = LearnerSettings(seed=3)
    settings = replace(settings, execution=replace(settings.execution, delay_steps=1))
    source = Learner(get_task("cartpole", {"action_delay_steps": 1}), settings)
    for _ in range(4):
        source.run_episode()
    meta = {"domain": "cartpole", "plant": {"action_delay_steps": 1}, "episodes": 4}
    target = transfer_learner(meta, source.state(), get_task("cartpole"), LearnerSettings(seed=3), "source")
    assert target.prior_delay_steps == 1 and target.settings.execution.delay_steps == 0
    from qreason.abstraction import abstract_trace
    from qreason.transitions import TransitionTable

    controls = list(target.task.domain.controls)
    by_delay = {}
    for d in (0, 1):
        table = TransitionTable()
        for trace in source.traces:
            table.add_steps(abstract_trace(target.space, trace.observations, 0.02,
                                           applied_controls(trace.controls, d, np.zeros(1)), controls))
        by_delay[d] = table.observed
    assert by_delay[0] != by_delay[1]
    assert target.transitions.observed == by_delay[1]  # the actions the source's plant applied
