"""Any gymnasium environment with a ``Box`` action space as a :class:`qreason.task.Plant`.

Two layers:

- :class:`DomainEnv` is a gymnasium ``ObservationWrapper``: its observations are the domain's
  variables, each computed from the wrapped environment's observation by the description's
  expression (``theta = atan2(obs[1], obs[0])``). It is a gymnasium environment in its own right
  and passes gymnasium's ``check_env``.
- :class:`GymPlant` steps a :class:`DomainEnv` the way the learner steps any plant. Every reset
  is seeded from the learner's random generator, so a run is reproducible from its seed and a
  resumed run continues identically. When the environment terminates or truncates before the
  learner's episode is over, the plant stays where it ended and every further step returns
  reward 0 (the environment's own return is then the sum of the step rewards, as it defines
  it). Rewards are recorded for the comparison tables, never used for learning.

>>> import gymnasium as gym
>>> from qreason.domains import get_task
>>> task = get_task("pendulum")
>>> plant = task.make_plant()
>>> obs = plant.reset(np.random.default_rng(0))
>>> obs.shape
(2,)
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from qreason.domain import Domain
from qreason.errors import InputError
from qreason.expression import Expression, observe_all
from qreason.task import Plant

__all__ = ["make_env", "DomainEnv", "GymPlant", "ObservedPlant"]

log = logging.getLogger(__name__)


def make_env(env_id: str, episode_steps: int, **kwargs: Any) -> gym.Env:
    """``gymnasium.make(env_id)`` with a time limit of at least ``episode_steps``.

    :param env_id: the gymnasium id (``Pendulum-v1``, ``module:Env-v0``).
    :param episode_steps: the learner's episode length.
    :param kwargs: the environment's keyword arguments.
    :raises InputError: an unknown id, bad arguments, or an action space that is not a ``Box``.
    """
    try:
        env = gym.make(env_id, max_episode_steps=episode_steps, **kwargs)
    except (gym.error.Error, TypeError, ValueError, ImportError, ModuleNotFoundError) as exc:
        raise InputError(f"plant.gymnasium: cannot make {env_id!r}: {exc}") from exc
    if not isinstance(env.action_space, spaces.Box):
        raise InputError(f"plant.gymnasium: {env_id} has a {type(env.action_space).__name__} action space; "
                         "only Box action spaces can be driven")
    return env


class DomainEnv(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """An environment whose observations are the domain's variables.

    :param env: the wrapped environment (a ``Box`` action space).
    :param domain: the domain description (variables in column order, their ranges).
    :param observe: one expression per variable over the wrapped observation ``obs``.
    :param speed_limits: variable -> bound of an unbounded variable's observation space.
    """

    def __init__(self, env: gym.Env, domain: Domain, observe: Sequence[Expression],
                 speed_limits: dict[str, float] | None = None) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, domain=domain, observe=observe, speed_limits=speed_limits)
        gym.ObservationWrapper.__init__(self, env)
        if len(observe) != len(domain.variables):
            raise InputError(f"need one observe expression per variable, got {len(observe)} for "
                             f"{len(domain.variables)}")
        size = int(np.prod(env.observation_space.shape)) if env.observation_space.shape else 0
        for expr in observe:
            beyond = [i for i in expr.indices if i >= size]
            if beyond:
                raise InputError(f"{expr.where}: obs[{beyond[0]}] is beyond the {size} values of the observation")
        self.observe = tuple(observe)
        limits = speed_limits or {}
        low = [v.low if v.low is not None else -limits.get(v.name, math.inf) for v in domain.variables]
        high = [v.high if v.high is not None else limits.get(v.name, math.inf) for v in domain.variables]
        self.observation_space = spaces.Box(np.array(low, dtype=np.float64), np.array(high, dtype=np.float64),
                                            dtype=np.float64)

    def observation(self, observation: Any) -> np.ndarray:
        """The variables' values of one wrapped observation."""
        return observe_all(self.observe, observation)


class GymPlant:
    """A gymnasium environment as a :class:`qreason.task.Plant` (see the module docstring).

    :param env: the environment (``Box`` action space, one value per domain control).
    :param domain: the domain.
    :param observe: one expression per variable; ``None``: the observation is the variables.
    :param speed_limits: bounds of unbounded variables for :class:`DomainEnv`'s space.
    """

    def __init__(self, env: gym.Env, domain: Domain, observe: Sequence[Expression] | None = None,
                 speed_limits: dict[str, float] | None = None) -> None:
        space = env.action_space
        if not isinstance(space, spaces.Box):
            raise InputError(f"plant: the action space must be a Box, got {type(space).__name__}")
        if int(np.prod(space.shape)) != len(domain.controls):
            raise InputError(f"controls: the environment takes {int(np.prod(space.shape))} action values, the "
                             f"description names {len(domain.controls)} controls")
        for c, lo, hi in zip(domain.controls, space.low.ravel(), space.high.ravel(), strict=True):
            if c.low < lo or c.high > hi:
                log.warning("control %s: limits [%g, %g] exceed the action space [%g, %g]; the action is clipped",
                            c.name, c.low, c.high, lo, hi)
        self.env = DomainEnv(env, domain, observe, speed_limits) if observe is not None else env
        self.terminated = self.truncated = False
        self.episode_return = 0.0
        self._last: np.ndarray | None = None

    @property
    def done(self) -> bool:
        """Whether the environment's episode has ended (terminated or truncated)."""
        return self.terminated or self.truncated

    def reset(self, rng: np.random.Generator) -> np.ndarray:
        """Reset the environment with a seed drawn from ``rng``; return the first observation."""
        obs, _ = self.env.reset(seed=int(rng.integers(0, 2**31 - 1)))
        self.terminated = self.truncated = False
        self.episode_return = 0.0
        self._last = np.asarray(obs, dtype=float).ravel()
        return self._last.copy()

    def step(self, controls: np.ndarray) -> tuple[np.ndarray, float]:
        """Apply the controls for one period; after the episode's end, stay there with reward 0."""
        if self._last is None:
            raise InputError("plant: reset before stepping")
        if self.done:
            return self._last.copy(), 0.0
        space = self.env.action_space
        assert isinstance(space, spaces.Box)  # checked when the adapter was made
        action = np.clip(np.asarray(controls, dtype=space.dtype).reshape(space.shape), space.low, space.high)
        obs, reward, terminated, truncated, _ = self.env.step(action)
        self.terminated, self.truncated = bool(terminated), bool(truncated)
        self.episode_return += float(reward)
        self._last = np.asarray(obs, dtype=float).ravel()
        return self._last.copy(), float(reward)

    def close(self) -> None:
        """Close the environment."""
        self.env.close()


class ObservedPlant:
    """Any :class:`Plant` with its observations mapped to the domain's variables by expressions.

    :param plant: the plant.
    :param observe: one expression per variable over the plant's observation ``obs``.
    """

    def __init__(self, plant: Plant, observe: Sequence[Expression]) -> None:
        self.plant, self.observe = plant, tuple(observe)

    def reset(self, rng: np.random.Generator) -> np.ndarray:
        """Reset the plant; return the first observation, mapped."""
        return observe_all(self.observe, self.plant.reset(rng))

    def step(self, controls: np.ndarray) -> tuple[np.ndarray, float]:
        """Step the plant; return the mapped observation and its reward."""
        obs, reward = self.plant.step(controls)
        return observe_all(self.observe, obs), reward

    @property
    def terminated(self) -> bool:
        """Whether the wrapped plant ended its episode (:func:`qreason.task.terminated`)."""
        return bool(getattr(self.plant, "terminated", False))

    def describe(self) -> Any:
        """What the wrapped plant ``describe()`` s (``{}`` when it describes nothing)."""
        describe = getattr(self.plant, "describe", None)
        return describe() if callable(describe) else {}
