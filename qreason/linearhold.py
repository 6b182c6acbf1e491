"""The hold of a goal over several chains: a linear model of the goal's neighbourhood, and its LQR.

One control holding two chains at once (the pole upright *and* the cart at the centre) cannot be
done chain by chain: the cart is brought back only through the pole's lean. At the goal the
learner therefore fits a linear model to the samples near it (:func:`fit_linear_hold`): every
chain's acceleration as ``c + sum_j (alpha_j p_j + beta_j v_j) + b u`` over the chains the
qualitative model conditions on (a chain no region depends on does not enter any acceleration:
its induced constraint holds everywhere) and the control; every chain's position and velocity
make the state. The hold is the discrete linear-quadratic regulator of that model
(:func:`scipy.linalg.solve_discrete_are`), weighted by Bryson's rule: each variable by the inverse
square of the deviation the task allows (its success tolerance, else its hold band; a velocity
without one: its position's tolerance covered in :data:`HOLD_VELOCITY_S`, so that a cart 1.6 m
out is allowed the speed that brings it back within the success window), the control by the
inverse square of its limit.

:meth:`LinearHold.control` gives ``u0 - K (s - s*)``, ``s*`` the goal, angles the short way
round, clipped to the control's limits: the cart 1.6 m from the centre asks for several times the
force limit at first, and the clipped regulator still brings it back while the pole stays up (on
the paper's cart-pole it leans the pole by up to about 17 degrees to do so: a domain that holds a
chain this way needs a hold band on the pole wide enough for it). The hold is left, and a new plan
made, only when the state strays beyond the task's hold band, as for the one-chain hold.

>>> # hold = fit_linear_hold(task, samples, chains, planned); u = hold.control(obs)
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from qreason.executor import Chain
from qreason.samples import Samples, wrap, wrap_float
from qreason.task import Task

if TYPE_CHECKING:
    from threadpoolctl import ThreadpoolController

__all__ = ["LinearHold", "fit_linear_hold", "needs_linear_hold", "HOLD_FIT_SAMPLES"]

log = logging.getLogger(__name__)

#: Samples near the goal the linear model needs (per unknown coefficient, times 10).
HOLD_FIT_SAMPLES = 10
#: A velocity without a tolerance of its own may be as fast as covers its position's tolerance in this time.
HOLD_VELOCITY_S = 0.5



@dataclass(frozen=True)
class LinearHold:
    """A linear-quadratic regulator of the goal (see the module docstring).

    :param names: the state variables, in observation column order (positions and velocities).
    :param columns: each one's column in an observation.
    :param goal: the goal value of each.
    :param periods: each one's period (``0``: not circular).
    :param gain: ``K``, one row per control.
    :param u0: the controls that hold the goal (the model's equilibrium).
    :param low: the controls' lower limits.
    :param high: their upper limits.
    :param samples: how many samples the model was fitted on.
    :param inputs: the variables the accelerations were regressed on (the planned chains').
    """

    names: tuple[str, ...]
    columns: tuple[int, ...]
    goal: tuple[float, ...]
    periods: tuple[float, ...]
    gain: tuple[tuple[float, ...], ...]
    u0: tuple[float, ...]
    low: tuple[float, ...]
    high: tuple[float, ...]
    samples: int
    inputs: tuple[str, ...] = ()

    def error(self, obs: np.ndarray) -> list[float]:
        """``s - s*`` of an observation, angles the short way round (plain floats: a per-step path)."""
        out = []
        for column, goal, period in zip(self.columns, self.goal, self.periods, strict=True):
            d = float(obs[column]) - goal
            if period:
                d = wrap_float(d, period)
            out.append(d)
        return out

    def control(self, obs: np.ndarray) -> np.ndarray:
        """The regulator's controls for an observation, clipped to the limits."""
        e = self.error(obs)
        u = [min(max(u0 - sum(k * d for k, d in zip(row, e, strict=True)), lo), hi)
             for u0, row, lo, hi in zip(self.u0, self.gain, self.low, self.high, strict=True)]
        return np.array(u)


def _tolerance(task: Task, name: str, position: str | None) -> float:
    """The deviation Bryson's rule allows ``name``: success tolerance, hold band, else 10 bands (see module)."""
    for table in (task.success_tolerance, task.hold_exit):
        if name in table and table[name] > 0:
            return float(table[name])
    if position is not None:  # a velocity: its position's tolerance covered in HOLD_VELOCITY_S
        return _tolerance(task, position, None) / HOLD_VELOCITY_S
    return 10.0 * max(task.domain.variable(name).band, 1e-9)


def blas_libraries() -> ThreadpoolController:
    """threadpoolctl's controller of the process's BLAS libraries (for :func:`fit_linear_hold`'s ``blas``)."""
    import scipy.linalg  # noqa: F401  (loads scipy's own OpenBLAS first, so that it is found too)
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def fit_linear_hold(task: Task, samples: Samples, chains: Sequence[Chain], planned: Sequence[str],
                    periods: Mapping[str, float], previous: LinearHold | None = None,
                    blas: ThreadpoolController | None = None) -> LinearHold | None:
    """The regulator of the goal, fitted to the samples within the hold band of the goal.

    :param task: the task (goal, hold band, tolerances, control limits, ``dt_s``).
    :param samples: the induction samples (every chain's position, velocity, acceleration; controls).
    :param chains: the derivative chains (with the periods of the circular positions).
    :param planned: the variables the qualitative model conditions on (they enter the accelerations).
    :param periods: position -> period, for the circular ones.
    :param previous: the regulator fitted before: returned as it is when it was fitted on the same
        samples near the goal (samples only accumulate, so the same count over the same variables is
        the same set), which spares the refit in every episode whose new samples lie elsewhere.
    :param blas: the process's BLAS libraries (``threadpoolctl.ThreadpoolController``), found once by
        the caller (finding them reads the process's memory map: milliseconds, every call); ``None``:
        found here.
    :returns: ``None`` when there are too few samples near the goal, or the model cannot be held.
    """
    from scipy.linalg import LinAlgError, expm, solve_discrete_are
    domain = task.domain
    goal = domain.goal
    controls = list(domain.controls)
    if not chains or not all(c.position in goal for c in chains) or len(samples) == 0:
        return None
    names = [n for c in chains for n in (c.position, c.velocity)]
    err = {}
    for c in chains:
        d = samples[c.position] - goal[c.position]
        if c.position in periods:
            d = wrap(d, periods[c.position])
        err[c.position] = d
        err[c.velocity] = samples[c.velocity] - goal.get(c.velocity, 0.0)
    near = np.ones(len(samples), dtype=bool)
    for name, band in task.hold_exit.items():
        if name in err:
            near &= np.abs(err[name]) <= band
    regressors = [n for n in names if any(n in (c.position, c.velocity) and (c.position in planned)
                                          for c in chains)]
    k = 1 + len(regressors) + len(controls)
    if near.sum() < HOLD_FIT_SAMPLES * k * len(chains):
        return None
    if (previous is not None and previous.samples == int(near.sum()) and previous.inputs == tuple(regressors)
            and previous.names == tuple(names)
            and previous.periods == tuple(float(periods.get(n, 0.0)) for n in names)):
        return previous
    X = np.column_stack([np.ones(int(near.sum()))] + [err[n][near] for n in regressors]
                        + [samples[c.name][near] for c in controls])
    n_state = len(names)
    A = np.zeros((n_state, n_state))
    B = np.zeros((n_state, len(controls)))
    offset = np.zeros(n_state)
    for i, c in enumerate(chains):
        coef, *_ = np.linalg.lstsq(X, samples[c.acceleration][near], rcond=None)
        A[2 * i, 2 * i + 1] = 1.0
        offset[2 * i + 1] = coef[0]
        for r, name in enumerate(regressors):
            A[2 * i + 1, names.index(name)] = coef[1 + r]
        B[2 * i + 1] = coef[1 + len(regressors):]
    u0, *_ = np.linalg.lstsq(B, -offset, rcond=None)  # the controls that cancel the accelerations at the goal
    dt = domain.dt_s
    block = np.zeros((n_state + len(controls),) * 2)
    block[:n_state, :n_state], block[:n_state, n_state:] = A * dt, B * dt
    by_velocity = {c.velocity: c.position for c in chains}
    Q = np.diag([1.0 / _tolerance(task, n, by_velocity.get(n)) ** 2 for n in names])
    R = np.diag([1.0 / max(abs(c.low), abs(c.high)) ** 2 for c in controls])
    # one BLAS thread: on matrices this small more only spin, and go on spinning through the episode
    with (blas or blas_libraries()).limit(limits=1, user_api="blas"):
        zoh = expm(block)
        Ad, Bd = zoh[:n_state, :n_state], zoh[:n_state, n_state:]
        try:
            P = solve_discrete_are(Ad, Bd, Q, R)
        except (LinAlgError, ValueError) as exc:
            log.info("no linear hold: the goal's linear model cannot be regulated (%s)", exc)
            return None
    K = np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
    if not np.all(np.abs(np.linalg.eigvals(Ad - Bd @ K)) < 1.0):
        return None
    index = {n: domain.names.index(n) for n in names}
    return LinearHold(
        names=tuple(names), columns=tuple(index[n] for n in names),
        goal=tuple(float(goal.get(n, 0.0)) for n in names),
        periods=tuple(float(periods.get(n, 0.0)) for n in names),
        gain=tuple(tuple(float(v) for v in row) for row in K),
        u0=tuple(float(v) for v in u0),
        low=tuple(float(c.low) for c in controls), high=tuple(float(c.high) for c in controls),
        samples=int(near.sum()), inputs=tuple(regressors),
    )


def needs_linear_hold(goal: Mapping[str, float], planned: Sequence[str], chains: Sequence[Chain]) -> bool:
    """Whether the goal holds a chain that plans do not cover (the one-chain hold cannot hold it)."""
    return any(c.position in goal and c.position not in planned for c in chains)

