"""State estimation for noisy sensors: a Kalman filter on every derivative chain.

A rig's encoders are noisy and its speeds are often differenced. Unfiltered, the noise reaches
everything: Padé reads the sign of a partial derivative from accelerations that, double
differenced from 1 deg of position noise at 50 Hz, carry about 110 rad/s^2 of noise against a
signal of about 11; a speed near zero crosses it back and forth, and every crossing is a
qualitative transition, a plan failure and a re-plan. So when the domain says how noisy its
sensors are (``LearnerSettings.sensor_noise``, ``[learner] sensor_noise = {theta = 0.0175,
theta_dot = 0.05}``, standard deviations in internal units), every observation first goes
through an estimator, and induction, abstraction and execution all see its estimates:

* per derivative chain ``position' = velocity``, a steady-state Kalman filter over
  ``(position, velocity, acceleration)`` with the constant-acceleration model (white jerk, the
  standard kinematic model: it needs nothing learned yet, so the experiments are filtered too),
  measuring the position and, where the plant reports it, the velocity; the gain from the
  discrete algebraic Riccati equation (``scipy.linalg.solve_discrete_are``); a circular
  position's innovation goes the short way round;
* :class:`EstimatingPlant` puts it between the plant and the learner (the readings are kept, the
  true state and the termination are the plant's own);
* induction then takes each chain's acceleration from the estimated velocity (differenced once,
  :func:`~qreason.samples.samples_from_positions`' ``velocities``), not from positions
  differenced twice.

The jerk's spectral density ``JERK`` (rad^2/s^5 for an angle) was chosen on the cart-pole's
recorded traces against the simulator's truth: 1e4 gave the smallest acceleration error (2.2
rad/s^2; 1e3: 3.3, 1e5: 2.9), the position error 0.24 deg from 1 deg of noise.

>>> # est = StateEstimator.for_task(task, {"theta": 0.0175, "theta_dot": 0.05}); x = est.reset(obs)
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from qreason.domain import Domain
from qreason.errors import InputError
from qreason.executor import Chain
from qreason.task import Task, terminated, true_observation

__all__ = ["JERK", "ChainFilter", "StateEstimator", "EstimatingPlant", "check_sensor_noise"]

#: The white jerk's spectral density of the constant-acceleration model (position units^2 / s^5).
JERK = 1.0e4


class ChainFilter:
    """A steady-state Kalman filter over one chain's ``(position, velocity, acceleration)``.

    :param dt_s: the control period.
    :param position_noise: the position reading's standard deviation.
    :param velocity_noise: the velocity reading's, or ``None`` when the velocity is not read.
    :param low: where the position's range starts (``None``: unbounded).
    :param span: the range's width (``None``: unbounded).
    :param circular: known to be circular. A position with a finite range whose reading jumps
        more than half the range from one step to the next has wrapped (no bounded motion can):
        it is circular from then on, and its innovations go the short way round; a bounded
        estimate of a position not circular is clipped to the range.
    :param jerk: the white jerk's spectral density.
    """

    def __init__(self, dt_s: float, position_noise: float, velocity_noise: float | None,
                 low: float | None = None, span: float | None = None, circular: bool = False,
                 jerk: float = JERK) -> None:
        from scipy.linalg import solve_discrete_are

        dt = float(dt_s)
        self.F = np.array([[1.0, dt, dt * dt / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        g = np.array([[dt**3 / 6], [dt**2 / 2], [dt]])
        q = jerk * g @ g.T
        noises = [position_noise] + ([velocity_noise] if velocity_noise is not None else [])
        if any(not (n > 0) for n in noises):
            raise InputError(f"sensor noise must be a positive standard deviation, got {noises}")
        self.H = np.eye(3)[: len(noises)]
        R = np.diag(np.square(noises))
        P = solve_discrete_are(self.F.T, self.H.T, q, R)
        self.K = P @ self.H.T @ np.linalg.inv(self.H @ P @ self.H.T + R)
        self.low, self.span = low, span
        self.circular = circular and span is not None
        self._dt, self._half_dt2 = dt, dt * dt / 2
        self._k = [tuple(float(v) for v in self.K[:, m]) for m in range(len(noises))]  # K's columns
        self._x = (0.0, 0.0, 0.0)
        self.last = 0.0  # the last position reading

    def reset(self, reading: Sequence[float]) -> np.ndarray:
        """Start from a reading (position, and velocity where read), at rest in acceleration."""
        self._x = (float(reading[0]), float(reading[1]) if len(reading) > 1 else 0.0, 0.0)
        self.last = float(reading[0])
        return self.x

    def update(self, reading: Sequence[float]) -> np.ndarray:
        """One control period on, one reading in: the estimate."""
        return np.array(self.update_values(reading))

    def update_values(self, reading: Sequence[float]) -> tuple[float, float, float]:
        """:meth:`update` on plain floats (the control loop's path: the 3x3 products written out,
        a few microseconds a step where numpy's small-array calls cost about ten)."""
        x0, x1, x2 = self._x
        dt, half_dt2 = self._dt, self._half_dt2
        p0 = x0 + dt * x1 + half_dt2 * x2  # the constant-acceleration prediction, F x
        p1 = x1 + dt * x2
        z0 = float(reading[0])
        span, low = self.span, self.low
        if span is not None and not self.circular and abs(z0 - self.last) > span / 2:
            self.circular = True  # one reading to the next across more than half the range: it wraps
        y0 = z0 - p0
        if self.circular and span is not None:  # the innovation the short way round
            y0 = (y0 + span / 2) % span - span / 2
        self.last = z0
        k = self._k
        if len(k) == 2:  # the velocity read too
            y1 = float(reading[1]) - p1
            x0, x1, x2 = (p0 + k[0][0] * y0 + k[1][0] * y1, p1 + k[0][1] * y0 + k[1][1] * y1,
                          x2 + k[0][2] * y0 + k[1][2] * y1)
        else:
            x0, x1, x2 = p0 + k[0][0] * y0, p1 + k[0][1] * y0, x2 + k[0][2] * y0
        if span is not None and low is not None:  # back into the range: round a circle, else clipped
            x0 = low + (x0 - low) % span if self.circular else min(max(x0, low), low + span)
        self._x = (x0, x1, x2)
        return self._x

    @property
    def x(self) -> np.ndarray:
        """The estimate ``(position, velocity, acceleration)``."""
        return np.array(self._x)


class StateEstimator:
    """A :class:`ChainFilter` on every chain; variables outside the chains pass through.

    :param names: the observation's variables, in order.
    :param filters: ``(position column, velocity column or None, filter)`` per chain.
    """

    def __init__(self, names: Sequence[str], filters: Sequence[tuple[int, int | None, ChainFilter]]) -> None:
        self.names = tuple(names)
        self.filters = list(filters)

    @classmethod
    def for_task(cls, task: Task, noise: Mapping[str, float], chains: Sequence[Chain]) -> StateEstimator:
        """The estimator of ``task``'s chains from each variable's reading noise.

        :param noise: variable -> standard deviation (internal units); a chain whose position has
            none is not filtered; a velocity read without a given noise is taken as noisy as its
            position differenced over one control period.
        :param chains: the task's derivative chains (periods where circular).
        :raises InputError: noise given for a variable the domain does not have, or for a velocity
            without its position.
        """
        domain = task.domain
        check_sensor_noise(noise, domain)
        filters = []
        for chain in chains:
            if chain.position not in noise:
                continue
            read_velocity = chain.velocity in domain.names
            var = domain.variable(chain.position)
            velocity_noise = (float(noise.get(chain.velocity, noise[chain.position] / domain.dt_s))
                              if read_velocity else None)
            filters.append((domain.names.index(chain.position),
                            domain.names.index(chain.velocity) if read_velocity else None,
                            ChainFilter(domain.dt_s, float(noise[chain.position]), velocity_noise, var.low, var.span,
                                        chain.period is not None)))
        return cls(domain.names, filters)

    def _apply(self, reading: np.ndarray, step: Any) -> np.ndarray:
        """``reading`` with every chain's position (and velocity, where read) replaced by ``step(filter,
        its readings as floats)``."""
        out = np.array(reading, dtype=float)
        values = out.tolist()
        for i, j, f in self.filters:
            x = step(f, (values[i], values[j]) if j is not None else (values[i],))
            out[i] = x[0]
            if j is not None:
                out[j] = x[1]
        return out

    def reset(self, reading: np.ndarray) -> np.ndarray:
        """The estimate of an episode's first reading."""
        return self._apply(reading, ChainFilter.reset)

    def update(self, reading: np.ndarray) -> np.ndarray:
        """The estimate after one more control period."""
        return self._apply(reading, ChainFilter.update_values)


class EstimatingPlant:
    """A plant seen through a :class:`StateEstimator`: ``reset`` and ``step`` return the estimates.

    The plant's true state (:func:`~qreason.task.true_observation`, or its reading where it reports
    none) and its termination pass through, so rewards and success are measured on the truth;
    ``readings`` keeps the episode's raw readings.
    """

    def __init__(self, plant: Any, estimator: StateEstimator) -> None:
        self.plant, self.estimator = plant, estimator
        self.readings: list[np.ndarray] = []

    def reset(self, rng: np.random.Generator) -> np.ndarray:
        """Reset the plant; the estimate of its first reading."""
        reading = np.asarray(self.plant.reset(rng), dtype=float)
        self.readings = [reading]
        return self.estimator.reset(reading)

    def step(self, u: np.ndarray) -> tuple[np.ndarray, float]:
        """Step the plant; the estimate after the step, and the plant's reward."""
        reading, reward = self.plant.step(u)
        reading = np.asarray(reading, dtype=float)
        self.readings.append(reading)
        return self.estimator.update(reading), reward

    @property
    def true_observation(self) -> np.ndarray:
        """The plant's true state: its own :func:`~qreason.task.true_observation`, else the last reading
        (a plant that reports no truth reads exactly: the estimate is not the truth, the reading is)."""
        truth = true_observation(self.plant)
        return truth if truth is not None else self.readings[-1]

    @property
    def terminated(self) -> bool:
        """Whether the plant ended the episode (:func:`~qreason.task.terminated`)."""
        return terminated(self.plant)

    def __getattr__(self, name: str) -> Any:  # the plant's other attributes (episode_return, params, ...)
        if name == "plant":
            raise AttributeError(name)
        return getattr(self.plant, name)


def check_sensor_noise(names: Iterable[str], domain: Domain, where: str = "sensor_noise") -> None:
    """Refuse sensor noise given for a variable the domain does not have, or for a velocity without
    its position (the filter runs on a chain's position, and its velocity where read).

    :param names: the variables the noise is given for.
    :param where: the setting named in the one-line error (``learner.sensor_noise`` in a description).
    :raises InputError: the first such variable.
    """
    given = set(names)
    for name in sorted(given):
        if name not in domain.names:
            raise InputError(f"{where}.{name}: not a variable of the domain ({', '.join(domain.names)})")
    for x, v in domain.derivatives:
        if v in given and x not in given:
            raise InputError(f"{where}.{v}: given without its position {x}: the filter runs on a chain's position, "
                             f"so {v} without its position is not filtered; give {x}'s noise too")
