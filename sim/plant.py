"""The cart-pole as a plant for a learner, and drawings of cart-pole and pendulum observations.

:class:`CartPolePlant` is what ``qreason/domains/cartpole.toml`` names as its ``[plant] factory``:
it resets and steps :class:`sim.cartpole.CartPole` and reports ``(theta_rad, theta_dot_rad_s)``.
Its keyword arguments are :class:`sim.cartpole.CartPoleParams` fields (``qreason train --plant
pole_length_m=2`` passes them), and :meth:`CartPolePlant.describe` reports the numbers of the plant
that a domain description must agree with (step time, force limit, speed cap, episode length).
Nothing here imports the learner: any object with ``reset(rng)`` and ``step(controls)`` is a plant.

>>> import numpy as np
>>> plant = CartPolePlant(pole_length_m=2.0)
>>> plant.describe()["controls"]
{'F': (-100.0, 100.0)}
>>> obs = plant.reset(np.random.default_rng(0))
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from sim.cartpole import CartPole, CartPoleParams, check_force
from sim.env import render_frame
from sim.rig import ActionDelay, sensed

__all__ = ["CartPolePlant", "params_from", "render_cartpole", "render_pendulum", "OBSERVATIONS", "FULL_OBSERVATIONS"]

_TYPES = {f.name: f.type for f in dataclasses.fields(CartPoleParams)}
_OPTIONAL_FLOAT = "float | None"


OBSERVATIONS = ("theta", "theta_dot")
"""What :class:`CartPolePlant` observes, in order: the pole's angle (rad) and speed (rad/s)."""
FULL_OBSERVATIONS = ("theta", "theta_dot", "x", "x_dot")
"""What it observes with ``full_state``: also the cart's position (m) and speed (m/s)."""


def params_from(**fields: Any) -> CartPoleParams:
    """:class:`CartPoleParams` from keyword fields, each converted to its field's type.

    :raises TypeError: an unknown field (the message lists the known ones).
    :raises ValueError: a value the params refuse (not a number, out of range, a fractional count).
    """
    values: dict[str, Any] = {}
    for key, value in fields.items():
        if key not in _TYPES:
            raise TypeError(f"unknown cart-pole field {key!r}; fields: {', '.join(_TYPES)}")
        if value is None and _TYPES[key] == _OPTIONAL_FLOAT:
            values[key] = None
        elif _TYPES[key] in ("int", int):
            if isinstance(value, bool) or not float(value).is_integer():
                raise ValueError(f"CartPoleParams.{key} must be a whole number, got {value!r}")
            values[key] = int(value)
        else:
            values[key] = float(value)
    return CartPoleParams(**values)


class CartPolePlant:
    """The cart-pole as a plant: observations ``(theta_rad, theta_dot_rad_s)``, or with ``full_state``
    ``(theta_rad, theta_dot_rad_s, x_m, x_dot_m_s)``; the control is the force in N.

    On a track (``track_half_length_m``) the step that takes the cart beyond an end sets
    :attr:`terminated` (a fail state: the episode ends there). With observation noise the
    observations are what a sensor reports and :attr:`true_observation` holds the state itself
    (the learner measures success on it); with an action delay each command acts that many steps
    later. The reward is always that of the true state.

    :param params: the physics (default: the paper's), or
    :param full_state: also observe the cart's position and velocity.
    :param fields: :class:`CartPoleParams` fields that change the default physics.
    """

    def __init__(self, params: CartPoleParams | None = None, *, full_state: bool = False, **fields: Any) -> None:
        if params is not None and not isinstance(params, CartPoleParams):
            raise TypeError(f"params must be a CartPoleParams, got {params!r}")
        if params is not None and fields:
            raise TypeError("give the cart-pole either params or fields, not both")
        if not isinstance(full_state, bool):
            raise TypeError(f"full_state must be true or false, got {full_state!r}")
        self.pole = CartPole(params if params is not None else params_from(**fields))
        self.full_state = full_state
        self.terminated = False
        self.true_observation: np.ndarray | None = None
        self._noise: np.random.Generator | None = None
        self._delay = ActionDelay(self.pole.params.action_delay_steps)

    def _observe(self, state: np.ndarray) -> np.ndarray:
        """The observation as sensed (with the params' noise); :attr:`true_observation` keeps it noise-free."""
        if self.full_state:
            true = np.array([state[2], state[3], state[0], state[1]])
        else:
            true = np.array([state[2], state[3]])
        p = self.pole.params
        if p.observation_noise_rad == 0 and p.observation_noise_rad_s == 0:
            self.true_observation = None  # what is observed is the truth
            return true
        self.true_observation = true
        reading = true.copy()
        reading[0], reading[1] = sensed(self.pole.state, self.pole.params, self._noise)
        return reading

    def describe(self) -> dict[str, Any]:
        """The numbers of this plant a domain description must agree with.

        ``dt_s`` (the control period), ``episode_steps``, ``controls`` (name -> limits),
        ``speed_limits`` (velocity -> the speed the plant saturates at) and, on a track,
        ``terminated_step_reward`` (each step lost by leaving it scores the worst step reward).
        """
        p = self.pole.params
        spec: dict[str, Any] = {"dt_s": p.dt_s, "episode_steps": p.episode_steps,
                                "controls": {"F": (-p.force_limit_n, p.force_limit_n)},
                                "speed_limits": {"theta_dot": p.max_speed_rad_s}}
        if p.track_half_length_m is not None:
            spec["terminated_step_reward"] = p.worst_step_reward
        return spec

    def reset(self, rng: np.random.Generator) -> np.ndarray:
        """Hang the pole down at rest (the paper's start).

        With the params' start offset or force noise, the episode's randomness is drawn from a
        generator seeded from ``rng``; without them ``rng`` is not touched.
        """
        p = self.pole.params
        self._noise = None
        if p.noisy:
            self._noise = np.random.default_rng(int(rng.integers(2**63 - 1)))
        state = self.pole.reset(theta_rad=self.pole.start_angle(self._noise))
        self.terminated = False
        self._delay.reset()
        return self._observe(state)

    def step(self, controls: np.ndarray) -> tuple[np.ndarray, float]:
        """Apply the force ``controls[0]`` (N, plus the params' noise, then clipped) for one period."""
        force = self.pole.noisy_force(self._delay.push(check_force(controls[0])), self._noise)
        _, _, reward = self.pole.step(force)
        state = self.pole.state
        self.terminated = self.pole.params.off_track(float(state[0]))
        return self._observe(state), reward


def render_cartpole(obs: np.ndarray, params: CartPoleParams | None = None, *, full_state: bool = False,
                    **fields: Any) -> np.ndarray:
    """Draw an observation of the cart-pole: ``(theta, theta_dot)`` with the cart at the origin, or
    ``(theta, theta_dot, x, x_dot)`` (the plant's ``full_state``) with the cart where it is.

    :param obs: the observation.
    :param params: the plant drawn (default: the paper's), or
    :param full_state: accepted so that a plant's keyword arguments draw it (the length of ``obs`` decides).
    :param fields: :class:`CartPoleParams` fields of the plant drawn.
    """
    drawn = params if params is not None else params_from(**fields)
    x, x_dot = (float(obs[2]), float(obs[3])) if len(obs) >= 4 else (0.0, 0.0)
    return render_frame(np.array([x, x_dot, obs[0], obs[1]]), drawn, 240, 160)


def render_pendulum(obs: np.ndarray, size: int = 160) -> np.ndarray:
    """Draw a pendulum observation ``(theta, theta_dot)`` (0 upright, counter-clockwise positive).

    :param obs: the observation.
    :param size: the image's width and height in pixels.
    """
    img = np.full((size, size, 3), 255, dtype=np.uint8)
    c, length, theta = size / 2.0, 0.4 * size, float(obs[0])
    rows, cols = np.mgrid[0:size, 0:size]
    s = np.clip(((cols - c) * -math.sin(theta) + (c - rows) * math.cos(theta)) / length, 0.0, 1.0)
    dist = np.hypot(cols - (c - s * length * math.sin(theta)), rows - (c - s * length * math.cos(theta)))
    img[dist <= size / 40] = (200, 60, 60)
    img[np.hypot(cols - c, rows - c) <= size / 50] = (40, 40, 40)
    return img
