"""A learning task: a domain description, the plant it runs on, and the settings of the loop.

The core learns from a :class:`Task` alone. The :class:`Plant` is anything that can be reset
and stepped (a simulator, a gymnasium environment through an adapter); its reward is recorded
as the performance measure and never used for learning.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from qreason.defaults import EXPERIMENT_HOLD_S
from qreason.domain import Domain
from qreason.errors import InputError
from qreason.goal import region_rows
from qreason.samples import wrap

__all__ = ["Plant", "Task", "terminated", "true_observation", "TERMINATIONS"]

#: What a terminated episode is: a ``failure`` (a fail state) or a ``success`` (the goal reached).
TERMINATIONS = ("failure", "success")


def terminated(plant: object) -> bool:
    """Whether the plant's episode has ended (its ``terminated`` attribute; a plant without one never ends)."""
    return bool(getattr(plant, "terminated", False))


def true_observation(plant: object) -> np.ndarray | None:
    """The plant's noise-free observation after its last reset or step (its ``true_observation``
    attribute), where its observations are noisy; ``None``: they are the truth."""
    truth = getattr(plant, "true_observation", None)
    return None if truth is None else np.asarray(truth, dtype=float)


class Plant(Protocol):
    """What the learner steps: observations are the domain's variables, in the domain's order.

    A plant whose observations are noisy may report the truth beside them in a
    ``true_observation`` attribute (:func:`true_observation`): rewards, success and the run
    folder's true trajectory are measured on it, and the learner never sees it.

    A plant whose episode can end early (a fail state, a goal that ends the episode: gymnasium's
    ``terminated``) has a ``terminated`` attribute that turns true after the step that ends it;
    the learner then stops the episode there (:func:`terminated`). Truncation is the learner's:
    it stops after the task's ``episode_steps``.
    """

    def reset(self, rng: np.random.Generator) -> np.ndarray:
        """Start an episode; return the first observation (one value per domain variable)."""
        ...

    def step(self, controls: np.ndarray) -> tuple[np.ndarray, float]:
        """Apply the controls (one value per domain control) for one period; return ``(obs, reward)``."""
        ...


@dataclass(frozen=True)
class Task:
    """Everything the learner needs to know of a domain.

    :param name: a short name (``cartpole``).
    :param domain: variables, derivative chains, controls, initial and goal values, ``dt_s``.
    :param make_plant: builds a fresh plant.
    :param dependents: the variables to induce (accelerations, e.g. ``theta_ddot``); each is the
        derivative of an observed velocity, differenced from it.
    :param conditional: the variables the operating regions may depend on.
    :param speed_limits: velocity -> the speed the plant saturates at (samples touching it are
        dropped from induction); absent when there is none.
    :param episode_steps: control steps per episode.
    :param experiment_hold_s: the shortest and longest hold of a random force while experimenting.
    :param hold_exit: variable -> how far from the goal value the state may stray before the
        held goal counts as lost and a new plan is made (hysteresis around the landmark band).
    :param success_steps: an episode succeeds (is *balanced*) when every one of its last
        ``success_steps`` steps lies within ``success_tolerance`` of the goal.
    :param success_tolerance: variable -> tolerance of the success criterion.
    :param measure_wrapped: variables whose distance to the goal the success criterion takes the
        short way round their range (an angle); the learner itself discovers circularity.
    :param render: draws an observation as an RGB image (for the run folder's episode strip).
    :param termination: what an episode that the plant terminates counts as: ``failure`` or
        ``success``.
    :param terminated_step_reward: the reward each step left after a termination scores, so that
        an episode ended early is measured over the task's full length (``None``: the mean over
        the steps run). Performance only, like every reward.
    """

    name: str
    domain: Domain
    make_plant: Callable[[], Plant]
    dependents: tuple[str, ...]
    conditional: tuple[str, ...]
    speed_limits: Mapping[str, float] = field(default_factory=dict)
    episode_steps: int = 300
    experiment_hold_s: tuple[float, float] = EXPERIMENT_HOLD_S
    hold_exit: Mapping[str, float] = field(default_factory=dict)
    success_steps: int = 100
    success_tolerance: Mapping[str, float] = field(default_factory=dict)
    measure_wrapped: tuple[str, ...] = ()
    render: Callable[[np.ndarray], np.ndarray] | None = None
    termination: str = "failure"
    terminated_step_reward: float | None = None

    def __post_init__(self) -> None:
        names = set(self.domain.names)
        for which, values in (("conditional", self.conditional), ("hold_exit", self.hold_exit),
                              ("success_tolerance", self.success_tolerance), ("speed_limits", self.speed_limits),
                              ("measure_wrapped", self.measure_wrapped)):
            unknown = sorted(set(values) - names)
            if unknown:
                raise InputError(f"task {self.name}: {which} names unknown variables {unknown}")
        for dep in self.dependents:
            if not any(y == dep for _, y in self.domain.derivatives):
                raise InputError(f"task {self.name}: dependent {dep} is no variable's derivative")
        if self.episode_steps < 2:
            raise InputError(f"task {self.name}: episode_steps must be >= 2")
        if self.termination not in TERMINATIONS:
            raise InputError(f"task {self.name}: termination must be one of {TERMINATIONS}, got {self.termination!r}")

    def velocity_of(self, dependent: str) -> str:
        """The observed velocity whose derivative ``dependent`` is."""
        return next(x for x, y in self.domain.derivatives if y == dependent)

    def position_of(self, velocity: str) -> str:
        """The observed position whose derivative ``velocity`` is."""
        return next(x for x, y in self.domain.derivatives if y == velocity)

    def episode_reward(self, rewards: np.ndarray, ended: bool = False) -> float:
        """The episode reward: the mean step reward, over ``episode_steps`` when the episode ``ended``
        early and :attr:`terminated_step_reward` scores the steps left."""
        rewards = np.asarray(rewards, dtype=float)
        if ended and self.terminated_step_reward is not None and len(rewards) < self.episode_steps:
            left = self.episode_steps - len(rewards)
            return float((rewards.sum() + left * self.terminated_step_reward) / self.episode_steps)
        return float(np.mean(rewards))

    def success(self, observations: np.ndarray, ended: bool = False) -> bool:
        """Whether an episode's observations ``(T + 1, k)`` meet the success criterion.

        :param observations: the episode's observed states.
        :param ended: the plant terminated the episode. A reach goal succeeds when some observation
            lies in its region, however the episode ended; a held goal, when the plant ended it,
            exactly when :attr:`termination` is ``success``, else when its last ``success_steps``
            observations lie within the tolerances.
        """
        if self.domain.reach:  # a reach goal: its region entered at some step, however the episode ended
            return bool(region_rows(self.domain.reach, self.domain.names, observations).any())
        if ended:
            return self.termination == "success"
        tail = observations[-self.success_steps :]
        for j, name in enumerate(self.domain.names):
            tol = self.success_tolerance.get(name)
            if tol is None:
                continue
            diff = tail[:, j] - self.domain.goal[name]
            span = self.domain.variable(name).span
            if name in self.measure_wrapped and span is not None and math.isfinite(span):
                diff = wrap(diff, span)
            if np.any(np.abs(diff) > tol):
                return False
        return True
