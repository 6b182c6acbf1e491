"""Initial guesses for the optimal-control bound (:mod:`sim.bound`): smooth swing-ups and random forces.

IPOPT is local: cosine ramps of ``theta`` from the start to upright (either way round) converge to
the optimum; random-force initial guesses end in worse local optima. :func:`initial_guesses` lists
the standard starts in the order :func:`sim.bound.optimal_bound` tries them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.cartpole import CartPole, CartPoleParams, wrap_angle

__all__ = ["InitialGuess", "cosine_ramp_guess", "back_swing_guess", "random_force_guess", "initial_guesses"]

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class InitialGuess:
    """An initial guess for the solver.

    :param name: a short description printed in the table of starts.
    :param states: guessed states ``(x, x_dot, theta, theta_dot)``, shape ``(4, T + 1)``, ``theta``
        unwrapped (continuous).
    :param forces_n: guessed forces, shape ``(T,)``.
    """

    name: str
    states: np.ndarray
    forces_n: np.ndarray



def _targets(theta0_rad: float) -> tuple[float, float]:
    """The nearest upright angle (a multiple of 2 pi) and the one the other way round."""
    near = TWO_PI * round(theta0_rad / TWO_PI)
    far = near + (TWO_PI if theta0_rad >= near else -TWO_PI)
    return near, far


def _states_from_theta(theta_rad: np.ndarray, dt_s: float) -> np.ndarray:
    states = np.zeros((4, theta_rad.size))
    states[2] = theta_rad
    states[3] = np.gradient(theta_rad, dt_s)
    return states


def cosine_ramp_guess(params: CartPoleParams, ramp_s: float, far_way: bool = False) -> InitialGuess:
    """``theta`` moves from the start to upright along a half cosine over ``ramp_s``; forces 0.

    :param params: the plant.
    :param ramp_s: duration of the ramp.
    :param far_way: go round to the upright on the other side (the mirrored swing-up).
    """
    steps = params.episode_steps
    time_s = np.arange(steps + 1) * params.dt_s
    theta0 = float(wrap_angle(params.initial_theta_rad))
    target = _targets(theta0)[1 if far_way else 0]
    frac = np.clip(time_s / ramp_s, 0.0, 1.0)
    theta = theta0 + (target - theta0) * 0.5 * (1.0 - np.cos(math.pi * frac))
    way = ", the other way" if far_way else ""
    return InitialGuess(f"cosine ramp {ramp_s:g} s{way}", _states_from_theta(theta, params.dt_s), np.zeros(steps))


def back_swing_guess(params: CartPoleParams, back_rad: float = 0.5, back_s: float = 0.35,
                     ramp_s: float = 1.6) -> InitialGuess:
    """``theta`` first swings ``back_rad`` away from upright over ``back_s``, then ramps up over ``ramp_s``.

    :param params: the plant.
    :param back_rad: amplitude of the back-swing.
    :param back_s: duration of the back-swing.
    :param ramp_s: duration of the half-cosine ramp from the back-swing to upright.
    """
    steps = params.episode_steps
    time_s = np.arange(steps + 1) * params.dt_s
    theta0 = float(wrap_angle(params.initial_theta_rad))
    target = _targets(theta0)[0]
    away = -math.copysign(1.0, target - theta0) if target != theta0 else 1.0
    peak = theta0 + away * back_rad
    first = 0.5 * (1.0 - np.cos(math.pi * np.clip(time_s / back_s, 0.0, 1.0)))
    second = 0.5 * (1.0 - np.cos(math.pi * np.clip((time_s - back_s) / ramp_s, 0.0, 1.0)))
    theta = np.where(time_s <= back_s, theta0 + (peak - theta0) * first, peak + (target - peak) * second)
    name = f"back-swing {math.degrees(back_rad):.0f} deg then ramp {ramp_s:g} s"
    return InitialGuess(name, _states_from_theta(theta, params.dt_s), np.zeros(steps))


def random_force_guess(params: CartPoleParams, seed: int, pole: CartPole | None = None) -> InitialGuess:
    """Uniform random forces and the states the simulator reaches with them.

    :param params: the plant.
    :param seed: seed of the forces.
    :param pole: a simulator of ``params`` to reuse (built when ``None``).
    """
    pole = pole if pole is not None else CartPole(params)
    rng = np.random.default_rng(seed)
    limit = params.force_limit_n
    forces = rng.uniform(-limit, limit, size=params.episode_steps)
    states = pole.rollout(forces).T.copy()
    states[2] = np.unwrap(states[2])
    return InitialGuess(f"random forces, seed {seed}", states, forces)


def initial_guesses(params: CartPoleParams, n_starts: int, pole: CartPole | None = None) -> list[InitialGuess]:
    """The first ``n_starts`` of the standard starts: five smooth guesses, then random-force ones.

    Order: cosine ramps of 1.5 s, 2 s the other way round, 1 s and 3 s, a back-swing guess, then
    random forces with seeds 0, 1, ...

    :param params: the plant.
    :param n_starts: how many (>= 1).
    :param pole: a simulator of ``params`` to reuse.
    """
    if n_starts < 1:
        raise ValueError(f"n_starts must be >= 1, got {n_starts}")
    smooth = [
        lambda: cosine_ramp_guess(params, 1.5),
        lambda: cosine_ramp_guess(params, 2.0, far_way=True),
        lambda: cosine_ramp_guess(params, 1.0),
        lambda: cosine_ramp_guess(params, 3.0),
        lambda: back_swing_guess(params),
    ]
    guesses = [make() for make in smooth[:n_starts]]
    guesses += [random_force_guess(params, seed, pole) for seed in range(n_starts - len(guesses))]
    return guesses
