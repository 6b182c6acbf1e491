"""The gymnasium environment ``sim:CartPoleSwingUp-v0`` around :class:`sim.cartpole.CartPole`.

## Description
Swing the pole of the paper's cart-pole up from hanging down and balance it upright.

## Action Space
``Box(-100, 100, (1,), float32)``: the force on the cart in newtons, positive to the right,
held for 20 ms and clipped to the limit. A learner that wants ``[-1, 1]`` wraps the environment
with ``gymnasium.wrappers.RescaleAction``. A NaN or infinite force, or an action of the wrong
shape, raises ``ValueError``.

## Observation Space
``Box([-pi, -2 pi], [pi, 2 pi], (2,), float64)``: ``(theta_rad, theta_dot_rad_s)`` with ``theta``
in ``(-pi, pi]``, 0 upright, counter-clockwise positive. The full state
``(x, x_dot, theta, theta_dot)`` is in ``info["state"]``, the applied (clipped) force in
``info["force_n"]``.

## Rewards
``-(theta^2 + 0.1 theta_dot^2)`` of the state reached by the step (paper eq. 4). The paper's
episode reward is the mean of the 300 step rewards.

## Starting State
``theta = -pi`` (reported as ``pi``), all velocities 0, cart at ``x = 0``, plus a uniform random
offset of up to ``params.start_offset_rad`` (seeded by ``reset(seed=...)``). ``reset(options=
{"theta_rad": ...})`` starts elsewhere. With ``params.force_noise_n > 0`` Gaussian noise is added
to every force before the clip (the applied force is in ``info["force_n"]``).

## Episode End
Truncation after 300 steps (6 s). On a track (``params.track_half_length_m``) the step that takes
the cart beyond an end terminates the episode (a fail state); on the paper's unbounded track it
never terminates.

## Arguments
``params``: a :class:`sim.cartpole.CartPoleParams`; ``render_mode``: ``None`` or ``"rgb_array"``;
``full_state``: observe ``(theta, theta_dot, x, x_dot)`` instead of ``(theta, theta_dot)``. The
params' ``observation_noise_rad``/``observation_noise_rad_s`` add seeded Gaussian noise to the
observed angle and speed (``info["state"]`` stays the true state, and the reward is that of the
true state); ``action_delay_steps`` makes each force act that many steps later.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sim.cartpole import CartPole, CartPoleParams, check_force
from sim.rig import ActionDelay, sensed

__all__ = ["CartPoleSwingUpEnv", "render_frame"]

_WIDTH, _HEIGHT = 600, 400


def render_frame(state: np.ndarray, params: CartPoleParams, width: int = _WIDTH, height: int = _HEIGHT) -> np.ndarray:
    """Draw the cart and the pole as an ``(height, width, 3)`` uint8 image (plain numpy).

    The view follows the cart horizontally (the track is unbounded); tick marks on the track
    show the cart's motion.
    """
    x_m, _, theta, _ = (float(v) for v in state)
    img = np.full((height, width, 3), 255, dtype=np.uint8)
    scale = height / (2.0 * params.pole_length_m + 1.4)  # pixels per metre
    track_y = int(height * 0.62)
    cx = width / 2.0
    # track and ticks every metre (every 10^k m when a metre is under a few pixels), moving with the cart
    img[track_y : track_y + 2, :] = (90, 90, 90)
    spacing_m = 10.0 ** max(0, math.ceil(math.log10(max(width / scale / 60.0, 1.0))))
    first_tick = math.floor((x_m - cx / scale) / spacing_m)
    for k in range(first_tick, first_tick + int(width / (scale * spacing_m)) + 2):
        px = int(round(cx + (k * spacing_m - x_m) * scale))
        if 0 <= px < width:
            img[track_y : track_y + 10, max(px - 1, 0) : px + 1] = (90, 90, 90)
    # cart
    half_w = int(params.cart_length_m * scale / 2)
    cart_h = int(0.25 * scale)
    img[track_y - cart_h : track_y, int(cx) - half_w : int(cx) + half_w] = (40, 40, 40)
    # pole: a thick segment from the pivot to the tip; theta counter-clockwise from upright
    pivot = np.array([cx, track_y - cart_h])
    tip = pivot + params.pole_length_m * scale * np.array([-math.sin(theta), -math.cos(theta)])
    ys, xs = np.mgrid[0:height, 0:width]
    d = tip - pivot
    t = np.clip(((xs - pivot[0]) * d[0] + (ys - pivot[1]) * d[1]) / max(float(d @ d), 1e-9), 0.0, 1.0)
    dist2 = (xs - pivot[0] - t * d[0]) ** 2 + (ys - pivot[1] - t * d[1]) ** 2
    img[dist2 <= (0.04 * scale) ** 2] = (204, 102, 51)
    img[(xs - pivot[0]) ** 2 + (ys - pivot[1]) ** 2 <= (0.03 * scale) ** 2] = (60, 60, 160)
    return img


class CartPoleSwingUpEnv(gym.Env[np.ndarray, np.ndarray]):
    """The cart-pole swing-up task of the paper as a gymnasium environment (see module docs)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, params: CartPoleParams | None = None, render_mode: str | None = None,
                 full_state: bool = False) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.params = params if params is not None else CartPoleParams()
        self.render_mode = render_mode
        self.full_state = bool(full_state)
        self.pole = CartPole(self.params)
        limit = np.float32(self.params.force_limit_n)
        self.action_space = spaces.Box(-limit, limit, shape=(1,), dtype=np.float32)
        cap = self.params.max_speed_rad_s
        low, high = [-math.pi, -cap], [math.pi, cap]
        if self.full_state:
            track = self.params.track_half_length_m
            x_max = math.inf if track is None else track
            low, high = [*low, -x_max, -math.inf], [*high, x_max, math.inf]
        if self.params.observation_noise_rad_s > 0:
            low[1], high[1] = -math.inf, math.inf  # a noisy reading of a capped speed may exceed the cap
        self.observation_space = spaces.Box(low=np.array(low), high=np.array(high), dtype=np.float64)
        self._last_force_n = 0.0
        self._delay = ActionDelay(self.params.action_delay_steps)

    def _obs(self) -> np.ndarray:
        s = self.pole.state
        theta, theta_dot = sensed(s, self.params, self.np_random)
        if self.full_state:
            return np.array([theta, theta_dot, s[0], s[1]], dtype=np.float64)
        return np.array([theta, theta_dot], dtype=np.float64)

    def _info(self) -> dict[str, Any]:
        return {"state": self.pole.state.copy(), "force_n": self._last_force_n, "step": self.pole.steps}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode from the paper's start state (or ``options["theta_rad"]``)."""
        super().reset(seed=seed)
        opts = options or {}
        theta = opts.get("theta_rad")
        if theta is None:
            theta = self.pole.start_angle(self.np_random)
        self.pole.reset(theta, float(opts.get("theta_dot_rad_s", 0.0)))
        self._last_force_n = 0.0
        self._delay.reset()
        return self._obs(), self._info()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply the force ``action[0]`` (N) for 20 ms."""
        arr = np.asarray(action, dtype=float)
        if arr.shape not in {(1,), ()}:
            raise ValueError(f"action must have shape (1,) (the force in N), got shape {arr.shape}")
        commanded = self._delay.push(check_force(arr))  # a bad force is refused when given, not when it acts
        self._last_force_n = self.pole.clip_force(self.pole.noisy_force(commanded, self.np_random))
        _, _, r = self.pole.step(self._last_force_n)
        terminated = self.params.off_track(float(self.pole.state[0]))
        truncated = self.pole.steps >= self.params.episode_steps and not terminated
        return self._obs(), float(r), terminated, truncated, self._info()

    def render(self) -> np.ndarray | None:
        """An RGB frame of the current state when ``render_mode="rgb_array"``, else ``None``."""
        if self.render_mode != "rgb_array":
            return None
        return render_frame(self.pole.state, self.params)
