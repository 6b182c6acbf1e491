"""Actuator delay: decide on the state the control will first act in, learn from the control that acted.

When the plant applies each control ``d`` control periods after it is commanded
(``ExecutionSettings.delay_steps``, ``[execution] delay_steps`` in a description), two things go
wrong for a learner that ignores it: the acceleration seen at step ``t`` is paired with the
control commanded at ``t`` instead of the one applied (``t - d``), and every decision comes ``d``
steps late (a hold tuned to a 0.1 s response rings or diverges; a switch at a landmark happens
past it). So:

* induction pairs each acceleration with the control applied (:func:`applied_controls`: the
  commanded ones ``d`` steps later, the neutral value before the first arrives);
* the goal's hold (a feedback loop) decides on the state its control will first act in: the
  observation carried ``d`` steps ahead through the controls already in flight
  (:class:`DelayPredictor`, with the reachable-acceleration fields of the planned chains:
  ``a ~ b0 + b1 u`` per bin, ``u`` the first control). The plan's bang-bang steps, and progress
  along the plan, are judged on the observation itself (the switching landmark's tuning absorbs
  their lag). Not yet delay-aware: the wall guard's stopping lines (a track with a delay).

With ``d = 0`` nothing here changes anything. Where the description does not give the delay, it
can be estimated from the experiments (:func:`qreason.experiment.estimate_delay`,
``--delay-steps auto``).

>>> import numpy as np
>>> applied_controls(np.array([[1.0], [2.0], [3.0]]), 1, np.array([0.0])).ravel().tolist()
[0.0, 1.0, 2.0]
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping, Sequence

import numpy as np

from qreason.acceleration import AccelerationField
from qreason.executor import Chain

__all__ = ["DelayPredictor", "applied_controls"]


def applied_controls(controls: np.ndarray, delay_steps: int, neutral: np.ndarray) -> np.ndarray:
    """The controls the plant applied, step by step, when each commanded one acts ``delay_steps`` later.

    :param controls: ``(T, m)`` the commanded controls.
    :param delay_steps: the delay in control periods (0: ``controls`` itself).
    :param neutral: ``(m,)`` what the plant applies before the first command arrives.
    """
    if delay_steps <= 0:
        return controls
    out = np.empty_like(controls)
    d = min(delay_steps, len(controls))
    out[:d] = neutral
    out[d:] = controls[: len(controls) - d]
    return out


class DelayPredictor:
    """The state ``delay_steps`` control periods ahead, through the controls already sent.

    :param delay_steps: the delay (>= 1).
    :param dt_s: the control period.
    :param names: the variables, in observation order.
    :param chains: the planned chains; each with a field in ``fields`` is carried forward
        (``x += v dt + a dt^2 / 2``, ``v += a dt``, ``a`` from the field at the first control),
        every other variable is left as observed.
    :param fields: position -> reachable-acceleration field.
    :param neutral: ``(m,)`` the controls in flight when the episode starts (the plant's own idle
        value); only the first control is carried (the fields are fitted on it).
    """

    def __init__(self, delay_steps: int, dt_s: float, names: Sequence[str], chains: Sequence[Chain],
                 fields: Mapping[str, AccelerationField], neutral: np.ndarray) -> None:
        self.delay_steps, self.dt_s = int(delay_steps), float(dt_s)
        self.parts = [(names.index(c.position), names.index(c.velocity), fields[c.position], c.period)
                      for c in chains if c.position in fields]
        self.neutral = np.asarray(neutral, dtype=float)
        self.in_flight: deque[float] = deque([float(self.neutral[0])] * self.delay_steps, maxlen=self.delay_steps)

    def sent(self, u: np.ndarray) -> None:
        """Record the controls just commanded (the oldest in flight has now been applied)."""
        self.in_flight.append(float(u[0]))

    def predict(self, obs: np.ndarray) -> np.ndarray:
        """The state when the next command first acts: ``obs`` carried through the controls in flight."""
        x = np.array(obs, dtype=float)
        dt = self.dt_s
        for u in self.in_flight:
            for i, j, field_, period in self.parts:
                a = field_.predict(float(x[i]), u)
                x[i] += x[j] * dt + 0.5 * a * dt * dt
                x[j] += a * dt
                if period is not None:  # back into the range, which starts where the field's first bin does
                    x[i] = field_.low + (x[i] - field_.low) % period
        return x

