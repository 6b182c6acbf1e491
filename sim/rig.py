"""A rig's imperfections around the cart-pole: a delay line for the actuator, noise on the sensors.

Both environments (:mod:`sim.plant`, :mod:`sim.env`) use these, configured by the
:class:`~sim.cartpole.CartPoleParams` fields ``action_delay_steps``, ``observation_noise_rad`` and
``observation_noise_rad_s``; with those at 0 nothing here changes anything (and no random number
is drawn).

>>> line = ActionDelay(1)
>>> [line.push(f) for f in (5.0, 6.0)]
[0.0, 5.0]
"""

from __future__ import annotations

from collections import deque

import numpy as np

from sim.cartpole import CartPoleParams, wrap_angle

__all__ = ["ActionDelay", "sensed"]


class ActionDelay:
    """A delay line of ``steps`` control periods: each command comes out that many steps later.

    >>> line = ActionDelay(2)
    >>> [line.push(f) for f in (1.0, 2.0, 3.0)]
    [0.0, 0.0, 1.0]
    """

    def __init__(self, steps: int) -> None:
        self.steps = int(steps)
        self._queue: deque[float] = deque()
        self.reset()

    def reset(self) -> None:
        """Empty the line: the first ``steps`` commands are preceded by zero force."""
        self._queue = deque([0.0] * self.steps)

    def push(self, command: float) -> float:
        """Put a command in; return the one that comes out now."""
        if self.steps == 0:
            return command
        self._queue.append(command)
        return self._queue.popleft()


def sensed(state: np.ndarray, params: CartPoleParams, rng: np.random.Generator | None) -> tuple[float, float]:
    """``(theta, theta_dot)`` of ``state = (x, x_dot, theta, theta_dot)`` as a sensor reports them:
    plus the params' observation noise (drawn from ``rng``, theta's first; the angle wrapped to
    ``(-pi, pi]`` again).

    :raises ValueError: noise is asked for and ``rng`` is ``None``.
    """
    theta, theta_dot = float(state[2]), float(state[3])
    if params.observation_noise_rad > 0 or params.observation_noise_rad_s > 0:
        if rng is None:
            raise ValueError("observation noise needs a random generator")
        if params.observation_noise_rad > 0:
            theta = float(wrap_angle(theta + float(rng.normal(0.0, params.observation_noise_rad))))
        if params.observation_noise_rad_s > 0:
            theta_dot += float(rng.normal(0.0, params.observation_noise_rad_s))
    return theta, theta_dot
