"""The optimal-control bound: the best episode reward any controller can reach on the cart-pole.

The cart-pole is deterministic, so the best open-loop force sequence is the best any policy
(DDPG, the qualitative executor) can do. It is found as a nonlinear program with CasADi's
``Opti`` and IPOPT:

* **Dynamics** -- direct multiple shooting on the simulator's own grid: one node per 20 ms
  control step, linked by the simulator's own RK4 step
  (:attr:`sim.cartpole.CartPole.rk4_function`, built from the same :class:`CartPoleParams`,
  so a changed plant gets its own bound). Variables: the states ``Z`` (4 x 301) and the
  zero-order-hold forces ``U`` (300).
* **Constraints** -- ``Z[:, 0]`` is the simulator's reset state (hanging down, at rest);
  ``-force_limit_n <= U <= force_limit_n``; ``|theta_dot| <= max_speed_rad_s`` at every step node
  (the simulator applies its speed cap after each step, so this is exactly the condition that
  the cap never acts when the forces are replayed). On a track (``track_half_length_m``)
  ``|x|`` stays within it at every node (leaving it is a fail state), and an
  :class:`EndCondition` bounds chosen state variables over the last steps (``|x| <= 0.5 m`` over
  the last 2 s: the cart brought back to the centre; an angle's bound as
  ``cos(theta) >= cos(tolerance)``, so it holds whichever way round the pole went up).
* **Objective** -- maximise the episode reward, the mean of ``-(theta^2 + 0.1 theta_dot^2)`` over
  the 300 states *after* each step. The wrap of ``theta`` to ``(-pi, pi]`` is not smooth, so
  during the solve ``theta^2`` is replaced by a soft-min of ``(theta + 2 pi k)^2`` over
  ``k = -2..2`` (log-sum-exp, temperature :data:`SOFTMIN_TEMPERATURE`); the exact wrapped reward
  is recomputed from the solution afterwards.
* **Starts** -- IPOPT is local. Cosine ramps of ``theta`` from the start to upright (either way
  round) converge to the optimum; random-force initial guesses end in worse local optima.
  :func:`optimal_bound` solves from several initial guesses and keeps the best.
* **Check** -- the optimal forces are replayed through the simulator
  (:meth:`CartPole.episode_reward`: clip, RK4, wrap, cap) and its episode reward is compared with
  the solver's. The upright balance is open-loop unstable (about ``e^4`` per second), so the
  solve uses ``tol = 1e-12`` and ``bound_relax_factor = 0`` (a force 1e-6 N past the limit,
  clipped by the simulator, is enough to topple the replay by the end of the episode).

For the paper's plant: about -1.396, within 10 degrees of upright from about 1.86 s, after
one back-swing.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from sim.cartpole import CartPole, CartPoleParams, reward, wrap_angle
from sim.guesses import (
    InitialGuess,
    back_swing_guess,
    cosine_ramp_guess,
    initial_guesses,
    random_force_guess,
)

__all__ = [
    "STATE_NAMES", "EndCondition",
    "SOFTMIN_TEMPERATURE", "InitialGuess", "StartResult", "BoundResult", "initial_guesses", "cosine_ramp_guess",
    "back_swing_guess", "random_force_guess", "solve_from", "optimal_bound", "swing_up_time_s",
]

logger = logging.getLogger(__name__)

TWO_PI = 2.0 * math.pi
SOFTMIN_TEMPERATURE = 0.05
"""Temperature (rad^2) of the soft-min of ``(theta + 2 pi k)^2``: it is within ``0.05 ln 5`` of the min."""
_SUCCESS = {"Solve_Succeeded", "Solved_To_Acceptable_Level"}
STATE_NAMES = ("x", "x_dot", "theta", "theta_dot")
"""The simulator's state variables, in the order of its state vector (``x`` in m, ``theta`` in rad)."""
TRACK_MARGIN_M = 1e-6
"""The solver keeps the cart this far inside the track's ends, so that the replay never leaves it."""


@dataclass(frozen=True)
class EndCondition:
    """Bounds on state variables over the last steps of the episode (a task's success criterion).

    :param last_steps: how many of the last states (after each step) are bounded.
    :param limits: state variable (one of :data:`STATE_NAMES`) -> the largest ``|value|`` allowed;
        for ``theta`` the distance from upright the short way round.
    """

    last_steps: int
    limits: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        unknown = sorted(set(self.limits) - set(STATE_NAMES))
        if unknown:
            raise ValueError(f"EndCondition: unknown state variable {unknown[0]!r}; known: {', '.join(STATE_NAMES)}")
        if not (isinstance(self.last_steps, int) and self.last_steps >= 1):
            raise ValueError(f"EndCondition.last_steps must be an integer >= 1, got {self.last_steps!r}")
        bad = [k for k, v in self.limits.items() if not (math.isfinite(v) and v > 0)]
        if bad:
            raise ValueError(f"EndCondition: the limit of {bad[0]} must be a positive number, "
                             f"got {self.limits[bad[0]]!r}")

    def met(self, states: np.ndarray) -> bool:
        """Whether the states ``(4, T + 1)`` meet the condition (with a 1e-6 slack for the solver)."""
        tail = states[:, -self.last_steps:]
        for name, limit in self.limits.items():
            row = tail[STATE_NAMES.index(name)]
            value = np.abs(wrap_angle(row)) if name == "theta" else np.abs(row)
            if float(np.max(value)) > limit + 1e-6:
                return False
        return True


@dataclass
class StartResult:
    """What one solve from one initial guess gave.

    :param name: the initial guess's name.
    :param status: IPOPT's return status.
    :param success: whether IPOPT converged (``Solve_Succeeded`` or acceptable level).
    :param iterations: IPOPT iterations.
    :param solve_time_s: wall time of the solve.
    :param episode_reward: exact (wrapped) episode reward of the solver's states.
    :param replay_reward: episode reward of the solver's forces replayed in the simulator.
    :param swing_up_time_s: see :func:`swing_up_time_s` (``None``: not upright at the end).
    :param peak_speed_deg_s: largest ``|theta_dot|`` at a step node.
    :param max_abs_x_m: the cart's largest distance from the start.
    :param final_x_m: the cart's position at the end.
    :param final_x_dot_m_s: its speed at the end.
    :param forces_n: the solver's forces (clipped to the limit), shape ``(T,)``.
    :param states: the solver's states, ``theta`` unwrapped, shape ``(4, T + 1)``.
    """

    name: str
    status: str
    success: bool
    iterations: int
    solve_time_s: float
    episode_reward: float
    replay_reward: float
    swing_up_time_s: float | None
    peak_speed_deg_s: float
    max_abs_x_m: float
    final_x_m: float
    final_x_dot_m_s: float
    forces_n: np.ndarray = field(repr=False)
    states: np.ndarray = field(repr=False)

    def summary(self) -> dict[str, Any]:
        """The scalar fields, as JSON-ready values."""
        return {k: v for k, v in asdict(self).items() if k not in {"forces_n", "states"}}


@dataclass
class BoundResult:
    """The best solve over all starts, with the per-start results.

    :param bound: the best episode reward found (mean of the rewards of the states after each step).
    :param bound_pre_step: the same trajectory scored on the states before each step (Pendulum-v1's
        convention), for comparison with tools that use it.
    :param replay_reward: the simulator's episode reward of the optimal forces.
    :param swing_up_time_s: time from which ``|theta|`` stays within the tolerance.
    :param best_start: name of the start that gave the bound.
    :param forces_n: the optimal forces, shape ``(T,)``.
    :param time_s: times of the states, shape ``(T + 1,)``.
    :param theta_rad: the solver's angles, wrapped to ``(-pi, pi]``, shape ``(T + 1,)``.
    :param theta_dot_rad_s: the solver's angular speeds, shape ``(T + 1,)``.
    :param replay_theta_rad: the simulator's angles when the forces are replayed.
    :param x_m: the solver's cart positions, shape ``(T + 1,)``.
    :param x_dot_m_s: the solver's cart speeds.
    :param replay_max_abs_x_m: the replayed cart's largest distance from the start (on a track it
        must stay within it).
    :param end: the end condition the solve was subject to (``None``: none).
    :param starts: every start tried, in order.
    :param params: the plant.
    :param solve_time_s: total wall time of all solves.
    :param upright_tolerance_deg: the tolerance of the swing-up time.
    """

    bound: float
    bound_pre_step: float
    replay_reward: float
    swing_up_time_s: float | None
    best_start: str
    forces_n: np.ndarray
    time_s: np.ndarray
    theta_rad: np.ndarray
    theta_dot_rad_s: np.ndarray
    replay_theta_rad: np.ndarray
    x_m: np.ndarray
    x_dot_m_s: np.ndarray
    replay_max_abs_x_m: float
    end: EndCondition | None
    starts: list[StartResult]
    params: CartPoleParams
    solve_time_s: float
    upright_tolerance_deg: float

    @property
    def replay_error(self) -> float:
        """``|replay_reward - bound|``: the replay check passes when it is below 1e-3."""
        return abs(self.replay_reward - self.bound)

    def to_json(self) -> dict[str, Any]:
        """Everything as JSON-ready values (``bound.json``)."""
        return {
            "bound": self.bound,
            "reward_convention": "mean of -(theta^2 + 0.1 theta_dot^2) over the states after each of the steps",
            "bound_pre_step": self.bound_pre_step,
            "replay_reward": self.replay_reward,
            "replay_error": self.replay_error,
            "swing_up_time_s": self.swing_up_time_s,
            "upright_tolerance_deg": self.upright_tolerance_deg,
            "best_start": self.best_start,
            "solve_time_s": self.solve_time_s,
            "peak_speed_deg_s": float(np.degrees(np.max(np.abs(self.theta_dot_rad_s)))),
            "params": asdict(self.params),
            "starts": [s.summary() for s in self.starts],
            "forces_n": self.forces_n.tolist(),
            "time_s": self.time_s.tolist(),
            "theta_rad": self.theta_rad.tolist(),
            "theta_dot_rad_s": self.theta_dot_rad_s.tolist(),
            "x_m": self.x_m.tolist(),
            "x_dot_m_s": self.x_dot_m_s.tolist(),
            "replay_max_abs_x_m": self.replay_max_abs_x_m,
            "end_condition": None if self.end is None else asdict(self.end),
        }


def swing_up_time_s(theta_rad: np.ndarray, dt_s: float, tolerance_deg: float = 10.0) -> float | None:
    """The earliest time from which ``|wrap(theta)|`` stays within ``tolerance_deg`` to the end.

    :param theta_rad: angles of the states ``s_0 .. s_T`` (state ``k`` at ``k * dt_s``).
    :param dt_s: the control period.
    :param tolerance_deg: the band around upright.
    :returns: the time in seconds, or ``None`` when the last state is outside the band.
    """
    outside = np.flatnonzero(np.abs(wrap_angle(np.asarray(theta_rad, dtype=float))) > math.radians(tolerance_deg))
    if outside.size == 0:
        return 0.0
    last = int(outside[-1])
    if last == len(theta_rad) - 1:
        return None
    return (last + 1) * dt_s


def _soft_theta_sq(theta: ca.MX, temperature: float) -> ca.MX:
    """Soft-min over ``k = -2..2`` of ``(theta + 2 pi k)^2`` (stable log-sum-exp)."""
    squares = [(theta + TWO_PI * k) ** 2 for k in range(-2, 3)]
    low = squares[0]
    for sq in squares[1:]:
        low = ca.fmin(low, sq)
    total = sum(ca.exp(-(sq - low) / temperature) for sq in squares)
    return low - temperature * ca.log(total)


def solve_from(
    guess: InitialGuess,
    params: CartPoleParams,
    pole: CartPole | None = None,
    tol: float = 1e-12,
    max_iter: int = 3000,
    softmin_temperature: float = SOFTMIN_TEMPERATURE,
    upright_tolerance_deg: float = 10.0,
    ipopt_output: bool | None = None,
    end: EndCondition | None = None,
) -> StartResult:
    """Solve the swing-up optimal-control problem from one initial guess.

    :param guess: the initial guess (its shapes must match ``params.episode_steps``).
    :param params: the plant: its ``action_delay_steps`` fixes the first forces applied at zero
        (the delay line's idle output); its noise fields do not enter (the noise-free plant's
        optimum bounds the noisy one).
    :param pole: a simulator of ``params`` to reuse (its RK4 step links the shooting nodes).
    :param tol: IPOPT's convergence tolerance.
    :param max_iter: IPOPT's iteration limit.
    :param softmin_temperature: temperature (rad^2) of the soft-min of the wrapped angle.
    :param upright_tolerance_deg: band of the swing-up time.
    :param ipopt_output: print IPOPT's log to stdout; ``None``: only when this module logs at DEBUG.
    :param end: bounds over the last steps (default: none).
    :returns: the solution as a :class:`StartResult` (also when IPOPT did not converge; a solution
        that leaves the track or misses ``end`` is not a success).
    """
    pole = pole if pole is not None else CartPole(params)
    steps = params.episode_steps
    if guess.states.shape != (4, steps + 1) or guess.forces_n.shape != (steps,):
        raise ValueError(f"guess {guess.name!r} has shapes {guess.states.shape}, {guess.forces_n.shape}; "
                         f"expected (4, {steps + 1}) and ({steps},)")
    if ipopt_output is None:
        ipopt_output = logger.isEnabledFor(logging.DEBUG)
    opti = ca.Opti()
    z = opti.variable(4, steps + 1)
    u = opti.variable(1, steps)
    opti.subject_to(z[:, 0] == pole.reset_state())
    opti.subject_to(z[:, 1:] == pole.rk4_function.map(steps)(z[:, :-1], u))
    opti.subject_to(opti.bounded(-params.force_limit_n, u, params.force_limit_n))
    delay = int(params.action_delay_steps)
    if delay > 0:  # u is the force applied: the first `delay` steps apply the idle line's zero force
        opti.subject_to(u[0, : min(delay, steps)] == 0)
    opti.subject_to(opti.bounded(-params.max_speed_rad_s, z[3, 1:], params.max_speed_rad_s))
    track = params.track_half_length_m
    if track is not None:
        opti.subject_to(opti.bounded(-(track - TRACK_MARGIN_M), z[0, 1:], track - TRACK_MARGIN_M))
    if end is not None:
        first = steps + 1 - min(end.last_steps, steps)
        for name, limit in sorted(end.limits.items()):
            row = z[STATE_NAMES.index(name), first:]
            if name == "theta":
                opti.subject_to(ca.cos(row) >= math.cos(min(limit, math.pi)))
            else:
                opti.subject_to(opti.bounded(-limit, row, limit))
    cost = _soft_theta_sq(z[2, 1:], softmin_temperature) + 0.1 * z[3, 1:] ** 2
    opti.minimize(ca.sum2(cost) / steps)
    opti.set_initial(z, guess.states)
    opti.set_initial(u, np.clip(guess.forces_n, -params.force_limit_n, params.force_limit_n))
    ipopt_opts = {"tol": tol, "max_iter": max_iter, "bound_relax_factor": 0.0,
                  "print_level": 5 if ipopt_output else 0, "sb": "yes"}
    opti.solver("ipopt", {"expand": True, "print_time": bool(ipopt_output)}, ipopt_opts)
    start = time.perf_counter()
    try:
        sol = opti.solve()
        z_val, u_val = sol.value(z), sol.value(u)
    except RuntimeError:  # not converged: keep the last iterate
        z_val, u_val = opti.debug.value(z), opti.debug.value(u)
    elapsed = time.perf_counter() - start
    stats = opti.stats()
    status = str(stats.get("return_status", "unknown"))
    forces = np.clip(np.asarray(u_val, dtype=float).ravel(), -params.force_limit_n, params.force_limit_n)
    states = np.asarray(z_val, dtype=float).reshape(4, steps + 1)
    feasible = (track is None or float(np.max(np.abs(states[0]))) <= track) and (end is None or end.met(states))
    result = StartResult(
        name=guess.name,
        status=status,
        success=status in _SUCCESS and feasible,
        iterations=int(stats.get("iter_count", -1)),
        solve_time_s=elapsed,
        episode_reward=float(np.mean(reward(states[2, 1:], states[3, 1:]))),
        replay_reward=pole.episode_reward(forces),
        swing_up_time_s=swing_up_time_s(states[2], params.dt_s, upright_tolerance_deg),
        peak_speed_deg_s=float(np.degrees(np.max(np.abs(states[3])))),
        max_abs_x_m=float(np.max(np.abs(states[0]))),
        final_x_m=float(states[0, -1]),
        final_x_dot_m_s=float(states[1, -1]),
        forces_n=forces,
        states=states,
    )
    logger.info("start %r: %s after %d iterations in %.1f s, episode reward %.6f (replay %.6f)",
                result.name, status, result.iterations, elapsed, result.episode_reward, result.replay_reward)
    return result


def optimal_bound(
    params: CartPoleParams | None = None,
    n_starts: int = 6,
    guesses: list[InitialGuess] | None = None,
    upright_tolerance_deg: float = 10.0,
    on_start: Callable[[StartResult], None] | None = None,
    **solve_kwargs: Any,
) -> BoundResult:
    """Solve from several initial guesses and keep the best converged solution.

    :param params: the plant (default: the paper's).
    :param n_starts: how many of the standard starts of :func:`initial_guesses` (ignored when
        ``guesses`` is given).
    :param guesses: explicit initial guesses.
    :param upright_tolerance_deg: band of the swing-up time.
    :param on_start: called with each start's result as soon as it is solved (progress reports).
    :param solve_kwargs: passed to :func:`solve_from` (``tol``, ``max_iter``, ``end``, ...).
    :returns: the best solve (highest exact episode reward among converged starts; among all starts
        if none converged, with a warning) and every start's result.
    """
    params = params if params is not None else CartPoleParams()
    pole = CartPole(params)
    guesses = guesses if guesses is not None else initial_guesses(params, n_starts, pole)
    if not guesses:
        raise ValueError("at least one initial guess is needed")
    starts = []
    for guess in guesses:
        starts.append(solve_from(guess, params, pole, upright_tolerance_deg=upright_tolerance_deg, **solve_kwargs))
        if on_start is not None:
            on_start(starts[-1])
    converged = [s for s in starts if s.success]
    if not converged:
        logger.warning("no start converged; the bound is the best last iterate and may be wrong")
    pool = converged or starts
    top = max(s.episode_reward for s in pool)
    best = next(s for s in pool if s.episode_reward >= top - 1e-9)  # the first of equal optima
    replay = pole.rollout(best.forces_n)
    theta = best.states[2]
    bound_pre = float(np.mean(reward(theta[:-1], best.states[3, :-1])))
    result = BoundResult(
        bound=best.episode_reward,
        bound_pre_step=bound_pre,
        replay_reward=best.replay_reward,
        swing_up_time_s=best.swing_up_time_s,
        best_start=best.name,
        forces_n=best.forces_n,
        time_s=np.arange(params.episode_steps + 1) * params.dt_s,
        theta_rad=np.asarray(wrap_angle(theta)),
        theta_dot_rad_s=best.states[3].copy(),
        replay_theta_rad=replay[:, 2].copy(),
        x_m=best.states[0].copy(),
        x_dot_m_s=best.states[1].copy(),
        replay_max_abs_x_m=float(np.max(np.abs(replay[:, 0]))),
        end=solve_kwargs.get("end"),
        starts=starts,
        params=params,
        solve_time_s=float(sum(s.solve_time_s for s in starts)),
        upright_tolerance_deg=upright_tolerance_deg,
    )
    if result.replay_error > 1e-3:
        logger.warning("replay check failed: simulator %.6f vs solver %.6f", result.replay_reward, result.bound)
    return result
