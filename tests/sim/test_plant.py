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
