"""The cart-pole as a plant and an environment on a finite track: the fail state, the full state, the worst reward."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from sim.cartpole import CartPole, CartPoleParams
from sim.plant import CartPolePlant, params_from


def test_without_a_track_nothing_changes():
    rng = np.random.default_rng(0)
    plant, pole = CartPolePlant(), CartPole()
    obs = plant.reset(rng)
    assert np.array_equal(obs, pole.reset()[2:])
    for force in (100.0, -30.0, 100.0) * 50:
        theta, theta_dot, reward = pole.step(force)
        nxt, r = plant.step(np.array([force]))
        assert np.array_equal(nxt, [theta, theta_dot]) and r == reward and not plant.terminated
    assert abs(plant.pole.state[0]) > 1.0  # the cart went far: no end without a track
    assert "terminated_step_reward" not in plant.describe()


def test_leaving_the_track_ends_the_episode_at_that_step():
    plant = CartPolePlant(track_half_length_m=0.5, full_state=True)
    obs = plant.reset(np.random.default_rng(0))
    assert obs.shape == (4,) and obs[2] == 0.0 and obs[3] == 0.0
    steps = 0
    while not plant.terminated:
        obs, _ = plant.step(np.array([100.0]))
        steps += 1
        assert steps < 300
    assert abs(obs[2]) > 0.5 and np.array_equal(obs, plant.pole.state[[2, 3, 0, 1]])
    before = CartPole(plant.pole.params)
    before.reset()
    for _ in range(steps - 1):
        before.step(100.0)
    assert abs(before.state[0]) <= 0.5  # the step before was still on the track
    plant.reset(np.random.default_rng(0))
    assert not plant.terminated
    assert plant.describe()["terminated_step_reward"] == pytest.approx(-(math.pi**2 + 0.1 * (2 * math.pi) ** 2))


def test_the_worst_step_reward_bounds_every_state():
    params = CartPoleParams()
    assert params.worst_step_reward == pytest.approx(-13.8175, abs=1e-4)
    theta = np.linspace(-math.pi, math.pi, 101)
    theta_dot = np.linspace(-params.max_speed_rad_s, params.max_speed_rad_s, 101)
    t, w = np.meshgrid(theta, theta_dot)
    assert np.min(-(t**2 + 0.1 * w**2)) >= params.worst_step_reward - 1e-12


def test_bad_tracks_and_fields_are_refused():
    for bad in (0.0, -1.0, math.inf):
        with pytest.raises(ValueError, match="track_half_length_m"):
            CartPoleParams(track_half_length_m=bad)
    assert params_from(track_half_length_m=2).track_half_length_m == 2.0
    with pytest.raises(TypeError, match="full_state"):
        CartPolePlant(full_state="yes")  # type: ignore[arg-type]


def test_the_environment_terminates_off_the_track_and_reports_the_full_state():
    env = gym.make("sim:CartPoleSwingUp-v0", params=CartPoleParams(track_half_length_m=0.5), full_state=True)
    obs, info = env.reset(seed=0)
    assert obs.shape == (4,) and env.observation_space.contains(obs)
    terminated = truncated = False
    steps = 0
    while not (terminated or truncated):
        obs, _, terminated, truncated, info = env.step(np.array([100.0], dtype=np.float32))
        steps += 1
    assert terminated and not truncated and steps < 300
    assert abs(info["state"][0]) > 0.5 and obs[2] == info["state"][0]
    plain = gym.make("sim:CartPoleSwingUp-v0")
    plain.reset(seed=0)
    ends = [plain.step(np.array([100.0], dtype=np.float32))[2:4] for _ in range(300)]
    assert not any(t for t, _ in ends) and ends[-1][1]  # the paper's plant never terminates, truncates at 300


def _run(plant: CartPolePlant, forces, seed: int = 3):
    obs = [plant.reset(np.random.default_rng(seed))]
    truths, states, rewards = [plant.true_observation], [plant.pole.state.copy()], []
    for f in forces:
        o, r = plant.step(np.array([f]))
        obs.append(o)
        truths.append(plant.true_observation)
        states.append(plant.pole.state.copy())
        rewards.append(r)
    return np.array(obs), truths, np.array(states), np.array(rewards)


FORCES = list(np.random.default_rng(9).uniform(-100, 100, 120))


def test_observation_noise_changes_the_observations_only():
    obs, truths, states, rewards = _run(CartPolePlant(), FORCES)
    assert all(t is None for t in truths)  # a noise-free plant observes the truth
    noisy, n_truths, n_states, n_rewards = _run(
        CartPolePlant(observation_noise_rad=math.radians(1), observation_noise_rad_s=0.05), FORCES)
    assert np.array_equal(states, n_states) and np.array_equal(rewards, n_rewards)  # the truth is untouched
    np.testing.assert_array_equal(np.array(n_truths), obs)  # and reported beside the readings
    err = noisy - obs
    err[:, 0] = (err[:, 0] + math.pi) % (2 * math.pi) - math.pi
    assert 0.5 < np.std(err[:, 0]) / math.radians(1) < 1.5 and 0.5 < np.std(err[:, 1]) / 0.05 < 1.5
    assert np.all(np.abs(noisy[:, 0]) <= math.pi)  # the reading is an angle again
    again, *_ = _run(CartPolePlant(observation_noise_rad=math.radians(1), observation_noise_rad_s=0.05), FORCES)
    np.testing.assert_array_equal(again, noisy)  # seeded from the episode's generator


def test_an_action_delay_applies_each_force_that_many_steps_later():
    _, _, states, _ = _run(CartPolePlant(), [0.0, 0.0, *FORCES[:-2]])
    _, _, delayed, _ = _run(CartPolePlant(action_delay_steps=2), FORCES)
    np.testing.assert_array_equal(delayed, states)
    with pytest.raises(ValueError, match="action_delay_steps"):
        CartPoleParams(action_delay_steps=1.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="finite"):
        CartPolePlant(action_delay_steps=3).step(np.array([math.nan]))  # refused when given, not when it acts


def test_the_environment_takes_the_same_imperfections():
    params = CartPoleParams(observation_noise_rad=math.radians(1), action_delay_steps=1)
    env = gym.make("sim:CartPoleSwingUp-v0", params=params)
    plain = gym.make("sim:CartPoleSwingUp-v0")
    obs, info = env.reset(seed=1)
    plain.reset(seed=1)
    plain_states = [plain.step(np.array([f], dtype=np.float32))[4]["state"] for f in [0.0, *FORCES[:20]]]
    states, readings = [], []
    for f in FORCES[:21]:
        obs, _, _, _, info = env.step(np.array([f], dtype=np.float32))
        states.append(info["state"])
        readings.append(obs[0] - info["state"][2])
    np.testing.assert_allclose(np.array(states), np.array(plain_states), atol=1e-9)  # forces one step late
    assert np.std(readings) > 0.3 * math.radians(1)
