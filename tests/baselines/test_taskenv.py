"""Any task as a gymnasium environment (the baselines on any domain) and DDPG on it."""

from __future__ import annotations

import numpy as np
import pytest

from qreason.baselines.taskenv import TaskEnv
from qreason.domains import get_task


def test_an_episode_off_the_track_terminates_and_scores_its_lost_steps():
    task = get_task("cartpole-track-short")
    env = TaskEnv(task, seed=0)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (4,) and env.action_space.shape == (1,)
    rewards, done, steps = [], False, 0
    while not done:
        obs, r, terminated, truncated, _ = env.step(np.array([1.0]))  # +100 N throughout
        rewards.append(r)
        steps += 1
        done = terminated or truncated
    assert terminated and not truncated and steps < 100 and abs(obs[2]) > 1.0
    (score,) = env.scores
    expected = (sum(rewards) + (300 - steps) * task.terminated_step_reward) / 300
    assert score.terminated and score.steps == steps and not score.success
    assert score.reward == pytest.approx(expected) and score.reward < np.mean(rewards)


def test_a_full_episode_is_truncated_and_scored_as_the_learner_scores_it():
    task = get_task("cartpole")
    env = TaskEnv(task, seed=0)
    env.reset()
    for t in range(300):
        _, _, terminated, truncated, _ = env.step(np.array([0.0]))
        assert not terminated and truncated == (t == 299)
    (score,) = env.scores
    assert score.steps == 300 and not score.terminated and not score.success
    assert score.reward == pytest.approx(-(np.pi**2))  # hanging down at rest all along



def test_the_action_is_scaled_to_the_control_limits():
    env = TaskEnv(get_task("cartpole-track"), seed=0)
    for action, sign in ((-1.0, -1), (1.0, 1)):
        env.reset()
        obs, *_ = env.step(np.array([action]))
        assert np.sign(obs[3]) == sign and abs(obs[3]) == pytest.approx(100 / 10 * 0.02, rel=0.05)  # hanging: F / M


def test_ddpg_trains_on_any_domain_for_the_episodes_asked():
    from qreason.baselines.ddpg import DDPGConfig, train_ddpg_task

    result = train_ddpg_task(get_task("cartpole-track-short"), 3, seed=0, config=DDPGConfig(learning_starts=50))
    assert len(result.episode_rewards) == 3 and len(result.balanced) == 3
    assert result.env_steps <= 900 and np.all(result.episode_rewards >= -13.83)
    again = train_ddpg_task(get_task("cartpole-track-short"), 3, seed=0, config=DDPGConfig(learning_starts=50))
    np.testing.assert_array_equal(result.episode_rewards, again.episode_rewards)  # same seed, same result
