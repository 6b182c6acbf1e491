"""Any qreason task as a gymnasium environment, so that a baseline learns exactly what qreason learns.

:class:`TaskEnv` steps the task's own plant (the one :class:`~qreason.learner.Learner` steps):
observations are the domain's variables in column order, the action is every control scaled to
``[-1, 1]`` (``-1`` the lower limit, ``+1`` the upper), the reward is the plant's step reward, an
episode terminates when the plant says so (a fail state: off the track) and is truncated after the
task's ``episode_steps``. Each finished episode is recorded as qreason records its own
(:class:`EpisodeScore`): the episode reward by :meth:`~qreason.task.Task.episode_reward` (the
steps a terminated episode lost scored as the task says) and success by
:meth:`~qreason.task.Task.success` on the plant's true states.

>>> # env = TaskEnv(get_task("cartpole-track"), seed=0)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from qreason.task import Plant, Task, terminated, true_observation

__all__ = ["EpisodeScore", "TaskEnv"]


@dataclass(frozen=True)
class EpisodeScore:
    """One finished episode as qreason scores it.

    :param reward: the task's episode reward.
    :param success: whether the task's success criterion held (on the true states).
    :param steps: the steps played.
    :param terminated: whether the plant ended it early.
    """

    reward: float
    success: bool
    steps: int
    terminated: bool


class TaskEnv(gym.Env):
    """The task's plant as a gymnasium ``Env`` (see the module docstring).

    :param task: the task (its plant is built once, here).
    :param seed: seeds the generator the plant's resets draw from (the plant's own noise, starts).
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, task: Task, seed: int = 0) -> None:
        super().__init__()
        self.task = task
        self.plant: Plant = task.make_plant()
        domain = task.domain
        self._low = np.array([c.low for c in domain.controls], dtype=float)
        self._high = np.array([c.high for c in domain.controls], dtype=float)
        k = len(domain.names)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(k,), dtype=np.float64)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(len(domain.controls),), dtype=np.float32)
        self._rng = np.random.default_rng(seed)
        self.scores: list[EpisodeScore] = []
        self._rewards: list[float] = []
        self._states: list[np.ndarray] = []
        self._steps = 0

    def _measured(self, obs: np.ndarray) -> np.ndarray:
        truth = true_observation(self.plant)
        return obs if truth is None else truth

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        """Start an episode from the plant's reset (``seed`` re-seeds the reset generator)."""
        super().reset(seed=seed)
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        obs = np.asarray(self.plant.reset(self._rng), dtype=float)
        self._rewards, self._steps = [], 0
        self._states = [self._measured(obs).copy()]
        return obs, {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Apply the scaled action for one control period."""
        a = np.clip(np.asarray(action, dtype=float).reshape(-1), -1.0, 1.0)
        controls = self._low + (a + 1.0) * 0.5 * (self._high - self._low)
        obs, reward = self.plant.step(controls)
        obs = np.asarray(obs, dtype=float)
        self._steps += 1
        self._rewards.append(float(reward))
        self._states.append(self._measured(obs).copy())
        ended = terminated(self.plant)
        truncated = not ended and self._steps >= self.task.episode_steps
        if ended or truncated:
            states = np.array(self._states)
            self.scores.append(EpisodeScore(self.task.episode_reward(np.array(self._rewards), ended),
                                            bool(self.task.success(states, ended)), self._steps, ended))
        return obs, float(reward), ended, truncated, {}
