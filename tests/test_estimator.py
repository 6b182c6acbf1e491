"""The state estimator for noisy sensors (qreason.estimator): on a known noisy signal, across a wrap, through
the learner, the exported controller and a description; no noise, no estimator."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qreason.domains import get_task
from qreason.errors import InputError
from qreason.estimator import ChainFilter, EstimatingPlant, StateEstimator
from qreason.learner import Learner, LearnerSettings

DT = 0.02
NOISE = {"theta": math.radians(1.0), "theta_dot": 0.05}
NOISY_PLANT = {"observation_noise_rad": math.radians(1.0), "observation_noise_rad_s": 0.05}


def _known_signal(steps: int = 600) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A swing p = 0.8 sin(2 t): position, velocity and acceleration, exactly."""
    t = np.arange(steps) * DT
    return 0.8 * np.sin(2 * t), 1.6 * np.cos(2 * t), -3.2 * np.sin(2 * t)


def test_the_filter_on_a_known_noisy_signal_beats_the_readings_and_finds_the_acceleration():
    p, v, a = _known_signal()
    rng = np.random.default_rng(0)
    zp, zv = p + rng.normal(0, NOISE["theta"], p.size), v + rng.normal(0, NOISE["theta_dot"], v.size)
    f = ChainFilter(DT, NOISE["theta"], NOISE["theta_dot"])
    est = np.array([f.reset([zp[0], zv[0]])] + [f.update([x, y]) for x, y in zip(zp[1:], zv[1:], strict=True)])
    settled = slice(100, None)
    assert np.std(est[settled, 0] - p[settled]) < 0.4 * NOISE["theta"]  # the position: well under the noise
    assert np.std(est[settled, 1] - v[settled]) < NOISE["theta_dot"]
    assert np.std(est[settled, 2] - a[settled]) < 2.0  # the readings: ~3.5 differenced once, ~110 twice
    with pytest.raises(InputError, match="positive"):
        ChainFilter(DT, 0.0, 0.05)


def test_a_reading_across_the_range_wraps_and_a_bounded_position_stays_in_its_range():
    f = ChainFilter(DT, 0.01, 0.05, low=-math.pi, span=2 * math.pi)
    f.reset([math.pi - 0.01, 1.0])
    x = f.update([-math.pi + 0.01, 1.0])  # moved 0.02 rad forward across the wrap
    assert f.circular and -math.pi <= x[0] < -math.pi + 0.05
    wall = ChainFilter(DT, 0.05, None, low=-1.0, span=2.0)
    wall.reset([0.99])
    for _ in range(20):
        x = wall.update([1.0])
    assert not wall.circular and x[0] <= 1.0


def test_the_estimating_plant_measures_the_truth_and_keeps_the_readings():
    task = get_task("cartpole", NOISY_PLANT)
    estimator = StateEstimator.for_task(task, NOISE, [])
    assert estimator.filters == []  # no chain given: nothing filtered
    from qreason.experiment import chains_of

    plant = EstimatingPlant(task.make_plant(), StateEstimator.for_task(task, NOISE, chains_of(task, {})))
    first = plant.reset(np.random.default_rng(1))
    est, _ = plant.step(np.array([10.0]))
    assert len(plant.readings) == 2 and not np.array_equal(est, plant.readings[-1])
    assert not np.array_equal(plant.true_observation, plant.readings[-1]) and first.shape == (2,)
    with pytest.raises(InputError, match="not a variable"):
        StateEstimator.for_task(task, {"x": 0.1}, [])


def _learn(noise: dict, episodes: int, seed: int = 100) -> Learner:
    learner = Learner(get_task("cartpole", NOISY_PLANT), LearnerSettings(seed=seed, sensor_noise=noise))
    for _ in range(episodes):
        learner.run_episode()
    return learner


def test_with_the_estimator_a_run_on_noisy_sensors_balances_without_it_not():
    filtered = _learn(NOISE, 6)
    assert all(s.balanced for s in filtered.summaries[3:])
    boundaries = filtered.model.to_text().splitlines()[0]
    assert "-9" in boundaries or "-8" in boundaries  # the Q+ region starts near -90 deg
    trace = filtered.traces[-1]
    assert trace.readings is not None and trace.readings.shape == trace.observations.shape
    raw = _learn({}, 6)
    assert not any(s.balanced for s in raw.summaries) and raw.traces[-1].readings is None


def test_the_exported_controller_filters_as_training_did(tmp_path):
    from qreason.controller import Controller

    learner = _learn(NOISE, 5)
    controller = Controller.from_learner(learner, {"domain": "cartpole"})
    controller = Controller.load(controller.save(tmp_path / "c.npz"))
    result, trace = controller.run_episode(rng=np.random.default_rng(7))
    assert result.success
    plant = get_task("cartpole", NOISY_PLANT).make_plant()  # stepped by hand through act()
    obs = plant.reset(np.random.default_rng(7))
    controller.reset()
    balanced = []
    for _ in range(300):
        obs, _ = plant.step(controller.act(obs))
        balanced.append(abs(plant.true_observation[0]) < math.radians(10))
    assert all(balanced[-100:])


def test_sensor_noise_from_a_description(tmp_path):
    from qreason.description import domain_settings
    from qreason.domains import description_path

    text = description_path("cartpole")[0].read_text()
    text += '\n[learner]\nsensor_noise = { theta = 0.0175, theta_dot = 0.05 }\n'
    path = tmp_path / "noisy.toml"
    path.write_text(text)
    task = get_task(path)
    assert domain_settings(task, LearnerSettings()).sensor_noise == (("theta", 0.0175), ("theta_dot", 0.05))
    path.write_text(text.replace("theta_dot = 0.05 }", 'theta_dot = "a lot" }'))
    with pytest.raises(InputError, match="sensor_noise: expected a table of numbers"):
        get_task(path)


def test_the_shipped_rig_tells_the_learner_its_noise_and_delay():
    from qreason.description import domain_settings

    task = get_task("cartpole-rig")
    settings = domain_settings(task, LearnerSettings())
    assert dict(settings.sensor_noise) == pytest.approx({"theta": math.radians(1.0), "theta_dot": 0.05})
    assert settings.execution.delay_steps == 1 and settings.switch_margin == 0.05
    params = task.make_plant().pole.params
    assert (params.observation_noise_rad, params.action_delay_steps, params.force_noise_n) == \
        (pytest.approx(math.radians(1.0)), 1, 20.0)


def test_noise_on_a_velocity_without_its_position_is_refused():
    from qreason.experiment import chains_of

    task = get_task("cartpole")
    with pytest.raises(InputError, match="theta_dot without its position"):
        StateEstimator.for_task(task, {"theta_dot": 0.05}, chains_of(task, {}))


def test_a_wild_prediction_does_not_make_a_bounded_position_circular():
    f = ChainFilter(DT, 0.01, None, low=-1.0, span=2.0)
    f.reset([0.0])
    for x in (0.3, 0.6, 0.9, 0.95):  # fast, then stopping at the wall: the prediction overshoots the range
        f.update([x])
    f.update([0.95])
    assert not f.circular


@pytest.mark.parametrize("velocity_noise", [0.05, None])
def test_the_written_out_update_is_the_kalman_update_in_matrix_form(velocity_noise):
    """x <- F x + K (z - H F x): the control loop's float arithmetic against the filter's own matrices."""
    f = ChainFilter(DT, 0.02, velocity_noise, low=-math.pi, span=2 * math.pi, circular=True)
    rng = np.random.default_rng(3)
    m = 2 if velocity_noise is not None else 1
    x = f.reset(list(rng.normal(0, 0.5, m)))
    for _ in range(200):
        z = rng.normal(0, 0.5, m) + (3.0 if rng.random() < 0.1 else 0.0)  # now and then across the wrap
        prior = f.F @ x
        y = z - f.H @ prior
        y[0] = (y[0] + math.pi) % (2 * math.pi) - math.pi
        expected = prior + f.K @ y
        expected[0] = -math.pi + (expected[0] + math.pi) % (2 * math.pi)
        x = f.update(list(z))
        np.testing.assert_allclose(x, expected, rtol=1e-12, atol=1e-12)
